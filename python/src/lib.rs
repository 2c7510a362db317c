//! `uvu._uvu`, the native half of the `uvu` Python module: uvu's readers, BVH writer,
//! kinematics, Theta and cleaning passes over numpy arrays. python/uvu/__init__.py
//! re-exports it; python/uvu/_uvu.pyi has the types and what each shape means.

use std::path::{Path, PathBuf};

use numpy::ndarray::Array1;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray3,
    PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use uvu::clean::config::LoadedPipeline;
use uvu::clean::{self, Clip, Context};
use uvu::features::{self, Theta};
use uvu::ingest::{self, Format, Take, bvh, glb};
use uvu::skeleton::Skeleton;

create_exception!(
    uvu,
    Error,
    PyValueError,
    "A file uvu cannot read or a motion it cannot use. The message is the command line's: \
     `FILE: line L, column C: what is wrong` for a malformed BVH, `FILE: why` otherwise."
);

/// The sources whose built-in pipeline `clean(source=...)` can use (as `uvu build --source`).
const SOURCES: [&str; 4] = ["bvh", "humanml3d", "objaverse", "truebones"];

fn error(e: impl std::fmt::Display) -> PyErr {
    Error::new_err(e.to_string())
}

fn shaped<D: numpy::ndarray::Dimension, T>(
    shape: impl numpy::ndarray::ShapeBuilder<Dim = D>,
    values: Vec<T>,
) -> numpy::ndarray::Array<T, D> {
    numpy::ndarray::Array::from_shape_vec(shape, values).expect("lengths match the shape")
}

/// Theta (frames, joints, 9) and the root's start position (3,).
type ThetaArrays<'py> = (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray1<f64>>);

/// One take of a motion file: a skeleton and its per-frame channel values, exactly as read.
#[pyclass(frozen, module = "uvu")]
struct Motion {
    skeleton: Skeleton,
    frame_time_s: f64,
    /// (frames, channels) float64: the one copy of the values, shared with Python.
    values: Py<PyArray2<f64>>,
    take: Option<String>,
    warnings: Vec<String>,
}

impl Motion {
    fn new(py: Python<'_>, m: uvu::Motion, take: Option<String>, warnings: Vec<String>) -> Motion {
        let values = shaped((m.frames, m.skeleton.channel_count()), m.values);
        Motion {
            skeleton: m.skeleton,
            frame_time_s: m.frame_time_s,
            values: values.into_pyarray(py).unbind(),
            take,
            warnings,
        }
    }

    /// The motion as uvu's Rust type (the values as they are now in the array).
    fn core(&self, py: Python<'_>) -> PyResult<uvu::Motion> {
        let values = self.values.bind(py).readonly();
        let a = values.as_array();
        let channels = self.skeleton.channel_count();
        if a.shape()[1] != channels {
            return Err(error(format!(
                "values has shape {:?}; this skeleton has {channels} channels",
                a.shape()
            )));
        }
        Ok(uvu::Motion {
            skeleton: self.skeleton.clone(),
            frame_time_s: self.frame_time_s,
            frames: a.shape()[0],
            values: a.iter().copied().collect(),
        })
    }

    fn frame_count(&self, py: Python<'_>) -> usize {
        self.values.bind(py).shape()[0]
    }
}

/// (frames * joints) vectors as a (frames, joints, 3) array.
fn per_joint3<'py>(py: Python<'py>, joints: usize, v: &[glam::DVec3]) -> Bound<'py, PyArray3<f64>> {
    let flat = v.iter().flat_map(|p| p.to_array()).collect();
    shaped((v.len() / joints.max(1), joints, 3), flat).into_pyarray(py)
}

/// (frames * joints) quaternions as a (frames, joints, 4) array, (w, x, y, z).
fn per_joint4<'py>(py: Python<'py>, joints: usize, q: &[glam::DQuat]) -> Bound<'py, PyArray3<f64>> {
    let flat = q.iter().flat_map(|q| [q.w, q.x, q.y, q.z]).collect();
    shaped((q.len() / joints.max(1), joints, 4), flat).into_pyarray(py)
}

#[pymethods]
impl Motion {
    /// Joint names as in the file, root first, every parent before its children.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.skeleton.names.clone()
    }

    /// (joints,) int64: each joint's parent index, -1 for the root.
    #[getter]
    fn parents<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let p: Vec<i64> = self
            .skeleton
            .parents
            .iter()
            .map(|p| p.map_or(-1, |p| p as i64))
            .collect();
        Array1::from(p).into_pyarray(py)
    }

    /// (joints, 3) float64: rest offsets from the parent, in the file's units.
    #[getter]
    fn offsets<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let flat = self
            .skeleton
            .offsets
            .iter()
            .flat_map(|o| o.to_array())
            .collect();
        shaped((self.skeleton.len(), 3), flat).into_pyarray(py)
    }

    /// Each joint's BVH channels in file order, e.g. ["Xposition", ..., "Zrotation"].
    #[getter]
    fn channels(&self) -> Vec<Vec<&'static str>> {
        self.skeleton
            .channels
            .iter()
            .map(|c| c.iter().map(|c| c.name()).collect())
            .collect()
    }

    /// End Sites as (parent joint index, (x, y, z) offset).
    #[getter]
    fn end_sites(&self) -> Vec<(usize, [f64; 3])> {
        self.skeleton
            .end_sites
            .iter()
            .map(|e| (e.parent, e.offset.to_array()))
            .collect()
    }

    /// (frames, channels) float64: every channel value of every frame, in file order
    /// (positions in file units, rotations in degrees). The array itself, not a copy:
    /// edits change the motion.
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.values.bind(py).clone()
    }

    /// The number of frames.
    #[getter]
    fn frames(&self, py: Python<'_>) -> usize {
        self.frame_count(py)
    }

    /// The number of joints.
    #[getter]
    fn joints(&self) -> usize {
        self.skeleton.len()
    }

    /// Seconds per frame (BVH `Frame Time`).
    #[getter]
    fn frame_time(&self) -> f64 {
        self.frame_time_s
    }

    /// Frames per second, 1 / frame_time.
    #[getter]
    fn fps(&self) -> f64 {
        1.0 / self.frame_time_s
    }

    /// The take's name (an FBX stack or glTF animation); None for BVH and npz.
    #[getter]
    fn take(&self) -> Option<String> {
        self.take.clone()
    }

    /// What the reader tolerated or approximated.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }

    /// The longest root-to-leaf chain of rest offsets (End Sites included), file units.
    #[getter]
    fn diameter(&self) -> f64 {
        self.skeleton.diameter()
    }

    /// (frames, joints, 4) float64: each joint's rotation relative to its parent, unit
    /// quaternions (w, x, y, z).
    fn local_rotations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let m = self.core(py)?;
        let q = py.detach(|| m.local_rotations());
        Ok(per_joint4(py, self.joints(), &q))
    }

    /// (frames, joints, 3) float64: each joint's translation from its parent, the OFFSET or
    /// where the joint has position channels, their values (file units).
    fn local_translations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let m = self.core(py)?;
        let t = py.detach(|| m.local_translations());
        Ok(per_joint3(py, self.joints(), &t))
    }

    /// (frames, joints, 3) float64: world positions by forward kinematics (file units).
    fn world_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let m = self.core(py)?;
        let (_, p) = py.detach(|| m.world());
        Ok(per_joint3(py, self.joints(), &p))
    }

    /// (frames, joints, 4) float64: world rotations, unit quaternions (w, x, y, z).
    fn world_rotations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let m = self.core(py)?;
        let (r, _) = py.detach(|| m.world());
        Ok(per_joint4(py, self.joints(), &r))
    }

    /// The paper's features: theta (frames, joints, 9) float32 and the root's start
    /// position (3,) float64. Root row: displacement from the previous frame (zero at frame
    /// 0), then rot6D of its world rotation; other rows: zeros, then rot6D of the rotation
    /// relative to the parent. Only the root may translate (clean() first).
    fn theta<'py>(&self, py: Python<'py>) -> PyResult<ThetaArrays<'py>> {
        let m = self.core(py)?;
        let th = features::motion_to_theta(&m).map_err(error)?;
        let start = Array1::from(th.start_position.to_array().to_vec()).into_pyarray(py);
        Ok((
            shaped((th.frames, th.joints, 9), th.values).into_pyarray(py),
            start,
        ))
    }

    /// The motion that theta (frames, joints, 9) describes on `skeleton`'s joints, names
    /// and offsets, starting at `start_position` (default the origin), `fps` frames per
    /// second (default skeleton's). Channels: root positions, three rotations per joint.
    #[staticmethod]
    #[pyo3(signature = (theta, skeleton, fps=None, start_position=None))]
    fn from_theta(
        py: Python<'_>,
        theta: PyReadonlyArray3<'_, f32>,
        skeleton: &Motion,
        fps: Option<f64>,
        start_position: Option<[f64; 3]>,
    ) -> PyResult<Motion> {
        let a = theta.as_array();
        let &[frames, joints, nine] = a.shape() else {
            unreachable!("a 3D array")
        };
        if nine != features::FEATURES_PER_JOINT {
            return Err(error(format!(
                "theta has shape {:?}; it must be (frames, joints, 9)",
                a.shape()
            )));
        }
        let th = Theta {
            frames,
            joints,
            values: a.iter().copied().collect(),
            start_position: start_position.map_or(glam::DVec3::ZERO, glam::DVec3::from_array),
        };
        let frame_time = match fps {
            Some(f) => 1.0 / check_fps(f)?,
            None => skeleton.frame_time_s,
        };
        let m = features::theta_to_motion(&th, &skeleton.skeleton, frame_time).map_err(error)?;
        Ok(Motion::new(py, m, None, Vec::new()))
    }

    /// The motion as BVH text: the same hierarchy, names, channel layout and values,
    /// numbers written so that they read back bit for bit.
    fn to_bvh(&self, py: Python<'_>) -> PyResult<String> {
        Ok(bvh::to_string(&self.core(py)?))
    }

    /// The motion as a GLB file (binary glTF 2.0): the joints as a skinned node hierarchy,
    /// one animation (named as the take) with a rotation channel per joint and a
    /// translation channel per joint with position channels, float32.
    fn to_glb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let glb = glb::to_glb(&self.core(py)?, self.take.as_deref()).map_err(error)?;
        Ok(PyBytes::new(py, &glb))
    }

    /// Writes the motion to `path` in the format of its extension: .bvh (to_bvh) or .glb
    /// (to_glb), as the command line's `-o` does (an existing file is replaced; never
    /// anything but a regular file).
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let output = uvu::fsio::Output::check(&path, &["bvh", "glb"], true).map_err(error)?;
        let bytes = ingest::encode(&self.core(py)?, self.take.as_deref(), &path)
            .map_err(|e| error(format!("{}: {e}", path.display())))?;
        output.write(&bytes).map_err(error)
    }

    /// The motion at `fps` frames per second, as the build's resample pass does it: every
    /// m-th frame where the rate is a whole multiple m of fps, else slerped rotations and
    /// interpolated root positions. Channels: root positions, three rotations per joint.
    fn resample(&self, py: Python<'_>, fps: f64) -> PyResult<Motion> {
        let m = self.core(py)?;
        if let Some(&j) = m.translating_joints().first() {
            return Err(error(format!(
                "joint {:?} has position channels: resample keeps translation on the root \
                 only; clean() the motion first",
                m.skeleton.names[j]
            )));
        }
        let mut pipeline = LoadedPipeline::builtin().pipeline;
        pipeline.fps = check_fps(fps)?;
        let mut clip = Clip::from_motion(&m);
        let pass = clean::pass("resample").expect("a built-in pass");
        pass.run(&mut clip, &Context::new(&pipeline))
            .map_err(|r| error(r.0))?;
        Ok(Motion::new(
            py,
            clip.to_motion(false),
            self.take.clone(),
            Vec::new(),
        ))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let take = self
            .take
            .as_ref()
            .map_or(String::new(), |t| format!(", take {t:?}"));
        format!(
            "Motion({} joints, {} frames at {:.6} fps{take})",
            self.joints(),
            self.frame_count(py),
            self.fps()
        )
    }
}

fn check_fps(fps: f64) -> PyResult<f64> {
    if fps.is_finite() && fps > 0.0 && fps <= 1000.0 {
        Ok(fps)
    } else {
        Err(error(format!(
            "fps {fps} is out of range: it must be in (0, 1000]"
        )))
    }
}

fn read_takes(py: Python<'_>, path: &Path, fps: Option<f64>) -> PyResult<Vec<Take>> {
    if let Some(f) = fps {
        check_fps(f)?;
        if Format::of(path) == Some(Format::Bvh) {
            return Err(error(format!(
                "{}: fps samples FBX, glTF and npz files; a BVH keeps its frames (use resample)",
                path.display()
            )));
        }
    }
    py.detach(|| ingest::read_path(path, fps)).map_err(error)
}

/// Reads one take of a motion file (.bvh, .fbx, .gltf, .glb, or an AMASS .npz): the take
/// called `take` (an FBX stack or glTF animation name), default the first. FBX and glTF
/// are sampled at `fps` (default their own rate, glTF 30); an npz keeps every
/// int(rate / fps)-th frame (HumanML3D's rule). Raises uvu.Error with the command
/// line's message.
#[pyfunction]
#[pyo3(signature = (path, take=None, fps=None))]
fn read(py: Python<'_>, path: PathBuf, take: Option<&str>, fps: Option<f64>) -> PyResult<Motion> {
    let mut takes = read_takes(py, &path, fps)?;
    let chosen = ingest::choose_take(&path, &takes, take).map_err(error)?;
    let t = takes.swap_remove(chosen);
    Ok(Motion::new(py, t.motion, t.name, t.warnings))
}

/// The take names of a motion file, in file order; [None] for BVH and npz.
#[pyfunction]
fn takes(py: Python<'_>, path: PathBuf) -> PyResult<Vec<Option<String>>> {
    Ok(read_takes(py, &path, None)?
        .into_iter()
        .map(|t| t.name)
        .collect())
}

/// The cleaning pass names, in their default order (`uvu passes`).
#[pyfunction]
fn passes() -> Vec<&'static str> {
    clean::PASSES.iter().map(|p| p.name()).collect()
}

/// Runs the cleaning passes of `uvu build` on a motion: those of the built-in pipeline of
/// `source` (bvh, humanml3d, objaverse, truebones), or of the pipeline file `pipeline`.
/// Names are mapped by the rules alone (the build adds a MiniLM nearest-name fallback).
/// Returns (motion, report): the cleaned motion (root positions and three rotations per
/// joint; raw names, or canonical ones with canonical_names=True; scaled as the pipeline
/// says), None when a pass rejects it; the report says what each pass did and why a clip
/// was rejected.
#[pyfunction(name = "clean")]
#[pyo3(signature = (motion, source="bvh", pipeline=None, canonical_names=false))]
fn clean_motion<'py>(
    py: Python<'py>,
    motion: &Motion,
    source: &str,
    pipeline: Option<PathBuf>,
    canonical_names: bool,
) -> PyResult<(Option<Motion>, Bound<'py, PyDict>)> {
    if !SOURCES.contains(&source) {
        return Err(error(format!(
            "source {source:?}: it must be one of {}",
            SOURCES.join(", ")
        )));
    }
    let loaded = match pipeline {
        Some(p) => LoadedPipeline::load(&p).map_err(error)?,
        None => LoadedPipeline::builtin_for(source),
    };
    let m = motion.core(py)?;
    let mut clip = Clip::from_motion(&m);
    let cx = Context::new(&loaded.pipeline);
    let report = PyDict::new(py);
    report.set_item("pipeline", &loaded.file)?;
    let mut ran = Vec::new();
    // As clean::run, keeping the reports of the passes before a rejection.
    for name in &loaded.pipeline.passes {
        let pass = clean::pass(name).expect("pipeline passes are checked on load");
        match pass.run(&mut clip, &cx) {
            Ok(r) => {
                clip.passes.push(name.clone());
                let d = PyDict::new(py);
                d.set_item("pass", name)?;
                d.set_item("changed", r.changed)?;
                d.set_item("notes", r.notes)?;
                ran.push(d);
            }
            Err(why) => {
                let rejected = PyDict::new(py);
                rejected.set_item("stage", name)?;
                rejected.set_item("reason", why.0)?;
                report.set_item("passes", ran)?;
                report.set_item("rejected", rejected)?;
                return Ok((None, report));
            }
        }
    }
    report.set_item("passes", ran)?;
    report.set_item("rejected", py.None())?;
    let unmapped: Vec<&str> = clip
        .unmapped
        .iter()
        .map(|&j| clip.names[j].as_str())
        .collect();
    report.set_item("canonical_names", &clip.canonical)?;
    report.set_item("unmapped", unmapped)?;
    report.set_item("diameter_raw", clip.diameter_raw)?;
    let out = clip.to_motion(canonical_names);
    Ok((
        Some(Motion::new(py, out, motion.take.clone(), Vec::new())),
        report,
    ))
}

/// HumanML3D's 263 motion features of joint positions (frames, 22, 3) float64: metres,
/// SMPL joint order, Y up, frames >= 2, as HumanML3D's motion_representation.ipynb
/// computes them (retargeted to its skeleton, on the floor, facing +Z at frame 0).
/// Returns (frames - 1, 263) float64.
#[pyfunction]
fn humanml3d_features<'py>(
    py: Python<'py>,
    positions: PyReadonlyArray3<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    use uvu::features::humanml3d::{DIM, JOINTS, features};
    let shape = positions.shape().to_vec();
    if shape[1..] != [JOINTS, 3] {
        return Err(error(format!(
            "positions must be (frames, {JOINTS}, 3), not {shape:?}"
        )));
    }
    let p: Vec<glam::DVec3> = positions
        .as_array()
        .rows()
        .into_iter()
        .map(|r| glam::DVec3::new(r[0], r[1], r[2]))
        .collect();
    let f = py.detach(|| features(&p)).map_err(|e| error(e.0))?;
    Ok(shaped((f.len() / DIM, DIM), f).into_pyarray(py))
}

/// The joint positions (frames, 22, 3) that HumanML3D features (frames, 263) hold: what
/// HumanML3D saves as new_joints (its recover_from_ric).
#[pyfunction]
fn humanml3d_joints<'py>(
    py: Python<'py>,
    features: numpy::PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    use uvu::features::humanml3d::{DIM, JOINTS, recover_from_ric};
    if features.shape()[1] != DIM {
        return Err(error(format!(
            "features must be (frames, {DIM}), not {:?}",
            features.shape()
        )));
    }
    let f: Vec<f64> = features.as_array().iter().copied().collect();
    Ok(per_joint3(py, JOINTS, &recover_from_ric(&f)))
}

#[pymodule]
fn _uvu(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("Error", m.py().get_type::<Error>())?;
    m.add_class::<Motion>()?;
    m.add_function(wrap_pyfunction!(read, m)?)?;
    m.add_function(wrap_pyfunction!(takes, m)?)?;
    m.add_function(wrap_pyfunction!(passes, m)?)?;
    m.add_function(wrap_pyfunction!(clean_motion, m)?)?;
    m.add_function(wrap_pyfunction!(humanml3d_features, m)?)?;
    m.add_function(wrap_pyfunction!(humanml3d_joints, m)?)?;
    Ok(())
}

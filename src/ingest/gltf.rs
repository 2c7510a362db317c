//! glTF 2.0 and GLB (read with the gltf crate, without its `import` feature): skins and
//! animations.
//!
//! - Buffers: the GLB `BIN` chunk, `data:` URIs (base64) and external files relative to
//!   the .gltf.
//! - Skeleton: the joints of the skin with the most joints (others are ignored, with a
//!   warning). When the joints hang from more than one top joint, their lowest common
//!   ancestor node becomes the root joint. Nodes between two joints are folded into the
//!   lower joint's local transform, and nodes above the root into the root's, exactly
//!   (matrix products, animated or not). Inverse bind matrices are not used: they map the
//!   mesh into joint space, and a BVH carries no mesh; the joints' rest and animated poses
//!   are the node transforms themselves.
//! - Units and axes as the file has them (glTF: metres, Y up).
//! - Animation: one take per animation that moves a skeleton node (or one folded into
//!   it); its translation / rotation / scale channels with STEP, LINEAR (slerp for
//!   rotations) or CUBICSPLINE samplers ([`GltfSampler`]), sampled at `fps` (glTF has no
//!   frame rate; default 30) from the earliest to the latest key of the animation.
//!   Animations of morph target weights only are skipped; a file left with nothing is
//!   rejected with the reason.

use std::collections::HashMap;
use std::path::Path;

use base64::Engine as _;
use glam::{DMat4, DQuat, DVec3, DVec4};
use gltf::animation::Property;
use gltf::animation::util::ReadOutputs;

use super::curve::{GltfInterp, GltfSampler};
use super::scene::{Rig, motion_from_matrices};
use super::{DEFAULT_FPS, Take};

/// Reads the takes of a .gltf or .glb file (`path` locates external buffers); the error
/// is the reason it cannot be used.
pub fn read(path: &Path, bytes: &[u8], fps: Option<f64>) -> Result<Vec<Take>, String> {
    read_takes(path, bytes, fps, false)
}

/// [`read`], or with `rest` a file without animation of its skin as one still frame of
/// the skin at rest (the nodes' own transforms), take `rest pose`.
pub fn read_takes(
    path: &Path,
    bytes: &[u8],
    fps: Option<f64>,
    rest: bool,
) -> Result<Vec<Take>, String> {
    let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| format!("glTF parse error: {e}"))?;
    let doc = &gltf.document;
    // Decided from the JSON alone, before any buffer is decoded or read: most scene files
    // (Objaverse-XL's) have no skin or no animation.
    let skeleton = Skeleton::of(doc)?;
    if doc.animations().len() == 0 && !rest {
        return Err("no animation".into());
    }
    let buffers = load_buffers(path, &gltf)?;
    let fps = fps.unwrap_or(DEFAULT_FPS);
    let mut takes = Vec::new();
    let (mut morph_only, mut elsewhere) = (0, 0);
    let anims: Vec<gltf::Animation<'_>> = doc.animations().collect();
    for anim in &anims {
        let samplers = read_samplers(anim, &buffers)?;
        if samplers.is_empty() {
            if anim
                .channels()
                .any(|c| c.target().property() == Property::MorphTargetWeights)
            {
                morph_only += 1;
            }
            continue;
        }
        if !samplers.keys().any(|n| skeleton.involves(*n)) {
            elsewhere += 1;
            continue;
        }
        let (lo, hi) = samplers
            .values()
            .flat_map(|s| s.iter().flatten())
            .flat_map(|s| [s.times_s.first(), s.times_s.last()])
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| {
                (lo.min(t), hi.max(t))
            });
        let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 0.0) };
        let frames = super::scene::frame_count(lo, hi, fps)?;
        let local = skeleton.sample(doc, &samplers, lo, fps, frames);
        let (motion, mut warnings) = motion_from_matrices(&skeleton.rig, 1.0 / fps, &local);
        warnings.extend(skeleton.warnings.iter().cloned());
        takes.push(Take {
            name: Some(take_name(anim)),
            motion,
            warnings,
            frames_declared: None,
        });
    }
    if takes.is_empty() && rest {
        let local = skeleton.sample(doc, &Samplers::new(), 0.0, fps, 1);
        let (motion, mut warnings) = motion_from_matrices(&skeleton.rig, 1.0 / fps, &local);
        warnings.push("no animation: one frame of the skin at rest".into());
        takes.push(Take {
            name: Some(super::fbx::REST_POSE.into()),
            motion,
            warnings,
            frames_declared: None,
        });
    }
    if takes.is_empty() {
        return Err(if anims.is_empty() {
            "no animation".into()
        } else if morph_only == anims.len() {
            "morph targets only: no animation of the skin's joints".into()
        } else {
            let _ = elsewhere;
            "no animation of the skin's joints".into()
        });
    }
    Ok(takes)
}

/// The data of every buffer, by index.
fn load_buffers(path: &Path, gltf: &gltf::Gltf) -> Result<Vec<Vec<u8>>, String> {
    gltf.document
        .buffers()
        .map(|b| {
            let data = match b.source() {
                gltf::buffer::Source::Bin => gltf
                    .blob
                    .clone()
                    .ok_or_else(|| format!("buffer {}: no GLB BIN chunk", b.index()))?,
                gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                    let (_, payload) = uri.split_once(";base64,").ok_or_else(|| {
                        format!("buffer {}: a data: URI that is not base64", b.index())
                    })?;
                    base64::engine::general_purpose::STANDARD
                        .decode(payload)
                        .map_err(|e| format!("buffer {}: bad base64: {e}", b.index()))?
                }
                gltf::buffer::Source::Uri(uri) => {
                    let file = path
                        .parent()
                        .unwrap_or(Path::new(""))
                        .join(percent_decode(uri));
                    crate::fsio::read_file(&file, crate::fsio::MAX_FILE_BYTES)
                        .map_err(|e| format!("buffer {}: {e}", b.index()))?
                }
            };
            if data.len() < b.length() {
                return Err(format!(
                    "buffer {}: {} bytes, the file declares {}",
                    b.index(),
                    data.len(),
                    b.length()
                ));
            }
            Ok(data)
        })
        .collect()
}

/// `%XX` escapes of a relative URI decoded.
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = bytes
            .get(i + 1..i + 3)
            .and_then(|h| std::str::from_utf8(h).ok())
            .and_then(|h| u8::from_str_radix(h, 16).ok());
        match (bytes[i], hex) {
            (b'%', Some(v)) => {
                out.push(v);
                i += 3;
            }
            (c, _) => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Per node: its translation, rotation, scale samplers (morph weights left out).
type Samplers = HashMap<usize, [Option<GltfSampler>; 3]>;

fn read_samplers(anim: &gltf::Animation<'_>, buffers: &[Vec<u8>]) -> Result<Samplers, String> {
    let mut out = Samplers::new();
    for ch in anim.channels() {
        let slot = match ch.target().property() {
            Property::Translation => 0,
            Property::Rotation => 1,
            Property::Scale => 2,
            Property::MorphTargetWeights => continue,
        };
        let reader = ch.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
        let what = || {
            format!(
                "animation {}, channel on node {}",
                anim.name().unwrap_or("(unnamed)"),
                ch.target().node().index()
            )
        };
        let times: Vec<f64> = reader
            .read_inputs()
            .ok_or_else(|| format!("{}: unreadable key times", what()))?
            .map(f64::from)
            .collect();
        let v3 = |v: [f32; 3]| DVec4::new(v[0].into(), v[1].into(), v[2].into(), 0.0);
        let outputs: Vec<DVec4> = match reader
            .read_outputs()
            .ok_or_else(|| format!("{}: unreadable outputs", what()))?
        {
            ReadOutputs::Translations(it) => it.map(v3).collect(),
            ReadOutputs::Scales(it) => it.map(v3).collect(),
            ReadOutputs::Rotations(r) => r
                .into_f32()
                .map(|q| DVec4::new(q[0].into(), q[1].into(), q[2].into(), q[3].into()))
                .collect(),
            ReadOutputs::MorphTargetWeights(_) => continue,
        };
        if times.windows(2).any(|w| w[1] < w[0]) || times.iter().any(|t| !t.is_finite()) {
            return Err(format!("{}: key times not increasing", what()));
        }
        let interp = match ch.sampler().interpolation() {
            gltf::animation::Interpolation::Step => GltfInterp::Step,
            gltf::animation::Interpolation::Linear => GltfInterp::Linear,
            gltf::animation::Interpolation::CubicSpline => GltfInterp::CubicSpline,
        };
        let sampler = GltfSampler {
            times_s: times,
            outputs,
            interp,
            rotation: slot == 1,
        };
        out.entry(ch.target().node().index()).or_default()[slot] = Some(sampler);
    }
    Ok(out)
}

/// The skin's joints as a rig, and for each joint the nodes folded into it.
struct Skeleton {
    rig: Rig,
    /// Per joint: the nodes whose transforms multiply into its local one, top first (the
    /// joint's own node last).
    chain: Vec<Vec<usize>>,
    warnings: Vec<String>,
}

impl Skeleton {
    fn of(doc: &gltf::Document) -> Result<Skeleton, String> {
        let skin = doc
            .skins()
            .max_by_key(|s| (s.joints().count(), std::cmp::Reverse(s.index())))
            .ok_or("no skin")?;
        let mut warnings = Vec::new();
        if doc.skins().count() > 1 {
            warnings.push(format!(
                "{} skins; the skeleton is skin {} ({} joints)",
                doc.skins().count(),
                skin.index(),
                skin.joints().count()
            ));
        }
        let mut parent: HashMap<usize, usize> = HashMap::new();
        for n in doc.nodes() {
            for c in n.children() {
                parent.insert(c.index(), n.index());
            }
        }
        let ancestors = |mut n: usize| {
            let mut out = Vec::new();
            while let Some(&p) = parent.get(&n) {
                out.push(p);
                n = p;
            }
            out
        };
        let mut member = vec![false; doc.nodes().count()];
        for j in skin.joints() {
            member[j.index()] = true;
        }
        let tops: Vec<usize> = skin
            .joints()
            .map(|j| j.index())
            .filter(|&j| !ancestors(j).iter().any(|a| member[*a]))
            .collect();
        let root = match tops.as_slice() {
            [] => return Err("no skin joints".into()),
            [one] => *one,
            [first, rest @ ..] => {
                // The lowest common ancestor of the top joints.
                let chain = ancestors(*first);
                let lca = chain
                    .into_iter()
                    .find(|a| rest.iter().all(|t| ancestors(*t).contains(a)));
                let lca = lca.ok_or("the skin's joints have no common ancestor node")?;
                member[lca] = true;
                lca
            }
        };
        // Depth-first from the root, in node order: parents before children.
        let nodes: Vec<gltf::Node<'_>> = doc.nodes().collect();
        let mut order = Vec::new();
        let mut stack = vec![root];
        while let Some(n) = stack.pop() {
            if member[n] {
                order.push(n);
            }
            stack.extend(
                nodes[n]
                    .children()
                    .map(|c| c.index())
                    .collect::<Vec<_>>()
                    .into_iter()
                    .rev(),
            );
        }
        let index: HashMap<usize, usize> = order.iter().enumerate().map(|(i, n)| (*n, i)).collect();
        let mut parents = Vec::with_capacity(order.len());
        let mut chain = Vec::with_capacity(order.len());
        for &n in &order {
            let up = ancestors(n);
            let k = up.iter().position(|a| index.contains_key(a));
            let mut folded: Vec<usize> = match k {
                Some(k) if n != root => up[..k].to_vec(),
                _ => up.clone(),
            };
            folded.reverse();
            folded.push(n);
            parents.push(if n == root {
                None
            } else {
                k.map(|k| index[&up[k]])
            });
            chain.push(folded);
        }
        let mut names: Vec<String> = order
            .iter()
            .map(|&n| {
                nodes[n]
                    .name()
                    .map_or_else(|| format!("node{n}"), str::to_string)
            })
            .collect();
        // BVH needs distinct names.
        let mut seen: HashMap<String, usize> = HashMap::new();
        for (name, &n) in names.iter_mut().zip(&order) {
            let count = seen.entry(name.clone()).or_default();
            *count += 1;
            if *count > 1 {
                *name = format!("{name}_node{n}");
            }
        }
        Ok(Skeleton {
            rig: Rig {
                names,
                parents,
                base: DMat4::IDENTITY,
            },
            chain,
            warnings,
        })
    }

    /// Whether node `n` is a joint or folded into one.
    fn involves(&self, n: usize) -> bool {
        self.chain.iter().any(|c| c.contains(&n))
    }

    /// Local matrices of every joint at `frames` times `start + k / fps`.
    fn sample(
        &self,
        doc: &gltf::Document,
        samplers: &Samplers,
        start: f64,
        fps: f64,
        frames: usize,
    ) -> Vec<DMat4> {
        let nodes: Vec<gltf::Node<'_>> = doc.nodes().collect();
        let mut out = Vec::with_capacity(frames * self.chain.len());
        for k in 0..frames {
            let t = start + k as f64 / fps;
            for chain in &self.chain {
                let m = chain.iter().fold(DMat4::IDENTITY, |m, &n| {
                    m * node_matrix(&nodes[n], samplers.get(&n), t)
                });
                out.push(m);
            }
        }
        out
    }
}

/// A node's local matrix at `t`: its rest transform with the animated parts replaced.
fn node_matrix(
    node: &gltf::Node<'_>,
    samplers: Option<&[Option<GltfSampler>; 3]>,
    t: f64,
) -> DMat4 {
    let Some(s) = samplers else {
        let m = node.transform().matrix();
        return DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from)));
    };
    let (tr, rot, sc) = node.transform().decomposed();
    let v3 = |v: [f32; 3]| DVec3::new(v[0].into(), v[1].into(), v[2].into());
    let mut translation = v3(tr);
    let mut rotation = DQuat::from_xyzw(rot[0].into(), rot[1].into(), rot[2].into(), rot[3].into());
    let mut scale = v3(sc);
    if let Some(x) = &s[0] {
        translation = x.eval(t).truncate();
    }
    if let Some(x) = &s[1] {
        rotation = DQuat::from_vec4(x.eval(t));
    }
    if let Some(x) = &s[2] {
        scale = x.eval(t).truncate();
    }
    DMat4::from_scale_rotation_translation(scale, rotation.normalize(), translation)
}

/// A take's name: the animation's, or `animationN` for an unnamed one.
fn take_name(anim: &gltf::Animation) -> String {
    anim.name()
        .map_or_else(|| format!("animation{}", anim.index()), str::to_string)
}

/// World matrices of every joint of every take, straight from the node graph: for tests
/// that compare a converted clip against the scene itself.
pub fn world_matrices(path: &Path, fps: f64) -> Result<Vec<(String, Vec<DMat4>)>, String> {
    let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| e.to_string())?;
    let buffers = load_buffers(path, &gltf)?;
    let skeleton = Skeleton::of(&gltf.document)?;
    let mut out = Vec::new();
    for anim in gltf.document.animations() {
        let samplers = read_samplers(&anim, &buffers)?;
        let hi = samplers
            .values()
            .flat_map(|s| s.iter().flatten())
            .filter_map(|s| s.times_s.last().copied())
            .fold(0.0, f64::max);
        let lo = samplers
            .values()
            .flat_map(|s| s.iter().flatten())
            .filter_map(|s| s.times_s.first().copied())
            .fold(f64::INFINITY, f64::min);
        let lo = if lo.is_finite() { lo } else { 0.0 };
        let frames = super::scene::frame_count(lo, hi, fps)?;
        let local = skeleton.sample(&gltf.document, &samplers, lo, fps, frames);
        let world = super::scene::world_matrices(&skeleton.rig, &local);
        out.push((take_name(&anim), world));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_escapes_are_decoded() {
        assert_eq!(percent_decode("Fox%20data.bin"), "Fox data.bin");
        assert_eq!(percent_decode("a%zzb.bin"), "a%zzb.bin");
    }
}

//! Binary FBX (7.x, read with fbxcel's tree): skeleton and animation stacks.
//!
//! - Skeleton: the `Model` objects of type LimbNode, Null or Root, joined by the `OO`
//!   connections (child -> parent). Of several such trees, the one with the most animated
//!   joints, then the most LimbNodes, then the most models, is the skeleton. Models above
//!   its root (of any type) are folded into the root.
//! - A model's local transform is the FBX SDK's
//!   `T * Roff * Rp * Rpre * R * Rpost^-1 * Rp^-1 * Soff * Sp * S * Sp^-1` (Lcl Translation,
//!   RotationOffset, RotationPivot, PreRotation, Lcl Rotation in its RotationOrder,
//!   PostRotation, ScalingOffset, ScalingPivot, Lcl Scaling). Pre- and post-rotations are
//!   XYZ Euler angles; as in the FBX SDK and Blender's importer, they and RotationOrder
//!   apply only where `RotationActive` is set. Property defaults come from the file's
//!   `FbxNode` property template, then the SDK's. InheritType is taken as RSrs (the
//!   default), which is exact for uniform scale.
//! - Units and axes: positions are written in centimetres (file units times
//!   GlobalSettings' UnitScaleFactor, 1 by default) and turned to Y up, Z front, X right
//!   from the file's declared UpAxis / FrontAxis / CoordAxis (with signs). BVH is Y-up by
//!   convention, and the FBX of a Y-up tool is left unchanged by this.
//! - Animation: one take per AnimationStack that animates the skeleton (or a model above
//!   it): its first AnimationLayer's AnimationCurveNodes on `Lcl Translation / Rotation /
//!   Scaling`, each axis (`d|X`, `d|Y`, `d|Z`) an AnimationCurve (KeyTime in KTime,
//!   46186158000 per second; KeyValueFloat; KeyAttrFlags for constant, linear or cubic, see
//!   [`FbxInterp`]) or the curve node's default. Rotation curves are interpolated per Euler
//!   angle, as FBX does. Sampled at `fps` (else GlobalSettings' TimeMode /
//!   CustomFrameRate, else 30) over the stack's LocalStart..LocalStop, or the keys' span
//!   when that is empty.
//! - A file whose `Objects` hold no two such models joined by an `OO` connection (and no
//!   AnimationCurve, whose reading could fail first) is rejected "no skeleton" from a pull
//!   parse that reads only the Model and connection nodes and skips every other node by
//!   its end offset (`no_skeleton`): a static mesh's geometry arrays are never decoded.

use std::collections::{HashMap, HashSet};
use std::io::Cursor;

use fbxcel::low::v7400::AttributeValue;
use fbxcel::tree::any::AnyTree;
use fbxcel::tree::v7400::NodeHandle;
use glam::{DMat3, DMat4, DQuat, DVec3};

use super::curve::{FbxCurve, FbxInterp};
use super::scene::{Rig, motion_from_matrices};
use super::{DEFAULT_FPS, Take};
use crate::rotation::{Axis, euler_to_quat};

/// The take name of a file read at rest.
pub const REST_POSE: &str = "rest pose";

/// KTime ticks per second.
pub const KTIME_PER_SECOND: f64 = 46_186_158_000.0;

const BINARY_MAGIC: &[u8] = b"Kaydara FBX Binary  \0";

const NO_SKELETON: &str = "no skeleton (no two LimbNode, Null or Root models joined)";

/// Whether a binary FBX certainly has no skeleton (module doc), read with the pull parser:
/// the `Model` nodes' id and type and the `C` connections, every other node skipped. False
/// where unsure (an AnimationCurve, no Objects, anything unreadable): the full parse decides.
fn no_skeleton(bytes: &[u8]) -> bool {
    use fbxcel::pull_parser::any::AnyParser;
    use fbxcel::pull_parser::v7400::{Event, Parser, attribute::loaders::DirectLoader};

    /// The next child of the current node: its name and, if it is called `wanted`, its
    /// first four attributes (its own children skipped); None at the parent's end.
    fn next_child(
        p: &mut Parser<Cursor<&[u8]>>,
        wanted: &str,
    ) -> Result<Option<(String, Vec<AttributeValue>)>, ()> {
        let (name, values) = match p.next_event() {
            Ok(Event::StartNode(node)) => {
                let name = node.name().to_string();
                let mut values = Vec::new();
                if name == wanted {
                    let mut attrs = node.attributes();
                    while values.len() < 4 {
                        match attrs.load_next(DirectLoader) {
                            Ok(Some(v)) => values.push(v),
                            _ => break,
                        }
                    }
                }
                (name, values)
            }
            Ok(Event::EndNode) => return Ok(None),
            _ => return Err(()),
        };
        p.skip_current_node().map_err(|_| ())?;
        Ok(Some((name, values)))
    }
    let Ok(AnyParser::V7400(mut p)) = AnyParser::from_seekable_reader(Cursor::new(bytes)) else {
        return false;
    };
    let (mut joints, mut links, mut objects) = (HashSet::new(), Vec::new(), false);
    loop {
        let section = match p.next_event() {
            Ok(Event::StartNode(node)) => match node.name() {
                "Objects" => "Model",
                "Connections" => "C",
                _ => "",
            },
            Ok(Event::EndFbx(_)) => break,
            _ => return false,
        };
        if section.is_empty() {
            if p.skip_current_node().is_err() {
                return false;
            }
            continue;
        }
        objects |= section == "Model";
        loop {
            let (name, a) = match next_child(&mut p, section) {
                Ok(Some(child)) => child,
                Ok(None) => break,
                Err(()) => return false,
            };
            match (name.as_str(), &a[..]) {
                ("AnimationCurve", _) => return false,
                ("Model", [id, _, kind, ..]) => {
                    if let (Some(id), Some("LimbNode" | "Null" | "Root")) =
                        (id.get_i64(), kind.get_string())
                    {
                        joints.insert(id);
                    }
                }
                ("C", [kind, child, parent, ..]) if kind.get_string() == Some("OO") => {
                    links.extend(child.get_i64().zip(parent.get_i64()));
                }
                _ => {}
            }
        }
    }
    objects
        && !links
            .iter()
            .any(|(c, p)| joints.contains(c) && joints.contains(p))
}

/// Reads the takes of a binary FBX file; the error is the reason it cannot be used.
pub fn read(bytes: &[u8], fps: Option<f64>) -> Result<Vec<Take>, String> {
    read_takes(bytes, fps, false)
}

/// [`read`], or with `rest` a file without animation as one still frame of its models'
/// own transforms (a rigged character's bind pose), take `rest pose`.
pub fn read_takes(bytes: &[u8], fps: Option<f64>, rest: bool) -> Result<Vec<Take>, String> {
    if no_skeleton(bytes) {
        return Err(NO_SKELETON.into());
    }
    let scene = Scene::parse(bytes)?;
    let sampled = scene.sample(fps, rest)?;
    Ok(sampled
        .takes
        .into_iter()
        .map(|t| {
            let (motion, mut warnings) =
                motion_from_matrices(&sampled.rig, 1.0 / sampled.fps, &t.local);
            warnings.extend(t.warnings);
            Take {
                name: Some(t.name),
                motion,
                warnings,
                frames_declared: None,
            }
        })
        .collect())
}

/// World matrices of every joint of every take (name, `frames * joints`), straight from
/// the scene graph: for tests that compare a converted clip against the scene itself.
pub fn world_matrices(bytes: &[u8], fps: Option<f64>) -> Result<Vec<(String, Vec<DMat4>)>, String> {
    let sampled = Scene::parse(bytes)?.sample(fps, false)?;
    Ok(sampled
        .takes
        .into_iter()
        .map(|t| (t.name, super::scene::world_matrices(&sampled.rig, &t.local)))
        .collect())
}

/// The skeleton and, per take, its joints' local matrices at every frame.
struct Sampled {
    rig: Rig,
    fps: f64,
    takes: Vec<SampledTake>,
}

struct SampledTake {
    name: String,
    /// `frames * joints`, frame-major.
    local: Vec<DMat4>,
    warnings: Vec<String>,
}

/// The parts of an FBX document the reader uses.
struct Scene {
    models: HashMap<i64, Model>,
    /// Model ids in file order.
    model_order: Vec<i64>,
    /// `OO` parent of each object.
    parent: HashMap<i64, i64>,
    /// `OO` children of each object, in connection order.
    children: HashMap<i64, Vec<i64>>,
    /// `OP` connections: (child, parent, property).
    op: Vec<(i64, i64, String)>,
    stacks: Vec<Stack>,
    layers: HashSet<i64>,
    curve_nodes: HashMap<i64, [f64; 3]>,
    curves: HashMap<i64, FbxCurve>,
    settings: Settings,
}

struct Stack {
    id: i64,
    name: String,
    /// LocalStart, LocalStop in KTime.
    span: Option<(i64, i64)>,
}

#[derive(Clone, Copy)]
struct Settings {
    unit_scale: f64,
    /// Rows: the file axes that become X, Y, Z.
    axes: DMat3,
    fps: Option<f64>,
}

/// A model's static transform properties.
#[derive(Clone, Debug)]
struct Model {
    name: String,
    kind: String,
    t: DVec3,
    r: DVec3,
    s: DVec3,
    pre: DQuat,
    post: DQuat,
    rotation_offset: DVec3,
    rotation_pivot: DVec3,
    scaling_offset: DVec3,
    scaling_pivot: DVec3,
    /// Axes of Lcl Rotation in BVH composition order (FBX eEulerXYZ is Z, Y, X).
    order: [Axis; 3],
}

/// The name part of an FBX object name (`Name\0\x01Class`).
fn object_name(value: Option<&AttributeValue>) -> String {
    let s = value.and_then(AttributeValue::get_string).unwrap_or("");
    s.split("\u{0}\u{1}").next().unwrap_or("").to_string()
}

fn number(v: &AttributeValue) -> Option<f64> {
    match v {
        AttributeValue::F64(x) => Some(*x),
        AttributeValue::F32(x) => Some(f64::from(*x)),
        AttributeValue::I32(x) => Some(f64::from(*x)),
        AttributeValue::I64(x) => Some(*x as f64),
        AttributeValue::I16(x) => Some(f64::from(*x)),
        AttributeValue::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// `Properties70` of a node: name -> values (the attributes after name, type, label,
/// flags).
fn properties(node: NodeHandle<'_>) -> HashMap<String, Vec<AttributeValue>> {
    let mut out = HashMap::new();
    if let Some(p70) = node.first_child_by_name("Properties70") {
        for p in p70.children_by_name("P") {
            let attrs = p.attributes();
            if let Some(name) = attrs.first().and_then(AttributeValue::get_string) {
                out.insert(name.to_string(), attrs.iter().skip(4).cloned().collect());
            }
        }
    }
    out
}

type Props = HashMap<String, Vec<AttributeValue>>;

fn prop_vec3(p: &Props, name: &str, default: DVec3) -> DVec3 {
    match p.get(name) {
        Some(v) if v.len() >= 3 => match (number(&v[0]), number(&v[1]), number(&v[2])) {
            (Some(x), Some(y), Some(z)) => DVec3::new(x, y, z),
            _ => default,
        },
        _ => default,
    }
}

fn prop_f64(p: &Props, name: &str) -> Option<f64> {
    p.get(name).and_then(|v| v.first()).and_then(number)
}

fn prop_i64(p: &Props, name: &str) -> Option<i64> {
    match p.get(name).and_then(|v| v.first()) {
        Some(AttributeValue::I64(x)) => Some(*x),
        Some(v) => number(v).map(|x| x as i64),
        None => None,
    }
}

/// FBX Euler angles (degrees) in an FBX order (0 = eEulerXYZ, ... 5 = eEulerZYX), as a
/// rotation. FBX eEulerXYZ turns about X first, then Y, then Z (fixed axes):
/// `R = Rz Ry Rx`, which is BVH's `Zrotation Yrotation Xrotation`.
fn fbx_euler(angles: DVec3, order: [Axis; 3]) -> DQuat {
    let a: Vec<f64> = order.iter().map(|ax| angles[ax.index()]).collect();
    euler_to_quat(&order, &a)
}

/// BVH composition axes of an FBX RotationOrder value.
fn fbx_order(value: i64) -> [Axis; 3] {
    use Axis::{X, Y, Z};
    match value {
        1 => [Y, Z, X], // eEulerXZY
        2 => [X, Z, Y], // eEulerYZX
        3 => [Z, X, Y], // eEulerYXZ
        4 => [Y, X, Z], // eEulerZXY
        5 => [X, Y, Z], // eEulerZYX
        _ => [Z, Y, X], // eEulerXYZ, and eSphericXYZ read as XYZ
    }
}

/// Frames per second of a GlobalSettings TimeMode (FbxTime::EMode); `None` for the
/// default mode and custom (read CustomFrameRate instead).
fn time_mode_fps(mode: i64) -> Option<f64> {
    Some(match mode {
        1 => 120.0,
        2 => 100.0,
        3 => 60.0,
        4 => 50.0,
        5 => 48.0,
        6 | 7 => 30.0,
        8 | 9 => 30000.0 / 1001.0,
        10 => 25.0,
        11 => 24.0,
        12 => 1000.0,
        13 => 24000.0 / 1001.0,
        15 => 96.0,
        16 => 72.0,
        17 => 60000.0 / 1001.0,
        18 => 120000.0 / 1001.0,
        _ => return None,
    })
}

impl Model {
    fn from_props(name: String, kind: String, p: &Props) -> Model {
        let active = prop_f64(p, "RotationActive").is_some_and(|v| v != 0.0);
        let xyz = fbx_order(0);
        let (pre, post, order) = if active {
            (
                fbx_euler(prop_vec3(p, "PreRotation", DVec3::ZERO), xyz),
                fbx_euler(prop_vec3(p, "PostRotation", DVec3::ZERO), xyz),
                fbx_order(prop_i64(p, "RotationOrder").unwrap_or(0)),
            )
        } else {
            (DQuat::IDENTITY, DQuat::IDENTITY, xyz)
        };
        Model {
            name,
            kind,
            t: prop_vec3(p, "Lcl Translation", DVec3::ZERO),
            r: prop_vec3(p, "Lcl Rotation", DVec3::ZERO),
            s: prop_vec3(p, "Lcl Scaling", DVec3::ONE),
            pre,
            post,
            rotation_offset: prop_vec3(p, "RotationOffset", DVec3::ZERO),
            rotation_pivot: prop_vec3(p, "RotationPivot", DVec3::ZERO),
            scaling_offset: prop_vec3(p, "ScalingOffset", DVec3::ZERO),
            scaling_pivot: prop_vec3(p, "ScalingPivot", DVec3::ZERO),
            order,
        }
    }

    /// The local transform with translation `t`, Euler angles `r` (degrees) and scale `s`.
    fn local(&self, t: DVec3, r: DVec3, s: DVec3) -> DMat4 {
        local_transform(&TransformParts {
            translation: t,
            rotation_offset: self.rotation_offset,
            rotation_pivot: self.rotation_pivot,
            pre: self.pre,
            rotation: fbx_euler(r, self.order),
            post: self.post,
            scaling_offset: self.scaling_offset,
            scaling_pivot: self.scaling_pivot,
            scale: s,
        })
    }
}

/// The pieces of the FBX transform formula.
struct TransformParts {
    translation: DVec3,
    rotation_offset: DVec3,
    rotation_pivot: DVec3,
    pre: DQuat,
    rotation: DQuat,
    post: DQuat,
    scaling_offset: DVec3,
    scaling_pivot: DVec3,
    scale: DVec3,
}

/// `T * Roff * Rp * Rpre * R * Rpost^-1 * Rp^-1 * Soff * Sp * S * Sp^-1`.
fn local_transform(p: &TransformParts) -> DMat4 {
    let t = DMat4::from_translation;
    t(p.translation)
        * t(p.rotation_offset)
        * t(p.rotation_pivot)
        * DMat4::from_quat(p.pre * p.rotation * p.post.inverse())
        * t(-p.rotation_pivot)
        * t(p.scaling_offset)
        * t(p.scaling_pivot)
        * DMat4::from_scale(p.scale)
        * t(-p.scaling_pivot)
}

impl Scene {
    fn parse(bytes: &[u8]) -> Result<Scene, String> {
        if !bytes.starts_with(BINARY_MAGIC) {
            let head = String::from_utf8_lossy(&bytes[..bytes.len().min(4096)]);
            if head.contains("FBXHeaderExtension") || head.trim_start().starts_with(';') {
                return Err("ASCII FBX is not supported; save it as binary FBX".into());
            }
            return Err("not an FBX file (no binary FBX header)".into());
        }
        let tree = match AnyTree::from_seekable_reader(Cursor::new(bytes)) {
            Ok(AnyTree::V7400(_, tree, _)) => tree,
            Ok(_) => return Err("unsupported FBX version".into()),
            Err(e) => {
                let text = e.to_string();
                if text.contains("type code: 99") {
                    return Err("FBX property of attribute type 'c' (code 99, written by \
                         some old exporters) is not readable; re-export the file as binary FBX \
                         7.4 or later"
                        .into());
                }
                return Err(format!("FBX parse error: {text}"));
            }
        };
        let root = tree.root();
        let mut scene = Scene {
            models: HashMap::new(),
            model_order: Vec::new(),
            parent: HashMap::new(),
            children: HashMap::new(),
            op: Vec::new(),
            stacks: Vec::new(),
            layers: HashSet::new(),
            curve_nodes: HashMap::new(),
            curves: HashMap::new(),
            settings: settings(root.first_child_by_name("GlobalSettings")),
        };
        let template = model_template(root);
        let objects = root
            .first_child_by_name("Objects")
            .ok_or("no Objects section")?;
        for obj in objects.children() {
            let attrs = obj.attributes();
            let Some(id) = attrs.first().and_then(AttributeValue::get_i64) else {
                continue;
            };
            let name = object_name(attrs.get(1));
            match obj.name() {
                "Model" => {
                    let kind = attrs
                        .get(2)
                        .and_then(AttributeValue::get_string)
                        .unwrap_or("")
                        .to_string();
                    let mut p = template.clone();
                    p.extend(properties(obj));
                    scene.models.insert(id, Model::from_props(name, kind, &p));
                    scene.model_order.push(id);
                }
                "AnimationStack" => {
                    let p = properties(obj);
                    let span = prop_i64(&p, "LocalStart").zip(prop_i64(&p, "LocalStop"));
                    scene.stacks.push(Stack { id, name, span });
                }
                "AnimationLayer" => {
                    scene.layers.insert(id);
                }
                "AnimationCurveNode" => {
                    let p = properties(obj);
                    let d = ["d|X", "d|Y", "d|Z"].map(|k| prop_f64(&p, k).unwrap_or(0.0));
                    scene.curve_nodes.insert(id, d);
                }
                "AnimationCurve" => {
                    scene.curves.insert(id, read_curve(obj)?);
                }
                _ => {}
            }
        }
        if let Some(conns) = root.first_child_by_name("Connections") {
            for c in conns.children_by_name("C") {
                let a = c.attributes();
                let kind = a.first().and_then(AttributeValue::get_string).unwrap_or("");
                let child = a.get(1).and_then(AttributeValue::get_i64);
                let parent = a.get(2).and_then(AttributeValue::get_i64);
                let (Some(child), Some(parent)) = (child, parent) else {
                    continue;
                };
                match kind {
                    "OO" => {
                        scene.parent.entry(child).or_insert(parent);
                        scene.children.entry(parent).or_default().push(child);
                    }
                    "OP" => {
                        let prop = a.get(3).and_then(AttributeValue::get_string).unwrap_or("");
                        scene.op.push((child, parent, prop.to_string()));
                    }
                    _ => {}
                }
            }
        }
        Ok(scene)
    }

    /// The skeleton: model ids, parents first (see the module doc).
    fn skeleton(&self, animated: &HashSet<i64>) -> Result<Vec<i64>, String> {
        let is_joint = |id: &i64| {
            self.models
                .get(id)
                .is_some_and(|m| matches!(m.kind.as_str(), "LimbNode" | "Null" | "Root"))
        };
        let roots: Vec<i64> = self
            .model_order
            .iter()
            .copied()
            .filter(|id| is_joint(id) && !self.parent.get(id).is_some_and(is_joint))
            .collect();
        let mut best: Option<((usize, usize, usize), Vec<i64>)> = None;
        for root in roots {
            let mut order = Vec::new();
            let mut stack = vec![root];
            while let Some(id) = stack.pop() {
                order.push(id);
                if let Some(kids) = self.children.get(&id) {
                    stack.extend(kids.iter().rev().copied().filter(is_joint));
                }
            }
            let key = (
                order.iter().filter(|id| animated.contains(id)).count(),
                order
                    .iter()
                    .filter(|id| self.models[id].kind == "LimbNode")
                    .count(),
                order.len(),
            );
            if best.as_ref().is_none_or(|(k, _)| key > *k) {
                best = Some((key, order));
            }
        }
        match best {
            Some((_, order)) if order.len() >= 2 => Ok(order),
            _ => Err(NO_SKELETON.into()),
        }
    }

    /// Curves of one layer: model id -> [T, R, S] -> per axis (curve or default).
    fn layer_channels(&self, layer: i64) -> HashMap<i64, [Option<[Channel<'_>; 3]>; 3]> {
        let mut out: HashMap<i64, [Option<[Channel<'_>; 3]>; 3]> = HashMap::new();
        let nodes: HashSet<i64> = self
            .children
            .get(&layer)
            .map(|c| c.iter().copied().collect())
            .unwrap_or_default();
        for (node, model, prop) in &self.op {
            if !nodes.contains(node) || !self.models.contains_key(model) {
                continue;
            }
            let slot = match prop.as_str() {
                "Lcl Translation" => 0,
                "Lcl Rotation" => 1,
                "Lcl Scaling" => 2,
                _ => continue,
            };
            let defaults = self.curve_nodes.get(node).copied().unwrap_or([0.0; 3]);
            let mut axes = defaults.map(Channel::Default);
            for (curve, parent, axis) in &self.op {
                if parent != node {
                    continue;
                }
                let i = match axis.as_str() {
                    "d|X" => 0,
                    "d|Y" => 1,
                    "d|Z" => 2,
                    _ => continue,
                };
                if let Some(c) = self.curves.get(curve) {
                    axes[i] = Channel::Curve(c);
                }
            }
            out.entry(*model).or_insert([None, None, None])[slot] = Some(axes);
        }
        out
    }

    fn sample(&self, fps: Option<f64>, rest: bool) -> Result<Sampled, String> {
        let fps = fps.or(self.settings.fps).unwrap_or(DEFAULT_FPS);
        // Per stack: its first layer's channels.
        let mut per_stack = Vec::new();
        let mut animated = HashSet::new();
        for stack in &self.stacks {
            let layers: Vec<i64> = self
                .children
                .get(&stack.id)
                .map(|c| {
                    c.iter()
                        .copied()
                        .filter(|id| self.layers.contains(id))
                        .collect()
                })
                .unwrap_or_default();
            let Some(&first) = layers.first() else {
                continue;
            };
            let channels = self.layer_channels(first);
            animated.extend(channels.keys().copied());
            per_stack.push((stack, layers.len(), channels));
        }
        let joints = self.skeleton(&animated)?;
        let index: HashMap<i64, usize> =
            joints.iter().enumerate().map(|(i, id)| (*id, i)).collect();
        let mut above = Vec::new();
        let mut up = self.parent.get(&joints[0]).copied();
        while let Some(id) = up.filter(|id| self.models.contains_key(id)) {
            above.push(id);
            up = self.parent.get(&id).copied();
        }
        above.reverse();
        let s = self.settings;
        let rig = Rig {
            names: joints
                .iter()
                .map(|id| self.models[id].name.clone())
                .collect(),
            parents: joints
                .iter()
                .map(|id| self.parent.get(id).and_then(|p| index.get(p)).copied())
                .collect(),
            base: DMat4::from_mat3(s.axes) * DMat4::from_scale(DVec3::splat(s.unit_scale)),
        };
        let mut takes = Vec::new();
        for (stack, layer_count, channels) in per_stack {
            let relevant: Vec<&FbxCurve> = joints
                .iter()
                .chain(&above)
                .filter_map(|id| channels.get(id))
                .flat_map(|c| c.iter().flatten().flatten())
                .filter_map(|c| match c {
                    Channel::Curve(c) => Some(*c),
                    Channel::Default(_) => None,
                })
                .collect();
            if relevant.is_empty() {
                continue;
            }
            let (start, stop) = match stack.span {
                Some((a, b)) if b > a => (a as f64 / KTIME_PER_SECOND, b as f64 / KTIME_PER_SECOND),
                _ => {
                    let times = relevant.iter().flat_map(|c| c.times_s.iter().copied());
                    let (lo, hi) = times.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
                        (lo.min(t), hi.max(t))
                    });
                    if lo.is_finite() { (lo, hi) } else { (0.0, 0.0) }
                }
            };
            let frames = super::scene::frame_count(start, stop, fps)?;
            let n = joints.len();
            let mut local = Vec::with_capacity(frames * n);
            for k in 0..frames {
                let time = start + k as f64 / fps;
                let eval = |id: &i64| self.evaluate(*id, channels.get(id), time);
                let mut root = DMat4::IDENTITY;
                for id in &above {
                    root *= eval(id);
                }
                for (j, id) in joints.iter().enumerate() {
                    local.push(if j == 0 { root * eval(id) } else { eval(id) });
                }
            }
            let mut warnings = Vec::new();
            if layer_count > 1 {
                warnings.push(format!(
                    "stack {}: {layer_count} animation layers; only the first is used",
                    stack.name
                ));
            }
            takes.push(SampledTake {
                name: stack.name.clone(),
                local,
                warnings,
            });
        }
        if takes.is_empty() && rest {
            let mut root = DMat4::IDENTITY;
            for id in &above {
                root *= self.evaluate(*id, None, 0.0);
            }
            let eval = |(j, id): (usize, &i64)| {
                let m = self.evaluate(*id, None, 0.0);
                if j == 0 { root * m } else { m }
            };
            takes.push(SampledTake {
                name: REST_POSE.into(),
                local: joints.iter().enumerate().map(eval).collect(),
                warnings: vec!["no animation: one frame of the rest (bind) pose".into()],
            });
        }
        if takes.is_empty() {
            return Err("no animation".into());
        }
        Ok(Sampled { rig, fps, takes })
    }

    /// Model `id`'s local transform at `time` seconds.
    fn evaluate(
        &self,
        id: i64,
        channels: Option<&[Option<[Channel<'_>; 3]>; 3]>,
        time: f64,
    ) -> DMat4 {
        let m = &self.models[&id];
        let value = |slot: usize, rest: DVec3| match channels.and_then(|c| c[slot].as_ref()) {
            None => rest,
            Some(axes) => DVec3::from(axes.map(|a| match a {
                Channel::Curve(c) => c.eval(time),
                Channel::Default(v) => v,
            })),
        };
        m.local(value(0, m.t), value(1, m.r), value(2, m.s))
    }
}

/// One axis of an animated property: a curve, or the curve node's constant default.
#[derive(Clone, Copy)]
enum Channel<'a> {
    Curve(&'a FbxCurve),
    Default(f64),
}

fn read_curve(node: NodeHandle<'_>) -> Result<FbxCurve, String> {
    let child = |name: &str| {
        node.first_child_by_name(name)
            .and_then(|c| c.attributes().first().cloned())
    };
    let times: Vec<f64> = match child("KeyTime") {
        Some(AttributeValue::ArrI64(v)) => v.iter().map(|t| *t as f64 / KTIME_PER_SECOND).collect(),
        _ => Vec::new(),
    };
    let values: Vec<f64> = match child("KeyValueFloat") {
        Some(AttributeValue::ArrF32(v)) => v.iter().map(|x| f64::from(*x)).collect(),
        Some(AttributeValue::ArrF64(v)) => v,
        _ => Vec::new(),
    };
    if times.len() != values.len() {
        return Err(format!(
            "AnimationCurve {}: {} key times but {} values",
            object_name(node.attributes().get(1)),
            times.len(),
            values.len()
        ));
    }
    let flags: Vec<i32> = match child("KeyAttrFlags") {
        Some(AttributeValue::ArrI32(v)) => v,
        _ => Vec::new(),
    };
    let data: Vec<f64> = match child("KeyAttrDataFloat") {
        Some(AttributeValue::ArrF32(v)) => v.iter().map(|x| f64::from(*x)).collect(),
        _ => Vec::new(),
    };
    let counts: Vec<i32> = match child("KeyAttrRefCount") {
        Some(AttributeValue::ArrI32(v)) => v,
        _ => Vec::new(),
    };
    // Attribute i applies to the next counts[i] keys.
    let mut interp = Vec::with_capacity(times.len());
    for (i, &f) in flags.iter().enumerate() {
        let d = [
            data.get(4 * i).copied().unwrap_or(0.0),
            data.get(4 * i + 1).copied().unwrap_or(0.0),
        ];
        let count = counts.get(i).copied().unwrap_or(1).max(0) as usize;
        interp.extend(std::iter::repeat_n(FbxInterp::from_flags(f, d), count));
    }
    interp.resize(
        times.len(),
        interp.last().copied().unwrap_or(FbxInterp::Linear),
    );
    Ok(FbxCurve {
        times_s: times,
        values,
        interp,
    })
}

/// The `FbxNode` property template of Definitions (defaults for every Model).
fn model_template(root: NodeHandle<'_>) -> Props {
    let Some(defs) = root.first_child_by_name("Definitions") else {
        return Props::new();
    };
    for ot in defs.children_by_name("ObjectType") {
        if ot.attributes().first().and_then(AttributeValue::get_string) != Some("Model") {
            continue;
        }
        for t in ot.children_by_name("PropertyTemplate") {
            if t.attributes().first().and_then(AttributeValue::get_string) == Some("FbxNode") {
                return properties(t);
            }
        }
    }
    Props::new()
}

fn settings(node: Option<NodeHandle<'_>>) -> Settings {
    let p = node.map(properties).unwrap_or_default();
    let axis = |name: &str, sign: &str, default: i64| {
        let a = prop_i64(&p, name).unwrap_or(default).clamp(0, 2) as usize;
        let s = if prop_i64(&p, sign).unwrap_or(1) < 0 {
            -1.0
        } else {
            1.0
        };
        let mut v = DVec3::ZERO;
        v[a] = s;
        v
    };
    let (x, y, z) = (
        axis("CoordAxis", "CoordAxisSign", 0),
        axis("UpAxis", "UpAxisSign", 1),
        axis("FrontAxis", "FrontAxisSign", 2),
    );
    // Rows x, y, z: new X = x . v, and so on. A degenerate declaration is ignored.
    let mut axes = DMat3::from_cols(x, y, z).transpose();
    if axes.determinant().abs() < 0.5 {
        axes = DMat3::IDENTITY;
    }
    let fps = match prop_i64(&p, "TimeMode") {
        Some(14) => prop_f64(&p, "CustomFrameRate").filter(|f| *f > 0.0),
        Some(mode) => time_mode_fps(mode),
        None => None,
    };
    Settings {
        unit_scale: prop_f64(&p, "UnitScaleFactor")
            .filter(|s| *s > 0.0)
            .unwrap_or(1.0),
        axes,
        fps,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_without_animation_is_read_at_rest_when_asked() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/samples/blender_cmu_02_01.fbx");
        let bytes = std::fs::read(path).unwrap();
        let mut scene = Scene::parse(&bytes).unwrap();
        let animated = scene.sample(None, false).unwrap();
        scene.stacks.clear();
        assert_eq!(
            scene.sample(None, false).err().as_deref(),
            Some("no animation")
        );
        let rest = scene.sample(None, true).unwrap();
        assert_eq!(rest.rig.names, animated.rig.names);
        assert_eq!(rest.takes.len(), 1);
        assert_eq!(rest.takes[0].name, REST_POSE);
        assert_eq!(rest.takes[0].local.len(), rest.rig.names.len());
    }

    #[test]
    fn fbx_euler_xyz_turns_about_x_first() {
        let q = fbx_euler(DVec3::new(90.0, 90.0, 0.0), fbx_order(0));
        // X first: y -> z; then Y: z -> x.
        let v = q * DVec3::Y;
        assert!(v.distance(DVec3::X) < 1e-12, "{v}");
        let q = fbx_euler(DVec3::new(90.0, 90.0, 0.0), fbx_order(5)); // ZYX: Y first
        let v = q * DVec3::Y;
        assert!(v.distance(DVec3::Z) < 1e-12, "{v}");
    }

    #[test]
    fn transform_order_with_pivots_and_pre_post_rotation() {
        let rz = |deg: f64| DQuat::from_rotation_z(deg.to_radians());
        let p = TransformParts {
            translation: DVec3::new(10.0, 0.0, 0.0),
            rotation_offset: DVec3::new(0.0, 1.0, 0.0),
            rotation_pivot: DVec3::new(1.0, 0.0, 0.0),
            pre: rz(90.0),
            rotation: rz(90.0),
            post: rz(90.0),
            scaling_offset: DVec3::new(0.0, 0.0, 5.0),
            scaling_pivot: DVec3::new(0.0, 0.0, 1.0),
            scale: DVec3::splat(2.0),
        };
        let l = local_transform(&p);
        // Rpre R Rpost^-1 = Rz(90). The origin: Sp^-1 -> (0,0,-1); S -> (0,0,-2);
        // Sp -> (0,0,-1); Soff -> (0,0,4); Rp^-1 -> (-1,0,4); Rz(90) -> (0,-1,4);
        // Rp -> (1,-1,4); Roff -> (1,0,4); T -> (11,0,4).
        assert!(l.w_axis.truncate().distance(DVec3::new(11.0, 0.0, 4.0)) < 1e-12);
        let m3 = DMat3::from_mat4(l);
        assert!((m3 - DMat3::from_quat(rz(90.0)) * 2.0).abs_diff_eq(DMat3::ZERO, 1e-12));
        // A point: (1, 0, 1) -> Sp^-1 (1,0,0) -> S (2,0,0) -> Sp (2,0,1) -> Soff (2,0,6)
        // -> Rp^-1 (1,0,6) -> Rz(90) (0,1,6) -> Rp (1,1,6) -> Roff (1,2,6) -> T (11,2,6).
        let v = l.transform_point3(DVec3::new(1.0, 0.0, 1.0));
        assert!(v.distance(DVec3::new(11.0, 2.0, 6.0)) < 1e-12, "{v}");
    }

    #[test]
    fn ascii_fbx_is_refused_with_the_reason() {
        let err = read(b"; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n", None).unwrap_err();
        assert_eq!(err, "ASCII FBX is not supported; save it as binary FBX");
    }

    #[test]
    fn z_up_files_are_turned_y_up() {
        let s = Settings {
            unit_scale: 1.0,
            axes: DMat3::from_cols(DVec3::X, DVec3::Z, -DVec3::Y).transpose(),
            fps: None,
        };
        // Z up (0, 0, 1) becomes Y up.
        assert!((s.axes * DVec3::Z).distance(DVec3::Y) < 1e-12);
        assert!((s.axes.determinant() - 1.0).abs() < 1e-12);
    }
}

//! The GLB writer: a motion as a binary glTF 2.0 file (a node hierarchy, a skin and one
//! animation), for Blender, game engines and three.js.
//!
//! - Nodes: one per joint, named as the joint, its rest offset as translation, its child
//!   joints as children; each End Site is a child node outside the skin, named
//!   `JOINT_end`, so that viewers draw the last bones. The scene's one root is the root
//!   joint.
//! - Skin: the joint nodes, with the inverse bind matrices of the rest pose (every rotation
//!   the identity, so each is the translation by minus the joint's rest world position).
//! - Animation (when the motion has frames): at the frame times, LINEAR, a rotation channel
//!   per joint (its local rotations, each key in the hemisphere of the one before) and a
//!   translation channel per joint with position channels (its local translations, as
//!   CONTRACTS.md "BVH semantics" defines them: a position channel replaces that component
//!   of the offset).
//!
//! Values are float32, as glTF stores them. uvu's glTF reader gives back the same world
//! positions at the frame times (tests/glb.rs).

use glam::DVec3;
use serde_json::{Value, json};

use crate::motion::Motion;

/// The binary chunk being built, and the buffer views and accessors into it.
#[derive(Default)]
struct Bin {
    bytes: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    /// Adds `values` (`count` elements of glTF type `kind`, e.g. "VEC4") as float32; with
    /// `bounds`, the accessor has the `min` and `max` that animation inputs need.
    fn add(&mut self, values: &[f32], kind: &str, bounds: bool) -> usize {
        let width = match kind {
            "SCALAR" => 1,
            "VEC3" => 3,
            "VEC4" => 4,
            _ => 16,
        };
        let offset = self.bytes.len();
        self.bytes
            .extend(values.iter().flat_map(|v| v.to_le_bytes()));
        self.views.push(json!({
            "buffer": 0,
            "byteOffset": offset,
            "byteLength": values.len() * 4,
        }));
        let mut accessor = json!({
            "bufferView": self.views.len() - 1,
            "componentType": 5126,
            "count": values.len() / width,
            "type": kind,
        });
        if bounds {
            let column = |k: usize| values.iter().skip(k).step_by(width).copied();
            let min: Vec<f32> = (0..width)
                .map(|k| column(k).fold(f32::INFINITY, f32::min))
                .collect();
            let max: Vec<f32> = (0..width)
                .map(|k| column(k).fold(f32::NEG_INFINITY, f32::max))
                .collect();
            accessor["min"] = json!(min);
            accessor["max"] = json!(max);
        }
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }
}

/// `motion` as a GLB file; `take` names its animation (default "motion"). The error: a
/// motion too long for the format (a GLB is under 4 GiB).
pub fn to_glb(motion: &Motion, take: Option<&str>) -> Result<Vec<u8>, String> {
    let s = &motion.skeleton;
    let n = s.len();
    let mut world = vec![DVec3::ZERO; n];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for j in 0..n {
        if let Some(p) = s.parents[j] {
            world[j] = world[p] + s.offsets[j];
            children[p].push(j);
        }
    }
    let mut nodes: Vec<Value> = (0..n)
        .map(|j| json!({"name": s.names[j], "translation": s.offsets[j].to_array()}))
        .collect();
    for e in &s.end_sites {
        children[e.parent].push(nodes.len());
        let name = format!("{}_end", s.names[e.parent]);
        nodes.push(json!({"name": name, "translation": e.offset.to_array()}));
    }
    for (j, c) in children.iter().enumerate() {
        if !c.is_empty() {
            nodes[j]["children"] = json!(c);
        }
    }

    let mut bin = Bin::default();
    let inverse_bind: Vec<f32> = world
        .iter()
        .flat_map(|w| {
            let mut m = [0.0_f32; 16];
            (m[0], m[5], m[10], m[15]) = (1.0, 1.0, 1.0, 1.0);
            (m[12], m[13], m[14]) = (-w.x as f32, -w.y as f32, -w.z as f32);
            m
        })
        .collect();
    let ibm = bin.add(&inverse_bind, "MAT4", false);
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": concat!("uvu ", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "skins": [{"joints": (0..n).collect::<Vec<_>>(), "inverseBindMatrices": ibm, "skeleton": 0}],
    });
    if motion.frames > 0 {
        doc["animations"] = json!([animation(motion, take, &mut bin)]);
    }
    doc["nodes"] = json!(nodes);
    doc["buffers"] = json!([{"byteLength": bin.bytes.len()}]);
    doc["bufferViews"] = json!(bin.views);
    doc["accessors"] = json!(bin.accessors);
    container(&doc, bin.bytes)
}

/// The one animation: a rotation channel per joint, a translation channel per joint with
/// position channels.
fn animation(motion: &Motion, take: Option<&str>, bin: &mut Bin) -> Value {
    let s = &motion.skeleton;
    let n = s.len();
    let times: Vec<f32> = (0..motion.frames)
        .map(|t| (t as f64 * motion.frame_time_s) as f32)
        .collect();
    let input = bin.add(&times, "SCALAR", true);
    let rotations = motion.local_rotations();
    let translations = motion.local_translations();
    let (mut samplers, mut channels) = (Vec::new(), Vec::new());
    let mut channel = |node: usize, path: &str, output: usize| {
        channels.push(json!({"sampler": samplers.len(), "target": {"node": node, "path": path}}));
        samplers.push(json!({"input": input, "output": output, "interpolation": "LINEAR"}));
    };
    for j in 0..n {
        let mut previous = glam::DQuat::IDENTITY;
        let keys: Vec<f32> = (0..motion.frames)
            .flat_map(|t| {
                let q = rotations[t * n + j].normalize();
                previous = if q.dot(previous) < 0.0 { -q } else { q };
                previous.to_array().map(|v| v as f32)
            })
            .collect();
        channel(j, "rotation", bin.add(&keys, "VEC4", false));
        if s.has_position_channels(j) {
            let keys: Vec<f32> = (0..motion.frames)
                .flat_map(|t| translations[t * n + j].to_array().map(|v| v as f32))
                .collect();
            channel(j, "translation", bin.add(&keys, "VEC3", false));
        }
    }
    json!({"name": take.unwrap_or("motion"), "samplers": samplers, "channels": channels})
}

/// The GLB container: header, the JSON chunk (padded with spaces), the BIN chunk (padded
/// with zeros).
fn container(doc: &Value, mut bin: Vec<u8>) -> Result<Vec<u8>, String> {
    let mut text = doc.to_string().into_bytes();
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    let word = |v: usize| {
        u32::try_from(v)
            .expect("a GLB is under 4 GiB")
            .to_le_bytes()
    };
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend(word(total));
    out.extend(word(text.len()));
    out.extend(b"JSON");
    out.extend(text);
    out.extend(word(bin.len()));
    out.extend(b"BIN\0");
    out.extend(bin);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::to_glb;
    use crate::ingest::{bvh, read_bytes};

    #[test]
    fn a_bvh_reads_back_from_its_glb_to_the_same_world_positions() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let bytes = std::fs::read(root.join("samples/cmu_02_01_walk.bvh")).unwrap();
        let m = bvh::read(&bytes).unwrap().motion;
        let glb = to_glb(&m, Some("walk")).unwrap();
        let takes = read_bytes(Path::new("walk.glb"), &glb, Some(m.fps())).unwrap();
        assert_eq!(takes.len(), 1);
        assert_eq!(takes[0].name.as_deref(), Some("walk"));
        let back = &takes[0].motion;
        assert_eq!(back.skeleton.names, m.skeleton.names);
        assert_eq!(back.frames, m.frames);
        let (_, want) = m.world();
        let (_, got) = back.world();
        let worst = want
            .iter()
            .zip(&got)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f64::max);
        assert!(worst < 1e-5 * m.skeleton.diameter(), "{worst}");
    }
}

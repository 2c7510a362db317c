//! Augmentation: new clips that keep a clip's motion exact in world space.
//!
//! - [`rest_pose()`]: the pose at a frame becomes the rest pose (paper eqs. 1-4);
//! - [`mirror()`]: the motion mirrored across the sagittal plane, by canonical names;
//! - [`topology`]: another skeleton (a leaf chain dropped, a bone split, siblings
//!   reordered) with the shared joints where they were.
//!
//! [`variants`] makes a clip's variants; `dataset::augment` a whole dataset folder: the same four
//! files as a build, holding the augmented clips only, each with `augmented_from` (the
//! source clip id) and `augmentation` (JSON: the kind and its parameters; topology pairs
//! carry `source_joints`, each new joint's index in the source skeleton or null), and ids
//! `SOURCE_ID+KIND#N`. Every choice is drawn from the seed and the clip id, so the output
//! is the same for the same seed, whatever the thread count.

pub mod mirror;
pub mod rest_pose;
pub mod topology;

use serde_json::json;
use sha2::{Digest, Sha256};

use crate::clean::Clip;

pub use mirror::mirror;
pub use rest_pose::rest_pose;
pub use topology::{drop_leaf_chain, reorder_siblings, split_bone};

/// World axis names.
const AXES: [&str; 3] = ["x", "y", "z"];

/// What to make of each clip.
#[derive(Clone, Debug)]
pub struct AugmentOptions {
    /// Rest-pose variants per clip.
    pub rest_pose: usize,
    /// One mirrored copy per clip.
    pub mirror: bool,
    /// Topology variants per clip.
    pub topology: usize,
    pub seed: u64,
}

/// One augmented clip.
#[derive(Clone, Debug)]
pub struct Variant {
    /// `rest_pose`, `mirror` or `topology`.
    pub kind: &'static str,
    /// The variant's number among its kind.
    pub n: usize,
    pub clip: Clip,
    /// The kind and its parameters, as written to the `augmentation` column.
    pub augmentation: serde_json::Value,
}

/// A number drawn from the seed and a key: the first 8 bytes of sha256("SEED:KEY").
#[must_use]
pub fn draw(seed: u64, key: &str) -> u64 {
    let d = Sha256::digest(format!("{seed}:{key}").as_bytes());
    u64::from_le_bytes(d[..8].try_into().expect("8 bytes"))
}

/// A clip's variants, and for each kind that could not be made, why (kind, reason).
#[must_use]
pub fn variants(
    clip: &Clip,
    id: &str,
    opts: &AugmentOptions,
) -> (Vec<Variant>, Vec<(String, String)>) {
    let seed = opts.seed;
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    for n in 0..opts.rest_pose {
        let t0 = (draw(seed, &format!("{id}+rest_pose#{n}")) % clip.frames as u64) as usize;
        out.push(Variant {
            kind: "rest_pose",
            n,
            clip: rest_pose(clip, t0),
            augmentation: json!({"kind": "rest_pose", "t0": t0, "seed": seed}),
        });
    }
    if opts.mirror {
        match mirror(clip) {
            Ok(m) => out.push(Variant {
                kind: "mirror",
                n: 0,
                clip: m.clip,
                augmentation: json!({
                    "kind": "mirror",
                    "axis": AXES[m.axis],
                    "counterparts": m.counterparts,
                    "seed": seed,
                }),
            }),
            Err(why) => skipped.push(("mirror".to_string(), why)),
        }
    }
    for n in 0..opts.topology {
        match perturb(clip, &format!("{id}+topology#{n}"), seed) {
            Ok((p, mut augmentation)) => {
                augmentation["source_joints"] = json!(p.source_joints);
                augmentation["seed"] = json!(seed);
                out.push(Variant {
                    kind: "topology",
                    n,
                    clip: p.clip,
                    augmentation,
                });
            }
            Err(why) => skipped.push(("topology".to_string(), why)),
        }
    }
    (out, skipped)
}

/// One topology operation drawn from the key: the first of drop / split / reorder (in
/// turn from a drawn start) that the skeleton allows, with drawn parameters.
fn perturb(
    clip: &Clip,
    key: &str,
    seed: u64,
) -> Result<(topology::Perturbed, serde_json::Value), String> {
    let pick = |what: &str, n: usize| (draw(seed, &format!("{key}:{what}")) % n as u64) as usize;
    let n = clip.joints();
    let children = clip.children();
    let first = pick("op", 3);
    for op in (0..3).map(|i| (first + i) % 3) {
        match op {
            0 if n > 2 => {
                let leaves: Vec<usize> = (1..n).filter(|&j| children[j].is_empty()).collect();
                if leaves.is_empty() {
                    continue;
                }
                let leaf = leaves[pick("joint", leaves.len())];
                let longest = (1..n)
                    .take_while(|&k| topology::leaf_chain(clip, leaf, k).is_some())
                    .last()
                    .unwrap_or(1)
                    .min(n - 2);
                let k = 1 + pick("length", longest);
                let p = drop_leaf_chain(clip, leaf, k)?;
                let meta = json!({"kind": "topology", "op": "drop_leaf_chain",
                    "joint": clip.names[leaf], "length": k});
                return Ok((p, meta));
            }
            1 => {
                let bones: Vec<usize> =
                    (1..n).filter(|&j| clip.offsets[j].length() > 0.0).collect();
                if bones.is_empty() {
                    continue;
                }
                let child = bones[pick("joint", bones.len())];
                let alpha = 0.25 + 0.5 * pick("alpha", 1000) as f64 / 1000.0;
                let p = split_bone(clip, child, alpha)?;
                let meta = json!({"kind": "topology", "op": "split_bone",
                    "joint": clip.names[child], "alpha": alpha});
                return Ok((p, meta));
            }
            2 => {
                let forks: Vec<usize> = (0..n).filter(|&j| children[j].len() >= 2).collect();
                if forks.is_empty() {
                    continue;
                }
                let joint = forks[pick("joint", forks.len())];
                let by = 1 + pick("by", children[joint].len() - 1);
                let p = reorder_siblings(clip, joint, by)?;
                let meta = json!({"kind": "topology", "op": "reorder_siblings",
                    "joint": clip.names[joint], "by": by});
                return Ok((p, meta));
            }
            _ => {}
        }
    }
    Err(format!(
        "no topology operation applies to a skeleton of {n} joints"
    ))
}

#[cfg(test)]
pub(crate) mod tests {
    use glam::{DQuat, DVec3, EulerRot};

    use crate::clean::Clip;
    use crate::motion::Motion;
    use crate::skeleton::{Channel, EndSite, Skeleton};

    /// Hips > Spine, Hips > LeftLeg > LeftFoot, Hips > RightLeg > RightFoot (nearly
    /// symmetric across x), every joint turning, the root moving.
    pub(crate) fn legs_clip() -> Clip {
        let names = [
            "Hips",
            "Spine",
            "LeftLeg",
            "LeftFoot",
            "RightLeg",
            "RightFoot",
        ];
        let rot = || [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation].to_vec();
        let skeleton = Skeleton {
            names: names.map(String::from).to_vec(),
            parents: vec![None, Some(0), Some(0), Some(2), Some(0), Some(4)],
            offsets: vec![
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::new(0.0, 0.4, 0.01),
                DVec3::new(0.15, -0.05, 0.0),
                DVec3::new(0.0, -0.5, 0.02),
                DVec3::new(-0.14, -0.05, 0.01),
                DVec3::new(0.0, -0.52, 0.0),
            ],
            channels: vec![rot(); 6],
            end_sites: [(1, 0.2), (3, 0.1), (5, 0.11)]
                .map(|(parent, z)| EndSite {
                    parent,
                    offset: DVec3::new(0.0, 0.0, z),
                })
                .to_vec(),
        };
        let frames = 7;
        let roots: Vec<DVec3> = (0..frames)
            .map(|t| DVec3::new(0.1 * t as f64, 1.0, -0.05 * t as f64))
            .collect();
        let rotations: Vec<DQuat> = (0..frames * 6)
            .map(|i| {
                let x = i as f64;
                DQuat::from_euler(EulerRot::ZXY, 0.3 * x.sin(), 0.7 * (1.3 * x).cos(), 0.2 * x)
            })
            .collect();
        Clip::from_motion(&Motion::from_rotations(
            skeleton,
            1.0 / 30.0,
            &roots,
            &rotations,
        ))
    }
}

//! The clip that passes work on.

use glam::{DQuat, DVec3};

use crate::features::{Theta, rotations_from_theta};
use crate::kinematics;
use crate::motion::Motion;
use crate::rotation::EulerOrder;
use crate::skeleton::{Channel, EndSite, Skeleton};

/// A motion during cleaning: the hierarchy and, per frame, every joint's local rotation
/// and translation (frame-major `frames * joints`; translations are the offset where a
/// joint has no position channel).
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    /// Joint names as in the raw file.
    pub names: Vec<String>,
    /// Canonical names (the raw names until the `names` pass).
    pub canonical: Vec<String>,
    /// How many joints the `names` pass could not map.
    pub unmapped: Vec<usize>,
    pub parents: Vec<Option<usize>>,
    /// Rest offsets (the root's as written; others equal their constant translation).
    pub offsets: Vec<DVec3>,
    /// Each joint's Euler order for writing BVH (its raw order where it had three axes).
    pub orders: Vec<EulerOrder>,
    pub end_sites: Vec<EndSite>,
    /// Joints whose translation may vary (those with position channels, the root first).
    pub moving: Vec<bool>,
    pub frame_time_s: f64,
    pub frames: usize,
    pub rotations: Vec<DQuat>,
    pub translations: Vec<DVec3>,
    /// The raw frame of clip frame 0.
    pub raw_start_frame: usize,
    /// Raw frames per clip frame (1 until resampling; m when every m-th frame is taken).
    pub raw_step: f64,
    /// What `scale` divided by, in raw file units (1 before).
    pub diameter_raw: f64,
    /// The passes applied, in order.
    pub passes: Vec<String>,
    /// Each joint's world rotation from the file's rest pose to this clip's (set by
    /// `canonical_rest`; empty where the rest pose is the file's).
    pub rest_turns: Vec<DQuat>,
}

impl Clip {
    /// A clip of a whole motion.
    #[must_use]
    pub fn from_motion(m: &Motion) -> Clip {
        let s = &m.skeleton;
        Clip {
            names: s.names.clone(),
            canonical: s.names.clone(),
            unmapped: Vec::new(),
            parents: s.parents.clone(),
            offsets: s.offsets.clone(),
            orders: (0..s.len())
                .map(|j| s.euler_order(j).unwrap_or(EulerOrder::ZXY))
                .collect(),
            end_sites: s.end_sites.clone(),
            moving: (0..s.len()).map(|j| s.has_position_channels(j)).collect(),
            frame_time_s: m.frame_time_s,
            frames: m.frames,
            rotations: m.local_rotations(),
            translations: m.local_translations(),
            raw_start_frame: 0,
            raw_step: 1.0,
            diameter_raw: 1.0,
            passes: Vec::new(),
            rest_turns: Vec::new(),
        }
    }

    /// The number of joints.
    #[must_use]
    pub fn joints(&self) -> usize {
        self.names.len()
    }

    /// Frames per second.
    #[must_use]
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time_s
    }

    /// The children of each joint.
    #[must_use]
    pub fn children(&self) -> Vec<Vec<usize>> {
        let mut out = vec![Vec::new(); self.joints()];
        for (j, p) in self.parents.iter().enumerate() {
            if let Some(p) = p {
                out[*p].push(j);
            }
        }
        out
    }

    /// The diameter: the longest root-to-leaf path over joints, summing the offset lengths
    /// of the non-root joints on it.
    #[must_use]
    pub fn diameter(&self) -> f64 {
        crate::skeleton::diameter(&self.parents, &self.offsets)
    }

    /// World positions of every joint, `frames * joints`.
    #[must_use]
    pub fn world_positions(&self) -> Vec<DVec3> {
        kinematics::forward_kinematics(&self.parents, &self.rotations, &self.translations).1
    }

    /// Whether joint `j`'s local rotation stays within `tolerance_deg` of its frame-0 value.
    #[must_use]
    pub fn rotation_is_constant(&self, j: usize, tolerance_deg: f64) -> bool {
        let n = self.joints();
        let Some(first) = self.rotations.get(j) else {
            return true;
        };
        (1..self.frames).all(|t| {
            crate::rotation::geodesic_deg(*first, self.rotations[t * n + j]) <= tolerance_deg
        })
    }

    /// Removes joint `d`, keeping the world motion of every other joint: its children hang
    /// from its parent with `t' = t_d + R_d t_c`, `R' = R_d R_c`; a childless `d` becomes
    /// an End Site of its parent. The root can go only when it has one child, which becomes
    /// the root (and moves). A non-root `d` with children must not rotate over the clip,
    /// or its children's offsets would vary: the caller checks that.
    pub fn remove_joint(&mut self, d: usize) {
        let n = self.joints();
        let children = self.children();
        let parent = self.parents[d];
        debug_assert!(parent.is_some() || children[d].len() == 1);
        for t in 0..self.frames {
            let (rd, td) = (self.rotations[t * n + d], self.translations[t * n + d]);
            for &c in &children[d] {
                let at = t * n + c;
                self.translations[at] = td + rd * self.translations[at];
                self.rotations[at] = rd * self.rotations[at];
            }
        }
        let (rd0, td0) = (self.rotations[d], self.translations[d]);
        for &c in &children[d] {
            self.offsets[c] = if parent.is_some() {
                self.translations[c]
            } else {
                self.offsets[d] + self.offsets[c]
            };
            self.moving[c] |= self.moving[d];
        }
        if let Some(p) = parent {
            for e in self.end_sites.iter_mut().filter(|e| e.parent == d) {
                e.parent = p;
                e.offset = td0 + rd0 * e.offset;
            }
            if children[d].is_empty() && self.end_sites.iter().all(|e| e.parent != p) {
                self.end_sites.push(EndSite {
                    parent: p,
                    offset: td0,
                });
            }
        } else {
            self.end_sites.retain(|e| e.parent != d);
        }
        // Re-index: joints after d move down by one.
        let new_index = |j: usize| if j > d { j - 1 } else { j };
        self.parents = (0..n)
            .filter(|&j| j != d)
            .map(|j| match self.parents[j] {
                Some(p) if p == d => parent.map(new_index),
                p => p.map(new_index),
            })
            .collect();
        for e in &mut self.end_sites {
            e.parent = new_index(e.parent);
        }
        self.end_sites.sort_by_key(|e| e.parent);
        let keep = |j: usize| j != d;
        retain_joints(&mut self.names, keep);
        retain_joints(&mut self.canonical, keep);
        retain_joints(&mut self.offsets, keep);
        retain_joints(&mut self.orders, keep);
        retain_joints(&mut self.moving, keep);
        retain_joints(&mut self.rest_turns, keep);
        self.unmapped = self
            .unmapped
            .iter()
            .filter(|&&j| j != d)
            .map(|&j| new_index(j))
            .collect();
        retain_frames(&mut self.rotations, n, d);
        retain_frames(&mut self.translations, n, d);
    }

    /// The skeleton of the clip for writing: canonical or raw names, root position
    /// channels and three rotation channels per joint in its order.
    #[must_use]
    pub fn skeleton(&self, canonical_names: bool) -> Skeleton {
        Skeleton {
            names: if canonical_names {
                self.canonical.clone()
            } else {
                self.names.clone()
            },
            parents: self.parents.clone(),
            offsets: self.offsets.clone(),
            channels: self
                .orders
                .iter()
                .map(|o| o.axes().map(Channel::rotation).to_vec())
                .collect(),
            end_sites: self.end_sites.clone(),
        }
    }

    /// The clip as a BVH-ready motion (only the root translates).
    #[must_use]
    pub fn to_motion(&self, canonical_names: bool) -> Motion {
        let n = self.joints();
        let roots: Vec<DVec3> = self.translations.iter().step_by(n).copied().collect();
        Motion::from_rotations(
            self.skeleton(canonical_names),
            self.frame_time_s,
            &roots,
            &self.rotations,
        )
    }

    /// This clip's skeleton moving as `theta` says: its frames, local rotations and root
    /// path (every other joint keeps its offset), `frame_time_s` apart.
    #[must_use]
    pub fn with_theta(&self, theta: &Theta, frame_time_s: f64) -> Clip {
        let (rotations, roots) = rotations_from_theta(theta);
        let translations = roots
            .iter()
            .flat_map(|&r| std::iter::once(r).chain(self.offsets[1..].iter().copied()))
            .collect();
        Clip {
            frames: theta.frames,
            frame_time_s,
            rotations,
            translations,
            moving: (0..self.joints()).map(|j| j == 0).collect(),
            raw_start_frame: 0,
            raw_step: 1.0,
            ..self.clone()
        }
    }

    /// The clip in raw file units: offsets, translations and End Sites times
    /// `diameter_raw` (undoing the `scale` pass), `diameter_raw` then 1.
    #[must_use]
    pub fn in_raw_units(&self) -> Clip {
        let k = self.diameter_raw;
        let mut out = self.clone();
        out.offsets.iter_mut().for_each(|o| *o *= k);
        out.translations.iter_mut().for_each(|t| *t *= k);
        out.end_sites.iter_mut().for_each(|e| e.offset *= k);
        out.diameter_raw = 1.0;
        out
    }

    /// This clip's motion on `raw`'s skeleton: the file's joints before cleaning, in the
    /// same units (this clip [`Clip::in_raw_units`], `raw` as read). Each raw joint the
    /// cleaning kept (found by raw name) takes this clip's world rotation (turned back to
    /// the file's rest pose by [`Clip::rest_turns`]); the others (a
    /// dropped helper, a folded dummy root) keep their rotation of `raw`'s first frame
    /// relative to their parent. The raw root is placed so that the first kept joint is
    /// where this clip has it, so every kept joint keeps its world position when the raw
    /// offsets are the cleaned ones (the passes move no joint). Frames and rate are this
    /// clip's; only the root translates.
    #[must_use]
    pub fn on_raw_skeleton(&self, raw: &Clip) -> Clip {
        let (n, m) = (self.joints(), raw.joints());
        let (world, at) =
            kinematics::forward_kinematics(&self.parents, &self.rotations, &self.translations);
        let kept: Vec<Option<usize>> = raw
            .names
            .iter()
            .map(|name| self.names.iter().position(|c| c == name))
            .collect();
        let anchor = kept.iter().position(Option::is_some);
        let mut rotations = Vec::with_capacity(self.frames * m);
        let mut translations = Vec::with_capacity(self.frames * m);
        let (mut global, mut from_root) = (vec![DQuat::IDENTITY; m], vec![DVec3::ZERO; m]);
        for t in 0..self.frames {
            for r in 0..m {
                let parent = raw.parents[r].map_or(DQuat::IDENTITY, |p| global[p]);
                global[r] = kept[r].map_or(parent * raw.rotations[r], |c| {
                    world[t * n + c] * self.rest_turns.get(c).copied().unwrap_or_default()
                });
                rotations.push(parent.inverse() * global[r]);
                if let Some(p) = raw.parents[r] {
                    from_root[r] = from_root[p] + global[p] * raw.offsets[r];
                }
            }
            let root = match anchor {
                Some(a) => at[t * n + kept[a].expect("kept")] - from_root[a],
                None => at[t * n],
            };
            translations.push(root);
            translations.extend_from_slice(&raw.offsets[1..]);
        }
        Clip {
            canonical: raw.names.clone(),
            moving: (0..m).map(|j| j == 0).collect(),
            frame_time_s: self.frame_time_s,
            frames: self.frames,
            rotations,
            translations,
            raw_start_frame: 0,
            raw_step: 1.0,
            diameter_raw: 1.0,
            passes: Vec::new(),
            rest_turns: Vec::new(),
            ..raw.clone()
        }
    }

    /// A clip of frames `start..end` (clip frames).
    #[must_use]
    pub fn slice(&self, start: usize, end: usize) -> Clip {
        let n = self.joints();
        // Field by field: a clone of the whole clip would copy every frame per window.
        Clip {
            names: self.names.clone(),
            canonical: self.canonical.clone(),
            unmapped: self.unmapped.clone(),
            parents: self.parents.clone(),
            offsets: self.offsets.clone(),
            orders: self.orders.clone(),
            end_sites: self.end_sites.clone(),
            moving: self.moving.clone(),
            frame_time_s: self.frame_time_s,
            frames: end - start,
            rotations: self.rotations[start * n..end * n].to_vec(),
            translations: self.translations[start * n..end * n].to_vec(),
            raw_start_frame: self.raw_start_frame + (start as f64 * self.raw_step).round() as usize,
            raw_step: self.raw_step,
            diameter_raw: self.diameter_raw,
            passes: self.passes.clone(),
            rest_turns: self.rest_turns.clone(),
        }
    }
}

/// Removes joint `d` from a frame-major `frames * n` array.
fn retain_frames<T>(v: &mut Vec<T>, n: usize, d: usize) {
    let mut i = 0;
    v.retain(|_| {
        let keep = i % n != d;
        i += 1;
        keep
    });
}

fn retain_joints<T>(v: &mut Vec<T>, keep: impl Fn(usize) -> bool) {
    let mut i = 0;
    v.retain(|_| {
        let k = keep(i);
        i += 1;
        k
    });
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::skeleton::tests::tiny;

    /// A tiny clip with motion on every joint.
    pub(crate) fn moving_clip() -> Clip {
        let s = tiny();
        let frames = 5;
        let mut values = Vec::new();
        for t in 0..frames {
            let t = t as f64;
            values.extend([t, 90.0 + t, -t, 10.0 * t, 5.0, -t]);
            values.extend([t, 2.0 * t, 3.0 * t, 40.0, 30.0, -t, 7.0, -t]);
        }
        let m = Motion {
            skeleton: s,
            frame_time_s: 1.0 / 120.0,
            frames,
            values,
        };
        Clip::from_motion(&m)
    }

    #[test]
    fn removing_a_leaf_or_a_root_keeps_the_world() {
        let clip = moving_clip();
        let world = clip.world_positions();
        let n = clip.joints();
        // Remove the leaf 2 (Head): it becomes an end site of Spine.
        let mut a = clip.clone();
        a.remove_joint(2);
        assert_eq!(a.names, ["Hips", "Spine", "LeftLeg"]);
        assert_eq!(a.parents, [None, Some(0), Some(0)]);
        let wa = a.world_positions();
        for t in 0..clip.frames {
            for (new, old) in [(0, 0), (1, 1), (2, 3)] {
                assert!(wa[t * 3 + new].distance(world[t * n + old]) < 1e-9);
            }
        }
        // Then the root (now with two children) cannot go; remove LeftLeg, then the root.
        a.remove_joint(2);
        a.remove_joint(0);
        assert_eq!(a.names, ["Spine"]);
        let wb = a.world_positions();
        for t in 0..clip.frames {
            assert!(wb[t].distance(world[t * n + 1]) < 1e-9);
        }
        assert!(a.moving[0]);
    }

    #[test]
    fn to_motion_keeps_the_world() {
        let clip = moving_clip();
        let m = clip.to_motion(false);
        for (a, b) in m.world().1.iter().zip(clip.world_positions()) {
            assert!(a.distance(b) < 1e-9);
        }
    }
}

//! A motion as a stick figure: world joint positions per frame (End Sites included, as
//! points that end their bone), Y-up, in diameter units, what `uvu render` draws and what
//! `uvu view` sends to the page.

use glam::DVec3;
use serde::Serialize;

use crate::motion::Motion;

/// One motion, ready to draw.
#[derive(Clone, Debug, Serialize)]
pub struct Figure {
    /// What the figure shows (a clip id, a file name, "reconstruction by nec-rvq6").
    pub label: String,
    /// Joint names, then one `"<parent> end"` per End Site.
    pub names: Vec<String>,
    /// Each point's parent (joints first, in skeleton order, then the End Sites); `None`
    /// for the root.
    pub parents: Vec<Option<usize>>,
    pub frames: usize,
    pub fps: f64,
    /// `frames * points`, frame-major, Y-up, divided by the skeleton's diameter (so the
    /// skeleton's longest root-to-leaf path over joints, End Sites not counted, is 1
    /// whatever the file's units).
    #[serde(serialize_with = "flat")]
    pub positions: Vec<DVec3>,
    /// `frames * points` errors against a figure on the same skeleton (diameter units),
    /// drawn as colour; empty when there is nothing to compare with.
    #[serde(skip_serializing_if = "Vec::is_empty", serialize_with = "rounded")]
    pub errors: Vec<f64>,
}

/// Positions as one flat list of numbers rounded to 1e-5 diameters (the page reads
/// `x, y, z` triples; the rounding keeps the JSON a third of its length).
fn flat<S: serde::Serializer>(v: &[DVec3], s: S) -> Result<S::Ok, S::Error> {
    let flat: Vec<f64> = v.iter().flat_map(|p| p.to_array()).collect();
    rounded(&flat, s)
}

fn rounded<S: serde::Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter().map(|x| (x * 1e5).round() / 1e5))
}

impl Figure {
    /// The figure of `motion` (any units; divided by its skeleton's diameter).
    #[must_use]
    pub fn from_motion(motion: &Motion, label: &str) -> Figure {
        let s = &motion.skeleton;
        let joints = s.len();
        let scale = match s.diameter() {
            d if d > 0.0 && d.is_finite() => 1.0 / d,
            _ => 1.0,
        };
        let (rotations, world) = motion.world();
        let points = joints + s.end_sites.len();
        let mut positions = Vec::with_capacity(motion.frames * points);
        for t in 0..motion.frames {
            let base = t * joints;
            positions.extend(world[base..base + joints].iter().map(|p| *p * scale));
            positions.extend(
                s.end_sites.iter().map(|e| {
                    (world[base + e.parent] + rotations[base + e.parent] * e.offset) * scale
                }),
            );
        }
        let mut names = s.names.clone();
        let mut parents = s.parents.clone();
        for e in &s.end_sites {
            names.push(format!("{} end", s.names[e.parent]));
            parents.push(Some(e.parent));
        }
        Figure {
            label: label.to_string(),
            names,
            parents,
            frames: motion.frames,
            fps: motion.fps(),
            positions,
            errors: Vec::new(),
        }
    }

    /// The number of points per frame (joints and End Sites).
    #[must_use]
    pub fn points(&self) -> usize {
        self.parents.len()
    }

    /// The points of frame `t`, the last frame's past the end (a shorter motion holds its
    /// last pose on a shared timeline).
    #[must_use]
    pub fn frame(&self, t: usize) -> &[DVec3] {
        let n = self.points();
        let t = t.min(self.frames.saturating_sub(1));
        &self.positions[t * n..(t + 1) * n]
    }

    /// Colours `self` by its distance to `reference` point by point, frame by frame, where
    /// both have the same skeleton (same parents); returns whether it did.
    pub fn compare_with(&mut self, reference: &Figure) -> bool {
        if self.parents != reference.parents || self.frames == 0 {
            return false;
        }
        self.errors = (0..self.frames)
            .flat_map(|t| {
                let (a, b) = (self.frame(t), reference.frame(t));
                a.iter()
                    .zip(b)
                    .map(|(a, b)| a.distance(*b))
                    .collect::<Vec<_>>()
            })
            .collect();
        true
    }

    /// The lowest height any point reaches (the floor the grid is drawn on).
    #[must_use]
    pub fn floor(&self) -> f64 {
        let low = self
            .positions
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min);
        if low.is_finite() { low } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::bvh;

    const TWO_BONES: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition \
        Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Spine\n  {\n    OFFSET 0 \
        10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n    End Site\n    {\n      \
        OFFSET 0 10 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n\
        0 0 0 0 0 0 0 0 0\n5 0 0 0 0 0 90 0 0\n";

    #[test]
    fn end_sites_are_points_and_units_are_diameters() {
        let m = bvh::read(TWO_BONES.as_bytes()).unwrap().motion;
        let f = Figure::from_motion(&m, "two");
        assert_eq!(f.names, ["Hips", "Spine", "Spine end"]);
        assert_eq!(f.parents, [None, Some(0), Some(1)]);
        // Diameter 10 (End Sites do not count): the End Site of frame 0 is at height 2.
        assert!(f.frame(0)[2].abs_diff_eq(DVec3::new(0.0, 2.0, 0.0), 1e-12));
        // Frame 1: root at x = 5 (0.5), the spine turned 90 degrees about Z.
        assert!(f.frame(1)[0].abs_diff_eq(DVec3::new(0.5, 0.0, 0.0), 1e-12));
        assert!(f.frame(1)[2].abs_diff_eq(DVec3::new(-0.5, 1.0, 0.0), 1e-12));
        assert_eq!(f.frame(7), f.frame(1));
        assert_eq!(f.floor(), 0.0);
    }

    #[test]
    fn errors_only_on_the_same_skeleton() {
        let m = bvh::read(TWO_BONES.as_bytes()).unwrap().motion;
        let a = Figure::from_motion(&m, "a");
        let mut b = a.clone();
        assert!(b.compare_with(&a));
        assert!(b.errors.iter().all(|e| *e == 0.0));
        let mut other = a.clone();
        other.parents.pop();
        assert!(!other.compare_with(&a));
    }
}

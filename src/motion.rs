//! A motion: a skeleton and its per-frame channel values, as BVH stores them.
//!
//! The channel values are the source of truth, kept exactly as read (f64), so a BVH file
//! writes back losslessly. Local rotations (unit quaternions) and translations are derived
//! from them; [`Motion::from_rotations`] builds a motion from quaternions.

use glam::{DQuat, DVec3};

use crate::kinematics;
use crate::rotation::{EulerOrder, euler_to_quat, quat_to_euler};
use crate::skeleton::{Channel, Skeleton};

/// A skeleton and `frames` frames of channel values.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    pub skeleton: Skeleton,
    /// Seconds per frame (BVH `Frame Time`), > 0.
    pub frame_time_s: f64,
    /// The number of frames.
    pub frames: usize,
    /// Frame-major channel values: `frames * skeleton.channel_count()`; rotations in
    /// degrees, positions in file units.
    pub values: Vec<f64>,
}

/// The frame rate used for resampling: the nearest integer when `fps` is within 0.1% of
/// it (30.00003 -> 30, 120.0048 -> 120), else `fps` itself.
#[must_use]
pub fn nominal_fps(fps: f64) -> f64 {
    let n = fps.round();
    if n >= 1.0 && (fps - n).abs() <= 1e-3 * n {
        n
    } else {
        fps
    }
}

impl Motion {
    /// Frames per second, `1 / frame_time_s`, unrounded.
    #[must_use]
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time_s
    }

    /// See [`nominal_fps`].
    #[must_use]
    pub fn fps_nominal(&self) -> f64 {
        nominal_fps(self.fps())
    }

    /// Duration in seconds: `frames * frame_time_s`.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.frames as f64 * self.frame_time_s
    }

    /// The channel values of frame `t`.
    #[must_use]
    pub fn frame(&self, t: usize) -> &[f64] {
        let c = self.skeleton.channel_count();
        &self.values[t * c..(t + 1) * c]
    }

    /// Local rotations, `frames * joints`, frame-major.
    #[must_use]
    pub fn local_rotations(&self) -> Vec<DQuat> {
        let s = &self.skeleton;
        let layout: Vec<(Vec<_>, Vec<usize>)> = s
            .channel_starts()
            .into_iter()
            .zip(&s.channels)
            .map(|(start, chans)| {
                let rot = chans.iter().enumerate().filter(|(_, c)| c.is_rotation());
                rot.map(|(i, c)| (c.axis(), start + i)).unzip()
            })
            .collect();
        let mut out = Vec::with_capacity(self.frames * s.len());
        let mut angles = Vec::with_capacity(3);
        for t in 0..self.frames {
            let row = self.frame(t);
            for (axes, cols) in &layout {
                angles.clear();
                angles.extend(cols.iter().map(|&c| row[c]));
                out.push(euler_to_quat(axes, &angles));
            }
        }
        out
    }

    /// Local translations, `frames * joints`, frame-major: each component from the joint's
    /// position channel where it has one, else from its offset (as Blender reads BVH).
    #[must_use]
    pub fn local_translations(&self) -> Vec<DVec3> {
        let s = &self.skeleton;
        let layout: Vec<Vec<(usize, usize)>> = s
            .channel_starts()
            .into_iter()
            .zip(&s.channels)
            .map(|(start, chans)| {
                let pos = chans.iter().enumerate().filter(|(_, c)| !c.is_rotation());
                pos.map(|(i, c)| (c.axis().index(), start + i)).collect()
            })
            .collect();
        let mut out = Vec::with_capacity(self.frames * s.len());
        for t in 0..self.frames {
            let row = self.frame(t);
            for (offset, cols) in s.offsets.iter().zip(&layout) {
                let mut v = *offset;
                for &(axis, col) in cols {
                    v[axis] = row[col];
                }
                out.push(v);
            }
        }
        out
    }

    /// World rotations and positions of every joint, `frames * joints`, frame-major.
    #[must_use]
    pub fn world(&self) -> (Vec<DQuat>, Vec<DVec3>) {
        kinematics::forward_kinematics(
            &self.skeleton.parents,
            &self.local_rotations(),
            &self.local_translations(),
        )
    }

    /// Every `m`-th frame (frames 0, m, 2m, ...), `m` times the frame time.
    #[must_use]
    pub fn every(&self, m: usize) -> Motion {
        let m = m.max(1);
        Motion {
            skeleton: self.skeleton.clone(),
            frame_time_s: self.frame_time_s * m as f64,
            frames: self.frames.div_ceil(m),
            values: (0..self.frames)
                .step_by(m)
                .flat_map(|t| self.frame(t).iter().copied())
                .collect(),
        }
    }

    /// Non-root joints with position channels (translation beyond their offset).
    #[must_use]
    pub fn translating_joints(&self) -> Vec<usize> {
        (1..self.skeleton.len())
            .filter(|&j| self.skeleton.has_position_channels(j))
            .collect()
    }

    /// A motion from root positions (`frames`) and local rotations (`frames * joints`).
    ///
    /// `skeleton` gives names, hierarchy, offsets and end sites; its channel layout is
    /// replaced: the root gets `Xposition Yposition Zposition` and every joint three
    /// rotation channels in its own order where it has one, else `ZXY`.
    #[must_use]
    pub fn from_rotations(
        mut skeleton: Skeleton,
        frame_time_s: f64,
        root_positions: &[DVec3],
        rotations: &[DQuat],
    ) -> Motion {
        let orders: Vec<EulerOrder> = (0..skeleton.len())
            .map(|j| skeleton.euler_order(j).unwrap_or(EulerOrder::ZXY))
            .collect();
        skeleton.channels = orders
            .iter()
            .enumerate()
            .map(|(j, order)| {
                let pos = [Channel::Xposition, Channel::Yposition, Channel::Zposition];
                let rot = order.axes().map(Channel::rotation);
                let pos = if j == 0 { &pos[..] } else { &[][..] };
                pos.iter().chain(&rot).copied().collect()
            })
            .collect();
        let frames = root_positions.len();
        let mut values = Vec::with_capacity(frames * skeleton.channel_count());
        for (t, root) in root_positions.iter().enumerate() {
            values.extend(root.to_array());
            for (j, order) in orders.iter().enumerate() {
                values.extend(quat_to_euler(rotations[t * orders.len() + j], *order));
            }
        }
        Motion {
            skeleton,
            frame_time_s,
            frames,
            values,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::tests::tiny;

    fn two_frames() -> Motion {
        let values = vec![
            1.0, 2.0, 3.0, 90.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, //
            4.0, 5.0, 6.0, 0.0, 0.0, 0.0, 0.0, 90.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        ];
        Motion {
            skeleton: tiny(),
            frame_time_s: 1.0 / 30.0,
            frames: 2,
            values,
        }
    }

    #[test]
    fn root_positions_replace_the_offset() {
        let m = two_frames();
        let (_, pos) = m.world();
        assert_eq!(pos[0], DVec3::new(1.0, 2.0, 3.0));
        // frame 0: root turned 90 deg about z, so Spine's (0, 3, 4) goes to (-3, 0, 4).
        assert!(pos[1].distance(DVec3::new(-2.0, 2.0, 7.0)) < 1e-12);
        // frame 1: Spine turned 90 deg about x, so Head's (0, 2, 0) goes to (0, 0, 2).
        assert!(pos[4 + 2].distance(DVec3::new(4.0, 8.0, 12.0)) < 1e-12);
    }

    #[test]
    fn from_rotations_keeps_the_world() {
        let m = two_frames();
        let roots: Vec<DVec3> = m.local_translations().iter().step_by(4).copied().collect();
        let rebuilt = Motion::from_rotations(
            m.skeleton.clone(),
            m.frame_time_s,
            &roots,
            &m.local_rotations(),
        );
        assert_eq!(rebuilt.skeleton.rotation_order(3), "ZXY");
        for (a, b) in m.world().1.iter().zip(rebuilt.world().1) {
            assert!(a.distance(b) < 1e-12);
        }
    }

    #[test]
    fn nominal_fps_rounds_within_a_tenth_of_a_percent() {
        assert_eq!(nominal_fps(30.00003), 30.0);
        assert_eq!(nominal_fps(120.0048), 120.0);
        assert_eq!(nominal_fps(29.0), 29.0);
        assert_eq!(nominal_fps(29.5), 29.5);
    }
}

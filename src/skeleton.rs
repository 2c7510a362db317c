//! The skeleton: joints, their hierarchy, rest offsets and BVH channel layout.

use glam::DVec3;

use crate::rotation::{Axis, EulerOrder};

/// One BVH channel of a joint: a position component or a rotation about an axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    /// The channel named `name` (ASCII case-insensitive, e.g. `Xposition`, `ZROTATION`).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Channel> {
        const ALL: [Channel; 6] = [
            Channel::Xposition,
            Channel::Yposition,
            Channel::Zposition,
            Channel::Xrotation,
            Channel::Yrotation,
            Channel::Zrotation,
        ];
        ALL.into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
    }

    /// The channel's name as BVH writes it, e.g. `"Zrotation"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// The axis the channel moves or turns about.
    #[must_use]
    pub fn axis(self) -> Axis {
        match self {
            Channel::Xposition | Channel::Xrotation => Axis::X,
            Channel::Yposition | Channel::Yrotation => Axis::Y,
            Channel::Zposition | Channel::Zrotation => Axis::Z,
        }
    }

    /// Whether the channel is a rotation (degrees) rather than a position (file units).
    #[must_use]
    pub fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    /// The position channel along `axis`.
    #[must_use]
    pub fn position(axis: Axis) -> Channel {
        [Channel::Xposition, Channel::Yposition, Channel::Zposition][axis.index()]
    }

    /// The rotation channel about `axis`.
    #[must_use]
    pub fn rotation(axis: Axis) -> Channel {
        [Channel::Xrotation, Channel::Yrotation, Channel::Zrotation][axis.index()]
    }
}

/// A BVH `End Site`: not a joint; its offset is kept only to write the file back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndSite {
    /// The joint the end site hangs from.
    pub parent: usize,
    /// Offset from the parent joint, in file units.
    pub offset: DVec3,
}

/// A joint hierarchy. Joints are in file order, so a parent precedes its children and
/// joint 0 is the root.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    /// Joint names as written.
    pub names: Vec<String>,
    /// The parent of each joint; `None` for the root (joint 0 only).
    pub parents: Vec<Option<usize>>,
    /// Rest offset of each joint from its parent (the root's from the origin), file units.
    pub offsets: Vec<DVec3>,
    /// Each joint's channels in the order their values appear in a frame.
    pub channels: Vec<Vec<Channel>>,
    /// End sites, in file order.
    pub end_sites: Vec<EndSite>,
}

impl Skeleton {
    /// The number of joints (end sites excluded).
    #[must_use]
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// Whether the skeleton has no joints.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// The number of values in one frame: the sum of every joint's channel count.
    #[must_use]
    pub fn channel_count(&self) -> usize {
        self.channels.iter().map(Vec::len).sum()
    }

    /// The index of each joint's first value within a frame.
    #[must_use]
    pub fn channel_starts(&self) -> Vec<usize> {
        let mut start = 0;
        self.channels
            .iter()
            .map(|c| {
                let s = start;
                start += c.len();
                s
            })
            .collect()
    }

    /// The axes of a joint's rotation channels, in composition order.
    #[must_use]
    pub fn rotation_axes(&self, joint: usize) -> Vec<Axis> {
        self.channels[joint]
            .iter()
            .filter(|c| c.is_rotation())
            .map(|c| c.axis())
            .collect()
    }

    /// A joint's rotation order as letters, e.g. `"ZXY"` (`""` without rotation channels).
    #[must_use]
    pub fn rotation_order(&self, joint: usize) -> String {
        self.rotation_axes(joint)
            .iter()
            .map(|a| a.letter())
            .collect()
    }

    /// The three-axis order of a joint when it has one (three distinct rotation channels).
    #[must_use]
    pub fn euler_order(&self, joint: usize) -> Option<EulerOrder> {
        EulerOrder::from_axes(&self.rotation_axes(joint))
    }

    /// Whether a joint has any position channel.
    #[must_use]
    pub fn has_position_channels(&self, joint: usize) -> bool {
        self.channels[joint].iter().any(|c| !c.is_rotation())
    }

    /// The diameter in file units: the longest root-to-leaf path over joints, summing the
    /// offset lengths of the non-root joints on it (end sites not counted).
    #[must_use]
    pub fn diameter(&self) -> f64 {
        diameter(&self.parents, &self.offsets)
    }

    /// Sets to 0 every OFFSET component that a position channel replaces. The motion is
    /// the same (CONTRACTS.md: the channel replaces that component), and readers that add
    /// the channel to the offset instead (three.js's BVHLoader) then read it alike.
    pub fn zero_replaced_offsets(&mut self) {
        for (offset, channels) in self.offsets.iter_mut().zip(&self.channels) {
            for c in channels.iter().filter(|c| !c.is_rotation()) {
                offset[c.axis().index()] = 0.0;
            }
        }
    }
}

/// `names` with every character that common readers treat as a separator or cannot bind
/// (anything but ASCII letters, digits, `_` and `-`; three.js splits animation paths at
/// `:`, `.`, `/`, `[` and `]`) replaced by `_`, and a `_2`, `_3`, ... suffix where that
/// makes two names equal.
#[must_use]
pub fn safe_names(names: &[String]) -> Vec<String> {
    let mut seen = std::collections::HashSet::new();
    names
        .iter()
        .map(|name| {
            let base: String = name
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '-' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            let base = if base.is_empty() {
                "joint".to_string()
            } else {
                base
            };
            let mut out = base.clone();
            let mut k = 2;
            while !seen.insert(out.clone()) {
                out = format!("{base}_{k}");
                k += 1;
            }
            out
        })
        .collect()
}

/// The longest root-to-leaf path over joints, summing the offset lengths of the non-root
/// joints on it (parents precede children; end sites are not joints).
#[must_use]
pub fn diameter(parents: &[Option<usize>], offsets: &[DVec3]) -> f64 {
    let mut depth = vec![0.0; parents.len()];
    for j in 0..parents.len() {
        if let Some(p) = parents[j] {
            depth[j] = depth[p] + offsets[j].length();
        }
    }
    depth.into_iter().fold(0.0, f64::max)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A root with a three-joint chain and a side branch: 0 -> 1 -> 2, 0 -> 3.
    pub(crate) fn tiny() -> Skeleton {
        use Channel::*;
        Skeleton {
            names: ["Hips", "Spine", "Head", "LeftLeg"]
                .map(String::from)
                .to_vec(),
            parents: vec![None, Some(0), Some(1), Some(0)],
            offsets: vec![
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::new(0.0, 3.0, 4.0),
                DVec3::new(0.0, 2.0, 0.0),
                DVec3::new(1.0, -1.0, 0.0),
            ],
            channels: vec![
                vec![
                    Xposition, Yposition, Zposition, Zrotation, Xrotation, Yrotation,
                ],
                vec![Zrotation, Xrotation, Yrotation],
                vec![Xrotation, Yrotation, Zrotation],
                vec![Yrotation, Xrotation],
            ],
            end_sites: vec![EndSite {
                parent: 2,
                offset: DVec3::new(0.0, 10.0, 0.0),
            }],
        }
    }

    #[test]
    fn diameter_is_the_longest_root_to_leaf_chain_without_end_sites() {
        assert_eq!(tiny().diameter(), 7.0);
    }

    #[test]
    fn layout() {
        let s = tiny();
        assert_eq!(s.channel_count(), 14);
        assert_eq!(s.channel_starts(), vec![0, 6, 9, 12]);
        assert_eq!(s.rotation_order(0), "ZXY");
        assert_eq!(s.rotation_order(3), "YX");
        assert_eq!(s.euler_order(3), None);
        assert_eq!(Channel::from_name("zROTATION"), Some(Channel::Zrotation));
    }
}

//! The BVH writer: the hierarchy with tabs, then one line per frame.
//!
//! Numbers are written in Rust's shortest round-trip form, so reading the file back gives
//! the same f64 values bit for bit.

use std::fmt::Write as _;
use std::io::{self, Write};

use crate::motion::Motion;

/// Writes `motion` as BVH text.
pub fn write(motion: &Motion, out: &mut impl Write) -> io::Result<()> {
    out.write_all(to_string(motion).as_bytes())
}

/// `motion` as BVH text.
#[must_use]
pub fn to_string(motion: &Motion) -> String {
    let s = &motion.skeleton;
    let channels = s.channel_count();
    let mut text = String::with_capacity(64 * s.len() + 12 * channels * motion.frames);
    text.push_str("HIERARCHY\n");
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); s.len()];
    for (j, p) in s.parents.iter().enumerate() {
        if let Some(p) = p {
            children[*p].push(j);
        }
    }
    // Depth-first, with an explicit stack: (joint, depth, whether its block is open). A
    // skeleton need not be stored depth-first (parents only precede children), so `order`
    // records the file order in which each frame's values are written.
    let mut order = Vec::with_capacity(s.len());
    let mut stack = vec![(0usize, 0usize, false)];
    while let Some((j, depth, opened)) = stack.pop() {
        let indent = "\t".repeat(depth);
        if opened {
            for site in s.end_sites.iter().filter(|e| e.parent == j) {
                let _ = writeln!(text, "{indent}\tEnd Site\n{indent}\t{{");
                let _ = writeln!(text, "{indent}\t\tOFFSET {}", vec3(site.offset.to_array()));
                let _ = writeln!(text, "{indent}\t}}");
            }
            let _ = writeln!(text, "{indent}}}");
            continue;
        }
        order.push(j);
        let keyword = if j == 0 { "ROOT" } else { "JOINT" };
        let _ = writeln!(text, "{indent}{keyword} {}\n{indent}{{", s.names[j]);
        let _ = writeln!(text, "{indent}\tOFFSET {}", vec3(s.offsets[j].to_array()));
        if !s.channels[j].is_empty() {
            let names: Vec<&str> = s.channels[j].iter().map(|c| c.name()).collect();
            let _ = writeln!(
                text,
                "{indent}\tCHANNELS {} {}",
                names.len(),
                names.join(" ")
            );
        }
        stack.push((j, depth, true));
        for &c in children[j].iter().rev() {
            stack.push((c, depth + 1, false));
        }
    }
    let _ = writeln!(text, "MOTION\nFrames: {}", motion.frames);
    let _ = writeln!(text, "Frame Time: {}", number(motion.frame_time_s));
    let starts = s.channel_starts();
    if channels > 0 {
        for row in motion.values.chunks_exact(channels) {
            let values = order
                .iter()
                .flat_map(|&j| &row[starts[j]..starts[j] + s.channels[j].len()]);
            for (i, v) in values.enumerate() {
                if i > 0 {
                    text.push(' ');
                }
                push_number(&mut text, *v);
            }
            text.push('\n');
        }
    }
    text
}

fn vec3(v: [f64; 3]) -> String {
    v.map(number).join(" ")
}

fn number(v: f64) -> String {
    let mut s = String::new();
    push_number(&mut s, v);
    s
}

/// Shortest round-trip decimal; exponent form for very large or small magnitudes.
fn push_number(out: &mut String, v: f64) {
    let a = v.abs();
    let _ = if a == 0.0 || (1e-5..1e16).contains(&a) {
        write!(out, "{v}")
    } else {
        write!(out, "{v:e}")
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::amass;

    /// The SMPL skeleton is stored in SMPL order, not depth-first: the file lists joints
    /// depth-first and each frame's values in that order, so the world motion survives.
    #[test]
    fn non_depth_first_skeletons_keep_their_motion() {
        let s = amass::smpl_skeleton();
        let rotations: Vec<_> = (0..2 * s.len())
            .map(|i| glam::DQuat::from_scaled_axis(glam::DVec3::new(0.1, 0.02 * i as f64, -0.3)))
            .collect();
        let roots = [glam::DVec3::ZERO, glam::DVec3::X];
        let motion = Motion::from_rotations(s, 0.05, &roots, &rotations);
        let back = crate::ingest::bvh::read::read(to_string(&motion).as_bytes())
            .unwrap()
            .motion;
        let (_, a) = motion.world();
        let (_, b) = back.world();
        for (j, name) in motion.skeleton.names.iter().enumerate() {
            let k = back.skeleton.names.iter().position(|n| n == name).unwrap();
            for t in 0..2 {
                let d = a[t * 22 + j].distance(b[t * 22 + k]);
                assert!(d < 1e-9, "{name} at frame {t}: {d}");
            }
        }
    }
}

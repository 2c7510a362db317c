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
    // Depth-first, with an explicit stack: (joint, depth, whether its block is open).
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
    if channels > 0 {
        for row in motion.values.chunks_exact(channels) {
            for (i, v) in row.iter().enumerate() {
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

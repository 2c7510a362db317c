use glam::{DMat3, DQuat, DVec3};

use super::{Clip, Context, Pass, PassReport, Rejected};

/// Turns the rest pose to one orientation: legs down, left side +X.
pub struct RestOrient;

impl Pass for RestOrient {
    fn name(&self) -> &'static str {
        "rest_orient"
    }

    fn doc(&self) -> &'static str {
        "Rest orientation (not run by default: name it in a pipeline's `passes`, after \
         `names`): turns the rest pose by the quarter turns that bring its legs nearest to \
         pointing down (-Y) and its left side to +X (the CMU and SMPL convention, facing \
         +Z); every joint's world motion is unchanged (a child's local rotation R becomes \
         Q R Q^-1, the root's R Q^-1, offsets and End Sites Q o). The legs are the chains \
         below the canonical LeftThigh and RightThigh, the side LeftThigh - RightThigh; a \
         skeleton without both is left as it is, reported.\n\
         Why: Theta's root row is the rotation from the rig's own rest pose. A rig whose \
         rest pose lies along +X stands up by a 90-degree root rotation, which on a rig \
         standing along +Y means lying down: codes and transfers between the two lie down.\n\
         Example: the Bandai Namco rig (spine along +X, left side -Y) is turned a quarter \
         about two axes; CMU's is left as it is."
    }

    fn by_default(&self) -> bool {
        false
    }

    fn run(&self, clip: &mut Clip, _: &Context) -> Result<PassReport, Rejected> {
        let Some((down, left)) = legs(clip) else {
            return Ok(PassReport {
                changed: false,
                notes: vec!["no LeftThigh and RightThigh: the rest pose is left as it is".into()],
            });
        };
        let turn = quarter_turns(down, left);
        if turn == DMat3::IDENTITY {
            return Ok(PassReport::unchanged());
        }
        let q = DQuat::from_mat3(&turn);
        rotate_rest(clip, q);
        let (axis, angle) = q.to_axis_angle();
        Ok(PassReport::changed(format!(
            "turned the rest pose {:.0} degrees about ({:.2}, {:.2}, {:.2}): its legs pointed {}, its left side {}",
            angle.to_degrees(),
            axis.x,
            axis.y,
            axis.z,
            nearest_axis(down),
            nearest_axis(left)
        )))
    }
}

/// Turns the rest pose by `q`, the world motion kept.
fn rotate_rest(clip: &mut Clip, q: DQuat) {
    let (n, inverse) = (clip.joints(), q.inverse());
    for (i, r) in clip.rotations.iter_mut().enumerate() {
        *r = if i % n == 0 {
            *r * inverse
        } else {
            (q * *r * inverse).normalize()
        };
    }
    for (i, t) in clip.translations.iter_mut().enumerate() {
        if i % n != 0 {
            *t = q * *t;
        }
    }
    for o in clip.offsets.iter_mut().skip(1) {
        *o = q * *o;
    }
    for e in &mut clip.end_sites {
        e.offset = q * e.offset;
    }
}

/// The rest pose's leg direction (the mean of LeftThigh's and RightThigh's, each to the
/// farthest joint below it) and its side (LeftThigh - RightThigh), unit vectors.
fn legs(clip: &Clip) -> Option<(DVec3, DVec3)> {
    let find = |name: &str| clip.canonical.iter().position(|c| c == name);
    let (l, r) = (find("LeftThigh")?, find("RightThigh")?);
    let mut rest = vec![DVec3::ZERO; clip.joints()];
    for j in 1..clip.joints() {
        rest[j] = rest[clip.parents[j]?] + clip.offsets[j];
    }
    let below = |top: usize| {
        (0..clip.joints())
            .filter(|&j| descends(clip, j, top))
            .map(|j| rest[j] - rest[top])
            .max_by(|a, b| a.length().total_cmp(&b.length()))
    };
    let down = below(l)? + below(r)?;
    let side = rest[l] - rest[r];
    (down.length() > 0.0 && side.length() > 0.0).then(|| (down.normalize(), side.normalize()))
}

/// Whether `j` is `top` or below it.
fn descends(clip: &Clip, mut j: usize, top: usize) -> bool {
    loop {
        if j == top {
            return true;
        }
        match clip.parents[j] {
            Some(p) => j = p,
            None => return false,
        }
    }
}

/// Of the 24 rotations by quarter turns, the one that takes `down` nearest to -Y and
/// `left` nearest to +X.
fn quarter_turns(down: DVec3, left: DVec3) -> DMat3 {
    let axes = [DVec3::X, DVec3::Y, DVec3::Z];
    let mut best = (f64::NEG_INFINITY, DMat3::IDENTITY);
    for a in 0..3 {
        for b in (0..3).filter(|&b| b != a) {
            for (sa, sb) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                // The rotation taking axes[a] * sa to +X and axes[b] * sb to +Y.
                let (x, y) = (axes[a] * sa, axes[b] * sb);
                let m = DMat3::from_cols(x, y, x.cross(y)).transpose();
                let score = (m * left).dot(DVec3::X) + (m * down).dot(-DVec3::Y);
                if score > best.0 + 1e-12 {
                    best = (score, m);
                }
            }
        }
    }
    best.1
}

fn nearest_axis(v: DVec3) -> &'static str {
    let names = [["+X", "-X"], ["+Y", "-Y"], ["+Z", "-Z"]];
    let a = v.abs();
    let k = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    names[k][usize::from(v[k] < 0.0)]
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use super::*;

    #[test]
    fn the_quarter_turn_of_a_canonical_rig_is_none() {
        let m = quarter_turns(DVec3::new(0.05, -1.0, 0.1).normalize(), DVec3::X);
        assert_eq!(m, DMat3::IDENTITY);
    }

    /// The CMU walk of samples/, its thighs named.
    fn walk() -> Clip {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/samples/cmu_02_01_walk.bvh");
        let mut clip =
            Clip::from_motion(&crate::ingest::bvh::read_file(path.as_ref()).unwrap().motion);
        for c in &mut clip.canonical {
            *c = c.replace("UpLeg", "Thigh");
        }
        clip
    }

    #[test]
    fn a_turned_rig_is_turned_back_and_its_world_motion_kept() {
        let original = walk();
        let world = original.world_positions();
        let pipeline = crate::clean::config::LoadedPipeline::builtin();
        let cx = Context::new(&pipeline.pipeline);
        // Canonical already: nothing to do.
        let mut same = original.clone();
        assert!(!RestOrient.run(&mut same, &cx).unwrap().changed);
        assert_eq!(same, original);
        // Lying along +X with its left side -Y, as Bandai Namco's rig: turned back.
        let mut lying = original.clone();
        rotate_rest(
            &mut lying,
            DQuat::from_rotation_z(-FRAC_PI_2) * DQuat::from_rotation_y(FRAC_PI_2),
        );
        let close = |a: &[DVec3], b: &[DVec3]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| x.distance(*y))
                .fold(0.0, f64::max)
        };
        assert!(close(&lying.world_positions(), &world) < 1e-9);
        assert!(
            close(&lying.offsets, &original.offsets) > 1.0,
            "it was turned"
        );
        let report = RestOrient.run(&mut lying, &cx).unwrap();
        assert!(report.changed, "{report:?}");
        assert!(
            close(&lying.offsets, &original.offsets) < 1e-9,
            "{:?}",
            report.notes
        );
        assert!(close(&lying.world_positions(), &world) < 1e-9);
        // Without thighs it is left alone.
        let mut nameless = original.clone();
        nameless.canonical = nameless
            .names
            .iter()
            .map(|n| n.replace("UpLeg", "Leg"))
            .collect();
        assert!(!RestOrient.run(&mut nameless, &cx).unwrap().changed);
    }

    #[test]
    fn a_rig_lying_along_x_is_stood_up() {
        // Bandai Namco's rest pose: legs along -X, left side -Y.
        let m = quarter_turns(-DVec3::X, -DVec3::Y);
        assert!((m * -DVec3::X).distance(-DVec3::Y) < 1e-12);
        assert!((m * -DVec3::Y).distance(DVec3::X) < 1e-12);
    }
}

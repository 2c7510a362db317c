use glam::{DQuat, DVec3};

use super::{Clip, Context, Pass, PassReport};

/// Gives every rig one rest pose and one rotation convention, by canonical names.
pub struct CanonicalRest;

impl Pass for CanonicalRest {
    fn name(&self) -> &'static str {
        "canonical_rest"
    }

    fn doc(&self) -> &'static str {
        "Canonical rest pose (after `names`, whose canonical names it reads; last by \
         default, after `resample`, so that it solves only the frames kept): the rest pose \
         becomes one pose for the body plan, Y up, facing +Z, left +X: a T-pose for a biped; \
         for a skeleton with a `Tail` joint, a dog standing (spine and head forward, legs \
         down, tail back). Each joint is turned to fit its named bones' directions in that \
         pose (least squares over its bones to its children, or through zero-length \
         children where it has fewer than two; a chain's bone exactly), lengths kept; \
         unnamed joints turn with their parent, and so does a bone that folds back on the \
         bone before it (by more than 150 degrees in the rest pose and in the median frame, \
         as OpenCollar's helper spine bones). The local rotations are then solved again \
         from the world positions: a joint with two or more children is turned to fit them \
         (exactly: they are rigid), a joint with one child by the smallest turn from its \
         parent that reaches the child, its twist about that bone taken from the joints \
         beyond zero-length children where there are some (the CMU hips), else none. Every \
         joint's world position is unchanged; a twist about a bone that moves no joint is \
         not kept. Where the named bones leave a joint's turn about its bone free (one \
         named bone, or several along one line) and its motion holds a turn about that \
         bone beyond a quarter turn (mean over the frames, steady), the rest pose takes \
         that turn and the frames are solved again (the Labrador's thighs: a half turn in \
         every frame from the file's rest pose).\n\
         Why: Theta holds rotations from each rig's own rest pose and joint frames. The \
         Bandai Namco rig's rest pose is not a pose (each bone along its own X axis), so \
         one pose has other rotations there than on the CMU rig: Bandai's standing \
         rotations lay the CMU rig down. After this pass the same world pose gives the \
         same rotations on every rig with the same names and proportions.\n\
         Example: the Bandai Namco rig (spine along +X, left leg along +X, right leg along \
         -X) gets CMU's T-pose; a skeleton with fewer than three named bones is left as it \
         is, reported."
    }

    fn run(&self, clip: &mut Clip, _: &Context) -> Result<PassReport, super::Rejected> {
        let quadruped = clip.canonical.iter().any(|n| n.starts_with("Tail"));
        let mut targets: Vec<Option<DVec3>> = clip
            .canonical
            .iter()
            .map(|n| direction(n, quadruped))
            .collect();
        let named = targets.iter().skip(1).filter(|t| t.is_some()).count();
        if named < 3 {
            return Ok(PassReport {
                changed: false,
                notes: vec![format!(
                    "{named} named bones (3 needed): the rest pose is left as it is"
                )],
            });
        }
        let n = clip.joints();
        let moving = (0..clip.frames * n)
            .filter(|i| i % n != 0)
            .any(|i| clip.translations[i].distance(clip.offsets[i % n]) > 1e-9);
        if moving || (1..n).any(|j| clip.parents[j].is_none_or(|p| p >= j)) {
            return Ok(PassReport {
                changed: false,
                notes: vec!["a joint translates or comes before its parent: left as it is".into()],
            });
        }
        let (world_rotations, world) = crate::kinematics::forward_kinematics(
            &clip.parents,
            &clip.rotations,
            &clip.translations,
        );
        let folded = unfold(clip, &world, &mut targets);
        let links = links(clip);
        let zero = vec![0.0; n];
        let (mut rest, free) = rest_frames(clip, &links, &targets, &zero);
        let (offsets, sites) = (clip.offsets.clone(), clip.end_sites.clone());
        resolve(clip, &links, &rest, &world_rotations, &world);
        // A turn about a free bone that the motion holds goes into the rest pose, and the
        // frames are solved again from the file's offsets.
        let twists = held_twists(clip, &free);
        let twisted: Vec<String> = (0..n)
            .filter(|&j| twists[j] != 0.0)
            .map(|j| format!("{} ({:.0} deg)", clip.names[j], twists[j].to_degrees()))
            .collect();
        if !twisted.is_empty() {
            (clip.offsets, clip.end_sites) = (offsets, sites);
            rest = rest_frames(clip, &links, &targets, &twists).0;
            resolve(clip, &links, &rest, &world_rotations, &world);
        }
        clip.rest_turns = if clip.rest_turns.is_empty() {
            rest
        } else {
            rest.iter()
                .zip(&clip.rest_turns)
                .map(|(r, t)| *r * *t)
                .collect()
        };
        let mut notes = vec![format!(
            "rest pose: the {} pose ({named} named bones)",
            if quadruped { "quadruped" } else { "biped" }
        )];
        if !folded.is_empty() {
            notes.push(format!(
                "folded bones turn with their parent: {}",
                folded.join(", ")
            ));
        }
        if !twisted.is_empty() {
            notes.push(format!(
                "turned about their bone as their motion holds them: {}",
                twisted.join(", ")
            ));
        }
        Ok(PassReport {
            changed: true,
            notes,
        })
    }
}

/// The direction of the bone that ends at the joint called `name` in the canonical pose
/// (Y up, facing +Z, left +X), by its canonical name; None for names without one.
fn direction(name: &str, quadruped: bool) -> Option<DVec3> {
    let (side, part) = if let Some(p) = name.strip_prefix("Left") {
        (1.0, p)
    } else if let Some(p) = name.strip_prefix("Right") {
        (-1.0, p)
    } else {
        (1.0, name)
    };
    let part = part.trim_end_matches(|c: char| c.is_ascii_digit());
    let (x, y, z) = match (quadruped, part) {
        (_, "HeadEnd") if quadruped => (0.0, 0.0, 1.0),
        (false, "Spine" | "Chest" | "Neck" | "Head" | "HeadEnd") => (0.0, 1.0, 0.0),
        (false, "Shoulder" | "UpperArm" | "Forearm" | "Hand" | "HandEnd") => (1.0, 0.0, 0.0),
        (false, "FingerBase" | "Fingers" | "Finger" | "Index" | "Middle" | "Ring") => {
            (1.0, 0.0, 0.0)
        }
        (false, "Pinky" | "FingersEnd" | "FingerEnd") => (1.0, 0.0, 0.0),
        (false, "Thumb") => (1.0, 0.0, 1.0),
        (false, "HipJoint" | "Thigh") => (1.0, -1.0, 0.0),
        (false, "Jaw" | "Chin") => (0.0, -1.0, 1.0),
        (false, "Eye") => (0.0, 1.0, 1.0),
        (true, "Spine" | "Chest" | "Jaw" | "Eye") => (0.0, 0.0, 1.0),
        (true, "Neck" | "Head") => (0.0, 1.0, 1.0),
        (true, "Tail" | "TailEnd") => (0.0, 0.0, -1.0),
        (true, "Shoulder" | "Thigh") => (1.0, -1.0, 0.0),
        (true, "HipJoint") => (1.0, 0.0, 0.0),
        (true, "UpperArm" | "Forearm" | "Hand") => (0.0, -1.0, 0.0),
        (true, "FingerBase" | "Fingers" | "Finger" | "Index" | "Middle" | "Ring") => {
            (0.0, 0.0, 1.0)
        }
        (true, "Pinky" | "Thumb" | "FingerEnd" | "FingersEnd" | "HandEnd") => (0.0, 0.0, 1.0),
        (_, "Ear") => (1.0, 1.0, 0.0),
        (_, "Shin" | "Foot") => (0.0, -1.0, 0.0),
        (_, "Toe" | "ToeEnd" | "FootEnd") => (0.0, 0.0, 1.0),
        (_, "ShinEnd") => (0.0, -1.0, 0.0),
        _ => return None,
    };
    Some(DVec3::new(side * x, y, z).normalize())
}

/// Drops the target of each bone that folds back on the bone before it, by more than 150
/// degrees in the rest pose and in the median frame (helper bones such as OpenCollar's
/// `mSpine2`, which returns to the hip), and returns their joints' names. Turned to its
/// table direction such a bone's joint would sit near a half turn, where the smallest turn
/// flips its axis from one frame to the next; without a target it turns with its parent.
fn unfold(clip: &Clip, world: &[DVec3], targets: &mut [Option<DVec3>]) -> Vec<String> {
    let n = clip.joints();
    let tiny = 1e-9 * clip.diameter().max(1e-12);
    let cos_fold = 150f64.to_radians().cos();
    let mut folded = Vec::new();
    for (c, target) in targets.iter_mut().enumerate().skip(1) {
        let Some(j) = clip.parents[c] else { continue };
        // The bone before: the one that ends at `c`'s parent, or above it past zero-length
        // bones.
        let mut k = j;
        while clip.offsets[k].length() <= tiny {
            match clip.parents[k] {
                Some(p) => k = p,
                None => break,
            }
        }
        let Some(p) = clip.parents[k] else { continue };
        if target.is_none() || clip.offsets[c].length() <= tiny {
            continue;
        }
        let rest = clip.offsets[c].normalize().dot(clip.offsets[k].normalize());
        if rest > cos_fold {
            continue;
        }
        let mut cos: Vec<f64> = (0..clip.frames)
            .map(|t| {
                let at = |i: usize| world[t * n + i];
                (at(c) - at(j))
                    .normalize_or_zero()
                    .dot((at(k) - at(p)).normalize_or_zero())
            })
            .collect();
        cos.sort_by(f64::total_cmp);
        if cos.get(cos.len() / 2).is_some_and(|&m| m <= cos_fold) {
            *target = None;
            folded.push(clip.names[c].clone());
        }
    }
    folded
}

/// A bone from a joint to a joint or End Site below it.
#[derive(Clone, Copy)]
struct Link {
    /// The joint, or `joints + e` for End Site `e`.
    to: usize,
    /// From a child (not through a zero-length child).
    direct: bool,
}

/// Each joint's links: its children and End Sites of non-zero length, and through each
/// zero-length child that child's links (not direct).
fn links(clip: &Clip) -> Vec<Vec<Link>> {
    let n = clip.joints();
    let tiny = 1e-9 * clip.diameter().max(1e-12);
    let mut below = clip.children();
    for (e, site) in clip.end_sites.iter().enumerate() {
        below[site.parent].push(n + e);
    }
    let length = |k: usize| {
        if k < n {
            clip.offsets[k].length()
        } else {
            clip.end_sites[k - n].offset.length()
        }
    };
    let mut out = vec![Vec::new(); n];
    for (j, links) in out.iter_mut().enumerate() {
        let mut stack: Vec<(usize, bool)> = below[j].iter().map(|&k| (k, true)).collect();
        while let Some((k, direct)) = stack.pop() {
            if length(k) > tiny {
                links.push(Link { to: k, direct });
            } else if k < n {
                stack.extend(below[k].iter().map(|&g| (g, false)));
            }
        }
        links.sort_by_key(|l| l.to);
    }
    out
}

/// Which pair [`orient`] takes exactly (the longest direct one, else the longest), and how
/// many are direct: of the first vectors and kinds alone, so one answer serves every frame.
fn anchor(pairs: &[(DVec3, bool)]) -> (Option<usize>, usize) {
    let longest = |direct: bool| {
        (0..pairs.len())
            .filter(|&i| pairs[i].1 == direct)
            .max_by(|&a, &b| pairs[a].0.length().total_cmp(&pairs[b].0.length()))
    };
    let direct = pairs.iter().filter(|p| p.1).count();
    (longest(true).or_else(|| longest(false)), direct)
}

/// The rotation from `parent` that takes each pair's first vector onto its second: the
/// longest direct pair exactly (the smallest turn from `parent`), then a twist about it
/// that fits the other direct pairs where there are two or more, else the other pairs.
/// `anchor`: the pairs' [`anchor`].
fn orient(
    parent: DQuat,
    pairs: &[(DVec3, DVec3, bool)],
    (first, direct): (Option<usize>, usize),
) -> DQuat {
    let Some(first) = first else {
        return parent;
    };
    let (a, b, _) = pairs[first];
    let q = swing(parent * a, b) * parent;
    if pairs.len() == 1 {
        return q;
    }
    let axis = b.normalize();
    let (mut sin, mut cos) = (0.0, 0.0);
    for (i, &(a, b, d)) in pairs.iter().enumerate() {
        if i == first || (direct >= 2 && !d) {
            continue;
        }
        let a = q * a;
        let (a, b) = (a - axis * a.dot(axis), b - axis * b.dot(axis));
        sin += axis.dot(a.cross(b));
        cos += a.dot(b);
    }
    if sin.hypot(cos) < 1e-12 {
        return q;
    }
    (DQuat::from_axis_angle(axis, sin.atan2(cos)) * q).normalize()
}

/// The smallest rotation taking the direction of `a` onto that of `b`: [`between`]'s
/// formula (which takes vectors of any length), or for nearly opposite ones glam's arc.
///
/// [`between`]: crate::rotation::between
fn swing(a: DVec3, b: DVec3) -> DQuat {
    let lengths = (a.length_squared() * b.length_squared()).sqrt();
    let dot = a.dot(b);
    if dot < (-1.0 + 1e-6) * lengths {
        return DQuat::from_rotation_arc(a.normalize(), b.normalize());
    }
    let v = a.cross(b);
    DQuat::from_xyzw(v.x, v.y, v.z, lengths + dot).normalize()
}

/// The world rotation of each joint in the canonical pose: each turned to fit its named
/// links' directions (unnamed links and joints follow), then by `twists[j]` radians about
/// the direction of the bone it fits exactly. Also, for each joint whose named links leave
/// its turn about that bone free (one direction, or several along one line), that
/// direction.
fn rest_frames(
    clip: &Clip,
    links: &[Vec<Link>],
    targets: &[Option<DVec3>],
    twists: &[f64],
) -> (Vec<DQuat>, Vec<Option<DVec3>>) {
    let n = clip.joints();
    let mut frames = vec![DQuat::IDENTITY; n];
    let mut free = vec![None; n];
    for j in 0..n {
        let parent = clip.parents[j].map_or(DQuat::IDENTITY, |p| frames[p]);
        let pairs: Vec<_> = links[j]
            .iter()
            .filter_map(|l| {
                let named =
                    l.to.checked_sub(n)
                        .map_or(l.to, |e| clip.end_sites[e].parent);
                targets[named].map(|t| (bone(clip, l.to), t, l.direct))
            })
            .collect();
        // Links through a zero-length child turn with that child: fit them only where
        // fewer than two direct ones set the frame (as `orient` does in motion).
        let pairs: Vec<_> = if pairs.iter().filter(|p| p.2).count() >= 2 {
            pairs.into_iter().filter(|p| p.2).collect()
        } else {
            pairs
        };
        let kinds: Vec<(DVec3, bool)> = pairs.iter().map(|p| (p.0, p.2)).collect();
        let (first, direct) = anchor(&kinds);
        frames[j] = fit(orient(parent, &pairs, (first, direct)), &pairs);
        let Some(first) = first else { continue };
        let axis = pairs[first].1.normalize();
        if !spread(&kinds.iter().map(|k| k.0).collect::<Vec<_>>()) {
            free[j] = Some(axis);
        }
        if twists[j] != 0.0 {
            frames[j] = DQuat::from_axis_angle(axis, twists[j]) * frames[j];
        }
    }
    (frames, free)
}

/// The turn of each joint but the root about its free axis ([`rest_frames`]) that its
/// motion holds, in radians: the mean angle of its local rotations' turns about that axis
/// where it is beyond a quarter turn and steady (mean resultant length above 0.5), else 0.
/// The file's rest pose left such a turn to every frame (3ds Max exports every bone along
/// X, its turn about the bone arbitrary: the Labrador's thighs hold a half turn in 96% of
/// frames).
fn held_twists(clip: &Clip, free: &[Option<DVec3>]) -> Vec<f64> {
    let n = clip.joints();
    (0..n)
        .map(|j| {
            // A root's turn is where the clip faces, not a rest convention.
            let (Some(axis), Some(_)) = (free[j], clip.parents[j]) else {
                return 0.0;
            };
            let (mut sin, mut cos) = (0.0, 0.0);
            for t in 0..clip.frames {
                // The turn about `axis` is 2 atan2(s, w): its cosine and sine by the
                // double-angle formulas.
                let q = clip.rotations[t * n + j];
                let (s, w) = (q.xyz().dot(axis), q.w);
                let norm = (s * s + w * w).max(1e-300);
                sin += 2.0 * s * w / norm;
                cos += (w * w - s * s) / norm;
            }
            let mean = sin.atan2(cos);
            let steady = sin.hypot(cos) > 0.5 * clip.frames as f64;
            if steady && mean.abs() > std::f64::consts::FRAC_PI_2 {
                mean
            } else {
                0.0
            }
        })
        .collect()
}

/// The rotation that best takes each pair's first vector onto the direction of its second
/// (least squares, Horn's quaternion method by power iteration from `start`), where the
/// first vectors span a plane; else `start`.
fn fit(start: DQuat, pairs: &[(DVec3, DVec3, bool)]) -> DQuat {
    if !spread(&pairs.iter().map(|p| p.0).collect::<Vec<_>>()) {
        return start;
    }
    let mut m = [[0.0f64; 3]; 3];
    for (a, b, _) in pairs {
        let b = b.normalize();
        for (r, x) in m.iter_mut().zip(a.to_array()) {
            for (c, y) in r.iter_mut().zip(b.to_array()) {
                *c += x * y;
            }
        }
    }
    let [[xx, xy, xz], [yx, yy, yz], [zx, zy, zz]] = m;
    let shift: f64 = pairs.iter().map(|(a, ..)| a.length()).sum();
    let n = [
        [xx + yy + zz + shift, yz - zy, zx - xz, xy - yx],
        [yz - zy, xx - yy - zz + shift, xy + yx, zx + xz],
        [zx - xz, xy + yx, -xx + yy - zz + shift, yz + zy],
        [xy - yx, zx + xz, yz + zy, -xx - yy + zz + shift],
    ];
    let mut q = [start.w, start.x, start.y, start.z];
    for _ in 0..200 {
        let next: Vec<f64> = n
            .iter()
            .map(|row| row.iter().zip(&q).map(|(a, b)| a * b).sum())
            .collect();
        let norm = next.iter().map(|v| v * v).sum::<f64>().sqrt();
        q = [next[0], next[1], next[2], next[3]].map(|v| v / norm);
    }
    DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize()
}

/// The offset of link target `to` (a joint, or `joints + e` for End Site `e`).
fn bone(clip: &Clip, to: usize) -> DVec3 {
    match to.checked_sub(clip.joints()) {
        None => clip.offsets[to],
        Some(e) => clip.end_sites[e].offset,
    }
}

/// Whether the vectors span a plane (two of them at least about 6 degrees apart).
fn spread(vectors: &[DVec3]) -> bool {
    vectors.iter().enumerate().any(|(i, a)| {
        vectors[i + 1..]
            .iter()
            .any(|b| a.normalize().cross(b.normalize()).length() > 0.1)
    })
}

/// Poses the rest pose by `rest` (each joint's world rotation) and solves every frame's
/// local rotations again from its world rotations and positions (before the pass).
fn resolve(
    clip: &mut Clip,
    links: &[Vec<Link>],
    rest: &[DQuat],
    world_rotations: &[DQuat],
    world: &[DVec3],
) {
    let n = clip.joints();
    for j in 1..n {
        clip.offsets[j] = rest[clip.parents[j].unwrap_or(0)] * clip.offsets[j];
    }
    let old_sites: Vec<DVec3> = clip.end_sites.iter().map(|e| e.offset).collect();
    for e in &mut clip.end_sites {
        e.offset = rest[e.parent] * e.offset;
    }
    // A joint whose bones all go to its children and span a plane carries them rigidly:
    // its frame is its world rotation taken back by its rest turn (what `orient` finds).
    let rigid: Vec<Option<DQuat>> = (0..n)
        .map(|j| {
            let bones: Vec<DVec3> = links[j]
                .iter()
                .filter(|l| l.direct)
                .map(|l| bone(clip, l.to))
                .collect();
            (bones.len() == links[j].len() && spread(&bones)).then(|| rest[j].inverse())
        })
        .collect();
    let anchors: Vec<_> = links
        .iter()
        .map(|ls| {
            anchor(
                &ls.iter()
                    .map(|l| (bone(clip, l.to), l.direct))
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let mut frame = vec![DQuat::IDENTITY; n];
    let mut pairs = Vec::new();
    for t in 0..clip.frames {
        let at = |k: usize| {
            if k < n {
                world[t * n + k]
            } else {
                let p = clip.end_sites[k - n].parent;
                world[t * n + p] + world_rotations[t * n + p] * old_sites[k - n]
            }
        };
        for j in 0..n {
            let parent = clip.parents[j].map_or(DQuat::IDENTITY, |p| frame[p]);
            let local = if let [l] = links[j][..] {
                // One bone (never rigid): `orient`'s smallest turn, found in the parent's
                // frame.
                let local = swing(bone(clip, l.to), parent.inverse() * (at(l.to) - at(j)));
                frame[j] = parent * local;
                local
            } else {
                frame[j] = if let Some(back) = rigid[j] {
                    world_rotations[t * n + j] * back
                } else {
                    pairs.clear();
                    pairs.extend(
                        links[j]
                            .iter()
                            .map(|l| (bone(clip, l.to), at(l.to) - at(j), l.direct)),
                    );
                    orient(parent, &pairs, anchors[j])
                };
                parent.inverse() * frame[j]
            };
            clip.rotations[t * n + j] = local.normalize();
            if j > 0 {
                clip.translations[t * n + j] = clip.offsets[j];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CMU walk of samples/, its names standardized.
    fn walk() -> Clip {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/samples/cmu_02_01_walk.bvh");
        let mut clip =
            Clip::from_motion(&crate::ingest::bvh::read_file(path.as_ref()).unwrap().motion);
        let pipeline = crate::clean::config::LoadedPipeline::builtin();
        let cx = Context::new(&pipeline.pipeline);
        super::super::names_pass::Names.run(&mut clip, &cx).unwrap();
        clip
    }

    fn run(clip: &mut Clip) -> PassReport {
        let pipeline = crate::clean::config::LoadedPipeline::builtin();
        CanonicalRest
            .run(clip, &Context::new(&pipeline.pipeline))
            .unwrap()
    }

    fn farthest(a: &[DVec3], b: &[DVec3]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| x.distance(*y))
            .fold(0.0, f64::max)
    }

    /// The same motion on a rig whose joint frames are turned by `turn(j)` (as a rig with
    /// joint orients baked in): offsets `A_p o`, rotations `A_p R A_j^-1`.
    fn reframe(clip: &Clip, turn: impl Fn(usize) -> DQuat) -> Clip {
        let mut out = clip.clone();
        let n = clip.joints();
        let a: Vec<DQuat> = (0..n).map(turn).collect();
        for j in 1..n {
            out.offsets[j] = a[clip.parents[j].unwrap()] * clip.offsets[j];
        }
        for e in &mut out.end_sites {
            e.offset = a[e.parent] * e.offset;
        }
        for (i, r) in out.rotations.iter_mut().enumerate() {
            let j = i % n;
            let parent = clip.parents[j].map_or(DQuat::IDENTITY, |p| a[p]);
            *r = parent * *r * a[j].inverse();
            if j > 0 {
                out.translations[i] = out.offsets[j];
            }
        }
        out
    }

    #[test]
    fn world_positions_are_kept_and_named_bones_point_their_way() {
        let original = walk();
        let mut clip = original.clone();
        assert!(run(&mut clip).changed);
        let scale = original.diameter();
        assert!(farthest(&clip.world_positions(), &original.world_positions()) < 1e-9 * scale);
        for j in 1..clip.joints() {
            assert!((clip.offsets[j].length() - original.offsets[j].length()).abs() < 1e-9);
        }
        // The shin ends at the knee: straight down; the upper arm at the shoulder: left.
        let find = |name: &str| clip.canonical.iter().position(|c| c == name).unwrap();
        let dir = |name: &str| clip.offsets[find(name)].normalize();
        assert!(dir("LeftShin").distance(-DVec3::Y) < 1e-9);
        assert!(dir("RightForearm").distance(-DVec3::X) < 1e-9);
        assert!(dir("Head").distance(DVec3::Y) < 1e-9);
        // Put back on the file's own rest pose every joint is where it was, also after a
        // second run of the pass.
        let raw = original.on_raw_skeleton(&original);
        assert!(
            farthest(
                &clip.on_raw_skeleton(&original).world_positions(),
                &raw.world_positions()
            ) < 1e-9 * scale
        );
        let mut twice = clip.clone();
        run(&mut twice);
        assert!(
            farthest(
                &twice.on_raw_skeleton(&original).world_positions(),
                &raw.world_positions()
            ) < 1e-9 * scale
        );
    }

    #[test]
    fn rigs_that_differ_in_joint_frames_come_out_the_same() {
        let mut cmu = walk();
        // Every joint's frame turned its own way, as Bandai Namco's bone-aligned rig.
        let mut baked = reframe(&cmu, |j| {
            let k = j as f64;
            DQuat::from_euler(glam::EulerRot::ZYX, 0.7 * k, -1.3 + 0.4 * k, 2.0 - 0.9 * k)
        });
        let scale = cmu.diameter();
        assert!(farthest(&baked.world_positions(), &cmu.world_positions()) < 1e-9 * scale);
        assert!(
            farthest(&baked.offsets, &cmu.offsets) > 0.1 * scale,
            "it was reframed"
        );
        run(&mut cmu);
        run(&mut baked);
        assert!(farthest(&baked.offsets, &cmu.offsets) < 1e-9 * scale);
        let worst = cmu
            .rotations
            .iter()
            .zip(&baked.rotations)
            .map(|(a, b)| crate::rotation::geodesic_deg(*a, *b))
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "{worst} degrees apart");
    }

    #[test]
    fn the_fit_finds_a_known_rotation() {
        let r = DQuat::from_euler(glam::EulerRot::YXZ, 0.8, -0.4, 2.5);
        let a = [
            DVec3::X,
            DVec3::new(0.0, 2.0, 0.5),
            DVec3::new(-1.0, -1.0, 3.0),
        ];
        let pairs: Vec<_> = a.iter().map(|&v| (v, r * v * 3.0, true)).collect();
        let got = fit(DQuat::IDENTITY, &pairs);
        assert!(crate::rotation::geodesic_deg(got, r) < 1e-6);
    }

    #[test]
    fn a_bone_folded_back_on_its_parent_keeps_its_fold() {
        // Spine2 returns to the hips (as OpenCollar's mSpine2); the spine above bends.
        let mut bvh = String::from(
            "HIERARCHY\nROOT Hips\n{ OFFSET 0 0 0\n\
             CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\
             JOINT Spine1\n{ OFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n\
             JOINT Spine2\n{ OFFSET 0 -1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n\
             JOINT Spine\n{ OFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n\
             JOINT Chest\n{ OFFSET 0 2 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n\
             End Site\n{ OFFSET 0 1 0\n}\n}\n}\n}\n}\n}\nMOTION\nFrames: 20\n\
             Frame Time: 0.0333333\n",
        );
        for t in 0..20 {
            let bend = 20.0 * (t as f64 / 3.0).sin();
            bvh.push_str(&format!(
                "0 0 0 {bend} 0 0 0 0 0 0 0 0 0 {bend} 0 0 {bend} 0\n"
            ));
        }
        let motion = crate::ingest::bvh::read(bvh.as_bytes()).unwrap().motion;
        let original = Clip::from_motion(&motion);
        let mut clip = original.clone();
        let report = run(&mut clip);
        assert!(
            report.notes.iter().any(|n| n.contains("Spine2")),
            "{:?}",
            report.notes
        );
        let scale = original.diameter();
        assert!(farthest(&clip.world_positions(), &original.world_positions()) < 1e-9 * scale);
        // Straightened, Spine1 would turn half a turn to fold Spine2 back down.
        let worst = clip
            .rotations
            .iter()
            .map(|r| crate::rotation::geodesic_deg(*r, DQuat::IDENTITY))
            .fold(0.0, f64::max);
        assert!(worst < 45.0, "a joint turns {worst} degrees");
    }

    #[test]
    fn a_rig_without_names_is_left_alone() {
        let mut clip = walk();
        clip.canonical = clip.names.iter().map(|n| format!("x{n}")).collect();
        let before = clip.clone();
        assert!(!run(&mut clip).changed);
        assert_eq!(clip, before);
    }

    #[test]
    fn a_tail_makes_the_pose_a_quadruped_one() {
        assert_eq!(direction("Spine2", true), Some(DVec3::Z));
        assert_eq!(direction("Spine2", false), Some(DVec3::Y));
        assert_eq!(direction("RightForearm", true), Some(-DVec3::Y));
        assert_eq!(direction("RightForearm", false), Some(-DVec3::X));
        assert_eq!(direction("Tail3", true), Some(-DVec3::Z));
        assert_eq!(direction("Hips", false), None);
    }
}

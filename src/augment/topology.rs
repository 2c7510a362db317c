//! Topology augmentation: another skeleton for the same motion. Each operation keeps the
//! world position of every joint both skeletons share exactly, and returns, for each joint
//! of the new skeleton, the joint of the source it is (`None` for an inserted joint), so a
//! pair is exact ground truth for motion transfer.

use glam::DQuat;

use crate::clean::Clip;

/// A new skeleton's clip and, per joint, the source joint it is.
#[derive(Clone, Debug)]
pub struct Perturbed {
    pub clip: Clip,
    pub source_joints: Vec<Option<usize>>,
}

/// The last `k` joints of the chain that ends at `leaf`, a joint without children: the
/// leaf, then its parents while they have one child (never the root). `None` when `leaf`
/// is not a leaf or the chain is shorter than `k`.
#[must_use]
pub fn leaf_chain(clip: &Clip, leaf: usize, k: usize) -> Option<Vec<usize>> {
    let children = clip.children();
    if !children[leaf].is_empty() || clip.parents[leaf].is_none() {
        return None;
    }
    let mut chain = vec![leaf];
    while chain.len() < k {
        let p = clip.parents[*chain.last()?]?;
        if clip.parents[p].is_none() || children[p].len() != 1 {
            return None;
        }
        chain.push(p);
    }
    Some(chain)
}

/// The clip without the last `k` joints of the chain ending at `leaf` (see
/// [`leaf_chain`]); the last one removed becomes an End Site of its parent where that has
/// none.
pub fn drop_leaf_chain(clip: &Clip, leaf: usize, k: usize) -> Result<Perturbed, String> {
    let chain = leaf_chain(clip, leaf, k)
        .ok_or_else(|| format!("no chain of {k} joints ends at {:?}", clip.names[leaf]))?;
    let mut out = clip.clone();
    let mut source_joints: Vec<Option<usize>> = (0..clip.joints()).map(Some).collect();
    // Leaves first, so each removed joint is a leaf when it goes.
    for &d in &chain {
        let at = source_joints
            .iter()
            .position(|&s| s == Some(d))
            .expect("kept");
        out.remove_joint(at);
        source_joints.remove(at);
    }
    Ok(Perturbed {
        clip: out,
        source_joints,
    })
}

/// The clip with a joint inserted on the bone to `child` (not the root), at `alpha` of its
/// length from the parent, with the identity as its local rotation; it is named after the
/// child with `Mid` appended and placed just before it.
pub fn split_bone(clip: &Clip, child: usize, alpha: f64) -> Result<Perturbed, String> {
    let n = clip.joints();
    let Some(parent) = clip.parents[child] else {
        return Err("the root has no bone to split".into());
    };
    let bone = clip.offsets[child];
    if bone.length() == 0.0 {
        return Err(format!("the bone to {:?} has no length", clip.names[child]));
    }
    let shift = |j: usize| if j >= child { j + 1 } else { j };
    let mut out = clip.clone();
    let insert = |v: &mut Vec<String>| v.insert(child, format!("{}Mid", v[child]));
    insert(&mut out.names);
    insert(&mut out.canonical);
    out.parents = (0..=n)
        .map(|j| match j {
            _ if j == child => Some(parent),
            _ if j == child + 1 => Some(child),
            _ => clip.parents[if j > child { j - 1 } else { j }].map(shift),
        })
        .collect();
    out.offsets.insert(child, alpha * bone);
    out.offsets[child + 1] = bone - alpha * bone;
    out.orders.insert(child, clip.orders[child]);
    out.moving.insert(child, false);
    out.unmapped = clip.unmapped.iter().map(|&j| shift(j)).collect();
    for e in &mut out.end_sites {
        e.parent = shift(e.parent);
    }
    out.rotations = Vec::with_capacity(clip.frames * (n + 1));
    out.translations = Vec::with_capacity(clip.frames * (n + 1));
    for t in 0..clip.frames {
        let frame = t * n..(t + 1) * n;
        let (rotations, translations) = (&clip.rotations[frame.clone()], &clip.translations[frame]);
        out.rotations.extend(&rotations[..child]);
        out.rotations.push(DQuat::IDENTITY);
        out.rotations.extend(&rotations[child..]);
        out.translations.extend(&translations[..child]);
        out.translations.push(alpha * bone);
        out.translations.push(translations[child] - alpha * bone);
        out.translations.extend(&translations[child + 1..]);
    }
    let mut source_joints: Vec<Option<usize>> = (0..n).map(Some).collect();
    source_joints.insert(child, None);
    Ok(Perturbed {
        clip: out,
        source_joints,
    })
}

/// The clip with the children of `joint` (at least two) in another order: their subtrees
/// are laid out rotated left by `by` (1 <= by < children), the rest in depth-first order.
pub fn reorder_siblings(clip: &Clip, joint: usize, by: usize) -> Result<Perturbed, String> {
    let n = clip.joints();
    let children = clip.children();
    let k = children[joint].len();
    if k < 2 || by == 0 || by >= k {
        return Err(format!(
            "{:?} has {k} children: nothing to reorder by {by}",
            clip.names[joint]
        ));
    }
    // Depth-first order with `joint`'s children rotated; roots (only one) first.
    let mut order = Vec::with_capacity(n);
    let mut stack: Vec<usize> = (0..n)
        .filter(|&j| clip.parents[j].is_none())
        .rev()
        .collect();
    while let Some(j) = stack.pop() {
        order.push(j);
        let mut kids = children[j].clone();
        if j == joint {
            kids.rotate_left(by);
        }
        stack.extend(kids.iter().rev());
    }
    let mut new_index = vec![0; n];
    for (i, &j) in order.iter().enumerate() {
        new_index[j] = i;
    }
    let mut out = clip.clone();
    out.names = permute(&clip.names, &order);
    out.canonical = permute(&clip.canonical, &order);
    out.parents = order
        .iter()
        .map(|&j| clip.parents[j].map(|p| new_index[p]))
        .collect();
    out.offsets = permute(&clip.offsets, &order);
    out.orders = permute(&clip.orders, &order);
    out.moving = permute(&clip.moving, &order);
    out.unmapped = clip.unmapped.iter().map(|&j| new_index[j]).collect();
    for e in &mut out.end_sites {
        e.parent = new_index[e.parent];
    }
    out.end_sites.sort_by_key(|e| e.parent);
    out.rotations = clip
        .rotations
        .chunks_exact(n)
        .flat_map(|f| permute(f, &order))
        .collect();
    out.translations = clip
        .translations
        .chunks_exact(n)
        .flat_map(|f| permute(f, &order))
        .collect();
    Ok(Perturbed {
        clip: out,
        source_joints: order.into_iter().map(Some).collect(),
    })
}

/// `v` in the order of `order` (new index -> old index).
fn permute<T: Clone>(v: &[T], order: &[usize]) -> Vec<T> {
    order.iter().map(|&j| v[j].clone()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::augment::tests::legs_clip;

    /// Every shared joint is where the source had it, at every frame.
    fn assert_shared_joints_stay(source: &Clip, p: &Perturbed) {
        let (n, m) = (source.joints(), p.clip.joints());
        let (a, b) = (source.world_positions(), p.clip.world_positions());
        for t in 0..source.frames {
            for (i, s) in p.source_joints.iter().enumerate() {
                if let Some(s) = s {
                    assert!(b[t * m + i].distance(a[t * n + s]) < 1e-12, "joint {i}");
                    assert_eq!(p.clip.names[i], source.names[*s]);
                }
            }
        }
        for (j, parent) in p.clip.parents.iter().enumerate() {
            assert!(parent.is_none_or(|p| p < j), "parents precede children");
        }
    }

    #[test]
    fn dropping_a_chain_keeps_the_rest() {
        let clip = legs_clip();
        assert_eq!(leaf_chain(&clip, 3, 2), Some(vec![3, 2]));
        assert_eq!(leaf_chain(&clip, 3, 3), None, "never the root");
        assert_eq!(leaf_chain(&clip, 2, 1), None, "not a leaf");
        let p = drop_leaf_chain(&clip, 3, 2).unwrap();
        assert_eq!(p.clip.names, ["Hips", "Spine", "RightLeg", "RightFoot"]);
        assert_eq!(p.source_joints, [Some(0), Some(1), Some(4), Some(5)]);
        assert_shared_joints_stay(&clip, &p);
    }

    #[test]
    fn splitting_a_bone_inserts_a_still_joint() {
        let clip = legs_clip();
        let p = split_bone(&clip, 3, 0.25).unwrap();
        assert_eq!(p.clip.names[3], "LeftFootMid");
        assert_eq!(p.clip.parents[3], Some(2));
        assert_eq!(p.clip.parents[4], Some(3));
        assert_eq!(p.clip.parents[5], Some(0));
        assert!((p.clip.diameter() - clip.diameter()).abs() < 1e-12);
        assert_shared_joints_stay(&clip, &p);
        assert!(split_bone(&clip, 0, 0.5).is_err());
    }

    #[test]
    fn reordering_siblings_moves_whole_subtrees() {
        let clip = legs_clip();
        let p = reorder_siblings(&clip, 0, 1).unwrap();
        assert_eq!(
            p.clip.names,
            [
                "Hips",
                "LeftLeg",
                "LeftFoot",
                "RightLeg",
                "RightFoot",
                "Spine"
            ]
        );
        assert_shared_joints_stay(&clip, &p);
        assert!(reorder_siblings(&clip, 1, 1).is_err());
    }
}

//! Moving the root to another joint of the body, exactly in world space.

use glam::{DQuat, DVec3};

use super::Clip;
use crate::kinematics;
use crate::rotation::EulerOrder;

impl Clip {
    /// Makes joint `h` the root. The path from the old root down to `h` is reversed; each
    /// reversed edge `a -> b` (b was a's child) gets a pivot joint at b's position whose
    /// frame is a's world frame, so that a hangs from it with the constant offset
    /// `-t_b` (a single joint cannot: a's offset seen from b's frame is `-R_b^-1 t_b`,
    /// which turns with b). Every original joint keeps its world position and rotation.
    /// Returns the number of pivots added, or `None` when a joint on the path below the
    /// root translates (its reversed offset would vary).
    pub fn reroot(&mut self, h: usize) -> Option<usize> {
        let mut path = vec![h];
        while let Some(p) = self.parents[*path.last().expect("not empty")] {
            path.push(p);
        }
        path.reverse(); // old root first, h last
        if path.len() < 2 || path[1..].iter().any(|&j| self.moving[j]) {
            return None;
        }
        let n = self.joints();
        let (rot, pos) =
            kinematics::forward_kinematics(&self.parents, &self.rotations, &self.translations);
        // New joints: the originals, then one pivot per reversed edge. Each has a parent
        // (new indexing by old ids for now) and, per frame, a world frame and position.
        // Pivot i sits at path[i + 1] with the frame of path[i].
        let pivots = path.len() - 1;
        let mut parent: Vec<Option<usize>> = self.parents.clone();
        parent.extend(std::iter::repeat_n(None, pivots));
        for i in 0..pivots {
            let (a, b) = (path[i], path[i + 1]);
            parent[n + i] = Some(b);
            parent[a] = Some(n + i);
        }
        parent[h] = None;
        let frame = |t: usize, j: usize| -> (DQuat, DVec3) {
            if j < n {
                (rot[t * n + j], pos[t * n + j])
            } else {
                let i = j - n;
                (rot[t * n + path[i]], pos[t * n + path[i + 1]])
            }
        };
        // Depth-first order from h, so parents precede children.
        let total = n + pivots;
        let mut children = vec![Vec::new(); total];
        for (j, p) in parent.iter().enumerate() {
            if let Some(p) = p {
                children[*p].push(j);
            }
        }
        let mut order = Vec::with_capacity(total);
        let mut stack = vec![h];
        while let Some(j) = stack.pop() {
            order.push(j);
            stack.extend(children[j].iter().rev());
        }
        let mut index = vec![0; total];
        for (new, &old) in order.iter().enumerate() {
            index[old] = new;
        }
        let mut rotations = Vec::with_capacity(self.frames * total);
        let mut translations = Vec::with_capacity(self.frames * total);
        for t in 0..self.frames {
            for &j in &order {
                let (g, p) = frame(t, j);
                match parent[j] {
                    None => {
                        rotations.push(g);
                        translations.push(p);
                    }
                    Some(q) => {
                        let (gq, pq) = frame(t, q);
                        rotations.push(gq.inverse() * g);
                        translations.push(gq.inverse() * (p - pq));
                    }
                }
            }
        }
        let name = |j: usize, names: &[String]| {
            if j < n {
                names[j].clone()
            } else {
                format!("{}_pivot", names[path[j - n + 1]])
            }
        };
        self.names = order.iter().map(|&j| name(j, &self.names)).collect();
        self.canonical = order.iter().map(|&j| name(j, &self.canonical)).collect();
        self.orders = order
            .iter()
            .map(|&j| {
                if j < n {
                    self.orders[j]
                } else {
                    EulerOrder::ZXY
                }
            })
            .collect();
        self.moving = (0..total).map(|k| k == 0).collect();
        self.parents = order.iter().map(|&j| parent[j].map(|p| index[p])).collect();
        self.offsets = translations[..total].to_vec();
        for e in &mut self.end_sites {
            e.parent = index[e.parent];
        }
        self.end_sites.sort_by_key(|e| e.parent);
        self.unmapped = self.unmapped.iter().map(|&j| index[j]).collect();
        self.rotations = rotations;
        self.translations = translations;
        Some(pivots)
    }
}

#[cfg(test)]
mod tests {
    use crate::clean::clip::tests::moving_clip;

    #[test]
    fn rerooting_keeps_every_joint_in_place_with_constant_offsets() {
        // tiny(): Hips -> Spine -> Head, Hips -> LeftLeg; root it at Head.
        let mut c = moving_clip();
        c.moving = vec![true, false, false, false];
        let before = c.clone();
        assert_eq!(c.reroot(2), Some(2));
        assert_eq!(c.names[0], "Head");
        assert_eq!(c.joints(), 6);
        let (wb, wa) = (before.world_positions(), c.world_positions());
        for (j, name) in before.names.iter().enumerate() {
            let k = c.names.iter().position(|n| n == name).unwrap();
            for t in 0..c.frames {
                assert!(
                    wa[t * 6 + k].distance(wb[t * 4 + j]) < 1e-9,
                    "{name} at {t}"
                );
            }
        }
        for j in 1..6 {
            for t in 1..c.frames {
                assert!(c.translations[t * 6 + j].distance(c.translations[j]) < 1e-9);
            }
            assert!(c.parents[j].unwrap() < j);
        }
    }
}

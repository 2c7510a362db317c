//! Rotations: BVH Euler channels, unit quaternions and the 6D representation.
//!
//! Conventions: column vectors (`v' = R v`), right-handed axes, angles in BVH files are
//! degrees. Euler channels compose left to right, intrinsic: `Zrotation Xrotation
//! Yrotation` is `R = Rz(z) * Rx(x) * Ry(y)`.

use glam::{DMat3, DQuat, DVec3};

/// A coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// The index of the axis: X = 0, Y = 1, Z = 2.
    #[must_use]
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }

    /// The axis letter, `'X'`, `'Y'` or `'Z'`.
    #[must_use]
    pub fn letter(self) -> char {
        ['X', 'Y', 'Z'][self.index()]
    }

    /// The rotation by `angle_rad` radians about this axis.
    #[must_use]
    pub fn rotation(self, angle_rad: f64) -> DQuat {
        // glam's `from_rotation_x` and co., with the sine and cosine of the half angle from
        // one call of musl's `sincos` (the `libm` crate): 1.5x as fast as the C library's
        // `sin` and `cos`, which every Euler channel of every frame goes through.
        let (s, c) = libm::sincos(angle_rad * 0.5);
        match self {
            Axis::X => DQuat::from_xyzw(s, 0.0, 0.0, c),
            Axis::Y => DQuat::from_xyzw(0.0, s, 0.0, c),
            Axis::Z => DQuat::from_xyzw(0.0, 0.0, s, c),
        }
    }
}

/// The six three-axis (Tait-Bryan) Euler orders, intrinsic, composed left to right.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EulerOrder {
    XYZ,
    XZY,
    YXZ,
    YZX,
    ZXY,
    ZYX,
}

impl EulerOrder {
    /// All six orders.
    pub const ALL: [EulerOrder; 6] = [
        EulerOrder::XYZ,
        EulerOrder::XZY,
        EulerOrder::YXZ,
        EulerOrder::YZX,
        EulerOrder::ZXY,
        EulerOrder::ZYX,
    ];

    /// The axes in composition order.
    #[must_use]
    pub fn axes(self) -> [Axis; 3] {
        use Axis::{X, Y, Z};
        match self {
            EulerOrder::XYZ => [X, Y, Z],
            EulerOrder::XZY => [X, Z, Y],
            EulerOrder::YXZ => [Y, X, Z],
            EulerOrder::YZX => [Y, Z, X],
            EulerOrder::ZXY => [Z, X, Y],
            EulerOrder::ZYX => [Z, Y, X],
        }
    }

    /// The order whose axes are `axes`, when they are three distinct axes.
    #[must_use]
    pub fn from_axes(axes: &[Axis]) -> Option<EulerOrder> {
        EulerOrder::ALL.into_iter().find(|o| o.axes() == axes)
    }

    /// The order's name, e.g. `"ZXY"`.
    #[must_use]
    pub fn name(self) -> String {
        self.axes().iter().map(|a| a.letter()).collect()
    }
}

/// The rotation `R = R_a0(angle_0) * R_a1(angle_1) * ...`: BVH's left-to-right, intrinsic
/// composition, with angles in degrees. Any sequence of axes is accepted (BVH joints may
/// have one, two or three rotation channels).
#[must_use]
pub fn euler_to_quat(axes: &[Axis], angles_deg: &[f64]) -> DQuat {
    axes.iter()
        .zip(angles_deg)
        .fold(DQuat::IDENTITY, |q, (axis, angle)| {
            q * axis.rotation(angle.to_radians())
        })
}

/// Angles in degrees `[a, b, c]` with `R_A(a) R_B(b) R_C(c) == q` for `order` = ABC.
/// The middle angle is in [-90, 90]; at gimbal lock (middle angle +-90) the last angle is 0.
#[must_use]
pub fn quat_to_euler(q: DQuat, order: EulerOrder) -> [f64; 3] {
    let m = DMat3::from_quat(q.normalize());
    let r = |row: usize, col: usize| m.col(col)[row];
    let [i, j, k] = order.axes().map(Axis::index);
    // s = +1 for cyclic orders (XYZ, YZX, ZXY), -1 otherwise: e_i x e_j = s e_k.
    let s = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
    let cos_b = r(i, i).hypot(r(i, j));
    let b = (s * r(i, k)).atan2(cos_b);
    let (a, c) = if cos_b > 1e-12 {
        ((-s * r(j, k)).atan2(r(k, k)), (-s * r(i, j)).atan2(r(i, i)))
    } else {
        // Gimbal lock: R = R_i(a) R_j(b) with c = 0; column j of R is R_i(a) e_j.
        ((s * r(k, j)).atan2(r(j, j)), 0.0)
    };
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

/// The 6D rotation representation (Zhou et al. 2019): the first column of the rotation
/// matrix, then the second, `[R00, R10, R20, R01, R11, R21]`.
#[must_use]
pub fn quat_to_rot6d(q: DQuat) -> [f64; 6] {
    let x = q * DVec3::X;
    let y = q * DVec3::Y;
    [x.x, x.y, x.z, y.x, y.y, y.z]
}

/// The rotation whose first two matrix columns are the Gram-Schmidt orthonormalization of
/// the two 3-vectors in `r6` (Zhou et al. 2019). Degenerate input (a zero or parallel
/// column) gives the identity.
#[must_use]
pub fn rot6d_to_quat(r6: [f64; 6]) -> DQuat {
    let a1 = DVec3::new(r6[0], r6[1], r6[2]);
    let a2 = DVec3::new(r6[3], r6[4], r6[5]);
    let Some(b1) = a1.try_normalize() else {
        return DQuat::IDENTITY;
    };
    let Some(b2) = (a2 - b1.dot(a2) * b1).try_normalize() else {
        return DQuat::IDENTITY;
    };
    DQuat::from_mat3(&DMat3::from_cols(b1, b2, b1.cross(b2))).normalize()
}

/// The shortest-arc rotation taking `a` to `b` (HumanML3D's `qbetween`: cross product and
/// `|a||b| + a.b`, normalized); accurate near the identity, undefined for opposite vectors.
#[must_use]
pub fn between(a: DVec3, b: DVec3) -> DQuat {
    let v = a.cross(b);
    let w = (a.length_squared() * b.length_squared()).sqrt() + a.dot(b);
    DQuat::from_xyzw(v.x, v.y, v.z, w).normalize()
}

/// The rotation angle between two rotations, in degrees, in [0, 180]: the geodesic
/// distance `arccos((tr(R^T R') - 1) / 2)`, computed stably from quaternions.
#[must_use]
pub fn geodesic_deg(a: DQuat, b: DQuat) -> f64 {
    // 2 atan2(|v|, |w|) of the relative rotation: accurate near 0, unlike acos.
    let r = a.conjugate() * b;
    (2.0 * r.xyz().length().atan2(r.w.abs())).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DQuat, b: DQuat) -> bool {
        geodesic_deg(a, b) < 1e-9
    }

    #[test]
    fn between_turns_a_onto_b_to_full_precision_near_the_identity() {
        let (a, b) = (
            DVec3::new(0.3, -1.0, 0.2).normalize(),
            DVec3::new(-0.5, 0.1, 0.9).normalize(),
        );
        assert!((between(a, b) * a - b).length() < 1e-12);
        let c = (a + DVec3::new(1e-7, 0.0, 0.0)).normalize();
        assert!((between(a, c) * a - c).length() < 1e-15);
    }

    #[test]
    fn channels_compose_left_to_right() {
        use Axis::{X, Y, Z};
        let q = euler_to_quat(&[Z, X, Y], &[10.0, 20.0, 30.0]);
        let expected = DQuat::from_rotation_z(10f64.to_radians())
            * DQuat::from_rotation_x(20f64.to_radians())
            * DQuat::from_rotation_y(30f64.to_radians());
        assert!(close(q, expected));
    }

    #[test]
    fn every_order_round_trips() {
        for order in EulerOrder::ALL {
            let angles = [35.0, -62.0, 147.0];
            let q = euler_to_quat(&order.axes(), &angles);
            let back = quat_to_euler(q, order);
            for (a, b) in angles.iter().zip(back) {
                assert!((a - b).abs() < 1e-9, "{order:?}: {angles:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn gimbal_lock_keeps_the_rotation() {
        for order in EulerOrder::ALL {
            for b in [90.0, -90.0] {
                let q = euler_to_quat(&order.axes(), &[40.0, b, -25.0]);
                let back = quat_to_euler(q, order);
                assert!(close(euler_to_quat(&order.axes(), &back), q), "{order:?}");
                assert_eq!(back[2], 0.0);
            }
        }
    }

    #[test]
    fn rot6d_is_the_first_two_columns() {
        let q = DQuat::from_rotation_z(90f64.to_radians());
        let r6 = quat_to_rot6d(q);
        let expected = [0.0, 1.0, 0.0, -1.0, 0.0, 0.0];
        for (a, b) in r6.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12);
        }
        assert!(close(rot6d_to_quat(r6), q));
    }

    #[test]
    fn rot6d_decode_orthonormalizes() {
        let q = DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0);
        let mut r6 = quat_to_rot6d(q);
        r6.iter_mut().take(3).for_each(|v| *v *= 3.0);
        for i in 0..3 {
            r6[3 + i] += 0.5 * r6[i];
        }
        assert!(close(rot6d_to_quat(r6), q));
        assert_eq!(rot6d_to_quat([0.0; 6]), DQuat::IDENTITY);
    }
}

//! Property tests: rotation round trips and forward kinematics against a naive reference.

use glam::{DMat4, DQuat, DVec3};
use proptest::prelude::*;
use uvu::features::{max_position_error, motion_to_theta, theta_to_motion};
use uvu::kinematics::{forward_kinematics, global_to_local, local_to_global};
use uvu::rotation::{
    EulerOrder, euler_to_quat, geodesic_deg, quat_to_euler, quat_to_rot6d, rot6d_to_quat,
};
use uvu::{Channel, Motion, Skeleton};

fn order() -> impl Strategy<Value = EulerOrder> {
    proptest::sample::select(EulerOrder::ALL.to_vec())
}

fn angle() -> impl Strategy<Value = f64> {
    prop_oneof![
        -360.0..360.0f64,
        Just(0.0),
        Just(90.0),
        Just(-90.0),
        Just(180.0),
        Just(-180.0),
    ]
}

fn quat() -> impl Strategy<Value = DQuat> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("not too short to normalize", |(x, y, z, w)| {
            x * x + y * y + z * z + w * w > 1e-3
        })
        .prop_map(|(x, y, z, w)| DQuat::from_xyzw(x, y, z, w).normalize())
}

proptest! {
    #[test]
    fn euler_round_trips_in_every_order(order in order(), a in angle(), b in angle(), c in angle()) {
        let q = euler_to_quat(&order.axes(), &[a, b, c]);
        let back = euler_to_quat(&order.axes(), &quat_to_euler(q, order));
        prop_assert!(geodesic_deg(q, back) < 1e-7, "{order:?} {a} {b} {c}");
    }

    #[test]
    fn gimbal_lock_angles_round_trip(order in order(), a in angle(), up in any::<bool>(), c in angle()) {
        let b = if up { 90.0 } else { -90.0 };
        let q = euler_to_quat(&order.axes(), &[a, b, c]);
        let e = quat_to_euler(q, order);
        prop_assert!(geodesic_deg(q, euler_to_quat(&order.axes(), &e)) < 1e-7);
        prop_assert!((e[1].abs() - 90.0).abs() < 1e-6);
    }

    #[test]
    fn q_and_minus_q_are_one_rotation(order in order(), q in quat()) {
        let e1 = quat_to_euler(q, order);
        let e2 = quat_to_euler(-q, order);
        let (q1, q2) = (euler_to_quat(&order.axes(), &e1), euler_to_quat(&order.axes(), &e2));
        prop_assert!(geodesic_deg(q1, q2) < 1e-7);
        prop_assert!(geodesic_deg(q1, q) < 1e-7);
        let (r1, r2) = (quat_to_rot6d(q), quat_to_rot6d(-q));
        prop_assert!(r1.iter().zip(&r2).all(|(a, b)| (a - b).abs() < 1e-12));
    }

    #[test]
    fn euler_matches_the_matrix_product(order in order(), a in angle(), b in angle(), c in angle()) {
        let axes = order.axes();
        let m = [a, b, c].iter().zip(axes).fold(DMat4::IDENTITY, |m, (angle, axis)| {
            let r = match axis.index() {
                0 => DMat4::from_rotation_x(angle.to_radians()),
                1 => DMat4::from_rotation_y(angle.to_radians()),
                _ => DMat4::from_rotation_z(angle.to_radians()),
            };
            m * r
        });
        let q = euler_to_quat(&axes, &[a, b, c]);
        let v = DVec3::new(0.3, -1.2, 2.5);
        prop_assert!((q * v).distance(m.transform_vector3(v)) < 1e-12);
    }

    #[test]
    fn rot6d_round_trips(q in quat()) {
        prop_assert!(geodesic_deg(rot6d_to_quat(quat_to_rot6d(q)), q) < 1e-7);
    }

    #[test]
    fn fk_matches_a_naive_per_frame_reference(
        (parents, local) in tree_and_pose(),
    ) {
        let (rotations, translations): (Vec<DQuat>, Vec<DVec3>) = local.into_iter().unzip();
        let (world_rot, world_pos) = forward_kinematics(&parents, &rotations, &translations);
        let j = parents.len();
        for t in 0..rotations.len() / j {
            for k in 0..j {
                // Walk up to the root, composing 4x4 matrices: world = M_root ... M_k.
                let mut m = DMat4::IDENTITY;
                let mut at = Some(k);
                while let Some(i) = at {
                    let local = DMat4::from_rotation_translation(
                        rotations[t * j + i], translations[t * j + i]);
                    m = local * m;
                    at = parents[i];
                }
                let p = m.transform_point3(DVec3::ZERO);
                prop_assert!(p.distance(world_pos[t * j + k]) < 1e-9);
                let r = DQuat::from_mat4(&m);
                prop_assert!(geodesic_deg(r, world_rot[t * j + k]) < 1e-6);
            }
        }
        let back = global_to_local(&parents, &local_to_global(&parents, &rotations));
        for (a, b) in back.iter().zip(&rotations) {
            prop_assert!(geodesic_deg(*a, *b) < 1e-7);
        }
    }

    #[test]
    fn theta_round_trips(
        (parents, local) in tree_and_pose(),
        order in order(),
    ) {
        let j = parents.len();
        let skeleton = Skeleton {
            names: (0..j).map(|i| format!("j{i}")).collect(),
            offsets: local[..j].iter().map(|(_, t)| *t).collect(),
            channels: vec![order.axes().map(Channel::rotation).to_vec(); j],
            parents,
            end_sites: Vec::new(),
        };
        let roots: Vec<DVec3> = local.iter().step_by(j).map(|(_, t)| *t * 10.0).collect();
        let rotations: Vec<DQuat> = local.iter().map(|(q, _)| *q).collect();
        let m = Motion::from_rotations(skeleton, 1.0 / 30.0, &roots, &rotations);
        let theta = motion_to_theta(&m).unwrap();
        let back = theta_to_motion(&theta, &m.skeleton, m.frame_time_s).unwrap();
        prop_assert!(max_position_error(&m, &back) < 1e-4);
    }
}

/// A random tree (each parent precedes its child) and 1-4 frames of local poses.
fn tree_and_pose() -> impl Strategy<Value = (Vec<Option<usize>>, Vec<(DQuat, DVec3)>)> {
    (1usize..12, 1usize..5).prop_flat_map(|(joints, frames)| {
        let parents = (0..joints)
            .map(|j| {
                if j == 0 {
                    Just(None).boxed()
                } else {
                    (0..j).prop_map(Some).boxed()
                }
            })
            .collect::<Vec<_>>();
        let pose = proptest::collection::vec(
            (quat(), (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64))
                .prop_map(|(q, (x, y, z))| (q, DVec3::new(x, y, z))),
            joints * frames,
        );
        (parents, pose)
    })
}

//! The metrics against an independent NumPy/SciPy implementation (tests/metrics_reference.py)
//! on random data: MPJPE, MPJPE-NT, GeoDist on a random skeleton and motion, FID
//! (scipy.linalg.sqrtm), R-Precision@1/2/3 and the matching score on the same batches.

mod common;

use std::path::Path;
use std::process::Command;

use glam::{DQuat, DVec3};
use serde_json::json;
use uvu::features::theta_from_rotations;
use uvu::metrics::{self, Matrix, Rng};

fn uniform(rng: &mut Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

fn random_quat(rng: &mut Rng, scale: f64) -> DQuat {
    let axis = DVec3::new(uniform(rng), uniform(rng), uniform(rng)).normalize();
    DQuat::from_axis_angle(axis, scale * uniform(rng) * std::f64::consts::PI)
}

fn random_matrix(rng: &mut Rng, rows: usize, cols: usize, shift: f64) -> Matrix {
    let mut m = Matrix::zeros(rows, cols);
    for i in 0..rows {
        for k in 0..cols {
            // Correlated columns, so the covariances are not diagonal.
            let v = uniform(rng)
                + 0.5
                    * m.data
                        .get(i * cols + k.saturating_sub(1))
                        .copied()
                        .unwrap_or(0.0);
            m.set(i, k, v + shift);
        }
    }
    m
}

fn rows(m: &Matrix) -> Vec<Vec<f64>> {
    (0..m.rows).map(|i| m.row(i).to_vec()).collect()
}

#[test]
fn metrics_match_numpy_and_scipy() {
    let Some(python) = common::python(&["numpy", "scipy"]) else {
        return;
    };
    let mut rng = Rng::new(42);
    let (frames, joints) = (50, 12);
    let parents: Vec<Option<usize>> = (0..joints).map(|j| (j > 0).then(|| rng.below(j))).collect();
    let offsets: Vec<DVec3> = (0..joints)
        .map(|_| DVec3::new(uniform(&mut rng), uniform(&mut rng), uniform(&mut rng)) * 0.3)
        .collect();
    let rotations: Vec<DQuat> = (0..frames * joints)
        .map(|_| random_quat(&mut rng, 1.0))
        .collect();
    let noisy: Vec<DQuat> = rotations
        .iter()
        .map(|q| *q * random_quat(&mut rng, 0.05))
        .collect();
    let roots: Vec<DVec3> = (0..frames)
        .map(|t| DVec3::new(0.02 * t as f64, 0.9, 0.0))
        .collect();
    let drift: Vec<DVec3> = roots
        .iter()
        .enumerate()
        .map(|(t, r)| *r + DVec3::X * 0.001 * (t * t) as f64)
        .collect();
    let truth = theta_from_rotations(joints, &rotations, &roots);
    let pred = theta_from_rotations(joints, &noisy, &drift);
    let errors = metrics::motion_errors(&parents, &offsets, &truth, &pred);

    let (real, generated) = (
        random_matrix(&mut rng, 200, 16, 0.0),
        random_matrix(&mut rng, 150, 16, 0.3),
    );
    let fid = metrics::fid(&real, &generated);
    let text = random_matrix(&mut rng, 100, 8, 0.0);
    let mut motion = text.clone();
    motion
        .data
        .iter_mut()
        .for_each(|v| *v += 0.8 * uniform(&mut rng));
    let mut order: Vec<usize> = (0..100).collect();
    Rng::new(7).shuffle(&mut order);
    let retrieval = metrics::embedding::retrieval_in_order(&text, &motion, 32, &order).unwrap();

    let case = json!({
        "parents": parents.iter().map(|p| p.map_or(-1, |p| p as i64)).collect::<Vec<_>>(),
        "offsets": offsets.iter().flat_map(|o| o.to_array()).collect::<Vec<_>>(),
        "truth": truth.values, "pred": pred.values, "start": truth.start_position.to_array(),
        "real": rows(&real), "gen": rows(&generated),
        "text": rows(&text), "motion": rows(&motion), "order": order,
    });
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("case.json");
    std::fs::write(&file, case.to_string()).unwrap();
    let out = Command::new(python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/metrics_reference.py"))
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let want: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let close = |name: &str, got: f64, tol: f64| {
        let w = want[name].as_f64().unwrap();
        assert!(
            (got - w).abs() <= tol * w.abs().max(1e-12),
            "{name}: uvu {got}, numpy {w}"
        );
    };
    close("mpjpe", errors.mpjpe, 1e-9);
    close("mpjpe_nt", errors.mpjpe_nt, 1e-9);
    close("geodist_deg", errors.geodist_deg, 1e-6);
    close("fid", fid, 1e-6);
    close("matching_score", retrieval.matching_score, 1e-12);
    let rp: Vec<f64> = serde_json::from_value(want["r_precision"].clone()).unwrap();
    assert_eq!(rp, retrieval.r_precision.to_vec());
    assert!(
        errors.mpjpe > 0.01 && fid > 0.1 && rp[0] > 0.0 && rp[0] < 1.0,
        "a case worth checking"
    );
}

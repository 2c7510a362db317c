//! Keyframe interpolation: FBX animation curves and glTF animation samplers.
//!
//! Both hold the first key's value before it and the last key's after it.

use glam::{DQuat, DVec4};

/// How an FBX curve goes from one key to the next (`KeyAttrFlags`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FbxInterp {
    /// Holds the key's value (`eInterpolationConstant`); `next`: the next key's value
    /// (`eConstantNext`).
    Constant { next: bool },
    /// A straight line to the next key (`eInterpolationLinear`).
    Linear,
    /// A cubic Hermite segment (`eInterpolationCubic`) with the key's right slope and the
    /// next key's left slope, in value units per second (`KeyAttrDataFloat` 0 and 1).
    /// Tangent weights and TCB parameters are not applied: the segment is the unweighted
    /// Hermite curve of those two slopes.
    Cubic {
        right_slope: f64,
        next_left_slope: f64,
    },
}

impl FbxInterp {
    /// The interpolation of `KeyAttrFlags` bits and its data (4 floats; the first two
    /// are the slopes).
    #[must_use]
    pub fn from_flags(flags: i32, data: [f64; 2]) -> FbxInterp {
        const CONSTANT: i32 = 0x2;
        const LINEAR: i32 = 0x4;
        const CUBIC: i32 = 0x8;
        const CONSTANT_NEXT: i32 = 0x100;
        if flags & CONSTANT != 0 {
            FbxInterp::Constant {
                next: flags & CONSTANT_NEXT != 0,
            }
        } else if flags & CUBIC != 0 {
            FbxInterp::Cubic {
                right_slope: data[0],
                next_left_slope: data[1],
            }
        } else if flags & LINEAR != 0 {
            FbxInterp::Linear
        } else {
            // No interpolation bit: the FBX SDK's default is cubic; without slopes we
            // take the straight line.
            FbxInterp::Linear
        }
    }
}

/// One FBX animation curve: key times (seconds), values, and each key's interpolation
/// to the next.
#[derive(Clone, Debug, PartialEq)]
pub struct FbxCurve {
    pub times_s: Vec<f64>,
    pub values: Vec<f64>,
    pub interp: Vec<FbxInterp>,
}

impl FbxCurve {
    /// The curve's value at `t` seconds.
    #[must_use]
    pub fn eval(&self, t: f64) -> f64 {
        let n = self.times_s.len().min(self.values.len());
        if n == 0 {
            return 0.0;
        }
        let k = segment(&self.times_s[..n], t);
        let Some(k) = k else {
            return if t <= self.times_s[0] {
                self.values[0]
            } else {
                self.values[n - 1]
            };
        };
        let (t0, t1) = (self.times_s[k], self.times_s[k + 1]);
        let (v0, v1) = (self.values[k], self.values[k + 1]);
        let h = t1 - t0;
        let u = (t - t0) / h;
        match self.interp.get(k).copied().unwrap_or(FbxInterp::Linear) {
            FbxInterp::Constant { next: false } => v0,
            FbxInterp::Constant { next: true } => v1,
            FbxInterp::Linear => v0 + (v1 - v0) * u,
            FbxInterp::Cubic {
                right_slope,
                next_left_slope,
            } => hermite(v0, h * right_slope, v1, h * next_left_slope, u),
        }
    }
}

/// The key segment `k` with `times[k] <= t < times[k + 1]`; `None` outside the keys.
fn segment<T: Copy + Into<f64>>(times: &[T], t: f64) -> Option<usize> {
    let n = times.len();
    if n < 2 || t < times[0].into() || t >= times[n - 1].into() {
        return None;
    }
    let k = times.partition_point(|&x| x.into() <= t);
    Some(k - 1)
}

/// The cubic Hermite curve from `p0` (tangent `m0`) to `p1` (tangent `m1`) at `u` in
/// [0, 1]; tangents are per unit of `u`.
#[must_use]
pub fn hermite(p0: f64, m0: f64, p1: f64, m1: f64, u: f64) -> f64 {
    let (u2, u3) = (u * u, u * u * u);
    (2.0 * u3 - 3.0 * u2 + 1.0) * p0
        + (u3 - 2.0 * u2 + u) * m0
        + (-2.0 * u3 + 3.0 * u2) * p1
        + (u3 - u2) * m1
}

/// glTF sampler interpolation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GltfInterp {
    Step,
    /// Linear; spherical linear for rotations.
    Linear,
    /// Cubic Hermite with the in- and out-tangents stored beside each value.
    CubicSpline,
}

/// A glTF sampler: key times (seconds) and outputs. For `CubicSpline`, `outputs` holds
/// triplets (in-tangent, value, out-tangent) per key, as the file stores them. Vectors are
/// padded to four components; rotations are quaternions `[x, y, z, w]`.
#[derive(Clone, Debug, PartialEq)]
pub struct GltfSampler {
    pub times_s: Vec<f64>,
    pub outputs: Vec<DVec4>,
    pub interp: GltfInterp,
    pub rotation: bool,
}

impl GltfSampler {
    fn value(&self, k: usize) -> DVec4 {
        match self.interp {
            GltfInterp::CubicSpline => self.outputs[3 * k + 1],
            _ => self.outputs[k],
        }
    }

    /// The number of keys the outputs can serve.
    fn keys(&self) -> usize {
        let by_outputs = match self.interp {
            GltfInterp::CubicSpline => self.outputs.len() / 3,
            _ => self.outputs.len(),
        };
        self.times_s.len().min(by_outputs)
    }

    /// The sampled value at `t` seconds (rotations normalized).
    #[must_use]
    pub fn eval(&self, t: f64) -> DVec4 {
        let n = self.keys();
        if n == 0 {
            return if self.rotation { DVec4::W } else { DVec4::ZERO };
        }
        let out = match segment(&self.times_s[..n], t) {
            None if t <= self.times_s[0] => self.value(0),
            None => self.value(n - 1),
            Some(k) => {
                let (t0, t1) = (self.times_s[k], self.times_s[k + 1]);
                let u = (t - t0) / (t1 - t0);
                let (a, b) = (self.value(k), self.value(k + 1));
                match self.interp {
                    GltfInterp::Step => a,
                    GltfInterp::Linear if self.rotation => {
                        let (qa, qb) = (DQuat::from_vec4(a), DQuat::from_vec4(b));
                        DVec4::from(qa.normalize().slerp(qb.normalize(), u))
                    }
                    GltfInterp::Linear => a + (b - a) * u,
                    GltfInterp::CubicSpline => {
                        // glTF 2.0 Appendix C: tangents are scaled by the key interval.
                        let h = t1 - t0;
                        let m0 = self.outputs[3 * k + 2] * h;
                        let m1 = self.outputs[3 * (k + 1)] * h;
                        let mut v = DVec4::ZERO;
                        for i in 0..4 {
                            v[i] = hermite(a[i], m0[i], b[i], m1[i], u);
                        }
                        v
                    }
                }
            }
        };
        if self.rotation {
            out.normalize_or(DVec4::W)
        } else {
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(interp: FbxInterp) -> FbxCurve {
        FbxCurve {
            times_s: vec![0.0, 1.0, 3.0],
            values: vec![10.0, 20.0, 0.0],
            interp: vec![interp; 3],
        }
    }

    #[test]
    fn fbx_constant_linear_and_cubic_segments() {
        let c = curve(FbxInterp::Constant { next: false });
        assert_eq!(c.eval(0.5), 10.0);
        assert_eq!(c.eval(2.9), 20.0);
        assert_eq!(curve(FbxInterp::Constant { next: true }).eval(0.5), 20.0);
        let l = curve(FbxInterp::Linear);
        assert_eq!(l.eval(0.25), 12.5);
        assert_eq!(l.eval(2.0), 10.0);
        assert_eq!(l.eval(-1.0), 10.0);
        assert_eq!(l.eval(5.0), 0.0);
        assert_eq!(l.eval(1.0), 20.0);
        // Slopes of the straight line give the straight line back.
        let c = FbxCurve {
            interp: vec![
                FbxInterp::Cubic {
                    right_slope: 10.0,
                    next_left_slope: 10.0,
                };
                3
            ],
            ..curve(FbxInterp::Linear)
        };
        assert!((c.eval(0.25) - 12.5).abs() < 1e-12);
        // Flat slopes: an ease in / out, halfway at the middle.
        let flat = FbxCurve {
            interp: vec![
                FbxInterp::Cubic {
                    right_slope: 0.0,
                    next_left_slope: 0.0,
                };
                3
            ],
            ..curve(FbxInterp::Linear)
        };
        assert!((flat.eval(0.5) - 15.0).abs() < 1e-12);
        assert!(flat.eval(0.1) < 12.5 * 0.5 + 10.0);
    }

    #[test]
    fn fbx_flags() {
        assert_eq!(
            FbxInterp::from_flags(0x2 | 0x100, [0.0; 2]),
            FbxInterp::Constant { next: true }
        );
        assert_eq!(FbxInterp::from_flags(0x4, [0.0; 2]), FbxInterp::Linear);
        assert_eq!(
            FbxInterp::from_flags(0x8 | 0x400, [1.0, 2.0]),
            FbxInterp::Cubic {
                right_slope: 1.0,
                next_left_slope: 2.0
            }
        );
    }

    #[test]
    fn gltf_step_linear_slerp_and_cubic_spline() {
        let times = vec![0.0, 2.0];
        let lin = GltfSampler {
            times_s: times.clone(),
            outputs: vec![DVec4::ZERO, DVec4::new(2.0, 4.0, 6.0, 0.0)],
            interp: GltfInterp::Linear,
            rotation: false,
        };
        assert_eq!(lin.eval(0.5), DVec4::new(0.5, 1.0, 1.5, 0.0));
        assert_eq!(lin.eval(9.0), DVec4::new(2.0, 4.0, 6.0, 0.0));
        let step = GltfSampler {
            interp: GltfInterp::Step,
            ..lin.clone()
        };
        assert_eq!(step.eval(1.9), DVec4::ZERO);
        let half = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let rot = GltfSampler {
            times_s: times.clone(),
            outputs: vec![DVec4::W, DVec4::from(half)],
            interp: GltfInterp::Linear,
            rotation: true,
        };
        let mid = DQuat::from_vec4(rot.eval(1.0));
        let want = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_4);
        assert!(mid.angle_between(want) < 1e-12);
        // Tangents of the line (1 unit per second) on values 0 and 2 give the line.
        let cubic = GltfSampler {
            times_s: times,
            outputs: vec![
                DVec4::X,
                DVec4::ZERO,
                DVec4::X,
                DVec4::X,
                DVec4::new(2.0, 0.0, 0.0, 0.0),
                DVec4::X,
            ],
            interp: GltfInterp::CubicSpline,
            rotation: false,
        };
        assert!((cubic.eval(0.5).x - 0.5).abs() < 1e-12);
        assert!((cubic.eval(1.5).x - 1.5).abs() < 1e-12);
    }
}

//! The classic analytic inverse kinematics of the Universal Robots family
//! (standard D-H, `α = (π/2, 0, 0, π/2, −π/2, 0)`, `a1 = a4 = a5 = a6 = 0`,
//! `d2 = d3 = 0`), derived in the D-H frames:
//! - the wrist centre `p5 = p6 − d6 z6` lies at `d4` from the plane of the
//!   arm: `p5 · (s1, −c1, 0) = d4`, two `θ1`;
//! - `z6 · z1 = cos θ5` with `z1 = (s1, −c1, 0)`: `p6 · z1 = d4 + d6 c5`, two `θ5`;
//! - `z1` in frame 6 is `(s5 c6, −s5 s6, c5)`: `θ6 = atan2(−y6·z1, x6·z1)`
//!   (when `s5 ≈ 0` the wrist is singular and `θ6` is taken from the seed);
//! - `T14 = A1⁻¹ T06 (A5 A6)⁻¹` is a planar 2-link chain in `x1 y1`:
//!   two `θ3` from the law of cosines, then `θ2`, and `θ4 = φ − θ2 − θ3` with
//!   `φ` the angle of `T14` about `z1`.
//!
//! Eight branches; [`UrIk::solve_near`] returns the one nearest a seed
//! (each joint taken modulo 2π to the value nearest the seed's).

use nalgebra::Vector3;

use crate::robot::Model;
use crate::se3::{pose_from_parts, rot_x, rot_z, rotation_matrix, Pose};

/// The D-H lengths of a UR arm (mm).
#[derive(Debug, Clone, Copy)]
pub struct UrIk {
    /// D-H `d_1`: height of the shoulder above the base `{R_0}` along `z_0` (mm).
    pub d1: f64,
    /// D-H `a_2`: upper-arm length along `x_2` (mm, negative on UR arms).
    pub a2: f64,
    /// D-H `a_3`: forearm length along `x_3` (mm, negative on UR arms).
    pub a3: f64,
    /// D-H `d_4`: offset of the wrist from the plane of the arm, along `z_3` (mm).
    pub d4: f64,
    /// D-H `d_5`: wrist 1 to wrist 2 offset along `z_4` (mm).
    pub d5: f64,
    /// D-H `d_6`: wrist 2 to the flange along `z_5` (mm).
    pub d6: f64,
}

fn a(theta: f64, d: f64, a: f64, alpha: f64) -> Pose {
    let r = rot_z(theta) * rot_x(alpha);
    pose_from_parts(
        &r,
        &(rot_z(theta) * Vector3::new(a, 0.0, 0.0) + Vector3::new(0.0, 0.0, d)),
    )
}

const H: f64 = std::f64::consts::FRAC_PI_2;
const ALPHA: [f64; 6] = [H, 0.0, 0.0, H, -H, 0.0];

impl UrIk {
    /// The UR structure of a serial model's nominal transforms, if it has it.
    pub fn from_model(model: &Model) -> Option<UrIk> {
        if model.limbs.len() != 1 || model.limbs[0].joints.len() != 6 {
            return None;
        }
        let t = &model.limbs[0].transforms;
        if (t[0].to_homogeneous() - Pose::identity().to_homogeneous()).amax() > 1e-9 {
            return None;
        }
        let mut d = [0.0; 6];
        let mut aa = [0.0; 6];
        // transforms[i] (i = 1..5) = Tz(d_i) Tx(a_i) Rx(α_i), transforms[6] = Tz(d6)
        for i in 0..6 {
            let p = t[i + 1].translation.vector;
            d[i] = p.z;
            aa[i] = p.x;
            let alpha = if i < 5 { ALPHA[i] } else { 0.0 };
            let want = a(0.0, d[i], aa[i], alpha);
            if (t[i + 1].to_homogeneous() - want.to_homogeneous()).amax() > 1e-9 {
                return None;
            }
        }
        if aa[0] != 0.0
            || aa[3] != 0.0
            || aa[4] != 0.0
            || aa[5] != 0.0
            || d[1] != 0.0
            || d[2] != 0.0
        {
            return None;
        }
        Some(UrIk {
            d1: d[0],
            a2: aa[1],
            a3: aa[2],
            d4: d[3],
            d5: d[4],
            d6: d[5],
        })
    }

    /// Forward kinematics of the D-H chain (flange in base).
    pub fn fk(&self, q: &[f64]) -> Pose {
        let d = [self.d1, 0.0, 0.0, self.d4, self.d5, self.d6];
        let aa = [0.0, self.a2, self.a3, 0.0, 0.0, 0.0];
        (0..6).fold(Pose::identity(), |g, i| g * a(q[i], d[i], aa[i], ALPHA[i]))
    }

    /// All branches (up to 8) for the flange pose `t06` in the base; `seed6`
    /// gives θ6 where the wrist is singular.
    /// When no branch reaches the pose exactly but the arm is stretched
    /// just beyond reach (|cos θ3| ≤ 1 + 1e-3), the clamped branches are
    /// returned instead, as seeds for a local solver.
    pub fn solve_all(&self, t06: &Pose, seed6: f64) -> Vec<[f64; 6]> {
        let mut out = Vec::new();
        let mut near = Vec::new();
        let r = rotation_matrix(t06);
        let p6 = t06.translation.vector;
        let z6 = r.column(2).into_owned();
        let p5 = p6 - z6 * self.d6;
        let rho = (p5.x * p5.x + p5.y * p5.y).sqrt();
        if rho < self.d4.abs() {
            return out;
        }
        let psi = p5.y.atan2(p5.x);
        let s = (self.d4 / rho).asin();
        for th1 in [psi + s, psi + std::f64::consts::PI - s] {
            let (s1, c1) = th1.sin_cos();
            let w = Vector3::new(s1, -c1, 0.0);
            let c5 = ((p6.dot(&w) - self.d4) / self.d6).clamp(-1.0, 1.0);
            for sign5 in [1.0, -1.0] {
                let th5 = sign5 * c5.acos();
                let s5 = th5.sin();
                let th6 = if s5.abs() < 1e-10 {
                    seed6
                } else {
                    let x6 = r.column(0).dot(&w);
                    let y6 = r.column(1).dot(&w);
                    (-y6 / s5).atan2(x6 / s5)
                };
                let a1 = a(th1, self.d1, 0.0, ALPHA[0]);
                let a5 = a(th5, self.d5, 0.0, ALPHA[4]);
                let a6 = a(th6, self.d6, 0.0, 0.0);
                let t14 = a1.inverse() * t06 * (a5 * a6).inverse();
                let p = t14.translation.vector;
                let r14 = rotation_matrix(&t14);
                let phi = r14[(1, 0)].atan2(r14[(0, 0)]);
                let c3 = (p.x * p.x + p.y * p.y - self.a2 * self.a2 - self.a3 * self.a3)
                    / (2.0 * self.a2 * self.a3);
                // a stretched arm just beyond reach still seeds the damped IK
                if c3.abs() > 1.0 + 1e-3 {
                    continue;
                }
                let exact = c3.abs() <= 1.0;
                let c3 = c3.clamp(-1.0, 1.0);
                for sign3 in [1.0, -1.0] {
                    let th3 = sign3 * c3.acos();
                    let th2 =
                        p.y.atan2(p.x) - (self.a3 * th3.sin()).atan2(self.a2 + self.a3 * th3.cos());
                    let th4 = phi - th2 - th3;
                    let q = [th1, th2, th3, th4, th5, th6];
                    if exact {
                        out.push(q);
                    } else {
                        near.push(q);
                    }
                }
            }
        }
        if out.is_empty() {
            near
        } else {
            out
        }
    }

    /// The branch nearest `seed`, each joint moved by whole turns to the value nearest the seed's.
    pub fn solve_near(&self, t06: &Pose, seed: &[f64]) -> Option<[f64; 6]> {
        let tau = std::f64::consts::TAU;
        self.solve_all(t06, seed[5])
            .into_iter()
            .map(|mut q| {
                for i in 0..6 {
                    q[i] += ((seed[i] - q[i]) / tau).round() * tau;
                }
                q
            })
            .min_by(|x, y| {
                let dx: f64 = x.iter().zip(seed).map(|(a, b)| (a - b).powi(2)).sum();
                let dy: f64 = y.iter().zip(seed).map(|(a, b)| (a - b).powi(2)).sum();
                dx.total_cmp(&dy)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_branch_reaches_the_pose_and_one_is_the_original() {
        let ik = UrIk {
            d1: 127.3,
            a2: -612.0,
            a3: -572.3,
            d4: 163.941,
            d5: 115.7,
            d6: 92.2,
        };
        let mut k = 0.3;
        for _ in 0..50 {
            k += 0.7;
            let q: Vec<f64> = (0..6)
                .map(|i| ((k * (i as f64 + 1.3)).sin()) * 3.0)
                .collect();
            let t = ik.fk(&q);
            let all = ik.solve_all(&t, q[5]);
            assert!(!all.is_empty());
            for s in &all {
                let e = (ik.fk(s).to_homogeneous() - t.to_homogeneous()).amax();
                assert!(e < 1e-8, "branch misses by {e:e}");
            }
            let near = ik.solve_near(&t, &q).unwrap();
            let d = near
                .iter()
                .zip(&q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(d < 1e-7, "nearest branch is not the original: {d:e}");
        }
    }
}

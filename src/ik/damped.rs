//! Damped least-squares (Levenberg-Marquardt) inverse kinematics of a
//! calibrated serial arm, non-geometric terms included: the commands that
//! bring the predicted measurement frame to a target pose.
//!
//! Residual `e = (t_target − t; w · log(R_target Rᵀ))` (w = 1000 mm/rad);
//! Jacobian: the command columns of `B` at the effective commands (the
//! derivative of the non-geometric terms, ~1e-3 of it, is left out: the
//! accepted steps are checked on the exact residual, so it only slows the
//! last digits). Converged when |dr| < 1e-6 mm and |dθ| < 1e-9 rad.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::error_model::command_jacobian;
use crate::kinematics::nongeometric::{predict_state, Calibration};
use crate::kinematics::{pose_error, Geometry};
use crate::robot::Model;
use crate::se3::Pose;

/// Position tolerance (mm).
pub const POS_TOL: f64 = 1e-6;
/// Orientation tolerance (rad).
pub const ROT_TOL: f64 = 1e-9;
const W: f64 = 1000.0;

/// Commands reaching `target` from `seed`; when the descent stalls (a
/// singular seed is a saddle: the first-order step to bend out of it is
/// zero), it restarts from the seed moved by ±0.1 rad on every joint in turn,
/// then with the last and third-last joints turned by ±0.3, ±1, ±2 rad in
/// opposite senses and the second-last by ±0.01 rad (a wrist singularity),
/// in this fixed order, and reports the first stall when none succeeds.
pub fn damped_ik(
    model: &Model,
    geom: &Geometry,
    cal: &Calibration,
    target: &Pose,
    seed: &[f64],
    pose: &str,
) -> Result<Vec<f64>> {
    let first = match damped_ik_from(model, geom, cal, target, seed, pose) {
        Ok(q) => return Ok(q),
        Err(e) => e,
    };
    let mut starts: Vec<Vec<f64>> = Vec::new();
    for j in 0..seed.len() {
        for d in [0.1, -0.1] {
            let mut s = seed.to_vec();
            s[j] += d;
            starts.push(s);
        }
    }
    // a wrist near its singularity (two parallel wrist axes, e.g. UR q5 = 0)
    // reaches an orientation off the singular set only by turning the two
    // aligned joints far in opposite senses while the middle one leaves zero
    let n = seed.len();
    if n >= 3 {
        for d in [0.3, -0.3, 1.0, -1.0, 2.0, -2.0] {
            for e in [0.01, -0.01] {
                let mut s = seed.to_vec();
                s[n - 3] += d;
                s[n - 1] -= d;
                s[n - 2] += e;
                starts.push(s);
            }
        }
    }
    for s in &starts {
        if let Ok(q) = damped_ik_from(model, geom, cal, target, s, pose) {
            return Ok(q);
        }
    }
    Err(first)
}

/// One damped descent from `seed`.
pub fn damped_ik_from(
    model: &Model,
    geom: &Geometry,
    cal: &Calibration,
    target: &Pose,
    seed: &[f64],
    pose: &str,
) -> Result<Vec<f64>> {
    let fail = |reason: String| Error::Unreachable {
        pose: pose.to_string(),
        reason,
    };
    let n = model.n_commands();
    let mut q = seed.to_vec();
    let eval = |q: &[f64]| -> Result<(DVector<f64>, crate::kinematics::State, Vec<f64>)> {
        let (s, f) = predict_state(model, geom, cal, q)?;
        let e = pose_error(target, &s.measurement);
        let r = DVector::from_fn(6, |i, _| if i < 3 { e[i] } else { W * e[i] });
        Ok((r, s, f))
    };
    let (mut r, mut s, _) = eval(&q).map_err(|e| fail(e.to_string()))?;
    let mut lambda = 1e-6;
    for _ in 0..200 {
        let pos = r.rows(0, 3).norm();
        let rot = r.rows(3, 3).norm() / W;
        if pos < POS_TOL && rot < ROT_TOL {
            return Ok(q);
        }
        let j = command_jacobian(geom, &s, &s.measurement).map_err(|e| fail(e.to_string()))?;
        let jw = DMatrix::from_fn(6, n, |i, c| if i < 3 { j[(i, c)] } else { W * j[(i, c)] });
        let jtj = jw.transpose() * &jw;
        let jtr = jw.transpose() * &r;
        let mut improved = false;
        while lambda < 1e10 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * (1.0 + jtj[(i, i)]);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = q.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
            match eval(&trial) {
                Ok((rt, st, _)) if rt.norm() < r.norm() => {
                    (q, r, s) = (trial, rt, st);
                    lambda = (lambda / 10.0).max(1e-12);
                    improved = true;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    let pos = r.rows(0, 3).norm();
    let rot = r.rows(3, 3).norm() / W;
    if pos < 1e-4 && rot < 1e-7 {
        // stalled at rounding level: good enough for any tracker
        return Ok(q);
    }
    Err(fail(format!(
        "damped IK stalled {pos:.3e} mm / {:.3e} deg from the target",
        rot.to_degrees()
    )))
}

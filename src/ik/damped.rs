//! Damped least-squares (Levenberg-Marquardt) inverse kinematics of a
//! calibrated serial arm, non-geometric terms included: the commands that
//! bring the predicted measurement frame to a target pose.
//!
//! Residual `e = (t_target − t; w · log(R_target Rᵀ))` (w =
//! [`ROT_WEIGHT`] = 1000 mm/rad unless told otherwise); the descent
//! minimises `|e|²`, the weighted pose error.
//! Jacobian: the command columns of `B` at the effective commands (the
//! derivative of the non-geometric terms, ~1e-3 of it, is left out: the
//! accepted steps are checked on the exact residual, so it only slows the
//! last digits), or central differences of the exact residual
//! ([`DescentOptions::exact_jacobian`], for a minimum that is not a zero).
//! Converged when |dr| < 1e-6 mm and |dθ| < 1e-9 rad.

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
/// A descent that stalls closer than this to the target (mm) has reached
/// it: stalled at rounding level, far below any tracker's resolution.
pub const STALL_POS_TOL: f64 = 1e-4;
/// The orientation counterpart of [`STALL_POS_TOL`] (rad).
pub const STALL_ROT_TOL: f64 = 1e-7;
/// The default weight of the orientation error against the position error
/// (mm per rad): 1 mrad counts as 1 mm, about what an orientation error
/// does to a point 1 m from the flange, and the weight the calibration's
/// residual uses.
pub const ROT_WEIGHT: f64 = 1000.0;

/// How one damped descent runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DescentOptions {
    /// Weight of the orientation error (mm per rad), [`ROT_WEIGHT`] by default.
    pub rot_weight: f64,
    /// Central differences of the exact residual for the Jacobian (six
    /// more evaluations per step pairs) instead of the analytic command
    /// columns that leave the non-geometric derivative out: needed to land
    /// on the true minimum of a target that cannot be reached.
    pub exact_jacobian: bool,
    /// Steps before the descent stops (default 200).
    pub max_iterations: usize,
}

impl Default for DescentOptions {
    fn default() -> Self {
        DescentOptions {
            rot_weight: ROT_WEIGHT,
            exact_jacobian: false,
            max_iterations: 200,
        }
    }
}

/// Where one damped descent stopped.
#[derive(Debug, Clone, PartialEq)]
pub struct Descent {
    /// The commands reached (mm, rad; command order).
    pub commands: Vec<f64>,
    /// Position error left (mm).
    pub pos_mm: f64,
    /// Orientation error left (rad).
    pub rot_rad: f64,
}

impl Descent {
    /// The weighted pose error `|dr|² + (w |dθ|)²` (mm²).
    pub fn cost(&self, rot_weight: f64) -> f64 {
        self.pos_mm.powi(2) + (rot_weight * self.rot_rad).powi(2)
    }

    /// Whether the target is reached: within [`STALL_POS_TOL`] and [`STALL_ROT_TOL`].
    pub fn reached(&self) -> bool {
        self.pos_mm < STALL_POS_TOL && self.rot_rad < STALL_ROT_TOL
    }
}

/// The starts [`damped_ik`] tries after `seed`, in order: the seed moved
/// by ±0.1 rad on every joint in turn, then with the last and third-last
/// joints turned by ±0.3, ±1, ±2 rad in opposite senses and the
/// second-last by ±0.01 rad (a wrist singularity).
pub fn restarts(seed: &[f64]) -> Vec<Vec<f64>> {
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
    starts
}

/// Commands reaching `target` from `seed`; when the descent stalls (a
/// singular seed is a saddle: the first-order step to bend out of it is
/// zero), it restarts from [`restarts`] of the seed in their fixed order,
/// and reports the first stall when none succeeds.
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
    for s in &restarts(seed) {
        if let Ok(q) = damped_ik_from(model, geom, cal, target, s, pose) {
            return Ok(q);
        }
    }
    Err(first)
}

/// One damped descent from `seed` that must reach the target.
///
/// # Errors
/// [`Error::Unreachable`] naming `pose` when the seed cannot be evaluated
/// (a joint outside its limits) or the descent stalls short of the target.
pub fn damped_ik_from(
    model: &Model,
    geom: &Geometry,
    cal: &Calibration,
    target: &Pose,
    seed: &[f64],
    pose: &str,
) -> Result<Vec<f64>> {
    let d = damped_descent(
        model,
        geom,
        cal,
        target,
        seed,
        pose,
        &DescentOptions::default(),
    )?;
    if d.reached() {
        return Ok(d.commands);
    }
    Err(Error::Unreachable {
        pose: pose.to_string(),
        reason: format!(
            "damped IK stalled {:.3e} mm / {:.3e} deg from the target",
            d.pos_mm,
            d.rot_rad.to_degrees()
        ),
    })
}

/// One damped descent from `seed`, returning where it stopped: on the
/// target (within [`POS_TOL`], [`ROT_TOL`]), or where no damped step
/// lowers the weighted error any more, or after `opts.max_iterations` steps.
/// Every accepted step is evaluated exactly, so the commands never leave
/// the joint limits.
///
/// # Errors
/// [`Error::Unreachable`] naming `pose` when the seed itself cannot be
/// evaluated (a joint outside its limits, wrong length).
pub fn damped_descent(
    model: &Model,
    geom: &Geometry,
    cal: &Calibration,
    target: &Pose,
    seed: &[f64],
    pose: &str,
    opts: &DescentOptions,
) -> Result<Descent> {
    let fail = |reason: String| Error::Unreachable {
        pose: pose.to_string(),
        reason,
    };
    let w = opts.rot_weight;
    let n = model.n_commands();
    let mut q = seed.to_vec();
    let eval = |q: &[f64]| -> Result<(DVector<f64>, crate::kinematics::State)> {
        let (s, _) = predict_state(model, geom, cal, q)?;
        let e = pose_error(target, &s.measurement);
        let r = DVector::from_fn(6, |i, _| if i < 3 { e[i] } else { w * e[i] });
        Ok((r, s))
    };
    let (mut r, mut s) = eval(&q).map_err(|e| fail(e.to_string()))?;
    let mut lambda = 1e-6;
    for _ in 0..opts.max_iterations {
        let pos = r.rows(0, 3).norm();
        let rot = r.rows(3, 3).norm() / w;
        if pos < POS_TOL && rot < ROT_TOL {
            break;
        }
        let jw = if opts.exact_jacobian {
            match difference_jacobian(&q, &eval) {
                Some(j) => j,
                None => break,
            }
        } else {
            let j = command_jacobian(geom, &s, &s.measurement).map_err(|e| fail(e.to_string()))?;
            DMatrix::from_fn(6, n, |i, c| if i < 3 { j[(i, c)] } else { w * j[(i, c)] })
        };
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
                Ok((rt, st)) if rt.norm() < r.norm() => {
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
    Ok(Descent {
        commands: q,
        pos_mm: r.rows(0, 3).norm(),
        rot_rad: r.rows(3, 3).norm() / w,
    })
}

/// `−∂r/∂q` by central differences (step 1e-7 rad or mm), the sign of the
/// analytic command columns; None when a side step leaves the limits.
fn difference_jacobian<S>(
    q: &[f64],
    eval: &impl Fn(&[f64]) -> Result<(DVector<f64>, S)>,
) -> Option<DMatrix<f64>> {
    const H: f64 = 1e-7;
    let mut j = DMatrix::zeros(6, q.len());
    for c in 0..q.len() {
        let mut a = q.to_vec();
        let mut b = q.to_vec();
        a[c] += H;
        b[c] -= H;
        let (ra, _) = eval(&a).ok()?;
        let (rb, _) = eval(&b).ok()?;
        j.set_column(c, &(-(ra - rb) / (2.0 * H)));
    }
    Some(j)
}

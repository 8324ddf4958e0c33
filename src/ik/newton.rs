//! Newton inverse kinematics on the commands (any robot): the commands that
//! bring the measurement frame to a target, by Newton steps
//! `Δc = -J_c⁻¹ δρ` with the command Jacobian `J_c` of the error model.
//! With an identified geometry this is the paper's compensator iterated
//! Gauss–Newton (Eq. (38) repeated until convergence).

use crate::error::{Error, Result};
use crate::error_model::command_jacobian;
use crate::kinematics::{forward_kinematics, pose_error, Geometry, State};
use crate::se3::Pose;

/// The command step `δς` with `J δς = rhs`: exact for a square `J`, least
/// squares for a robot with fewer or more actuated joints than the six
/// components of a pose error. None when `J` is singular.
pub fn solve_command_step(
    j: nalgebra::DMatrix<f64>,
    rhs: nalgebra::DVector<f64>,
) -> Option<nalgebra::DVector<f64>> {
    if j.is_square() {
        j.lu().solve(&rhs)
    } else {
        let svd = j.svd(true, true);
        let smax = svd.singular_values.max();
        if !(smax > 0.0 && svd.singular_values.min() > smax * 1e-12) {
            return None;
        }
        svd.solve(&rhs, smax * 1e-12).ok()
    }
}

/// Newton iterations of [`inverse_kinematics_from`] before it gives up.
pub const IK_MAX_ITERATIONS: usize = 40;

/// Position (mm) and orientation (rad) tolerances of [`inverse_kinematics`].
pub const IK_TOL: (f64, f64) = (1e-10, 1e-13);

/// Inverse kinematics of `geom` by Newton on the commands: the commands that
/// bring the measurement frame to `target` (`{R_w}`), starting from `initial`
/// (the home commands when None). With the nominal geometry this is the
/// nominal inverse kinematics; with an identified geometry it is the paper's
/// compensator iterated Gauss–Newton (Eq. (38) repeated until convergence).
///
/// # Errors
/// [`Error::Unreachable`] naming `pose` when the closure fails, a joint leaves
/// its limits, the command Jacobian is singular, or Newton does not converge.
pub fn inverse_kinematics(
    geom: &Geometry,
    target: &Pose,
    initial: Option<&[f64]>,
    pose: &str,
) -> Result<(Vec<f64>, State)> {
    inverse_kinematics_from(geom, target, initial, None, IK_TOL, pose)
}

/// [`inverse_kinematics`] with the closure warm-started from `warm` (the
/// state of a nearby pose, e.g. the previous pose of a toolpath) and the
/// position (mm) / orientation (rad) tolerances `tol`.
pub fn inverse_kinematics_from(
    geom: &Geometry,
    target: &Pose,
    initial: Option<&[f64]>,
    warm: Option<&State>,
    tol: (f64, f64),
    pose: &str,
) -> Result<(Vec<f64>, State)> {
    let model = geom.model;
    let unreachable = |reason: String| Error::Unreachable {
        pose: pose.to_string(),
        reason,
    };
    let mut cmd = initial.map_or_else(|| model.home_commands(), |c| c.to_vec());
    let mut warm: Option<State> = warm.cloned();
    let mut best = f64::INFINITY;
    for it in 0..IK_MAX_ITERATIONS {
        let s = forward_kinematics(geom, &cmd, warm.as_ref())
            .map_err(|e| unreachable(e.to_string()))?;
        let e = pose_error(&s.measurement, target);
        let (ep, er) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if ep < tol.0 && er < tol.1 {
            return Ok((cmd, s));
        }
        let size = ep + 1e3 * er;
        if it > 8 && size > 0.9 * best && ep < 1e-8 && er < 1e-11 {
            // converged to rounding level
            return Ok((cmd, s));
        }
        best = best.min(size);
        let j = command_jacobian(geom, &s, target).map_err(|e| unreachable(e.to_string()))?;
        let step = solve_command_step(j, -nalgebra::DVector::from_column_slice(e.as_slice()))
            .ok_or_else(|| {
                unreachable("singular command Jacobian (singular configuration)".into())
            })?;
        if !step.amax().is_finite() || step.amax() > 1e3 {
            return Err(unreachable(format!(
                "Newton diverged (step {:.3e})",
                step.amax()
            )));
        }
        for (c, d) in cmd.iter_mut().zip(step.iter()) {
            *c += d;
        }
        warm = Some(s);
    }
    Err(unreachable(format!(
        "no convergence in {IK_MAX_ITERATIONS} Newton iterations (best error {best:.3e})"
    )))
}

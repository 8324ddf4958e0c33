//! Inverse kinematics of an actual hybrid robot limb by limb.
//!
//! Forward kinematics of a parallel mechanism needs the loop closure: given
//! the commands, Newton on every passive joint at once (18 for the paper
//! robot). The inverse problem needs none of it where every chain is
//! square. The target fixes the measurement frame, so the main limb (base,
//! platform joints, wrist, tool) is a serial chain of six joints with a
//! known end: six equations in six unknowns. Its solution fixes the
//! platform, and then each closing limb is a serial chain of six joints
//! with a known end `platform · attach`: six more, limb by limb. Every
//! chain is one small Newton problem on its own joints (Jacobian: the
//! spatial unit twists of its joints, as in the closure), and the commands
//! are the actuated joints' values less their offsets. The closure
//! [`crate::kinematics::forward_kinematics`] at these commands gives back the
//! target and these joints (tested), so the commands are those of Newton on
//! the commands through the closure ([`crate::ik::newton`]), found without
//! solving a closure, and to rounding level rather than to its tolerance.

use nalgebra::Matrix6;

use crate::error::{Error, Result};
use crate::kinematics::{
    check_command_limits, check_limits, loop_error, newton_stop, update_limb, update_measurement,
    Geometry, NewtonStop, State,
};
use crate::robot::Model;
use crate::se3::{Pose, Twist};

/// Joints per chain: six, so that each chain's end pose fixes its joints.
const CHAIN: usize = 6;

/// Whether the limb-by-limb inverse applies to `model`: a hybrid robot whose
/// main limb and every other limb (each closing on the platform) have six
/// joints. Any other structure (a serial arm, a limb of five or seven
/// joints, a limb that does not close) needs the closure.
pub fn applies(model: &Model) -> bool {
    model.platform.is_some()
        && model.limbs.iter().enumerate().all(|(l, limb)| {
            limb.joints.len() == CHAIN && (l == model.main || limb.closes_on_platform)
        })
}

/// Newton iterations per chain before the target counts as unreachable.
pub const LIMB_MAX_ITERATIONS: usize = 50;

/// Solves every joint of `state` (its `q` is the start, its frames are
/// overwritten) so that the measurement frame of `geom` is at `target`
/// (`{R_w}`), and writes the commands (one per actuated joint) into `out`.
/// Each chain stops at rounding level (by the closure's rule, with
/// [`Geometry::closure`]'s tolerance); the joint limits and the command
/// limits are checked at the end. Allocates nothing.
///
/// # Errors
/// [`Error::Parameters`] for a model [`applies`] refuses or `out` of
/// another length than the commands; [`Error::Closure`] when a chain's
/// Newton diverges or meets a singular Jacobian (a singular
/// configuration); [`Error::Workspace`] when a joint or a command leaves
/// its limits.
pub fn solve_into(
    geom: &Geometry,
    target: &Pose,
    state: &mut State,
    out: &mut [f64],
) -> Result<()> {
    let model = geom.model;
    if !applies(model) || out.len() != model.n_commands() {
        return Err(Error::Parameters {
            reason: format!(
                "the limb-by-limb inverse needs a hybrid robot of six-joint limbs and one slot per command ({} slots for {} commands)",
                out.len(),
                model.n_commands()
            ),
        });
    }
    let platform = model.platform.map_or(0, |p| p.joint);
    let tool = model.base_in_world.inverse() * target * model.tool_in_measurement;
    solve_chain(geom, state, model.main, &tool)?;
    let at = state.frames[model.main][platform];
    for (l, limb) in model.limbs.iter().enumerate() {
        if l != model.main {
            solve_chain(geom, state, l, &(at * limb.attach))?;
        }
    }
    update_measurement(model, state);
    for (o, &(l, j)) in out.iter_mut().zip(&model.actuated) {
        *o = state.q[l][j] - geom.offset(l, j);
    }
    check_command_limits(model, out)?;
    check_limits(model, state)
}

/// The largest step (mm / rad) after which the next step reuses its
/// factors: the twists moved by about 1e-4 of themselves, so the chord
/// step contracts the residual (then 1e-8 or less) by about 1e-4, below
/// [`crate::kinematics::ROUNDING`] as Newton's step would.
const CHORD_AFTER: f64 = 1e-4;

/// Newton on the joints of limb `l` until its end is at `goal` (`{R_0}`):
/// residual the [`loop_error`] of `end · goal⁻¹`, Jacobian the joints'
/// spatial unit twists (exact to first order at the root, so quadratic).
/// It stops by the closure's rule ([`newton_stop`]).
fn solve_chain(geom: &Geometry, s: &mut State, l: usize, goal: &Pose) -> Result<()> {
    let name = &geom.model.limbs[l].name;
    let tol = geom.closure.tolerance;
    let mut prev = f64::INFINITY;
    let mut lu: Option<nalgebra::LU<f64, nalgebra::U6, nalgebra::U6>> = None;
    let mut last_step = f64::INFINITY;
    for it in 0..LIMB_MAX_ITERATIONS {
        update_limb(geom, s, l, 0, CHAIN);
        let e = loop_error(&(s.ends[l] * goal.inverse()));
        let norm = e.amax();
        if !norm.is_finite() {
            return Err(Error::Closure {
                reason: format!("limb {name}: the pose overflowed at iteration {it}"),
            });
        }
        let stop = newton_stop(norm, prev, tol);
        if stop == NewtonStop::Solved {
            return Ok(());
        }
        let last = stop == NewtonStop::LastStep;
        prev = norm;
        if last_step >= CHORD_AFTER || lu.is_none() {
            lu = Some(Matrix6::from_fn(|r, c| s.twists[l][c][r]).lu());
        }
        let step: Twist = lu
            .as_ref()
            .and_then(|f| f.solve(&-e))
            .ok_or_else(|| Error::Closure {
                reason: format!("limb {name}: singular Jacobian (singular configuration)"),
            })?;
        last_step = step.amax();
        if !step.iter().all(|v| v.is_finite()) || last_step > 1e4 {
            return Err(Error::Closure {
                reason: format!("limb {name}: Newton diverged at iteration {it}"),
            });
        }
        for (q, d) in s.q[l].iter_mut().zip(step.iter()) {
            *q += d;
        }
        if last {
            update_limb(geom, s, l, 0, CHAIN);
            return Ok(());
        }
    }
    Err(Error::Closure {
        reason: format!(
            "limb {name}: no convergence in {LIMB_MAX_ITERATIONS} Newton iterations (residual {prev:.3e})"
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::NominalIk;
    use crate::kinematics::{forward_kinematics, home_state, pose_error};
    use crate::plan::{tilted_grid_plan, verification_plan};
    use crate::robot::builtin::load_robot;
    use crate::study::simulation::{draw_truth, TruthSigmas};

    #[test]
    fn the_paper_robot_is_square_limb_by_limb_and_a_serial_arm_is_not() {
        let paper = load_robot("paper").unwrap();
        assert!(applies(&paper));
        let ur10 = load_robot("ur10").unwrap();
        assert!(!applies(&ur10));
        // refused by name, not solved or indexed out of bounds
        let g = Geometry::nominal(&ur10);
        let target = g.model.reference_pose();
        let mut s = home_state(&g);
        let e = solve_into(&g, &target, &mut s, &mut [0.0; 6]).unwrap_err();
        assert!(e.to_string().contains("six-joint limbs"), "{e}");
        let g = Geometry::nominal(&paper);
        let mut s = home_state(&g);
        let e = solve_into(&g, &g.model.reference_pose(), &mut s, &mut [0.0; 5]).unwrap_err();
        assert!(e.to_string().contains("5 slots for 6 commands"), "{e}");
    }

    /// Inverse against forward: the closure at the commands found limb by
    /// limb reaches the target to rounding level and solves the same
    /// passive joints, on actual robots (three truths), on the paper's
    /// layers and with the tool tilted 30°.
    #[test]
    fn the_closure_at_the_commands_gives_back_the_target_and_the_joints() {
        let m = load_robot("paper").unwrap();
        let ik = NominalIk::for_model(&m);
        let mut plan = verification_plan(&m);
        plan.extend(tilted_grid_plan(
            &m,
            &[30.0, -30.0],
            4,
            400.0,
            30f64.to_radians(),
        ));
        for seed in [1, 2, 3] {
            let truth = draw_truth(&m, &TruthSigmas::default(), seed);
            let g = Geometry::new(&m, &truth).unwrap();
            let mut s = home_state(&g);
            let mut c = vec![0.0; 6];
            for p in &plan {
                assert!(ik.joints_into(&m, &p.pose, &mut s.q), "{}", p.id);
                solve_into(&g, &p.pose, &mut s, &mut c).unwrap();
                let e = pose_error(&s.measurement, &p.pose);
                assert!(e.amax() < 1e-9, "{}: limbs' own pose {e}", p.id);
                let fk = forward_kinematics(&g, &c, None).unwrap();
                let e = pose_error(&fk.measurement, &p.pose);
                assert!(e.fixed_rows::<3>(0).amax() < 1e-9, "{}: {e}", p.id);
                assert!(e.fixed_rows::<3>(3).amax() < 1e-12, "{}: {e}", p.id);
                for &(l, j) in &m.passive {
                    assert!((fk.q[l][j] - s.q[l][j]).abs() < 1e-9, "{} {l}.{j}", p.id);
                }
            }
        }
    }

    #[test]
    fn a_target_out_of_reach_is_refused_not_solved() {
        let m = load_robot("paper").unwrap();
        let g = Geometry::new(&m, &draw_truth(&m, &TruthSigmas::default(), 1)).unwrap();
        let mut far = verification_plan(&m)[0].pose;
        far.translation.vector.z += 2000.0;
        let mut s = home_state(&g);
        let mut c = vec![0.0; 6];
        let e = solve_into(&g, &far, &mut s, &mut c).unwrap_err();
        assert!(
            matches!(e, Error::Closure { .. } | Error::Workspace { .. }),
            "{e}"
        );
    }
}

//! Compensation (paper Section 4.2): the commands that make the identified
//! model reach each target. `linear` is the paper's Eq. (38), one step from
//! the nominal commands; `iterated` repeats it Gauss-Newton (Newton on the
//! identified model's kinematics) until the predicted pose error is below
//! 1e-6 mm / 1e-9 rad. [`Compensator::compensate_one`] (and the batches) reach
//! the same commands limb by limb where the robot's limbs are square
//! ([`crate::ik::limbwise`]), there to rounding level.

pub mod serial;

use crate::error::{Error, Result};
use crate::error_model::{command_jacobian, pose_error_jacobian};
use crate::ik::closed_form::NominalIk;
use crate::ik::{inverse_kinematics_from, solve_command_step};
use crate::kinematics::{forward_kinematics, pose_error, CommandRow, Geometry, State, TargetPose};
use crate::robot::Model;
use crate::se3::Pose;

/// Poses per parallel chunk of a batch ([`Compensator::compensate_batch`]),
/// each chunk warm-started pose to pose: fixed, so that the commands do not
/// depend on the thread count.
pub const BATCH_CHUNK: usize = 256;

/// The predicted pose error (mm, rad) below which `iterated` stops.
pub const COMPENSATION_TOL: (f64, f64) = (1e-6, 1e-9);

/// How commands are compensated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CompensationMethod {
    /// Eq. (38): `δς_c = -J⁻¹ B δχ̂`, one linear step about the nominal commands.
    Linear,
    /// Eq. (38) iterated Gauss-Newton to convergence.
    Iterated,
}

/// The working memory of [`Compensator::compensate_one`] along a toolpath:
/// the last pose's state (the closure's warm start and factors) and its
/// correction `compensated − nominal` commands.
#[derive(Debug, Clone)]
pub struct CompensationWork {
    state: State,
    nominal: Vec<f64>,
    correction: Vec<f64>,
    last_correction: Vec<f64>,
    last_passive: Vec<f64>,
    /// Every joint of the two poses before the last, limb after limb (the
    /// limb-by-limb inverse extrapolates all of them).
    last_joints: [Vec<f64>; 2],
    /// The nominal robot's every joint at the last jump's target.
    nominal_joints: Vec<f64>,
    /// The limb-by-limb inverse's correction of every joint, `solved −
    /// nominal` at the last jump that started from the nominal robot's
    /// joints (zero before the first): a grid's next pose starts there.
    joint_correction: Vec<f64>,
    /// `state` holds the identified model's joints at the commands
    /// compensated last (false after a compensation that solved no state).
    solved: bool,
    /// The target compensated last (the limb-by-limb inverse's test of a jump).
    last_target: Pose,
    /// Poses solved limb by limb since the last jump (the jump's included):
    /// how many of `last_joints` lie on this stretch of the toolpath.
    smooth: usize,
    jacobian: Option<nalgebra::LU<f64, nalgebra::U6, nalgebra::U6>>,
    /// Poses compensated in a row (0 after an error).
    previous: usize,
}

/// A change of a nominal command from one pose to the next (mm for a
/// prismatic joint, rad for a revolute one) beyond which the pose is a jump,
/// not a toolpath's step (a fraction of a millimetre, a few mrad): the
/// closure then starts from the nominal robot's joints at the target, about
/// a calibration error from the answer. A grid's neighbour 100 mm away moves
/// the legs by tens of millimetres.
const FAR_COMMAND_STEP: (f64, f64) = (5.0, 0.05);

impl CompensationWork {
    /// Every joint (per limb, as [`State::q`]) of the identified model at
    /// the commands compensated last; None where that compensation solved
    /// no joints (`linear`, or a robot of other than six commands).
    pub fn joints(&self) -> Option<&[Vec<f64>]> {
        self.solved.then_some(self.state.q.as_slice())
    }
}

/// A move of the target from one pose to the next (mm, rad) beyond which
/// the pose is a jump for the limb-by-limb inverse, as [`FAR_COMMAND_STEP`]
/// is for the commands.
const FAR_TARGET_STEP: (f64, f64) = (5.0, 0.05);

/// Whether `target` is a jump from `last` ([`FAR_TARGET_STEP`]).
fn jumped(last: &Pose, target: &Pose) -> bool {
    let moved = (target.translation.vector - last.translation.vector).norm();
    // the angle between the two orientations is 2 acos |⟨q_last, q⟩|
    let cos_half = last.rotation.coords.dot(&target.rotation.coords).abs();
    moved > FAR_TARGET_STEP.0 || cos_half < (0.5 * FAR_TARGET_STEP.1).cos()
}

/// A compensator for one identified parameter vector.
pub struct Compensator<'m> {
    model: &'m Model,
    nominal: Geometry<'m>,
    identified: Geometry<'m>,
    ik: NominalIk,
    method: CompensationMethod,
    /// The robot's chains are square ([`crate::ik::limbwise::applies`]):
    /// `compensate_one` solves them limb by limb, without a closure.
    limbwise: bool,
}

impl<'m> Compensator<'m> {
    /// A compensator for the identified source errors `params`.
    pub fn new(model: &'m Model, params: &[f64], method: CompensationMethod) -> Result<Self> {
        let ik = NominalIk::for_model(model);
        Ok(Compensator {
            model,
            nominal: Geometry::nominal(model),
            identified: Geometry::new(model, params)?,
            // the jumps start from the closed-form nominal joints
            limbwise: crate::ik::limbwise::applies(model) && matches!(ik, NominalIk::ClosedForm(_)),
            ik,
            method,
        })
    }

    /// Compensated commands for one target (`{R_w}`).
    ///
    /// # Errors
    /// [`Error::Unreachable`] naming `pose` when the nominal or the
    /// compensated commands leave the workspace or do not converge.
    pub fn compensate(&self, target: &Pose, pose: &str) -> Result<Vec<f64>> {
        let c0 = self.ik.solve_unchecked(self.model, target, pose)?;
        match self.method {
            CompensationMethod::Iterated => inverse_kinematics_from(
                &self.identified,
                target,
                Some(&c0),
                None,
                COMPENSATION_TOL,
                pose,
            )
            .map(|(c, _)| c),
            CompensationMethod::Linear => {
                let unreachable = |e: Error| Error::Unreachable {
                    pose: pose.to_string(),
                    reason: e.to_string(),
                };
                let s = forward_kinematics(&self.nominal, &c0, None).map_err(unreachable)?;
                let b = pose_error_jacobian(&self.nominal, &s, target)?;
                let e = b * nalgebra::DVector::from_column_slice(&self.identified.errors);
                let j = command_jacobian(&self.nominal, &s, target)?;
                let step =
                    solve_command_step(j, -nalgebra::DVector::from_column_slice(e.as_slice()))
                        .ok_or_else(|| Error::Unreachable {
                            pose: pose.to_string(),
                            reason: "singular command Jacobian (singular configuration)".into(),
                        })?;
                let c: Vec<f64> = c0.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
                forward_kinematics(&self.identified, &c, None).map_err(unreachable)?;
                Ok(c)
            }
        }
    }

    /// A working memory for [`Compensator::compensate_one`] (one per thread).
    pub fn workspace(&self) -> CompensationWork {
        let m = self.model.n_commands();
        let n_joints = self.model.limbs.iter().map(|l| l.joints.len()).sum();
        CompensationWork {
            state: crate::kinematics::home_state(&self.identified),
            nominal: vec![0.0; m],
            correction: vec![0.0; m],
            last_correction: vec![0.0; m],
            last_passive: vec![0.0; self.model.passive.len()],
            last_joints: std::array::from_fn(|_| vec![0.0; n_joints]),
            nominal_joints: vec![0.0; n_joints],
            joint_correction: vec![0.0; n_joints],
            solved: false,
            last_target: Pose::identity(),
            smooth: 0,
            jacobian: None,
            previous: 0,
        }
    }

    /// Compensated commands for one target (`{R_w}`) into `out` (one per
    /// actuated joint), warm-started from the pose `work` compensated last:
    /// along a toolpath the joints change little from pose to pose, so
    /// Newton starts next to the answer. Where every limb is square (the
    /// paper robot: [`crate::ik::limbwise::applies`], with its closed-form
    /// nominal IK) it solves the limbs' joints one limb after the other,
    /// with no loop closure, to rounding level (on one branch of the
    /// inverse, the commands do not depend on the pose before), and accepts
    /// every target whose solved commands and joints are inside their
    /// limits, whether or not the nominal robot reaches it; otherwise
    /// Newton on the commands through the closure, from the correction
    /// `compensated − nominal` of the last pose. For a controller's loop:
    /// with the closed-form nominal IK (the paper robot) and six commands
    /// it allocates nothing except to build an error. The `iterated`
    /// compensation only (`linear` goes through [`Compensator::compensate`]);
    /// the same tolerance [`COMPENSATION_TOL`].
    ///
    /// # Errors
    /// [`Error::Unreachable`] naming `pose`, as [`Compensator::compensate`];
    /// `work` then starts the next pose afresh.
    pub fn compensate_one(
        &self,
        target: &Pose,
        pose: &str,
        work: &mut CompensationWork,
        out: &mut [f64],
    ) -> Result<()> {
        let mut r = self.compensate_one_inner(target, pose, work, out);
        if r.is_err() && work.previous > 0 {
            // the warm start is only a shortcut: from afresh before giving up
            *work = self.workspace();
            r = self.compensate_one_inner(target, pose, work, out);
        }
        if r.is_ok() {
            work.previous += 1;
        } else {
            *work = self.workspace();
        }
        r
    }

    fn compensate_one_inner(
        &self,
        target: &Pose,
        pose: &str,
        work: &mut CompensationWork,
        out: &mut [f64],
    ) -> Result<()> {
        let m = self.model.n_commands();
        if out.len() != m {
            return Err(Error::Parameters {
                reason: format!("{} command slots for {m} commands", out.len()),
            });
        }
        // solved below only where a state is solved, and on success
        work.solved = false;
        if self.method == CompensationMethod::Linear || m != 6 {
            out.copy_from_slice(&self.compensate(target, pose)?);
            return Ok(());
        }
        if self.limbwise {
            let far = work.previous == 0 || jumped(&work.last_target, target);
            work.last_target = *target;
            return self.compensate_by_limbs(target, pose, far, work, out);
        }
        let far = self.far_from_last(target, pose, work)?;
        // the start: the nominal commands plus the correction, and the passive
        // joints, extrapolated linearly from the last two poses (a toolpath
        // moves smoothly), or taken from the last pose (after a jump: the
        // last correction, and the nominal robot's joints)
        let passive = &self.model.passive;
        let start = work
            .nominal
            .iter()
            .zip(&work.correction)
            .zip(&work.last_correction);
        for (o, ((nom, corr), last)) in out.iter_mut().zip(start) {
            *o = nom
                + match (work.previous, far) {
                    (0, _) => 0.0,
                    (1, _) | (_, true) => *corr,
                    _ => 2.0 * corr - last,
                };
        }
        for (c, &(l, j)) in passive.iter().enumerate() {
            let q = work.state.q[l][j];
            if work.previous >= 2 {
                work.state.q[l][j] = 2.0 * q - work.last_passive[c];
            }
            work.last_passive[c] = q;
        }
        if far && self.ik.joints_into(self.model, target, &mut work.state.q) {
            // and the last pose's factors (closure, command Jacobian) do not fit here
            work.state.forget_closure_factors();
            work.jacobian = None;
        }
        let unreachable = |reason: String| Error::Unreachable {
            pose: pose.to_string(),
            reason,
        };
        let tol = COMPENSATION_TOL;
        let mut best = f64::INFINITY;
        let mut last_size = f64::INFINITY;
        for _ in 0..crate::ik::IK_MAX_ITERATIONS {
            crate::kinematics::forward_kinematics_into(&self.identified, out, &mut work.state)
                .map_err(|e| unreachable(e.to_string()))?;
            let e = pose_error(&work.state.measurement, target);
            let (ep, er) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            if ep < tol.0 && er < tol.1 {
                work.solved = true;
                work.last_correction.copy_from_slice(&work.correction);
                let reached = out.iter().zip(&work.nominal);
                for (corr, (o, nom)) in work.correction.iter_mut().zip(reached) {
                    *corr = o - nom;
                }
                return Ok(());
            }
            // chord Newton on the commands: the factors of the command
            // Jacobian (of this pose or the last) are kept while the error
            // falls a hundredfold per step
            let size = ep + 1e3 * er;
            let lu = match &work.jacobian {
                Some(lu) if size < 1e-2 * last_size => lu,
                _ => {
                    let j = crate::error_model::command_jacobian6(
                        &self.identified,
                        &work.state,
                        target,
                    )
                    .map_err(|e| unreachable(e.to_string()))?;
                    &*work.jacobian.insert(j.lu())
                }
            };
            best = best.min(size);
            last_size = size;
            let s = lu.solve(&(-e)).ok_or_else(|| {
                unreachable("singular command Jacobian (singular configuration)".into())
            })?;
            if !s.amax().is_finite() || s.amax() > 1e3 {
                return Err(unreachable(format!(
                    "Newton diverged (step {:.3e})",
                    s.amax()
                )));
            }
            for (c, d) in out.iter_mut().zip(s.iter()) {
                *c += d;
            }
        }
        Err(unreachable(format!(
            "no convergence in {} Newton iterations (best error {best:.3e})",
            crate::ik::IK_MAX_ITERATIONS
        )))
    }

    /// The nominal commands at `target` into `work.nominal`, and whether
    /// `target` is a jump from the last pose (a grid's neighbour, not a
    /// toolpath's step: a nominal command moved beyond
    /// [`FAR_COMMAND_STEP`]), or the first: the solve then starts from the
    /// nominal robot's joints at the target rather than from the last pose's.
    fn far_from_last(
        &self,
        target: &Pose,
        pose: &str,
        work: &mut CompensationWork,
    ) -> Result<bool> {
        let mut far = work.previous == 0;
        match &self.ik {
            NominalIk::ClosedForm(c) => {
                let nominal = c.solve_array(target, pose)?;
                far |= nominal
                    .iter()
                    .zip(&work.nominal)
                    .zip(self.model.actuated_joints())
                    .any(|((a, b), j)| {
                        let limit = match j.kind {
                            crate::robot::JointKind::Prismatic => FAR_COMMAND_STEP.0,
                            crate::robot::JointKind::Revolute => FAR_COMMAND_STEP.1,
                        };
                        (a - b).abs() > limit
                    });
                work.nominal.copy_from_slice(&nominal);
            }
            NominalIk::Newton => {
                work.nominal = self.ik.solve_unchecked(self.model, target, pose)?;
            }
        }
        Ok(far)
    }

    /// [`Compensator::compensate_one`] limb by limb
    /// ([`crate::ik::limbwise`]): after a jump (the first pose, or a target
    /// [`FAR_TARGET_STEP`] from the last) every joint starts from the
    /// nominal robot's at the target plus the last jump's correction, else
    /// from the last poses' joints, extrapolated (a toolpath moves smoothly).
    fn compensate_by_limbs(
        &self,
        target: &Pose,
        pose: &str,
        far: bool,
        work: &mut CompensationWork,
        out: &mut [f64],
    ) -> Result<()> {
        let q = &mut work.state.q;
        let joints = q.iter_mut().flat_map(|l| l.iter_mut());
        let [last, before] = &mut work.last_joints;
        for ((v, l1), l2) in joints.zip(last.iter_mut()).zip(before.iter_mut()) {
            let now = *v;
            // quadratic through the last three poses (a toolpath's joints
            // bend over a metre: linearly extrapolated, a 0.5 mm step would
            // leave 1e-4 mm), linear through two
            match (far, work.smooth) {
                (true, _) | (_, 0 | 1) => {}
                (_, 2) => *v = 2.0 * now - *l1,
                _ => *v = 3.0 * (now - *l1) + *l2,
            }
            *l2 = *l1;
            *l1 = now;
        }
        // after a jump: the nominal robot's joints at the target, plus the
        // last such pose's correction (the calibration errors change little
        // across a grid's step)
        let nominal = far && self.ik.joints_into(self.model, target, q);
        if nominal {
            let joints = q.iter_mut().flat_map(|l| l.iter_mut());
            let kept = work.nominal_joints.iter_mut().zip(&work.joint_correction);
            for (v, (n, c)) in joints.zip(kept) {
                *n = *v;
                *v += c;
            }
        }
        crate::ik::limbwise::solve_into(&self.identified, target, &mut work.state, out).map_err(
            |e| Error::Unreachable {
                pose: pose.to_string(),
                reason: e.to_string(),
            },
        )?;
        work.smooth = if far { 1 } else { work.smooth + 1 };
        if nominal {
            let solved = work.state.q.iter().flatten();
            let kept = work.joint_correction.iter_mut().zip(&work.nominal_joints);
            for ((c, n), v) in kept.zip(solved) {
                *c = v - n;
            }
        }
        work.solved = true;
        Ok(())
    }

    /// The predicted pose error of the identified model at `commands`.
    pub fn predicted_error(&self, commands: &[f64], target: &Pose) -> Result<crate::se3::Twist> {
        let s = forward_kinematics(&self.identified, commands, None)?;
        Ok(pose_error(&s.measurement, target))
    }

    /// Compensates a batch in parallel over chunks of [`BATCH_CHUNK`] poses, each chunk
    /// in order with [`Compensator::compensate_one`] (deterministic: the
    /// chunks do not depend on the thread count), calling
    /// `progress(n)` as chunks of `n` poses finish. Returns one result per target.
    pub fn compensate_batch(
        &self,
        targets: &[TargetPose],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Vec<Result<CommandRow>> {
        use rayon::prelude::*;
        targets
            .par_chunks(BATCH_CHUNK)
            .flat_map_iter(|chunk| {
                // each chunk walks its poses in order, warm-started pose to pose
                let mut work = self.workspace();
                let out: Vec<Result<CommandRow>> = chunk
                    .iter()
                    .map(|t| {
                        let mut c = vec![0.0; self.model.n_commands()];
                        self.compensate_one(&t.pose, &t.id, &mut work, &mut c)
                            .map(|()| CommandRow {
                                id: t.id.clone(),
                                commands: c,
                            })
                    })
                    .collect();
                progress(chunk.len() as u64);
                out
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::verification_plan;
    use crate::robot::builtin::load_robot;
    use crate::study::simulation::{draw_truth, TruthSigmas};

    #[test]
    fn eq_38_iterated_compensation_reaches_the_target_on_the_identified_model() {
        let m = load_robot("paper").unwrap();
        let params = draw_truth(&m, &TruthSigmas::default(), 2);
        let comp = Compensator::new(&m, &params, CompensationMethod::Iterated).unwrap();
        let lin = Compensator::new(&m, &params, CompensationMethod::Linear).unwrap();
        for p in verification_plan(&m).iter().step_by(7) {
            let c = comp.compensate(&p.pose, &p.id).unwrap();
            let e = comp.predicted_error(&c, &p.pose).unwrap();
            assert!(
                e.fixed_rows::<3>(0).norm() < 1e-6 && e.fixed_rows::<3>(3).norm() < 1e-9,
                "{}: {e}",
                p.id
            );
            // the linear step removes most but not all of a few-mm error
            let cl = lin.compensate(&p.pose, &p.id).unwrap();
            let el = lin.predicted_error(&cl, &p.pose).unwrap();
            let c0 = NominalIk::for_model(&m).solve(&m, &p.pose, &p.id).unwrap();
            let e0 = comp.predicted_error(&c0, &p.pose).unwrap();
            assert!(
                el.fixed_rows::<3>(0).norm() < 0.1 * e0.fixed_rows::<3>(0).norm(),
                "{}",
                p.id
            );
            assert!(
                el.fixed_rows::<3>(0).norm() > 1e-6,
                "linear is not exact: {}",
                p.id
            );
        }
    }

    #[test]
    fn compensate_one_refuses_bad_slots_and_unreachable_poses_then_goes_on() {
        let m = load_robot("paper").unwrap();
        let params = draw_truth(&m, &TruthSigmas::default(), 2);
        let comp = Compensator::new(&m, &params, CompensationMethod::Iterated).unwrap();
        let plan = verification_plan(&m);
        let mut work = comp.workspace();
        let mut short = vec![0.0; 5];
        let e = comp
            .compensate_one(&plan[0].pose, "p0", &mut work, &mut short)
            .unwrap_err()
            .to_string();
        assert!(e.contains("5 command slots for 6 commands"), "{e}");
        let mut out = vec![0.0; 6];
        comp.compensate_one(&plan[0].pose, "p0", &mut work, &mut out)
            .unwrap();
        // 2 m above the workspace: refused by name, and the next pose still compensates
        let mut far = plan[1].pose;
        far.translation.vector.z += 2000.0;
        let e = comp
            .compensate_one(&far, "far", &mut work, &mut out)
            .unwrap_err()
            .to_string();
        assert!(e.contains("'far'"), "{e}");
        comp.compensate_one(&plan[2].pose, "p2", &mut work, &mut out)
            .unwrap();
        let err = comp.predicted_error(&out, &plan[2].pose).unwrap();
        assert!(err.fixed_rows::<3>(0).norm() < 1e-6 && err.fixed_rows::<3>(3).norm() < 1e-9);
        // the joints it solved are there to start a closure from; the linear
        // compensation solves none
        assert!(work.joints().is_some());
        let lin = Compensator::new(&m, &params, CompensationMethod::Linear).unwrap();
        let mut lin_work = lin.workspace();
        lin.compensate_one(&plan[2].pose, "p2", &mut lin_work, &mut out)
            .unwrap();
        assert!(lin_work.joints().is_none());
    }

    /// The limb-by-limb inverse (the paper robot's `compensate_one`)
    /// against Newton on the commands through the closure
    /// ([`Compensator::compensate`], and `compensate_one` as it works for
    /// robots whose limbs are not square), independent solves: the same
    /// commands to that solve's tolerance, the target reached to rounding
    /// level (the closure at the commands, not the limbs' own pose).
    #[test]
    fn compensate_one_limb_by_limb_is_newton_through_the_closure() {
        let m = load_robot("paper").unwrap();
        assert!(crate::ik::limbwise::applies(&m));
        let mut plan = verification_plan(&m);
        plan.extend(crate::plan::tilted_grid_plan(
            &m,
            &[0.0],
            4,
            400.0,
            30f64.to_radians(),
        ));
        for seed in [2, 5] {
            let params = draw_truth(&m, &TruthSigmas::default(), seed);
            let comp = Compensator::new(&m, &params, CompensationMethod::Iterated).unwrap();
            let mut work = comp.workspace();
            let mut out = vec![0.0; 6];
            // and the closure-based `compensate_one` of robots whose limbs
            // are not square, warm-started pose to pose
            let mut nested = Compensator::new(&m, &params, CompensationMethod::Iterated).unwrap();
            nested.limbwise = false;
            let (mut nested_work, mut nested_out) = (nested.workspace(), vec![0.0; 6]);
            for p in &plan {
                comp.compensate_one(&p.pose, &p.id, &mut work, &mut out)
                    .unwrap();
                nested
                    .compensate_one(&p.pose, &p.id, &mut nested_work, &mut nested_out)
                    .unwrap();
                let newton = comp.compensate(&p.pose, &p.id).unwrap();
                for (a, b) in out.iter().zip(&nested_out) {
                    assert!((a - b).abs() < 1e-5, "{}: {out:?} vs {nested_out:?}", p.id);
                }
                for (a, b) in out.iter().zip(&newton) {
                    // Newton stops at 1e-6 mm / 1e-9 rad of pose error
                    assert!((a - b).abs() < 1e-5, "{}: {out:?} vs {newton:?}", p.id);
                }
                let e = comp.predicted_error(&out, &p.pose).unwrap();
                assert!(
                    e.fixed_rows::<3>(0).amax() < 1e-10 && e.fixed_rows::<3>(3).amax() < 1e-12,
                    "{}: {e}",
                    p.id
                );
            }
        }
    }

    /// Warm starts are only shortcuts: along a toolpath with its row
    /// changes, and over a grid (every pose a jump), each pose's commands
    /// are those of a fresh workspace, to rounding level.
    #[test]
    fn compensate_one_gives_the_same_commands_whatever_the_pose_before() {
        let m = load_robot("paper").unwrap();
        let params = draw_truth(&m, &TruthSigmas::default(), 4);
        let comp = Compensator::new(&m, &params, CompensationMethod::Iterated).unwrap();
        let mut path = crate::plan::raster_toolpath(&m, 3, 40, 0.5, 5.0, 0.0, 0.1);
        path.extend(verification_plan(&m).into_iter().step_by(5));
        let (mut warm, mut out, mut cold) = (comp.workspace(), vec![0.0; 6], vec![0.0; 6]);
        for p in &path {
            comp.compensate_one(&p.pose, &p.id, &mut warm, &mut out)
                .unwrap();
            comp.compensate_one(&p.pose, &p.id, &mut comp.workspace(), &mut cold)
                .unwrap();
            for (a, b) in out.iter().zip(&cold) {
                assert!((a - b).abs() < 1e-10, "{}: {out:?} vs {cold:?}", p.id);
            }
        }
    }
}

//! Compensation (paper Section 4.2): the commands that make the identified
//! model reach each target. `linear` is the paper's Eq. (38), one step from
//! the nominal commands; `iterated` repeats it Gauss-Newton (Newton on the
//! identified model's kinematics) until the predicted pose error is below
//! 1e-6 mm / 1e-9 rad.

pub mod serial;

use crate::error::{Error, Result};
use crate::error_model::{command_jacobian, pose_error_jacobian};
use crate::ik::closed_form::NominalIk;
use crate::ik::{inverse_kinematics_from, solve_command_step};
use crate::kinematics::{forward_kinematics, pose_error, CommandRow, Geometry, State, TargetPose};
use crate::robot::Model;
use crate::se3::Pose;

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

/// A compensator for one identified parameter vector.
pub struct Compensator<'m> {
    model: &'m Model,
    nominal: Geometry<'m>,
    identified: Geometry<'m>,
    ik: NominalIk,
    method: CompensationMethod,
}

impl<'m> Compensator<'m> {
    /// A compensator for the identified source errors `params`.
    pub fn new(model: &'m Model, params: &[f64], method: CompensationMethod) -> Result<Self> {
        Ok(Compensator {
            model,
            nominal: Geometry::nominal(model),
            identified: Geometry::new(model, params)?,
            ik: NominalIk::for_model(model),
            method,
        })
    }

    /// Compensated commands for one target (`{R_w}`).
    ///
    /// # Errors
    /// [`Error::Unreachable`] naming `pose` when the nominal or the
    /// compensated commands leave the workspace or do not converge.
    pub fn compensate(&self, target: &Pose, pose: &str) -> Result<Vec<f64>> {
        self.compensate_from(target, pose, None).map(|(c, _)| c)
    }

    /// [`Compensator::compensate`] with the closure warm-started from a nearby
    /// pose's state; returns the state reached too (None for `linear`).
    pub fn compensate_from(
        &self,
        target: &Pose,
        pose: &str,
        warm: Option<&State>,
    ) -> Result<(Vec<f64>, Option<State>)> {
        let c0 = self.ik.solve_unchecked(self.model, target, pose)?;
        match self.method {
            CompensationMethod::Iterated => inverse_kinematics_from(
                &self.identified,
                target,
                Some(&c0),
                warm,
                COMPENSATION_TOL,
                pose,
            )
            .map(|(c, s)| (c, Some(s))),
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
                Ok((c, None))
            }
        }
    }

    /// The predicted pose error of the identified model at `commands`.
    pub fn predicted_error(&self, commands: &[f64], target: &Pose) -> Result<crate::se3::Twist> {
        let s = forward_kinematics(&self.identified, commands, None)?;
        Ok(pose_error(&s.measurement, target))
    }

    /// Compensates a batch in parallel (deterministic order), calling
    /// `progress(n)` as chunks of `n` poses finish. Returns one result per target.
    pub fn compensate_batch(
        &self,
        targets: &[TargetPose],
        progress: &(dyn Fn(u64) + Sync),
    ) -> Vec<Result<CommandRow>> {
        use rayon::prelude::*;
        targets
            .par_chunks(256)
            .flat_map_iter(|chunk| {
                let out: Vec<Result<CommandRow>> = chunk
                    .iter()
                    .map(|t| {
                        self.compensate(&t.pose, &t.id).map(|c| CommandRow {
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
}

//! The nominal robot's linearisation at a set of commands, kept for the
//! identifications that come back to the same commands: every loop of a
//! calibration starts from the plan's nominal commands, every Monte Carlo
//! run sends them again, and a study of plan size measures prefixes of one
//! plan. What an identification computes first about the nominal robot
//! (Eq. (27): the closures solved, `H = B` about the nominal poses, and the
//! data's identifiability analysis of that `H`) depends on the commands
//! alone, not on what was measured, so it is computed once here.
//!
//! Taken from here or computed afresh, the numbers are the same to the bit:
//! the closures are solved exactly as an identification solves them (from
//! the closed-form start or home, in the same chunks of poses,
//! [`crate::kinematics::forward_kinematics_many`]), and a
//! prefix of the commands is used only where its chunks are whole (or it is
//! the whole data set).

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::identification::identifiability::{analyse, Identifiability};
use crate::kinematics::{Geometry, State, CHUNK};
use crate::measurement::MeasuredPose;
use crate::robot::Model;

/// `H` and the closures of the nominal robot at a set of commands, with the
/// identifiability analysis of that `H` ([`super::identify_with_nominal`]
/// uses them for data sent these commands, or a prefix of them).
#[derive(Debug, Clone)]
pub struct NominalLinearisation {
    /// [`robot_fingerprint`] of the model it was computed for.
    robot: u64,
    commands: Vec<Vec<f64>>,
    states: Vec<State>,
    h: DMatrix<f64>,
    identifiability: Identifiability,
}

impl NominalLinearisation {
    /// The nominal robot's linearisation at `commands` (command order of
    /// [`Model::actuated`]).
    ///
    /// # Errors
    /// [`crate::Error::UnreachableInSet`], the pose by its position (the
    /// caller names it with [`crate::Error::name_pose`]), when its commands
    /// are not the robot's (count, finiteness), leave their joints' limits,
    /// or do not close on the nominal robot.
    pub fn new(model: &Model, commands: &[&[f64]]) -> Result<Self> {
        let nominal = Geometry::nominal(model);
        let states = crate::kinematics::forward_kinematics_many(&nominal, commands)?;
        // each pose's B about its own predicted pose, as `pose_rows` without
        // references gives it
        let h = crate::error_model::stacked_error_jacobian(&nominal, &states, &[])?;
        Ok(NominalLinearisation {
            robot: robot_fingerprint(model),
            commands: commands.iter().map(|c| c.to_vec()).collect(),
            states,
            identifiability: analyse(model, &h),
            h,
        })
    }

    /// `H` about the nominal robot (6N x n, the commands' order).
    pub fn h(&self) -> &DMatrix<f64> {
        &self.h
    }

    /// The identifiability analysis of [`NominalLinearisation::h`].
    pub fn identifiability(&self) -> &Identifiability {
        &self.identifiability
    }

    /// How many of `poses`, from the first, this linearisation can stand
    /// for: sent bitwise the same commands, and either all of `poses` or
    /// whole chunks of the closures' warm starts (the poses after them are
    /// solved in chunks of their own, as they would be in the whole set).
    fn usable_prefix(&self, poses: &[MeasuredPose]) -> usize {
        let same = poses
            .iter()
            .zip(&self.commands)
            .take_while(|(p, c)| {
                p.commands.len() == c.len()
                    && p.commands
                        .iter()
                        .zip(c.iter())
                        .all(|(a, b)| a.to_bits() == b.to_bits())
            })
            .count();
        if same == poses.len() {
            same
        } else {
            same - same % CHUNK
        }
    }
}

/// `H`, `δP` and the states of the nominal robot at measured poses, with
/// the identifiability analysis of that `H` when it was kept.
pub(crate) type NominalAtPoses = (
    DMatrix<f64>,
    DVector<f64>,
    Vec<State>,
    Option<Identifiability>,
);

/// The nominal robot's `H`, `δP` and states at the measured poses (what
/// [`super::jacobian_and_residual_from`] computes about the nominal robot),
/// from `cache` for the prefix it stands for; with the cached analysis when
/// the poses are exactly the cache's.
pub(crate) fn nominal_linearisation(
    model: &Model,
    poses: &[MeasuredPose],
    cache: Option<&NominalLinearisation>,
    pool: &crate::kinematics::StatePool,
) -> Result<NominalAtPoses> {
    if let Some(c) = cache.filter(|c| c.robot != robot_fingerprint(model)) {
        return Err(Error::Parameters {
            reason: format!(
                "the kept nominal linearisation ({} poses) is of another robot than {}",
                c.commands.len(),
                model.name
            ),
        });
    }
    let Some((c, p)) = cache
        .map(|c| (c, c.usable_prefix(poses)))
        .filter(|&(_, p)| p > 0)
    else {
        let (h, dp, states) =
            super::jacobian_and_residual_pooled(&Geometry::nominal(model), poses, pool)?;
        return Ok((h, dp, states, None));
    };
    let n = model.n_parameters();
    let mut h = DMatrix::zeros(6 * poses.len(), n);
    h.rows_mut(0, 6 * p).copy_from(&c.h.rows(0, 6 * p));
    let mut states = pool.take(p);
    for (s, kept) in states.iter_mut().zip(&c.states) {
        s.clone_from(kept);
    }
    let taken = states.len();
    states.extend(c.states[taken..p].iter().cloned());
    if p < poses.len() {
        let (rest, _, rest_states) =
            super::jacobian_and_residual_pooled(&Geometry::nominal(model), &poses[p..], pool)?;
        h.rows_mut(6 * p, rest.nrows()).copy_from(&rest);
        states.extend(rest_states);
    }
    let dp = super::residual_of(poses, &states);
    let identifiability =
        (p == poses.len() && p == c.commands.len()).then(|| c.identifiability.clone());
    Ok((h, dp, states, identifiability))
}

/// A fingerprint of what a nominal linearisation depends on in `model`,
/// every number to the bit: its structure (limbs, joints: kind, actuation,
/// home, limits; the actuated and passive joints, main limb, platform,
/// parameter count), its nominal transforms, base and tool, and its setup
/// (the non-geometric terms' masses and gravity). A kept linearisation is
/// used only for a model of the same fingerprint. Plain bit hashing, a few
/// microseconds: it runs at every identification given one.
fn robot_fingerprint(model: &Model) -> u64 {
    use std::collections::hash_map::DefaultHasher;
    use std::hash::{Hash, Hasher};
    let pose = |p: &crate::se3::Pose, h: &mut DefaultHasher| {
        for x in p.to_homogeneous().iter() {
            x.to_bits().hash(h);
        }
    };
    let mut h = DefaultHasher::new();
    model.name.hash(&mut h);
    (model.n_parameters(), model.main).hash(&mut h);
    (&model.actuated, &model.passive).hash(&mut h);
    model.platform.map(|p| p.joint).hash(&mut h);
    format!("{:?}", model.setup).hash(&mut h);
    pose(&model.base_in_world, &mut h);
    pose(&model.tool_in_measurement, &mut h);
    for limb in &model.limbs {
        (limb.joints.len(), limb.closes_on_platform).hash(&mut h);
        for j in &limb.joints {
            (j.kind == crate::robot::JointKind::Revolute, j.actuated).hash(&mut h);
            j.home.to_bits().hash(&mut h);
            j.limits
                .map(|(lo, hi)| (lo.to_bits(), hi.to_bits()))
                .hash(&mut h);
        }
        for t in &limb.transforms {
            pose(t, &mut h);
        }
        pose(&limb.attach, &mut h);
    }
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identification::{identify_with, identify_with_nominal, Options, Reference};
    use crate::study::experiment::{plan_commands, simulate_measured};
    use crate::study::simulation::{draw_truth, TrackerSettings, TruthSigmas};

    /// With the linearisation of the commands, of a longer plan whose prefix
    /// they are, or of other commands, the identification is the one
    /// computed afresh, to the bit (and so with the reference's recycled
    /// closure states or without).
    #[test]
    fn a_kept_linearisation_changes_no_bit_of_the_identification() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let truth = Geometry::new(&model, &draw_truth(&model, &TruthSigmas::default(), 2)).unwrap();
        let plan = crate::plan::tilted_grid_plan(&model, &[50.0, -50.0], 5, 400.0, 0.17);
        let cmds = plan_commands(&model, &plan).unwrap();
        let refs: Vec<&[f64]> = cmds.iter().map(|(_, c)| c.as_slice()).collect();
        let reference = Reference::new(&model).unwrap();
        let whole = NominalLinearisation::new(&model, &refs).unwrap();
        let other = NominalLinearisation::new(&model, &refs[1..]).unwrap();
        let measured = simulate_measured(&truth, &cmds, &TrackerSettings::default(), 3).unwrap();
        let zero = vec![0.0; model.n_parameters()];
        let opts = Options::default();
        // all 50 poses; the first 30 (a prefix); the first 40 and 3 more
        // measured again (the kept prefix rounded down to whole chunks)
        let mut again = measured[..40].to_vec();
        again.extend(measured[..3].iter().cloned());
        for (data, cache) in [
            (measured.clone(), &whole),
            (measured[..30].to_vec(), &whole),
            (again.clone(), &whole),
            (measured.clone(), &other),
        ] {
            let fresh = identify_with(&model, &reference, &data, &zero, &opts).unwrap();
            let kept = identify_with_nominal(&model, &reference, &data, &zero, &opts, Some(cache))
                .unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            // the reference's recycled states (of the earlier data sets)
            // change no bit either: against a new reference's empty pool
            let new_pool = Reference::new(&model).unwrap();
            let unpooled = identify_with(&model, &new_pool, &data, &zero, &opts).unwrap();
            assert_eq!(bits(&fresh.values), bits(&unpooled.values));
            assert_eq!(
                fresh.covariance.as_ref().map(|c| bits(c.as_slice())),
                unpooled.covariance.as_ref().map(|c| bits(c.as_slice()))
            );
            assert_eq!(
                bits(&fresh.values),
                bits(&kept.values),
                "{} poses",
                data.len()
            );
            assert_eq!(
                fresh.identifiability.irreducible,
                kept.identifiability.irreducible
            );
            assert_eq!(fresh.notes, kept.notes);
            let (a, b) = (fresh.residual_rms, kept.residual_rms);
            assert_eq!(bits(&[a.0, a.1]), bits(&[b.0, b.1]));
            let (sa, sb) = (&fresh.standard_errors, &kept.standard_errors);
            assert_eq!(format!("{sa:?}"), format!("{sb:?}"));
            let cov = |i: &crate::identification::Identification| {
                i.covariance.as_ref().map(|c| bits(c.as_slice()))
            };
            assert_eq!(cov(&fresh), cov(&kept));
            assert_eq!(format!("{:?}", fresh.flat), format!("{:?}", kept.flat));
        }
        // the usable prefixes
        assert_eq!(whole.usable_prefix(&measured), 50);
        assert_eq!(whole.usable_prefix(&measured[..30]), 30);
        assert_eq!(whole.usable_prefix(&again), 36);
        assert_eq!(other.usable_prefix(&measured), 0);
    }

    /// The analysis computed beside the fit, in two halves around its
    /// relinearisation, is `analyse` of the nominal `H` to the bit: for
    /// data of an erring robot (the fit relinearises) and of the nominal
    /// robot without noise (it stops on its first linearisation).
    #[test]
    fn the_analysis_beside_the_fit_is_the_analysis() {
        use crate::identification::identifiability::analyse;
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let plan = crate::plan::tilted_grid_plan(&model, &[50.0, -50.0], 5, 400.0, 0.17);
        let cmds = plan_commands(&model, &plan).unwrap();
        let reference = Reference::new(&model).unwrap();
        let zero = vec![0.0; model.n_parameters()];
        let erring =
            Geometry::new(&model, &draw_truth(&model, &TruthSigmas::default(), 4)).unwrap();
        let quiet = TrackerSettings {
            tracker_sigma: 0.0,
            prismatic_noise: 0.0,
            revolute_noise: 0.0,
            ..TrackerSettings::default()
        };
        for (truth, tracker) in [
            (erring, TrackerSettings::default()),
            (Geometry::nominal(&model), quiet),
        ] {
            let measured = simulate_measured(&truth, &cmds, &tracker, 5).unwrap();
            let id = identify_with(&model, &reference, &measured, &zero, &Options::default())
                .unwrap()
                .identifiability;
            let (h0, _) =
                crate::identification::jacobian_and_residual(&Geometry::nominal(&model), &measured)
                    .unwrap();
            let want = analyse(&model, &h0);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(id.irreducible, want.irreducible);
            assert_eq!((id.rank, id.gap.to_bits()), (want.rank, want.gap.to_bits()));
            assert_eq!(bits(&id.singular_values), bits(&want.singular_values));
            assert_eq!(bits(&id.pivot_strength), bits(&want.pivot_strength));
            assert_eq!((id.live, id.zero), (want.live, want.zero));
        }
    }

    /// What a full report computes beside the fit is of what the fit told:
    /// the flat directions' spectrum of the linearisation it announced, on
    /// the analysis's irreducible set, and the inverse of the factor it
    /// announced after that linearisation (the one before it is no candidate
    /// for the last); a lean report computes neither.
    #[test]
    fn the_work_beside_the_fit_is_of_what_the_fit_told() {
        use crate::identification::identifiability::analyse;
        use crate::identification::map::Fresh;
        use crate::identification::practical::{flat_directions_of, flat_spectrum};
        use crate::linalg::Cholesky;
        use std::sync::Arc;
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let plan = crate::plan::tilted_grid_plan(&model, &[50.0, -50.0], 5, 400.0, 0.17);
        let cmds = plan_commands(&model, &plan).unwrap();
        let quiet = TrackerSettings {
            tracker_sigma: 0.0,
            prismatic_noise: 0.0,
            revolute_noise: 0.0,
            ..TrackerSettings::default()
        };
        let measured = simulate_measured(&Geometry::nominal(&model), &cmds, &quiet, 5).unwrap();
        let (h0, _) =
            crate::identification::jacobian_and_residual(&Geometry::nominal(&model), &measured)
                .unwrap();
        let sigmas = &model.prior_sigmas;
        let factor = |h: &DMatrix<f64>| {
            let mut a = crate::identification::map::scaled_gram(h, sigmas);
            for i in 0..a.nrows() {
                a[(i, i)] += 1.0;
            }
            Arc::new(Cholesky::new(a).unwrap())
        };
        let (before, h1) = (factor(&h0), Arc::new(&h0 * 100.0));
        let after = factor(&h1);
        for full in [true, false] {
            let (id, (), beside) =
                crate::identification::map_beside_analysis(&model, &h0, full, |hook| {
                    hook(Fresh::Factored(before.clone()));
                    hook(Fresh::Linearised(h1.clone()));
                    hook(Fresh::Factored(after.clone()));
                });
            assert_eq!(id.irreducible, analyse(&model, &h0).irreducible);
            if !full {
                assert!(beside.flat.is_none() && beside.inverse.is_none());
                continue;
            }
            let (h, cols, spectrum) = beside.flat.expect("the spectrum beside the fit");
            assert!(Arc::ptr_eq(&h, &h1) && cols == id.irreducible);
            let want = flat_spectrum(&h1, &cols, sigmas).unwrap();
            assert_eq!(
                format!("{:?}", flat_directions_of(&spectrum.unwrap(), 1.0)),
                format!("{:?}", flat_directions_of(&want, 1.0))
            );
            let (c, inv) = beside.inverse.expect("the inverse beside the fit");
            assert!(Arc::ptr_eq(&c, &after));
            let bits = |m: &DMatrix<f64>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&inv), bits(&after.inverse()));
        }
    }

    /// A linearisation of one robot is refused for another (here the same
    /// robot with another tool), not used.
    #[test]
    fn a_linearisation_of_another_robot_is_refused() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let plan = crate::plan::verification_plan(&model);
        let cmds = plan_commands(&model, &plan[..12]).unwrap();
        let refs: Vec<&[f64]> = cmds.iter().map(|(_, c)| c.as_slice()).collect();
        let kept = NominalLinearisation::new(&model, &refs).unwrap();
        let mut other = model.clone();
        other.tool_in_measurement.translation.vector.z += 1.0;
        let truth = Geometry::nominal(&model);
        let measured = simulate_measured(&truth, &cmds, &TrackerSettings::default(), 1).unwrap();
        assert!(nominal_linearisation(&model, &measured, Some(&kept), &Default::default()).is_ok());
        let e =
            nominal_linearisation(&other, &measured, Some(&kept), &Default::default()).unwrap_err();
        assert!(e.to_string().contains("of another robot"), "{e}");
    }

    #[test]
    fn a_command_outside_its_limits_is_named_by_its_position() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let plan = crate::plan::verification_plan(&model);
        let mut cmds = plan_commands(&model, &plan[..3]).unwrap();
        for c in cmds[1].1.iter_mut().take(3) {
            *c += 900.0;
        }
        let refs: Vec<&[f64]> = cmds.iter().map(|(_, c)| c.as_slice()).collect();
        let e = NominalLinearisation::new(&model, &refs)
            .unwrap_err()
            .to_string();
        assert!(e.contains("#2"), "{e}");
    }
}

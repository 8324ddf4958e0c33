//! Identification recovers the truth that generated noise-free data, and
//! refuses data that cannot support it.

mod util;

use kinecal::identification::identify_ls;
use kinecal::kinematics::{forward_kinematics, Geometry};
use kinecal::measurement::MeasuredPose;
use kinecal::plan::excitation_poses;
use kinecal::robot::builtin::load_robot;
use kinecal::study::simulation::{draw_truth, TruthSigmas};

/// Noise-free "measurements": the truth robot's poses at the excitation commands.
fn noise_free(truth: &Geometry, commands: &[Vec<f64>]) -> Vec<MeasuredPose> {
    commands
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let attained = forward_kinematics(truth, c, None).unwrap().measurement;
            MeasuredPose {
                id: format!("p{k}"),
                commands: c.clone(),
                attained,
                repeats: vec![attained],
            }
        })
        .collect()
}

/// The worst error of `ls` (`steps` Gauss-Newton steps) on the irreducible
/// components of a truth that lives on the irreducible set only (the other
/// parameters are not identifiable), drawn at `scale` x the default sigmas.
fn ls_recovery(scale: f64, steps: usize) -> f64 {
    let m = load_robot("paper").unwrap();
    let commands: Vec<Vec<f64>> = excitation_poses(&m)
        .unwrap()
        .into_iter()
        .map(|p| p.commands)
        .collect();
    let zero = vec![0.0; m.n_parameters()];
    let first = identify_ls(&m, &noise_free(&Geometry::nominal(&m), &commands), &zero, 1).unwrap();
    let irreducible = first.identifiability.irreducible.clone();
    let full = draw_truth(&m, &TruthSigmas::default().scaled(scale).unwrap(), 4);
    let mut truth = zero.clone();
    for &i in &irreducible {
        truth[i] = full[i];
    }
    let g = Geometry::new(&m, &truth).unwrap();
    let est = identify_ls(&m, &noise_free(&g, &commands), &zero, steps).unwrap();
    irreducible
        .iter()
        .map(|&i| (est.values[i] - truth[i]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn ls_recovers_the_irreducible_truth_from_noise_free_data() {
    let worst = ls_recovery(1e-3, 1);
    assert!(
        worst < 1e-6,
        "one linear step, small errors: worst {worst:.3e}"
    );
    let worst = ls_recovery(1.0, 4);
    assert!(
        worst < 1e-8,
        "Gauss-Newton, full-size errors: worst {worst:.3e}"
    );
}

#[test]
fn all_poses_at_one_point_is_refused_naming_parameters() {
    let m = load_robot("paper").unwrap();
    let c = excitation_poses(&m).unwrap()[0].commands.clone();
    let poses = noise_free(&Geometry::nominal(&m), &vec![c; 20]);
    let e = identify_ls(&m, &poses, &vec![0.0; m.n_parameters()], 1)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("refused") && e.contains("not identifiable from this data") && e.contains("L"),
        "{e}"
    );
}

/// Fewer rows than the reference rank cannot identify it, whatever the
/// poses: refused (without a fit), naming the poses and the rank they reach.
#[test]
fn fewer_rows_than_the_reference_rank_are_refused_by_every_method() {
    use kinecal::identification::{identify, Method, Options};
    let m = load_robot("paper").unwrap();
    let commands: Vec<Vec<f64>> = excitation_poses(&m)
        .unwrap()
        .into_iter()
        .take(6)
        .map(|p| p.commands)
        .collect();
    let poses = noise_free(&Geometry::nominal(&m), &commands);
    for method in [Method::Map, Method::Ls] {
        let opts = Options {
            method,
            ..Options::default()
        };
        let e = identify(&m, &poses, &vec![0.0; m.n_parameters()], &opts)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("these 6 poses identify") && e.contains("not identifiable from this data"),
            "{e}"
        );
    }
}

#[test]
fn a_joint_that_never_moves_is_refused() {
    let m = load_robot("paper").unwrap();
    let mut commands: Vec<Vec<f64>> = excitation_poses(&m)
        .unwrap()
        .into_iter()
        .map(|p| p.commands)
        .collect();
    let home = m.home_commands();
    for c in &mut commands {
        c[5] = home[5]; // th6 never moves
    }
    let poses = noise_free(&Geometry::nominal(&m), &commands);
    let e = identify_ls(&m, &poses, &vec![0.0; m.n_parameters()], 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not identifiable from this data"), "{e}");
}

#[test]
fn every_estimator_predicts_noise_free_in_model_data() {
    use kinecal::identification::{identify, Method, Options};
    use kinecal::plan::verification_plan;
    use kinecal::study::experiment::{plan_commands, prediction_error};
    let m = load_robot("paper").unwrap();
    let commands: Vec<Vec<f64>> = excitation_poses(&m)
        .unwrap()
        .into_iter()
        .map(|p| p.commands)
        .collect();
    let truth = Geometry::new(
        &m,
        &draw_truth(&m, &TruthSigmas::default().scaled(1e-3).unwrap(), 9),
    )
    .unwrap();
    let data = noise_free(&truth, &commands);
    let ver = plan_commands(&m, &verification_plan(&m)).unwrap();
    for method in Method::ALL {
        let est = identify(
            &m,
            &data,
            &vec![0.0; m.n_parameters()],
            &Options {
                method,
                ..Options::default()
            },
        )
        .unwrap();
        let g = Geometry::new(&m, &est.values).unwrap();
        let e = prediction_error(&truth, &g, &ver).unwrap();
        // truth errors 1/1000 of the defaults: a few µm before, sub-nm after (ridge and PCA are
        // biased; tsvd's minimum-norm solution over all 90 live columns of the whitened H
        // predicts to about 1.5e-6 mm; map is biased towards its prior by design)
        let tol = if matches!(
            method,
            Method::Ridge
                | Method::StepwisePca
                | Method::StepwisePcaPaper
                | Method::Tsvd
                | Method::Map
        ) {
            1e-4
        } else {
            1e-6
        };
        assert!(
            e.all.pos_max_mm < tol,
            "{}: {:.3e} mm",
            method.name(),
            e.all.pos_max_mm
        );
    }
}

#[test]
fn residuals_far_above_the_repeat_noise_warn_naming_the_worst_poses() {
    use kinecal::se3::{exp_se3, Twist};
    let m = load_robot("paper").unwrap();
    let commands: Vec<Vec<f64>> = excitation_poses(&m)
        .unwrap()
        .into_iter()
        .map(|p| p.commands)
        .collect();
    let mut rng = util::Gen(3);
    // an unmodelled error of ~0.3 mm per pose, repeats 0.005 mm apart
    let poses: Vec<MeasuredPose> = noise_free(&Geometry::nominal(&m), &commands)
        .into_iter()
        .map(|mut p| {
            let e = Twist::new(
                0.3 * rng.normal(),
                0.3 * rng.normal(),
                0.3 * rng.normal(),
                0.0,
                0.0,
                0.0,
            );
            p.attained = exp_se3(&e) * p.attained;
            let d = Twist::new(0.005, 0.0, 0.0, 0.0, 0.0, 0.0);
            p.repeats = vec![exp_se3(&d) * p.attained, exp_se3(&(-d)) * p.attained];
            p
        })
        .collect();
    let est = identify_ls(&m, &poses, &vec![0.0; m.n_parameters()], 1).unwrap();
    assert_eq!(est.warnings.len(), 1, "{:?}", est.warnings);
    assert!(
        est.warnings[0].contains("worst poses: p"),
        "{}",
        est.warnings[0]
    );
    // clean data does not warn
    let clean = identify_ls(
        &m,
        &noise_free(&Geometry::nominal(&m), &commands),
        &vec![0.0; m.n_parameters()],
        1,
    )
    .unwrap();
    assert!(clean.warnings.is_empty());
}

/// MAP on noise-free data of a full-size truth, from a tilted grid, told the
/// tracker is nearly perfect (1e-6 mm): the model it identifies predicts the
/// robot on every check set (the prior only decides the directions the data
/// do not see, and as the noise vanishes those are only the structural ones).
#[test]
fn map_recovers_a_noise_free_robot_on_every_check_set() {
    use kinecal::identification::{identify, Method, Options};
    use kinecal::study::checks::check_sets;
    use kinecal::study::experiment::{
        experiment_identification_plan, plan_commands, prediction_error,
    };
    let m = load_robot("paper").unwrap();
    let plan = experiment_identification_plan(&m, 10.0);
    let commands: Vec<Vec<f64>> = plan_commands(&m, &plan)
        .unwrap()
        .into_iter()
        .map(|c| c.1)
        .collect();
    let truth_values = draw_truth(&m, &TruthSigmas::default(), 3);
    let truth = Geometry::new(&m, &truth_values).unwrap();
    let data = noise_free(&truth, &commands);
    use kinecal::identification::Report;
    let run = |method: Method, report: Report| {
        identify(
            &m,
            &data,
            &vec![0.0; m.n_parameters()],
            &Options {
                method,
                tracker_sigma: 1e-6,
                report,
                ..Options::default()
            },
        )
    };
    let est = run(Method::Map, Report::Full).unwrap();
    assert_eq!(est.estimated.len(), m.n_parameters());
    let g = Geometry::new(&m, &est.values).unwrap();
    for set in check_sets(&m) {
        let cmds = plan_commands(&m, &set.plan).unwrap();
        let e = prediction_error(&truth, &g, &cmds).unwrap();
        assert!(
            e.all.pos_max_mm < 1e-5 && e.all.ori_max_deg < 1e-6,
            "{}: {:.2e} mm {:.2e} deg",
            set.name,
            e.all.pos_max_mm,
            e.all.ori_max_deg
        );
    }
    // plausible values: the prior keeps the flat directions at their tolerance
    let max_mm = (0..m.n_parameters())
        .filter(|&i| m.parameters[i].unit == kinecal::robot::Unit::Mm)
        .map(|i| est.values[i].abs())
        .fold(0.0, f64::max);
    assert!(max_mm < 3.0, "{max_mm}");
    assert!(est.covariance.is_some());

    // the lean reports give the same estimate and residual, without the
    // posterior, the data's own analysis or the flat directions
    for report in [Report::Estimate, Report::EstimateOfIdentifiedData] {
        let lean = run(Method::Map, report).unwrap();
        assert_eq!(lean.values, est.values, "{report:?}");
        assert_eq!(lean.residual_rms, est.residual_rms, "{report:?}");
        assert_eq!(lean.covariance, None, "{report:?}");
        assert!(
            lean.standard_errors.iter().all(Option::is_none),
            "{report:?}"
        );
        assert!(lean.flat.is_empty(), "{report:?}");
    }
    // from an estimate away from the nominal robot, the estimate alone
    // solves its closures first there (not at the nominal robot): the same
    // estimate to the closure's tolerance, at the tracker's default noise
    // (measured: 8e-11 of the prior sigma, 2e-10 of the posterior one; at a
    // told noise of 1e-6 mm the two stop one iteration apart, 0.06 posterior
    // sigma from each other, within the solver's stopping rule)
    let start: Vec<f64> = est.values.iter().map(|v| 0.9 * v).collect();
    let from = |report: Report| {
        identify(
            &m,
            &data,
            &start,
            &Options {
                report,
                ..Options::default()
            },
        )
        .unwrap()
    };
    let (full, lean) = (from(Report::Full), from(Report::EstimateOfIdentifiedData));
    for (i, (a, b)) in full.values.iter().zip(&lean.values).enumerate() {
        assert!(
            (a - b).abs() <= 1e-9 * m.prior_sigmas[i],
            "{}: {a} against {b}",
            m.parameters[i].name
        );
    }
    let refused = run(Method::Lm, Report::EstimateOfIdentifiedData).unwrap_err();
    assert!(refused.to_string().contains("map"), "{refused}");
}

#[test]
fn every_identification_reports_how_it_stopped() {
    use kinecal::identification::{identify, Method, Options, Stop};
    let m = load_robot("paper").unwrap();
    let commands: Vec<Vec<f64>> = excitation_poses(&m)
        .unwrap()
        .into_iter()
        .map(|p| p.commands)
        .collect();
    let truth = Geometry::new(&m, &vec![1e-3; m.n_parameters()]).unwrap();
    let poses = noise_free(&truth, &commands);
    let zero = vec![0.0; m.n_parameters()];
    let ls = identify(
        &m,
        &poses,
        &zero,
        &Options {
            method: Method::Ls,
            iterations: 3,
            ..Options::default()
        },
    )
    .unwrap();
    assert_eq!(
        (ls.convergence.iterations, ls.convergence.stop),
        (3, Stop::Steps)
    );
    let lm = identify(
        &m,
        &poses,
        &zero,
        &Options {
            method: Method::Lm,
            ..Options::default()
        },
    )
    .unwrap();
    // noise-free in-model data: lm converges, in a few steps, with a vanishing last step
    assert!(
        matches!(lm.convergence.stop, Stop::Converged | Stop::NoDescent),
        "{:?}",
        lm.convergence
    );
    assert!(lm.convergence.iterations < 20, "{:?}", lm.convergence);
}

/// The MAP estimate of the paper robot (noisy data, the default tilted
/// plan) meets the MAP optimality condition with `J = W H S` recomputed at
/// the estimate itself (cold closures): `gᵀ A⁻¹ g` below the solver's stop
/// (1e-3 χ²), for `g = Jᵀ r − x / σ`, `r = W δP` and `A = JᵀJ + I`; and its
/// posterior sigmas are those of that `A` to 1 % (`S A⁻¹ S` times the
/// noise factor `‖r‖² / (m − p_eff)`, at least 1, `p_eff = n − tr A⁻¹`).
/// The check holds whatever steps the fit took; as measured (not asserted
/// here), truth seeds 3 and 8 take their second step (0.58 and 0.32 prior
/// sigmas) as a chord step that the cost's fall admitted, and seed 5 its
/// smaller one (0.07) below the start's limit, as before.
#[test]
fn map_of_the_paper_robot_meets_the_optimality_condition_at_its_estimate() {
    use kinecal::identification::{identify, jacobian_and_residual, pose_whitening, Options};
    use kinecal::study::experiment::{
        experiment_identification_plan, plan_commands, simulate_measured,
    };
    use kinecal::study::simulation::TrackerSettings;
    use nalgebra::{DMatrix, DVector};
    let m = load_robot("paper").unwrap();
    let plan = experiment_identification_plan(&m, 10.0);
    let commands = plan_commands(&m, &plan).unwrap();
    let n = m.n_parameters();
    let opts = Options::default();
    for seed in [3, 8, 5] {
        let truth = Geometry::new(&m, &draw_truth(&m, &TruthSigmas::default(), seed)).unwrap();
        let data = simulate_measured(&truth, &commands, &TrackerSettings::default(), 1).unwrap();
        let est = identify(&m, &data, &vec![0.0; n], &opts).unwrap();
        assert_eq!(
            est.convergence.stop,
            kinecal::identification::Stop::Converged,
            "seed {seed}"
        );
        let (h, dp) =
            jacobian_and_residual(&Geometry::new(&m, &est.values).unwrap(), &data).unwrap();
        let w = pose_whitening(&m, &data, opts.tracker_sigma);
        let s = &m.prior_sigmas;
        // J = W H S, r = W δP, pose by pose
        let mut j = DMatrix::zeros(h.nrows(), n);
        let mut r = DVector::zeros(dp.len());
        for (k, wk) in w.iter().enumerate() {
            let rows = wk * h.rows(6 * k, 6);
            for (c, sc) in s.iter().enumerate() {
                j.view_mut((6 * k, c), (6, 1))
                    .copy_from(&(rows.column(c) * *sc));
            }
            r.rows_mut(6 * k, 6).copy_from(&(wk * dp.rows(6 * k, 6)));
        }
        let z = DVector::from_fn(n, |i, _| est.values[i] / s[i]);
        let g = j.transpose() * &r - z;
        let a = j.transpose() * &j + DMatrix::identity(n, n);
        let a_inv = a.try_inverse().unwrap();
        let chi2 = g.dot(&(&a_inv * &g));
        assert!(chi2 < 1e-3, "seed {seed}: gᵀA⁻¹g = {chi2:e}");
        let p_eff = n as f64 - a_inv.trace();
        let noise_factor = (r.norm_squared() / (r.len() as f64 - p_eff)).max(1.0);
        let cov = est.covariance.as_ref().unwrap();
        for i in 0..n {
            let (got, want) = (
                cov[(i, i)].sqrt(),
                (a_inv[(i, i)] * noise_factor).sqrt() * s[i],
            );
            assert!(
                (got - want).abs() < 1e-2 * want,
                "seed {seed}, {}: posterior sigma {got:e} against {want:e} at the estimate",
                m.parameters[i].name
            );
        }
    }
}

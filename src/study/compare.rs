//! The comparison of estimators as calibrations: the whole experiment
//! (measure-identify-compensate loops on the tilted identification grid) per
//! method and truth seed, verified on every check set, with the
//! plausibility of the identified values.
//!
//! Seeds: truth seed `s`, measurement-noise seed `1000 + s` (loop k adds k),
//! so the figures of one seed do not depend on which other seeds run.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::error::Result;
use crate::identification::Method;
use crate::robot::{Model, Unit};
use crate::study::experiment::{run_experiment, ExperimentResult, ExperimentSettings};

/// One check set's figures (compensated, noise-free, against the truth).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct CheckFigures {
    /// Largest position error (mm).
    pub pos_max_mm: f64,
    /// Mean position error (mm).
    pub pos_mean_mm: f64,
    /// Largest orientation error (deg).
    pub ori_max_deg: f64,
    /// Mean orientation error (deg).
    pub ori_mean_deg: f64,
}

/// One estimator's experiment on one truth seed.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentRun {
    /// The estimator's name.
    pub method: &'static str,
    /// The truth seed (noise seed 1000 + seed).
    pub seed: u64,
    /// Check set name → figures after the last loop.
    pub checks: BTreeMap<String, CheckFigures>,
    /// max |identified value| over all parameters of the unit / the largest
    /// |true error| of that unit (plausibility; ≤ 3 is plausible).
    pub value_ratio_mm: f64,
    /// The same ratio for the rotation parameters.
    pub value_ratio_deg: f64,
    /// max |identified value| (mm, deg).
    pub value_max_mm: f64,
    /// Largest |identified value| of a rotation parameter (deg).
    pub value_max_deg: f64,
}

/// The figures of a finished experiment.
pub fn experiment_run(model: &Model, r: &ExperimentResult) -> ExperimentRun {
    let est = r
        .loops
        .last()
        .map_or(vec![0.0; model.n_parameters()], |l| l.estimate.clone());
    let max_of = |v: &[f64], u: Unit| {
        (0..model.n_parameters())
            .filter(|&i| model.parameters[i].unit == u)
            .map(|i| v[i].abs())
            .fold(0.0, f64::max)
    };
    let (vm, vr) = (max_of(&est, Unit::Mm), max_of(&est, Unit::Rad));
    let (tm, tr) = (max_of(&r.truth, Unit::Mm), max_of(&r.truth, Unit::Rad));
    ExperimentRun {
        method: r.settings.method.name(),
        seed: r.settings.truth_seed,
        checks: r
            .checks
            .iter()
            .map(|(n, e, _)| {
                (
                    n.clone(),
                    CheckFigures {
                        pos_max_mm: e.all.pos_max_mm,
                        pos_mean_mm: e.all.pos_mean_mm,
                        ori_max_deg: e.all.ori_max_deg,
                        ori_mean_deg: e.all.ori_mean_deg,
                    },
                )
            })
            .collect(),
        value_ratio_mm: vm / tm.max(1e-300),
        value_ratio_deg: vr / tr.max(1e-300),
        value_max_mm: vm,
        value_max_deg: vr.to_degrees(),
    }
}

/// Runs the experiment for every method and truth seed (noise seed 1000 + s),
/// `base` giving loops, plan tilt and tracker; in parallel over (seed, method),
/// results in (method, seed) order.
pub fn compare_experiments(
    model: &Model,
    seeds: &[u64],
    methods: &[Method],
    base: &ExperimentSettings,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<ExperimentRun>> {
    use rayon::prelude::*;
    let jobs: Vec<(Method, u64)> = methods
        .iter()
        .flat_map(|&m| seeds.iter().map(move |&s| (m, s)))
        .collect();
    jobs.par_iter()
        .map(|&(method, s)| {
            let settings = ExperimentSettings {
                truth_seed: s,
                seed: 1000 + s,
                method,
                checks: true,
                pose_study: false,
                ..base.clone()
            };
            let r = run_experiment(model, &settings)?;
            progress();
            Ok(experiment_run(model, &r))
        })
        .collect()
}

/// The median over runs of one figure of one check set.
pub fn median_check(runs: &[&ExperimentRun], set: &str, f: fn(&CheckFigures) -> f64) -> f64 {
    let v: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.checks.get(set).map(f))
        .collect();
    crate::linalg::median(&v)
}

/// The table `compare-methods --loops` prints: one row per method, per check
/// set the median (over seeds) of the max position / orientation error, and
/// the median plausibility ratios.
pub fn comparison_table(runs: &[ExperimentRun], methods: &[Method]) -> String {
    use std::fmt::Write;
    let sets: Vec<String> = runs
        .first()
        .map(|r| r.checks.keys().cloned().collect())
        .unwrap_or_default();
    let mut s = String::new();
    write!(s, "{:>18} |", "method").unwrap();
    for set in &sets {
        write!(s, " {:>17} |", format!("{set} mm / deg")).unwrap();
    }
    writeln!(s, " {:>13}", "|x|/|x_true|").unwrap();
    for &m in methods {
        let r: Vec<&ExperimentRun> = runs.iter().filter(|r| r.method == m.name()).collect();
        if r.is_empty() {
            continue;
        }
        write!(s, "{:>18} |", m.name()).unwrap();
        for set in &sets {
            write!(
                s,
                " {:>8.4} {:>8.4} |",
                median_check(&r, set, |c| c.pos_max_mm),
                median_check(&r, set, |c| c.ori_max_deg)
            )
            .unwrap();
        }
        let med = |f: fn(&ExperimentRun) -> f64| {
            crate::linalg::median(&r.iter().map(|x| f(x)).collect::<Vec<_>>())
        };
        writeln!(
            s,
            " {:>6.2} {:>6.2}",
            med(|x| x.value_ratio_mm),
            med(|x| x.value_ratio_deg)
        )
        .unwrap();
    }
    s
}

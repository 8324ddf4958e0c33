//! Studies on the virtual robot: `experiment` (and its Monte Carlo) and
//! `compare-methods`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use kinecal::identification::Method;
use kinecal::report;
use kinecal::study::experiment::{
    compare_methods, monte_carlo_summary, run_experiment, ExperimentSettings,
};
use kinecal::study::simulation::TrackerSettings;

use super::args::{check_writable, emit, progress_bar, JsonArg, MethodArg, RobotArg};

/// Arguments of `kinecal experiment`.
#[derive(clap::Args)]
pub struct ExperimentArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Seed of the virtual robot's source errors.
    #[arg(long, default_value_t = 5)]
    truth_seed: u64,
    /// Seed of the measurement noise (loop k uses seed + k).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Measure-identify-compensate loops.
    #[arg(long, default_value_t = 3)]
    loops: usize,
    /// Estimator (default: the library's default, lm).
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
    /// Folder for report.html (created; an existing report is kept unless --force).
    #[arg(long, default_value = "kinecal-experiment")]
    out: PathBuf,
    /// Repeat over N truth seeds (from --truth-seed; noise seed --seed + 1000 k) and report median / min / max.
    #[arg(long)]
    monte_carlo: Option<u64>,
    /// Overwrite an existing report.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    json: JsonArg,
}

/// `kinecal experiment`.
pub fn experiment(a: &ExperimentArgs) -> Result<()> {
    let model = a.robot.load()?;
    let defaults = ExperimentSettings::default();
    let settings = ExperimentSettings {
        truth_seed: a.truth_seed,
        seed: a.seed,
        loops: a.loops,
        method: a.method.map_or(defaults.method, Method::from),
        ..defaults
    };
    settings.validate()?;
    if let Some(n) = a.monte_carlo {
        let pb = progress_bar(n, "experiments");
        pb.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        let summary = monte_carlo_summary(&model, &settings, n, &|| pb.inc(1));
        pb.finish_and_clear();
        let summary = summary?;
        return emit(
            a.json.json,
            || serde_json::to_value(&summary).unwrap_or(serde_json::Value::Null),
            || report::text::monte_carlo_text(&summary),
        );
    }
    let html_path = a.out.join("report.html");
    check_writable(&html_path, a.force)?;
    let r = run_experiment(&model, &settings)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let html = report::html::experiment_html(
        &model,
        &r,
        &format!(
            "kinecal experiment --robot {} --truth-seed {} --seed {} --loops {} --method {}",
            a.robot.robot,
            settings.truth_seed,
            settings.seed,
            settings.loops,
            settings.method.name()
        ),
    );
    kinecal::io::write_new(&html_path, &html, a.force).map_err(super::args::with_force_hint)?;
    emit(
        a.json.json,
        || report::experiment_json(&model, &r),
        || {
            format!(
                "{}\nreport: {}\n",
                report::experiment_text(&model, &r),
                html_path.display()
            )
        },
    )
}

/// Arguments of `kinecal compare-methods`.
#[derive(clap::Args)]
pub struct CompareArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Truth seeds: "1-8" or "1,2,5".
    #[arg(long, default_value = "1-8")]
    seeds: String,
    #[command(flatten)]
    json: JsonArg,
}

/// `kinecal compare-methods`.
pub fn compare(a: &CompareArgs) -> Result<()> {
    let model = a.robot.load()?;
    let seeds = parse_seeds(&a.seeds)?;
    let pb = progress_bar(seeds.len() as u64, "seeds");
    pb.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    let runs = compare_methods(
        &model,
        &seeds,
        &Method::ALL,
        &TrackerSettings::default(),
        &|| pb.inc(1),
    );
    pb.finish_and_clear();
    let runs = runs?;
    let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
    emit(
        a.json.json,
        || serde_json::to_value(&runs).unwrap_or(serde_json::Value::Null),
        || report::text::compare_text(&runs, &names, &seeds),
    )
}

/// `"A-B"` or `"A,B,C"`, at most 10^4 seeds.
fn parse_seeds(s: &str) -> Result<Vec<u64>> {
    let bad = || anyhow::anyhow!("--seeds '{s}': expected a range 'A-B' or a list 'A,B,C'");
    let seeds: Vec<u64> = if let Some((a, b)) = s.split_once('-') {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if a > b {
            return Err(bad());
        }
        if b - a >= 10_000 {
            bail!("--seeds '{s}': at most 10000 seeds");
        }
        (a..=b).collect()
    } else {
        s.split(',')
            .map(|x| x.trim().parse().map_err(|_| bad()))
            .collect::<Result<_>>()?
    };
    if seeds.len() > 10_000 {
        bail!("--seeds '{s}': at most 10000 seeds");
    }
    Ok(seeds)
}

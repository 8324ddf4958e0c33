//! Studies on the virtual robot: `experiment` (and its Monte Carlo) and
//! `compare-methods`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use kinecal::identification::Method;
use kinecal::io::ParameterFile;
use kinecal::report;
use kinecal::study::experiment::{
    compare_methods, monte_carlo_summary, run_experiment, ExperimentSettings,
};

use super::args::{check_writable, emit, progress_bar, JsonArg, RobotArg};

/// Arguments of `kinecal experiment`.
#[derive(clap::Args)]
pub struct ExperimentArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Seed of the virtual robot's source errors (at most 2^48).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(..=super::args::MAX_SEED))]
    truth_seed: u64,
    /// Seed of the measurement noise (loop k uses seed + k; at most 2^48).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(..=super::args::MAX_SEED))]
    seed: u64,
    /// Measure-identify-compensate loops.
    #[arg(long, default_value_t = 3)]
    loops: usize,
    /// Estimator (default: the library's default, map).
    #[arg(long, value_enum)]
    method: Option<Method>,
    /// Identification poses of one's own (a poses file, e.g. from plan --optimal)
    /// instead of the grid tilted by --id-tilt.
    #[arg(long)]
    id_poses: Option<PathBuf>,
    /// Tilt (deg) of the identification grid (0: the paper's grid at one orientation).
    #[arg(long, default_value_t = 10.0)]
    id_tilt: f64,
    /// Verification poses of one's own (a poses file, e.g. from plan on layers
    /// the robot reaches) instead of the paper's layers z = ±30 mm; the report
    /// maps them layer by layer (by z).
    #[arg(long)]
    ver_poses: Option<PathBuf>,
    /// Skip the study of the verification error against the number of (D-optimal)
    /// poses (6 to 54, one map identification each; in the report and the JSON).
    #[arg(long)]
    no_pose_study: bool,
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
        method: a.method.unwrap_or(defaults.method),
        id_tilt_deg: a.id_tilt,
        plan: identification_poses(&model, a.id_poses.as_deref(), a.id_tilt)?,
        ver_plan: verification_poses(&model, a.ver_poses.as_deref())?,
        pose_study: !a.no_pose_study,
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
    for f in [
        &html_path,
        &a.out.join("truth.toml"),
        &a.out.join("params.toml"),
    ] {
        check_writable(f, a.force)?;
    }
    let r = run_experiment(&model, &settings)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let html = report::html::experiment_html(&model, &r, &reproduce_command(a, &settings));
    kinecal::io::write_new(&html_path, &html, a.force).map_err(super::args::with_force_hint)?;
    // the truth and the final estimate, for checks on poses of one's own
    let n = model.n_parameters();
    let truth = ParameterFile::new(
        &model,
        r.truth.clone(),
        vec![None; n],
        Vec::new(),
        format!(
            "kinecal experiment --robot {} --truth-seed {}: the virtual robot's source errors",
            a.robot.robot, settings.truth_seed
        ),
    )?;
    let estimate = r.loops.last().map_or(vec![0.0; n], |l| l.estimate.clone());
    let params = ParameterFile::new(
        &model,
        estimate,
        vec![None; n],
        Vec::new(),
        format!(
            "kinecal experiment --robot {} --truth-seed {} --seed {} --loops {} --method {}: the final estimate",
            a.robot.robot,
            settings.truth_seed,
            settings.seed,
            settings.loops,
            settings.method.name()
        ),
    )?;
    for (name, file) in [("truth.toml", &truth), ("params.toml", &params)] {
        kinecal::io::write_new(
            &a.out.join(name),
            &kinecal::io::format_parameters(&model, file),
            a.force,
        )
        .map_err(super::args::with_force_hint)?;
    }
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

/// The command that runs this experiment again (the report shows it).
fn reproduce_command(a: &ExperimentArgs, settings: &ExperimentSettings) -> String {
    let mut c = format!(
        "kinecal experiment --robot {} --truth-seed {} --seed {} --loops {} --method {}",
        a.robot.robot,
        settings.truth_seed,
        settings.seed,
        settings.loops,
        settings.method.name()
    );
    match &a.id_poses {
        Some(p) => c.push_str(&format!(" --id-poses {}", p.display())),
        None => c.push_str(&format!(" --id-tilt {}", a.id_tilt)),
    }
    if let Some(p) = &a.ver_poses {
        c.push_str(&format!(" --ver-poses {}", p.display()));
    }
    if a.no_pose_study {
        c.push_str(" --no-pose-study");
    }
    c
}

/// The identification plan of the experiment: a poses file of one's own,
/// or None for the grid tilted by `tilt` (deg, checked).
fn identification_poses(
    model: &kinecal::Model,
    id_poses: Option<&std::path::Path>,
    tilt: f64,
) -> Result<Option<Vec<kinecal::kinematics::TargetPose>>> {
    if !(tilt.is_finite() && (0.0..90.0).contains(&tilt)) {
        bail!("--id-tilt {tilt}: degrees, at least 0 and less than 90");
    }
    match id_poses {
        None => Ok(None),
        Some(p) => Ok(Some(kinecal::io::read_poses(p, &model.reference_pose())?)),
    }
}

/// The verification plan of the experiment: a poses file of one's own, or
/// None for the paper's layers.
fn verification_poses(
    model: &kinecal::Model,
    ver_poses: Option<&std::path::Path>,
) -> Result<Option<Vec<kinecal::kinematics::TargetPose>>> {
    Ok(ver_poses
        .map(|p| kinecal::io::read_poses(p, &model.reference_pose()))
        .transpose()?)
}

/// Arguments of `kinecal compare-methods`.
#[derive(clap::Args)]
pub struct CompareArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Truth seeds: "1-8" or "1,2,5".
    #[arg(long, default_value = "1-8")]
    seeds: String,
    /// Run the whole experiment (this many loops, truth seed s, noise seed 1000 + s)
    /// per method and seed, and verify on every check set (paper, tilt10, tilt30,
    /// wide, high, random).
    #[arg(long)]
    loops: Option<usize>,
    /// With --loops: tilt (deg) of the identification grid.
    #[arg(long, default_value_t = 10.0)]
    tilt: f64,
    /// With --loops: the methods to compare, comma-separated (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    methods: Vec<Method>,
    /// Identification poses of one's own (a poses file) instead of the paper's
    /// grid (tilted by --tilt with --loops).
    #[arg(long)]
    id_poses: Option<PathBuf>,
    /// Verification poses of one's own (a poses file) instead of the paper's layers z = ±30 mm.
    #[arg(long)]
    ver_poses: Option<PathBuf>,
    #[command(flatten)]
    json: JsonArg,
}

/// `kinecal compare-methods`.
pub fn compare(a: &CompareArgs) -> Result<()> {
    let model = a.robot.load()?;
    let seeds = parse_seeds(&a.seeds)?;
    // both modes' plans (and, with --loops, the tilt of the default grid)
    let settings = ExperimentSettings {
        id_tilt_deg: a.tilt,
        plan: identification_poses(&model, a.id_poses.as_deref(), a.tilt)
            .map_err(|e| anyhow::anyhow!("{}", e.to_string().replace("--id-tilt", "--tilt")))?,
        ver_plan: verification_poses(&model, a.ver_poses.as_deref())?,
        ..Default::default()
    };
    if let Some(loops) = a.loops {
        let base = ExperimentSettings { loops, ..settings };
        return compare_experiments_cli(a, &model, &seeds, &base);
    }
    let pb = progress_bar(seeds.len() as u64, "seeds");
    pb.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    let runs = compare_methods(&model, &seeds, &Method::ALL, &settings, &|| pb.inc(1));
    pb.finish_and_clear();
    let (runs, counts) = runs?;
    let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
    emit(
        a.json.json,
        || serde_json::to_value(&runs).unwrap_or(serde_json::Value::Null),
        || report::text::compare_text(&runs, &names, &seeds, counts),
    )
}

/// `compare-methods --loops N`: the experiment per method and truth seed, every check set.
fn compare_experiments_cli(
    a: &CompareArgs,
    model: &kinecal::Model,
    seeds: &[u64],
    base: &ExperimentSettings,
) -> Result<()> {
    use kinecal::study::compare::{compare_experiments, comparison_table};
    let loops = base.loops;
    let methods: Vec<Method> = if a.methods.is_empty() {
        Method::ALL.to_vec()
    } else {
        a.methods.clone()
    };
    base.validate()?;
    let pb = progress_bar((seeds.len() * methods.len()) as u64, "experiments");
    pb.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    let runs = compare_experiments(model, seeds, &methods, base, &|| pb.inc(1));
    pb.finish_and_clear();
    let runs = runs?;
    emit(
        a.json.json,
        || serde_json::to_value(&runs).unwrap_or(serde_json::Value::Null),
        || {
            format!(
                "median over truth seeds {seeds:?} (noise seed 1000 + s) of the max error, {loops} loop(s), identification plan: {}; compensated, noise-free, against the truth\n{}",
                base.id_plan_text(),
                comparison_table(&runs, &methods)
            )
        },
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
            bail!("--seeds '{s}': a range 'A-B' runs upwards (A <= B)");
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
    if let Some(x) = seeds.iter().find(|&&x| x > super::args::MAX_SEED) {
        bail!("--seeds '{s}': seed {x} beyond 2^48");
    }
    if let Some((i, x)) = seeds
        .iter()
        .enumerate()
        .find(|(i, x)| seeds[..*i].contains(x))
    {
        bail!("--seeds '{s}': seed {x} given twice (item {})", i + 1);
    }
    Ok(seeds)
}

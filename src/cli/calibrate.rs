//! The calibration itself: `identify` and `compensate`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Context, Result};

use kinecal::compensation::{CompensationMethod, Compensator};
use kinecal::identification::{identify as identify_errors, Options};
use kinecal::io::{self, ParameterFile};
use kinecal::report;

use kinecal::identification::diagnosis::Scaling;
use kinecal::identification::Method;
use kinecal::measurement::FullPose;

use super::args::{
    emit, progress_bar, show_when_slow, warn_all, with_force_hint, JsonArg, OutArgs, RobotArg,
};

/// Arguments of `kinecal identify`.
#[derive(clap::Args)]
pub struct IdentifyArgs {
    #[command(flatten)]
    pub(super) robot: RobotArg,
    /// Tracker measurements (measurements.csv).
    #[arg(long)]
    pub(super) measurements: PathBuf,
    /// Current estimate (default: nominal); the result is initial + increment.
    #[arg(long)]
    initial: Option<PathBuf>,
    /// Estimator (default: map, the best held-out prediction on every check set, see
    /// README; lm for a serial arm from a D-H table or URDF).
    #[arg(long, value_enum)]
    pub(super) method: Option<Method>,
    /// Robust identification (map only): reweights the poses (Huber, then a redescending
    /// taper), names the outlying poses and their reflector.
    #[arg(long)]
    robust: bool,
    /// Also write the posterior covariance of the source errors (map) as CSV, for
    /// predict-uncertainty.
    #[arg(long)]
    covariance: Option<PathBuf>,
    /// Gauss-Newton relinearisations of the linear methods (1 = the paper's linear estimator).
    #[arg(long, default_value_t = 1)]
    iterations: usize,
    /// Tracker noise per point and axis (mm) for the wls/lm weights.
    #[arg(long, default_value_t = 0.010)]
    tracker_sigma: f64,
    /// How a full pose is made from the reflectors.
    #[arg(long, value_enum, default_value = "registration")]
    full_pose: FullPose,
    /// stepwise-pca: column scaling.
    #[arg(long, value_enum, default_value = "unit")]
    pca_scaling: Scaling,
    /// stepwise-pca: principal components to drop (default: one per relationship diagnosed).
    #[arg(long)]
    pca_drop: Option<usize>,
    #[command(flatten)]
    pub(super) out: OutArgs,
    #[command(flatten)]
    pub(super) json: JsonArg,
    #[command(flatten)]
    serial: super::serial::SerialFlags,
}

/// `kinecal identify`.
pub fn identify(a: &IdentifyArgs) -> Result<()> {
    let model = a.robot.load()?;
    let s = &a.serial;
    // each path's flags, refused on the other rather than ignored
    let (own, other) = if model.setup.serial {
        let d = Options::default();
        (
            "a serial arm from a D-H table or URDF, identified by lm from its nominal description",
            vec![
                (a.initial.is_some(), "--initial"),
                (a.robust, "--robust"),
                (a.covariance.is_some(), "--covariance"),
                (a.iterations != d.iterations, "--iterations"),
                (a.tracker_sigma != d.tracker_sigma, "--tracker-sigma"),
                (a.full_pose != FullPose::Registration, "--full-pose"),
                (a.pca_scaling != d.pca_scaling, "--pca-scaling"),
                (a.pca_drop.is_some(), "--pca-drop"),
            ],
        )
    } else {
        (
            "identified by --method (map by default); the flags are for serial arms from a D-H table or URDF",
            vec![
                (s.cross_validate.is_some(), "--cross-validate"),
                (s.compliance.is_some(), "--compliance"),
                (s.cyclic.is_some(), "--cyclic"),
                (s.screen_cyclic.is_some(), "--screen-cyclic"),
                (s.train_subset.is_some(), "--train-subset"),
                (s.use_std, "--use-std"),
                (
                    s.rot_weight != kinecal::ik::damped::ROT_WEIGHT,
                    "--rot-weight",
                ),
            ],
        )
    };
    super::args::refuse_flags_of_another_path(&other, &model.name, own)?;
    if model.setup.serial {
        return super::serial::identify_serial(a, s, &model);
    }
    a.out.check()?;
    let opts = Options {
        method: a.method.unwrap_or(Method::Map),
        iterations: a.iterations,
        tracker_sigma: a.tracker_sigma,
        pca_scaling: a.pca_scaling,
        pca_drop: a.pca_drop,
        ..Options::default()
    };
    opts.validate()?;
    let data = io::read_measurements(&model, &a.measurements)?;
    warn_all(&data.warnings);
    let init = match &a.initial {
        Some(p) => io::read_parameters(&model, p)?.values,
        None => vec![0.0; model.n_parameters()],
    };
    let poses = kinecal::measurement::measured_poses(&model, &data.rows, a.full_pose)?;
    if let Some(c) = &a.covariance {
        super::args::check_writable(c, a.out.force)?;
    }
    let est = if a.robust {
        identify_robust(&model, &poses, &data.rows, &init, &opts)?
    } else {
        identify_errors(&model, &poses, &init, &opts)?
    };
    warn_all(&est.warnings);
    for n in &est.notes {
        eprintln!("note: {n}");
    }
    if let Some(path) = &a.covariance {
        let Some(cov) = &est.covariance else {
            bail!("--covariance: only the map estimator has a posterior covariance (use --method map)");
        };
        io::write_new(
            path,
            &io::covariance::format_covariance(&model, cov),
            a.out.force,
        )
        .map_err(with_force_hint)?;
        eprintln!("wrote {}", path.display());
    }
    let method = opts.method.name();
    let comment = format!(
        "kinecal identify --robot {} --measurements {} --method {method} --iterations {}\n{} poses; {} irreducible source errors; residual RMS {:.4} mm / {:.5} deg\nunidentifiable parameters keep their initial value (0 from nominal)",
        a.robot.robot,
        a.measurements.display(),
        a.iterations,
        poses.len(),
        est.identifiability.rank,
        est.residual_rms.0,
        est.residual_rms.1.to_degrees()
    );
    let file = ParameterFile::identified(&model, &est, comment)?;
    a.out.write(&io::format_parameters(&model, &file))?;
    emit(
        a.json.json,
        || {
            let mut v = report::json::identification_json(method, poses.len(), &est);
            v["notes"] = serde_json::json!(est.notes);
            v["practically_unidentifiable"] = report::json::flat_json(&model, &est.flat);
            v
        },
        || {
            format!(
                "{method}: {} poses, {} irreducible source errors, residual RMS {:.4} mm / {:.5} deg; {} steps, stopped: {:?}\n{}",
                poses.len(),
                est.identifiability.rank,
                est.residual_rms.0,
                est.residual_rms.1.to_degrees(),
                est.convergence.iterations,
                est.convergence.stop,
                kinecal::identification::practical::flat_directions_text(&model, &est.flat)
            )
        },
    )
}

/// `identify --robust`: reweighted identification, the outlying poses and
/// their reflector named on standard error.
fn identify_robust(
    model: &kinecal::Model,
    poses: &[kinecal::measurement::MeasuredPose],
    rows: &[kinecal::measurement::MeasurementRow],
    init: &[f64],
    opts: &Options,
) -> Result<kinecal::identification::Identification> {
    use kinecal::identification::robust::{identify_robust, name_reflectors, CHI6_MEDIAN};
    let reference = kinecal::identification::Reference::new(model)?;
    let mut r = identify_robust(model, &reference, poses, init, opts)?;
    name_reflectors(
        model,
        &r.identification.values,
        poses,
        rows,
        &mut r.outliers,
    )?;
    for o in &r.outliers {
        let reflector = o.reflector.map_or(String::new(), |(i, e)| {
            format!(
                ", reflector m{} is {e:.3} mm from the model's prediction",
                i + 1
            )
        });
        eprintln!(
            "outlier: pose {} residual {:.4} mm / {:.4} deg ({:.0}x the typical pose), weight {:.2}{reflector}",
            o.pose, o.residual_mm, o.residual_deg, o.normalised / CHI6_MEDIAN, o.weight
        );
    }
    Ok(r.identification)
}

/// `--method` of compensation.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum CompensationArg {
    /// The paper's Eq. (38): one linear step about the nominal commands.
    Linear,
    /// Eq. (38) iterated Gauss-Newton to 1e-6 mm / 1e-9 rad.
    Iterated,
}

/// Arguments of `kinecal compensate`.
#[derive(clap::Args)]
pub struct CompensateArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Identified source errors (params.toml).
    #[arg(long)]
    params: PathBuf,
    /// Target poses (poses.csv), of any length: read in chunks.
    #[arg(long)]
    poses: PathBuf,
    /// How the commands are compensated.
    #[arg(long, value_enum, default_value = "iterated")]
    method: CompensationArg,
    #[command(flatten)]
    out: OutArgs,
    /// Serial arms: seed commands per pose (commands.csv; default: UR closed form or home).
    #[arg(long)]
    seed_commands: Option<PathBuf>,
    /// Serial arms: the targets are in the robot base frame (e.g. an export's goal poses), not the tracker's.
    #[arg(long)]
    in_base: bool,
    /// Serial arms: a target the calibrated arm cannot reach exactly (a singular configuration)
    /// gets the commands of the closest reachable pose when that is at most this far (mm).
    #[arg(long, default_value_t = kinecal::compensation::serial::ACCEPT_MM)]
    accept_mm: f64,
    /// Serial arms: the orientation counterpart of --accept-mm (deg).
    #[arg(long, default_value_t = kinecal::compensation::serial::ACCEPT_DEG)]
    accept_deg: f64,
}

/// `kinecal compensate`: streams the poses through the compensator. An
/// unreachable pose is reported by id and the others are still written;
/// the exit code is then 1. INT, TERM and HUP stop the run and remove the
/// partial file.
pub fn compensate(a: &CompensateArgs) -> Result<()> {
    let model = a.robot.load()?;
    // each compensator's flags, refused on the other rather than ignored
    let other = if model.setup.serial {
        vec![(
            !matches!(a.method, CompensationArg::Iterated),
            "--method linear",
        )]
    } else {
        vec![
            (a.seed_commands.is_some(), "--seed-commands"),
            (a.in_base, "--in-base"),
            (
                a.accept_mm != kinecal::compensation::serial::ACCEPT_MM,
                "--accept-mm",
            ),
            (
                a.accept_deg != kinecal::compensation::serial::ACCEPT_DEG,
                "--accept-deg",
            ),
        ]
    };
    super::args::refuse_flags_of_another_path(
        &other,
        &model.name,
        if model.setup.serial {
            "a serial arm's commands are solved on the calibrated nonlinear model"
        } else {
            "the flags are for serial arms from a D-H table or URDF"
        },
    )?;
    if model.setup.serial {
        for (flag, v, unit) in [
            ("--accept-mm", a.accept_mm, "mm"),
            ("--accept-deg", a.accept_deg, "deg"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                bail!("{flag} {v}: must be a positive number ({unit})");
            }
        }
        return super::serial::compensate_serial(
            a.in_base,
            &a.robot.robot,
            &a.params,
            &a.poses,
            a.seed_commands.as_deref(),
            &a.out.out,
            a.out.force,
            &kinecal::compensation::serial::SerialOptions {
                accept_mm: a.accept_mm,
                accept_deg: a.accept_deg,
                ..Default::default()
            },
        );
    }
    a.out.check()?;
    let method = match a.method {
        CompensationArg::Linear => CompensationMethod::Linear,
        CompensationArg::Iterated => CompensationMethod::Iterated,
    };
    let p = io::read_parameters(&model, &a.params)?;
    let comp = Compensator::new(&model, &p.values, method)?;
    let cancel = Arc::new(AtomicBool::new(false));
    let flag = cancel.clone();
    // a second handler cannot be installed in one process; the run still works without it
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    let total = io::stream::count_data_lines(&a.poses)?;
    let pb = progress_bar(total, "compensating");
    let (start, shown) = (std::time::Instant::now(), AtomicBool::new(false));
    let report = io::stream::compensate_file(
        &model,
        &comp,
        &a.poses,
        &a.out.out,
        a.out.force,
        &|n| {
            pb.inc(n);
            show_when_slow(&pb, start, &shown);
        },
        &cancel,
    );
    pb.finish_and_clear();
    let report = report
        .map_err(with_force_hint)
        .with_context(|| format!("compensating {}", a.poses.display()))?;
    warn_all(&report.warnings);
    eprintln!(
        "wrote {} ({} of {} poses)",
        a.out.out.display(),
        report.written,
        report.poses
    );
    if !report.failures.is_empty() {
        for f in &report.failures {
            eprintln!("  {f}");
        }
        bail!(
            "{} of {} poses could not be compensated (listed above); the other {} are written",
            report.failures.len(),
            report.poses,
            report.written
        );
    }
    Ok(())
}

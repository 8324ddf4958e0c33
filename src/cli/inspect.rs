//! Commands that look at a robot or a data set: `model`, `jacobian`,
//! `diagnose`, `evaluate`.

use std::path::PathBuf;

use anyhow::{bail, Result};

use kinecal::error_model::{identification_jacobian, pose_commands};
use kinecal::identification::diagnosis::diagnose_commands;
use kinecal::identification::identifiability::analyse_robot;
use kinecal::identification::practical::{flat_directions_text, plan_flat_directions};
use kinecal::io;
use kinecal::report;
use kinecal::study::evaluation::evaluate_measurements;
use kinecal::study::experiment::accuracy;
use kinecal::Geometry;

use kinecal::identification::diagnosis::Scaling;
use kinecal::measurement::FullPose;

use super::args::{emit, warn_all, JsonArg, OutArgs, RobotArg};

/// Arguments of `kinecal model`.
#[derive(clap::Args)]
pub struct ModelArgs {
    #[command(flatten)]
    robot: RobotArg,
    #[command(flatten)]
    json: JsonArg,
}

/// `kinecal model`.
pub fn model(a: &ModelArgs) -> Result<()> {
    let model = a.robot.load()?;
    if model.setup.serial && !a.json.json {
        super::serial::serial_setup(&model)?;
    }
    let analysis = analyse_robot(&model)?;
    // noise-aware identifiability at the excitation: the paper's tracker (0.010 mm, 3 visits)
    let flat = if model.points.len() >= 3 {
        plan_flat_directions(&model, &kinecal::plan::excitation_poses(&model)?, 0.010, 3)?
    } else {
        Vec::new()
    };
    emit(
        a.json.json,
        || {
            let mut v = report::json::model_json(&model, &analysis);
            v["practically_unidentifiable"] = report::json::flat_json(&model, &flat);
            v
        },
        || {
            format!(
                "{}\nnoise-aware identifiability at these poses (tracker 0.010 mm, 3 repeats, priors of the description):\n{}",
                report::text::model_text(&model, &analysis),
                flat_text(&model, &flat)
            )
        },
    )
}

/// The flat directions as text, or why there are none to show: the
/// noise-aware analysis needs a reflector layout (three or more points).
fn flat_text(
    model: &kinecal::Model,
    flat: &[kinecal::identification::practical::FlatDirection],
) -> String {
    if model.points.len() < 3 {
        "not computed: this robot measures no reflector layout (three or more points)\n".into()
    } else {
        flat_directions_text(model, flat)
    }
}

/// Arguments of `kinecal jacobian`.
#[derive(clap::Args)]
pub struct JacobianArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Commands (commands.csv) at which to evaluate H.
    #[arg(long)]
    commands: PathBuf,
    #[command(flatten)]
    out: OutArgs,
}

/// `kinecal jacobian`.
pub fn jacobian(a: &JacobianArgs) -> Result<()> {
    let model = a.robot.load()?;
    a.out.check()?;
    let rows = io::read_commands(&model, &a.commands)?;
    let poses = pose_commands(&Geometry::nominal(&model), &rows)?;
    let (h, _) = identification_jacobian(&Geometry::nominal(&model), &poses)?;
    let ids: Vec<String> = rows.into_iter().map(|r| r.id).collect();
    a.out
        .write(&io::jacobian::format_jacobian(&model, &ids, &h))
}

/// Arguments of `kinecal diagnose`.
#[derive(clap::Args)]
pub struct DiagnoseArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Measurements (their commands) to diagnose.
    #[arg(long, conflicts_with = "poses", required_unless_present = "poses")]
    measurements: Option<PathBuf>,
    /// Target poses (nominal IK) to diagnose.
    #[arg(long)]
    poses: Option<PathBuf>,
    /// Column scaling of the diagnosis.
    #[arg(long, value_enum, default_value = "paper")]
    scaling: Scaling,
    #[command(flatten)]
    json: JsonArg,
}

/// The built-in robots' measurements.csv (reflector points per visit),
/// warnings shown; a D-H/URDF arm's files (6-D poses or points, read by
/// identify and predict) are refused with what to run instead.
fn reflector_measurements(
    model: &kinecal::Model,
    path: &std::path::Path,
    command: &str,
) -> Result<kinecal::io::Measurements> {
    if model.setup.serial {
        bail!(
            "{command} --measurements reads the built-in robots' reflector files; for the serial arm '{}' (a D-H table or URDF) `kinecal predict --params P --measurements {}` gives each pose's error, and `identify` the calibration",
            model.name,
            path.display()
        );
    }
    let data = io::read_measurements(model, path)?;
    warn_all(&data.warnings);
    Ok(data)
}

/// `kinecal diagnose`. Data that identifies fewer parameters than the
/// robot's reference excitation is a failure (exit 1), after the tables.
pub fn diagnose(a: &DiagnoseArgs) -> Result<()> {
    let model = a.robot.load()?;
    let commands: Vec<Vec<f64>> = match (&a.measurements, &a.poses) {
        (Some(m), _) => {
            let data = reflector_measurements(&model, m, "diagnose")?;
            kinecal::measurement::measured_poses(
                &model,
                &data.rows,
                kinecal::measurement::FullPose::Registration,
            )?
            .into_iter()
            .map(|p| p.commands)
            .collect()
        }
        (None, Some(p)) => {
            let targets = io::read_poses(p, &model.reference_pose())?;
            kinecal::ik::NominalIk::for_model(&model)
                .solve_all(&model, &targets)?
                .into_iter()
                .map(|r| r.commands)
                .collect()
        }
        (None, None) => bail!("give one of --measurements or --poses"),
    };
    let refs: Vec<&[f64]> = commands.iter().map(|c| c.as_slice()).collect();
    let (id, d) = diagnose_commands(&model, &refs, a.scaling)?;
    // noise-aware identifiability beside the CIVDP: the paper's tracker (0.010 mm, 3 visits)
    let rows: Vec<kinecal::kinematics::CommandRow> = commands
        .iter()
        .enumerate()
        .map(|(k, c)| kinecal::kinematics::CommandRow {
            id: format!("#{}", k + 1),
            commands: c.clone(),
        })
        .collect();
    let pose_commands = pose_commands(&Geometry::nominal(&model), &rows)?;
    let flat = if model.points.len() >= 3 {
        plan_flat_directions(&model, &pose_commands, 0.010, 3)?
    } else {
        Vec::new()
    };
    emit(
        a.json.json,
        || {
            let mut v = report::json::diagnosis_json(&model, &d);
            v["practically_unidentifiable"] = report::json::flat_json(&model, &flat);
            v
        },
        || {
            format!(
                "{}\nnoise-aware identifiability (tracker 0.010 mm, 3 repeats, priors of the robot description):\n{}",
                report::diagnosis_text(&model, &d),
                flat_text(&model, &flat)
            )
        },
    )?;
    let reference = kinecal::identification::Reference::new(&model)?;
    let want = reference.identifiability().rank;
    if id.rank < want {
        bail!(
            "these {} poses identify {} independent source errors, the robot's reference excitation {}: they cannot identify the robot (the diagnosis above covers only what they do identify)",
            commands.len(),
            id.rank,
            want
        );
    }
    Ok(())
}

/// Arguments of `kinecal evaluate`.
#[derive(clap::Args)]
pub struct EvaluateArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Tracker measurements (or use --truth with --commands for a perfect tracker).
    #[arg(long, conflicts_with_all = ["truth", "commands"])]
    measurements: Option<PathBuf>,
    /// A virtual robot's source errors (with --commands: a perfect tracker).
    #[arg(long, requires = "commands")]
    truth: Option<PathBuf>,
    /// Commands sent to the virtual robot.
    #[arg(long, requires = "truth")]
    commands: Option<PathBuf>,
    /// Target poses (poses.csv).
    #[arg(long)]
    poses: PathBuf,
    /// How a full pose is made from the reflectors.
    #[arg(long, value_enum, default_value = "registration")]
    full_pose: FullPose,
    #[command(flatten)]
    json: JsonArg,
}

/// `kinecal evaluate`.
pub fn evaluate(a: &EvaluateArgs) -> Result<()> {
    let model = a.robot.load()?;
    let targets = io::read_poses(&a.poses, &model.reference_pose())?;
    let eval = match (&a.measurements, &a.truth, &a.commands) {
        (Some(m), None, None) => {
            let data = reflector_measurements(&model, m, "evaluate")?;
            evaluate_measurements(&model, &data.rows, &targets, a.full_pose)?
        }
        (None, Some(t), Some(c)) => {
            let t = io::read_parameters(&model, t)?;
            let geom = Geometry::new(&model, &t.values)?;
            let rows: Vec<(String, Vec<f64>)> = io::read_commands(&model, c)?
                .into_iter()
                .map(|r| (r.id, r.commands))
                .collect();
            accuracy(&geom, &targets, &rows)?
        }
        _ => bail!("give either --measurements, or --truth with --commands"),
    };
    emit(
        a.json.json,
        || serde_json::to_value(&eval).unwrap_or(serde_json::Value::Null),
        || report::text::evaluation_text(&eval),
    )
}

/// Arguments of `kinecal predict-uncertainty`.
#[derive(clap::Args)]
pub struct UncertaintyArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// The identified parameters (identify --out).
    #[arg(long)]
    params: PathBuf,
    /// Their posterior covariance (identify --covariance).
    #[arg(long)]
    covariance: PathBuf,
    /// Target poses (poses.csv).
    #[arg(long)]
    poses: PathBuf,
    #[command(flatten)]
    json: JsonArg,
}

/// `kinecal predict-uncertainty`: the predicted 1σ uncertainty of the
/// compensated pose at each target.
pub fn predict_uncertainty(a: &UncertaintyArgs) -> Result<()> {
    use kinecal::identification::map::PoseUncertainty;
    let model = a.robot.load()?;
    let p = io::read_parameters(&model, &a.params)?;
    let text = std::fs::read_to_string(&a.covariance).map_err(|e| kinecal::Error::Io {
        path: a.covariance.display().to_string(),
        cause: e,
    })?;
    let cov = io::covariance::parse_covariance(&model, &text, &a.covariance.display().to_string())?;
    let targets = io::read_poses(&a.poses, &model.reference_pose())?;
    let out = kinecal::study::predict::predicted_uncertainty_at(&model, &p.values, &cov, &targets)?;
    let max = |f: fn(&PoseUncertainty) -> f64| out.iter().map(|(_, u)| f(u)).fold(0.0, f64::max);
    emit(
        a.json.json,
        || {
            let poses: Vec<serde_json::Value> = out
                .iter()
                .map(|(id, u)| serde_json::json!({"pose": id, "pos_rms_mm": u.pos_rms_mm, "ori_rms_deg": u.ori_rms_deg, "pos_worst_axis_mm": u.pos_worst_axis_mm}))
                .collect();
            serde_json::json!({"poses": poses, "pos_rms_max_mm": max(|u| u.pos_rms_mm), "ori_rms_max_deg": max(|u| u.ori_rms_deg)})
        },
        || {
            let mut s = String::from("predicted 1σ uncertainty of the compensated pose (posterior of the source errors through B)\n");
            s += &format!(
                "{:>24} {:>12} {:>12} {:>16}\n",
                "pose", "pos rms mm", "ori rms deg", "worst axis mm"
            );
            for (id, u) in &out {
                s += &format!(
                    "{id:>24} {:>12.5} {:>12.5} {:>16.5}\n",
                    u.pos_rms_mm, u.ori_rms_deg, u.pos_worst_axis_mm
                );
            }
            s += &format!(
                "{:>24} {:>12.5} {:>12.5} {:>16.5}\n",
                "max",
                max(|u| u.pos_rms_mm),
                max(|u| u.ori_rms_deg),
                max(|u| u.pos_worst_axis_mm)
            );
            s
        },
    )
}

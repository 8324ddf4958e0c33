//! Commands that look at a robot or a data set: `model`, `jacobian`,
//! `diagnose`, `evaluate`.

use std::path::PathBuf;

use anyhow::{bail, Result};

use kinecal::error_model::{identification_jacobian, pose_commands};
use kinecal::identification::diagnosis::diagnose_commands;
use kinecal::identification::identifiability::analyse_robot;
use kinecal::io;
use kinecal::report;
use kinecal::study::evaluation::evaluate_measurements;
use kinecal::study::experiment::accuracy;
use kinecal::Geometry;

use super::args::{emit, warn_all, FullPoseArg, JsonArg, OutArgs, RobotArg, ScalingArg};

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
    emit(
        a.json.json,
        || report::json::model_json(&model, &analysis),
        || report::text::model_text(&model, &analysis),
    )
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
    scaling: ScalingArg,
    #[command(flatten)]
    json: JsonArg,
}

/// `kinecal diagnose`. Data that identifies fewer parameters than the
/// robot's reference excitation is a failure (exit 1), after the tables.
pub fn diagnose(a: &DiagnoseArgs) -> Result<()> {
    let model = a.robot.load()?;
    let commands: Vec<Vec<f64>> = match (&a.measurements, &a.poses) {
        (Some(m), _) => {
            let data = io::read_measurements(&model, m)?;
            warn_all(&data.warnings);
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
    let (id, d) = diagnose_commands(&model, &refs, a.scaling.into())?;
    emit(
        a.json.json,
        || report::json::diagnosis_json(&model, &d),
        || report::diagnosis_text(&model, &d),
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
    full_pose: FullPoseArg,
    #[command(flatten)]
    json: JsonArg,
}

/// `kinecal evaluate`.
pub fn evaluate(a: &EvaluateArgs) -> Result<()> {
    let model = a.robot.load()?;
    let targets = io::read_poses(&a.poses, &model.reference_pose())?;
    let eval = match (&a.measurements, &a.truth, &a.commands) {
        (Some(m), None, None) => {
            let data = io::read_measurements(&model, m)?;
            warn_all(&data.warnings);
            evaluate_measurements(&model, &data.rows, &targets, a.full_pose.into())?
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

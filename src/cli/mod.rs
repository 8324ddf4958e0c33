//! The `kinecal` command line: argument definitions, one module per group
//! of commands. Each command parses its flags, makes one library call, and
//! prints or writes what it got. No calibration logic lives here.
//!
//! Exit codes: 0 success; 1 refused input or a failed calibration (the
//! message names the file, line, pose or parameter); 2 a usage error
//! (unknown flag or value, from clap).

mod args;
mod calibrate;
mod experiment;
mod files;
mod inspect;
mod serial;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "kinecal",
    version,
    about = "Kinematic calibration of serial and hybrid robots with a laser tracker",
    after_help = "Exit codes: 0 ok, 1 refused input or failed calibration, 2 usage error."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The robot, its source errors, the irreducible set and the error-model check.
    Model(inspect::ModelArgs),
    /// Writes the identification Jacobian H at the given commands (about the nominal robot).
    Jacobian(inspect::JacobianArgs),
    /// Writes a plan of target poses (grids on layers, reference orientation or tilted).
    Plan(files::PlanArgs),
    /// Nominal inverse kinematics: commands for target poses.
    Ik(files::IkArgs),
    /// Draws the virtual robot's source errors.
    Truth(files::TruthArgs),
    /// Sends commands to the virtual robot and writes what the virtual tracker sees.
    Simulate(files::SimulateArgs),
    /// Identifies the irreducible source errors from measurements.
    Identify(calibrate::IdentifyArgs),
    /// The multicollinearity diagnosis: condition indices and variance-decomposition proportions.
    Diagnose(inspect::DiagnoseArgs),
    /// Compensated commands: what makes the identified model reach each target.
    Compensate(calibrate::CompensateArgs),
    /// The paper's experiment on the virtual robot: measure-identify-compensate loops,
    /// verification on two held-out layers, tables and an HTML report.
    Experiment(experiment::ExperimentArgs),
    /// Compares the estimators on the virtual robot: one data set per truth seed
    /// (the paper's 108-pose grid), held-out prediction error on the verification poses (its 72).
    CompareMethods(experiment::CompareArgs),
    /// Accuracy and repeatability of measured poses against targets (Table 6, ISO 9283).
    Evaluate(inspect::EvaluateArgs),
    /// Predicts measured poses from their joint values with identified parameters and compares.
    Predict(serial::PredictArgs),
    /// Refits only the 6 base parameters of a params file for a new tracker station.
    Register(serial::RegisterArgs),
    /// Reads a tracker export with a profile into measurements.csv (and poses.csv).
    Import(serial::ImportArgs),
    /// Predicted pose uncertainty of an identified model (map) at target poses: the
    /// posterior covariance of the source errors through B at the compensated commands.
    PredictUncertainty(inspect::UncertaintyArgs),
}

/// Parses the command line, runs the command, and maps the outcome to an
/// exit code. A closed standard output (`kinecal … | head`) ends quietly.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let raw: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if let Some(why) = args::output_over_input(&raw) {
        eprintln!("error: {why}");
        return ExitCode::from(2);
    }
    let result = match cli.command {
        Command::Model(a) => inspect::model(&a),
        Command::Jacobian(a) => inspect::jacobian(&a),
        Command::Plan(a) => files::plan(&a),
        Command::Ik(a) => files::ik(&a),
        Command::Truth(a) => files::truth(&a),
        Command::Simulate(a) => files::simulate(&a),
        Command::Identify(a) => calibrate::identify(&a),
        Command::Diagnose(a) => inspect::diagnose(&a),
        Command::Compensate(a) => calibrate::compensate(&a),
        Command::Experiment(a) => experiment::experiment(&a),
        Command::CompareMethods(a) => experiment::compare(&a),
        Command::Evaluate(a) => inspect::evaluate(&a),
        Command::Predict(a) => serial::predict(&a),
        Command::Register(a) => serial::register(&a),
        Command::Import(a) => serial::import(&a),
        Command::PredictUncertainty(a) => inspect::predict_uncertainty(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if args::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", args::message(&e));
            ExitCode::from(1)
        }
    }
}

//! A whole calibration through the library, in memory, without a file:
//! load a robot, plan poses, measure them on a virtual robot, identify the
//! source errors, and compensate one target pose.
//!
//!     cargo run --release --example calibrate_in_memory

use kinecal::compensation::{CompensationMethod, Compensator};
use kinecal::identification::{identify, Method, Options};
use kinecal::kinematics::pose_error;
use kinecal::study::experiment::{plan_commands, simulate_measured};
use kinecal::study::simulation::{draw_truth, TrackerSettings, TruthSigmas};
use kinecal::{forward_kinematics, load_robot, Geometry};

fn main() -> Result<(), kinecal::Error> {
    // the paper's robot, and a virtual copy of it with drawn source errors
    let model = load_robot("paper")?;
    let truth = Geometry::new(&model, &draw_truth(&model, &TruthSigmas::default(), 7))?;

    // 108 poses on three layers, their nominal commands, and what a tracker
    // (three reflectors, 0.010 mm noise, three visits) sees of them
    let plan = kinecal::plan::identification_plan(&model);
    let commands = plan_commands(&model, &plan)?;
    let measured = simulate_measured(&truth, &commands, &TrackerSettings::default(), 1)?;

    // identify every identifiable source error from the measured poses
    let options = Options {
        method: Method::Lm,
        ..Options::default()
    };
    let est = identify(
        &model,
        &measured,
        &vec![0.0; model.n_parameters()],
        &options,
    )?;
    println!(
        "identified {} source errors from {} poses; residual RMS {:.4} mm / {:.5} deg",
        est.estimated.len(),
        measured.len(),
        est.residual_rms.0,
        est.residual_rms.1.to_degrees()
    );

    // compensate one target the identification never saw
    let target = model.reference_pose() * kinecal::se3::Pose::translation(120.0, -80.0, 30.0);
    let nominal = kinecal::ik::NominalIk::for_model(&model).solve(&model, &target, "target")?;
    let compensated = Compensator::new(&model, &est.values, CompensationMethod::Iterated)?
        .compensate(&target, "target")?;
    for (what, c) in [("nominal", &nominal), ("compensated", &compensated)] {
        let reached = forward_kinematics(&truth, c, None)?.measurement;
        let e = pose_error(&reached, &target);
        println!(
            "{what:>12} commands: the robot misses the target by {:.4} mm / {:.5} deg",
            e.fixed_rows::<3>(0).norm(),
            e.fixed_rows::<3>(3).norm().to_degrees()
        );
    }
    Ok(())
}

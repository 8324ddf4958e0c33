//! The virtual robot and tracker are seeded and deterministic, and what the
//! tracker sees agrees with the kinematics it simulates.

use kinecal::io::{format_measurements, parse_measurements};
use kinecal::kinematics::{forward_kinematics, pose_error, Geometry};
use kinecal::measurement::measured_poses;
use kinecal::plan::{excitation_poses, identification_plan};
use kinecal::robot::builtin::load_robot;
use kinecal::study::simulation::{draw_truth, simulate_measurements, TrackerSettings, TruthSigmas};

fn run(seed: u64, settings: &TrackerSettings) -> String {
    let m = load_robot("paper").unwrap();
    let truth = draw_truth(&m, &TruthSigmas::default(), 3);
    let g = Geometry::new(&m, &truth).unwrap();
    let ids = identification_plan(&m);
    let cmds: Vec<(String, Vec<f64>)> = ids
        .iter()
        .zip(excitation_poses(&m).unwrap())
        .map(|(p, c)| (p.id.clone(), c.commands))
        .collect();
    format_measurements(
        &m,
        &simulate_measurements(&g, &cmds[..12], settings, seed).unwrap(),
    )
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let s = TrackerSettings::default();
    assert_eq!(run(4, &s), run(4, &s));
    assert_ne!(run(4, &s), run(5, &s));
}

#[test]
fn noise_free_tracker_sees_the_truth_pose() {
    let m = load_robot("paper").unwrap();
    let s = TrackerSettings {
        tracker_sigma: 0.0,
        prismatic_noise: 0.0,
        revolute_noise: 0.0,
        ..TrackerSettings::default()
    };
    let text = run(1, &s);
    let rows = parse_measurements(&m, &text, "m.csv").unwrap().rows;
    let truth = draw_truth(&m, &TruthSigmas::default(), 3);
    let g = Geometry::new(&m, &truth).unwrap();
    for p in measured_poses(&m, &rows, kinecal::measurement::FullPose::Registration).unwrap() {
        let s = forward_kinematics(&g, &p.commands, None).unwrap();
        // file precision: 1e-6 mm on points, 1e-7 mm / 1e-10 deg on commands
        assert!(
            pose_error(&p.attained, &s.measurement).norm() < 1e-5,
            "{}",
            p.id
        );
    }
}

#[test]
fn lost_reflectors_are_written_empty_and_dropped_on_reading() {
    let m = load_robot("paper").unwrap();
    let s = TrackerSettings {
        lost_rate: 0.2,
        ..TrackerSettings::default()
    };
    let text = run(2, &s);
    assert!(text.contains(",,,"));
    let data = parse_measurements(&m, &text, "m.csv").unwrap();
    assert!(!data.warnings.is_empty());
    assert!(data.rows.len() < 36);
}

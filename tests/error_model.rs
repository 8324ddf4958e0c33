//! The analytic error model B against central finite differences of the
//! nonlinear actual-robot kinematics, at all 108 identification poses, about
//! the nominal robot and about an erroneous one (Eqs. (1)–(17)).

use kinecal::error_model::finite_difference_check;
use kinecal::kinematics::Geometry;
use kinecal::plan::excitation_poses;
use kinecal::robot::builtin::load_robot;
use kinecal::study::simulation::{draw_truth, TruthSigmas};

fn check(robot: &str, truth_scale: f64, seed: u64) -> f64 {
    let m = load_robot(robot).unwrap();
    let truth = draw_truth(
        &m,
        &TruthSigmas::default().scaled(truth_scale).unwrap(),
        seed,
    );
    let poses = excitation_poses(&m).unwrap();
    assert_eq!(poses.len(), 108);
    let (dev, at) = finite_difference_check(&Geometry::new(&m, &truth).unwrap(), &poses).unwrap();
    eprintln!("{robot} x{truth_scale}: max relative deviation {dev:.3e} at {at}");
    dev
}

#[test]
fn eq_17_b_matches_finite_differences_about_the_nominal_robot_at_108_poses() {
    assert!(check("paper", 0.0, 1) < 1e-6);
}

#[test]
fn eq_17_b_matches_finite_differences_about_an_erroneous_robot_at_108_poses() {
    assert!(check("paper", 1.0, 11) < 1e-6);
}

#[test]
fn eq_17_b_matches_finite_differences_for_the_6r_arm() {
    assert!(check("6r", 1.0, 2) < 1e-6);
}

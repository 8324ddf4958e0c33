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

/// `H` written in place, pose by pose in parallel
/// (`stacked_error_jacobian`), is the stack of each pose's `B` multiplied
/// by its 6 x 6 matrix, to the bit: for the paper robot and the 6R arm,
/// about an erroneous robot, with and without the matrices (and with fewer
/// matrices than poses: the poses past them stay unmultiplied).
#[test]
fn h_written_in_place_is_the_stack_of_the_poses_b_to_the_bit() {
    use kinecal::error_model::{pose_error_jacobian, stack_blocks, stacked_error_jacobian};
    use kinecal::kinematics::forward_kinematics_many;
    use kinecal::linalg::kernels::six_by_six_times;
    use kinecal::nalgebra::Matrix6;
    for (robot, seed) in [("paper", 11), ("6r", 2)] {
        let m = load_robot(robot).unwrap();
        let truth = draw_truth(&m, &TruthSigmas::default(), seed);
        let geom = Geometry::new(&m, &truth).unwrap();
        let poses = excitation_poses(&m).unwrap();
        let commands: Vec<&[f64]> = poses.iter().map(|p| p.commands.as_slice()).collect();
        let states = forward_kinematics_many(&geom, &commands).unwrap();
        // full matrices of mixed signs and scales, a different one per pose
        let mats: Vec<Matrix6<f64>> = (0..states.len())
            .map(|k| Matrix6::from_fn(|i, j| ((36 * k + 6 * j + i) as f64 * 0.37).sin() * 3.0))
            .collect();
        for rows in [&mats[..], &[], &mats[..40]] {
            let blocks: Vec<_> = states
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let mut b = pose_error_jacobian(&geom, s, &s.measurement).unwrap();
                    if let Some(w) = rows.get(k) {
                        six_by_six_times(w.as_slice().try_into().unwrap(), b.as_mut_slice(), 6);
                    }
                    b
                })
                .collect();
            let want = stack_blocks(blocks.iter(), blocks.len(), m.n_parameters());
            let got = stacked_error_jacobian(&geom, &states, rows).unwrap();
            assert_eq!(got.shape(), want.shape(), "{robot}");
            let bits = |h: &kinecal::nalgebra::DMatrix<f64>| {
                h.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
            };
            assert!(
                bits(&got) == bits(&want),
                "{robot}, {} matrices: H in place differs from the stacked blocks",
                rows.len()
            );
            assert!(got.iter().any(|x| *x != 0.0), "{robot}: an empty H");
        }
    }
}

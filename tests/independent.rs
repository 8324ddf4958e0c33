//! Checks against computations that are not kinecal's own: a textbook D-H
//! forward kinematics with UR5's published values, robots with five and
//! seven actuated joints against the 4R + 2P + 6 count, and the reported
//! standard errors against the Monte Carlo scatter of the estimates.

mod util;

use nalgebra::Matrix4;

use kinecal::identification::identifiability::analyse_poses;
use kinecal::plan::excitation_poses;
use kinecal::robot::builtin::builtin_description;
use kinecal::robot::{Description, JointKind};
use kinecal::{forward_kinematics, load_robot, Geometry};

/// Standard D-H link transform `Rz(θ) Tz(d) Tx(a) Rx(α)`, as a 4x4 matrix.
fn dh(theta: f64, d: f64, a: f64, alpha: f64) -> Matrix4<f64> {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct, //
        st,
        ct * ca,
        -ct * sa,
        a * st, //
        0.0,
        sa,
        ca,
        d, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// UR5, Universal Robots' published D-H parameters (mm, rad):
/// d1 = 89.159, a2 = -425, a3 = -392.25, d4 = 109.15, d5 = 94.65, d6 = 82.3.
fn ur5_flange(q: &[f64]) -> Matrix4<f64> {
    use std::f64::consts::FRAC_PI_2;
    let table = [
        (89.159, 0.0, FRAC_PI_2),
        (0.0, -425.0, 0.0),
        (0.0, -392.25, 0.0),
        (109.15, 0.0, FRAC_PI_2),
        (94.65, 0.0, -FRAC_PI_2),
        (82.3, 0.0, 0.0),
    ];
    table
        .iter()
        .zip(q)
        .fold(Matrix4::identity(), |t, (&(d, a, alpha), &th)| {
            t * dh(th, d, a, alpha)
        })
}

#[test]
fn the_6r_arm_is_the_ur5_of_its_published_dh_table() {
    // kinecal's 6r describes the UR5 by joint frames at a home pose; its tool
    // frame must move exactly as the D-H chain's flange, up to fixed base and
    // tool transforms (fitted at home, checked everywhere else)
    let m = load_robot("6r").unwrap();
    let g = Geometry::nominal(&m);
    let tool = |q: &[f64]| {
        forward_kinematics(&g, q, None)
            .unwrap()
            .tool(&m)
            .to_homogeneous()
    };
    let home = m.home_commands();
    let x = ur5_flange(&home).try_inverse().unwrap() * tool(&home);
    let mut gen = util::Gen(5);
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let q: Vec<f64> = home
            .iter()
            .map(|h| h + 2.0 * (gen.uniform() - 0.5))
            .collect();
        let diff = ur5_flange(&q) * x - tool(&q);
        worst = worst.max(diff.amax());
    }
    assert!(worst < 1e-9, "largest deviation {worst:.3e} mm");
}

/// The 6r arm with its last joint removed (5 actuated) or a seventh
/// revolute added at the flange about its x axis (7 actuated).
fn arm(joints: usize) -> Description {
    let mut d = builtin_description("6r").unwrap();
    let limb = &mut d.limbs[0];
    match joints {
        5 => {
            limb.joints.pop();
        }
        7 => {
            let mut j7 = limb.joints[5].clone();
            j7.name = "q7".into();
            j7.home = 0.0;
            j7.frame = limb.end.clone();
            j7.frame.z = limb.end.x;
            j7.frame.x = limb.end.z.map(|v| -v);
            limb.joints.push(j7);
        }
        _ => {}
    }
    d.name = format!("{joints}r");
    d
}

#[test]
fn arms_of_five_and_seven_joints_have_4r_2p_6_identifiable_parameters() {
    for n in [5, 6, 7] {
        let m = arm(n).build().unwrap();
        assert_eq!(m.n_commands(), n);
        let revolute = m
            .actuated_joints()
            .filter(|j| j.kind == JointKind::Revolute)
            .count();
        let (_, id) = analyse_poses(&m, &excitation_poses(&m).unwrap()).unwrap();
        assert_eq!(id.rank, 4 * revolute + 6, "{n} joints");
    }
}

#[test]
fn arms_of_five_and_seven_joints_invert_and_compensate_without_panic() {
    use kinecal::compensation::{CompensationMethod, Compensator};
    for n in [5, 7] {
        let m = arm(n).build().unwrap();
        let g = Geometry::nominal(&m);
        // a pose the arm reaches (five joints reach a 5-D subset only)
        let mut q = m.home_commands();
        q[0] += 0.2;
        q[1] -= 0.1;
        let target = forward_kinematics(&g, &q, None).unwrap().measurement;
        let (c, _) = kinecal::ik::inverse_kinematics(&g, &target, None, "t").unwrap();
        let reached = forward_kinematics(&g, &c, None).unwrap().measurement;
        let e = kinecal::kinematics::pose_error(&reached, &target);
        assert!(e.norm() < 1e-8, "{n} joints: {e}");
        // linear compensation (Eq. (38)) is least squares for a non-square J
        let errors = vec![1e-4; m.n_parameters()];
        for method in [CompensationMethod::Linear, CompensationMethod::Iterated] {
            let comp = Compensator::new(&m, &errors, method).unwrap();
            let r = comp.compensate(&target, "t");
            assert!(
                r.is_ok() || matches!(r, Err(kinecal::Error::Unreachable { .. })),
                "{r:?}"
            );
        }
    }
}

#[test]
fn standard_errors_match_the_scatter_of_estimates_over_noise() {
    // the covariance the estimator reports against the spread of its own
    // estimates over 40 noise realisations of the same robot and poses
    use kinecal::identification::{identify_with, Method, Options, Reference};
    use kinecal::study::experiment::simulate_measured;
    use kinecal::study::simulation::TrackerSettings;
    let m = load_robot("paper").unwrap();
    let truth = Geometry::nominal(&m);
    let cmds: Vec<(String, Vec<f64>)> = excitation_poses(&m)
        .unwrap()
        .into_iter()
        .enumerate()
        .map(|(k, p)| (format!("p{k}"), p.commands))
        .collect();
    let reference = Reference::new(&m).unwrap();
    let opts = Options {
        method: Method::Wls,
        ..Options::default()
    };
    let zero = vec![0.0; m.n_parameters()];
    let runs: Vec<_> = (0..40)
        .map(|seed| {
            let measured =
                simulate_measured(&truth, &cmds, &TrackerSettings::default(), 100 + seed).unwrap();
            identify_with(&m, &reference, &measured, &zero, &opts).unwrap()
        })
        .collect();
    let mut ratios = Vec::new();
    for &i in &runs[0].estimated {
        let v: Vec<f64> = runs.iter().map(|r| r.values[i]).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
        let se = runs
            .iter()
            .map(|r| r.standard_errors[i].unwrap())
            .sum::<f64>()
            / runs.len() as f64;
        ratios.push(sd / se);
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    eprintln!(
        "sd/se over {} parameters: min {:.3} median {median:.3} max {:.3}",
        ratios.len(),
        ratios[0],
        ratios[ratios.len() - 1]
    );
    // 40 draws give a standard deviation to about ±11 %; joint noise, which
    // the tracker-only weights leave out, can only widen the scatter
    assert!(
        (0.8..1.5).contains(&median),
        "median sd/se {median:.3}, all {ratios:?}"
    );
    assert!(
        ratios[0] > 0.5 && ratios[ratios.len() - 1] < 3.0,
        "{ratios:?}"
    );
}

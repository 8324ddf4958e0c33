//! Kinematics of the built-in robots: the reference pose of the design note,
//! inverse against forward kinematics, closure of the actual robot.

use kinecal::ik::inverse_kinematics;
use kinecal::kinematics::{forward_kinematics, pose_error, Geometry};
use kinecal::plan::grid_plan;
use kinecal::robot::builtin::load_robot;
use kinecal::se3::rotation_matrix;
use kinecal::study::simulation::{draw_truth, TruthSigmas};
use nalgebra::{Matrix3, Vector3};

#[test]
fn paper_robot_has_174_source_errors_in_canonical_order() {
    let m = load_robot("paper").unwrap();
    assert_eq!(m.n_parameters(), 174);
    let names: Vec<&str> = m.parameters.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        &names[..6],
        [
            "L1.off_l1",
            "L2.off_l2",
            "L3.off_l3",
            "L4.off_th4",
            "L4.off_th5",
            "L4.off_th6"
        ]
    );
    assert_eq!(names[6], "L1.T01.dx");
    assert_eq!(names[173], "L4.T67.dg");
    assert_eq!(m.parameters[6].paper, "^0δx_{1,1}");
}

#[test]
fn reference_pose_is_the_design_notes() {
    // docs/paper-robot.md: M at the origin of {R_w}; x_t = -x_w, y_t = y_w, z_t = -z_w;
    // leg lengths sqrt(215² + 800²); all passive angles zero.
    let m = load_robot("paper").unwrap();
    let g = Geometry::nominal(&m);
    let s = forward_kinematics(&g, &m.home_commands(), None).unwrap();
    assert!(
        s.measurement.translation.vector.norm() < 1e-9,
        "{}",
        s.measurement.translation.vector
    );
    let r = rotation_matrix(&s.measurement);
    let expect = Matrix3::from_columns(&[-Vector3::x(), Vector3::y(), -Vector3::z()]);
    assert!((r - expect).amax() < 1e-12);
    let l = (215.0f64.powi(2) + 800.0f64.powi(2)).sqrt();
    for c in &m.home_commands()[..3] {
        assert!((c - l).abs() < 1e-12);
    }
    // wrist axes at the reference: z_{5,4} along y_w, z_{6,4} along x_w
    let r_w0 = rotation_matrix(&m.base_in_world);
    let axis = |j: usize| r_w0 * s.twists[m.main][j].fixed_rows::<3>(3).into_owned();
    assert!((axis(4) - Vector3::y()).norm() < 1e-12);
    assert!((axis(5) - Vector3::x()).norm() < 1e-12);
}

#[test]
fn inverse_then_forward_round_trip_at_all_180_plan_poses() {
    let m = load_robot("paper").unwrap();
    let g = Geometry::nominal(&m);
    let poses = grid_plan(&m, &[60.0, 30.0, 0.0, -30.0, -60.0], 6, 500.0);
    assert_eq!(poses.len(), 180);
    for p in &poses {
        let (cmd, _) = inverse_kinematics(&g, &p.pose, None, &p.id).unwrap();
        let s = forward_kinematics(&g, &cmd, None).unwrap();
        let e = pose_error(&s.measurement, &p.pose);
        assert!(e.fixed_rows::<3>(0).norm() < 1e-9, "{}: {e}", p.id);
        assert!(e.fixed_rows::<3>(3).norm() < 1e-12, "{}: {e}", p.id);
    }
}

#[test]
fn actual_robot_closes_and_reaches_its_own_inverse() {
    let m = load_robot("paper").unwrap();
    let truth = draw_truth(&m, &TruthSigmas::default(), 3);
    let g = Geometry::new(&m, &truth).unwrap();
    let target = m.reference_pose();
    let nominal = Geometry::nominal(&m);
    let s0 = forward_kinematics(&nominal, &m.home_commands(), None).unwrap();
    let s1 = forward_kinematics(&g, &m.home_commands(), None).unwrap();
    let e = pose_error(&s1.measurement, &s0.measurement);
    // errors of the design note's size move M by millimetres
    assert!(
        e.fixed_rows::<3>(0).norm() > 0.1 && e.fixed_rows::<3>(0).norm() < 50.0,
        "{e}"
    );
    // every closing limb ends on the platform
    let p = s1.platform(&m).unwrap();
    for (l, limb) in m
        .limbs
        .iter()
        .enumerate()
        .filter(|(_, l)| l.closes_on_platform)
    {
        let target = p * limb.attach;
        let d = (s1.ends[l].translation.vector - target.translation.vector).norm();
        assert!(d < 1e-9, "limb {l}: {d}");
        // and in orientation (the closure's residual is not the log itself)
        let a = s1.ends[l].rotation.angle_to(&target.rotation);
        assert!(a < 1e-12, "limb {l}: {a} rad");
    }
    let (cmd, _) = inverse_kinematics(&g, &target, None, "ref").unwrap();
    let s = forward_kinematics(&g, &cmd, None).unwrap();
    assert!(pose_error(&s.measurement, &target).norm() < 1e-9);
}

#[test]
fn unreachable_pose_is_an_error_naming_it() {
    let m = load_robot("paper").unwrap();
    let g = Geometry::nominal(&m);
    let far = m.reference_pose() * nalgebra::Translation3::new(0.0, 0.0, 5000.0);
    let err = inverse_kinematics(&g, &far, None, "far-away")
        .unwrap_err()
        .to_string();
    assert!(err.contains("far-away"), "{err}");
}

#[test]
fn six_r_round_trip() {
    let m = load_robot("6r").unwrap();
    assert_eq!(m.n_parameters(), 48);
    let g = Geometry::nominal(&m);
    for p in grid_plan(&m, &[100.0, 0.0, -100.0], 4, 300.0) {
        let (cmd, _) = inverse_kinematics(&g, &p.pose, None, &p.id).unwrap();
        let s = forward_kinematics(&g, &cmd, None).unwrap();
        assert!(
            pose_error(&s.measurement, &p.pose).norm() < 1e-9,
            "{}",
            p.id
        );
    }
}

#[test]
fn closed_form_ik_agrees_with_newton_at_180_poses_and_is_only_for_its_structure() {
    use kinecal::ik::closed_form::TriceptWristIk;
    let m = load_robot("paper").unwrap();
    let cf = TriceptWristIk::from_model(&m).expect("the paper robot has the structure");
    let g = Geometry::nominal(&m);
    for p in grid_plan(&m, &[60.0, 30.0, 0.0, -30.0, -60.0], 6, 500.0) {
        let a = cf.solve(&p.pose, &p.id).unwrap();
        let s = forward_kinematics(&g, &a, None).unwrap();
        let e = pose_error(&s.measurement, &p.pose);
        assert!(
            e.fixed_rows::<3>(0).norm() < 1e-9 && e.fixed_rows::<3>(3).norm() < 1e-12,
            "{}: {e}",
            p.id
        );
        let (b, _) = inverse_kinematics(&g, &p.pose, None, &p.id).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-9, "{}: {a:?} vs {b:?}", p.id);
        }
    }
    // a tilted orientation too
    let t = m.reference_pose()
        * kinecal::se3::exp_se3(&kinecal::se3::Twist::new(
            30.0, -20.0, 10.0, 0.1, -0.05, 0.2,
        ));
    let a = cf.solve(&t, "tilted").unwrap();
    let s = forward_kinematics(&g, &a, None).unwrap();
    assert!(pose_error(&s.measurement, &t).norm() < 1e-9);
    assert!(TriceptWristIk::from_model(&load_robot("6r").unwrap()).is_none());
}

#[test]
fn the_nominal_geometry_is_the_geometry_of_zero_errors() {
    for name in ["paper", "6r", "ur10"] {
        let m = load_robot(name).unwrap();
        let fast = Geometry::nominal(&m);
        let zero = Geometry::new(&m, &vec![0.0; m.n_parameters()]).unwrap();
        for (a, b) in fast
            .transforms
            .iter()
            .flatten()
            .zip(zero.transforms.iter().flatten())
        {
            assert!(
                (a.to_homogeneous() - b.to_homogeneous()).amax() == 0.0,
                "{name}"
            );
        }
        for (a, b) in fast
            .left_jacobians
            .iter()
            .flatten()
            .zip(zero.left_jacobians.iter().flatten())
        {
            assert!((a - b).amax() == 0.0, "{name}");
        }
    }
}

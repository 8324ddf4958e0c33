//! Serial arms from D-H tables and URDF, measurement kinds, registration and
//! non-geometric terms, each against an independent computation or the
//! truth of a virtual robot.

mod util;

use std::path::Path;

use kinecal::identification::general::{
    calibrate, data_identifiability, predict_poses, register_base, set_base, set_tool,
    CalibrateOptions, Calibration,
};
use kinecal::kinematics::nongeometric::{gravity_torques, select_terms, Cyclic, Term};
use kinecal::measurement::kinds::{Measured, Observation};
use kinecal::nalgebra::{Matrix4, Point3, Vector3};
use kinecal::se3::{exp_se3, pose_from_parts, rotation_matrix, Pose, Twist};
use kinecal::{load_robot, Model};
use util::Gen as Rng;

fn example(f: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/ur10")
        .join(f)
        .display()
        .to_string()
}

/// Random joint vectors in ±π (deterministic).
fn configs(n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| (0..6).map(|_| (rng.uniform() * 2.0 - 1.0) * 3.0).collect())
        .collect()
}

/// The UR10's standard D-H forward kinematics written out with 4x4 matrices.
fn dh_fk(q: &[f64]) -> Matrix4<f64> {
    dh_fk_upto(q, 6)
}

fn fk(model: &Model, q: &[Vec<f64>]) -> Vec<Pose> {
    predict_poses(model, &Calibration::nominal(model), q).unwrap()
}

#[test]
fn dh_modified_dh_and_urdf_give_the_same_forward_kinematics() {
    let std = load_robot("ur10").unwrap();
    let mdh = load_robot(&example("ur10_modified_dh.toml")).unwrap();
    let urdf = load_robot(&example("ur10.urdf")).unwrap();
    let q = configs(200, 7);
    let a = fk(&std, &q);
    for (name, m) in [("modified", &mdh), ("urdf", &urdf)] {
        assert_eq!(m.n_parameters(), std.n_parameters(), "{name}");
        for (p, r) in fk(m, &q).iter().zip(&a) {
            let d = (p.translation.vector - r.translation.vector).norm();
            let o = (rotation_matrix(p) - rotation_matrix(r)).amax();
            assert!(d < 1e-9 && o < 1e-12, "{name}: {d:e} mm, {o:e}");
        }
    }
    for (p, qk) in a.iter().zip(&q) {
        let t = dh_fk(qk);
        assert!(
            (p.to_homogeneous() - t).amax() < 1e-9,
            "standard D-H vs matrices"
        );
    }
}

fn pose_obs(q: &[Vec<f64>], poses: &[Pose]) -> Vec<Observation> {
    q.iter()
        .zip(poses)
        .enumerate()
        .map(|(k, (c, p))| Observation {
            id: format!("p{k}"),
            commands: c.clone(),
            measured: Measured::Pose(*p),
            std: None,
        })
        .collect()
}

#[test]
fn identifiability_is_4r_2p_6_in_full_pose_and_4r_2p_3_with_one_point() {
    for spec in [
        "ur10".to_string(),
        example("ur10.urdf"),
        example("ur10_modified_dh.toml"),
    ] {
        let mut m = load_robot(&spec).unwrap();
        let q = configs(60, 3);
        let obs = pose_obs(&q, &fk(&m, &q));
        let id = data_identifiability(&m, &obs, &CalibrateOptions::default()).unwrap();
        assert_eq!(id.rank, 30, "{spec} full pose");
        m.setup.kind = kinecal::robot::MeasurementKind::Position;
        // a reflector off the last joint's axis (on it, that joint's offset is lost)
        m.points = vec![Vector3::new(60.0, 40.0, 100.0)];
        let one: Vec<Observation> = obs.iter().map(Observation::position_only).collect();
        let id = data_identifiability(&m, &one, &CalibrateOptions::default()).unwrap();
        assert_eq!(id.rank, 27, "{spec} one point");
    }
}

/// A virtual UR10: every source error drawn, the base 3 m away and turned,
/// the probe 93 mm out and turned -90°, joint compliance on joints 2-4 and
/// a 17-per-turn error of joint 2 (0.22 mrad, as the real UR10 shows).
fn truth(model: &Model, seed: u64) -> Calibration {
    let mut rng = Rng(seed);
    let mut values: Vec<f64> = model
        .parameters
        .iter()
        .map(|p| {
            let s = if p.unit == kinecal::robot::Unit::Mm {
                0.5
            } else {
                1e-3
            };
            (rng.uniform() * 2.0 - 1.0) * s
        })
        .collect();
    let x = exp_se3(&Twist::new(380.0, -3240.0, 200.0, 0.003, -0.002, 0.35));
    let y = pose_from_parts(
        &kinecal::se3::rot_z(-std::f64::consts::FRAC_PI_2),
        &Vector3::new(-0.31, 0.62, 93.09),
    );
    set_base(model, &mut values, &x);
    set_tool(model, &mut values, &y);
    let terms = select_terms(
        model,
        &[2, 3, 4],
        &[Cyclic {
            joint: 2,
            order: 17,
        }],
    )
    .unwrap();
    Calibration {
        values,
        terms,
        extra: vec![1.3e-5, 1.5e-5, -6.0e-5, 1.2e-4, 1.8e-4],
    }
}

/// The UR10 with both frames to estimate and a probe guess 180° and 16 mm off.
fn guess_model(kind: kinecal::robot::MeasurementKind) -> Model {
    let mut m = load_robot("ur10").unwrap();
    m.setup.estimate_base = true;
    m.setup.estimate_tool = true;
    m.setup.kind = kind;
    m.tool_in_measurement = pose_from_parts(
        &kinecal::se3::rot_z(std::f64::consts::FRAC_PI_2),
        &Vector3::new(0.0, 0.0, 109.0),
    )
    .inverse();
    m
}

fn max_prediction_error(
    model: &Model,
    cal: &Calibration,
    truth: &Calibration,
    q: &[Vec<f64>],
) -> f64 {
    let a = predict_poses(model, cal, q).unwrap();
    let b = predict_poses(model, truth, q).unwrap();
    a.iter()
        .zip(&b)
        .map(|(p, r)| {
            // a point 100 mm out in every direction of {R_m}: position and orientation at once
            [
                Vector3::zeros(),
                Vector3::x() * 100.0,
                Vector3::y() * 100.0,
                Vector3::z() * 100.0,
            ]
            .iter()
            .map(|v| ((p * Point3::from(*v)) - (r * Point3::from(*v))).norm())
            .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

#[test]
fn full_pose_identification_recovers_the_virtual_robot_from_far_guesses() {
    let model = guess_model(kinecal::robot::MeasurementKind::Pose);
    let t = truth(&model, 11);
    let q = configs(150, 5);
    let obs = pose_obs(&q, &predict_poses(&model, &t, &q).unwrap());
    let opts = CalibrateOptions {
        terms: t.terms.clone(),
        ..CalibrateOptions::default()
    };
    let cal = calibrate(&model, &obs, &opts).unwrap();
    assert_eq!(cal.estimated.len(), 30);
    assert!(cal.initial_rms.0 > 1.0, "the start is off");
    let held = configs(100, 99);
    let e = max_prediction_error(&model, &cal.calibration, &t, &held);
    assert!(e < 1e-6, "held-out prediction {e:e} mm");
    for (a, b) in cal.calibration.extra.iter().zip(&t.extra) {
        assert!(
            (a - b).abs() < 1e-9 * b.abs().max(1e-5),
            "compliance {a:e} vs {b:e}"
        );
    }
}

#[test]
fn position_only_identification_recovers_the_virtual_robot() {
    let mut model = guess_model(kinecal::robot::MeasurementKind::Position);
    let point = Vector3::new(60.0, 40.0, 0.0);
    model.points = vec![point];
    let t = truth(&model, 12);
    let q = configs(150, 6);
    let obs: Vec<Observation> = q
        .iter()
        .zip(predict_poses(&model, &t, &q).unwrap())
        .enumerate()
        .map(|(k, (c, p))| Observation {
            id: format!("p{k}"),
            commands: c.clone(),
            measured: Measured::Points(vec![(p * Point3::from(point)).coords]),
            std: None,
        })
        .collect();
    let cal = calibrate(
        &model,
        &obs,
        &CalibrateOptions {
            terms: t.terms.clone(),
            ..CalibrateOptions::default()
        },
    )
    .unwrap();
    assert_eq!(cal.estimated.len(), 27);
    // the reflector is predicted exactly; the orientation of {R_m} is not observable
    let held = configs(100, 98);
    let a = predict_poses(&model, &cal.calibration, &held).unwrap();
    let b = predict_poses(&model, &t, &held).unwrap();
    for (p, r) in a.iter().zip(&b) {
        let d = ((p * Point3::from(point)) - (r * Point3::from(point))).norm();
        assert!(d < 1e-6, "{d:e} mm");
    }
}

#[test]
fn the_cyclic_screen_finds_a_hidden_periodic_joint_error() {
    // the virtual UR10 has a 17-per-turn error of joint 2 (0.22 mrad); a
    // calibration without it leaves it in the residual, and the screen of
    // that residual names it, with its amplitude
    let model = guess_model(kinecal::robot::MeasurementKind::Pose);
    let t = truth(&model, 31);
    let q = configs(150, 4);
    let obs = pose_obs(&q, &predict_poses(&model, &t, &q).unwrap());
    let without = CalibrateOptions {
        terms: t.terms[..3].to_vec(),
        ..CalibrateOptions::default()
    };
    let cal = calibrate(&model, &obs, &without).unwrap();
    let sc =
        kinecal::identification::screen::screen_cyclic(&model, &cal, &obs, &without, 30).unwrap();
    assert_eq!(sc.candidates.len(), 6 * 30);
    let best = &sc.candidates[0];
    assert_eq!(
        best.cyclic,
        Cyclic {
            joint: 2,
            order: 17
        },
        "{:?}",
        &sc.candidates[..3]
    );
    let amp = 1.2e-4f64.hypot(1.8e-4);
    assert!(
        (best.amplitude_rad - amp).abs() < 0.05 * amp,
        "{}",
        best.amplitude_rad
    );
    assert!(
        best.pos_rms_after_mm < 0.1 * sc.pos_rms_before_mm,
        "{best:?} of {}",
        sc.pos_rms_before_mm
    );
    // with the term in the model the data are fitted: no candidate is left
    // to gain anything, and the modelled one is not offered again
    let with = CalibrateOptions {
        terms: t.terms.clone(),
        ..CalibrateOptions::default()
    };
    let cal = calibrate(&model, &obs, &with).unwrap();
    let sc = kinecal::identification::screen::screen_cyclic(&model, &cal, &obs, &with, 30).unwrap();
    assert_eq!(sc.candidates.len(), 6 * 30 - 1);
    assert!(sc.candidates.iter().all(|c| c.cyclic
        != Cyclic {
            joint: 2,
            order: 17
        }));
    assert!(sc.pos_rms_before_mm < 1e-6, "{}", sc.pos_rms_before_mm);
}

#[test]
fn cyclic_terms_are_named_parsed_and_checked() {
    let m = load_robot("ur10").unwrap();
    let terms = select_terms(
        &m,
        &[],
        &[Cyclic::once_per_turn(1), Cyclic::parse(" 2 : 17 ").unwrap()],
    )
    .unwrap();
    let names: Vec<String> = terms.iter().map(|t| t.name(&m)).collect();
    assert_eq!(
        names,
        [
            "cyclic_sin.shoulder_pan",
            "cyclic_cos.shoulder_pan",
            "cyclic_sin_17.shoulder_lift",
            "cyclic_cos_17.shoulder_lift"
        ]
    );
    for (t, n) in terms.iter().zip(&names) {
        assert_eq!(Term::parse(&m, n), Some(*t), "{n}");
    }
    // one spelling per term: no order 1 written out, no zero-padded or signed order
    for bad in [
        "cyclic_sin_1.shoulder_pan",
        "cyclic_sin_017.shoulder_lift",
        "cyclic_sin_+17.shoulder_lift",
        "cyclic_tan_17.shoulder_lift",
        "cyclic_sin_17.no_such_joint",
    ] {
        assert_eq!(Term::parse(&m, bad), None, "{bad}");
    }
    assert_eq!(Cyclic::parse("2:x"), None);
    assert_eq!(Cyclic::parse("two"), None);
    // the feature is sin(17 q), cos(17 q) of the joint's command
    let q = [0.3, -1.1, 0.7, -0.2, 0.5, 0.1];
    let f = kinecal::kinematics::nongeometric::features(&m, &terms[2..], &q).unwrap();
    assert!(
        (f[0] - (17.0f64 * -1.1).sin()).abs() < 1e-15
            && (f[1] - (17.0f64 * -1.1).cos()).abs() < 1e-15
    );
    for (c, what) in [
        (Cyclic { joint: 2, order: 0 }, "order 0"),
        (
            Cyclic {
                joint: 2,
                order: 361,
            },
            "order 361",
        ),
        (Cyclic { joint: 7, order: 2 }, "joint 7"),
    ] {
        let e = select_terms(&m, &[], &[c]).unwrap_err().to_string();
        assert!(e.starts_with("cyclic: "), "{what}: {e}");
    }
    let twice = select_terms(
        &m,
        &[],
        &[Cyclic {
            joint: 2,
            order: 17,
        }; 2],
    )
    .unwrap_err();
    assert!(twice.to_string().contains("twice"), "{twice}");
    let twice = select_terms(&m, &[3, 3], &[]).unwrap_err();
    assert!(twice.to_string().contains("twice"), "{twice}");
}

#[test]
fn register_base_recovers_a_moved_tracker_and_keeps_the_robot() {
    let model = guess_model(kinecal::robot::MeasurementKind::Pose);
    let t = truth(&model, 13);
    let mut moved = t.clone();
    let x2 = exp_se3(&Twist::new(-2500.0, 900.0, -300.0, 0.01, 0.02, -2.5));
    set_base(&model, &mut moved.values, &x2);
    let q = configs(40, 8);
    let obs = pose_obs(&q, &predict_poses(&model, &moved, &q).unwrap());
    let r = register_base(&model, &t, &obs, &CalibrateOptions::default()).unwrap();
    let e = max_prediction_error(&model, &r, &moved, &configs(50, 77));
    assert!(e < 1e-6, "{e:e}");
    let s = model.structural_index(0, 0);
    for i in 0..model.n_parameters() {
        if !(s..s + 6).contains(&i) {
            assert_eq!(r.values[i], t.values[i]);
        }
    }
}

/// The base's six degrees of freedom need a full pose or three points not
/// on one line: fewer (two configurations of a one-reflector arm, or one
/// configuration visited three times) are refused, not fitted metres away;
/// a hybrid robot, whose limbs each have a base transform, is refused.
#[test]
fn an_underdetermined_or_hybrid_base_refit_is_refused() {
    let mut model = guess_model(kinecal::robot::MeasurementKind::Position);
    model.points = vec![Vector3::new(0.0, 0.0, 50.0)];
    let t = truth(&model, 13);
    let point_obs = |q: &[Vec<f64>]| -> Vec<Observation> {
        predict_poses(&model, &t, q)
            .unwrap()
            .iter()
            .zip(q)
            .enumerate()
            .map(|(k, (p, c))| Observation {
                id: format!("p{k}"),
                commands: c.clone(),
                measured: Measured::Points(vec![(p * Point3::new(0.0, 0.0, 50.0)).coords]),
                std: None,
            })
            .collect()
    };
    let opts = CalibrateOptions::default();
    let q = configs(2, 8);
    let e = register_base(&model, &t, &point_obs(&q), &opts)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2 measured point(s)") && e.contains("three points"),
        "{e}"
    );
    let one = vec![q[0].clone(); 3];
    let e = register_base(&model, &t, &point_obs(&one), &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("three points"), "{e}");
    register_base(&model, &t, &point_obs(&configs(6, 8)), &opts).unwrap();
    let paper = load_robot("paper").unwrap();
    let cal = Calibration::nominal(&paper);
    let e = register_base(&paper, &cal, &[], &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("several limbs"), "{e}");
}

#[test]
fn gravity_torques_match_a_direct_sum_over_the_dh_links() {
    let m = load_robot("ur10").unwrap();
    let masses = [7.1, 12.7, 4.27, 2.0, 2.0, 0.365];
    let com = [
        [21.0, 0.0, 27.0],
        [380.0, 0.0, 158.0],
        [240.0, 0.0, 68.0],
        [0.0, 7.0, 18.0],
        [0.0, 7.0, 18.0],
        [0.0, 0.0, -26.0],
    ];
    for q in configs(20, 4) {
        let tau = gravity_torques(&m, &q).unwrap();
        // frames F_0 = I, F_j = A_1 … A_j from the D-H matrices
        let mut frames = vec![Matrix4::identity()];
        for j in 1..=6 {
            frames.push(dh_fk_upto(&q, j));
        }
        for i in 0..6 {
            let z = frames[i].fixed_view::<3, 1>(0, 2).into_owned();
            let o = frames[i].fixed_view::<3, 1>(0, 3).into_owned();
            let mut t = 0.0;
            for j in i..6 {
                let c = frames[j + 1]
                    * kinecal::nalgebra::Vector4::new(com[j][0], com[j][1], com[j][2], 1.0);
                let r = (Vector3::new(c.x, c.y, c.z) - o) / 1000.0;
                t += z.dot(&r.cross(&Vector3::new(0.0, 0.0, -9.81 * masses[j])));
            }
            assert!((t - tau[i]).abs() < 1e-9, "joint {i}: {t} vs {}", tau[i]);
        }
    }
}

/// `A_1 … A_j` of the UR10's standard D-H table.
fn dh_fk_upto(q: &[f64], j: usize) -> Matrix4<f64> {
    let d = [127.3, 0.0, 0.0, 163.941, 115.7, 92.2];
    let a = [0.0, -612.0, -572.3, 0.0, 0.0, 0.0];
    let h = std::f64::consts::FRAC_PI_2;
    let al = [h, 0.0, 0.0, h, -h, 0.0];
    let mut t = Matrix4::identity();
    for i in 0..j {
        let (st, ct) = q[i].sin_cos();
        let (sa, ca) = al[i].sin_cos();
        t *= Matrix4::new(
            ct,
            -st * ca,
            st * sa,
            a[i] * ct,
            st,
            ct * ca,
            -ct * sa,
            a[i] * st,
            0.0,
            sa,
            ca,
            d[i],
            0.0,
            0.0,
            0.0,
            1.0,
        );
    }
    t
}

#[test]
fn noisy_full_pose_identification_predicts_within_the_noise() {
    let model = guess_model(kinecal::robot::MeasurementKind::Pose);
    let t = truth(&model, 21);
    let q = configs(200, 15);
    let mut rng = Rng(5);
    let noisy: Vec<Pose> = predict_poses(&model, &t, &q)
        .unwrap()
        .into_iter()
        .map(|p| {
            let n = Twist::new(
                0.02 * rng.normal(),
                0.02 * rng.normal(),
                0.02 * rng.normal(),
                2e-5 * rng.normal(),
                2e-5 * rng.normal(),
                2e-5 * rng.normal(),
            );
            p * exp_se3(&n)
        })
        .collect();
    let opts = CalibrateOptions {
        terms: t.terms.clone(),
        ..CalibrateOptions::default()
    };
    let cal = calibrate(&model, &pose_obs(&q, &noisy), &opts).unwrap();
    assert!(cal.residual_rms.0 < 0.05, "{:?}", cal.residual_rms);
    let e = max_prediction_error(&model, &cal.calibration, &t, &configs(100, 97));
    assert!(e < 0.1, "held-out prediction {e} mm with 0.02 mm noise");
}

#[test]
fn measurement_files_of_every_kind_read_back_what_was_written() {
    use kinecal::io::observations::{format_observations, parse_observations};
    let mut model = load_robot("ur10").unwrap();
    let q = configs(5, 2);
    let poses = fk(&model, &q);
    let mut obs = pose_obs(&q, &poses);
    for o in &mut obs {
        o.std = Some(vec![0.01, 0.02, 0.03, 1e-5, 2e-5, 3e-5]);
    }
    let names: Vec<String> = model.actuated_joints().map(|j| j.name.clone()).collect();
    let text = format_observations(&names, true, &obs);
    let back = parse_observations(&model, &text, "m.csv").unwrap();
    for (a, b) in obs.iter().zip(&back) {
        let (Measured::Pose(p), Measured::Pose(r)) = (&a.measured, &b.measured) else {
            panic!("kind")
        };
        assert!((p.translation.vector - r.translation.vector).norm() < 1e-5);
        assert!((rotation_matrix(p) - rotation_matrix(r)).amax() < 1e-11);
        assert!(a
            .commands
            .iter()
            .zip(&b.commands)
            .all(|(x, y)| (x - y).abs() < 1e-11));
        let (sa, sb) = (a.std.as_ref().unwrap(), b.std.as_ref().unwrap());
        assert!(sa.iter().zip(sb).all(|(x, y)| (x - y).abs() < 1e-9));
    }
    // two reflectors: position kind
    model.setup.kind = kinecal::robot::MeasurementKind::Position;
    model.points = vec![Vector3::new(10.0, 0.0, 0.0), Vector3::new(0.0, 10.0, 0.0)];
    let pts: Vec<Observation> = obs
        .iter()
        .map(|o| {
            let Measured::Pose(p) = &o.measured else {
                unreachable!()
            };
            Observation {
                id: o.id.clone(),
                commands: o.commands.clone(),
                measured: Measured::Points(
                    model
                        .points
                        .iter()
                        .map(|v| (p * Point3::from(*v)).coords)
                        .collect(),
                ),
                std: None,
            }
        })
        .collect();
    let text = format_observations(&names, true, &pts);
    assert!(text.starts_with("pose,shoulder_pan_deg") && text.contains("m2z_mm"));
    let back = parse_observations(&model, &text, "m.csv").unwrap();
    assert!(matches!(&back[0].measured, Measured::Points(p) if p.len() == 2));
    // the 6-D file is refused by the position robot, naming the kinds
    let six = format_observations(&names, true, &obs);
    let e = parse_observations(&model, &six, "six.csv")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("six.csv") && e.contains("'pose'") && e.contains("'position'"),
        "{e}"
    );
}

/// The serial measurements reader refuses what the paper robot's readers
/// refuse, by file, line and column: metres where mm are expected, a
/// duplicated or unknown column, a value beyond any robot coordinate; a
/// spreadsheet's byte-order mark is read past.
#[test]
fn serial_measurement_files_in_metres_or_with_odd_columns_are_refused() {
    use kinecal::io::observations::{format_observations, parse_observations};
    let model = load_robot("ur10").unwrap();
    let q = configs(5, 3);
    let obs = pose_obs(&q, &fk(&model, &q));
    let names: Vec<String> = model.actuated_joints().map(|j| j.name.clone()).collect();
    let text = format_observations(&names, true, &obs);
    let err = |t: &str| {
        parse_observations(&model, t, "m.csv")
            .unwrap_err()
            .to_string()
    };
    // a BOM is not part of the first column's name
    let bom = format!("\u{feff}{text}");
    assert_eq!(parse_observations(&model, &bom, "m.csv").unwrap().len(), 5);
    // metres: every x, y, z divided by 1000
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let xi = head.iter().position(|c| *c == "x_mm").unwrap();
    let metres: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                return format!("{l}\n");
            }
            let f: Vec<String> = l
                .split(',')
                .enumerate()
                .map(|(k, v)| {
                    if (xi..xi + 3).contains(&k) {
                        format!("{}", v.parse::<f64>().unwrap() / 1000.0)
                    } else {
                        v.to_string()
                    }
                })
                .collect();
            format!("{}\n", f.join(","))
        })
        .collect();
    let e = err(&metres);
    assert!(e.contains("m.csv:2") && e.contains("metres"), "{e}");
    // a duplicated column and an unknown one, named on the header line
    let dup = text.replacen("qz\n", "qz,x_mm\n", 1);
    let dup: String = dup
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                format!("{l}\n")
            } else {
                format!("{l},1.0\n")
            }
        })
        .collect();
    let e = err(&dup);
    assert!(
        e.contains("m.csv:1") && e.contains("x_mm") && e.contains("duplicate"),
        "{e}"
    );
    let odd = dup.replacen("qz,x_mm\n", "qz,temperature\n", 1);
    let e = err(&odd);
    assert!(
        e.contains("temperature") && e.contains("unknown column"),
        "{e}"
    );
    // a coordinate no robot has
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut f: Vec<String> = lines[2].split(',').map(str::to_string).collect();
    f[xi] = "3e9".into();
    lines[2] = f.join(",");
    let e = err(&(lines.join("\n") + "\n"));
    assert!(
        e.contains("m.csv:3") && e.contains("x_mm") && e.contains("beyond"),
        "{e}"
    );
}

/// Data that identifies fewer source errors than the arm's excitation plan
/// (30 for a 6R arm with full poses) is refused, as for the paper robot,
/// naming what it cannot identify; enough configurations pass.
#[test]
fn serial_data_poorer_than_the_excitation_is_refused_by_name() {
    let model = load_robot("ur10").unwrap();
    let q = configs(4, 5);
    let few = pose_obs(&q, &fk(&model, &q));
    let e = calibrate(&model, &few, &CalibrateOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("these 4 poses identify") && e.contains("of the 30") && e.contains("L1."),
        "{e}"
    );
    let q = configs(12, 5);
    let enough = pose_obs(&q, &fk(&model, &q));
    let cal = calibrate(&model, &enough, &CalibrateOptions::default()).unwrap();
    assert_eq!(cal.estimated.len(), 30);
}

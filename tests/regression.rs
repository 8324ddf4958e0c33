//! Regression tests, one per finding of the fuzz campaign and review of
//! issue 8 (panics, hangs, non-finite output, weak messages). Each names
//! what used to go wrong.

mod util;

use kinecal::io::{self, ParameterFile};
use kinecal::robot::builtin::builtin_description;
use kinecal::robot::Description;
use kinecal::{forward_kinematics, load_robot, Geometry};
use util::{exits, fails, ok, tempdir};

#[test]
fn huge_initial_values_and_tracker_sigma_are_refused_not_hung() {
    // used to spin forever in the SVD of a non-finite H
    let d = tempdir("reg-huge");
    util::simulated_grid(&d, "1");
    let truth = std::fs::read_to_string(d.join("truth.toml")).unwrap();
    let line = truth
        .lines()
        .find(|l| l.starts_with("\"L1.off_l1\""))
        .unwrap();
    std::fs::write(
        d.join("bad.toml"),
        truth.replace(line, "\"L1.off_l1\" = 1e9"),
    )
    .unwrap();
    let e = fails(
        &d,
        &[
            "identify",
            "--measurements",
            "m.csv",
            "--initial",
            "bad.toml",
            "--out",
            "p.toml",
        ],
    );
    assert!(
        e.contains("L1.off_l1") && e.contains("beyond any source error"),
        "{e}"
    );
    let e = fails(
        &d,
        &[
            "identify",
            "--measurements",
            "m.csv",
            "--tracker-sigma",
            "1e200",
            "--out",
            "p.toml",
        ],
    );
    assert!(e.contains("--tracker-sigma"), "{e}");
    let e = fails(
        &d,
        &[
            "identify",
            "--measurements",
            "m.csv",
            "--iterations",
            "0",
            "--out",
            "p.toml",
        ],
    );
    assert!(e.contains("--iterations"), "{e}");
    assert!(!d.join("p.toml").exists());
}

#[test]
fn a_short_initial_vector_is_an_error_not_a_panic() {
    let m = load_robot("paper").unwrap();
    let poses = kinecal::plan::excitation_poses(&m).unwrap();
    let measured: Vec<kinecal::measurement::MeasuredPose> = poses
        .iter()
        .enumerate()
        .map(|(k, p)| kinecal::measurement::MeasuredPose {
            id: format!("p{k}"),
            commands: p.commands.clone(),
            attained: p.reference,
            repeats: vec![p.reference],
        })
        .collect();
    let e = kinecal::identification::identify(&m, &measured, &[0.0; 3], &Default::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 values given"), "{e}");
}

#[test]
fn forward_kinematics_refuses_a_wrong_command_length() {
    // used to be an assert_eq! (exit 101)
    let m = load_robot("paper").unwrap();
    let e = forward_kinematics(&Geometry::nominal(&m), &[0.0; 4], None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("4 commands") && e.contains("6 actuated"), "{e}");
}

#[test]
fn a_robot_a_billion_mm_long_is_refused() {
    // used to panic on the home closure in plan.rs
    let mut d: Description = builtin_description("paper").unwrap();
    d.limbs[0].joints[0].frame.origin[0] = 1e9;
    let e = d.build().unwrap_err().to_string();
    assert!(
        e.contains("origin") && e.contains("1e9 mm") && e.contains("unit mistake"),
        "{e}"
    );
}

#[test]
fn a_closed_standard_output_ends_quietly() {
    // `kinecal model --json | head -c1` used to panic on the broken pipe
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_kinecal"))
        .args(["model", "--robot", "6r", "--json"])
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_plan_too_large_is_refused_before_allocating() {
    // `plan --grid 100000` used to abort allocating 2.4 TB
    let d = tempdir("reg-plan");
    let e = fails(&d, &["plan", "--grid", "100000", "--out", "p.csv"]);
    assert!(e.contains("--grid") && e.contains("1000000"), "{e}");
    let e = fails(&d, &["plan", "--tilt", "nan", "--out", "p.csv"]);
    assert!(e.contains("--tilt"), "{e}");
    assert!(!d.join("p.csv").exists());
}

#[test]
fn simulate_refuses_noise_that_would_write_nan() {
    // used to write all-NaN measurements at exit 0
    let d = tempdir("reg-sim");
    util::simulated_grid(&d, "1");
    for args in [
        ["--joint-noise", "1e300,0"],
        ["--tracker-sigma", "inf"],
        ["--lost-rate", "2"],
    ] {
        let mut a = vec![
            "simulate",
            "--truth",
            "truth.toml",
            "--commands",
            "cmd.csv",
            "--out",
            "n.csv",
        ];
        a.extend(args);
        let e = exits(&d, &a, 1);
        assert!(e.contains(args[0]) && e.len() < 300, "{e}");
    }
    assert!(!d.join("n.csv").exists());
    let text = std::fs::read_to_string(d.join("m.csv")).unwrap();
    assert!(!text.contains("NaN") && !text.contains("inf"));
}

#[test]
fn parameter_files_never_hold_non_finite_numbers() {
    // identify used to write `inf` or `NaN` standard errors: invalid TOML
    let m = load_robot("6r").unwrap();
    let n = m.n_parameters();
    let mut se = vec![None; n];
    se[0] = Some(f64::INFINITY);
    se[1] = Some(f64::NAN);
    se[2] = Some(0.01);
    let f = ParameterFile::new(&m, vec![0.0; n], se, vec![], String::new()).unwrap();
    assert_eq!(f.unidentifiable, vec![0, 1]);
    assert_eq!(f.standard_errors[2], Some(0.01));
    let text = io::format_parameters(&m, &f);
    assert!(!text.contains("inf") && !text.contains("NaN"));
    let back = io::parse_parameters(&m, &text, "p.toml").unwrap();
    assert_eq!(back.unidentifiable, vec![0, 1]);
    let mut bad = vec![0.0; n];
    bad[4] = f64::NAN;
    let e = ParameterFile::new(&m, bad, vec![None; n], vec![], String::new()).unwrap_err();
    assert!(e.to_string().contains(&m.parameters[4].name), "{e}");
}

#[test]
fn a_robot_name_with_a_quote_is_escaped_in_toml() {
    let mut d = builtin_description("6r").unwrap();
    d.name = "a\"b".into();
    let m = d.build().unwrap();
    let n = m.n_parameters();
    let f = ParameterFile::new(&m, vec![0.0; n], vec![None; n], vec![], String::new()).unwrap();
    let back = io::parse_parameters(&m, &io::format_parameters(&m, &f), "p.toml").unwrap();
    assert_eq!(back.robot, "a\"b");
    d.name = "line\nbreak".into();
    assert!(d.build().is_err());
}

#[test]
fn command_columns_cannot_collide_with_data_columns() {
    // a joint named m1x used to give two m1x_mm columns
    for name in ["m1x", "m12z", "pose", "rep", "x", "qw"] {
        let mut d = builtin_description("6r").unwrap();
        d.limbs[0].joints[0].name = name.into();
        let e = d.build().unwrap_err().to_string();
        assert!(e.contains("data columns"), "{name}: {e}");
    }
    let mut d = builtin_description("6r").unwrap();
    d.limbs[0].joints[0].name = "m1".into();
    d.build().unwrap();
}

#[test]
fn degenerate_reflector_layouts_are_refused() {
    // coincident points used to pass every step, and compensation made the robot worse
    let cases: [(&str, Vec<[f64; 3]>); 3] = [
        ("three", vec![]),
        (
            "coincide",
            vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [10.0, 0.0, 0.0]],
        ),
        (
            "one line",
            vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]],
        ),
    ];
    for (word, points) in cases {
        let mut d = builtin_description("paper").unwrap();
        d.measurement.points = points;
        let e = d.build().unwrap_err().to_string();
        assert!(e.contains("measurement.points") && e.contains(word), "{e}");
    }
}

#[test]
fn figures_over_poses_do_not_hide_nan() {
    // the max used to ignore NaN: "ori max 0.4532, mean NaN"
    use kinecal::study::evaluation::{stats, PoseResult};
    let ok = PoseResult {
        id: "a".into(),
        target: kinecal::se3::Pose::identity(),
        attained: kinecal::se3::Pose::identity(),
        error: kinecal::se3::Twist::new(0.1, 0.0, 0.0, 0.001, 0.0, 0.0),
        spread: vec![],
    };
    let mut nan = ok.clone();
    nan.error[3] = f64::NAN;
    let s = stats(&[&ok, &nan]);
    assert!(s.ori_max_deg.is_nan() && s.ori_mean_deg.is_nan());
    assert!((s.pos_max_mm - 0.1).abs() < 1e-15);
}

#[test]
fn diagnose_fails_on_data_that_cannot_identify() {
    // used to exit 0 with empty or infinite tables, which looked like a pass
    let d = tempdir("reg-diag");
    std::fs::write(
        d.join("one.csv"),
        "pose,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\na,0,0,0,0,0,0\n",
    )
    .unwrap();
    let e = exits(&d, &["diagnose", "--poses", "one.csv"], 1);
    assert!(e.contains("cannot identify the robot"), "{e}");
}

#[test]
fn joint_limits_are_reported_in_their_units() {
    // used to print radians with no unit
    let m = load_robot("paper").unwrap();
    let g = Geometry::nominal(&m);
    let mut c = m.home_commands();
    c[0] = 5000.0;
    let e = forward_kinematics(&g, &c, None).unwrap_err().to_string();
    assert!(e.contains("5000.0000 mm") && e.contains("limits"), "{e}");
    let mut c = m.home_commands();
    c[5] = 3.0;
    let e = forward_kinematics(&g, &c, None).unwrap_err().to_string();
    assert!(e.contains("deg") && e.contains("171.8873"), "{e}");
}

#[test]
fn identification_names_an_unreachable_pose_by_id() {
    // used to say "#3 of the set"
    let d = tempdir("reg-id");
    util::simulated_grid(&d, "1");
    let text = std::fs::read_to_string(d.join("m.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = header.iter().position(|c| *c == "l1_mm").unwrap();
    let id = lines[4].split(',').next().unwrap().to_string();
    for l in lines
        .iter_mut()
        .skip(1)
        .filter(|l| l.starts_with(&format!("{id},")))
    {
        let mut f: Vec<String> = l.split(',').map(String::from).collect();
        f[col] = "1290.0".into();
        *l = f.join(",");
    }
    std::fs::write(d.join("m2.csv"), lines.join("\n") + "\n").unwrap();
    let e = fails(
        &d,
        &["identify", "--measurements", "m2.csv", "--out", "p.toml"],
    );
    assert!(
        e.contains(&format!("'{id}'")) && !e.contains("of the set"),
        "{e}"
    );
}

#[test]
fn a_huge_field_is_not_echoed() {
    let m = load_robot("paper").unwrap();
    let big = "9".repeat(5_000_000) + "x";
    let text = format!("pose,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\na,{big},0,0,0,0,0\n");
    let e = io::parse_poses(&text, "p.csv", &m.reference_pose())
        .unwrap_err()
        .to_string();
    assert!(e.len() < 300 && e.contains("5000001 characters"), "{e}");
}

#[test]
fn os_errors_name_the_path_once() {
    let m = load_robot("paper").unwrap();
    let e = io::read_poses(
        std::path::Path::new("/nonexistent/p.csv"),
        &m.reference_pose(),
    )
    .unwrap_err();
    let text = format!("{:#}", anyhow_like(&e));
    assert_eq!(text.matches("/nonexistent/p.csv").count(), 1, "{text}");
    assert_eq!(text.matches("No such file").count(), 1, "{text}");
}

/// The message and its source chain, as the binary prints it.
fn anyhow_like(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}

#[test]
fn layers_are_listed_in_numeric_order() {
    // `evaluate` used to sort 128.8 before 28.8
    use kinecal::study::evaluation::{pose_result, summarise};
    let at = |z: f64| kinecal::se3::Pose::translation(0.0, 0.0, z);
    let e = summarise(vec![
        pose_result("a", &at(128.8), &[at(128.8)]),
        pose_result("b", &at(28.8), &[at(28.8)]),
        pose_result("c", &at(-5.0), &[at(-5.0)]),
    ]);
    let text = kinecal::report::text::evaluation_text(&e);
    let pos = |k: &str| text.find(&format!("{k:>8} ")).unwrap();
    assert!(
        pos("-5") < pos("28.8") && pos("28.8") < pos("128.8"),
        "{text}"
    );
    // one visit per pose: no repeatability to show (it printed 0.0000)
    let all = text
        .lines()
        .find(|l| l.trim_start().starts_with("all "))
        .unwrap();
    assert!(all.ends_with("n/a      n/a      n/a      n/a"), "{all}");
}

/// Repeatability is shown where poses were visited twice or more, per
/// layer, and `n/a` in a layer visited once.
#[test]
fn repeatability_is_shown_only_where_poses_were_repeated() {
    use kinecal::study::evaluation::{pose_result, summarise};
    let at = |x: f64, z: f64| kinecal::se3::Pose::translation(x, 0.0, z);
    let e = summarise(vec![
        pose_result("a", &at(0.0, 10.0), &[at(0.01, 10.0), at(-0.01, 10.0)]),
        pose_result("b", &at(0.0, 20.0), &[at(0.0, 20.0)]),
    ]);
    let text = kinecal::report::text::evaluation_text(&e);
    let row = |k: &str| {
        text.lines()
            .find(|l| l.trim_start().starts_with(&format!("{k} ")))
            .unwrap()
            .to_string()
    };
    assert!(!row("10").contains("n/a"), "{text}");
    assert!(row("20").ends_with("n/a"), "{text}");
    // the whole set has a repeated pose
    assert!(!row("all").contains("n/a"), "{text}");
    assert!(e.all.rp_mm > 0.0);
}

/// A toolpath of `n` poses on a small grid about the reference pose.
fn toolpath(n: usize) -> String {
    let mut s = String::from("pose,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n");
    for k in 0..n {
        let (x, y) = ((k % 100) as f64 - 50.0, (k / 100 % 100) as f64 - 50.0);
        s.push_str(&format!("t{k},{x},{y},0,0,0,0\n"));
    }
    s
}

#[test]
fn an_interrupted_compensation_leaves_no_partial_file() {
    let d = tempdir("reg-int");
    ok(&d, &["truth", "--seed", "1", "--out", "truth.toml"]);
    std::fs::write(d.join("path.csv"), toolpath(200_000)).unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_kinecal"))
        .current_dir(&d)
        .args([
            "compensate",
            "--params",
            "truth.toml",
            "--poses",
            "path.csv",
            "--out",
            "c.csv",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // wait until the run is writing its partial file, then interrupt it
    let partial = d.join("c.csv.kinecal-partial");
    let start = std::time::Instant::now();
    while !partial.exists() && start.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(partial.exists(), "the run never started writing");
    let status = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(!partial.exists() && !d.join("c.csv").exists());
}

#[test]
fn a_stale_partial_file_is_replaced_with_a_warning() {
    // a killed run's partial file used to block every rerun
    let d = tempdir("reg-stale");
    ok(&d, &["truth", "--seed", "1", "--out", "truth.toml"]);
    std::fs::write(d.join("path.csv"), toolpath(20)).unwrap();
    std::fs::write(d.join("c.csv.kinecal-partial"), "garbage").unwrap();
    let o = util::kinecal(
        &d,
        &[
            "compensate",
            "--params",
            "truth.toml",
            "--poses",
            "path.csv",
            "--out",
            "c.csv",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("interrupted run; replaced"), "{err}");
    assert!(!d.join("c.csv.kinecal-partial").exists());
    assert_eq!(
        std::fs::read_to_string(d.join("c.csv"))
            .unwrap()
            .lines()
            .count(),
        21
    );
}

#[test]
fn closed_form_ik_checks_every_joint_limit() {
    // it used to write commands whose UPS U/S angles the robot cannot reach
    use kinecal::ik::closed_form::{NominalIk, TriceptWristIk};
    let m = load_robot("paper").unwrap();
    let ik = NominalIk::for_model(&m);
    let cf = TriceptWristIk::from_model(&m).unwrap();
    let g = Geometry::nominal(&m);
    let (mut checked, mut refused_by_legs) = (0, 0);
    for i in 0..15 {
        for j in 0..15 {
            for tilt in [0.0f64, 25.0, 50.0] {
                let target = m.reference_pose()
                    * kinecal::se3::Pose::translation(
                        -700.0 + 100.0 * i as f64,
                        -700.0 + 100.0 * j as f64,
                        0.0,
                    )
                    * kinecal::se3::Pose::rotation(nalgebra::Vector3::new(
                        tilt.to_radians(),
                        0.0,
                        0.0,
                    ));
                if cf.solve(&target, "p").is_err() {
                    continue;
                }
                checked += 1;
                match ik.solve(&m, &target, "p") {
                    // whatever the nominal IK accepts, the robot reaches
                    Ok(c) => assert!(forward_kinematics(&g, &c, None).is_ok()),
                    Err(e) => {
                        assert!(e.to_string().contains("outside its limits"), "{e}");
                        refused_by_legs += 1;
                    }
                }
            }
        }
    }
    assert!(
        checked > 100 && refused_by_legs > 0,
        "{checked} {refused_by_legs}"
    );
}

#[test]
fn model_ends_for_every_built_in_robot() {
    // `model --robot ur10` used to spin forever in an SVD of NaN (a pose-measured
    // arm has no reflector layout to whiten the noise-aware analysis with)
    let d = tempdir("reg-model");
    for robot in ["paper", "6r", "ur10"] {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_kinecal"))
            .current_dir(&d)
            .args(["model", "--robot", robot, "--json"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let start = std::time::Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if start.elapsed().as_secs() > 60 {
                let _ = child.kill();
                panic!("kinecal model --robot {robot} did not end in 60 s");
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        assert!(status.success(), "{robot}");
    }
}

#[test]
fn svds_of_non_finite_matrices_end() {
    let mut a = nalgebra::DMatrix::<f64>::identity(20, 5);
    a[(3, 2)] = f64::NAN;
    assert!(kinecal::linalg::singular_values(&a)
        .iter()
        .all(|s| s.is_nan()));
    assert!(kinecal::linalg::thin_svd(&a).s.iter().all(|s| s.is_nan()));
}

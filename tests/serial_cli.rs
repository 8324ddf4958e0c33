//! The binary on serial arms and real exports: the UR10 example as its
//! README runs it (import, identify, predict, register, compensate), and the
//! refusals of bad URDF, bad profiles, mismatched measurement kinds and
//! parameter files of another robot.

mod util;

use std::path::{Path, PathBuf};

use util::{fails, kinecal, ok, tempdir};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/ur10")
}

/// The example's series `series` (B or D: its export file under `data/`)
/// imported with the example's profile into folder `series` of `d`.
fn import_series(d: &Path, series: &str, extra: &[&str]) {
    let file = match series {
        "B" => "data/Series_B/measurements_joint_configurations.csv",
        "D" => "data/Series_D/measurements_iso_cubes.csv",
        other => panic!("no series {other} in these tests"),
    };
    let (profile, input, robot) = (
        example().join("profile.toml").display().to_string(),
        example().join(file).display().to_string(),
        example().join("robot.urdf").display().to_string(),
    );
    let mut args = vec![
        "import",
        "--profile",
        &profile,
        "--input",
        &input,
        "--out",
        series,
        "--robot",
        &robot,
    ];
    args.extend_from_slice(extra);
    ok(d, &args);
}

#[test]
fn the_ur10_example_runs_as_its_readme_says() {
    let d = tempdir("ur10");
    let ex = example();
    let p = |s: &str| ex.join(s).display().to_string();
    let robot = p("robot.urdf");
    for s in ["B", "D"] {
        import_series(&d, s, &["--id-prefix", s]);
        assert!(
            d.join(s).join("measurements.csv").exists() && d.join(s).join("poses.csv").exists()
        );
    }
    let out = ok(
        &d,
        &[
            "identify",
            "--robot",
            &robot,
            "--measurements",
            "B/measurements.csv",
            "--train-subset",
            "200",
            "--compliance",
            "2,3,4",
            "--cyclic",
            "1",
            "--out",
            "params.toml",
        ],
    );
    assert!(
        out.contains("30 irreducible source errors + 5 non-geometric"),
        "{out}"
    );
    let js = ok(
        &d,
        &[
            "predict",
            "--params",
            "params.toml",
            "--robot",
            &robot,
            "--measurements",
            "D/measurements.csv",
            "--register-base",
            "--json",
            "--out",
            "D_pred.csv",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&js).unwrap();
    for k in [
        "poses",
        "pos_mean_mm",
        "pos_rms_mm",
        "pos_max_mm",
        "ori_mean_deg",
        "ori_rms_deg",
        "ori_max_deg",
    ] {
        assert!(v.get(k).is_some(), "{k} missing in {js}");
    }
    assert_eq!(v["poses"], 632);
    assert!(v["pos_rms_mm"].as_f64().unwrap() < 0.6);
    let per_pose = std::fs::read_to_string(d.join("D_pred.csv")).unwrap();
    assert_eq!(per_pose.lines().count(), 633);
    // register writes a params file for the new station; predicting with it needs no refit
    ok(
        &d,
        &[
            "register",
            "--robot",
            &robot,
            "--params",
            "params.toml",
            "--measurements",
            "D/measurements.csv",
            "--out",
            "params_D.toml",
        ],
    );
    let js2 = ok(
        &d,
        &[
            "predict",
            "--params",
            "params_D.toml",
            "--robot",
            &robot,
            "--measurements",
            "D/measurements.csv",
            "--json",
        ],
    );
    let v2: serde_json::Value = serde_json::from_str(&js2).unwrap();
    assert!((v2["pos_rms_mm"].as_f64().unwrap() - v["pos_rms_mm"].as_f64().unwrap()).abs() < 1e-6);
    // K-fold cross-validation
    let cv = ok(
        &d,
        &[
            "identify",
            "--robot",
            &robot,
            "--measurements",
            "B/measurements.csv",
            "--train-subset",
            "200",
            "--cross-validate",
            "4",
            "--out",
            "cv.toml",
        ],
    );
    assert!(
        cv.contains("fold 4") && cv.contains("all held out: 200 poses"),
        "{cv}"
    );
    // a params file of this robot is refused for another one
    let e = fails(
        &d,
        &[
            "predict",
            "--robot",
            "ur10",
            "--params",
            "params.toml",
            "--measurements",
            "B/measurements.csv",
        ],
    );
    assert!(e.contains("ur10_tmac"), "{e}");
}

#[test]
fn compensation_lists_approximate_poses_and_failures_one_by_one_and_writes_the_rest() {
    let d = tempdir("comp");
    let ex = example();
    let p = |s: &str| ex.join(s).display().to_string();
    let robot = p("robot.urdf");
    import_series(&d, "B", &[]);
    ok(
        &d,
        &[
            "identify",
            "--robot",
            &robot,
            "--measurements",
            "B/measurements.csv",
            "--train-subset",
            "200",
            "--compliance",
            "2,3,4",
            "--cyclic",
            "1",
            "--out",
            "params.toml",
        ],
    );
    // targets: the first measured poses of B (p00001, the arm straight up,
    // lies just beyond the calibrated model's reach: approximate) and one
    // far away; seeds: the joints the controller reported
    let model = kinecal::load_robot(&robot).unwrap();
    let obs = kinecal::io::observations::read_observations(&model, &d.join("B/measurements.csv"))
        .unwrap();
    let mut targets: Vec<kinecal::kinematics::TargetPose> = obs[..3]
        .iter()
        .map(|o| match &o.measured {
            kinecal::measurement::kinds::Measured::Pose(p) => kinecal::kinematics::TargetPose {
                id: o.id.clone(),
                pose: *p,
            },
            _ => unreachable!(),
        })
        .collect();
    targets.push(kinecal::kinematics::TargetPose {
        id: "far".into(),
        pose: kinecal::se3::Pose::translation(99999.0, 0.0, 0.0),
    });
    let mut seeds: Vec<kinecal::kinematics::CommandRow> = obs[..3]
        .iter()
        .map(|o| kinecal::kinematics::CommandRow {
            id: o.id.clone(),
            commands: o.commands.clone(),
        })
        .collect();
    seeds.push(kinecal::kinematics::CommandRow {
        id: "far".into(),
        commands: model.home_commands(),
    });
    std::fs::write(
        d.join("targets.csv"),
        kinecal::io::format_poses(&targets, &model.reference_pose()),
    )
    .unwrap();
    std::fs::write(
        d.join("seeds.csv"),
        kinecal::io::format_commands(&model, &seeds),
    )
    .unwrap();
    let o = kinecal(
        &d,
        &[
            "compensate",
            "--robot",
            &robot,
            "--params",
            "params.toml",
            "--poses",
            "targets.csv",
            "--seed-commands",
            "seeds.csv",
            "--out",
            "cmd.csv",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    let out = String::from_utf8_lossy(&o.stdout);
    eprintln!("{out}{err}");
    assert!(
        !o.status.success() && err.contains("failed: pose 'far'"),
        "{err}"
    );
    assert!(
        err.contains("warning: approximate: 'p00001': ")
            && err.contains("singular configuration")
            && err.contains("warning: 1 of 4 poses are approximate"),
        "{err}"
    );
    assert!(
        out.contains("3 of 4 poses compensated, 1 of them approximate"),
        "{out}"
    );
    let cmd = std::fs::read_to_string(d.join("cmd.csv")).unwrap();
    assert_eq!(
        cmd.lines().count(),
        4,
        "the approximate pose is written: {cmd}"
    );
    assert!(cmd.lines().nth(1).unwrap().starts_with("p00001,"), "{cmd}");
    // the acceptance is a positive number
    let o = kinecal(
        &d,
        &[
            "compensate",
            "--robot",
            &robot,
            "--params",
            "params.toml",
            "--poses",
            "targets.csv",
            "--seed-commands",
            "seeds.csv",
            "--accept-mm",
            "nan",
            "--out",
            "cmd2.csv",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("--accept-mm NaN"),
        "{err}"
    );
}

#[test]
fn bad_cyclic_and_screen_flags_and_term_names_are_refused_writing_nothing() {
    let d = tempdir("ur10-cyclic");
    let ex = example();
    let p = |s: &str| ex.join(s).display().to_string();
    let robot = p("robot.urdf");
    import_series(&d, "D", &[]);
    // series D alone: its poses turn the probe about one axis only, so the
    // probe frame cannot be registered; refused with that reason
    let e = fails(
        &d,
        &[
            "identify",
            "--robot",
            &robot,
            "--measurements",
            "D/measurements.csv",
            "--out",
            "p.toml",
        ],
    );
    assert!(
        e.contains("registration") && e.contains("about one axis only"),
        "{e}"
    );
    assert!(!d.join("p.toml").exists());
    import_series(&d, "B", &[]);
    let identify = |extra: &[&str]| {
        let mut args = vec![
            "identify",
            "--robot",
            &robot,
            "--measurements",
            "B/measurements.csv",
            "--train-subset",
            "200",
            "--out",
            "p.toml",
        ];
        args.extend_from_slice(extra);
        args.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    for (extra, expect) in [
        (
            &["--cyclic", "2:x"][..],
            "--cyclic '2:x': '2:x' is not J or J:N",
        ),
        (&["--cyclic", "2:0"][..], "--cyclic: joint 2: order 0"),
        (&["--cyclic", "1,2:400"][..], "--cyclic: joint 2: order 400"),
        (&["--cyclic", "7:2"][..], "--cyclic: joint 7"),
        (
            &["--cyclic", "2:17,2:17"][..],
            "--cyclic: joint 2 order 17 is given twice",
        ),
        (
            &["--compliance", "3,3"][..],
            "--compliance: joint 3 is given twice",
        ),
        (
            &["--screen-cyclic", "0"][..],
            "--screen-cyclic 0: the highest order",
        ),
        (
            &["--screen-cyclic", "361"][..],
            "--screen-cyclic 361: the highest order",
        ),
    ] {
        let args = identify(extra);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let e = fails(&d, &args);
        assert!(e.contains(expect), "{extra:?}: {e}");
        assert!(!d.join("p.toml").exists(), "{extra:?} wrote its output");
    }
    // a screen that runs writes the params file and names its candidates
    let args = identify(&["--cyclic", "1", "--screen-cyclic", "3", "--json"]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let js = ok(&d, &args);
    let v: serde_json::Value = serde_json::from_str(&js).unwrap();
    let best = v["cyclic_screen"]["best"].as_array().unwrap();
    assert_eq!(best.len(), 10, "{js}");
    assert!(
        best.iter().all(|c| !(c["joint"] == 1 && c["order"] == 1)),
        "the modelled term is not a candidate"
    );
    // an existing output is kept without --force
    let before = std::fs::read_to_string(d.join("p.toml")).unwrap();
    let e = fails(&d, &args);
    assert!(e.contains("--force"), "{e}");
    assert_eq!(std::fs::read_to_string(d.join("p.toml")).unwrap(), before);
    // a params file naming a term in another spelling is refused, naming the file and the term
    let bad = before.replace("cyclic_sin.shoulder_pan", "cyclic_sin_01.shoulder_pan");
    assert_ne!(bad, before);
    write(&d, "bad.toml", &bad);
    let e = fails(
        &d,
        &[
            "predict",
            "--robot",
            &robot,
            "--params",
            "bad.toml",
            "--measurements",
            "B/measurements.csv",
        ],
    );
    assert!(
        e.contains("bad.toml") && e.contains("'cyclic_sin_01.shoulder_pan' is not a term"),
        "{e}"
    );
}

/// The built-in UR10's D-H table measured by one reflector 50 mm along
/// its tool axis instead of as 6-D poses, written to `d/point.toml`.
fn one_reflector_ur10(d: &Path) -> String {
    let dh =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/ur10.toml"))
            .unwrap();
    write(
        d,
        "point.toml",
        &dh.replace(
            "kind = \"pose\"",
            "kind = \"position\"\npoints = [[0.0, 0.0, 50.0]]",
        ),
    )
}

fn write(d: &Path, name: &str, text: &str) -> String {
    std::fs::write(d.join(name), text).unwrap();
    name.to_string()
}

const URDF_HEAD: &str = r#"<robot name="r"><kinecal base_link="a" tip_link="c" kind="pose"/>
<link name="a"/><link name="b"/><link name="c"/>
<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
"#;

#[test]
fn bad_urdf_is_refused_by_name() {
    let d = tempdir("urdf");
    let f = write(&d, "float.urdf", &format!("{URDF_HEAD}<joint name=\"j2\" type=\"floating\"><parent link=\"b\"/><child link=\"c\"/></joint></robot>"));
    let e = fails(&d, &["model", "--robot", &f]);
    assert!(e.contains("'j2'") && e.contains("floating"), "{e}");
    let f = write(
        &d,
        "tip.urdf",
        &(URDF_HEAD.replace("tip_link=\"c\"", "tip_link=\"zz\"") + "</robot>"),
    );
    let e = fails(&d, &["model", "--robot", &f]);
    assert!(e.contains("'zz'"), "{e}");
    let f = write(&d, "notxml.urdf", "<robot");
    let e = fails(&d, &["model", "--robot", &f]);
    assert!(e.contains("not XML"), "{e}");
    let f = write(&d, "kind.urdf", &(URDF_HEAD.replace("kind=\"pose\"", "kind=\"laser\"") + "<joint name=\"j2\" type=\"fixed\"><parent link=\"b\"/><child link=\"c\"/></joint></robot>"));
    let e = fails(&d, &["model", "--robot", &f]);
    assert!(e.contains("laser"), "{e}");
}

#[test]
fn bad_dh_tables_are_refused_by_field() {
    let d = tempdir("dh");
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/ur10.toml"))
            .unwrap();
    let f = write(
        &d,
        "conv.toml",
        &base.replace("convention = \"standard\"", "convention = \"sideways\""),
    );
    let e = fails(&d, &["model", "--robot", &f]);
    assert!(e.contains("convention") && e.contains("sideways"), "{e}");
    let f = write(
        &d,
        "kind.toml",
        &base.replace("kind = \"pose\"", "kind = \"position\""),
    );
    let e = fails(&d, &["model", "--robot", &f]);
    assert!(
        e.contains("measurement.points") && e.contains("1 or 2"),
        "{e}"
    );
    let f = write(&d, "key.toml", &base.replace("d = 127.3", "dd = 127.3"));
    let e = fails(&d, &["model", "--robot", &f]);
    assert!(e.contains("dd"), "{e}");
}

#[test]
fn bad_profiles_and_mismatched_kinds_are_refused() {
    let d = tempdir("profile");
    let ex = example();
    let prof = std::fs::read_to_string(ex.join("profile.toml")).unwrap();
    let input = ex
        .join("data/Series_D/measurements_iso_cubes.csv")
        .display()
        .to_string();
    for (name, from, to, expect) in [
        (
            "order",
            "euler = \"intrinsic XYZ\"",
            "euler = \"intrinsic XXZ\"",
            "XXZ",
        ),
        (
            "frame",
            "euler = \"intrinsic XYZ\"",
            "euler = \"sideways XYZ\"",
            "sideways",
        ),
        (
            "column",
            "\"measurement_rz\"]",
            "\"measurement_rw\"]",
            "measurement_rw",
        ),
        (
            "decimal",
            "delimiter = \";\"",
            "delimiter = \",\"",
            "decimal",
        ),
        (
            "angles",
            "angles = \"euler\"\neuler = \"intrinsic XYZ\"",
            "angles = \"gimbal\"\neuler = \"intrinsic XYZ\"",
            "gimbal",
        ),
        (
            "unit",
            "position_unit = \"mm\"",
            "position_unit = \"inch\"",
            "inch",
        ),
        ("key", "id_prefix =", "id_prefixx =", "id_prefixx"),
    ] {
        let f = write(&d, &format!("{name}.toml"), &prof.replacen(from, to, 1));
        let e = fails(
            &d,
            &["import", "--profile", &f, "--input", &input, "--out", name],
        );
        assert!(e.contains(expect), "{name}: {e}");
        assert!(
            !d.join(name).join("measurements.csv").exists(),
            "{name}: nothing written"
        );
    }
    // a 6-D pose file given to a robot that declares one reflector point
    ok(
        &d,
        &[
            "import",
            "--profile",
            &ex.join("profile.toml").display().to_string(),
            "--input",
            &input,
            "--out",
            "D",
            "--robot",
            &ex.join("robot.urdf").display().to_string(),
        ],
    );
    let f = one_reflector_ur10(&d);
    let e = fails(
        &d,
        &[
            "identify",
            "--robot",
            &f,
            "--measurements",
            "D/measurements.csv",
            "--out",
            "p.toml",
        ],
    );
    assert!(
        e.contains("declares measurement kind 'position'") && e.contains("measurements.csv"),
        "{e}"
    );
}

/// The experiment on a robot the paper's grids do not fit (the built-in 6R
/// arm): refused with the flag that gives plans of one's own, then run on
/// plans the arm reaches, where three loops take the verification error from
/// millimetres to micrometres. And on the paper robot, its own verification
/// layers given as a file change nothing of the JSON.
#[test]
fn the_experiment_runs_on_a_serial_arm_with_plans_of_its_own() {
    let d = tempdir("experiment-6r");
    let args = |s: &str| -> Vec<String> { s.split(' ').map(String::from).collect() };
    let run = |s: &str, good: bool| {
        let a = args(s);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        if good {
            ok(&d, &a)
        } else {
            fails(&d, &a)
        }
    };
    let json = |s: &str| -> serde_json::Value { serde_json::from_str(&run(s, true)).unwrap() };
    let err = run("experiment --robot 6r --out e", false);
    assert!(
        err.contains("--id-poses: none given") && err.contains("out of this robot's reach"),
        "{err}"
    );
    run("plan --robot 6r --tilt 20 --size 300 --out id.csv", true);
    let err = run("experiment --robot 6r --id-poses id.csv --out e", false);
    assert!(err.contains("--ver-poses: none given"), "{err}");
    assert!(!d.join("e").exists(), "nothing written on a refusal");
    run(
        "plan --robot 6r --layers 30,-30 --size 300 --out ver.csv",
        true,
    );
    let j = json("experiment --robot 6r --id-poses id.csv --ver-poses ver.csv --out e --json");
    let (before, after) = (
        j["before"]["pos_max_mm"].as_f64().unwrap(),
        j["after"]["pos_max_mm"].as_f64().unwrap(),
    );
    assert!(
        before > 1.0 && after < 0.01,
        "before {before} mm, after {after} mm"
    );
    assert_eq!(
        j["before_layers"].as_object().unwrap().len(),
        2,
        "the file's two layers"
    );
    assert!(
        j["checks"].get("paper").is_none(),
        "the paper's layers are out of reach"
    );
    assert_eq!(
        j["checks"]["own"]["pos_max_mm"], j["after"]["pos_max_mm"],
        "check set own"
    );
    assert!(!j["pose_study"].as_array().unwrap().is_empty());
    // compare-methods takes the same plans (and refuses the paper's the same way)
    let err = run("compare-methods --robot 6r --seeds 1", false);
    assert!(err.contains("--id-poses: none given"), "{err}");
    let table = run(
        "compare-methods --robot 6r --seeds 1 --id-poses id.csv --ver-poses ver.csv",
        true,
    );
    let loops = run(
        "compare-methods --robot 6r --seeds 1 --loops 1 --methods map --id-poses id.csv --ver-poses ver.csv",
        true,
    );
    assert!(
        loops.contains("own") && loops.contains("108 poses of one's own"),
        "{loops}"
    );
    assert!(table.contains("108 identification poses") && table.contains("72 verification poses"));
    let html = std::fs::read_to_string(d.join("e/report.html")).unwrap();
    assert!(
        html.contains("72 poses of one's own")
            && html.contains("Identification plan: 108 poses of one's own")
            && html.contains("--id-poses id.csv --ver-poses ver.csv")
    );

    // the paper robot: its default verification plan, written by `plan`, as a file
    run("plan --layers 30,-30 --out paper-ver.csv", true);
    let base = json("experiment --out p1 --json --no-pose-study");
    let mut own = json("experiment --ver-poses paper-ver.csv --out p2 --json --no-pose-study");
    // the file keeps the poses to its printed digits: equal to 1e-9; its
    // set `own` is the paper's layers again
    let own_set = own["checks"]
        .as_object_mut()
        .unwrap()
        .remove("own")
        .unwrap();
    assert_close(&own_set, &own["checks"]["paper"], "own");
    for key in ["before", "after", "loops", "checks", "identified"] {
        assert_close(&base[key], &own[key], key);
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Two JSON values of the same shape whose numbers agree to 1e-9 (relative, or absolute below 1).
fn assert_close(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                "{at}: {x} against {y}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (k, (u, v)) in x.iter().zip(y).enumerate() {
                assert_close(u, v, &format!("{at}[{k}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{at}"
            );
            for (k, u) in x {
                assert_close(u, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

/// Broken verification files of one's own are refused by file and line or
/// by the flag and pose, and an existing report is not overwritten by a
/// refused run.
#[test]
fn broken_verification_poses_are_refused_by_name_and_nothing_is_overwritten() {
    let d = tempdir("ver-poses-bad");
    let head = "pose,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n";
    let row = "a,0,0,30,0,0,0\n";
    let cases = [
        ("empty.csv", head.to_string(), "empty.csv: no data rows"),
        (
            "dup.csv",
            format!("{head}{row}{row}"),
            "dup.csv:3: column 'pose': duplicate pose 'a'",
        ),
        ("nan.csv", format!("{head}a,NaN,0,30,0,0,0\n"), "nan.csv:2"),
        ("cut.csv", format!("{head}a,0,0\n"), "cut.csv:2"),
        (
            "far.csv",
            format!("{head}far,2000,0,0,0,0,0\n"),
            "--ver-poses: pose 'far' is unreachable",
        ),
    ];
    // a report from an earlier run, which a refused run must keep
    ok(&d, &["experiment", "--out", "e", "--no-pose-study"]);
    let report = std::fs::read(d.join("e/report.html")).unwrap();
    for (name, text, want) in cases {
        write(&d, name, &text);
        for cmd in ["experiment", "compare-methods"] {
            let mut args = vec![cmd, "--ver-poses", name];
            if cmd == "experiment" {
                args.extend(["--out", "e", "--force", "--no-pose-study"]);
            } else {
                args.extend(["--seeds", "1"]);
            }
            let err = fails(&d, &args);
            assert!(err.contains(want), "{cmd} {name}: {err}");
        }
    }
    let err = fails(
        &d,
        &["experiment", "--ver-poses", "missing.csv", "--out", "e"],
    );
    assert!(err.contains("missing.csv"), "{err}");
    assert_eq!(std::fs::read(d.join("e/report.html")).unwrap(), report);
    let _ = std::fs::remove_dir_all(&d);
}

/// One meaning of a poses file's rotation vectors (from the robot's
/// reference orientation, docs/formats.md) for plan, ik, compensate and
/// evaluate on an arm whose reference orientation is not the identity (the
/// built-in UR10, Rx(90°) at home): with zero source errors the compensated
/// commands are the nominal IK's and reach every planned orientation. The
/// plan's first pose is out of Newton's reach from the stretched home (a
/// singular configuration): ik starts it from the closed form. An import
/// with goal poses needs the robot whose reference orientation they are
/// written from. The virtual tracker refuses a robot without reflectors.
#[test]
fn poses_files_mean_one_orientation_to_plan_ik_compensate_and_evaluate() {
    let d = tempdir("orientation");
    ok(
        &d,
        &[
            "truth",
            "--robot",
            "ur10",
            "--seed",
            "1",
            "--scale",
            "0",
            "--out",
            "zero.toml",
        ],
    );
    util::small_ur10_plan(&d, "p.csv", "i.csv");
    ok(
        &d,
        &[
            "compensate",
            "--robot",
            "ur10",
            "--params",
            "zero.toml",
            "--poses",
            "p.csv",
            "--out",
            "c.csv",
        ],
    );
    // the virtual tracker measures reflectors, which this description has none of
    let e = fails(
        &d,
        &[
            "simulate",
            "--robot",
            "ur10",
            "--truth",
            "zero.toml",
            "--commands",
            "i.csv",
            "--out",
            "m.csv",
        ],
    );
    assert!(e.contains("6-D poses") && e.contains("points"), "{e}");
    assert!(!d.join("m.csv").exists());
    // the virtual experiment measures full poses: a one-reflector arm is told so
    let point = one_reflector_ur10(&d);
    for cmd in [
        &["experiment", "--out", "x"][..],
        &["compare-methods", "--seeds", "1"][..],
    ] {
        let e = fails(&d, &[cmd, &["--robot", &point][..]].concat());
        assert!(
            e.contains("full poses") && e.contains("1 reflector position"),
            "{cmd:?}: {e}"
        );
    }
    assert!(!d.join("x").exists());
    // evaluate and diagnose read the built-in robots' reflector files: told what to run
    for cmd in [&["evaluate", "--poses", "p.csv"][..], &["diagnose"][..]] {
        let args = [cmd, &["--robot", "ur10", "--measurements", "i.csv"][..]].concat();
        let e = fails(&d, &args);
        assert!(
            e.contains("kinecal predict") && e.contains("'ur10'"),
            "{cmd:?}: {e}"
        );
    }
    let model = kinecal::load_robot("ur10").unwrap();
    let read = |f: &str| kinecal::io::read_commands(&model, &d.join(f)).unwrap();
    let (ik, comp) = (read("i.csv"), read("c.csv"));
    assert_eq!(ik.len(), 4);
    for (a, b) in ik.iter().zip(&comp) {
        assert_eq!(a.id, b.id);
        for (x, y) in a.commands.iter().zip(&b.commands) {
            assert!((x - y).abs() < 1e-6, "{}: ik {x} vs compensated {y}", a.id);
        }
    }
    // the nominal forward kinematics of the compensated commands is the target
    let targets = kinecal::io::read_poses(&d.join("p.csv"), &model.reference_pose()).unwrap();
    let nominal = kinecal::kinematics::Geometry::nominal(&model);
    for (t, c) in targets.iter().zip(&comp) {
        let s = kinecal::kinematics::forward_kinematics(&nominal, &c.commands, None).unwrap();
        let e = kinecal::kinematics::pose_error(&s.measurement, &t.pose);
        assert!(
            e.fixed_rows::<3>(0).norm() < 1e-6 && e.fixed_rows::<3>(3).norm() < 1e-9,
            "{}: {e}",
            t.id
        );
    }
    // an import that writes goal poses without the robot they are relative to
    let input = example()
        .join("data/Series_D/measurements_iso_cubes.csv")
        .display()
        .to_string();
    let profile = example().join("profile.toml").display().to_string();
    let import = |extra: &[&str]| {
        let base = [
            "import",
            "--profile",
            &profile,
            "--input",
            &input,
            "--out",
            "D",
        ];
        fails(&d, &[&base[..], extra].concat())
    };
    let e = import(&[]);
    assert!(e.contains("--robot") && e.contains("[goal]"), "{e}");
    assert!(!d.join("D").exists(), "nothing written: {e}");
    // nor with a robot that is not the one measured
    let e = import(&["--robot", "paper"]);
    assert!(
        e.contains("--robot paper") && e.contains("shoulder_pan"),
        "{e}"
    );
    assert!(!d.join("D").exists(), "nothing written: {e}");
    // above the stretched home the arm does not reach: said so, not a joint limit
    ok(
        &d,
        &[
            "plan", "--robot", "ur10", "--layers", "50", "--grid", "2", "--size", "100", "--out",
            "high.csv",
        ],
    );
    let e = fails(
        &d,
        &[
            "ik", "--robot", "ur10", "--poses", "high.csv", "--out", "h.csv",
        ],
    );
    assert!(e.contains("out of the arm's reach"), "{e}");
}

//! The real binary, end to end on files it writes itself: plan -> ik ->
//! truth -> simulate -> evaluate -> identify -> diagnose, and its refusals.

mod util;

use util::{fails, ok, simulate_plan, simulated_grid, tempdir};

#[test]
fn a_rehearsed_calibration_from_files() {
    let d = tempdir("flow");
    ok(&d, &["plan", "--out", "poses.csv"]);
    ok(&d, &["plan", "--layers", "30,-30", "--out", "verify.csv"]);
    ok(&d, &["ik", "--poses", "poses.csv", "--out", "cmd.csv"]);
    ok(&d, &["ik", "--poses", "verify.csv", "--out", "vcmd.csv"]);
    ok(&d, &["truth", "--seed", "3", "--out", "truth.toml"]);
    // same arguments, same bytes
    for out in ["m.csv", "m2.csv"] {
        ok(
            &d,
            &[
                "simulate",
                "--truth",
                "truth.toml",
                "--commands",
                "cmd.csv",
                "--seed",
                "2",
                "--out",
                out,
            ],
        );
    }
    assert_eq!(
        std::fs::read(d.join("m.csv")).unwrap(),
        std::fs::read(d.join("m2.csv")).unwrap()
    );
    let ev: serde_json::Value = serde_json::from_str(&ok(
        &d,
        &[
            "evaluate",
            "--measurements",
            "m.csv",
            "--poses",
            "poses.csv",
            "--json",
        ],
    ))
    .unwrap();
    assert_eq!(ev["all"]["poses"], 108);
    assert!(ev["layers"]["60"]["pos_max_mm"].as_f64().unwrap() > 0.5);
    ok(
        &d,
        &[
            "identify",
            "--measurements",
            "m.csv",
            "--out",
            "params.toml",
        ],
    );
    let params = std::fs::read_to_string(d.join("params.toml")).unwrap();
    // map (the default) estimates every source error, each with its posterior standard error
    assert!(params.contains("[standard_errors]"));
    ok(
        &d,
        &[
            "identify",
            "--method",
            "lm",
            "--measurements",
            "m.csv",
            "--out",
            "params-lm.toml",
        ],
    );
    let params_lm = std::fs::read_to_string(d.join("params-lm.toml")).unwrap();
    assert!(params_lm.contains("[standard_errors]") && params_lm.contains("unidentifiable = [\""));
    // the identified model predicts the virtual robot on the held-out layers
    let before: serde_json::Value = serde_json::from_str(&ok(
        &d,
        &[
            "evaluate",
            "--truth",
            "truth.toml",
            "--commands",
            "vcmd.csv",
            "--poses",
            "verify.csv",
            "--json",
        ],
    ))
    .unwrap();
    assert!(before["all"]["pos_max_mm"].as_f64().unwrap() > 1.0);
    // compensated commands bring the virtual robot to the held-out poses
    ok(
        &d,
        &[
            "compensate",
            "--params",
            "params.toml",
            "--poses",
            "verify.csv",
            "--out",
            "vcomp.csv",
        ],
    );
    let after: serde_json::Value = serde_json::from_str(&ok(
        &d,
        &[
            "evaluate",
            "--truth",
            "truth.toml",
            "--commands",
            "vcomp.csv",
            "--poses",
            "verify.csv",
            "--json",
        ],
    ))
    .unwrap();
    assert!(
        after["all"]["pos_max_mm"].as_f64().unwrap() < 0.1,
        "{after}"
    );
    // a pose out of reach: named, the others written
    std::fs::write(
        d.join("far.csv"),
        "pose,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\nnear,0,0,0,0,0,0\nfar,0,0,3000,0,0,0\n",
    )
    .unwrap();
    let e = fails(
        &d,
        &[
            "compensate",
            "--params",
            "params.toml",
            "--poses",
            "far.csv",
            "--out",
            "farc.csv",
        ],
    );
    // the unreachable pose is named, the reachable one still written, no partial file left
    assert!(e.contains("'far'") && e.contains("1 of 2 poses"), "{e}");
    let written = std::fs::read_to_string(d.join("farc.csv")).unwrap();
    assert!(
        written.contains("\nnear,") && !written.contains("far,"),
        "{written}"
    );
    assert!(!d.join("farc.csv.kinecal-partial").exists());
    // the paper's plane method as an option: exactly singular on the nominal
    // robot's middle layer (the tool plane through the origin of {R_w}), named
    ok(
        &d,
        &[
            "truth",
            "--seed",
            "1",
            "--scale",
            "0",
            "--out",
            "nominal.toml",
        ],
    );
    let quiet = [
        "--tracker-sigma",
        "0",
        "--joint-noise",
        "0,0",
        "--reps",
        "1",
    ];
    let mut args = vec![
        "simulate",
        "--truth",
        "nominal.toml",
        "--commands",
        "cmd.csv",
        "--out",
        "m0.csv",
    ];
    args.extend(quiet);
    ok(&d, &args);
    let e = fails(
        &d,
        &[
            "evaluate",
            "--measurements",
            "m0.csv",
            "--poses",
            "poses.csv",
            "--full-pose",
            "plane",
        ],
    );
    assert!(e.contains("z+0_") && e.contains("singular"), "{e}");
    // off that layer it agrees with registration
    let mut args = vec![
        "simulate",
        "--truth",
        "truth.toml",
        "--commands",
        "vcmd.csv",
        "--out",
        "mv.csv",
    ];
    args.extend(quiet);
    ok(&d, &args);
    let by = |how: &str| -> f64 {
        let v: serde_json::Value = serde_json::from_str(&ok(
            &d,
            &[
                "evaluate",
                "--measurements",
                "mv.csv",
                "--poses",
                "verify.csv",
                "--full-pose",
                how,
                "--json",
            ],
        ))
        .unwrap();
        v["all"]["pos_max_mm"].as_f64().unwrap()
    };
    assert!((by("plane") - by("registration")).abs() < 1e-5);
    let diag = ok(&d, &["diagnose", "--measurements", "m.csv"]);
    assert!(diag.contains("Table 3") && diag.contains("Table 4"));
    // never overwrite without --force
    let e = fails(&d, &["plan", "--out", "poses.csv"]);
    assert!(e.contains("--force"), "{e}");
    let e = fails(
        &d,
        &[
            "identify",
            "--measurements",
            "m.csv",
            "--out",
            "params.toml",
        ],
    );
    assert!(e.contains("--force"), "{e}");
    ok(&d, &["plan", "--out", "poses.csv", "--force"]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn model_json_has_the_figures() {
    let d = tempdir("model");
    let v: serde_json::Value =
        serde_json::from_str(&ok(&d, &["model", "--robot", "6r", "--json"])).unwrap();
    assert_eq!(v["irreducible"], 30);
    assert_eq!(v["parameters"], 48);
    assert!(v["fd_max_rel_dev"].as_f64().unwrap() < 1e-6);
    for key in ["robot", "irreducible_names", "per_limb", "singular_values"] {
        assert!(v.get(key).is_some(), "{key}");
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn identification_on_poor_data_refuses_and_writes_nothing() {
    let d = tempdir("poor");
    // six poses on one layer, all close together
    ok(
        &d,
        &[
            "plan",
            "--layers",
            "0",
            "--grid",
            "2",
            "--size",
            "20",
            "--out",
            "poses.csv",
        ],
    );
    simulate_plan(&d, "1");
    let e = fails(
        &d,
        &[
            "identify",
            "--measurements",
            "m.csv",
            "--out",
            "params.toml",
        ],
    );
    assert!(e.contains("not identifiable from this data"), "{e}");
    assert!(!d.join("params.toml").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_command_line_values_are_refused() {
    let d = tempdir("args");
    ok(&d, &["plan", "--out", "poses.csv"]);
    ok(&d, &["ik", "--poses", "poses.csv", "--out", "cmd.csv"]);
    ok(&d, &["truth", "--seed", "1", "--out", "truth.toml"]);
    let e = fails(
        &d,
        &[
            "simulate",
            "--truth",
            "truth.toml",
            "--commands",
            "cmd.csv",
            "--lost-rate",
            "2",
            "--out",
            "m.csv",
        ],
    );
    assert!(e.contains("--lost-rate"), "{e}");
    // seeds that would wrap around when runs add to them, or repeat
    let e = fails(
        &d,
        &[
            "truth",
            "--seed",
            "18446744073709551615",
            "--out",
            "t2.toml",
        ],
    );
    assert!(e.contains("--seed") && e.contains("281474976710656"), "{e}");
    for (seeds, want) in [("1,1", "given twice"), ("3-1", "runs upwards")] {
        let e = fails(&d, &["compare-methods", "--seeds", seeds]);
        assert!(e.contains(want), "{seeds}: {e}");
    }
    let e = fails(
        &d,
        &[
            "simulate",
            "--truth",
            "truth.toml",
            "--commands",
            "cmd.csv",
            "--joint-noise",
            "x",
            "--out",
            "m.csv",
        ],
    );
    assert!(e.contains("--joint-noise"), "{e}");
    let e = fails(&d, &["ik", "--poses", "missing.csv", "--out", "c2.csv"]);
    assert!(e.contains("missing.csv"), "{e}");
    let e = fails(&d, &["model", "--robot", "nosuch"]);
    assert!(e.contains("nosuch"), "{e}");
    std::fs::write(
        d.join("far.csv"),
        "pose,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\nfar,0,0,3000,0,0,0\n",
    )
    .unwrap();
    let e = fails(&d, &["ik", "--poses", "far.csv", "--out", "c3.csv"]);
    assert!(e.contains("'far'") && e.contains("unreachable"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_serial_arm_is_identified_from_a_tilted_plan() {
    let d = tempdir("six");
    ok(
        &d,
        &[
            "plan", "--robot", "6r", "--layers", "50,0,-50", "--grid", "4", "--size", "200",
            "--tilt", "20", "--out", "p.csv",
        ],
    );
    ok(
        &d,
        &["ik", "--robot", "6r", "--poses", "p.csv", "--out", "c.csv"],
    );
    ok(
        &d,
        &["truth", "--robot", "6r", "--seed", "1", "--out", "t.toml"],
    );
    ok(
        &d,
        &[
            "simulate",
            "--robot",
            "6r",
            "--truth",
            "t.toml",
            "--commands",
            "c.csv",
            "--out",
            "m.csv",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&ok(
        &d,
        &[
            "identify",
            "--robot",
            "6r",
            "--measurements",
            "m.csv",
            "--out",
            "p.toml",
            "--json",
        ],
    ))
    .unwrap();
    assert_eq!(v["irreducible"], 30);
    // the same grid at one orientation cannot tell the wrist's parameters apart
    ok(
        &d,
        &[
            "plan", "--robot", "6r", "--layers", "50,0,-50", "--grid", "4", "--size", "200",
            "--out", "flat.csv",
        ],
    );
    ok(
        &d,
        &[
            "ik", "--robot", "6r", "--poses", "flat.csv", "--out", "fc.csv",
        ],
    );
    ok(
        &d,
        &[
            "simulate",
            "--robot",
            "6r",
            "--truth",
            "t.toml",
            "--commands",
            "fc.csv",
            "--out",
            "fm.csv",
        ],
    );
    let e = fails(
        &d,
        &[
            "identify",
            "--robot",
            "6r",
            "--measurements",
            "fm.csv",
            "--out",
            "fp.toml",
        ],
    );
    assert!(e.contains("22 of the 30"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_choice_flags_are_refused_by_name() {
    let d = tempdir("choices");
    simulated_grid(&d, "1");
    let cases: [(&[&str], &str); 7] = [
        (&["plan", "--tilt", "95", "--out", "p2.csv"], "--tilt"),
        (
            &[
                "identify",
                "--measurements",
                "m.csv",
                "--method",
                "magic",
                "--out",
                "x.toml",
            ],
            "--method",
        ),
        (
            &[
                "identify",
                "--measurements",
                "m.csv",
                "--full-pose",
                "guess",
                "--out",
                "x.toml",
            ],
            "--full-pose",
        ),
        (
            &[
                "identify",
                "--measurements",
                "m.csv",
                "--pca-scaling",
                "odd",
                "--out",
                "x.toml",
            ],
            "--pca-scaling",
        ),
        (
            &["diagnose", "--poses", "poses.csv", "--scaling", "odd"],
            "--scaling",
        ),
        (
            &[
                "evaluate",
                "--measurements",
                "m.csv",
                "--poses",
                "poses.csv",
                "--full-pose",
                "guess",
            ],
            "--full-pose",
        ),
        (
            &["experiment", "--method", "magic", "--out", "e"],
            "--method",
        ),
    ];
    for (args, flag) in cases {
        let e = fails(&d, args);
        assert!(e.contains(flag), "{args:?}: {e}");
    }
    assert!(!d.join("x.toml").exists() && !d.join("p2.csv").exists() && !d.join("e").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

/// A flag of the other identification path (the serial arms' on the paper
/// robot, the paper robot's on a serial arm) is refused by name, not
/// ignored or taken as a switch of estimator; an explicit --pca-drop beyond
/// the flagged parameters is refused, not clamped; nothing is written.
#[test]
fn flags_of_the_other_identification_path_are_refused_by_name() {
    let d = tempdir("pathflags");
    simulated_grid(&d, "3");
    let id = |extra: &[&str]| {
        let mut a = vec!["identify", "--measurements", "m.csv", "--out", "p.toml"];
        a.extend_from_slice(extra);
        fails(&d, &a)
    };
    for (extra, flag) in [
        (&["--cross-validate", "4"][..], "--cross-validate"),
        (&["--train-subset", "5"][..], "--train-subset"),
        (&["--use-std"][..], "--use-std"),
        (&["--rot-weight", "10"][..], "--rot-weight"),
        (&["--compliance", "2"][..], "--compliance"),
    ] {
        let e = id(extra);
        assert!(
            e.contains(flag) && e.contains("not for robot 'paper'"),
            "{flag}: {e}"
        );
    }
    let e = id(&["--method", "stepwise-pca", "--pca-drop", "1000"]);
    assert!(e.contains("--pca-drop") && e.contains("at most"), "{e}");
    assert!(!d.join("p.toml").exists());
    // and the serial compensator's flags on the paper robot
    ok(
        &d,
        &["identify", "--measurements", "m.csv", "--out", "p.toml"],
    );
    for (extra, flag) in [
        (&["--in-base"][..], "--in-base"),
        (&["--seed-commands", "cmd.csv"][..], "--seed-commands"),
        (&["--accept-mm", "2"][..], "--accept-mm"),
    ] {
        let e = fails(
            &d,
            &[
                &[
                    "compensate",
                    "--params",
                    "p.toml",
                    "--poses",
                    "poses.csv",
                    "--out",
                    "c.csv",
                ][..],
                extra,
            ]
            .concat(),
        );
        assert!(
            e.contains(flag) && e.contains("not for robot 'paper'"),
            "{flag}: {e}"
        );
    }
    assert!(!d.join("c.csv").exists());
    // the paper robot's flags on a serial arm
    ok(
        &d,
        &[
            "truth", "--robot", "ur10", "--seed", "1", "--out", "ut.toml",
        ],
    );
    util::small_ur10_plan(&d, "up.csv", "uc.csv");
    for extra in [
        &["--robust"][..],
        &["--covariance", "c.csv"][..],
        &["--initial", "ut.toml"][..],
        &["--iterations", "3"][..],
    ] {
        let e = fails(
            &d,
            &[
                &[
                    "identify",
                    "--robot",
                    "ur10",
                    "--measurements",
                    "uc.csv",
                    "--out",
                    "u.toml",
                ][..],
                extra,
            ]
            .concat(),
        );
        assert!(
            e.contains(extra[0]) && e.contains("not for robot"),
            "{extra:?}: {e}"
        );
    }
    assert!(!d.join("u.toml").exists() && !d.join("c.csv").exists());
}

/// Two reflectors of the paper's mirror-symmetric tool swapped on one pose
/// register with no residual but half a turn off: refused naming the pose,
/// not fitted (it gave a calibration worse than none with exit 0).
#[test]
fn a_half_turn_from_swapped_reflectors_is_refused_by_pose() {
    let d = tempdir("swap");
    simulated_grid(&d, "3");
    let text = std::fs::read_to_string(d.join("m.csv")).unwrap();
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |c: &str| head.iter().position(|h| *h == c).unwrap();
    let victim = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .to_string();
    let swapped: String = text
        .lines()
        .map(|l| {
            let mut f: Vec<&str> = l.split(',').collect();
            if f[0] == victim {
                for a in ["x", "y", "z"] {
                    f.swap(col(&format!("m2{a}_mm")), col(&format!("m3{a}_mm")));
                }
            }
            f.join(",") + "\n"
        })
        .collect();
    std::fs::write(d.join("sw.csv"), swapped).unwrap();
    let e = fails(
        &d,
        &["identify", "--measurements", "sw.csv", "--out", "p.toml"],
    );
    assert!(
        e.contains(&format!("pose '{victim}'")) && e.contains("swapped reflectors"),
        "{e}"
    );
    assert!(!d.join("p.toml").exists());
}

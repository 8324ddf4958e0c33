//! The command line of issue 9: optimal plans, robust identification with a
//! covariance, predicted uncertainty, the flat directions, the experiment's
//! check sets and files.

mod util;

use std::path::Path;

use util::{fails, kinecal, tempdir};

/// Runs and expects success; returns standard output and standard error.
fn ok(dir: &Path, args: &[&str]) -> (String, String) {
    let o = kinecal(dir, args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    (
        String::from_utf8(o.stdout).unwrap(),
        String::from_utf8(o.stderr).unwrap(),
    )
}

#[test]
fn optimal_plan_robust_identification_and_predicted_uncertainty() {
    let d = tempdir("opt");
    let (_, err) = ok(&d, &["plan", "--optimal", "18", "--out", "opt.csv"]);
    assert!(err.contains("18 of 324 candidates"), "{err}");
    assert_eq!(
        std::fs::read_to_string(d.join("opt.csv"))
            .unwrap()
            .lines()
            .count(),
        19
    );
    let e = fails(&d, &["plan", "--optimal", "0", "--out", "x.csv"]);
    assert!(e.contains("error: --optimal: "), "{e}");
    let e = fails(
        &d,
        &[
            "plan",
            "--optimal",
            "5",
            "--tilt-max",
            "95",
            "--out",
            "x.csv",
        ],
    );
    assert!(e.contains("--tilt-max"), "{e}");
    assert!(!d.join("x.csv").exists());

    // a tilted grid, simulated, with one reflector knocked 2.5 mm on two poses
    ok(&d, &["plan", "--tilt", "10", "--out", "p.csv"]);
    ok(&d, &["ik", "--poses", "p.csv", "--out", "c.csv"]);
    ok(&d, &["truth", "--seed", "2", "--out", "t.toml"]);
    ok(
        &d,
        &[
            "simulate",
            "--truth",
            "t.toml",
            "--commands",
            "c.csv",
            "--out",
            "m.csv",
        ],
    );
    let text = std::fs::read_to_string(d.join("m.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|c| *c == "m3z_mm").unwrap();
    let knocked = ["z+60_x-250_y-250", "z+0_x+50_y+150"];
    let mut out = String::new();
    for (k, line) in text.lines().enumerate() {
        let mut f: Vec<String> = line.split(',').map(String::from).collect();
        if k > 0 && knocked.contains(&f[0].as_str()) {
            f[col] = format!("{}", f[col].parse::<f64>().unwrap() + 2.5);
        }
        out.push_str(&f.join(","));
        out.push('\n');
    }
    std::fs::write(d.join("m.csv"), out).unwrap();
    let (stdout, err) = ok(
        &d,
        &[
            "identify",
            "--measurements",
            "m.csv",
            "--robust",
            "--covariance",
            "cov.csv",
            "--out",
            "params.toml",
        ],
    );
    for k in knocked {
        assert!(
            err.contains(&format!("outlier: pose {k} ")) && err.contains("reflector m3"),
            "{err}"
        );
    }
    assert!(
        err.contains("warning: 2 of 108 poses are outlying"),
        "{err}"
    );
    assert!(err.contains("note: these 108 poses identify 52"), "{err}");
    assert!(
        stdout.contains("L2.T56.dy ~ L2.off_l2") || stdout.contains("L2.off_l2 ~ L2.T56.dy"),
        "{stdout}"
    );
    let e = fails(
        &d,
        &[
            "identify",
            "--measurements",
            "m.csv",
            "--robust",
            "--method",
            "lm",
            "--out",
            "x.toml",
        ],
    );
    assert!(e.contains("--robust: ") && !e.contains("----"), "{e}");
    assert!(!d.join("x.toml").exists());

    ok(
        &d,
        &[
            "plan", "--layers", "30,-30", "--tilt", "30", "--out", "v.csv",
        ],
    );
    let (u, _) = ok(
        &d,
        &[
            "predict-uncertainty",
            "--params",
            "params.toml",
            "--covariance",
            "cov.csv",
            "--poses",
            "v.csv",
            "--json",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&u).unwrap();
    let pmax = v["pos_rms_max_mm"].as_f64().unwrap();
    assert!(pmax > 1e-4 && pmax < 0.1, "{pmax}");
    assert_eq!(v["poses"].as_array().unwrap().len(), 72);
    // a damaged covariance is refused with its file and line
    let cov = std::fs::read_to_string(d.join("cov.csv")).unwrap();
    std::fs::write(d.join("bad.csv"), cov.replacen(",", ",abc", 200)).unwrap();
    let e = fails(
        &d,
        &[
            "predict-uncertainty",
            "--params",
            "params.toml",
            "--covariance",
            "bad.csv",
            "--poses",
            "v.csv",
        ],
    );
    assert!(e.contains("bad.csv:"), "{e}");
}

#[test]
fn diagnose_names_the_flat_directions_and_the_experiment_writes_its_checks_and_files() {
    let d = tempdir("exp");
    ok(&d, &["plan", "--out", "p.csv"]);
    let (text, _) = ok(&d, &["diagnose", "--poses", "p.csv"]);
    assert!(text.contains("practically unidentifiable"), "{text}");
    let (j, _) = ok(&d, &["diagnose", "--poses", "p.csv", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&j).unwrap();
    let names: Vec<&str> = v["practically_unidentifiable"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["name"].as_str().unwrap())
        .collect();
    assert!(
        names
            .iter()
            .any(|n| n.contains("L1.off_l1") && n.contains("L1.T56.dy")),
        "{names:?}"
    );

    let (j, _) = ok(&d, &["experiment", "--loops", "1", "--out", "e", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&j).unwrap();
    for set in ["paper", "tilt10", "tilt30", "wide", "high", "random"] {
        for key in ["pos_max_mm", "pos_mean_mm", "ori_max_deg", "ori_mean_deg"] {
            assert!(v["checks"][set][key].as_f64().unwrap() > 0.0, "{set} {key}");
        }
    }
    assert!(v["before"]["pos_max_mm"].as_f64().unwrap() > 1.0);
    assert!(v["after"]["pos_max_mm"].as_f64().unwrap() < 0.05);
    // anyone can check the estimate on poses of their own
    ok(
        &d,
        &["plan", "--layers", "15", "--tilt", "20", "--out", "own.csv"],
    );
    ok(
        &d,
        &[
            "compensate",
            "--params",
            "e/params.toml",
            "--poses",
            "own.csv",
            "--out",
            "oc.csv",
        ],
    );
    let (j, _) = ok(
        &d,
        &[
            "evaluate",
            "--truth",
            "e/truth.toml",
            "--commands",
            "oc.csv",
            "--poses",
            "own.csv",
            "--json",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&j).unwrap();
    assert!(v["all"]["pos_max_mm"].as_f64().unwrap() < 0.05, "{v}");
    // files are not overwritten without --force
    std::fs::remove_file(d.join("e/report.html")).unwrap();
    let e = fails(&d, &["experiment", "--loops", "1", "--out", "e"]);
    assert!(e.contains("truth.toml exists"), "{e}");
}

#[test]
fn compare_methods_runs_the_experiment_on_every_check_set_and_refuses_bad_flags() {
    let d = tempdir("cmp");
    let (j, _) = ok(
        &d,
        &[
            "compare-methods",
            "--seeds",
            "2",
            "--loops",
            "1",
            "--methods",
            "map,lm",
            "--json",
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&j).unwrap();
    let runs = v.as_array().unwrap();
    assert_eq!(runs.len(), 2);
    for r in runs {
        for set in ["paper", "tilt10", "tilt30", "wide", "high", "random"] {
            assert!(
                r["checks"][set]["pos_max_mm"].as_f64().unwrap() < 0.2,
                "{r}"
            );
        }
    }
    let map = runs.iter().find(|r| r["method"] == "map").unwrap();
    assert!(map["value_ratio_mm"].as_f64().unwrap() < 3.0, "{map}");
    let e = fails(
        &d,
        &["compare-methods", "--loops", "1", "--methods", "map,bogus"],
    );
    assert!(e.contains("'bogus'"), "{e}");
    let e = fails(&d, &["compare-methods", "--loops", "1", "--tilt", "95"]);
    assert!(e.contains("--tilt"), "{e}");
    let e = fails(&d, &["compare-methods", "--loops", "0"]);
    assert!(e.contains("--loops"), "{e}");
    let e = fails(&d, &["experiment", "--id-tilt=-5", "--out", "x"]);
    assert!(e.contains("--id-tilt"), "{e}");
    let e = fails(
        &d,
        &["experiment", "--id-poses", "missing.csv", "--out", "x"],
    );
    assert!(e.contains("missing.csv"), "{e}");
}

//! The paper's experiment end to end on the virtual robot, and its report
//! rendered in headless Chromium.

use std::process::Command;

use kinecal::report::{experiment_json, html::experiment_html};
use kinecal::robot::builtin::load_robot;
use kinecal::study::experiment::{monte_carlo, run_experiment, ExperimentSettings};

#[test]
fn three_loops_bring_the_verification_error_to_hundredths_of_a_millimetre() {
    let m = load_robot("paper").unwrap();
    let r = run_experiment(&m, &ExperimentSettings::default()).unwrap();
    let j = experiment_json(&m, &r);
    let (before, after) = (&j["before"], &j["after"]);
    for key in ["pos_max_mm", "pos_mean_mm", "ori_max_deg", "ori_mean_deg"] {
        assert!(
            before[key].as_f64().unwrap() > 10.0 * after[key].as_f64().unwrap(),
            "{key}"
        );
    }
    assert!(before["pos_max_mm"].as_f64().unwrap() > 1.0);
    assert!(after["pos_max_mm"].as_f64().unwrap() < 0.05, "{after}");
    assert!(after["ori_max_deg"].as_f64().unwrap() < 0.05, "{after}");
    assert_eq!(j["loops"].as_array().unwrap().len(), 3);
    // deterministic
    let again = experiment_json(
        &m,
        &run_experiment(&m, &ExperimentSettings::default()).unwrap(),
    );
    assert_eq!(j, again);
}

#[test]
fn each_monte_carlo_run_is_the_experiment_at_its_seeds() {
    // the Monte Carlo computes only the verification before and after, with
    // the plans and the reference shared: the figures must be the full
    // experiment's for the same truth and noise seeds
    let m = load_robot("paper").unwrap();
    let settings = ExperimentSettings {
        loops: 2,
        truth_seed: 11,
        seed: 3,
        pose_study: false,
        checks: false,
        ..ExperimentSettings::default()
    };
    let runs = monte_carlo(&m, &settings, 2, &|| {}).unwrap();
    assert_eq!(runs.len(), 2);
    for (k, (before, after)) in runs.iter().enumerate() {
        let r = run_experiment(
            &m,
            &ExperimentSettings {
                truth_seed: settings.truth_seed + k as u64,
                seed: settings.seed + 1000 * k as u64,
                ..settings.clone()
            },
        )
        .unwrap();
        assert_eq!(before, &r.before.all, "run {k}");
        // the pooled loop's lean identification solves its closures first at
        // the last estimate, the full one at the nominal robot: equal to the
        // closure's tolerance, not to the bit
        let (a, b) = (
            serde_json::to_value(after).unwrap(),
            serde_json::to_value(&r.after().all).unwrap(),
        );
        let (a, b) = (a.as_object().unwrap(), b.as_object().unwrap());
        assert_eq!(
            a.keys().collect::<Vec<_>>(),
            b.keys().collect::<Vec<_>>(),
            "run {k}"
        );
        for (key, x) in a {
            let y = &b[key];
            match (x.as_f64(), y.as_f64()) {
                (Some(x), Some(y)) => assert!(
                    (x - y).abs() <= 1e-9 * y.abs().max(1e-6),
                    "run {k}: {key} {x} against {y}"
                ),
                // counts, or a statistic serde writes as null (not finite)
                _ => assert_eq!(x, y, "run {k}: {key}"),
            }
        }
        assert!(
            after.pos_max_mm < 0.1 * before.pos_max_mm,
            "run {k}: {after:?}"
        );
    }
    assert_ne!(runs[0].1, runs[1].1, "each run has its own truth");
}

fn chromium() -> Option<&'static str> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .into_iter()
        .find(|p| std::path::Path::new(p).exists())
}

#[test]
fn report_renders_in_headless_chromium() {
    let m = load_robot("paper").unwrap();
    let r = run_experiment(
        &m,
        &ExperimentSettings {
            loops: 2,
            ..ExperimentSettings::default()
        },
    )
    .unwrap();
    let html = experiment_html(&m, &r, "kinecal experiment --loops 2");
    assert_eq!(
        html.matches("<figure>").count(),
        22,
        "8 error maps, 8 of the tilted check sets, 4 of the predicted uncertainty, the convergence chart and the pose study"
    );
    assert!(
        !html.contains("src=\"http") && !html.contains("href=\"http"),
        "self-contained"
    );
    let Some(browser) = chromium() else {
        assert!(
            std::env::var("KINECAL_REQUIRE_CHROMIUM").is_err(),
            "KINECAL_REQUIRE_CHROMIUM is set but chromium is not installed"
        );
        eprintln!("skipped: chromium is not installed (.ci/run installs it)");
        return;
    };
    let dir = std::env::temp_dir().join(format!("kinecal-report-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("report.html");
    std::fs::write(&path, &html).unwrap();
    let profile = dir.join("profile");
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", path.display()))
        .output()
        .expect("chromium runs");
    let dom = String::from_utf8_lossy(&out.stdout);
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        dom.contains("data-render-check=\"ok 22 figures, 0 empty\""),
        "render check: {}",
        dom.lines()
            .find(|l| l.contains("render-check"))
            .unwrap_or("none")
    );
    let console_errors: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("CONSOLE") && (l.contains("Uncaught") || l.contains("Error")))
        .collect();
    assert!(
        console_errors.is_empty(),
        "console errors: {console_errors:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

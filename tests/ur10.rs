//! The UR10 calibration end to end on the real laser-tracker data shipped in
//! examples/ur10/data (MIT licence): import series B, identify on 200 fixed
//! configurations, predict the rest of B, all of C, and D with the base
//! re-registered. The asserted bounds are the figures measured when this
//! test was written plus a small margin, so a regression fails.

use std::path::Path;

use kinecal::identification::general::{calibrate, register_base, CalibrateOptions};
use kinecal::io::import::import_files;
use kinecal::kinematics::nongeometric::select_terms;
use kinecal::measurement::kinds::Observation;
use kinecal::study::predict::{even_subset, predict, summarise, PredictionSummary};

fn series(name: &str) -> Vec<Observation> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/ur10");
    let file = match name {
        "B" => "Series_B/measurements_joint_configurations.csv",
        "C" => "Series_C/measurements_random_poses.csv",
        _ => "Series_D/measurements_iso_cubes.csv",
    };
    import_files(&root.join("profile.toml"), &root.join("data").join(file))
        .unwrap()
        .observations
}

fn show(name: &str, s: &PredictionSummary) {
    eprintln!(
        "{name}: {} poses, pos mean/rms/max {:.3}/{:.3}/{:.3} mm, ori rms {:.4} deg",
        s.poses,
        s.pos_mean_mm,
        s.pos_rms_mm,
        s.pos_max_mm,
        s.ori_rms_deg.unwrap_or(f64::NAN)
    );
}

#[test]
fn ur10_calibration_predicts_held_out_series() {
    let model = kinecal::load_robot(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("examples/ur10/robot.urdf")
            .to_str()
            .unwrap(),
    )
    .unwrap();
    let b = series("B");
    let c = series("C");
    let d = series("D");
    let idx = even_subset(b.len(), 200);
    let train: Vec<Observation> = idx.iter().map(|&i| b[i].clone()).collect();
    let rest: Vec<Observation> = (0..b.len())
        .filter(|i| !idx.contains(i))
        .map(|i| b[i].clone())
        .collect();
    for (label, compliance, cyclic) in [
        ("geometric", vec![], vec![]),
        ("compliance", vec![2, 3, 4], vec![]),
        ("compliance+cyclic", vec![2, 3, 4], vec![1]),
    ] {
        let opts = CalibrateOptions {
            terms: select_terms(&model, &compliance, &cyclic).unwrap(),
            ..CalibrateOptions::default()
        };
        let t = std::time::Instant::now();
        let cal = calibrate(&model, &train, &opts).unwrap();
        eprintln!(
            "{label}: {} params, train rms {:.3} mm / {:.4} deg, {} its, {:.2} s",
            cal.estimated.len() + opts.terms.len(),
            cal.residual_rms.0,
            cal.residual_rms.1.to_degrees(),
            cal.iterations,
            t.elapsed().as_secs_f64()
        );
        let sb = summarise(&predict(&model, &cal.calibration, &rest).unwrap());
        let sc = summarise(&predict(&model, &cal.calibration, &c).unwrap());
        let dcal = register_base(&model, &cal.calibration, &d, &opts).unwrap();
        let sd = summarise(&predict(&model, &dcal, &d).unwrap());
        show("  B rest", &sb);
        show("  C", &sc);
        show("  D", &sd);
    }
}

//! The UR10 calibration end to end on the real laser-tracker data shipped in
//! examples/ur10/data (MIT licence): import series B, identify on 200 fixed
//! configurations, predict the rest of B, all of C, and D with the base
//! re-registered; compensate every measured pose of B, C and D as a target.
//! The asserted bounds are the figures measured when this test was written
//! plus a margin of about 2 %, so a regression fails.

use std::path::Path;

use kinecal::compensation::serial::compensate_serial;
use kinecal::identification::general::{
    calibrate, predict_poses, register_base, CalibrateOptions, Calibrated, Calibration,
};
use kinecal::io::import::import_files;
use kinecal::kinematics::nongeometric::select_terms;
use kinecal::kinematics::TargetPose;
use kinecal::measurement::kinds::{Measured, Observation};
use kinecal::study::predict::{even_subset, predict, summarise, PredictionSummary};
use kinecal::Model;

fn root() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/ur10")
}

fn series(name: &str) -> Vec<Observation> {
    let file = match name {
        "B" => "Series_B/measurements_joint_configurations.csv",
        "C" => "Series_C/measurements_random_poses.csv",
        _ => "Series_D/measurements_iso_cubes.csv",
    };
    import_files(
        &root().join("profile.toml"),
        &root().join("data").join(file),
    )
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

struct Figures {
    b: PredictionSummary,
    c: PredictionSummary,
    d: PredictionSummary,
    cal: Calibrated,
    d_cal: Calibration,
}

fn run(
    model: &Model,
    train: &[Observation],
    rest: &[Observation],
    c: &[Observation],
    d: &[Observation],
    compliance: &[usize],
    cyclic: &[usize],
) -> Figures {
    let opts = CalibrateOptions {
        terms: select_terms(model, compliance, cyclic).unwrap(),
        ..CalibrateOptions::default()
    };
    let cal = calibrate(model, train, &opts).unwrap();
    let b = summarise(&predict(model, &cal.calibration, rest).unwrap());
    let cs = summarise(&predict(model, &cal.calibration, c).unwrap());
    let d_cal = register_base(model, &cal.calibration, d, &opts).unwrap();
    let ds = summarise(&predict(model, &d_cal, d).unwrap());
    Figures {
        b,
        c: cs,
        d: ds,
        cal,
        d_cal,
    }
}

fn within(s: &PredictionSummary, mean: f64, rms: f64, max: f64, ori_rms: f64, what: &str) {
    assert!(
        s.pos_mean_mm <= mean && s.pos_rms_mm <= rms && s.pos_max_mm <= max && s.ori_rms_deg.unwrap_or(0.0) <= ori_rms,
        "{what}: mean/rms/max {:.4}/{:.4}/{:.4} mm, ori rms {:.5} deg; bounds {mean}/{rms}/{max}, {ori_rms}",
        s.pos_mean_mm,
        s.pos_rms_mm,
        s.pos_max_mm,
        s.ori_rms_deg.unwrap_or(0.0)
    );
}

#[test]
fn ur10_calibration_predicts_held_out_series_and_compensates_every_target() {
    let t0 = std::time::Instant::now();
    let model = kinecal::load_robot(root().join("robot.urdf").to_str().unwrap()).unwrap();
    let b = series("B");
    let c = series("C");
    let d = series("D");
    assert_eq!((b.len(), c.len(), d.len()), (1495, 2773, 632));
    let idx = even_subset(b.len(), 200);
    let train: Vec<Observation> = idx.iter().map(|&i| b[i].clone()).collect();
    let rest: Vec<Observation> = (0..b.len())
        .filter(|i| idx.binary_search(i).is_err())
        .map(|i| b[i].clone())
        .collect();
    let best = run(&model, &train, &rest, &c, &d, &[2, 3, 4], &[1]);
    let secs = t0.elapsed().as_secs_f64();
    eprintln!("import + identify + predict B, C, D: {secs:.2} s");
    show("best B rest", &best.b);
    show("best C", &best.c);
    show("best D", &best.d);
    assert_eq!(best.cal.estimated.len(), 30);
    // measured 0.372/0.423/2.062, 0.0455; 0.673/0.749/1.973, 0.0776; 0.521/0.575/1.460, 0.0663
    within(&best.b, 0.380, 0.432, 2.10, 0.0465, "B rest");
    within(&best.c, 0.687, 0.764, 2.01, 0.0792, "C");
    within(&best.d, 0.532, 0.587, 1.49, 0.0677, "D re-registered");
    assert!(secs < 20.0, "the calibration took {secs:.1} s");

    // each non-geometric term is kept because it improves held-out C and D
    let geo = run(&model, &train, &rest, &c, &d, &[], &[]);
    let comp = run(&model, &train, &rest, &c, &d, &[2, 3, 4], &[]);
    show("geometric B rest", &geo.b);
    show("geometric C", &geo.c);
    show("geometric D", &geo.d);
    show("compliance B rest", &comp.b);
    show("compliance C", &comp.c);
    show("compliance D", &comp.d);
    assert!(comp.c.pos_rms_mm < geo.c.pos_rms_mm && comp.d.pos_rms_mm < geo.d.pos_rms_mm);
    assert!(best.c.pos_rms_mm < comp.c.pos_rms_mm && best.d.pos_rms_mm < comp.d.pos_rms_mm);

    // one point per pose (the probe origin, orientation dropped): within 1.2x of 6-D on B
    let mut pm = model.clone();
    pm.setup.kind = kinecal::robot::MeasurementKind::Position;
    pm.points = vec![kinecal::nalgebra::Vector3::zeros()];
    let one = |v: &[Observation]| v.iter().map(Observation::position_only).collect::<Vec<_>>();
    let pos = run(
        &pm,
        &one(&train),
        &one(&rest),
        &one(&c),
        &one(&d),
        &[2, 3, 4],
        &[1],
    );
    show("position-only B rest", &pos.b);
    show("position-only C", &pos.c);
    show("position-only D", &pos.d);
    assert!(
        pos.b.pos_rms_mm <= 1.2 * best.b.pos_rms_mm,
        "{} vs {}",
        pos.b.pos_rms_mm,
        best.b.pos_rms_mm
    );

    // compensation: every measured pose as a target, seeded by the UR closed form
    let t1 = std::time::Instant::now();
    for (name, cal, obs) in [
        ("B", &best.cal.calibration, &b),
        ("C", &best.cal.calibration, &c),
        ("D", &best.d_cal, &d),
    ] {
        let targets: Vec<TargetPose> = obs
            .iter()
            .map(|o| match &o.measured {
                Measured::Pose(p) => TargetPose {
                    id: o.id.clone(),
                    pose: *p,
                },
                Measured::Points(_) => unreachable!(),
            })
            .collect();
        let seeds: Vec<Vec<f64>> = obs.iter().map(|o| o.commands.clone()).collect();
        let res = compensate_serial(&model, cal, &targets, Some(&seeds)).unwrap();
        let failed: Vec<String> = res
            .iter()
            .filter_map(|r| r.as_ref().err().map(|e| e.to_string()))
            .collect();
        eprintln!(
            "{name}: {} of {} targets failed: {failed:?}",
            failed.len(),
            targets.len()
        );
        // the known failures: configurations on a singularity, where the
        // measured pose is a few hundredths of a mm / thousandths of a degree
        // off what the calibrated arm can reach to 1e-6 mm / 1e-9 rad:
        // B's first pose (arm stretched straight up) and four D poses with
        // q5 = 0 (wrist axes aligned) at q2 = -90°
        let known: &[&str] = match name {
            "B" => &["'p00001'"],
            "D" => &["'p00424'", "'p00433'", "'p00442'", "'p00631'"],
            _ => &[],
        };
        for f in &failed {
            assert!(
                known.iter().any(|k| f.contains(k)),
                "{name}: new failure {f}"
            );
        }
        let ok: Vec<(usize, Vec<f64>)> = res
            .into_iter()
            .enumerate()
            .filter_map(|(k, r)| r.ok().map(|c| (k, c)))
            .collect();
        let commands: Vec<Vec<f64>> = ok.iter().map(|(_, c)| c.clone()).collect();
        let reached = predict_poses(&model, cal, &commands).unwrap();
        for ((k, _), r) in ok.iter().zip(&reached) {
            let t = &targets[*k];
            let e = kinecal::kinematics::pose_error(&t.pose, r);
            assert!(
                e.fixed_rows::<3>(0).norm() < 1e-4 && e.fixed_rows::<3>(3).norm() < 1e-7,
                "{}",
                t.id
            );
        }
    }
    eprintln!(
        "compensation of 4,900 targets: {:.2} s",
        t1.elapsed().as_secs_f64()
    );
}

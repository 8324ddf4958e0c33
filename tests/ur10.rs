//! The UR10 calibration end to end on the real laser-tracker data shipped in
//! examples/ur10/data (MIT licence): import series B, identify on 200 fixed
//! configurations, predict the rest of B, all of C, and D with the base
//! re-registered; compensate every measured pose of B, C and D as a target.
//! The asserted bounds are the figures measured when this test was written
//! plus a margin of about 2 %, so a regression fails.

use std::path::Path;

use kinecal::compensation::serial::{
    compensate_serial, Compensated, SerialOptions, ACCEPT_DEG, ACCEPT_MM,
};
use kinecal::identification::general::{
    calibrate, predict_poses, register_base, registration_options, CalibrateOptions, Calibrated,
    Calibration, REGISTER_ROT_WEIGHT,
};
use kinecal::io::import::import_files;
use kinecal::kinematics::nongeometric::{select_terms, Cyclic};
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
    /// D with its base refitted on positions only (the default registration)
    d: PredictionSummary,
    /// D with its base refitted at the identification's weight (1000 mm/rad):
    /// the full-pose figure the choice of terms is judged by
    d_pose: PredictionSummary,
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
    cyclic: &[Cyclic],
) -> Figures {
    let opts = CalibrateOptions {
        terms: select_terms(model, compliance, cyclic).unwrap(),
        ..CalibrateOptions::default()
    };
    let cal = calibrate(model, train, &opts).unwrap();
    let b = summarise(&predict(model, &cal.calibration, rest).unwrap());
    let cs = summarise(&predict(model, &cal.calibration, c).unwrap());
    let d_cal = register_base(
        model,
        &cal.calibration,
        d,
        &registration_options(REGISTER_ROT_WEIGHT),
    )
    .unwrap();
    let ds = summarise(&predict(model, &d_cal, d).unwrap());
    let d_pose = register_base(model, &cal.calibration, d, &opts).unwrap();
    let d_pose = summarise(&predict(model, &d_pose, d).unwrap());
    Figures {
        b,
        c: cs,
        d: ds,
        d_pose,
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
    // compliance on joints 2-4, the once-per-turn error of joint 1 and the
    // 17-per-turn error of joint 2
    let cyclic = [
        Cyclic::once_per_turn(1),
        Cyclic {
            joint: 2,
            order: 17,
        },
    ];
    let best = run(&model, &train, &rest, &c, &d, &[2, 3, 4], &cyclic);
    let secs = t0.elapsed().as_secs_f64();
    eprintln!("import + identify + predict B, C, D: {secs:.2} s");
    show("best B rest", &best.b);
    show("best C", &best.c);
    show("best D", &best.d);
    assert_eq!(best.cal.estimated.len(), 30);
    assert_eq!(best.cal.calibration.extra.len(), 7);
    // measured 0.345/0.397/2.267, 0.0448; 0.633/0.704/1.914, 0.0755; 0.446/0.492/1.480, 0.0747
    within(&best.b, 0.352, 0.400, 2.31, 0.0457, "B rest");
    within(&best.c, 0.646, 0.718, 1.95, 0.0770, "C");
    within(&best.d, 0.455, 0.500, 1.51, 0.0762, "D re-registered");
    // the 17-per-turn amplitude: 0.22 mrad (45"), the same as series D alone gives
    let amp = best.cal.calibration.extra[5].hypot(best.cal.calibration.extra[6]);
    assert!((2.0e-4..2.4e-4).contains(&amp), "{amp:e}");
    assert!(secs < 20.0, "the calibration took {secs:.1} s");

    // each non-geometric term is kept because it improves held-out C and D:
    // without it, C's position RMS and D's full-pose prediction (base refitted
    // at the identification's weight) are both worse. (D's positions-only
    // figure alone would not judge a term: without compliance it reads 0.479
    // mm, because the refitted base absorbs part of the sag, while its
    // orientation error grows from 0.075° to 0.105° and C from 0.704 to 0.909 mm.)
    // measured at 1000 mm/rad: D 0.532 mm, 0.0662°
    within(
        &best.d_pose,
        0.494,
        0.543,
        1.45,
        0.0676,
        "D re-registered at 1000 mm/rad",
    );
    let geo = run(&model, &train, &rest, &c, &d, &[], &[]);
    let mut ablations = vec![("geometric", geo)];
    for (name, compliance, cyc) in [
        ("without compliance", &[][..], &cyclic[..]),
        ("without cyclic joint 1", &[2, 3, 4][..], &cyclic[1..]),
        (
            "without cyclic joint 2 (17/turn)",
            &[2, 3, 4][..],
            &cyclic[..1],
        ),
    ] {
        ablations.push((name, run(&model, &train, &rest, &c, &d, compliance, cyc)));
    }
    for (name, f) in &ablations {
        show(&format!("{name} B rest"), &f.b);
        show(&format!("{name} C"), &f.c);
        show(&format!("{name} D"), &f.d);
        show(&format!("{name} D at 1000 mm/rad"), &f.d_pose);
        assert!(
            best.c.pos_rms_mm < f.c.pos_rms_mm && best.d_pose.pos_rms_mm < f.d_pose.pos_rms_mm,
            "{name}: C {} D {}",
            f.c.pos_rms_mm,
            f.d_pose.pos_rms_mm
        );
    }
    // the 17-per-turn term is what a screen of the 35-parameter model's
    // training residual (every joint, orders 1..60) puts first
    let (_, once) = ablations.last().unwrap();
    let opts = CalibrateOptions {
        terms: once.cal.calibration.terms.clone(),
        ..CalibrateOptions::default()
    };
    let sc = kinecal::identification::screen::screen_cyclic(&model, &once.cal, &train, &opts, 60)
        .unwrap();
    let first = &sc.candidates[0];
    eprintln!(
        "cyclic screen of the training residual: position RMS {:.4} mm; first {:?}",
        sc.pos_rms_before_mm, first
    );
    assert_eq!(
        first.cyclic,
        Cyclic {
            joint: 2,
            order: 17
        }
    );
    // measured 0.3586 -> 0.3288 mm (the nonlinear refit with the term: 0.3288)
    assert!((first.pos_rms_after_mm - 0.3288).abs() < 0.002, "{first:?}");
    assert!(sc.candidates[1].pos_rms_after_mm > first.pos_rms_after_mm + 0.005);

    // one point per pose (the probe origin, orientation dropped): within 1.2x of 6-D on B
    let mut pm = model.clone();
    pm.setup.kind = kinecal::robot::MeasurementKind::Position;
    pm.points = vec![kinecal::nalgebra::Vector3::zeros()];
    let one = |v: &[Observation]| v.iter().map(Observation::position_only).collect::<Vec<_>>();
    let run_pos = |cyclic: &[_]| {
        run(
            &pm,
            &one(&train),
            &one(&rest),
            &one(&c),
            &one(&d),
            &[2, 3, 4],
            cyclic,
        )
    };
    let pos = run_pos(&cyclic);
    show("position-only B rest", &pos.b);
    show("position-only C", &pos.c);
    show("position-only D", &pos.d);
    // the screen on one point per pose, without the 17-per-turn term: the
    // same joint and order come first
    let pos_once = run_pos(&cyclic[..1]);
    let opts_pos = CalibrateOptions {
        terms: pos_once.cal.calibration.terms.clone(),
        ..CalibrateOptions::default()
    };
    let sc = kinecal::identification::screen::screen_cyclic(
        &pm,
        &pos_once.cal,
        &one(&train),
        &opts_pos,
        60,
    )
    .unwrap();
    eprintln!(
        "position-only screen: {:.4} mm; first {:?}",
        sc.pos_rms_before_mm, sc.candidates[0]
    );
    assert_eq!(
        sc.candidates[0].cyclic,
        Cyclic {
            joint: 2,
            order: 17
        }
    );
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
        let opts = SerialOptions::default();
        let res = compensate_serial(&model, cal, &targets, Some(&seeds), &opts).unwrap();
        let failed: Vec<String> = res
            .iter()
            .filter_map(|r| r.as_ref().err().map(|e| e.to_string()))
            .collect();
        let approximate: Vec<(usize, &Compensated)> = res
            .iter()
            .enumerate()
            .filter_map(|(k, r)| r.as_ref().ok().map(|c| (k, c)))
            .filter(|(_, c)| c.approximate.is_some())
            .collect();
        eprintln!(
            "{name}: {} of {} targets failed: {failed:?}; {} approximate",
            failed.len(),
            targets.len(),
            approximate.len()
        );
        for (k, c) in &approximate {
            eprintln!(
                "  {name} approximate '{}': {:.4} mm / {:.5} deg: {}",
                targets[*k].id,
                c.residual_mm,
                c.residual_deg,
                c.approximate.as_deref().unwrap()
            );
        }
        // a pose the real arm reached is never a failure: at a singular
        // configuration it comes back as the closest reachable pose
        assert!(failed.is_empty(), "{name}: {failed:?}");
        let ok: Vec<&Compensated> = res.iter().map(|r| r.as_ref().unwrap()).collect();
        let commands: Vec<Vec<f64>> = ok.iter().map(|c| c.commands.clone()).collect();
        let reached = predict_poses(&model, cal, &commands).unwrap();
        for ((t, c), r) in targets.iter().zip(&ok).zip(&reached) {
            let e = kinecal::kinematics::pose_error(&t.pose, r);
            let (pos, rot) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            // the reported residual is what the model keeps at the commands
            assert!(
                (pos - c.residual_mm).abs() < 1e-9
                    && (rot.to_degrees() - c.residual_deg).abs() < 1e-9,
                "{}: reported {} mm / {} deg, model {pos} mm / {} deg",
                t.id,
                c.residual_mm,
                c.residual_deg,
                rot.to_degrees()
            );
            if c.approximate.is_none() {
                assert!(
                    pos < 1e-4 && rot < 1e-7,
                    "{}: {pos:e} mm, {rot:e} rad",
                    t.id
                );
                continue;
            }
            assert!(
                pos <= ACCEPT_MM && rot.to_degrees() <= ACCEPT_DEG,
                "{}: {pos} mm / {} deg",
                t.id,
                rot.to_degrees()
            );
            assert!(
                c.approximate
                    .as_deref()
                    .unwrap()
                    .contains("singular configuration"),
                "{}: {:?}",
                t.id,
                c.approximate
            );
            // a genuine local minimum of the weighted error: no small turn of
            // one joint, or of two in the same or opposite senses, lowers it
            let w = opts.rot_weight;
            let cost = |q: &[f64]| {
                let p = predict_poses(&model, cal, &[q.to_vec()]).unwrap()[0];
                let e = kinecal::kinematics::pose_error(&t.pose, &p);
                e.fixed_rows::<3>(0).norm_squared() + w * w * e.fixed_rows::<3>(3).norm_squared()
            };
            let c0 = cost(&c.commands);
            let mut dirs: Vec<Vec<f64>> = Vec::new();
            for a in 0..6 {
                for b in a..6 {
                    for sb in [1.0, -1.0] {
                        let mut v = vec![0.0; 6];
                        v[a] += 1.0;
                        v[b] += sb;
                        if v.iter().any(|x| *x != 0.0) {
                            dirs.push(v);
                        }
                    }
                }
            }
            for h in [1e-5, 1e-4, 1e-3] {
                for v in &dirs {
                    for sg in [1.0, -1.0] {
                        let q: Vec<f64> = c
                            .commands
                            .iter()
                            .zip(v)
                            .map(|(x, d)| x + sg * h * d)
                            .collect();
                        let c1 = cost(&q);
                        assert!(
                            c1 >= c0 * (1.0 - 1e-6) - 1e-12,
                            "{}: the step {h:e}·{v:?} lowers the weighted error {c0:e} to {c1:e}",
                            t.id
                        );
                    }
                }
            }
        }
    }
    eprintln!(
        "compensation of 4,900 targets: {:.2} s",
        t1.elapsed().as_secs_f64()
    );
}

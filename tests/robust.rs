//! Robust identification with gross outliers: one reflector 1-5 mm off on 5 %
//! of the identification poses (all their visits).

mod util;

use kinecal::identification::robust::{identify_robust, name_reflectors};
use kinecal::identification::{identify_with, Method, Options, Reference};
use kinecal::kinematics::Geometry;
use kinecal::measurement::measured_poses;
use kinecal::measurement::{FullPose, MeasurementRow};
use kinecal::plan::verification_plan;
use kinecal::robot::builtin::load_robot;
use kinecal::study::experiment::{experiment_identification_plan, plan_commands, prediction_error};
use kinecal::study::simulation::{draw_truth, simulate_measurements, TrackerSettings, TruthSigmas};
use util::Gen as Rng;

/// The simulated rows of the tilted identification grid, and the ids of the
/// poses whose reflector `which` was knocked by `size` mm (seeded).
fn rows_with_outliers(
    truth: &Geometry,
    seed: u64,
    fraction: f64,
) -> (Vec<MeasurementRow>, Vec<(String, usize)>) {
    let m = truth.model;
    let cmds = plan_commands(m, &experiment_identification_plan(m, 10.0)).unwrap();
    let sim =
        simulate_measurements(truth, &cmds, &TrackerSettings::default(), 1000 + seed).unwrap();
    let mut rng = Rng(seed + 77);
    let n_out = (fraction * cmds.len() as f64).round() as usize;
    let mut chosen: Vec<(String, usize, nalgebra::Vector3<f64>)> = Vec::new();
    while chosen.len() < n_out {
        let k = (rng.uniform() * cmds.len() as f64) as usize % cmds.len();
        if chosen.iter().any(|c| c.0 == cmds[k].0) {
            continue;
        }
        let dir = nalgebra::Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        let size = 1.0 + 4.0 * rng.uniform();
        let which = (rng.uniform() * 3.0) as usize % 3;
        chosen.push((cmds[k].0.clone(), which, dir * size));
    }
    let rows = sim
        .into_iter()
        .map(|(id, rep, commands, pts)| {
            let mut points: Vec<nalgebra::Vector3<f64>> = pts.into_iter().flatten().collect();
            if let Some(c) = chosen.iter().find(|c| c.0 == id) {
                points[c.1] += c.2;
            }
            MeasurementRow {
                id,
                rep,
                commands,
                points,
            }
        })
        .collect();
    (rows, chosen.into_iter().map(|c| (c.0, c.1)).collect())
}

#[test]
fn gross_outliers_are_named_and_do_not_spoil_the_estimate() {
    let m = load_robot("paper").unwrap();
    let reference = Reference::new(&m).unwrap();
    let ver = plan_commands(&m, &verification_plan(&m)).unwrap();
    let opts = Options {
        method: Method::Map,
        ..Options::default()
    };
    let zero = vec![0.0; m.n_parameters()];
    for seed in 1..=4 {
        let truth = Geometry::new(&m, &draw_truth(&m, &TruthSigmas::default(), seed)).unwrap();
        let (clean_rows, _) = rows_with_outliers(&truth, seed, 0.0);
        let clean = measured_poses(&m, &clean_rows, FullPose::Registration).unwrap();
        let clean_est = identify_with(&m, &reference, &clean, &zero, &opts).unwrap();
        let clean_err =
            prediction_error(&truth, &Geometry::new(&m, &clean_est.values).unwrap(), &ver)
                .unwrap()
                .all
                .pos_max_mm;
        let (rows, knocked) = rows_with_outliers(&truth, seed, 0.05);
        let poses = measured_poses(&m, &rows, FullPose::Registration).unwrap();
        // not robust: spoiled
        let plain = identify_with(&m, &reference, &poses, &zero, &opts).unwrap();
        let plain_err = prediction_error(&truth, &Geometry::new(&m, &plain.values).unwrap(), &ver)
            .unwrap()
            .all
            .pos_max_mm;
        let mut r = identify_robust(&m, &reference, &poses, &zero, &opts).unwrap();
        let err = prediction_error(
            &truth,
            &Geometry::new(&m, &r.identification.values).unwrap(),
            &ver,
        )
        .unwrap()
        .all
        .pos_max_mm;
        eprintln!("seed {seed}: clean {clean_err:.4} plain {plain_err:.4} robust {err:.4} mm");
        assert!(plain_err > 2.0 * clean_err, "the outliers matter");
        assert!(
            err <= 1.2 * clean_err,
            "seed {seed}: {err} vs clean {clean_err}"
        );
        // every knocked pose is named, with its reflector, and no clean pose is
        name_reflectors(&m, &r.identification.values, &poses, &rows, &mut r.outliers).unwrap();
        let mut named: Vec<(String, usize)> = r
            .outliers
            .iter()
            .map(|o| (o.pose.clone(), o.reflector.unwrap().0))
            .collect();
        named.sort();
        let mut expected = knocked.clone();
        expected.sort();
        assert_eq!(named, expected, "seed {seed}");
        let warning = r.identification.warnings.last().unwrap();
        assert!(
            warning.starts_with(&format!("{} of 108 poses are outlying", knocked.len())),
            "{warning}"
        );
    }
}

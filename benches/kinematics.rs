//! Speed of the calibration kernels on the paper robot. Targets (issues 2-3,
//! 2-core machines): nominal IK <= 2 us, actual FK <= 50 us, B one pose <= 20 us,
//! H for 108 poses <= 3 ms, registration <= 1 us, simulating 108 x 3 <= 20 ms,
//! reading a 10^5-row measurements.csv <= 0.5 s. The baseline measured in the
//! same run is one SE(3) exp (the unit every kernel is built from).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use kinecal::error_model::{identification_jacobian, pose_error_jacobian};
use kinecal::identification::identifiability::analyse;
use kinecal::ik::inverse_kinematics;
use kinecal::io::{format_measurements, parse_measurements};
use kinecal::kinematics::{forward_kinematics, Geometry};
use kinecal::measurement::register;
use kinecal::plan::{excitation_poses, identification_plan};
use kinecal::robot::builtin::load_robot;
use kinecal::se3::{exp_se3, Twist};
use kinecal::study::simulation::{draw_truth, simulate_measurements, TrackerSettings, TruthSigmas};

fn benches(c: &mut Criterion) {
    let m = load_robot("paper").unwrap();
    let nominal = Geometry::nominal(&m);
    let truth = draw_truth(&m, &TruthSigmas::default(), 1);
    let actual = Geometry::new(&m, &truth).unwrap();
    let plan = identification_plan(&m);
    let target = plan[7].pose;
    let poses = excitation_poses(&m).unwrap();
    let cmd = poses[7].commands.clone();

    c.bench_function("baseline: SE(3) exp", |b| {
        let xi = Twist::new(1.0, 2.0, 3.0, 0.1, 0.2, 0.3);
        b.iter(|| exp_se3(black_box(&xi)))
    });
    let cf = kinecal::ik::closed_form::TriceptWristIk::from_model(&m).unwrap();
    c.bench_function("nominal IK (closed form)", |b| {
        b.iter(|| cf.solve(black_box(&target), "p").unwrap())
    });
    c.bench_function("nominal IK (Newton, from home)", |b| {
        b.iter(|| inverse_kinematics(&nominal, black_box(&target), None, "p").unwrap())
    });
    let warm = forward_kinematics(&actual, &cmd, None).unwrap();
    c.bench_function("actual FK (closure from home)", |b| {
        b.iter(|| forward_kinematics(&actual, black_box(&cmd), None).unwrap())
    });
    c.bench_function("actual FK (closure warm-started)", |b| {
        b.iter(|| forward_kinematics(&actual, black_box(&cmd), Some(&warm)).unwrap())
    });
    c.bench_function("B one pose", |b| {
        b.iter(|| pose_error_jacobian(&actual, black_box(&warm), &target).unwrap())
    });
    c.bench_function("H 108 poses", |b| {
        b.iter(|| identification_jacobian(&actual, black_box(&poses)).unwrap())
    });
    let (h, _) = identification_jacobian(&nominal, &poses).unwrap();
    c.bench_function("rank analysis (648 x 174)", |b| {
        b.iter(|| analyse(&m, black_box(&h)))
    });

    let s = forward_kinematics(&actual, &cmd, None).unwrap();
    let pts: Vec<_> = m
        .points
        .iter()
        .map(|p| (s.measurement * nalgebra::Point3::from(*p)).coords)
        .collect();
    c.bench_function("registration one pose", |b| {
        b.iter(|| register(&m.points, black_box(&pts), "p").unwrap())
    });

    let cmds: Vec<(String, Vec<f64>)> = plan
        .iter()
        .zip(&poses)
        .map(|(p, c)| (p.id.clone(), c.commands.clone()))
        .collect();
    let settings = TrackerSettings::default();
    c.bench_function("simulate 108 poses x 3 reps", |b| {
        b.iter(|| simulate_measurements(&actual, black_box(&cmds), &settings, 1).unwrap())
    });
    // a 10^5-row file: 926 repeats of the 108 poses
    let mut big = Vec::new();
    let one = simulate_measurements(&actual, &cmds, &settings, 1).unwrap();
    for k in 0..926u32 {
        for (id, rep, c, p) in &one {
            big.push((id.clone(), rep + 3 * k, c.clone(), p.clone()));
        }
    }
    let text = format_measurements(&m, &big[..100_000]);
    let mut g = c.benchmark_group("files");
    g.sample_size(10);
    g.bench_function("read 1e5-row measurements.csv", |b| {
        b.iter(|| parse_measurements(&m, black_box(&text), "m.csv").unwrap())
    });
    g.finish();
}

criterion_group!(all, benches);
criterion_main!(all);

//! Speed of identification, compensation and the whole experiment on the
//! paper robot. Targets (issues 4, 5, 9, 11; 2-core machines): `identify`
//! with the default method (map) on 108 poses <= 20 ms (issue 9; issue 11
//! asks 5 ms), `lm` <= 100 ms; `compensate_one` along a toolpath <= 10 us
//! per pose on one core, with its p50/p99 latency printed; the default
//! experiment <= 2 s; the pose study's greedy D-optimal order (timed, no
//! target). Baseline in the same run: one nominal closed-form IK (with the
//! check of the passive joints' limits). Scaling: identify over 27 ...
//! 1,008 poses, compensation over 10^3 ... 10^5 poses.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use kinecal::compensation::{CompensationMethod, Compensator};
use kinecal::identification::diagnosis::{diagnose, Scaling};
use kinecal::identification::{identify, identify_with, Method, Options, Reference};
use kinecal::ik::closed_form::NominalIk;
use kinecal::kinematics::Geometry;
use kinecal::plan::{identification_plan, raster_toolpath, verification_plan};
use kinecal::robot::builtin::load_robot;
use kinecal::study::experiment::{
    experiment_identification_plan, plan_commands, run_experiment, simulate_measured,
    ExperimentSettings,
};
use kinecal::study::simulation::{draw_truth, TrackerSettings, TruthSigmas};

fn benches(c: &mut Criterion) {
    let m = load_robot("paper").unwrap();
    let plan = identification_plan(&m);
    let truth_values = draw_truth(&m, &TruthSigmas::default(), 5);
    let truth = Geometry::new(&m, &truth_values).unwrap();
    let cmds = plan_commands(&m, &plan).unwrap();
    let measured = simulate_measured(&truth, &cmds, &TrackerSettings::default(), 1).unwrap();
    let zero = vec![0.0; m.n_parameters()];
    let ik = NominalIk::for_model(&m);
    let target = verification_plan(&m)[9].pose;

    c.bench_function("baseline: nominal IK (closed form)", |b| {
        b.iter(|| ik.solve(&m, black_box(&target), "p").unwrap())
    });
    let reference = Reference::new(&m).unwrap();
    // the default plan of the experiment (the grid tilted 10°), default method
    let tilted = experiment_identification_plan(&m, ExperimentSettings::default().id_tilt_deg);
    let tilted_cmds = plan_commands(&m, &tilted).unwrap();
    let tilted_measured =
        simulate_measured(&truth, &tilted_cmds, &TrackerSettings::default(), 1).unwrap();
    let mut g = c.benchmark_group("identify, default plan and method (map), poses");
    g.sample_size(20);
    let big_plan = |n: usize| {
        if n == 27 {
            // the fewest: a 3 x 3 grid on the paper's three layers (162
            // equations, enough for the 52 errors they identify; the
            // prior holds the rest of the 174)
            let layers = [60.0, 0.0, -60.0];
            return kinecal::plan::tilted_grid_plan(&m, &layers, 3, 500.0, 10f64.to_radians());
        }
        // n poses (a multiple of 36): the tilted grid on n / 36 layers
        // between z = -100 and 100
        let layers: Vec<f64> = (0..n / 36)
            .map(|k| -100.0 + 200.0 * k as f64 / ((n / 36).max(2) - 1) as f64)
            .collect();
        kinecal::plan::tilted_grid_plan(&m, &layers, 6, 500.0, 10f64.to_radians())
    };
    for n in [27usize, 36, 108, 324, 1008] {
        let measured = if n == 108 {
            tilted_measured.clone()
        } else {
            let plan = big_plan(n);
            let cmds = plan_commands(&m, &plan).unwrap();
            simulate_measured(&truth, &cmds, &TrackerSettings::default(), 1).unwrap()
        };
        g.throughput(criterion::Throughput::Elements(measured.len() as u64));
        g.bench_function(format!("{}", measured.len()), |b| {
            b.iter(|| {
                identify_with(
                    &m,
                    &reference,
                    black_box(&measured),
                    &zero,
                    &Options::default(),
                )
                .unwrap()
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("identify 108 poses");
    g.sample_size(20);
    for method in [
        Method::Ls,
        Method::Wls,
        Method::StepwisePca,
        Method::Lm,
        Method::Map,
    ] {
        let opts = Options {
            method,
            ..Options::default()
        };
        g.bench_function(method.name(), |b| {
            b.iter(|| identify_with(&m, &reference, black_box(&measured), &zero, &opts).unwrap())
        });
    }
    let opts = Options {
        method: Method::Ls,
        ..Options::default()
    };
    g.bench_function("ls, with the robot's reference recomputed", |b| {
        b.iter(|| identify(&m, black_box(&measured), &zero, &opts).unwrap())
    });
    g.finish();
    let est = identify(
        &m,
        &measured,
        &zero,
        &Options {
            method: Method::Lm,
            ..Options::default()
        },
    )
    .unwrap();
    let h = {
        let g0 = Geometry::nominal(&m);
        let refs: Vec<&[f64]> = cmds.iter().map(|(_, c)| c.as_slice()).collect();
        kinecal::error_model::stack(
            &kinecal::error_model::pose_rows(&g0, &refs, None).unwrap(),
            m.n_parameters(),
        )
    };
    c.bench_function("diagnosis (CIVDP of the 49 irreducible columns)", |b| {
        b.iter(|| {
            diagnose(
                &m,
                black_box(&h),
                &est.identifiability.irreducible,
                Scaling::Paper,
            )
        })
    });
    let comp = Compensator::new(&m, &est.values, CompensationMethod::Iterated).unwrap();
    let lin = Compensator::new(&m, &est.values, CompensationMethod::Linear).unwrap();
    c.bench_function("compensate one pose (iterated)", |b| {
        b.iter(|| comp.compensate(black_box(&target), "p").unwrap())
    });
    // a toolpath: 0.5 mm steps, the tool tilted 10°; compensate_one warm-started pose to pose
    let path = raster_toolpath(&m, 20, 500, 0.5, 5.0, 0.0, 10f64.to_radians());
    c.bench_function("compensate_one along a toolpath (per pose, warm)", |b| {
        let mut work = comp.workspace();
        let mut out = vec![0.0; 6];
        let mut k = 0;
        b.iter(|| {
            comp.compensate_one(black_box(&path[k].pose), "t", &mut work, &mut out)
                .unwrap();
            k = (k + 1) % path.len();
            if k == 0 {
                work = comp.workspace();
            }
        })
    });
    latency_distribution(&comp, &path);
    let mut g = c.benchmark_group("compensate a toolpath (2 threads), poses");
    g.sample_size(10);
    for n in [1_000usize, 10_000, 100_000] {
        let rows = n / 500;
        let targets = raster_toolpath(&m, rows, 500, 0.5, 5.0 * 20.0 / rows as f64, 0.0, 0.1);
        g.throughput(criterion::Throughput::Elements(n as u64));
        g.bench_function(format!("{n}"), |b| {
            b.iter(|| comp.compensate_batch(black_box(&targets), &|_| {}))
        });
    }
    g.finish();
    c.bench_function("compensate one pose (linear, Eq. (38))", |b| {
        b.iter(|| lin.compensate(black_box(&target), "p").unwrap())
    });
    // the pose study's design: 54 of the 324 tilted candidates, greedy D-optimal
    let cands = kinecal::study::optimal::tilted_candidates(&m, 20f64.to_radians(), 1);
    let rows = kinecal::study::optimal::candidate_rows(&m, &cands, 0.010, 1).unwrap();
    c.bench_function(
        "greedy D-optimal order (the pose study's 54 of 324 candidates)",
        |b| b.iter(|| kinecal::study::optimal::greedy_order(black_box(&rows), 54).unwrap()),
    );
    let mut g = c.benchmark_group("experiment");
    g.sample_size(10);
    g.bench_function(
        "default experiment (3 loops, default method and plan)",
        |b| b.iter(|| run_experiment(&m, black_box(&ExperimentSettings::default())).unwrap()),
    );
    g.finish();
}

/// p50 / p99 / max latency of `compensate_one` over a toolpath (one core),
/// printed beside criterion's figures: what a controller's cycle sees.
fn latency_distribution(comp: &Compensator, path: &[kinecal::kinematics::TargetPose]) {
    let mut work = comp.workspace();
    let mut out = vec![0.0; 6];
    let mut lat: Vec<f64> = path
        .iter()
        .map(|t| {
            let t0 = std::time::Instant::now();
            comp.compensate_one(&t.pose, &t.id, &mut work, &mut out)
                .unwrap();
            t0.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    lat.sort_by(f64::total_cmp);
    let q = |p: f64| lat[((lat.len() - 1) as f64 * p) as usize];
    println!(
        "compensate_one latency over {} toolpath poses: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        lat.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    );
}

criterion_group!(all, benches);
criterion_main!(all);

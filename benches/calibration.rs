//! Speed of identification, compensation and the whole experiment on the
//! paper robot. Targets (issues 4-5, 2-core machines): the whole `identify`
//! for 108 poses (H, reduction, diagnosis, estimate) <= 5 ms, `lm` <= 100 ms, `map` <= 20 ms (issue 9),
//! iterated compensation <= 50 us per pose on one core, the default
//! experiment <= 2 s. Baseline in the same run: one nominal closed-form IK.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use kinecal::compensation::{CompensationMethod, Compensator};
use kinecal::identification::diagnosis::{diagnose, Scaling};
use kinecal::identification::{identify, identify_with, Method, Options, Reference};
use kinecal::ik::closed_form::NominalIk;
use kinecal::kinematics::Geometry;
use kinecal::plan::{identification_plan, verification_plan};
use kinecal::robot::builtin::load_robot;
use kinecal::study::experiment::{
    plan_commands, run_experiment, simulate_measured, ExperimentSettings,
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
    let opts = Options::default();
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
    c.bench_function("compensate one pose (linear, Eq. (38))", |b| {
        b.iter(|| lin.compensate(black_box(&target), "p").unwrap())
    });
    let mut g = c.benchmark_group("experiment");
    g.sample_size(10);
    g.bench_function(
        "default experiment (3 loops, default method and plan)",
        |b| b.iter(|| run_experiment(&m, black_box(&ExperimentSettings::default())).unwrap()),
    );
    g.finish();
}

criterion_group!(all, benches);
criterion_main!(all);

//! A bounded fuzz campaign over every parser, run by `cargo test`: seeded
//! mutations of valid files (characters changed, deleted, doubled,
//! special numbers and separators inserted, lines swapped, truncation).
//! Goal: no panic, no hang, and nothing non-finite accepted, in 10^4
//! inputs per parser and per robot description.

mod util;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use kinecal::io;
use kinecal::robot::builtin::BUILTINS;
use kinecal::robot::Description;
use kinecal::{forward_kinematics, load_robot, Geometry, Model};
use util::Gen;

/// Inputs per parser and robot.
const CASES: usize = 10_000;
/// No single input may take longer than this.
const MAX_ONE: Duration = Duration::from_secs(2);

const TOKENS: [&str; 22] = [
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e309",
    "-1e309",
    "1e300",
    "1e-320",
    "-0",
    "0",
    "",
    ",",
    "\n",
    "#",
    "\u{feff}",
    "\"",
    "=",
    "[",
    "]",
    "99999999999999999999",
    "0x10",
    "1,5",
];

/// One mutation of `text`.
fn mutate(g: &mut Gen, text: &str) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for _ in 0..1 + g.below(3) {
        let n = chars.len().max(1);
        match g.below(7) {
            0 if !chars.is_empty() => {
                let i = g.below(n);
                chars[i] = char::from(b' ' + (g.below(95) as u8));
            }
            1 if !chars.is_empty() => {
                let i = g.below(n);
                let j = (i + 1 + g.below(20)).min(chars.len());
                chars.drain(i..j);
            }
            2 => {
                let i = g.below(n + 1).min(chars.len());
                let t = TOKENS[g.below(TOKENS.len())];
                chars.splice(i..i, t.chars());
            }
            3 => {
                let i = g.below(n + 1).min(chars.len());
                chars.truncate(i);
            }
            4 => {
                // replace a number-looking run by a special token
                let i = g.below(n);
                if let Some(start) = (i..chars.len()).find(|&k| chars[k].is_ascii_digit()) {
                    let end = (start..chars.len())
                        .find(|&k| {
                            !(chars[k].is_ascii_digit()
                                || chars[k] == '.'
                                || chars[k] == 'e'
                                || chars[k] == '-')
                        })
                        .unwrap_or(chars.len());
                    let t = TOKENS[g.below(10)];
                    chars.splice(start..end, t.chars());
                }
            }
            5 => {
                let s: String = chars.iter().collect();
                let mut lines: Vec<&str> = s.lines().collect();
                if lines.len() > 2 {
                    let (a, b) = (g.below(lines.len()), g.below(lines.len()));
                    lines.swap(a, b);
                    if g.below(2) == 0 {
                        let k = g.below(lines.len());
                        lines.insert(k, lines[k]);
                    }
                }
                chars = (lines.join("\n") + "\n").chars().collect();
            }
            _ => {
                let i = g.below(n + 1).min(chars.len());
                let j = (i + g.below(40)).min(chars.len());
                let piece: Vec<char> = chars[i..j].to_vec();
                chars.splice(i..i, piece);
            }
        }
    }
    chars.into_iter().collect()
}

/// Runs `check` on `CASES` mutations of `seed_text`; fails on a panic, a
/// slow input, or `check` returning false (something non-finite accepted).
fn campaign(name: &str, seed_text: &str, seed: u64, check: impl Fn(&str) -> bool) {
    let mut g = Gen(seed);
    let (mut accepted, mut slowest) = (0, Duration::ZERO);
    for k in 0..CASES {
        let input = mutate(&mut g, seed_text);
        let t = Instant::now();
        let r = catch_unwind(AssertUnwindSafe(|| check(&input)));
        let dt = t.elapsed();
        slowest = slowest.max(dt);
        match r {
            Ok(true) => accepted += 1,
            Ok(false) => {}
            Err(_) => panic!("{name}: input {k} panicked:\n{input}"),
        }
        assert!(dt < MAX_ONE, "{name}: input {k} took {dt:?}:\n{input}");
    }
    eprintln!("{name}: {CASES} inputs, {accepted} accepted, slowest {slowest:?}");
    assert!(
        accepted > 0,
        "{name}: the mutations never left a valid file"
    );
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn pose_finite(p: &kinecal::se3::Pose) -> bool {
    finite(p.translation.vector.as_slice()) && finite(p.rotation.coords.as_slice())
}

/// A small valid set of files of a robot: poses, commands, measurements, parameters.
fn seed_files(m: &Model) -> (String, String, String, String) {
    let reference = m.reference_pose();
    let ik = kinecal::ik::NominalIk::for_model(m);
    let mut targets = kinecal::plan::grid_plan(m, &[10.0, -10.0], 2, 40.0);
    targets.retain(|t| ik.solve(m, &t.pose, &t.id).is_ok());
    let rows = ik.solve_all(m, &targets).unwrap();
    let cmds: Vec<(String, Vec<f64>)> = rows
        .iter()
        .map(|r| (r.id.clone(), r.commands.clone()))
        .collect();
    let sim = kinecal::study::simulation::simulate_measurements(
        &Geometry::nominal(m),
        &cmds,
        &Default::default(),
        1,
    )
    .unwrap();
    let n = m.n_parameters();
    let truth = kinecal::study::simulation::draw_truth(m, &Default::default(), 1);
    let params =
        io::ParameterFile::new(m, truth, vec![Some(0.01); n], vec![], "seed".into()).unwrap();
    (
        io::format_poses(&targets, &reference),
        io::format_commands(m, &rows),
        io::format_measurements(m, &sim),
        io::format_parameters(m, &params),
    )
}

#[test]
fn parsers_survive_mutated_files() {
    for (seed, name) in [(11u64, "paper"), (12, "6r")] {
        let m = load_robot(name).unwrap();
        let reference = m.reference_pose();
        let (poses, commands, measurements, params) = seed_files(&m);
        campaign(&format!("{name} poses.csv"), &poses, seed, |t| {
            io::parse_poses(t, "f", &reference)
                .map(|ps| ps.iter().all(|p| pose_finite(&p.pose)))
                .map(|ok| {
                    assert!(ok, "non-finite pose accepted");
                    true
                })
                .unwrap_or(false)
        });
        campaign(
            &format!("{name} commands.csv"),
            &commands,
            seed + 100,
            |t| match io::parse_commands(&m, t, "f") {
                Ok(rows) => {
                    assert!(
                        rows.iter().all(|r| finite(&r.commands)),
                        "non-finite command accepted"
                    );
                    true
                }
                Err(_) => false,
            },
        );
        campaign(
            &format!("{name} measurements.csv"),
            &measurements,
            seed + 200,
            |t| match io::parse_measurements(&m, t, "f") {
                Ok(data) => {
                    assert!(
                        data.rows.iter().all(|r| finite(&r.commands)
                            && r.points.iter().all(|p| finite(p.as_slice()))),
                        "non-finite measurement accepted"
                    );
                    true
                }
                Err(_) => false,
            },
        );
        campaign(
            &format!("{name} params.toml"),
            &params,
            seed + 300,
            |t| match io::parse_parameters(&m, t, "f") {
                Ok(p) => {
                    assert!(finite(&p.values), "non-finite parameter accepted");
                    assert!(p.standard_errors.iter().flatten().all(|v| v.is_finite()));
                    true
                }
                Err(_) => false,
            },
        );
    }
}

#[test]
fn robot_descriptions_survive_mutation() {
    for (k, (name, text)) in BUILTINS.iter().enumerate() {
        campaign(&format!("{name}.toml"), text, 1000 + k as u64, |t| {
            let Ok(d) = Description::from_toml(t, "robot.toml") else {
                return false;
            };
            let Ok(m) = d.build() else {
                return false;
            };
            // what the model promises: a finite reference pose; home closes or is refused
            assert!(
                pose_finite(&m.reference_pose()),
                "non-finite reference pose"
            );
            if let Ok(s) = forward_kinematics(&Geometry::nominal(&m), &m.home_commands(), None) {
                assert!(pose_finite(&s.measurement));
            }
            true
        });
    }
}

/// The first `n` lines of a file of the repository.
fn head_of(path: &str, n: usize) -> String {
    let text = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
        .unwrap();
    text.lines().take(n).collect::<Vec<_>>().join("\n") + "\n"
}

#[test]
fn serial_robot_formats_survive_mutation() {
    use kinecal::robot::builtin::BUILTIN_DH;
    use kinecal::robot::dh::DhDescription;
    let home_closes = |m: &Model| {
        assert!(
            pose_finite(&m.reference_pose()),
            "non-finite reference pose"
        );
        if let Ok(s) = forward_kinematics(&Geometry::nominal(m), &m.home_commands(), None) {
            assert!(pose_finite(&s.measurement));
        }
        true
    };
    for (k, (name, text)) in BUILTIN_DH.iter().enumerate() {
        campaign(&format!("{name} D-H table"), text, 2000 + k as u64, |t| {
            match DhDescription::from_toml(t, "dh.toml").and_then(|d| d.build()) {
                Ok(m) => home_closes(&m),
                Err(_) => false,
            }
        });
    }
    let urdf = head_of("examples/ur10/robot.urdf", 1000);
    campaign(
        "ur10 robot.urdf",
        &urdf,
        2100,
        |t| match kinecal::robot::urdf::from_urdf(t, "robot.urdf", None, None) {
            Ok(m) => home_closes(&m),
            Err(_) => false,
        },
    );
}

#[test]
fn export_profiles_and_imports_survive_mutation() {
    use kinecal::io::import::import_text;
    use kinecal::io::profile::Profile;
    let profile_text = head_of("examples/ur10/profile.toml", 1000);
    let export = head_of("examples/ur10/data/Series_D/measurements_iso_cubes.csv", 12);
    let profile = Profile::from_toml(&profile_text, "profile.toml").unwrap();
    let imported_finite = |imp: &kinecal::io::import::Imported| {
        imp.observations.iter().all(|o| finite(&o.commands))
            && imp.goals.iter().all(|g| pose_finite(&g.pose))
    };
    campaign(
        "ur10 profile.toml",
        &profile_text,
        2200,
        |t| match Profile::from_toml(t, "p.toml") {
            Ok(p) => {
                if let Ok(imp) = import_text(&p, &export, "export.csv") {
                    assert!(imported_finite(&imp), "non-finite import accepted");
                }
                true
            }
            Err(_) => false,
        },
    );
    campaign(
        "ur10 tracker export",
        &export,
        2300,
        |t| match import_text(&profile, t, "export.csv") {
            Ok(imp) => {
                assert!(imported_finite(&imp), "non-finite import accepted");
                true
            }
            Err(_) => false,
        },
    );
    // and the measurements file kinecal writes from an import, read back
    let m = load_robot(
        "examples/ur10/robot.urdf"
            .replace(
                "examples",
                &format!("{}/examples", env!("CARGO_MANIFEST_DIR")),
            )
            .as_str(),
    )
    .unwrap();
    let imp = import_text(&profile, &export, "export.csv").unwrap();
    let written = kinecal::io::observations::format_observations(
        &imp.joint_names,
        imp.revolute,
        &imp.observations,
    );
    campaign("ur10 measurements.csv (6-D)", &written, 2400, |t| {
        match kinecal::io::observations::parse_observations(&m, t, "m.csv") {
            Ok(obs) => {
                assert!(
                    obs.iter().all(|o| finite(&o.commands)),
                    "non-finite commands accepted"
                );
                true
            }
            Err(_) => false,
        }
    });
}

//! `kinecal`: the thin command-line front of the library. Parses arguments,
//! reads files, calls the library, prints. No calibration logic lives here.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use serde_json::json;

use kinecal::error_model::{identification_jacobian, PoseCommand};
use kinecal::identification::identifiability::{analyse, per_limb};
use kinecal::io::{self, ParameterFile};
use kinecal::kinematics::{forward_kinematics, Geometry};
use kinecal::kinematics::{CommandRow, TargetPose};
use kinecal::robot::{builtin::load_robot, Model};
use kinecal::study::evaluation::{
    evaluate_measurements, pose_result, summarise, Evaluation, Stats,
};
use kinecal::study::plan::{excitation_poses, reference_pose};
use kinecal::study::simulation::{draw_truth, simulate_measurements, TrackerSettings, TruthSigmas};

#[derive(Parser)]
#[command(
    name = "kinecal",
    version,
    about = "Kinematic calibration of serial and hybrid robots with a laser tracker"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Arguments of `kinecal identify`.
#[derive(clap::Args)]
struct IdentifyArgs {
    #[arg(long, default_value = "paper")]
    robot: String,
    #[arg(long)]
    measurements: PathBuf,
    /// Current estimate (default: nominal); the result is initial + increment.
    #[arg(long)]
    initial: Option<PathBuf>,
    /// Estimator: map (default: best held-out prediction on every check set, see README),
    /// lm, ls, wls, stepwise-pca, ridge, tsvd, stepwise-pca-paper (unweighted, as published).
    #[arg(long, default_value = "map")]
    method: String,
    /// Gauss-Newton relinearisations of the linear methods (1 = the paper's linear estimator).
    #[arg(long, default_value_t = 1)]
    iterations: usize,
    /// Tracker noise per point and axis (mm) for the wls/lm weights.
    #[arg(long, default_value_t = 0.010)]
    tracker_sigma: f64,
    /// Full pose from the reflectors: registration (best-fit, any points) or plane (paper eqs. 18-23).
    #[arg(long, default_value = "registration")]
    full_pose: String,
    /// stepwise-pca: column scaling, unit or paper.
    #[arg(long, default_value = "unit")]
    pca_scaling: String,
    /// stepwise-pca: principal components to drop (default: one per relationship diagnosed).
    #[arg(long)]
    pca_drop: Option<usize>,
    /// Robust identification (map only): reweights the poses (Huber, then a redescending
    /// taper), names the outlying poses and their reflector.
    #[arg(long)]
    robust: bool,
    /// Also write the posterior covariance of the source errors (map) as CSV, for
    /// predict-uncertainty.
    #[arg(long)]
    covariance: Option<PathBuf>,
    #[arg(long)]
    out: PathBuf,
    #[arg(long)]
    force: bool,
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
    /// The robot, its source errors, the irreducible set and the error-model check.
    Model {
        /// Built-in robot (paper, 6r) or a description FILE.toml.
        #[arg(long, default_value = "paper")]
        robot: String,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Writes the identification Jacobian H at the given commands (about the nominal robot).
    Jacobian {
        #[arg(long, default_value = "paper")]
        robot: String,
        #[arg(long)]
        commands: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// Writes a plan of target poses (grids on layers, reference orientation).
    Plan {
        #[arg(long, default_value = "paper")]
        robot: String,
        /// Layer heights z (mm) in {R_w} relative to the reference pose.
        #[arg(
            long,
            default_value = "60,0,-60",
            value_delimiter = ',',
            allow_hyphen_values = true
        )]
        layers: Vec<f64>,
        /// Grid points per side.
        #[arg(long, default_value_t = 6)]
        grid: usize,
        /// Side of the grid (mm).
        #[arg(long, default_value_t = 500.0)]
        size: f64,
        /// Tilt each pose's orientation by this much (deg) about x, -x, y, -y, z, -z in turn
        /// (0: all at the reference orientation; a serial arm needs a tilt to be identified).
        #[arg(long, default_value_t = 0.0)]
        tilt: f64,
        /// Choose this many poses by Bayesian D-optimality (greedy + exchange) among
        /// reachable candidates instead of writing the grid.
        #[arg(long)]
        optimal: Option<usize>,
        /// With --optimal: the candidate poses (a poses file); default: the 6 x 6 x 3 grid,
        /// each position at the reference orientation and tilted by --tilt-max/2 and --tilt-max.
        #[arg(long)]
        candidates: Option<PathBuf>,
        /// With --optimal and no --candidates: largest tilt of the candidates (deg).
        #[arg(long, default_value_t = 20.0)]
        tilt_max: f64,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// Nominal inverse kinematics: commands for target poses.
    Ik {
        #[arg(long, default_value = "paper")]
        robot: String,
        #[arg(long)]
        poses: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// Draws the virtual robot's source errors.
    Truth {
        #[arg(long, default_value = "paper")]
        robot: String,
        #[arg(long)]
        seed: u64,
        /// Scale of the default sigmas of paper-robot.md.
        #[arg(long, default_value_t = 1.0)]
        scale: f64,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// Sends commands to the virtual robot and writes what the virtual tracker sees.
    Simulate {
        #[arg(long, default_value = "paper")]
        robot: String,
        #[arg(long)]
        truth: PathBuf,
        #[arg(long)]
        commands: PathBuf,
        #[arg(long, default_value_t = 3)]
        reps: u32,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Tracker noise per point and axis (mm, 1 sigma).
        #[arg(long, default_value_t = 0.010)]
        tracker_sigma: f64,
        /// Per-visit joint noise: "default" (1.4e-3 mm, 1.4e-5 rad) or "LEG_MM,WRIST_RAD".
        #[arg(long, default_value = "default")]
        joint_noise: String,
        /// Probability that a reflector is lost on a visit.
        #[arg(long, default_value_t = 0.0)]
        lost_rate: f64,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// Identifies the irreducible source errors from measurements.
    Identify(IdentifyArgs),
    /// The multicollinearity diagnosis: condition indices and variance-decomposition proportions.
    Diagnose {
        #[arg(long, default_value = "paper")]
        robot: String,
        /// Measurements (their commands) or target poses (nominal IK) to diagnose.
        #[arg(long)]
        measurements: Option<PathBuf>,
        #[arg(long)]
        poses: Option<PathBuf>,
        /// paper (raw mm/rad columns) or unit (columns scaled to unit length).
        #[arg(long, default_value = "paper")]
        scaling: String,
        #[arg(long)]
        json: bool,
    },
    /// Compensated commands: what makes the identified model reach each target.
    Compensate {
        #[arg(long, default_value = "paper")]
        robot: String,
        #[arg(long)]
        params: PathBuf,
        #[arg(long)]
        poses: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// linear (paper eq. 38, one step) or iterated (Gauss-Newton to 1e-6 mm / 1e-9 rad).
        #[arg(long, default_value = "iterated")]
        method: String,
        #[arg(long)]
        force: bool,
    },
    /// The paper's experiment on the virtual robot: measure-identify-compensate loops,
    /// verification on two held-out layers, tables and an HTML report.
    Experiment {
        #[arg(long, default_value = "paper")]
        robot: String,
        #[arg(long, default_value_t = 5)]
        truth_seed: u64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 3)]
        loops: usize,
        /// Estimator: default (map), lm, ls, wls, stepwise-pca, ridge, tsvd, stepwise-pca-paper.
        #[arg(long, default_value = "default")]
        method: String,
        /// Folder for report.html (created; an existing report is kept unless --force).
        #[arg(long, default_value = "kinecal-experiment")]
        out: PathBuf,
        /// Repeat over N truth seeds (from --truth-seed; noise seed --seed + 1000 k) and report median / min / max.
        #[arg(long)]
        monte_carlo: Option<u64>,
        /// Identification poses of one's own (a poses file, e.g. from plan --optimal)
        /// instead of the grid tilted by --id-tilt.
        #[arg(long)]
        id_poses: Option<PathBuf>,
        /// Tilt (deg) of the identification grid (0: the paper's grid at one orientation).
        #[arg(long, default_value_t = 10.0)]
        id_tilt: f64,
        /// Skip the study of the verification error against the number of (D-optimal)
        /// poses (6 to 54, one map identification each; in the report and the JSON).
        #[arg(long)]
        no_pose_study: bool,
        #[arg(long)]
        force: bool,
        #[arg(long)]
        json: bool,
    },
    /// Compares the estimators on the virtual robot: one 108-pose data set per
    /// truth seed, held-out prediction error on the 72 verification poses.
    CompareMethods {
        #[arg(long, default_value = "paper")]
        robot: String,
        /// Truth seeds: "1-8" or "1,2,5".
        #[arg(long, default_value = "1-8")]
        seeds: String,
        #[arg(long)]
        json: bool,
        /// Run the whole experiment (this many loops, truth seed s, noise seed 1000 + s)
        /// per method and seed, and verify on every check set (paper, tilt10, tilt30,
        /// wide, high, random).
        #[arg(long)]
        loops: Option<usize>,
        /// With --loops: tilt (deg) of the identification grid.
        #[arg(long, default_value_t = 10.0)]
        tilt: f64,
        /// With --loops: the methods to compare, comma-separated (default: all).
        #[arg(long)]
        methods: Option<String>,
        /// With --loops: identification poses of one's own (a poses file).
        #[arg(long)]
        id_poses: Option<PathBuf>,
    },
    /// Predicted pose uncertainty of an identified model (map) at target poses: the
    /// posterior covariance of the source errors through B at the compensated commands.
    PredictUncertainty {
        #[arg(long, default_value = "paper")]
        robot: String,
        /// The identified parameters (identify --out).
        #[arg(long)]
        params: PathBuf,
        /// Their posterior covariance (identify --covariance).
        #[arg(long)]
        covariance: PathBuf,
        #[arg(long)]
        poses: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Accuracy and repeatability of measured poses against targets (Table 6, ISO 9283).
    Evaluate {
        #[arg(long, default_value = "paper")]
        robot: String,
        /// Tracker measurements (or use --truth with --commands for a perfect tracker).
        #[arg(long)]
        measurements: Option<PathBuf>,
        #[arg(long)]
        truth: Option<PathBuf>,
        #[arg(long)]
        commands: Option<PathBuf>,
        #[arg(long)]
        poses: PathBuf,
        /// Full pose from the reflectors: registration or plane (paper eqs. 18-23).
        #[arg(long, default_value = "registration")]
        full_pose: String,
        #[arg(long)]
        json: bool,
    },
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Model { robot, json } => cmd_model(&robot, json),
        Command::Jacobian {
            robot,
            commands,
            out,
            force,
        } => cmd_jacobian(&robot, &commands, &out, force),
        Command::Plan {
            robot,
            layers,
            grid,
            size,
            tilt,
            optimal,
            candidates,
            tilt_max,
            out,
            force,
        } => match optimal {
            Some(n) => cmd_plan_optimal(&robot, n, candidates.as_deref(), tilt_max, &out, force),
            None => cmd_plan(&robot, &layers, grid, size, tilt, &out, force),
        },
        Command::Ik {
            robot,
            poses,
            out,
            force,
        } => cmd_ik(&robot, &poses, &out, force),
        Command::Truth {
            robot,
            seed,
            scale,
            out,
            force,
        } => cmd_truth(&robot, seed, scale, &out, force),
        Command::Simulate {
            robot,
            truth,
            commands,
            reps,
            seed,
            tracker_sigma,
            joint_noise,
            lost_rate,
            out,
            force,
        } => {
            let mut s = TrackerSettings {
                reps,
                tracker_sigma,
                lost_rate,
                ..TrackerSettings::default()
            };
            if joint_noise != "default" {
                let v: Vec<f64> = joint_noise
                    .split(',')
                    .map(|x| x.trim().parse::<f64>())
                    .collect::<std::result::Result<_, _>>()
                    .with_context(|| format!("--joint-noise '{joint_noise}': expected 'default' or 'LEG_MM,WRIST_RAD'"))?;
                if v.len() != 2 || v.iter().any(|x| !x.is_finite() || *x < 0.0) {
                    bail!("--joint-noise '{joint_noise}': expected two non-negative numbers 'LEG_MM,WRIST_RAD'");
                }
                (s.prismatic_noise, s.revolute_noise) = (v[0], v[1]);
            }
            if !(0.0..1.0).contains(&lost_rate) {
                bail!("--lost-rate {lost_rate}: must be in [0, 1)");
            }
            if !(tracker_sigma.is_finite() && tracker_sigma >= 0.0) {
                bail!("--tracker-sigma {tracker_sigma}: must be a non-negative number (mm)");
            }
            if reps == 0 || reps > 1000 {
                bail!("--reps {reps}: between 1 and 1000 measurements per pose");
            }
            cmd_simulate(&robot, &truth, &commands, &s, seed, &out, force)
        }
        Command::Identify(args) => cmd_identify(&args),
        Command::Diagnose {
            robot,
            measurements,
            poses,
            scaling,
            json,
        } => cmd_diagnose(
            &robot,
            measurements.as_deref(),
            poses.as_deref(),
            &scaling,
            json,
        ),
        Command::Compensate {
            robot,
            params,
            poses,
            out,
            method,
            force,
        } => cmd_compensate(&robot, &params, &poses, &out, &method, force),
        Command::Experiment {
            robot,
            truth_seed,
            seed,
            loops,
            method,
            out,
            monte_carlo,
            id_poses,
            id_tilt,
            no_pose_study,
            force,
            json,
        } => {
            let method = if method == "default" {
                kinecal::identification::Method::Map
            } else {
                kinecal::identification::Method::parse(&method)?
            };
            if loops == 0 {
                bail!("--loops 0: at least one measure-identify-compensate loop");
            }
            let settings = kinecal::study::experiment::ExperimentSettings {
                truth_seed,
                seed,
                loops,
                method,
                id_tilt_deg: id_tilt,
                plan: experiment_plan(&robot, id_poses.as_deref(), id_tilt)?,
                pose_study: !no_pose_study,
                ..Default::default()
            };
            match monte_carlo {
                Some(n) => cmd_monte_carlo(&robot, &settings, n, json),
                None => cmd_experiment(&robot, &settings, &out, force, json),
            }
        }
        Command::CompareMethods {
            robot,
            seeds,
            json,
            loops,
            tilt,
            methods,
            id_poses,
        } => match loops {
            Some(loops) => cmd_compare_experiments(
                &robot,
                &parse_seeds(&seeds)?,
                loops,
                tilt,
                methods.as_deref(),
                id_poses.as_deref(),
                json,
            ),
            None => cmd_compare(&robot, &parse_seeds(&seeds)?, json),
        },
        Command::PredictUncertainty {
            robot,
            params,
            covariance,
            poses,
            json,
        } => cmd_predict_uncertainty(&robot, &params, &covariance, &poses, json),
        Command::Evaluate {
            robot,
            measurements,
            truth,
            commands,
            poses,
            full_pose,
            json,
        } => cmd_evaluate(
            &robot,
            measurements.as_deref(),
            truth.as_deref(),
            commands.as_deref(),
            &poses,
            &full_pose,
            json,
        ),
    }
}

fn robot(spec: &str) -> Result<Model> {
    load_robot(spec).with_context(|| format!("loading robot '{spec}'"))
}

fn write_out(path: &Path, content: &str, force: bool) -> Result<()> {
    io::write_new(path, content, force)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

fn cmd_model(spec: &str, json: bool) -> Result<()> {
    let model = robot(spec)?;
    let poses = excitation_poses(&model).context("excitation poses")?;
    let geom = Geometry::nominal(&model);
    let (h, _) = identification_jacobian(&geom, &poses)?;
    let id = analyse(&model, &h);
    let (fd_dev, fd_where) = kinecal::error_model::finite_difference_check(&geom, &poses)?;
    let names: Vec<&str> = id
        .irreducible
        .iter()
        .map(|&i| model.parameters[i].name.as_str())
        .collect();
    let limbs = per_limb(&model, &id);
    if json {
        let per: serde_json::Map<String, serde_json::Value> =
            limbs.iter().map(|(l, c)| (l.clone(), json!(c))).collect();
        let out = json!({
            "robot": model.name,
            "parameters": model.n_parameters(),
            "structurally_zero": id.zero.len(),
            "irreducible": id.rank,
            "irreducible_names": names,
            "per_limb": per,
            "singular_values": id.singular_values,
            "rank_gap": id.gap,
            "poses": poses.len(),
            "fd_max_rel_dev": fd_dev,
            "practically_unidentifiable": flat_json(&model, &plan_flat_directions(&model, &poses, 0.010, 3)?),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "robot {} — {} limbs, {} actuated joints, {} source errors",
        model.name,
        model.limbs.len(),
        model.n_commands(),
        model.n_parameters()
    );
    for (l, limb) in model.limbs.iter().enumerate() {
        let joints: Vec<String> = limb
            .joints
            .iter()
            .map(|j| {
                format!(
                    "{}({}{})",
                    j.name,
                    if j.kind == kinecal::robot::JointKind::Revolute {
                        "R"
                    } else {
                        "P"
                    },
                    if j.actuated { ", actuated" } else { "" }
                )
            })
            .collect();
        let role = if l == model.main {
            "main"
        } else if limb.closes_on_platform {
            "closes on platform"
        } else {
            ""
        };
        println!("  {} [{role}]: {}", limb.name, joints.join(" "));
    }
    println!(
        "\nidentification Jacobian H: {} x {} at {} poses; {} structurally zero columns",
        h.nrows(),
        h.ncols(),
        poses.len(),
        id.zero.len()
    );
    println!(
        "irreducible source errors: {} (singular-value gap {:.2e} after the {}th)",
        id.rank, id.gap, id.rank
    );
    for (l, (name, count)) in limbs.iter().enumerate() {
        let members: Vec<String> = id
            .irreducible
            .iter()
            .filter(|&&i| model.parameters[i].limb() == l)
            .map(|&i| {
                format!(
                    "{} ({})",
                    model.parameters[i].name, model.parameters[i].paper
                )
            })
            .collect();
        println!("  {name}: {count}\n    {}", members.join(", "));
    }
    let s0 = id.singular_values.first().copied().unwrap_or(1.0);
    let lo = id.rank.saturating_sub(8);
    let hi = (id.rank + 4).min(id.singular_values.len());
    println!("\nsingular values of the unit-scaled live columns around the cut (σ/σ1):");
    for k in lo..hi {
        let mark = if k + 1 == id.rank { "  <- rank" } else { "" };
        println!("  σ{:<3} {:.3e}{mark}", k + 1, id.singular_values[k] / s0);
    }
    println!(
        "\nanalytic B vs finite differences, max relative deviation: {fd_dev:.2e} ({fd_where})"
    );
    print!(
        "\nnoise-aware identifiability at these poses (tracker 0.010 mm, 3 repeats, priors of the description):\n{}",
        kinecal::identification::practical::flat_directions_text(
            &model,
            &plan_flat_directions(&model, &poses, 0.010, 3)?
        )
    );
    Ok(())
}

fn cmd_jacobian(spec: &str, commands: &Path, out: &Path, force: bool) -> Result<()> {
    let model = robot(spec)?;
    let rows = io::read_commands(&model, commands)?;
    let geom = Geometry::nominal(&model);
    let poses = poses_from_commands(&geom, &rows)?;
    let (h, _) = identification_jacobian(&geom, &poses)?;
    let mut s = String::from("pose,row");
    for p in &model.parameters {
        s.push(',');
        s.push_str(&p.name);
    }
    s.push('\n');
    for (k, r) in rows.iter().enumerate() {
        for row in 0..6 {
            s.push_str(&format!("{},{row}", r.id));
            for c in 0..h.ncols() {
                s.push_str(&format!(",{:.12e}", h[(6 * k + row, c)]));
            }
            s.push('\n');
        }
    }
    write_out(out, &s, force)
}

/// The poses commanded: nominal forward kinematics of each command row.
fn poses_from_commands(geom: &Geometry, rows: &[CommandRow]) -> Result<Vec<PoseCommand>> {
    rows.iter()
        .map(|r| {
            let s = forward_kinematics(geom, &r.commands, None)
                .with_context(|| format!("pose '{}'", r.id))?;
            Ok(PoseCommand {
                commands: r.commands.clone(),
                reference: s.measurement,
            })
        })
        .collect()
}

fn cmd_plan(
    spec: &str,
    layers: &[f64],
    grid: usize,
    size: f64,
    tilt: f64,
    out: &Path,
    force: bool,
) -> Result<()> {
    let model = robot(spec)?;
    if grid == 0 || !(size.is_finite() && size >= 0.0) || layers.iter().any(|z| !z.is_finite()) {
        bail!("--grid must be at least 1, --size and --layers finite numbers (mm)");
    }
    if grid > 1 && size <= 0.0 {
        bail!("--size {size}: a {grid} x {grid} grid needs a positive size (mm)");
    }
    let mut sorted = layers.to_vec();
    sorted.sort_by(f64::total_cmp);
    if sorted.windows(2).any(|w| w[0] == w[1]) || layers.is_empty() {
        bail!("--layers: give at least one layer, each once");
    }
    if !(tilt.is_finite() && tilt.abs() < 90.0) {
        bail!("--tilt {tilt}: degrees, less than 90");
    }
    let plan =
        kinecal::study::plan::tilted_grid_plan(&model, layers, grid, size, tilt.to_radians());
    let poses: Vec<TargetPose> = plan;
    write_out(
        out,
        &io::format_poses(&poses, &reference_pose(&model)),
        force,
    )?;
    eprintln!("{} poses", poses.len());
    Ok(())
}

fn read_targets(model: &Model, path: &Path) -> Result<Vec<TargetPose>> {
    Ok(io::read_poses(path, &reference_pose(model))?)
}

fn cmd_ik(spec: &str, poses: &Path, out: &Path, force: bool) -> Result<()> {
    let model = robot(spec)?;
    let targets = read_targets(&model, poses)?;
    let ik = kinecal::ik::closed_form::NominalIk::for_model(&model);
    let mut rows = Vec::with_capacity(targets.len());
    for t in &targets {
        let c = ik.solve(&model, &t.pose, &t.id)?;
        rows.push(CommandRow {
            id: t.id.clone(),
            commands: c,
        });
    }
    write_out(out, &io::format_commands(&model, &rows), force)
}

fn cmd_truth(spec: &str, seed: u64, scale: f64, out: &Path, force: bool) -> Result<()> {
    let model = robot(spec)?;
    if !(scale.is_finite() && scale >= 0.0) {
        bail!("--scale {scale}: must be a finite number >= 0");
    }
    let values = draw_truth(&model, &TruthSigmas::default().scaled(scale), seed);
    let file = ParameterFile {
        robot: model.name.clone(),
        values,
        standard_errors: vec![None; model.n_parameters()],
        unidentifiable: Vec::new(),
        comment: format!("kinecal truth --robot {spec} --seed {seed} --scale {scale}\nvirtual robot source errors (paper-robot.md sigmas x {scale})"),
    };
    write_out(out, &io::format_parameters(&model, &file), force)
}

fn cmd_simulate(
    spec: &str,
    truth: &Path,
    commands: &Path,
    s: &TrackerSettings,
    seed: u64,
    out: &Path,
    force: bool,
) -> Result<()> {
    let model = robot(spec)?;
    let t = io::read_parameters(&model, truth)?;
    let geom = Geometry::new(&model, &t.values)?;
    let rows = io::read_commands(&model, commands)?;
    let cmds: Vec<(String, Vec<f64>)> = rows.into_iter().map(|r| (r.id, r.commands)).collect();
    let sim = simulate_measurements(&geom, &cmds, s, seed)?;
    write_out(out, &io::format_measurements(&model, &sim), force)
}

fn parse_full_pose(s: &str) -> Result<kinecal::measurement::FullPose> {
    match s {
        "registration" => Ok(kinecal::measurement::FullPose::Registration),
        "plane" => Ok(kinecal::measurement::FullPose::Plane),
        _ => bail!("--full-pose '{s}': expected 'registration' or 'plane'"),
    }
}

fn parse_scaling(s: &str) -> Result<kinecal::identification::diagnosis::Scaling> {
    match s {
        "paper" => Ok(kinecal::identification::diagnosis::Scaling::Paper),
        "unit" => Ok(kinecal::identification::diagnosis::Scaling::Unit),
        _ => bail!("scaling '{s}': expected 'paper' or 'unit'"),
    }
}

fn cmd_identify(a: &IdentifyArgs) -> Result<()> {
    use kinecal::identification::{identify, measured_poses, Method, Options};
    let model = robot(&a.robot)?;
    if a.out.exists() && !a.force {
        bail!("{} exists; pass --force to overwrite it", a.out.display());
    }
    let method = Method::parse(&a.method)?;
    if !(a.tracker_sigma.is_finite() && a.tracker_sigma > 0.0) {
        bail!(
            "--tracker-sigma {}: must be a positive number (mm)",
            a.tracker_sigma
        );
    }
    let opts = Options {
        method,
        iterations: a.iterations,
        tracker_sigma: a.tracker_sigma,
        pca_scaling: parse_scaling(&a.pca_scaling).context("--pca-scaling")?,
        pca_drop: a.pca_drop,
    };
    let data = io::read_measurements(&model, &a.measurements)?;
    for w in &data.warnings {
        eprintln!("warning: {w}");
    }
    let init = match &a.initial {
        Some(p) => io::read_parameters(&model, p)?.values,
        None => vec![0.0; model.n_parameters()],
    };
    let poses = measured_poses(&model, &data.rows, parse_full_pose(&a.full_pose)?)?;
    let est = if a.robust {
        identify_robust_cli(&model, &poses, &data.rows, &init, &opts)?
    } else {
        identify(&model, &poses, &init, &opts)?
    };
    if let Some(path) = &a.covariance {
        write_covariance(&model, &est, path, a.force)?;
    }
    for w in &est.warnings {
        eprintln!("warning: {w}");
    }
    for n in &est.notes {
        eprintln!("note: {n}");
    }
    let estimated: std::collections::HashSet<usize> = est.estimated.iter().copied().collect();
    let file = ParameterFile {
        robot: model.name.clone(),
        values: est.values.clone(),
        standard_errors: est.standard_errors.clone(),
        unidentifiable: (0..model.n_parameters()).filter(|i| !estimated.contains(i)).collect(),
        comment: format!(
            "kinecal identify --robot {} --measurements {} --method {} --iterations {}\n{} poses; {} irreducible source errors; residual RMS {:.4} mm / {:.5} deg\nunidentifiable parameters keep their initial value (0 from nominal)",
            a.robot,
            a.measurements.display(),
            method.name(),
            a.iterations,
            poses.len(),
            est.identifiability.rank,
            est.residual_rms.0,
            est.residual_rms.1.to_degrees()
        ),
    };
    write_out(&a.out, &io::format_parameters(&model, &file), a.force)?;
    let summary = json!({
        "method": method.name(),
        "poses": poses.len(),
        "irreducible": est.identifiability.rank,
        "estimated": est.estimated.len(),
        "residual_rms_mm": est.residual_rms.0,
        "residual_rms_deg": est.residual_rms.1.to_degrees(),
        "notes": est.notes,
        "practically_unidentifiable": flat_json(&model, &est.flat),
    });
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{}: {} poses, {} irreducible source errors, residual RMS {:.4} mm / {:.5} deg",
            method.name(),
            poses.len(),
            est.identifiability.rank,
            est.residual_rms.0,
            est.residual_rms.1.to_degrees()
        );
        print!(
            "{}",
            kinecal::identification::practical::flat_directions_text(&model, &est.flat)
        );
    }
    Ok(())
}

fn cmd_diagnose(
    spec: &str,
    meas: Option<&Path>,
    poses: Option<&Path>,
    scaling: &str,
    json: bool,
) -> Result<()> {
    use kinecal::identification::diagnosis::diagnose;
    let model = robot(spec)?;
    let scaling = parse_scaling(scaling).context("--scaling")?;
    let commands: Vec<Vec<f64>> = match (meas, poses) {
        (Some(m), None) => {
            let data = io::read_measurements(&model, m)?;
            let mp = kinecal::identification::measured_poses(
                &model,
                &data.rows,
                kinecal::measurement::FullPose::Registration,
            )?;
            mp.into_iter().map(|p| p.commands).collect()
        }
        (None, Some(p)) => {
            let ik = kinecal::ik::closed_form::NominalIk::for_model(&model);
            let targets = read_targets(&model, p)?;
            targets
                .iter()
                .map(|t| ik.solve(&model, &t.pose, &t.id))
                .collect::<kinecal::Result<_>>()?
        }
        _ => bail!("give one of --measurements or --poses"),
    };
    let geom = Geometry::nominal(&model);
    let refs: Vec<&[f64]> = commands.iter().map(|c| c.as_slice()).collect();
    let rows = kinecal::error_model::pose_rows(&geom, &refs, None)?;
    let h = kinecal::error_model::stack(&rows, model.n_parameters());
    let id = analyse(&model, &h);
    let d = diagnose(&model, &h, &id.irreducible, scaling);
    // noise-aware identifiability beside the CIVDP: the paper's tracker (0.010 mm, 3 repeats)
    let pose_commands: Vec<PoseCommand> = rows
        .iter()
        .zip(&commands)
        .map(|(r, c)| PoseCommand {
            commands: c.clone(),
            reference: r.state.measurement,
        })
        .collect();
    let flat = plan_flat_directions(&model, &pose_commands, 0.010, 3)?;
    if json {
        let mut v = diagnosis_json(&model, &d);
        v["practically_unidentifiable"] = flat_json(&model, &flat);
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    print!("{}", kinecal::report::diagnosis_text(&model, &d));
    print!(
        "\nnoise-aware identifiability (tracker 0.010 mm, 3 repeats, priors of the robot description):\n{}",
        kinecal::identification::practical::flat_directions_text(&model, &flat)
    );
    Ok(())
}

fn diagnosis_json(
    model: &Model,
    d: &kinecal::identification::diagnosis::Diagnosis,
) -> serde_json::Value {
    let limbs: Vec<serde_json::Value> = d
        .limbs
        .iter()
        .map(|l| {
            let names: Vec<&str> = l.civdp.columns.iter().map(|&i| model.parameters[i].name.as_str()).collect();
            let groups: Vec<serde_json::Value> = l
                .groups
                .iter()
                .map(|g| json!({"condition_index": g.condition_index, "parameters": g.parameters.iter().map(|&i| model.parameters[i].name.as_str()).collect::<Vec<_>>()}))
                .collect();
            json!({"limb": l.limb, "parameters": names, "condition_indices": l.civdp.condition_indices, "relationships": l.relationships, "groups": groups, "proportions": l.civdp.proportions})
        })
        .collect();
    json!({"scaling": d.scaling, "kappa_j": d.kappa_j, "threshold": d.threshold, "limbs": limbs})
}

fn cmd_compensate(
    spec: &str,
    params: &Path,
    poses: &Path,
    out: &Path,
    method: &str,
    force: bool,
) -> Result<()> {
    use kinecal::compensation::{CompensationMethod, Compensator};
    let model = robot(spec)?;
    let method = match method {
        "linear" => CompensationMethod::Linear,
        "iterated" => CompensationMethod::Iterated,
        _ => bail!("--method '{method}': expected 'linear' or 'iterated'"),
    };
    if out.exists() && !force {
        bail!("{} exists; pass --force to overwrite it", out.display());
    }
    let p = io::read_parameters(&model, params)?;
    let comp = Compensator::new(&model, &p.values, method)?;
    // streamed in chunks into a partial file, renamed over --out only when every pose succeeded
    let partial = PathBuf::from(format!("{}.kinecal-partial", out.display()));
    if partial.exists() {
        bail!(
            "{} exists (left by an interrupted run?); remove it first",
            partial.display()
        );
    }
    let total = std::fs::read(poses)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count())
        .unwrap_or(0);
    let mut stream = io::PoseStream::open(poses, &reference_pose(&model))?;
    let pb = progress_bar(total as u64, "compensating");
    pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    let start = std::time::Instant::now();
    let shown = std::sync::atomic::AtomicBool::new(false);
    let result = (|| -> Result<(usize, Vec<String>)> {
        use std::io::Write;
        let file = std::fs::File::create(&partial)
            .with_context(|| format!("creating {}", partial.display()))?;
        let mut w = std::io::BufWriter::new(file);
        w.write_all(io::command_header(&model).as_bytes())?;
        let mut failures = Vec::new();
        loop {
            let chunk = stream.next_chunk(10_000)?;
            if chunk.is_empty() {
                break;
            }
            let results = comp.compensate_batch(&chunk, &|n| {
                pb.inc(n);
                if start.elapsed().as_secs_f64() > 1.0
                    && !shown.swap(true, std::sync::atomic::Ordering::Relaxed)
                {
                    pb.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                }
            });
            let mut rows = Vec::with_capacity(results.len());
            for r in results {
                match r {
                    Ok(row) => rows.push(row),
                    Err(e) => failures.push(e.to_string()),
                }
            }
            let mut text = String::new();
            io::append_commands(&mut text, &model, &rows);
            w.write_all(text.as_bytes())?;
        }
        w.flush()?;
        let n = stream.finish()?;
        Ok((n, failures))
    })();
    pb.finish_and_clear();
    let (n, failures) = match result {
        Ok(r) => r,
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            return Err(e);
        }
    };
    if !failures.is_empty() {
        let _ = std::fs::remove_file(&partial);
        for f in failures.iter().take(20) {
            eprintln!("  {f}");
        }
        bail!(
            "{} of {n} poses could not be compensated; nothing written",
            failures.len()
        );
    }
    if out.exists() && !force {
        let _ = std::fs::remove_file(&partial);
        bail!("{} exists; pass --force to overwrite it", out.display());
    }
    if let Err(e) = std::fs::rename(&partial, out) {
        let _ = std::fs::remove_file(&partial);
        return Err(e).with_context(|| format!("writing {}", out.display()));
    }
    eprintln!("wrote {} ({n} poses)", out.display());
    Ok(())
}

fn cmd_experiment(
    spec: &str,
    settings: &kinecal::study::experiment::ExperimentSettings,
    out: &Path,
    force: bool,
    json: bool,
) -> Result<()> {
    let model = robot(spec)?;
    let report = out.join("report.html");
    if report.exists() && !force {
        bail!("{} exists; pass --force to overwrite it", report.display());
    }
    for f in ["truth.toml", "params.toml"] {
        if out.join(f).exists() && !force {
            bail!(
                "{} exists; pass --force to overwrite it",
                out.join(f).display()
            );
        }
    }
    let r = kinecal::study::experiment::run_experiment(&model, settings)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let html = kinecal::report::html::experiment_html(
        &model,
        &r,
        &format!(
            "kinecal experiment --robot {spec} --truth-seed {} --seed {} --loops {} --method {}",
            settings.truth_seed,
            settings.seed,
            settings.loops,
            settings.method.name()
        ),
    );
    io::write_new(&report, &html, force)?;
    write_experiment_files(&model, &r, spec, out, force)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&kinecal::report::experiment_json(&model, &r))?
        );
    } else {
        print!("{}", kinecal::report::experiment_text(&model, &r));
        println!(
            "
report: {}",
            report.display()
        );
    }
    Ok(())
}

fn cmd_monte_carlo(
    spec: &str,
    settings: &kinecal::study::experiment::ExperimentSettings,
    n: u64,
    json: bool,
) -> Result<()> {
    use kinecal::study::evaluation::Stats;
    use kinecal::study::experiment::{median, monte_carlo};
    let model = robot(spec)?;
    if n == 0 {
        bail!("--monte-carlo 0: at least one run");
    }
    let pb = progress_bar(n, "experiments");
    let runs = monte_carlo(&model, settings, n, &|| pb.inc(1))?;
    pb.finish_and_clear();
    type Field = (&'static str, fn(&Stats) -> f64);
    let fields: [Field; 4] = [
        ("pos_max_mm", |s| s.pos_max_mm),
        ("pos_mean_mm", |s| s.pos_mean_mm),
        ("ori_max_deg", |s| s.ori_max_deg),
        ("ori_mean_deg", |s| s.ori_mean_deg),
    ];
    let summary = |pick: fn(&(Stats, Stats)) -> &Stats| -> Vec<(&str, f64, f64, f64)> {
        fields
            .iter()
            .map(|(key, f)| {
                let v: Vec<f64> = runs.iter().map(|r| f(pick(r))).collect();
                let (lo, hi) = v
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                        (a.min(*x), b.max(*x))
                    });
                (*key, median(&v), lo, hi)
            })
            .collect()
    };
    let before = summary(|r| &r.0);
    let after = summary(|r| &r.1);
    if json {
        let obj = |rows: &[(&str, f64, f64, f64)]| -> serde_json::Value {
            rows.iter()
                .map(|(k, m, lo, hi)| (k.to_string(), json!({"median": m, "min": lo, "max": hi})))
                .collect::<serde_json::Map<_, _>>()
                .into()
        };
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"runs": n, "method": settings.method.name(), "loops": settings.loops, "before": obj(&before), "after": obj(&after)})
            )?
        );
    } else {
        println!(
            "{n} experiments (truth seeds {}..{}), method {}, {} loops; verification poses, noise-free",
            settings.truth_seed,
            settings.truth_seed + n - 1,
            settings.method.name(),
            settings.loops
        );
        println!(
            "{:>7} {:>13} | {:>10} {:>10} {:>10}",
            "", "", "median", "min", "max"
        );
        for (when, rows) in [("before", &before), ("after", &after)] {
            for (key, m, lo, hi) in rows.iter() {
                println!("{when:>7} {key:>13} | {m:>10.4} {lo:>10.4} {hi:>10.4}");
            }
        }
    }
    Ok(())
}

fn parse_seeds(s: &str) -> Result<Vec<u64>> {
    let bad = || anyhow::anyhow!("--seeds '{s}': expected a range 'A-B' or a list 'A,B,C'");
    if let Some((a, b)) = s.split_once('-') {
        let (a, b): (u64, u64) = (
            a.trim().parse().map_err(|_| bad())?,
            b.trim().parse().map_err(|_| bad())?,
        );
        if a > b {
            return Err(bad());
        }
        if b - a >= 10_000 {
            bail!("--seeds '{s}': at most 10000 seeds");
        }
        return Ok((a..=b).collect());
    }
    s.split(',')
        .map(|x| x.trim().parse().map_err(|_| bad()))
        .collect()
}

fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::new(len);
    pb.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({elapsed})")
            .expect("static template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

fn cmd_compare(spec: &str, seeds: &[u64], json: bool) -> Result<()> {
    use kinecal::identification::Method;
    use kinecal::study::experiment::{compare_methods, median};
    let model = robot(spec)?;
    let pb = progress_bar(seeds.len() as u64, "seeds");
    let runs = compare_methods(
        &model,
        seeds,
        &Method::ALL,
        &TrackerSettings::default(),
        &|| pb.inc(1),
    )?;
    pb.finish_and_clear();
    if json {
        println!("{}", serde_json::to_string_pretty(&runs)?);
        return Ok(());
    }
    println!("median over truth seeds {seeds:?} (108 identification poses x 3 reps; prediction on the 72 verification poses, noise-free)");
    println!(
        "{:>13} | {:>11} {:>12} | {:>12} {:>13} {:>12} {:>13}",
        "method",
        "|dx| mm max",
        "|dx| deg max",
        "pos max mm",
        "pos mean mm",
        "ori max deg",
        "ori mean deg"
    );
    for m in Method::ALL {
        let r: Vec<_> = runs.iter().filter(|r| r.method == m.name()).collect();
        let med = |f: fn(&kinecal::study::experiment::MethodRun) -> f64| {
            median(&r.iter().map(|x| f(x)).collect::<Vec<_>>())
        };
        println!(
            "{:>13} | {:>11.4} {:>12.4} | {:>12.4} {:>13.4} {:>12.4} {:>13.4}",
            m.name(),
            med(|x| x.param_err_mm),
            med(|x| x.param_err_deg),
            med(|x| x.pred_pos_max_mm),
            med(|x| x.pred_pos_mean_mm),
            med(|x| x.pred_ori_max_deg),
            med(|x| x.pred_ori_mean_deg)
        );
    }
    Ok(())
}

fn cmd_evaluate(
    spec: &str,
    meas: Option<&Path>,
    truth: Option<&Path>,
    commands: Option<&Path>,
    poses: &Path,
    full_pose: &str,
    json: bool,
) -> Result<()> {
    let model = robot(spec)?;
    let targets = read_targets(&model, poses)?;
    let eval = match (meas, truth, commands) {
        (Some(m), None, None) => {
            let data = io::read_measurements(&model, m)?;
            for w in &data.warnings {
                eprintln!("warning: {w}");
            }
            evaluate_measurements(&model, &data.rows, &targets, parse_full_pose(full_pose)?)?
        }
        (None, Some(t), Some(c)) => {
            let t = io::read_parameters(&model, t)?;
            let geom = Geometry::new(&model, &t.values)?;
            let rows = io::read_commands(&model, c)?;
            let by_id: std::collections::HashMap<&str, &TargetPose> =
                targets.iter().map(|t| (t.id.as_str(), t)).collect();
            let mut results = Vec::with_capacity(rows.len());
            for r in &rows {
                let target = by_id.get(r.id.as_str()).with_context(|| {
                    format!("pose '{}' of the commands is not among the targets", r.id)
                })?;
                let s = forward_kinematics(&geom, &r.commands, None)
                    .with_context(|| format!("pose '{}'", r.id))?;
                results.push(pose_result(&r.id, &target.pose, &[s.measurement]));
            }
            summarise(results)
        }
        _ => bail!("give either --measurements, or --truth with --commands"),
    };
    print_evaluation(&eval, json)
}

fn print_evaluation(eval: &Evaluation, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(eval)?);
        return Ok(());
    }
    println!(
        "{:>8} {:>5} | {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} | {:>8} {:>8} {:>8} {:>8}",
        "layer",
        "poses",
        "pos max",
        "pos mean",
        "pos rms",
        "ori max",
        "ori mean",
        "ori rms",
        "RP mm",
        "RP deg",
        "l̄ mm",
        "l̄ deg"
    );
    println!(
        "{:>8} {:>5} | {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} |",
        "z mm", "", "mm", "mm", "mm", "deg", "deg", "deg"
    );
    let line = |name: &str, s: &Stats| {
        println!(
            "{name:>8} {:>5} | {:>9.4} {:>9.4} {:>9.4} | {:>9.4} {:>9.4} {:>9.4} | {:>8.4} {:>8.4} {:>8.4} {:>8.4}",
            s.poses, s.pos_max_mm, s.pos_mean_mm, s.pos_rms_mm, s.ori_max_deg, s.ori_mean_deg, s.ori_rms_deg, s.rp_mm, s.rp_deg, s.lbar_mm, s.lbar_deg
        )
    };
    for (k, s) in &eval.layers {
        line(k, s);
    }
    line("all", &eval.all);
    Ok(())
}

/// `compare-methods --loops N`: the experiment per method and truth seed,
/// every check set.
fn cmd_compare_experiments(
    spec: &str,
    seeds: &[u64],
    loops: usize,
    tilt: f64,
    methods: Option<&str>,
    id_poses: Option<&Path>,
    json: bool,
) -> Result<()> {
    use kinecal::identification::Method;
    use kinecal::study::compare::{compare_experiments, comparison_table};
    let model = robot(spec)?;
    if loops == 0 {
        bail!("--loops 0: at least one measure-identify-compensate loop");
    }
    if !(tilt.is_finite() && (0.0..90.0).contains(&tilt)) {
        bail!("--tilt {tilt}: degrees, at least 0 and less than 90");
    }
    let methods: Vec<Method> = match methods {
        None => Method::ALL.to_vec(),
        Some(list) => list
            .split(',')
            .map(|m| Method::parse(m.trim()))
            .collect::<kinecal::Result<_>>()?,
    };
    let base = kinecal::study::experiment::ExperimentSettings {
        loops,
        id_tilt_deg: tilt,
        plan: experiment_plan(spec, id_poses, tilt)?,
        ..Default::default()
    };
    let pb = progress_bar((seeds.len() * methods.len()) as u64, "experiments");
    let runs = compare_experiments(&model, seeds, &methods, &base, &|| pb.inc(1))?;
    pb.finish_and_clear();
    if json {
        println!("{}", serde_json::to_string_pretty(&runs)?);
        return Ok(());
    }
    println!(
        "median over truth seeds {seeds:?} (noise seed 1000 + s) of the max error, {loops} loop(s), identification grid tilted {tilt}°; compensated, noise-free, against the truth"
    );
    print!("{}", comparison_table(&runs, &methods));
    Ok(())
}

/// The practically unidentifiable directions as JSON: name, members, ratio.
fn flat_json(
    model: &Model,
    flat: &[kinecal::identification::practical::FlatDirection],
) -> serde_json::Value {
    flat.iter()
        .map(|f| {
            json!({
                "name": f.name(model),
                "parameters": f.parameters.iter().map(|&i| model.parameters[i].name.as_str()).collect::<Vec<_>>(),
                "weights": f.weights,
                "data_over_prior_sigma": f.ratio,
            })
        })
        .collect::<Vec<_>>()
        .into()
}

/// The flat directions of poses at given commands before any measurement
/// (nominal robot, tracker noise `sigma` mm, `reps` repeats), on the data's
/// irreducible set.
fn plan_flat_directions(
    model: &Model,
    poses: &[PoseCommand],
    sigma: f64,
    reps: usize,
) -> Result<Vec<kinecal::identification::practical::FlatDirection>> {
    use kinecal::identification::practical::{flat_directions, whitened_plan_jacobian};
    let wh = whitened_plan_jacobian(model, poses, sigma, reps)?;
    let id = analyse(model, &wh);
    Ok(flat_directions(
        &wh,
        &id.irreducible,
        &model.prior_sigmas,
        1.0,
    ))
}

/// `experiment --out DIR`: DIR/truth.toml (the virtual robot) and
/// DIR/params.toml (the final estimate), for `compensate` and `evaluate --truth`.
fn write_experiment_files(
    model: &Model,
    r: &kinecal::study::experiment::ExperimentResult,
    spec: &str,
    out: &Path,
    force: bool,
) -> Result<()> {
    let s = &r.settings;
    let truth = ParameterFile {
        robot: model.name.clone(),
        values: r.truth.clone(),
        standard_errors: vec![None; model.n_parameters()],
        unidentifiable: Vec::new(),
        comment: format!(
            "kinecal experiment --robot {spec} --truth-seed {}: the virtual robot's source errors",
            s.truth_seed
        ),
    };
    io::write_new(
        &out.join("truth.toml"),
        &io::format_parameters(model, &truth),
        force,
    )?;
    let estimate = r
        .loops
        .last()
        .map_or(vec![0.0; model.n_parameters()], |l| l.estimate.clone());
    let params = ParameterFile {
        robot: model.name.clone(),
        values: estimate,
        standard_errors: vec![None; model.n_parameters()],
        unidentifiable: Vec::new(),
        comment: format!(
            "kinecal experiment --robot {spec} --truth-seed {} --seed {} --loops {} --method {}: the final estimate",
            s.truth_seed,
            s.seed,
            s.loops,
            s.method.name()
        ),
    };
    io::write_new(
        &out.join("params.toml"),
        &io::format_parameters(model, &params),
        force,
    )?;
    Ok(())
}

/// `identify --robust`: reweighted MAP; prints each outlier with its reflector.
fn identify_robust_cli(
    model: &Model,
    poses: &[kinecal::identification::MeasuredPose],
    rows: &[kinecal::measurement::MeasurementRow],
    init: &[f64],
    opts: &kinecal::identification::Options,
) -> Result<kinecal::identification::Identification> {
    use kinecal::identification::robust::{identify_robust, name_reflectors};
    let reference = kinecal::identification::Reference::new(model)?;
    let mut r = identify_robust(model, &reference, poses, init, opts)?;
    name_reflectors(
        model,
        &r.identification.values,
        poses,
        rows,
        &mut r.outliers,
    )?;
    for o in &r.outliers {
        let reflector = o.reflector.map_or(String::new(), |(i, e)| {
            format!(
                ", reflector m{} is {e:.3} mm from the model's prediction",
                i + 1
            )
        });
        eprintln!(
            "outlier: pose {} residual {:.4} mm / {:.4} deg ({:.0}x the typical pose), weight {:.2}{reflector}",
            o.pose, o.residual_mm, o.residual_deg, o.normalised / kinecal::identification::robust::CHI6_MEDIAN, o.weight
        );
    }
    Ok(r.identification)
}

/// The posterior covariance (mm, rad) as CSV: a `parameter` column, then one
/// column per source error, canonical names.
fn write_covariance(
    model: &Model,
    est: &kinecal::identification::Identification,
    path: &Path,
    force: bool,
) -> Result<()> {
    let Some(cov) = &est.covariance else {
        bail!("--covariance: only the map estimator has a posterior covariance (use --method map)");
    };
    let s = io::covariance::format_covariance(model, cov);
    write_out(path, &s, force)
}

/// The identification plan of `--id-poses FILE` (None: the tilted grid);
/// refuses a tilt outside [0, 90).
fn experiment_plan(
    spec: &str,
    id_poses: Option<&Path>,
    tilt: f64,
) -> Result<Option<Vec<TargetPose>>> {
    if !(tilt.is_finite() && (0.0..90.0).contains(&tilt)) {
        bail!("--id-tilt {tilt}: degrees, at least 0 and less than 90");
    }
    match id_poses {
        None => Ok(None),
        Some(p) => {
            let model = robot(spec)?;
            let plan = read_targets(&model, p)?;
            if plan.is_empty() {
                bail!("{}: no identification pose", p.display());
            }
            Ok(Some(plan))
        }
    }
}

/// `plan --optimal N`: N poses chosen by Bayesian D-optimality among reachable candidates.
fn cmd_plan_optimal(
    spec: &str,
    n: usize,
    candidates: Option<&Path>,
    tilt_max: f64,
    out: &Path,
    force: bool,
) -> Result<()> {
    use kinecal::study::optimal::{optimal_plan, tilted_candidates};
    let model = robot(spec)?;
    let cands = match candidates {
        Some(p) => read_targets(&model, p)?,
        None => {
            if !(tilt_max.is_finite() && (0.0..90.0).contains(&tilt_max)) {
                bail!("--tilt-max {tilt_max}: degrees, at least 0 and less than 90");
            }
            tilted_candidates(&model, tilt_max.to_radians(), 1)
        }
    };
    let (plan, design) = optimal_plan(&model, &cands, n, 0.010, 3)?;
    write_out(
        out,
        &io::format_poses(&plan, &reference_pose(&model)),
        force,
    )?;
    eprintln!(
        "{} of {} candidates, log det of the posterior information {:.2} ({} exchange swaps after the greedy pass)",
        plan.len(),
        cands.len(),
        design.log_det,
        design.swaps
    );
    Ok(())
}

/// `predict-uncertainty`: per target pose, the 1σ RMS position and
/// orientation uncertainty of the identified model's prediction there.
fn cmd_predict_uncertainty(
    spec: &str,
    params: &Path,
    covariance: &Path,
    poses: &Path,
    json: bool,
) -> Result<()> {
    use kinecal::identification::map::predicted_uncertainty;
    let model = robot(spec)?;
    let p = io::read_parameters(&model, params)?;
    let text = std::fs::read_to_string(covariance)
        .with_context(|| format!("reading {}", covariance.display()))?;
    let cov = io::covariance::parse_covariance(&model, &text, &covariance.display().to_string())?;
    let targets = read_targets(&model, poses)?;
    let comp = kinecal::compensation::Compensator::new(
        &model,
        &p.values,
        kinecal::compensation::CompensationMethod::Iterated,
    )?;
    let geom = Geometry::new(&model, &p.values)?;
    let mut out = Vec::with_capacity(targets.len());
    for t in &targets {
        let c = comp.compensate(&t.pose, &t.id)?;
        out.push((t.id.clone(), predicted_uncertainty(&geom, &c, &cov)?));
    }
    let max = |f: fn(&kinecal::identification::map::PoseUncertainty) -> f64| {
        out.iter().map(|(_, u)| f(u)).fold(0.0, f64::max)
    };
    if json {
        let poses: Vec<serde_json::Value> = out
            .iter()
            .map(|(id, u)| json!({"pose": id, "pos_rms_mm": u.pos_rms_mm, "ori_rms_deg": u.ori_rms_deg, "pos_worst_axis_mm": u.pos_worst_axis_mm}))
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"poses": poses, "pos_rms_max_mm": max(|u| u.pos_rms_mm), "ori_rms_max_deg": max(|u| u.ori_rms_deg)})
            )?
        );
        return Ok(());
    }
    println!("predicted 1σ uncertainty of the compensated pose (posterior of the source errors through B)");
    println!(
        "{:>24} {:>12} {:>12} {:>16}",
        "pose", "pos rms mm", "ori rms deg", "worst axis mm"
    );
    for (id, u) in &out {
        println!(
            "{id:>24} {:>12.5} {:>12.5} {:>16.5}",
            u.pos_rms_mm, u.ori_rms_deg, u.pos_worst_axis_mm
        );
    }
    println!(
        "{:>24} {:>12.5} {:>12.5} {:>16.5}",
        "max",
        max(|u| u.pos_rms_mm),
        max(|u| u.ori_rms_deg),
        max(|u| u.pos_worst_axis_mm)
    );
    Ok(())
}

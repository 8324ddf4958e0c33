//! Commands that make files for a calibration: `plan`, `ik`, `truth`, `simulate`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use kinecal::io::{self, ParameterFile};
use kinecal::plan::GridSpec;
use kinecal::study::simulation::{draw_truth, simulate_measurements, TrackerSettings, TruthSigmas};

use super::args::{OutArgs, RobotArg};

/// Arguments of `kinecal plan`.
#[derive(clap::Args)]
pub struct PlanArgs {
    #[command(flatten)]
    robot: RobotArg,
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
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    tilt: f64,
    /// Choose this many poses by Bayesian D-optimality (greedy + exchange) among
    /// reachable candidates instead of writing the grid.
    #[arg(long)]
    optimal: Option<usize>,
    /// With --optimal: the candidate poses (a poses file); default: the 6 x 6 x 3 grid,
    /// each position at the reference orientation and tilted by --tilt-max/2 and --tilt-max.
    #[arg(long, requires = "optimal")]
    candidates: Option<PathBuf>,
    /// With --optimal and no --candidates: largest tilt of the candidates (deg).
    #[arg(long, default_value_t = 20.0)]
    tilt_max: f64,
    #[command(flatten)]
    out: OutArgs,
}

/// `kinecal plan`.
pub fn plan(a: &PlanArgs) -> Result<()> {
    let model = a.robot.load()?;
    a.out.check()?;
    if let Some(n) = a.optimal {
        return plan_optimal(a, &model, n);
    }
    let spec = GridSpec {
        layers: a.layers.clone(),
        grid: a.grid,
        size: a.size,
        tilt: a.tilt.to_radians(),
    };
    let poses = spec.plan(&model)?;
    a.out
        .write(&io::format_poses(&poses, &model.reference_pose()))?;
    eprintln!("{} poses", poses.len());
    Ok(())
}

/// `kinecal plan --optimal N`.
fn plan_optimal(a: &PlanArgs, model: &kinecal::Model, n: usize) -> Result<()> {
    use kinecal::study::optimal::{optimal_plan, tilted_candidates};
    let cands = match &a.candidates {
        Some(p) => io::read_poses(p, &model.reference_pose())?,
        None => {
            if !(a.tilt_max.is_finite() && (0.0..90.0).contains(&a.tilt_max)) {
                bail!(
                    "--tilt-max {}: degrees, at least 0 and less than 90",
                    a.tilt_max
                );
            }
            let c = tilted_candidates(model, a.tilt_max.to_radians(), 1);
            if c.is_empty() {
                let at_reference = kinecal::ik::closed_form::NominalIk::for_model(model)
                    .solve(model, &model.reference_pose(), "reference")
                    .err()
                    .map_or_else(
                        || "the reference pose itself is reached".to_string(),
                        |e| format!("the reference pose itself: {e}"),
                    );
                bail!(
                    "--optimal: none of the default candidates (the 6 x 6 grid on z = 60, 0, -60 mm over 500 mm about the reference pose, tilted up to --tilt-max) is reachable by robot '{}' ({at_reference}); give --candidates, a poses file of poses it reaches",
                    model.name
                );
            }
            c
        }
    };
    let (plan, design) = optimal_plan(model, &cands, n, 0.010, 3)?;
    a.out
        .write(&io::format_poses(&plan, &model.reference_pose()))?;
    eprintln!(
        "{} of {} candidates, log det of the posterior information {:.2} ({} exchange swaps after the greedy pass)",
        plan.len(),
        cands.len(),
        design.log_det,
        design.swaps
    );
    Ok(())
}

/// Arguments of `kinecal ik`.
#[derive(clap::Args)]
pub struct IkArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Target poses (poses.csv).
    #[arg(long)]
    poses: PathBuf,
    #[command(flatten)]
    out: OutArgs,
}

/// `kinecal ik`.
pub fn ik(a: &IkArgs) -> Result<()> {
    let model = a.robot.load()?;
    a.out.check()?;
    let targets = io::read_poses(&a.poses, &model.reference_pose())?;
    let rows = kinecal::ik::NominalIk::for_model(&model).solve_all(&model, &targets)?;
    a.out.write(&io::format_commands(&model, &rows))
}

/// Arguments of `kinecal truth`.
#[derive(clap::Args)]
pub struct TruthArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// Seed of the draw (at most 2^48).
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=super::args::MAX_SEED))]
    seed: u64,
    /// Factor on the default sigmas (legs 0.5 mm, wrist 2 mrad, 0.15 mm, 1.8 mrad).
    #[arg(long, default_value_t = 1.0)]
    scale: f64,
    #[command(flatten)]
    out: OutArgs,
}

/// `kinecal truth`.
pub fn truth(a: &TruthArgs) -> Result<()> {
    let model = a.robot.load()?;
    a.out.check()?;
    let sigmas = TruthSigmas::default().scaled(a.scale)?;
    let values = draw_truth(&model, &sigmas, a.seed);
    let comment = format!(
        "kinecal truth --robot {} --seed {} --scale {}\nvirtual robot source errors (docs/paper-robot.md sigmas x {})",
        a.robot.robot, a.seed, a.scale, a.scale
    );
    let n = model.n_parameters();
    let file = ParameterFile::new(&model, values, vec![None; n], Vec::new(), comment)?;
    a.out.write(&io::format_parameters(&model, &file))
}

/// Arguments of `kinecal simulate`.
#[derive(clap::Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    robot: RobotArg,
    /// The virtual robot's source errors (truth.toml).
    #[arg(long)]
    truth: PathBuf,
    /// Commands to send (commands.csv).
    #[arg(long)]
    commands: PathBuf,
    /// Visits per pose.
    #[arg(long, default_value_t = 3)]
    reps: u32,
    /// Seed of the noise (at most 2^48).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(..=super::args::MAX_SEED))]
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
    #[command(flatten)]
    out: OutArgs,
}

/// `kinecal simulate`.
pub fn simulate(a: &SimulateArgs) -> Result<()> {
    let model = a.robot.load()?;
    a.out.check()?;
    let mut s = TrackerSettings {
        reps: a.reps,
        tracker_sigma: a.tracker_sigma,
        lost_rate: a.lost_rate,
        ..TrackerSettings::default()
    };
    if a.joint_noise != "default" {
        let v: Vec<f64> = a
            .joint_noise
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .with_context(|| {
                format!(
                    "--joint-noise '{}': expected 'default' or 'LEG_MM,WRIST_RAD'",
                    a.joint_noise
                )
            })?;
        if v.len() != 2 {
            bail!(
                "--joint-noise '{}': expected two numbers 'LEG_MM,WRIST_RAD'",
                a.joint_noise
            );
        }
        (s.prismatic_noise, s.revolute_noise) = (v[0], v[1]);
    }
    s.validate()?;
    let t = io::read_parameters(&model, &a.truth)?;
    let geom = kinecal::Geometry::new(&model, &t.values)?;
    let cmds: Vec<(String, Vec<f64>)> = io::read_commands(&model, &a.commands)?
        .into_iter()
        .map(|r| (r.id, r.commands))
        .collect();
    let sim = simulate_measurements(&geom, &cmds, &s, a.seed)?;
    a.out.write(&io::format_measurements(&model, &sim))
}

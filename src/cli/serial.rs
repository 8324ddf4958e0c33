//! Serial arms and real tracker data: `identify` for D-H/URDF robots
//! (registration, non-geometric terms, cross-validation), `predict`,
//! `register`, `import`, and `compensate` with damped IK.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde_json::json;

use kinecal::io;
use kinecal::kinematics::CommandRow;
use kinecal::Model;

use kinecal::identification::Method;

use super::args::with_force_hint;
use super::calibrate::IdentifyArgs;

/// Prints a line to standard output through [`super::args::print`] (a
/// closed pipe ends the program quietly).
macro_rules! outln {
    () => { super::args::print("\n")? };
    ($($t:tt)*) => { super::args::print(&format!("{}\n", format!($($t)*)))? };
}

/// Writes `content` to `path` (refused if it exists, unless `force`).
fn write_out(path: &Path, content: &str, force: bool) -> Result<()> {
    io::write_new(path, content, force).map_err(with_force_hint)?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// The flags of `identify` for serial arms.
#[derive(clap::Args)]
pub struct SerialFlags {
    /// Serial arms: K-fold cross-validation (folds by index mod K); the held-out figures are printed.
    #[arg(long)]
    pub(super) cross_validate: Option<usize>,
    /// Serial arms: joint compliance on these joints (1-based, comma-separated; needs link masses).
    #[arg(long)]
    pub(super) compliance: Option<String>,
    /// Serial arms: cyclic error on these joints (1-based, comma-separated): `J` is
    /// sin q, cos q of joint J; `J:N` is sin Nq, cos Nq (N periods per turn), e.g. `1,2:17`.
    #[arg(long)]
    pub(super) cyclic: Option<String>,
    /// Serial arms: identify on N configurations spread evenly over the file (round(k (n-1)/(N-1))).
    #[arg(long)]
    pub(super) train_subset: Option<usize>,
    /// Serial arms: weight rows by the file's standard-deviation columns.
    #[arg(long)]
    pub(super) use_std: bool,
    /// Serial arms: mm per rad of orientation residual.
    #[arg(long, default_value_t = kinecal::ik::damped::ROT_WEIGHT)]
    pub(super) rot_weight: f64,
    /// Serial arms: after the fit, screen the residual for cyclic errors of every
    /// joint at orders 1..N not in the model, and print the 10 that would lower it most.
    #[arg(long, value_name = "N")]
    pub(super) screen_cyclic: Option<u32>,
}

/// An identified calibration and measurements to hold it against: the
/// flags `predict` and `register` share.
#[derive(clap::Args)]
pub struct CalibrationArgs {
    /// The robot (default: the one the params file names).
    #[arg(long)]
    robot: Option<String>,
    /// The identified parameters (identify --out).
    #[arg(long)]
    params: PathBuf,
    /// Measurements of the robot (measurements.csv).
    #[arg(long)]
    measurements: PathBuf,
}

/// Arguments of `kinecal predict`.
#[derive(clap::Args)]
pub struct PredictArgs {
    #[command(flatten)]
    cal: CalibrationArgs,
    /// Refit the 6 base parameters on these measurements first (another tracker station).
    #[arg(long)]
    register_base: bool,
    /// mm per rad of orientation residual in the base refit (default 0: positions only).
    #[arg(long, default_value_t = kinecal::identification::general::REGISTER_ROT_WEIGHT)]
    register_rot_weight: f64,
    /// Leave out the configurations `identify --train-subset N` trains on (the held-out rest).
    #[arg(long)]
    exclude_train_subset: Option<usize>,
    /// Per-pose errors (CSV).
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    force: bool,
    #[arg(long)]
    json: bool,
}

/// Arguments of `kinecal register`.
#[derive(clap::Args)]
pub struct RegisterArgs {
    #[command(flatten)]
    cal: CalibrationArgs,
    #[arg(long)]
    out: PathBuf,
    #[arg(long)]
    force: bool,
    /// mm per rad of orientation residual in the base refit (default 0: positions only).
    #[arg(long, default_value_t = kinecal::identification::general::REGISTER_ROT_WEIGHT)]
    rot_weight: f64,
}

/// Arguments of `kinecal import`.
#[derive(clap::Args)]
pub struct ImportArgs {
    #[arg(long)]
    profile: PathBuf,
    #[arg(long)]
    input: PathBuf,
    /// Output folder: measurements.csv, and poses.csv when the export has goal poses.
    #[arg(long)]
    out: PathBuf,
    /// Pose id prefix (overrides the profile's).
    #[arg(long)]
    id_prefix: Option<String>,
    /// The robot (built-in name or description file) whose reference
    /// orientation the goal poses' rotation vectors in poses.csv are taken
    /// from; needed when the profile has a `[goal]` block.
    #[arg(long)]
    robot: Option<String>,
    #[arg(long)]
    force: bool,
}

/// The comma-separated items of a list flag (none when absent or blank),
/// each read by `item(whole, one)`.
fn comma_list<T>(s: &Option<String>, item: impl Fn(&str, &str) -> Result<T>) -> Result<Vec<T>> {
    match s {
        None => Ok(Vec::new()),
        Some(s) if s.trim().is_empty() => Ok(Vec::new()),
        Some(s) => s.split(',').map(|x| item(s, x)).collect(),
    }
}

fn joint_list(opt: &str, s: &Option<String>) -> Result<Vec<usize>> {
    comma_list(s, |all, x| {
        x.trim()
            .parse::<usize>()
            .with_context(|| format!("{opt} '{all}': expected joint numbers like 2,3,4"))
    })
}

fn cyclic_list(s: &Option<String>) -> Result<Vec<kinecal::kinematics::nongeometric::Cyclic>> {
    comma_list(s, |all, x| {
        kinecal::kinematics::nongeometric::Cyclic::parse(x).with_context(|| {
            format!("--cyclic '{all}': '{x}' is not J or J:N (joint J, N periods per turn), e.g. 1,2:17")
        })
    })
}

fn summary_json(s: &kinecal::study::predict::PredictionSummary) -> serde_json::Value {
    json!({
        "poses": s.poses,
        "pos_mean_mm": s.pos_mean_mm,
        "pos_rms_mm": s.pos_rms_mm,
        "pos_max_mm": s.pos_max_mm,
        "ori_mean_deg": s.ori_mean_deg,
        "ori_rms_deg": s.ori_rms_deg,
        "ori_max_deg": s.ori_max_deg,
        "worst": s.worst.iter().map(|(id, e)| json!({"pose": id, "pos_mm": e})).collect::<Vec<_>>(),
    })
}

fn summary_line(s: &kinecal::study::predict::PredictionSummary) -> String {
    let ori = match (s.ori_mean_deg, s.ori_rms_deg, s.ori_max_deg) {
        (Some(a), Some(b), Some(c)) => {
            format!("; orientation mean/RMS/max {a:.4}/{b:.4}/{c:.4} deg")
        }
        _ => String::new(),
    };
    let worst: Vec<String> = s
        .worst
        .iter()
        .map(|(id, e)| format!("{id} ({e:.3} mm)"))
        .collect();
    format!(
        "{} poses: position mean/RMS/max {:.3}/{:.3}/{:.3} mm{ori}\nworst: {}",
        s.poses,
        s.pos_mean_mm,
        s.pos_rms_mm,
        s.pos_max_mm,
        worst.join(", ")
    )
}

pub fn identify_serial(a: &IdentifyArgs, s: &SerialFlags, model: &Model) -> Result<()> {
    use kinecal::identification::general::{calibrate, CalibrateOptions};
    use kinecal::kinematics::nongeometric::select_terms;
    use kinecal::study::predict::{cross_validate, even_subset};
    if !matches!(a.method, None | Some(Method::Lm)) {
        bail!("--method: serial arms are identified by lm (Levenberg-Marquardt on the nonlinear model)");
    }
    if !(s.rot_weight.is_finite() && s.rot_weight > 0.0) {
        bail!(
            "--rot-weight {}: must be a positive number (mm per rad)",
            s.rot_weight
        );
    }
    if let Some(n) = s.screen_cyclic.filter(|n| !(1..=360).contains(n)) {
        bail!("--screen-cyclic {n}: the highest order to screen, 1..360 (e.g. 60)");
    }
    a.out.check()?;
    let terms = select_terms(
        model,
        &joint_list("--compliance", &s.compliance)?,
        &cyclic_list(&s.cyclic)?,
    )?;
    let opts = CalibrateOptions {
        rot_weight: s.rot_weight,
        use_std: s.use_std,
        terms,
        ..CalibrateOptions::default()
    };
    let all = kinecal::io::observations::read_observations(model, &a.measurements)?;
    let obs: Vec<_> = match s.train_subset {
        Some(0) => bail!("--train-subset 0: at least one configuration"),
        Some(n) if n > all.len() => bail!(
            "--train-subset {n}: {} has {} configurations",
            a.measurements.display(),
            all.len()
        ),
        Some(n) => even_subset(all.len(), n)
            .into_iter()
            .map(|i| all[i].clone())
            .collect(),
        None => all,
    };
    if let Some(k) = s.cross_validate {
        if k < 2 || k > obs.len() {
            bail!(
                "--cross-validate {k}: between 2 and the number of poses ({})",
                obs.len()
            );
        }
        let (folds, total) = cross_validate(model, &obs, k, &opts)?;
        if a.json.json {
            outln!(
                "{}",
                serde_json::to_string_pretty(
                    &json!({"folds": folds.iter().map(summary_json).collect::<Vec<_>>(), "held_out": summary_json(&total)})
                )?
            );
        } else {
            for (i, f) in folds.iter().enumerate() {
                outln!("fold {}: {}", i + 1, summary_line(f).replace('\n', "; "));
            }
            outln!("all held out: {}", summary_line(&total));
        }
    }
    let t0 = std::time::Instant::now();
    let cal = calibrate(model, &obs, &opts)?;
    let secs = t0.elapsed().as_secs_f64();
    // the screen before anything is written: a refusal writes nothing
    let screen = match s.screen_cyclic {
        Some(n) => Some(kinecal::identification::screen::screen_cyclic(
            model, &cal, &obs, &opts, n,
        )?),
        None => None,
    };
    let names: Vec<String> = cal
        .calibration
        .terms
        .iter()
        .map(|t| t.name(model))
        .collect();
    let comment = format!(
        "kinecal identify --robot {} --measurements {}{}\n{} poses; {} irreducible source errors + {} non-geometric ({}); residual RMS {:.4} mm / {:.5} deg (after registration {:.4} mm / {:.5} deg)",
        a.robot.robot,
        a.measurements.display(),
        s.train_subset.map(|n| format!(" --train-subset {n}")).unwrap_or_default(),
        obs.len(),
        cal.estimated.len(),
        names.len(),
        if names.is_empty() { "none".to_string() } else { names.join(", ") },
        cal.residual_rms.0,
        cal.residual_rms.1.to_degrees(),
        cal.initial_rms.0,
        cal.initial_rms.1.to_degrees(),
    );
    let text = kinecal::io::calibration::format_calibration(
        model,
        &cal.calibration,
        &cal.estimated,
        &a.robot.robot,
        &comment,
    );
    a.out.write(&text)?;
    let x = kinecal::identification::general::base_of(model, &cal.calibration.values);
    let top = |sc: &kinecal::identification::screen::CyclicScreen| {
        sc.candidates.iter().take(10).cloned().collect::<Vec<_>>()
    };
    if a.json.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "method": "lm",
                "poses": obs.len(),
                "irreducible": cal.estimated.len(),
                "nongeometric": names,
                "nongeometric_values": cal.calibration.extra,
                "residual_rms_mm": cal.residual_rms.0,
                "residual_rms_deg": cal.residual_rms.1.to_degrees(),
                "seconds": secs,
                "cyclic_screen": screen.as_ref().map(|sc| json!({
                    "rms_before": sc.rms_before,
                    "pos_rms_before_mm": sc.pos_rms_before_mm,
                    "best": top(sc).iter().map(|c| json!({
                        "joint": c.cyclic.joint,
                        "order": c.cyclic.order,
                        "rms_after": c.rms_after,
                        "pos_rms_after_mm": c.pos_rms_after_mm,
                        "amplitude_rad": c.amplitude_rad,
                    })).collect::<Vec<_>>(),
                })),
            }))?
        );
    } else {
        outln!(
            "lm: {} poses, {} irreducible source errors + {} non-geometric, residual RMS {:.4} mm / {:.5} deg ({} iterations, {:.2} s)",
            obs.len(),
            cal.estimated.len(),
            names.len(),
            cal.residual_rms.0,
            cal.residual_rms.1.to_degrees(),
            cal.iterations,
            secs
        );
        let t = x.translation.vector;
        outln!(
            "base in tracker: origin ({:.3}, {:.3}, {:.3}) mm",
            t.x,
            t.y,
            t.z
        );
        for (n, v) in names.iter().zip(&cal.calibration.extra) {
            outln!("  {n} = {v:.4e} rad per unit");
        }
        if let Some(sc) = &screen {
            outln!(
                "cyclic screen (orders 1..{}, every joint, linearised refit): residual RMS {:.4} (position {:.4} mm) now; the best candidates:",
                s.screen_cyclic.unwrap_or(0),
                sc.rms_before,
                sc.pos_rms_before_mm
            );
            for c in top(sc) {
                outln!(
                    "  --cyclic {}:{}  residual RMS {:.4} (position {:.4} mm), amplitude {:.2e} rad",
                    c.cyclic.joint,
                    c.cyclic.order,
                    c.rms_after,
                    c.pos_rms_after_mm,
                    c.amplitude_rad
                );
            }
        }
    }
    Ok(())
}

/// The robot and calibration of a params file (`--robot` or the file's own).
fn load_calibration(
    spec: &Option<String>,
    params: &Path,
) -> Result<(
    Model,
    String,
    kinecal::kinematics::nongeometric::Calibration,
)> {
    let text =
        std::fs::read_to_string(params).with_context(|| format!("reading {}", params.display()))?;
    let spec = match spec {
        Some(s) => s.clone(),
        None => kinecal::io::calibration::robot_of(&text, &params.display().to_string())?,
    };
    let model = kinecal::load_robot(&spec).with_context(|| format!("loading robot '{spec}'"))?;
    let cal =
        kinecal::io::calibration::parse_calibration(&model, &text, &params.display().to_string())?;
    Ok((model, spec, cal))
}

pub fn predict(a: &PredictArgs) -> Result<()> {
    use kinecal::study::predict::{format_predictions, predict, summarise};
    let (model, _, mut cal) = load_calibration(&a.cal.robot, &a.cal.params)?;
    if !a.register_base
        && a.register_rot_weight != kinecal::identification::general::REGISTER_ROT_WEIGHT
    {
        bail!("--register-rot-weight: only with --register-base (the weight of its orientation residual)");
    }
    if let Some(o) = &a.out {
        if o.exists() && !a.force {
            return Err(with_force_hint(kinecal::Error::Exists {
                path: o.display().to_string(),
            }));
        }
    }
    let mut obs = kinecal::io::observations::read_observations(&model, &a.cal.measurements)?;
    if let Some(n) = a.exclude_train_subset {
        let idx = kinecal::study::predict::even_subset(obs.len(), n);
        obs = obs
            .into_iter()
            .enumerate()
            .filter(|(i, _)| idx.binary_search(i).is_err())
            .map(|(_, o)| o)
            .collect();
        if obs.is_empty() {
            bail!("--exclude-train-subset {n}: no pose left");
        }
    }
    if a.register_base {
        let opts = register_opts(a.register_rot_weight, "--register-rot-weight")?;
        cal = kinecal::identification::general::register_base(&model, &cal, &obs, &opts)?;
    }
    let p = predict(&model, &cal, &obs)?;
    let s = summarise(&p);
    if let Some(o) = &a.out {
        write_out(o, &format_predictions(&p), a.force)?;
    }
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&summary_json(&s))?);
    } else {
        outln!("{}", summary_line(&s));
    }
    Ok(())
}

pub fn register(a: &RegisterArgs) -> Result<()> {
    let (model, spec, cal) = load_calibration(&a.cal.robot, &a.cal.params)?;
    if a.out.exists() && !a.force {
        return Err(with_force_hint(kinecal::Error::Exists {
            path: a.out.display().to_string(),
        }));
    }
    let obs = kinecal::io::observations::read_observations(&model, &a.cal.measurements)?;
    let opts = register_opts(a.rot_weight, "--rot-weight")?;
    let before = kinecal::identification::general::residual_rms(&model, &cal, &obs)?;
    let out = kinecal::identification::general::register_base(&model, &cal, &obs, &opts)?;
    let after = kinecal::identification::general::residual_rms(&model, &out, &obs)?;
    // everything the params file did not list as unidentifiable stays estimated
    let unidentifiable = io::read_parameters(&model, &a.cal.params)?.unidentifiable;
    let estimated: Vec<usize> = (0..model.n_parameters())
        .filter(|i| !unidentifiable.contains(i))
        .collect();
    let comment = format!(
        "kinecal register --params {} --measurements {}\nbase (6 parameters) refitted on {} poses: RMS {:.4} -> {:.4} mm, {:.5} -> {:.5} deg; everything else from {}",
        a.cal.params.display(),
        a.cal.measurements.display(),
        obs.len(),
        before.0,
        after.0,
        before.1.to_degrees(),
        after.1.to_degrees(),
        a.cal.params.display()
    );
    write_out(
        &a.out,
        &kinecal::io::calibration::format_calibration(&model, &out, &estimated, &spec, &comment),
        a.force,
    )?;
    outln!(
        "base refitted on {} poses: residual RMS {:.4} -> {:.4} mm, {:.5} -> {:.5} deg",
        obs.len(),
        before.0,
        after.0,
        before.1.to_degrees(),
        after.1.to_degrees()
    );
    Ok(())
}

/// Options of a base refit with orientation weight `w` (0: positions only).
fn register_opts(w: f64, opt: &str) -> Result<kinecal::identification::general::CalibrateOptions> {
    if !(w.is_finite() && w >= 0.0) {
        bail!("{opt} {w}: must be a non-negative number (mm per rad)");
    }
    Ok(kinecal::identification::general::registration_options(w))
}

/// The robot `r` an import names, refused unless it is the one the export
/// measured: its actuated joints by name and order, of the profile's unit.
fn import_robot(r: &str, imp: &kinecal::io::import::Imported, profile: &Path) -> Result<Model> {
    let m = super::args::RobotArg {
        robot: r.to_string(),
    }
    .load()?;
    let names: Vec<&str> = m.actuated_joints().map(|j| j.name.as_str()).collect();
    let revolute = m
        .actuated_joints()
        .all(|j| j.kind == kinecal::robot::JointKind::Revolute);
    if names.iter().ne(imp.joint_names.iter()) || revolute != imp.revolute {
        bail!(
            "--robot {r}: its actuated joints are {} ({}); the profile {} gives {} ({})",
            names.join(", "),
            if revolute {
                "revolute"
            } else {
                "not all revolute"
            },
            profile.display(),
            imp.joint_names.join(", "),
            if imp.revolute { "deg" } else { "mm" }
        );
    }
    Ok(m)
}

pub fn import(a: &ImportArgs) -> Result<()> {
    use kinecal::io::import::import_text;
    use kinecal::io::profile::Profile;
    let ptext = std::fs::read_to_string(&a.profile)
        .with_context(|| format!("reading {}", a.profile.display()))?;
    let mut profile = Profile::from_toml(&ptext, &a.profile.display().to_string())?;
    if let Some(p) = &a.id_prefix {
        profile.id_prefix = Some(p.clone());
    }
    let input = std::fs::read_to_string(&a.input)
        .with_context(|| format!("reading {}", a.input.display()))?;
    let imp = import_text(&profile, &input, &a.input.display().to_string())?;
    // poses.csv gives orientations from the robot's reference orientation
    let robot = match &a.robot {
        None => None,
        Some(r) => Some(import_robot(r, &imp, &a.profile)?),
    };
    let reference = match (&robot, imp.goals.is_empty()) {
        (_, true) => None,
        (Some(m), false) => Some(m.reference_pose()),
        (None, false) => bail!(
            "{}: the profile's [goal] block gives goal poses: poses.csv writes their orientations from the robot's reference orientation, so name the robot with --robot (built-in name or description file)",
            a.profile.display()
        ),
    };
    let [meas, poses] = super::args::IMPORT_OUTPUTS.map(|f| a.out.join(f));
    for f in [&meas, &poses] {
        if f.exists() && !a.force {
            return Err(with_force_hint(kinecal::Error::Exists {
                path: f.display().to_string(),
            }));
        }
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    write_out(
        &meas,
        &kinecal::io::observations::format_observations(
            &imp.joint_names,
            imp.revolute,
            &imp.observations,
        ),
        a.force,
    )?;
    if let Some(reference) = &reference {
        write_out(&poses, &io::format_poses(&imp.goals, reference), a.force)?;
    }
    outln!(
        "{} poses imported from {}",
        imp.observations.len(),
        a.input.display()
    );
    Ok(())
}

#[allow(clippy::too_many_arguments)]
pub fn compensate_serial(
    in_base: bool,
    spec: &str,
    params: &Path,
    poses: &Path,
    seeds: Option<&Path>,
    out: &Path,
    force: bool,
    opts: &kinecal::compensation::serial::SerialOptions,
) -> Result<()> {
    let (model, _, cal) = load_calibration(&Some(spec.to_string()), params)?;
    if out.exists() && !force {
        return Err(with_force_hint(kinecal::Error::Exists {
            path: out.display().to_string(),
        }));
    }
    // the rotation vectors are from the robot's reference orientation, as
    // for plan, ik and evaluate (docs/formats.md), also with --in-base
    let mut targets = io::read_poses(poses, &model.reference_pose())?;
    if in_base {
        let x = kinecal::identification::general::base_of(&model, &cal.values);
        for t in &mut targets {
            t.pose = x * t.pose;
        }
    }
    let seed_rows = match seeds {
        None => None,
        Some(p) => {
            let rows = io::read_commands(&model, p)?;
            let by_id: std::collections::HashMap<&str, &Vec<f64>> =
                rows.iter().map(|r| (r.id.as_str(), &r.commands)).collect();
            let v: Vec<Vec<f64>> = targets
                .iter()
                .map(|t| {
                    by_id
                        .get(t.id.as_str())
                        .map(|c| (*c).clone())
                        .with_context(|| {
                            format!("{}: no seed commands for pose '{}'", p.display(), t.id)
                        })
                })
                .collect::<Result<_>>()?;
            Some(v)
        }
    };
    let res = kinecal::compensation::serial::compensate_serial(
        &model,
        &cal,
        &targets,
        seed_rows.as_deref(),
        opts,
    )?;
    let mut rows = Vec::new();
    let mut approximate = Vec::new();
    let mut failed = Vec::new();
    for (t, r) in targets.iter().zip(res) {
        match r {
            Ok(c) => {
                if let Some(why) = &c.approximate {
                    approximate.push(format!(
                        "'{}': {:.4} mm / {:.5} deg from the target: {why}",
                        t.id, c.residual_mm, c.residual_deg
                    ));
                }
                rows.push(CommandRow {
                    id: t.id.clone(),
                    commands: c.commands,
                });
            }
            Err(e) => failed.push(e.to_string()),
        }
    }
    write_out(out, &io::format_commands(&model, &rows), force)?;
    for a in &approximate {
        eprintln!("warning: approximate: {a}");
    }
    for f in &failed {
        eprintln!("failed: {f}");
    }
    outln!(
        "{} of {} poses compensated, {} of them approximate{}; {} failed{}",
        rows.len(),
        targets.len(),
        approximate.len(),
        if approximate.is_empty() {
            String::new()
        } else {
            format!(
                " (closest reachable pose, within {} mm / {} deg; listed above, written)",
                opts.accept_mm, opts.accept_deg
            )
        },
        failed.len(),
        if failed.is_empty() {
            String::new()
        } else {
            " (listed above, left out of the file)".into()
        }
    );
    if !approximate.is_empty() {
        eprintln!(
            "warning: {} of {} poses are approximate (closest reachable pose at a singular configuration)",
            approximate.len(),
            targets.len()
        );
    }
    if !failed.is_empty() {
        bail!(
            "{} of {} poses could not be compensated (listed above); the others are written",
            failed.len(),
            targets.len()
        );
    }
    Ok(())
}

/// The calibration setup of a D-H/URDF robot, for `kinecal model`.
pub fn serial_setup(model: &Model) -> Result<()> {
    let st = &model.setup;
    let flag = |e: bool| if e { "to be estimated" } else { "known" };
    outln!(
        "measurement kind: {} ({} point(s)); tracker-to-base: {}; flange-to-target: {}; link masses: {}",
        st.kind.name(),
        model.points.len(),
        flag(st.estimate_base),
        flag(st.estimate_tool),
        if st.links.is_empty() { "none (no compliance model)".to_string() } else {
            st.links.iter().map(|l| format!("{:.3} kg", l.mass)).collect::<Vec<_>>().join(", ")
        }
    );
    if st.kind == kinecal::robot::MeasurementKind::Position {
        let id = kinecal::identification::general::excitation_identifiability(model)?;
        outln!(
            "irreducible source errors with {} point(s) per pose: {}",
            model.points.len(),
            id.rank
        );
    }
    outln!();
    Ok(())
}

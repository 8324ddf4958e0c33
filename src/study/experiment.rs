//! Calibration studies on the virtual robot: simulated identification sets,
//! the held-out prediction error of an identified model, and the comparison
//! of estimators over truth seeds.

use serde::Serialize;

use crate::error::Result;
use crate::identification::{identify, Method, NominalLinearisation, Options, Report};
use crate::ik::closed_form::NominalIk;
use crate::kinematics::{forward_kinematics, Geometry, TargetPose};
use crate::measurement::MeasurementRow;
use crate::measurement::{measured_poses, MeasuredPose};
use crate::plan::{identification_plan, verification_plan};
use crate::robot::{Model, Unit};
use crate::study::evaluation::{pose_result, summarise, Evaluation};
use crate::study::simulation::{draw_truth, simulate_measurements, TrackerSettings, TruthSigmas};

/// Nominal commands for every pose of a plan.
pub fn plan_commands(model: &Model, plan: &[TargetPose]) -> Result<Vec<(String, Vec<f64>)>> {
    Ok(NominalIk::for_model(model)
        .solve_all(model, plan)?
        .into_iter()
        .map(|r| (r.id, r.commands))
        .collect())
}

/// What the virtual tracker measures at `commands` on the robot `truth`,
/// registered and averaged.
pub fn simulate_measured(
    truth: &Geometry,
    commands: &[(String, Vec<f64>)],
    settings: &TrackerSettings,
    seed: u64,
) -> Result<Vec<MeasuredPose>> {
    let sim = simulate_measurements(truth, commands, settings, seed)?;
    let rows: Vec<MeasurementRow> = sim
        .into_iter()
        .filter(|r| r.3.iter().all(Option::is_some))
        .map(|(id, rep, commands, pts)| MeasurementRow {
            id,
            rep,
            commands,
            points: pts.into_iter().flatten().collect(),
        })
        .collect();
    measured_poses(
        truth.model,
        &rows,
        crate::measurement::FullPose::Registration,
    )
}

/// The pose errors an identified model `estimate` makes in predicting the
/// robot `truth` at the same commands (noise-free, like a perfect tracker).
pub fn prediction_error(
    truth: &Geometry,
    estimate: &Geometry,
    commands: &[(String, Vec<f64>)],
) -> Result<Evaluation> {
    let mut out = Vec::with_capacity(commands.len());
    for (id, c) in commands {
        let t = forward_kinematics(truth, c, None)?;
        let e = forward_kinematics(estimate, c, None)?;
        out.push(pose_result(id, &t.measurement, &[e.measurement]));
    }
    Ok(summarise(out))
}

/// The noise-free accuracy of the robot `truth` at `commands` against the
/// targets of `plan` with the same pose ids (what a perfect tracker would
/// report). A command row whose id is not among the targets is an error.
pub fn accuracy(
    truth: &Geometry,
    plan: &[TargetPose],
    commands: &[(String, Vec<f64>)],
) -> Result<Evaluation> {
    let by_id: std::collections::HashMap<&str, &TargetPose> =
        plan.iter().map(|t| (t.id.as_str(), t)).collect();
    let mut out = Vec::with_capacity(commands.len());
    // each pose's closure starts from the nominal robot's joints at its
    // target (closed form) where there is one, else from the last pose solved
    let ik = crate::ik::closed_form::NominalIk::for_model(truth.model);
    let mut state = crate::kinematics::home_state(truth);
    for (id, c) in commands {
        let target = by_id.get(id.as_str()).ok_or_else(|| crate::Error::Option {
            option: "commands".into(),
            reason: format!("pose '{id}' of the commands is not among the targets"),
        })?;
        if ik.joints_into(truth.model, &target.pose, &mut state.q) {
            state.forget_closure_factors();
        }
        let attained = attained_pose(truth, c, &mut state, id)?;
        out.push(pose_result(id, &target.pose, &[attained]));
    }
    Ok(summarise(out))
}

/// The measurement frame of `truth` at commands `c`, its closure started
/// from `state`'s joints (then from home before giving up, as a cold solve
/// would); an error names pose `id`.
fn attained_pose(
    truth: &Geometry,
    c: &[f64],
    state: &mut crate::kinematics::State,
    id: &str,
) -> Result<crate::se3::Pose> {
    if let Err(e) = crate::kinematics::forward_kinematics_into(truth, c, state) {
        *state = crate::kinematics::home_state(truth);
        crate::kinematics::forward_kinematics_into(truth, c, state).map_err(|_| {
            crate::Error::Unreachable {
                pose: id.to_string(),
                reason: e.to_string(),
            }
        })?;
    }
    Ok(state.measurement)
}

/// One estimator on one truth seed.
#[derive(Debug, Clone, Serialize)]
pub struct MethodRun {
    /// Estimator name (`ls`, `wls`, `stepwise-pca`, …).
    pub method: &'static str,
    /// Seed of the simulated robot's source errors (and of its measurement noise).
    pub seed: u64,
    /// max |x - x_true| over the estimated parameters, mm and deg.
    pub param_err_mm: f64,
    /// max |x - x_true| over the estimated angular parameters (deg).
    pub param_err_deg: f64,
    /// Prediction error on the verification poses (noise-free).
    pub pred_pos_max_mm: f64,
    /// Mean position error on the verification poses (mm).
    pub pred_pos_mean_mm: f64,
    /// Largest orientation error on the verification poses (deg).
    pub pred_ori_max_deg: f64,
    /// Mean orientation error on the verification poses (deg).
    pub pred_ori_mean_deg: f64,
}

/// Identifies with every method from one simulated data set per truth seed
/// (the paper's 108-pose grid, or `settings.plan`) and measures the held-out
/// prediction error on the verification poses (the paper's 72, or
/// `settings.ver_plan`), with the tracker of `settings.tracker` (the other
/// settings are the experiment's). `progress` is called after each seed.
/// Returns the runs and the identification and verification pose counts.
pub fn compare_methods(
    model: &Model,
    seeds: &[u64],
    methods: &[Method],
    settings: &ExperimentSettings,
    progress: &(dyn Fn() + Sync),
) -> Result<(Vec<MethodRun>, (usize, usize))> {
    use rayon::prelude::*;
    let ((_, id_cmds), (_, ver_cmds)) = experiment_plans(model, settings, 0.0)?;
    let settings = &settings.tracker;
    let runs: Vec<Result<Vec<MethodRun>>> = seeds
        .par_iter()
        .map(|&seed| {
            let truth_values = draw_truth(model, &TruthSigmas::default(), seed);
            let truth = Geometry::new(model, &truth_values)?;
            let measured = simulate_measured(&truth, &id_cmds, settings, seed)?;
            let zero = vec![0.0; model.n_parameters()];
            let mut out = Vec::new();
            for &m in methods {
                let est = identify(
                    model,
                    &measured,
                    &zero,
                    &Options {
                        method: m,
                        ..Options::default()
                    },
                )?;
                let g = Geometry::new(model, &est.values)?;
                let pred = prediction_error(&truth, &g, &ver_cmds)?;
                let (mut pm, mut pd) = (0.0f64, 0.0f64);
                for &i in &est.estimated {
                    let d = (est.values[i] - truth_values[i]).abs();
                    match model.parameters[i].unit {
                        Unit::Mm => pm = pm.max(d),
                        Unit::Rad => pd = pd.max(d.to_degrees()),
                    }
                }
                out.push(MethodRun {
                    method: m.name(),
                    seed,
                    param_err_mm: pm,
                    param_err_deg: pd,
                    pred_pos_max_mm: pred.all.pos_max_mm,
                    pred_pos_mean_mm: pred.all.pos_mean_mm,
                    pred_ori_max_deg: pred.all.ori_max_deg,
                    pred_ori_mean_deg: pred.all.ori_mean_deg,
                });
            }
            progress();
            Ok(out)
        })
        .collect();
    let mut all = Vec::new();
    for r in runs {
        all.extend(r?);
    }
    Ok((all, (id_cmds.len(), ver_cmds.len())))
}

/// Settings of the paper's experiment on the virtual robot.
#[derive(Debug, Clone)]
pub struct ExperimentSettings {
    /// Seed of the virtual robot's source errors (the truth).
    pub truth_seed: u64,
    /// Seed of the measurement noise (loop k uses seed + k).
    pub seed: u64,
    /// Measure-identify-compensate loops (1..=100; the paper ran three).
    pub loops: usize,
    /// The estimator of every loop (default `lm`).
    pub method: Method,
    /// The virtual tracker and the robot's repeatability.
    pub tracker: TrackerSettings,
    /// Tilt (deg) of the identification grid's tool orientation, about
    /// x, -x, y, -y, z, -z in turn (`plan --tilt`); 0 = the paper's grid at the
    /// reference orientation. Default 10: a grid at one orientation leaves the
    /// wrist's errors that only orientation excites unidentified, and the
    /// calibration then fails on tilted toolpaths (issue 9).
    pub id_tilt_deg: f64,
    /// Verify on the check sets of [`crate::study::checks`] after the last loop (default true).
    pub checks: bool,
    /// Identify in loop k from the measurements of loops 1..k together
    /// (default true): each loop measures the same robot with fresh noise, so
    /// the estimate gathers information instead of forgetting it; ids of the
    /// poses are prefixed `loop{k}/`.
    pub pool_loops: bool,
    /// An identification plan of one's own (e.g. `plan --optimal`), instead of
    /// the tilted grid of `id_tilt_deg` (default None).
    pub plan: Option<Vec<TargetPose>>,
    /// A verification plan of one's own (e.g. `plan` on layers the robot
    /// reaches), instead of the paper's layers z = ±30 mm
    /// ([`verification_plan`]); default None. The loops verify on it, and so
    /// do the pose study and the uncertainty map; the paper's layers are
    /// then an ordinary check set, left out where the robot cannot reach them.
    pub ver_plan: Option<Vec<TargetPose>>,
    /// Also run [`POSE_STUDY_SIZES`]: one identification (map) from the first
    /// N greedy D-optimal poses of the tilted candidates, verified on the
    /// verification plan (default true; about 0.2 s more).
    pub pose_study: bool,
}

impl ExperimentSettings {
    /// The identification plan in words, for reports: `the paper's grid
    /// tilted 10°`, or `108 poses of one's own`.
    pub fn id_plan_text(&self) -> String {
        match (&self.plan, self.id_tilt_deg) {
            (Some(p), _) => format!("{} poses of one's own", p.len()),
            (None, 0.0) => "the paper's grid".to_string(),
            (None, t) => format!("the paper's grid tilted {t}°"),
        }
    }

    /// The verification plan in words, for reports: `the paper's layers z =
    /// ±30 mm`, or `72 poses of one's own`.
    pub fn ver_plan_text(&self) -> String {
        match &self.ver_plan {
            Some(p) => format!("{} poses of one's own", p.len()),
            None => "the paper's layers z = ±30 mm".to_string(),
        }
    }
}

/// Numbers of poses of the pose study.
pub const POSE_STUDY_SIZES: [usize; 6] = [6, 12, 18, 27, 36, 54];

impl Default for ExperimentSettings {
    fn default() -> Self {
        ExperimentSettings {
            truth_seed: 5,
            seed: 1,
            loops: 3,
            method: Method::Map,
            tracker: TrackerSettings::default(),
            id_tilt_deg: 10.0,
            checks: true,
            pool_loops: true,
            plan: None,
            ver_plan: None,
            pose_study: true,
        }
    }
}

/// The experiment's identification plan: the paper's 108-pose grid, tilted
/// by `tilt_deg` (see [`ExperimentSettings::id_tilt_deg`]).
pub fn experiment_identification_plan(model: &Model, tilt_deg: f64) -> Vec<TargetPose> {
    if tilt_deg == 0.0 {
        identification_plan(model)
    } else {
        crate::plan::tilted_grid_plan(model, &[60.0, 0.0, -60.0], 6, 500.0, tilt_deg.to_radians())
    }
}

/// The compensated, noise-free accuracy of `truth` on `plan` with the
/// estimate `estimate`; poses the compensation cannot reach are left out
/// (their count is returned).
pub fn compensated_accuracy(
    truth: &Geometry,
    estimate: &[f64],
    plan: &[TargetPose],
) -> Result<(Evaluation, usize)> {
    let kept: Vec<_> = compensated_results(truth, estimate, plan)?
        .into_iter()
        .filter_map(|r| r.ok().map(|(_, p)| p))
        .collect();
    let lost = plan.len() - kept.len();
    Ok((summarise(kept), lost))
}

/// One pose compensated and measured: its commands and its result.
type CompensatedPose = ((String, Vec<f64>), crate::study::evaluation::PoseResult);

/// Compensates every pose of `plan` with `estimate` and measures it on
/// `truth`, noise-free: per pose (plan order) its commands and result, or
/// the compensation's refusal; a pose the truth cannot reach at its
/// commands is an error. In parallel over chunks of
/// [`crate::compensation::BATCH_CHUNK`] poses, each in order, as
/// [`crate::compensation::Compensator::compensate_batch`]. The truth's
/// closure starts from the estimate's joints at the same commands, which
/// the compensation has just solved: they are an estimation error from the
/// root, where the nominal robot's are a calibration error.
fn compensated_results(
    truth: &Geometry,
    estimate: &[f64],
    plan: &[TargetPose],
) -> Result<Vec<Result<CompensatedPose>>> {
    use rayon::prelude::*;
    let comp = crate::compensation::Compensator::new(
        truth.model,
        estimate,
        crate::compensation::CompensationMethod::Iterated,
    )?;
    let ik = NominalIk::for_model(truth.model);
    let n = truth.model.n_commands();
    let chunks: Vec<Result<Vec<Result<CompensatedPose>>>> = plan
        .par_chunks(crate::compensation::BATCH_CHUNK)
        .map(|chunk| {
            let mut work = comp.workspace();
            let mut state = crate::kinematics::home_state(truth);
            let mut out = Vec::with_capacity(chunk.len());
            for t in chunk {
                let mut c = vec![0.0; n];
                if let Err(e) = comp.compensate_one(&t.pose, &t.id, &mut work, &mut c) {
                    out.push(Err(e));
                    continue;
                }
                match work.joints() {
                    Some(joints) => {
                        for (q, j) in state.q.iter_mut().zip(joints) {
                            q.copy_from_slice(j);
                        }
                    }
                    // no solved joints: the nominal robot's at the target, as `accuracy`
                    None => {
                        ik.joints_into(truth.model, &t.pose, &mut state.q);
                    }
                }
                state.forget_closure_factors();
                let attained = attained_pose(truth, &c, &mut state, &t.id)?;
                out.push(Ok((
                    (t.id.clone(), c),
                    pose_result(&t.id, &t.pose, &[attained]),
                )));
            }
            Ok(out)
        })
        .collect();
    let mut all = Vec::with_capacity(plan.len());
    for chunk in chunks {
        all.extend(chunk?);
    }
    Ok(all)
}

impl ExperimentSettings {
    /// Checks the settings, naming the one out of range.
    ///
    /// # Errors
    /// [`crate::Error::Option`]: `loops` outside 1..=100, or a tracker
    /// setting out of range ([`TrackerSettings::validate`]).
    pub fn validate(&self) -> Result<()> {
        if !(1..=100).contains(&self.loops) {
            return Err(crate::Error::Option {
                option: "loops".into(),
                reason: format!(
                    "{}: between 1 and 100 measure-identify-compensate loops",
                    self.loops
                ),
            });
        }
        self.tracker.validate()
    }
}

/// One measure-identify-compensate loop.
#[derive(Debug, Clone)]
pub struct LoopResult {
    /// The loop's measured identification poses against their targets (what the tracker saw).
    pub measured: Evaluation,
    /// Residual RMS of the identification (mm, rad).
    pub residual_rms: (f64, f64),
    /// The estimate after the loop (all source errors, mm and rad).
    pub estimate: Vec<f64>,
    /// Verification (the verification plan, noise-free) with commands compensated by this estimate.
    pub verification: Evaluation,
}

/// The whole experiment (paper Section 5.2, Tables 2-6, Figures 6-7).
#[derive(Debug, Clone)]
pub struct ExperimentResult {
    /// The settings it ran with.
    pub settings: ExperimentSettings,
    /// The virtual robot's source errors, canonical order (mm, rad).
    pub truth: Vec<f64>,
    /// Identifiability at the identification poses (Table 2).
    pub identifiability: crate::identification::identifiability::Identifiability,
    /// The diagnosis (Tables 3-4), paper scaling.
    pub diagnosis: crate::identification::diagnosis::Diagnosis,
    /// Uncalibrated accuracy on the identification poses (noise-free).
    pub identification_before: Evaluation,
    /// Verification before calibration (nominal commands, noise-free).
    pub before: Evaluation,
    /// Every loop, in order.
    pub loops: Vec<LoopResult>,
    /// After the last loop, on every check set: (name, compensated accuracy,
    /// poses the compensation could not reach).
    pub checks: Vec<(String, Evaluation, usize)>,
    /// The same check sets before calibration (nominal commands).
    pub checks_before: Vec<(String, Evaluation)>,
    /// Notes and flat directions of the last identification, as text.
    pub identification_notes: Vec<String>,
    /// The predicted 1σ uncertainty of the last estimate at the compensated
    /// verification poses (map only): each pose's `error` holds the RMS
    /// position (mm, x) and orientation (rad, first rotation component)
    /// uncertainty, so the error maps can draw it.
    pub uncertainty: Option<Evaluation>,
    /// (number of poses, verification on the verification plan) of the pose study.
    pub pose_study: Vec<(usize, crate::study::evaluation::Stats)>,
}

impl ExperimentResult {
    /// Verification after the last loop.
    pub fn after(&self) -> &Evaluation {
        self.loops.last().map_or(&self.before, |l| &l.verification)
    }
}

/// Compensated commands for a plan, failing on the first pose that cannot be reached.
pub fn compensated_commands(
    model: &Model,
    estimate: &[f64],
    plan: &[TargetPose],
) -> Result<Vec<(String, Vec<f64>)>> {
    let comp = crate::compensation::Compensator::new(
        model,
        estimate,
        crate::compensation::CompensationMethod::Iterated,
    )?;
    comp.compensate_batch(plan, &|_| {})
        .into_iter()
        .map(|r| r.map(|c| (c.id, c.commands)))
        .collect()
}

/// Commands by pose id, in plan order.
type Commands = Vec<(String, Vec<f64>)>;
/// A plan and its nominal commands.
type PlanCommands = (Vec<TargetPose>, Commands);

/// What the experiment needs of the robot alone, the same for every truth:
/// the two plans, their nominal commands, the identification plan's nominal
/// linearisation and the identification reference.
struct Setup {
    id_plan: Vec<TargetPose>,
    ver_plan: Vec<TargetPose>,
    nominal_id: Commands,
    /// The nominal robot's linearisation at `nominal_id`: the first loop's
    /// commands in every run, the diagnosis tables, and the first poses of
    /// a pooled loop that reports everything (the experiment's last; a
    /// lean pooled loop reads no nominal linearisation).
    nominal: NominalLinearisation,
    nominal_ver: Commands,
    reference: crate::identification::Reference,
}

/// The paper's identification grid ([`identification_plan`]), in words.
const GRID_TEXT: &str = "the paper's 6 x 6 grid on z = 60, 0, -60 mm over 500 mm";
/// The paper's verification layers ([`verification_plan`]), in words.
const LAYERS_TEXT: &str = "the paper's 6 x 6 grid on z = ±30 mm over 500 mm";

/// The identification and verification plans with their nominal commands:
/// `settings.plan` or the paper's grid tilted by `tilt_deg`
/// ([`experiment_identification_plan`]), `settings.ver_plan` or the paper's
/// layers ([`verification_plan`]); see [`plan_and_commands`].
fn experiment_plans(
    model: &Model,
    settings: &ExperimentSettings,
    tilt_deg: f64,
) -> Result<(PlanCommands, PlanCommands)> {
    if model.setup.kind == crate::robot::MeasurementKind::Position {
        // the virtual experiment registers a full pose per visit
        return Err(crate::Error::Option {
            option: "robot".into(),
            reason: format!(
                "the experiment measures full poses (three reflectors or more); robot '{}' is measured by {} reflector position(s): rehearse it with plan, simulate, identify and predict",
                model.name,
                model.points.len()
            ),
        });
    }
    let grid = match tilt_deg {
        0.0 => GRID_TEXT.to_string(),
        t => format!("{GRID_TEXT}, tilted {t}°"),
    };
    let id = plan_and_commands(
        model,
        settings.plan.as_ref(),
        || experiment_identification_plan(model, tilt_deg),
        ("id_poses", &grid),
    )?;
    let ver = plan_and_commands(
        model,
        settings.ver_plan.as_ref(),
        || verification_plan(model),
        ("ver_poses", LAYERS_TEXT),
    )?;
    Ok((id, ver))
}

/// A plan and its nominal commands: `own` where given, else `default()`.
/// The paper's plans are grids about the reference pose, which a robot of
/// another reach may not attain: a default it does not reach is refused
/// naming the setting `(option, what the default is)` that gives a plan of
/// one's own; a pose of one's own it does not reach is refused naming the setting.
fn plan_and_commands(
    model: &Model,
    own: Option<&Vec<TargetPose>>,
    default: impl FnOnce() -> Vec<TargetPose>,
    (option, what): (&str, &str),
) -> Result<PlanCommands> {
    let refused = |reason: String| crate::Error::Option {
        option: option.into(),
        reason,
    };
    if let Some(p) = own {
        let c = plan_commands(model, p).map_err(|e| refused(e.to_string()))?;
        return Ok((p.clone(), c));
    }
    let p = default();
    let c = plan_commands(model, &p).map_err(|e| {
        refused(format!(
            "none given, and the default ({what}) is out of this robot's reach: {e}; give poses it reaches (a poses file, e.g. from kinecal plan)"
        ))
    })?;
    Ok((p, c))
}

impl Setup {
    fn new(model: &Model, settings: &ExperimentSettings) -> Result<Self> {
        let ((id_plan, nominal_id), (ver_plan, nominal_ver)) =
            experiment_plans(model, settings, settings.id_tilt_deg)?;
        let refs: Vec<&[f64]> = nominal_id.iter().map(|(_, c)| c.as_slice()).collect();
        Ok(Setup {
            nominal: NominalLinearisation::new(model, &refs)
                .map_err(|e| e.name_pose(|k| nominal_id[k].0.clone()))?,
            nominal_ver,
            nominal_id,
            id_plan,
            ver_plan,
            reference: crate::identification::Reference::new(model)?,
        })
    }

    /// The verification of `estimate` on `truth`: the compensated commands
    /// and the noise-free accuracy they reach.
    fn verify(&self, truth: &Geometry, estimate: &[f64]) -> Result<(Commands, Evaluation)> {
        let (cmds, results): (Commands, Vec<_>) =
            compensated_results(truth, estimate, &self.ver_plan)?
                .into_iter()
                .collect::<Result<Vec<_>>>()?
                .into_iter()
                .unzip();
        Ok((cmds, summarise(results)))
    }
}

/// The measure-identify-compensate loops on the virtual robot `truth`:
/// measure at the commands (nominal first), identify (from the pooled
/// measurements when `settings.pool_loops`), compensate the identification
/// plan for the next loop. `after_loop` sees each loop's measurements and
/// identification; the last identification is returned. The loops read
/// only each identification's estimate and residual, so every loop computes
/// the estimate and what refuses poor data, nothing else
/// ([`Report::Estimate`]; a pooled loop after the first, whose data contain
/// the first loop's, [`Report::EstimateOfIdentifiedData`]), except the last
/// one when `full_last` ([`Report::Full`]: notes, flat directions,
/// covariance). The estimates are the same (a pooled loop's lean one to the
/// closure's tolerance: its closures are solved first at the last estimate).
fn calibration_loops(
    model: &Model,
    settings: &ExperimentSettings,
    setup: &Setup,
    truth: &Geometry,
    full_last: bool,
    mut after_loop: impl FnMut(&[MeasuredPose], &crate::identification::Identification) -> Result<()>,
) -> Result<crate::identification::Identification> {
    let mut estimate = vec![0.0; model.n_parameters()];
    let mut commands = setup.nominal_id.clone();
    let mut pooled: Vec<MeasuredPose> = Vec::new();
    let mut last = None;
    for k in 0..settings.loops {
        let full = full_last && k + 1 == settings.loops;
        let report = match (full, settings.pool_loops && k > 0) {
            (true, _) => Report::Full,
            (false, true) if settings.method == Method::Map => Report::EstimateOfIdentifiedData,
            (false, _) => Report::Estimate,
        };
        let opts = Options {
            method: settings.method,
            report,
            ..Options::default()
        };
        let measured = simulate_measured(
            truth,
            &commands,
            &settings.tracker,
            settings.seed + k as u64,
        )?;
        let data = if settings.pool_loops {
            pooled.extend(measured.iter().cloned().map(|mut p| {
                p.id = format!("loop{}/{}", k + 1, p.id);
                p
            }));
            &pooled
        } else {
            &measured
        };
        let est = crate::identification::identify_with_nominal(
            model,
            &setup.reference,
            data,
            &estimate,
            &opts,
            Some(&setup.nominal),
        )?;
        after_loop(&measured, &est)?;
        estimate.clone_from(&est.values);
        if k + 1 < settings.loops {
            // the next loop measures at the commands this estimate compensates
            commands = compensated_commands(model, &estimate, &setup.id_plan)?;
        }
        last = Some(est);
    }
    // `settings.validate` guarantees at least one loop
    last.ok_or_else(|| crate::Error::Option {
        option: "loops".into(),
        reason: "0: at least one loop".into(),
    })
}

/// Runs the experiment: the identification plan (the paper's 108-pose grid
/// tilted by `id_tilt_deg`, or `plan`), nominal commands, simulated tracker,
/// identify, compensate, measure again with the compensated commands and
/// identify relative to the last estimate, `loops` times; verification on the
/// verification plan (the 72 poses of layers z = +30 / -30, or `ver_plan`)
/// after each loop, then on the check sets (and, with `ver_plan`, as check
/// set `own`).
pub fn run_experiment(model: &Model, settings: &ExperimentSettings) -> Result<ExperimentResult> {
    // on the thread pool, as an identification (its many parallel parts
    // then hand work between the pool's threads, not to and from a caller
    // outside it)
    rayon::scope(|_| experiment_in_pool(model, settings))
}

/// [`run_experiment`], on a thread of the pool. The pose study reads
/// nothing of the loops (only the truth, the reference and the plans), so
/// it runs beside them ([`rayon::join`]): each side's parallel parts then
/// find the other thread busy more often than idle between them, which
/// saves CPU and wall time alike. An error of the loops is reported first,
/// as when the study ran after them.
fn experiment_in_pool(model: &Model, settings: &ExperimentSettings) -> Result<ExperimentResult> {
    settings.validate()?;
    let setup = Setup::new(model, settings)?;
    let truth_values = draw_truth(model, &TruthSigmas::default(), settings.truth_seed);
    let truth = Geometry::new(model, &truth_values)?;
    let (result, study) = rayon::join(
        || experiment_loops_and_checks(model, settings, &setup, &truth, truth_values),
        || {
            if settings.pose_study {
                pose_study(model, &truth, &setup.reference, &setup.ver_plan, settings)
            } else {
                Ok(Vec::new())
            }
        },
    );
    let mut result = result?;
    result.pose_study = study?;
    Ok(result)
}

/// Everything of [`run_experiment`] but the pose study (left empty).
fn experiment_loops_and_checks(
    model: &Model,
    settings: &ExperimentSettings,
    setup: &Setup,
    truth: &Geometry,
    truth_values: Vec<f64>,
) -> Result<ExperimentResult> {
    let (id_plan, ver_plan) = (&setup.id_plan, &setup.ver_plan);
    let identification_before = accuracy(truth, id_plan, &setup.nominal_id)?;
    let before = accuracy(truth, ver_plan, &setup.nominal_ver)?;
    // Tables 2-4 on the nominal robot at the plan's commands
    let identifiability = setup.nominal.identifiability().clone();
    let diagnosis = crate::identification::diagnosis::diagnose_nominal(
        model,
        &setup.nominal,
        crate::identification::diagnosis::Scaling::Paper,
    );
    let targets: std::collections::HashMap<&str, &TargetPose> =
        id_plan.iter().map(|p| (p.id.as_str(), p)).collect();
    let mut loops = Vec::with_capacity(settings.loops);
    let mut last_ver_cmds = Vec::new();
    let last = calibration_loops(model, settings, setup, truth, true, |measured, est| {
        let seen = summarise(
            measured
                .iter()
                .map(|m| pose_result(&m.id, &targets[m.id.as_str()].pose, &[m.attained]))
                .collect(),
        );
        let (ver_cmds, verification) = setup.verify(truth, &est.values)?;
        last_ver_cmds = ver_cmds;
        loops.push(LoopResult {
            measured: seen,
            residual_rms: est.residual_rms,
            estimate: est.values.clone(),
            verification,
        });
        Ok(())
    })?;
    let mut identification_notes = last.notes.clone();
    identification_notes.extend(last.flat.iter().map(|f| {
        format!(
            "practically unidentifiable: {} (data σ / prior σ = {:.1})",
            f.name(model),
            f.ratio
        )
    }));
    let (estimate, last_cov) = (last.values, last.covariance);
    let uncertainty = match &last_cov {
        None => None,
        Some(cov) => {
            let g = Geometry::new(model, &estimate)?;
            let refs: Vec<&[f64]> = last_ver_cmds.iter().map(|(_, c)| c.as_slice()).collect();
            let us = crate::identification::map::predicted_uncertainties(&g, &refs, cov)?;
            let mut out = Vec::with_capacity(ver_plan.len());
            for ((p, (id, _)), u) in ver_plan.iter().zip(&last_ver_cmds).zip(us) {
                out.push(crate::study::evaluation::PoseResult {
                    id: id.clone(),
                    target: p.pose,
                    attained: p.pose,
                    error: crate::se3::Twist::new(
                        u.pos_rms_mm,
                        0.0,
                        0.0,
                        u.ori_rms_deg.to_radians(),
                        0.0,
                        0.0,
                    ),
                    spread: Vec::new(),
                });
            }
            Some(summarise(out))
        }
    };
    let (mut checks, mut checks_before) = (Vec::new(), Vec::new());
    if settings.checks {
        // a verification plan of one's own is check set `own`, and the
        // paper's layers then an ordinary set
        let own = settings
            .ver_plan
            .as_ref()
            .map(|p| crate::study::checks::CheckSet {
                name: "own".into(),
                plan: p.clone(),
                is_verification_plan: true,
            });
        let has_own = own.is_some();
        let paper = crate::study::checks::check_sets(model)
            .into_iter()
            .map(|mut set| {
                set.is_verification_plan &= !has_own;
                set
            });
        for set in own.into_iter().chain(paper) {
            if let Some(last_loop) = loops.last().filter(|_| set.is_verification_plan) {
                // the verification plan in force: the last loop verified it
                // with this estimate, losing no pose
                checks_before.push((set.name.clone(), before.clone()));
                checks.push((set.name, last_loop.verification.clone(), 0));
                continue;
            }
            let (eval, lost) = compensated_accuracy(truth, &estimate, &set.plan)?;
            let nominal_cmds = plan_commands(model, &set.plan)?;
            checks_before.push((set.name.clone(), accuracy(truth, &set.plan, &nominal_cmds)?));
            checks.push((set.name, eval, lost));
        }
    }
    Ok(ExperimentResult {
        settings: settings.clone(),
        truth: truth_values,
        identifiability,
        diagnosis,
        identification_before,
        before,
        loops,
        checks,
        checks_before,
        identification_notes,
        uncertainty,
        pose_study: Vec::new(),
    })
}

/// Verification error against the number of poses: greedy D-optimal
/// prefixes of the tilted candidates (20°), one map identification from
/// nominal commands each (noise seed `settings.seed + 500`), compensated
/// verification on `ver_plan`. Sizes the identification refuses are left out.
fn pose_study(
    model: &Model,
    truth: &Geometry,
    reference: &crate::identification::Reference,
    ver_plan: &[TargetPose],
    settings: &ExperimentSettings,
) -> Result<Vec<(usize, crate::study::evaluation::Stats)>> {
    use crate::study::optimal::{candidate_rows, greedy_order, tilted_candidates};
    let cands = tilted_candidates(model, 20f64.to_radians(), 1);
    let rows = candidate_rows(
        model,
        &cands,
        settings.tracker.tracker_sigma,
        settings.tracker.reps as usize,
    )?;
    let max = POSE_STUDY_SIZES.iter().copied().max().unwrap_or(0);
    let order = greedy_order(&rows, max)?;
    // the rows are for the order alone: freed before the identifications,
    // which then reuse their memory
    drop(rows);
    let zero = vec![0.0; model.n_parameters()];
    // every size measures a prefix of the greedy order with the same noise
    // seed: the poses are measured once, each size takes its first n (the
    // simulation draws pose by pose, so a prefix is what measuring the first
    // n alone gives)
    let largest = POSE_STUDY_SIZES
        .iter()
        .copied()
        .filter(|&n| n <= order.len())
        .max()
        .unwrap_or(0);
    let plan: Vec<TargetPose> = order[..largest].iter().map(|&k| cands[k].clone()).collect();
    let cmds = plan_commands(model, &plan)?;
    let all = simulate_measured(truth, &cmds, &settings.tracker, settings.seed + 500)?;
    // and their nominal linearisation once (each size's is a prefix of it;
    // where it fails, each size's identification meets the failure itself
    // and that size is left out, as before)
    let refs: Vec<&[f64]> = cmds.iter().map(|(_, c)| c.as_slice()).collect();
    let nominal = NominalLinearisation::new(model, &refs).ok();
    // the measured poses keep the plan's order (a pose lost to the tracker
    // is left out): a size's data are those before its first pose not planned
    let index: std::collections::HashMap<&str, usize> = plan
        .iter()
        .enumerate()
        .map(|(k, t)| (t.id.as_str(), k))
        .collect();
    let mut out = Vec::new();
    for n in POSE_STUDY_SIZES {
        if n > order.len() {
            break;
        }
        let m = all
            .iter()
            .take_while(|p| index.get(p.id.as_str()).is_some_and(|&k| k < n))
            .count();
        let measured = &all[..m];
        // the estimate is all the study reads: no flat directions (the
        // refusal of sizes too poor to identify the reference set stays)
        let opts = Options {
            method: Method::Map,
            report: Report::Estimate,
            ..Options::default()
        };
        let Ok(est) = crate::identification::identify_with_nominal(
            model,
            reference,
            measured,
            &zero,
            &opts,
            nominal.as_ref(),
        ) else {
            continue;
        };
        let (eval, _) = compensated_accuracy(truth, &est.values, ver_plan)?;
        out.push((n, eval.all));
    }
    Ok(out)
}

/// Runs the experiment over `n` truth seeds from `settings.truth_seed` (and
/// noise seeds `settings.seed + 1000 k`), in parallel; returns (before, after)
/// verification statistics per run, in seed order, the same as
/// [`run_experiment`] gives for those seeds. Only those are computed: no
/// diagnosis, check sets, uncertainty or pose study, and the plans and the
/// identification reference once for all runs. `progress` is called after each run.
pub fn monte_carlo(
    model: &Model,
    settings: &ExperimentSettings,
    n: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<
    Vec<(
        crate::study::evaluation::Stats,
        crate::study::evaluation::Stats,
    )>,
> {
    use rayon::prelude::*;
    settings.validate()?;
    // the plans and the reference are the robot's, the same for every run
    let setup = Setup::new(model, settings)?;
    (0..n)
        .into_par_iter()
        .map(|k| {
            // a new measurement-noise realisation with every truth (noise seed steps by 1000)
            let s = ExperimentSettings {
                truth_seed: settings.truth_seed + k,
                seed: settings.seed + 1000 * k,
                ..settings.clone()
            };
            // only what is summarised: the verification before and after the
            // last loop, as `run_experiment` computes them
            let truth = Geometry::new(
                model,
                &draw_truth(model, &TruthSigmas::default(), s.truth_seed),
            )?;
            let before = accuracy(&truth, &setup.ver_plan, &setup.nominal_ver)?;
            let last = calibration_loops(model, &s, &setup, &truth, false, |_, _| Ok(()))?;
            let (_, after) = setup.verify(&truth, &last.values)?;
            progress();
            Ok((before.all, after.all))
        })
        .collect()
}

/// Median, smallest and largest of one figure over Monte Carlo runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Median over the runs.
    pub median: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl Spread {
    /// The spread of `v` (NaN-free, non-empty: figures of finished runs).
    pub fn of(v: &[f64]) -> Spread {
        let (min, max) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(*x), b.max(*x))
            });
        Spread {
            median: crate::linalg::median(v),
            min,
            max,
        }
    }
}

/// The four accuracy figures of a verification, as spreads over runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StatsSpread {
    /// Largest position error (mm).
    pub pos_max_mm: Spread,
    /// Mean position error (mm).
    pub pos_mean_mm: Spread,
    /// Largest orientation error (deg).
    pub ori_max_deg: Spread,
    /// Mean orientation error (deg).
    pub ori_mean_deg: Spread,
}

impl StatsSpread {
    /// The spreads of `runs`' statistics.
    pub fn of<'a>(runs: impl Iterator<Item = &'a crate::study::evaluation::Stats> + Clone) -> Self {
        let pick = |f: fn(&crate::study::evaluation::Stats) -> f64| {
            Spread::of(&runs.clone().map(f).collect::<Vec<_>>())
        };
        StatsSpread {
            pos_max_mm: pick(|s| s.pos_max_mm),
            pos_mean_mm: pick(|s| s.pos_mean_mm),
            ori_max_deg: pick(|s| s.ori_max_deg),
            ori_mean_deg: pick(|s| s.ori_mean_deg),
        }
    }
}

/// A Monte Carlo study of the experiment: its settings and the spread of
/// the verification before and after calibration over the runs.
#[derive(Debug, Clone, Serialize)]
pub struct MonteCarloSummary {
    /// Number of runs.
    pub runs: u64,
    /// First truth seed (run k uses `truth_seed + k`, noise `seed + 1000 k`).
    pub truth_seed: u64,
    /// Estimator name.
    pub method: &'static str,
    /// Loops per run.
    pub loops: usize,
    /// Verification before calibration.
    pub before: StatsSpread,
    /// Verification after the last loop.
    pub after: StatsSpread,
}

/// [`monte_carlo`] summarised.
pub fn monte_carlo_summary(
    model: &Model,
    settings: &ExperimentSettings,
    n: u64,
    progress: &(dyn Fn() + Sync),
) -> Result<MonteCarloSummary> {
    if n == 0 || n > 10_000 {
        return Err(crate::Error::Option {
            option: "monte_carlo".into(),
            reason: format!("{n}: between 1 and 10000 runs"),
        });
    }
    let runs = monte_carlo(model, settings, n, progress)?;
    Ok(MonteCarloSummary {
        runs: n,
        truth_seed: settings.truth_seed,
        method: settings.method.name(),
        loops: settings.loops,
        before: StatsSpread::of(runs.iter().map(|r| &r.0)),
        after: StatsSpread::of(runs.iter().map(|r| &r.1)),
    })
}

//! Forward and inverse kinematics of the actual (erroneous) robot, with the
//! passive joints of every closed loop solved by Newton on the closure.
//!
//! [`Geometry`] is a model with one value of the source errors (the *actual*
//! robot: `T = exp(δζ^) T_nominal`, `q = command + offset`); [`State`] is one
//! evaluated configuration (Pinocchio's `Data`): joint values, the pose of
//! every joint frame and the spatial unit twist of every joint, all in `{R_0}`.

pub mod nongeometric;
pub mod passive;
mod schur;
pub mod tricept;

use nalgebra::{DMatrix, DVector, Matrix6};

use crate::error::{Error, Result};
use crate::robot::Model;
use crate::se3::{exp_se3, left_jacobian_se3, log_so3, rotation_matrix, Pose, Twist};

/// The largest source error a [`Geometry`] accepts: (mm, rad). Anything
/// larger is a unit mistake or a diverged estimate, and would only make the
/// kinematics overflow.
pub const MAX_SOURCE_ERROR: (f64, f64) = (1e4, std::f64::consts::PI);

/// A robot with one value of its source errors.
#[derive(Debug, Clone)]
pub struct Geometry<'m> {
    /// The constant robot the source errors belong to.
    pub model: &'m Model,
    /// The source errors, canonical order (mm, rad).
    pub errors: Vec<f64>,
    /// Actual fixed transforms `exp(δζ^) T_nominal`, per limb.
    pub transforms: Vec<Vec<Pose>>,
    /// `J_l(δζ)` of every transform (the error model's left Jacobian), per limb.
    pub left_jacobians: Vec<Vec<Matrix6<f64>>>,
    /// Newton options of the loop closure (defaults: 50 iterations, 1e-9).
    pub closure: ClosureOptions,
    /// The model's parallel part in closed form ([`tricept`]), read on first
    /// use by [`start_closure`].
    parallel: std::sync::OnceLock<Option<tricept::ParallelPart>>,
}

impl<'m> Geometry<'m> {
    /// The nominal robot (all source errors zero): the model's transforms
    /// as they are, identity left Jacobians (`exp(0) = I`, `J_l(0) = I`).
    pub fn nominal(model: &'m Model) -> Self {
        Geometry {
            model,
            errors: vec![0.0; model.n_parameters()],
            transforms: model.limbs.iter().map(|l| l.transforms.clone()).collect(),
            left_jacobians: model
                .limbs
                .iter()
                .map(|l| vec![Matrix6::identity(); l.transforms.len()])
                .collect(),
            closure: ClosureOptions::default(),
            parallel: std::sync::OnceLock::new(),
        }
    }

    /// The actual robot with source errors `errors` (canonical order, mm and rad).
    pub fn new(model: &'m Model, errors: &[f64]) -> Result<Self> {
        if errors.len() != model.n_parameters() {
            return Err(Error::Parameters {
                reason: format!(
                    "{} values given, the robot has {} source errors",
                    errors.len(),
                    model.n_parameters()
                ),
            });
        }
        if let Some(i) = errors.iter().position(|v| !v.is_finite()) {
            return Err(Error::Parameters {
                reason: format!("{} is not finite", model.parameters[i].name),
            });
        }
        for (p, v) in model.parameters.iter().zip(errors) {
            let (limit, unit, shown) = match p.unit {
                crate::robot::Unit::Mm => (MAX_SOURCE_ERROR.0, "mm", *v),
                crate::robot::Unit::Rad => (MAX_SOURCE_ERROR.1, "deg", v.to_degrees()),
            };
            if v.abs() > limit {
                return Err(Error::Parameters {
                    reason: format!(
                        "{} = {shown:.6e} {unit} is beyond any source error (|value| <= {} {unit}); wrong units or a diverged estimate?",
                        p.name,
                        if unit == "mm" { limit } else { limit.to_degrees() }
                    ),
                });
            }
        }
        let mut transforms = Vec::with_capacity(model.limbs.len());
        let mut left_jacobians = Vec::with_capacity(model.limbs.len());
        for (li, limb) in model.limbs.iter().enumerate() {
            let mut ts = Vec::with_capacity(limb.transforms.len());
            let mut js = Vec::with_capacity(limb.transforms.len());
            for (k, t) in limb.transforms.iter().enumerate() {
                let s = model.structural_index(li, k);
                let zeta = Twist::from_column_slice(&errors[s..s + 6]);
                ts.push(exp_se3(&zeta) * t);
                js.push(left_jacobian_se3(&zeta));
            }
            transforms.push(ts);
            left_jacobians.push(js);
        }
        Ok(Geometry {
            model,
            errors: errors.to_vec(),
            transforms,
            left_jacobians,
            closure: ClosureOptions::default(),
            parallel: std::sync::OnceLock::new(),
        })
    }

    /// The offset of `joint` of `limb` (0 for a passive joint).
    pub fn offset(&self, limb: usize, joint: usize) -> f64 {
        self.model
            .offset_index(limb, joint)
            .map_or(0.0, |i| self.errors[i])
    }
}

/// One evaluated configuration of a [`Geometry`].
#[derive(Debug)]
pub struct State {
    /// Actual joint values per limb (mm, rad).
    pub q: Vec<Vec<f64>>,
    /// `frames[l][k]`: pose of the frame after joint k of limb l (k = 0: the base), in `{R_0}`.
    pub frames: Vec<Vec<Pose>>,
    /// `twists[l][j]`: spatial unit twist of joint j of limb l, in `{R_0}`.
    pub twists: Vec<Vec<Twist>>,
    /// End frame of each limb, in `{R_0}`.
    pub ends: Vec<Pose>,
    /// The measurement frame `{R_m}` in `{R_w}`.
    pub measurement: Pose,
    /// Newton iterations the closure took.
    pub closure_iterations: usize,
    /// The loop closure's working memory (its last factorised Jacobian),
    /// reused by a warm start from this state.
    pub closure_work: ClosureWork,
}

/// The working memory of the loop closure, kept in every [`State`] as
/// Pinocchio keeps an algorithm's work in its `Data`: the closure Jacobian's
/// LU factors, its pivots and the residual. A solve warm-started from a
/// state begins with a chord step on that state's factors (no
/// factorisation when the configuration moved little), and solving in place
/// ([`forward_kinematics_into`]) allocates nothing.
#[derive(Debug, Default)]
pub struct ClosureWork {
    lu: Vec<f64>,
    piv: Vec<usize>,
    r: Vec<f64>,
    step: Vec<f64>,
    /// The block factors ([`schur`]) where the closure has their structure
    /// (then `lu` is empty).
    blocks: Option<schur::BlockFactors>,
    /// The factors in `lu` (or `blocks`) are those of a (nearby) closure Jacobian.
    valid: bool,
}

// Clone by fields, so that `clone_from` reuses the nested vectors'
// allocations (a warm start copied into a state of the same robot
// allocates nothing).
impl Clone for State {
    fn clone(&self) -> Self {
        State {
            q: self.q.clone(),
            frames: self.frames.clone(),
            twists: self.twists.clone(),
            ends: self.ends.clone(),
            measurement: self.measurement,
            closure_iterations: self.closure_iterations,
            closure_work: self.closure_work.clone(),
        }
    }

    fn clone_from(&mut self, src: &Self) {
        self.q.clone_from(&src.q);
        self.frames.clone_from(&src.frames);
        self.twists.clone_from(&src.twists);
        self.ends.clone_from(&src.ends);
        self.measurement = src.measurement;
        self.closure_iterations = src.closure_iterations;
        self.closure_work.clone_from(&src.closure_work);
    }
}

impl Clone for ClosureWork {
    fn clone(&self) -> Self {
        ClosureWork {
            lu: self.lu.clone(),
            piv: self.piv.clone(),
            r: self.r.clone(),
            step: self.step.clone(),
            blocks: self.blocks.clone(),
            valid: self.valid,
        }
    }

    fn clone_from(&mut self, src: &Self) {
        self.lu.clone_from(&src.lu);
        self.piv.clone_from(&src.piv);
        self.r.clone_from(&src.r);
        self.step.clone_from(&src.step);
        self.blocks.clone_from(&src.blocks);
        self.valid = src.valid;
    }
}

impl State {
    /// The tool frame `{R_t}` in `{R_0}`.
    pub fn tool(&self, model: &Model) -> Pose {
        self.ends[model.main]
    }
    /// The measurement frame in `{R_0}`.
    pub fn measurement_in_base(&self, model: &Model) -> Pose {
        model.base_in_world.inverse() * self.measurement
    }
    /// Forgets the closure's factors (the joints were set from elsewhere).
    pub fn forget_closure_factors(&mut self) {
        self.closure_work.valid = false;
    }

    /// The platform frame in `{R_0}` (None for a serial robot).
    pub fn platform(&self, model: &Model) -> Option<Pose> {
        model.platform.map(|p| self.frames[model.main][p.joint])
    }
}

/// Fills the frames and twists of every limb at joint values `q`.
pub fn compute_state(geom: &Geometry, q: Vec<Vec<f64>>) -> State {
    let model = geom.model;
    let mut state = State {
        frames: q
            .iter()
            .map(|l| vec![Pose::identity(); l.len() + 1])
            .collect(),
        twists: q.iter().map(|l| vec![Twist::zeros(); l.len()]).collect(),
        ends: vec![Pose::identity(); model.limbs.len()],
        q,
        measurement: Pose::identity(),
        closure_iterations: 0,
        closure_work: ClosureWork::default(),
    };
    update_state(geom, &mut state);
    state
}

/// Recomputes, in place and without allocating, the frames, twists, limb
/// ends and measurement frame of `s` from its joint values `s.q`.
pub fn update_state(geom: &Geometry, s: &mut State) {
    for (li, limb) in geom.model.limbs.iter().enumerate() {
        update_limb(geom, s, li, 0, limb.joints.len());
    }
    update_measurement(geom.model, s);
}

/// Frames and twists of limb `li` for joints `from..upto`, from the frame
/// `s.frames[li][from]`; with `upto` its last joint, the limb's end too.
pub(crate) fn update_limb(geom: &Geometry, s: &mut State, li: usize, from: usize, upto: usize) {
    let limb = &geom.model.limbs[li];
    let ts = &geom.transforms[li];
    let (q, fr, tw) = (&s.q[li], &mut s.frames[li], &mut s.twists[li]);
    if from == 0 {
        fr[0] = Pose::identity();
    }
    let mut g = fr[from];
    for j in from..upto {
        let a = g * ts[j];
        tw[j] = limb.joints[j].kind.spatial_twist(&a);
        g = limb.joints[j].displaced(&a, q[j]);
        fr[j + 1] = g;
    }
    if upto == limb.joints.len() {
        s.ends[li] = g * ts[upto];
    }
}

pub(crate) fn update_measurement(model: &Model, s: &mut State) {
    s.measurement = model.base_in_world * s.ends[model.main] * model.tool_in_measurement.inverse();
}

/// What the closure needs, in place: every closing limb, and the main limb
/// up to the platform (the serial chain after it waits for [`finish_main`]).
fn update_closure_part(geom: &Geometry, s: &mut State, platform_joint: usize) {
    for (li, limb) in geom.model.limbs.iter().enumerate() {
        let upto = if li == geom.model.main {
            platform_joint
        } else {
            limb.joints.len()
        };
        update_limb(geom, s, li, 0, upto);
    }
}

/// The main limb after the platform and the measurement frame, once the closure is solved.
fn finish_main(geom: &Geometry, s: &mut State, platform_joint: usize) {
    let main = geom.model.main;
    update_limb(
        geom,
        s,
        main,
        platform_joint,
        geom.model.limbs[main].joints.len(),
    );
    update_measurement(geom.model, s);
}

/// The state at the joints' home values (the closure not yet solved).
pub fn home_state(geom: &Geometry) -> State {
    let q = geom
        .model
        .limbs
        .iter()
        .map(|l| l.joints.iter().map(|j| j.home).collect())
        .collect();
    compute_state(geom, q)
}

/// The error twist of a limb's loop error `e = end · (platform · attach)⁻¹`
/// to first order: `(p, 2 sgn(w) q_v)`, its translation and twice the vector
/// part of its unit quaternion `(w, q_v)` (the sign makes `w ≥ 0`). It is zero
/// exactly where `e` is the identity, and equals `log e` (spatial) up to
/// terms of second order in `e`, so Newton with the spatial twists of the
/// passive joints as its Jacobian converges quadratically to the same root
/// as on `log e` (for a square or overdetermined closure; one with more
/// passive joints than equations takes minimum-norm steps, whose root on its
/// self-motion depends on the path: there it moves by the second-order
/// difference of the two residuals); it takes no trigonometric function.
pub(crate) fn loop_error(e: &Pose) -> Twist {
    let q = e.rotation.quaternion();
    let k = if q.w < 0.0 { -2.0 } else { 2.0 };
    let p = e.translation.vector;
    Twist::new(p.x, p.y, p.z, k * q.i, k * q.j, k * q.k)
}

/// Closure residual of every closing limb, the [`loop_error`] of
/// `end · (platform · attach)⁻¹` (spatial), stacked in limb order into `r`
/// (6 per closing limb); returns its largest component (NaN when one is not finite).
fn closure_residual(model: &Model, s: &State, r: &mut [f64]) -> f64 {
    let Some(platform) = s.platform(model) else {
        return 0.0;
    };
    let (mut norm, mut finite) = (0.0f64, true);
    let closing = model
        .limbs
        .iter()
        .enumerate()
        .filter(|(_, l)| l.closes_on_platform);
    for (i, (l, limb)) in closing.enumerate() {
        let target = platform * limb.attach;
        let e = loop_error(&(s.ends[l] * target.inverse()));
        for (k, v) in e.iter().enumerate() {
            r[6 * i + k] = *v;
            norm = norm.max(v.abs());
        }
        finite &= e.iter().all(|v| v.is_finite());
    }
    if finite {
        norm
    } else {
        f64::NAN
    }
}

/// The block (0-based, in limb order) of limb `l`'s rows in the closure
/// residual, None when the limb does not close on the platform.
fn closing_block(model: &Model, l: usize) -> Option<usize> {
    model.limbs[l].closes_on_platform.then(|| {
        model.limbs[..l]
            .iter()
            .filter(|x| x.closes_on_platform)
            .count()
    })
}

/// Newton options of the loop closure, part of every [`Geometry`]
/// (`geom.closure`): change them there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosureOptions {
    /// Newton iterations before the closure counts as failed (default 50).
    pub max_iterations: usize,
    /// Largest residual component (mm / rad) of a solved closure (default 1e-9).
    pub tolerance: f64,
}

impl Default for ClosureOptions {
    fn default() -> Self {
        ClosureOptions {
            max_iterations: 50,
            tolerance: 1e-9,
        }
    }
}

/// Forward kinematics of the actual robot at `commands` (command order of
/// [`Model::actuated`], mm and rad): applies the offsets, solves the passive
/// joints of the closed loops by Newton (from `warm`, or the home values),
/// and checks joint limits.
///
/// # Errors
/// [`Error::Closure`] when Newton does not converge or the closure Jacobian is
/// singular (a singular configuration); [`Error::Unreachable`] when a joint
/// leaves its limits.
pub fn forward_kinematics(
    geom: &Geometry,
    commands: &[f64],
    warm: Option<&State>,
) -> Result<State> {
    check_commands(geom.model, commands)?;
    let mut state = match warm {
        Some(w) => w.clone(),
        None => {
            let mut s = home_state(geom);
            start_closure(geom, commands, &mut s);
            s
        }
    };
    forward_kinematics_into(geom, commands, &mut state)?;
    Ok(state)
}

/// [`forward_kinematics`] in place: `state` (of the same robot) is the warm
/// start (its passive joints and its closure factors) and receives the
/// result. Allocates nothing once `state` has been through one solve. On an
/// error `state` holds the last iterate.
///
/// # Errors
/// As [`forward_kinematics`].
pub fn forward_kinematics_into(geom: &Geometry, commands: &[f64], state: &mut State) -> Result<()> {
    let model = geom.model;
    check_commands(model, commands)?;
    check_command_limits(model, commands)?;
    for (c, &(l, j)) in commands.iter().zip(&model.actuated) {
        state.q[l][j] = c + geom.offset(l, j);
    }
    state.closure_iterations = 0;
    match model.platform {
        Some(p) if !model.passive.is_empty() => {
            update_closure_part(geom, state, p.joint);
            solve_closure(geom, state, p.joint)?;
            finish_main(geom, state, p.joint);
        }
        _ => update_state(geom, state),
    }
    check_limits(model, state)?;
    let m = &state.measurement;
    if !(m.translation.vector.iter().all(|x| x.is_finite())
        && m.rotation.coords.iter().all(|x| x.is_finite()))
    {
        return Err(Error::Closure {
            reason: "the pose overflowed (commands or geometry far beyond any robot)".into(),
        });
    }
    Ok(())
}

/// Writes into `state.q` the start of a cold loop closure at `commands`:
/// the nominal robot's passive joints there, in closed form, where the
/// robot's parallel part has the paper's structure ([`tricept`]), with each
/// closing leg as long as its command plus its offset (the actuated joints
/// themselves are the closure's to set). For the nominal
/// robot that is the closure's root; for an actual one it is millimetres
/// from it, where home or a neighbouring pose of a plan is a hundred. The
/// factors `state` keeps are marked stale (they are of another
/// configuration). False, and `state` untouched, for any other structure,
/// commands of another count, or where the closed form has no answer (the
/// closure then starts from `state` as it is).
pub fn start_closure(geom: &Geometry, commands: &[f64], state: &mut State) -> bool {
    let model = geom.model;
    let Some(part) = geom
        .parallel
        .get_or_init(|| tricept::ParallelPart::from_model(model))
    else {
        return false;
    };
    if commands.len() != model.actuated.len() {
        return false;
    }
    let lengths = std::array::from_fn(|i| {
        let k = part.leg_commands[i];
        let (l, j) = model.actuated[k];
        commands[k] + geom.offset(l, j)
    });
    let started = part.passive_into(lengths, &mut state.q);
    if started {
        state.closure_work.valid = false;
    }
    started
}

/// The commands' count and finiteness.
fn check_commands(model: &Model, commands: &[f64]) -> Result<()> {
    if commands.len() != model.n_commands() {
        return Err(Error::Parameters {
            reason: format!(
                "{} commands given, the robot has {} actuated joints",
                commands.len(),
                model.n_commands()
            ),
        });
    }
    if let Some(k) = commands.iter().position(|c| !c.is_finite()) {
        return Err(Error::Parameters {
            reason: format!("command {} is not finite", k + 1),
        });
    }
    Ok(())
}

/// Fills the closure Jacobian (n_eq x n_unk, column-major, into `out`): a
/// passive joint of a closing limb moves that limb's end by its unit twist,
/// one of the main limb before the platform moves the platform, so every
/// closing limb's residual by minus it.
fn closure_jacobian(model: &Model, s: &State, n_eq: usize, out: &mut [f64]) {
    out.fill(0.0);
    for (c, &(l, j)) in model.passive.iter().enumerate() {
        let xi = s.twists[l][j];
        let col = &mut out[c * n_eq..(c + 1) * n_eq];
        match closing_block(model, l) {
            Some(i) => col[6 * i..6 * i + 6].copy_from_slice(xi.as_slice()),
            None if l == model.main => {
                for block in col.chunks_exact_mut(6) {
                    for (v, x) in block.iter_mut().zip(xi.iter()) {
                        *v = -x;
                    }
                }
            }
            None => {}
        }
    }
}

/// The contraction per step below which the closure keeps reusing its
/// factors (chord Newton); a slower fall refactors. 1e-5: a residual
/// evaluation (four limbs' frames) costs about as much as a factorisation
/// here, so a chord step pays only where it falls as far as a Newton step
/// would (measured over the default experiment: 1e-5 takes 1.3 % fewer
/// instructions than 1e-3, 5.1 % fewer than 1e-2, 0.4 % fewer than 1e-4,
/// 1.0 % fewer than 1e-6). A warm start's first step is a chord step
/// anyway ([`CHORD_START`]).
const CHORD_CONTRACTION: f64 = 1e-5;

/// The largest closure residual (mm / rad) at which a warm start begins with
/// a chord step on the warm state's factors: the configuration moved by a
/// fraction of a millimetre (a toolpath step, a Newton step of the IK, a
/// calibration update), so its factors are nearly this configuration's.
const CHORD_START: f64 = 1.0;

/// The closure residual (mm / rad) below which the loop is closed to
/// rounding level whatever the path: a pose product a metre from the base
/// rounds at about 1e-13 mm, so a residual of a few 1e-13 is all rounding.
pub(crate) const ROUNDING: f64 = 1e-12;

/// Where a Newton iteration stands at residual `norm` after `prev`
/// ([`newton_stop`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum NewtonStop {
    /// Solved to rounding level: stop here.
    Solved,
    /// One more step reaches rounding level: take it and stop.
    LastStep,
    /// Go on.
    Continue,
}

/// The stopping rule of the closure and of the limb-by-limb inverse
/// (`ik::limbwise`): solved below `tolerance` once the residual no
/// longer halves per step or is below [`ROUNDING`]; below `tolerance`, with
/// the next residual predicted (at this step's contraction) below
/// [`ROUNDING`], after one more step.
pub(crate) fn newton_stop(norm: f64, prev: f64, tolerance: f64) -> NewtonStop {
    if norm < tolerance && (norm > 0.5 * prev || norm < ROUNDING) {
        NewtonStop::Solved
    } else if norm < tolerance && norm * (norm / prev) < ROUNDING {
        NewtonStop::LastStep
    } else {
        NewtonStop::Continue
    }
}

/// Newton on the passive joints until every closing limb meets the platform.
///
/// Chord Newton: the LU of the closure Jacobian (kept in
/// `state.closure_work`, so also across warm starts) is reused while the
/// residual keeps falling by [`CHORD_CONTRACTION`] (1e-5) per step,
/// refactored otherwise. It stops
/// below the tolerance once the residual no longer halves per step (or is
/// below [`ROUNDING`], 1e-12), or after one more step when that step's
/// residual is predicted below it: the root is reached to rounding level
/// whatever the path.
fn solve_closure(geom: &Geometry, state: &mut State, platform_joint: usize) -> Result<()> {
    let model = geom.model;
    let n_eq = 6 * model.limbs.iter().filter(|l| l.closes_on_platform).count();
    let n_unk = model.passive.len();
    let mut work = std::mem::take(&mut state.closure_work);
    // the dense factors only where the closure has no block structure
    let lu_len = |blocks: &Option<schur::BlockFactors>| {
        if blocks.is_some() {
            0
        } else {
            n_eq * n_unk
        }
    };
    if work.r.len() != n_eq.max(n_unk)
        || work.piv.len() != n_unk
        || work.lu.len() != lu_len(&work.blocks)
    {
        let blocks = if n_eq == n_unk {
            schur::BlockFactors::for_model(model)
        } else {
            None
        };
        work = ClosureWork {
            lu: vec![0.0; lu_len(&blocks)],
            piv: vec![0; n_unk],
            r: vec![0.0; n_eq.max(n_unk)],
            step: vec![0.0; n_unk],
            blocks,
            valid: false,
        };
    }
    let result = closure_iterations(geom, state, &mut work, (n_eq, n_unk), platform_joint);
    if result.is_err() {
        work.valid = false;
    }
    state.closure_work = work;
    result
}

/// The Newton iterations of [`solve_closure`] on its working memory.
fn closure_iterations(
    geom: &Geometry,
    state: &mut State,
    work: &mut ClosureWork,
    (n_eq, n_unk): (usize, usize),
    platform_joint: usize,
) -> Result<()> {
    let model = geom.model;
    let square = n_eq == n_unk;
    let singular = || Error::Closure {
        reason: "singular closure Jacobian (singular configuration)".into(),
    };
    let mut prev = f64::INFINITY;
    let opts = geom.closure;
    let mut chord_step = false;
    for it in 0..opts.max_iterations {
        let mut norm = closure_residual(model, state, &mut work.r[..n_eq]);
        if chord_step
            && norm.partial_cmp(&prev) != Some(std::cmp::Ordering::Less)
            && norm > opts.tolerance
        {
            // the reused factors (of a configuration farther away) made it
            // worse: take the step back and refactor here
            for (c, &(l, j)) in model.passive.iter().enumerate() {
                state.q[l][j] -= work.step[c];
            }
            update_closure_part(geom, state, platform_joint);
            work.valid = false;
            norm = closure_residual(model, state, &mut work.r[..n_eq]);
            prev = f64::INFINITY;
        }
        if !norm.is_finite() {
            break;
        }
        let stop = newton_stop(norm, prev, opts.tolerance);
        if stop == NewtonStop::Solved {
            state.closure_iterations = it;
            return Ok(());
        }
        let reuse = square
            && work.valid
            && if it == 0 {
                norm < CHORD_START
            } else {
                norm < CHORD_CONTRACTION * prev
            };
        chord_step = reuse;
        let last = stop == NewtonStop::LastStep;
        prev = norm;
        if square {
            if !reuse {
                work.valid = match work.blocks.as_mut() {
                    Some(b) => b.factor(model, state),
                    None => {
                        closure_jacobian(model, state, n_eq, &mut work.lu);
                        crate::linalg::lu_factor_in_place(&mut work.lu, n_unk, &mut work.piv)
                    }
                };
                if !work.valid {
                    return Err(singular());
                }
            }
            for v in work.r.iter_mut() {
                *v = -*v;
            }
            match work.blocks.as_mut() {
                Some(b) => b.solve(&mut work.r),
                None => crate::linalg::lu_solve_in_place(&work.lu, n_unk, &work.piv, &mut work.r),
            }
        } else {
            // more closure equations than passive joints (or fewer): least squares
            closure_jacobian(model, state, n_eq, &mut work.lu);
            let jac = DMatrix::from_column_slice(n_eq, n_unk, &work.lu);
            let rhs = -DVector::from_column_slice(&work.r[..n_eq]);
            let step = jac
                .svd(true, true)
                .solve(&rhs, 1e-12)
                .map_err(|_| singular())?;
            work.r[..n_unk].copy_from_slice(step.as_slice());
        }
        let step = &work.r[..n_unk];
        let amax = step.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if !step.iter().all(|v| v.is_finite()) || amax > 1e4 {
            return Err(Error::Closure {
                reason: format!("Newton diverged at iteration {it}"),
            });
        }
        for (c, &(l, j)) in model.passive.iter().enumerate() {
            state.q[l][j] += step[c];
        }
        work.step.copy_from_slice(step);
        update_closure_part(geom, state, platform_joint);
        if last {
            state.closure_iterations = it + 1;
            return Ok(());
        }
    }
    Err(Error::Closure {
        reason: format!(
            "no convergence in {} Newton iterations (residual {prev:.3e})",
            opts.max_iterations
        ),
    })
}

/// Joint limits: an actuated joint's limits bound its *command* (the
/// controller's range; an identified offset is a model quantity and may
/// absorb other errors), a passive joint's limits bound its solved value.
/// The commands are checked before the closure ([`check_command_limits`]);
/// this checks the passive joints after it.
pub(crate) fn check_limits(model: &Model, s: &State) -> Result<()> {
    // every joint is actuated or passive, and the actuated ones (their
    // commands) were checked before the closure
    for &(l, j) in &model.passive {
        let limb = &model.limbs[l];
        check_joint_limit(limb, &limb.joints[j], s.q[l][j])?;
    }
    Ok(())
}

/// The commands of the actuated joints against their limits, before any
/// closure is solved: a command far outside them is named as such, not as
/// a closure that fails to converge.
pub(crate) fn check_command_limits(model: &Model, commands: &[f64]) -> Result<()> {
    for (&(l, j), &c) in model.actuated.iter().zip(commands) {
        check_joint_limit(&model.limbs[l], &model.limbs[l].joints[j], c)?;
    }
    Ok(())
}

/// One joint value `v` (mm or rad) against the joint's limits, the message
/// in the joint's file units (mm or deg).
pub fn check_joint_limit(
    limb: &crate::robot::Limb,
    joint: &crate::robot::Joint,
    v: f64,
) -> Result<()> {
    let Some((lo, hi)) = joint.limits else {
        return Ok(());
    };
    if v >= lo && v <= hi {
        return Ok(());
    }
    let (k, unit) = match joint.kind {
        crate::robot::JointKind::Revolute => (180.0 / std::f64::consts::PI, "deg"),
        crate::robot::JointKind::Prismatic => (1.0, "mm"),
    };
    Err(Error::Workspace {
        reason: format!(
            "joint {}.{} = {:.4} {unit} outside its limits [{:.4}, {:.4}] {unit}",
            limb.name,
            joint.name,
            v * k,
            lo * k,
            hi * k
        ),
    })
}

/// The pose error `δρ = (dr; dθ)` of `actual` against `reference`, both in
/// `{R_w}`: dr the position difference, dθ = vee(log(R_a R_rᵀ)) (Eq. (23),
/// with the rotation vector in place of a difference of angles).
pub fn pose_error(actual: &Pose, reference: &Pose) -> Twist {
    let dr = actual.translation.vector - reference.translation.vector;
    let dth = log_so3(&(rotation_matrix(actual) * rotation_matrix(reference).transpose()));
    Twist::new(dr.x, dr.y, dr.z, dth.x, dth.y, dth.z)
}

/// Poses per parallel chunk of [`forward_kinematics_many`]; each chunk
/// warm-starts its closure from the previous pose of the chunk. Fixed (not
/// derived from the thread count) so that results are bit-identical on any machine.
pub(crate) const CHUNK: usize = 12;

/// Forward kinematics at many commands, in parallel over deterministic
/// chunks. An error names the pose by its position in the set.
pub fn forward_kinematics_many(geom: &Geometry, commands: &[&[f64]]) -> Result<Vec<State>> {
    forward_kinematics_many_pooled(geom, commands, &StatePool::default())
}

/// Spare [`State`]s of a robot, kept between evaluations that solve many
/// closures (an identification solves two or three sets of one state per
/// pose): a state taken from here is overwritten by a copy (`clone_from`,
/// which reuses its vectors), so the twenty-odd vectors of each state are
/// allocated once, not at every identification. The numbers are those of
/// fresh states, to the bit. An identification `Reference` keeps one.
#[derive(Debug, Default)]
pub struct StatePool(std::sync::Mutex<Vec<State>>);

/// The most states a [`StatePool`] keeps (about ten identifications of the
/// paper robot's 108 poses).
const POOL_MAX: usize = 2048;

impl StatePool {
    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<State>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Up to `n` kept states, in no particular condition (the caller
    /// overwrites them).
    pub fn take(&self, n: usize) -> Vec<State> {
        let mut kept = self.lock();
        let from = kept.len().saturating_sub(n);
        kept.split_off(from)
    }

    /// Keeps `states` for later (beyond `POOL_MAX` (2,048) they are dropped).
    pub fn give(&self, states: Vec<State>) {
        let mut kept = self.lock();
        let room = POOL_MAX.saturating_sub(kept.len());
        kept.extend(states.into_iter().take(room));
    }
}

/// A new pool is empty: a copy of a pool keeps nothing.
impl Clone for StatePool {
    fn clone(&self) -> Self {
        StatePool::default()
    }
}

/// [`forward_kinematics_many`] into states taken from `pool` (as many as it
/// has; the rest are new copies of home): each chunk's first pose solved
/// from home, the others from the pose before, each from its closed-form
/// start where the robot has one ([`start_closure`]: the joints then come
/// from there, the closure factors still from the pose before), the same
/// bits whatever the pool held.
///
/// # Errors
/// As [`forward_kinematics_many`] (the first failing pose in order).
pub fn forward_kinematics_many_pooled(
    geom: &Geometry,
    commands: &[&[f64]],
    pool: &StatePool,
) -> Result<Vec<State>> {
    use rayon::prelude::*;
    let home = home_state(geom);
    let mut states = pool.take(commands.len());
    while states.len() < commands.len() {
        states.push(home.clone());
    }
    let results: Vec<Result<()>> = states
        .par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            for i in 0..chunk.len() {
                let k = c * CHUNK + i;
                // the first pose of a chunk from home, the others from the one
                // before, and the joints from the closed form where there is one
                let (before, rest) = chunk.split_at_mut(i);
                rest[0].clone_from(before.last().unwrap_or(&home));
                start_closure(geom, commands[k], &mut rest[0]);
                forward_kinematics_into(geom, commands[k], &mut rest[0]).map_err(|e| {
                    Error::UnreachableInSet {
                        index: k,
                        reason: e.to_string(),
                    }
                })?;
            }
            Ok(())
        })
        .collect();
    for r in results {
        r?;
    }
    Ok(states)
}

/// Forward kinematics at many commands, each warm-started from its own
/// state in `warm` (the same poses under a slightly different geometry, as
/// in the iterations of an identification), in parallel. An error names the
/// pose by its position in the set.
pub fn forward_kinematics_from_states(
    geom: &Geometry,
    commands: &[&[f64]],
    warm: &[State],
) -> Result<Vec<State>> {
    let mut out = Vec::with_capacity(warm.len());
    forward_kinematics_from_states_into(geom, commands, warm, &mut out)?;
    Ok(out)
}

/// [`forward_kinematics_from_states`] into `out`: `out[k]` becomes a copy
/// of `warm[k]` (reusing its allocations, so once `out` has held states of
/// this robot nothing is allocated) and is solved in place
/// ([`forward_kinematics_from_states`] is this into a fresh vector); on an
/// error `out` holds partial results and `warm` is untouched.
///
/// # Errors
/// As [`forward_kinematics_from_states`].
pub fn forward_kinematics_from_states_into(
    geom: &Geometry,
    commands: &[&[f64]],
    warm: &[State],
    out: &mut Vec<State>,
) -> Result<()> {
    use rayon::prelude::*;
    if warm.len() != commands.len() {
        return Err(Error::Parameters {
            reason: format!("{} warm states for {} commands", warm.len(), commands.len()),
        });
    }
    out.truncate(warm.len());
    let kept = out.len();
    out.extend(warm[kept..].iter().cloned());
    out.par_iter_mut()
        .zip(commands.par_iter().zip(warm))
        .enumerate()
        .try_for_each(|(k, (s, (c, w)))| {
            if k < kept {
                // the states appended above are copies already
                s.clone_from(w);
            }
            forward_kinematics_into(geom, c, s).map_err(|e| Error::UnreachableInSet {
                index: k,
                reason: e.to_string(),
            })
        })
}

/// A target pose of `{R_m}` in `{R_w}`.
#[derive(Debug, Clone)]
pub struct TargetPose {
    /// Identifier of the pose, unique in its set (e.g. `z+60_x-250_y+150`).
    pub id: String,
    /// The pose of `{R_m}` in `{R_w}`.
    pub pose: Pose,
}

/// Joint commands for one pose (internal units: mm, rad).
#[derive(Debug, Clone)]
pub struct CommandRow {
    /// Identifier of the pose the commands reach.
    pub id: String,
    /// One value per actuated joint, in command order (mm, rad).
    pub commands: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::rng::Rng;

    /// The closure's loop error against the logarithm: zero at the identity,
    /// equal to `log_se3` up to second order (the difference falls 100-fold
    /// when the error falls 10-fold), whatever the quaternion's sign.
    #[test]
    fn the_loop_error_is_the_log_to_first_order() {
        assert_eq!(loop_error(&Pose::identity()), Twist::zeros());
        let mut r = Rng::new(3);
        for _ in 0..200 {
            let dir = Twist::from_fn(|_, _| r.normal());
            let (mut prev, mut ratio) = (f64::NAN, f64::INFINITY);
            for eps in [1e-2, 1e-3, 1e-4] {
                let e = exp_se3(&(dir * eps));
                let flipped = Pose::from_parts(
                    e.translation,
                    nalgebra::UnitQuaternion::new_unchecked(-e.rotation.into_inner()),
                );
                let (a, b) = (loop_error(&e), loop_error(&flipped));
                assert_eq!(a, b, "the quaternion's sign does not matter");
                let d = (a - crate::se3::log_se3(&e)).amax();
                assert!(d <= 10.0 * eps * eps * dir.amax().powi(2), "{eps}: {d}");
                if prev.is_finite() && d > 1e-14 {
                    ratio = prev / d;
                }
                prev = d;
            }
            assert!(ratio > 50.0, "second order: {ratio}");
        }
    }

    /// Closures solved into recycled states (of other poses, of another
    /// geometry, of another robot, or too few) are those solved into fresh
    /// ones, to the bit; a failing pose is named as without the pool.
    #[test]
    fn pooled_states_give_the_fresh_closures_to_the_bit() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let plan = crate::plan::identification_plan(&model);
        let cmds = crate::study::experiment::plan_commands(&model, &plan).unwrap();
        let refs: Vec<&[f64]> = cmds.iter().map(|(_, c)| c.as_slice()).collect();
        let nominal = Geometry::nominal(&model);
        let fresh = forward_kinematics_many(&nominal, &refs).unwrap();
        let pool = StatePool::default();
        // states of a perturbed geometry at other poses, and of another robot
        let other = Geometry::new(&model, &vec![0.01; model.n_parameters()]).unwrap();
        pool.give(forward_kinematics_many(&other, &refs[5..40]).unwrap());
        let six_r = crate::robot::builtin::load_robot("6r").unwrap();
        pool.give(vec![home_state(&Geometry::nominal(&six_r)); 3]);
        let pooled = forward_kinematics_many_pooled(&nominal, &refs, &pool).unwrap();
        assert_eq!(pooled.len(), fresh.len());
        for (a, b) in pooled.iter().zip(&fresh) {
            assert_eq!(a.q, b.q);
            assert_eq!(a.frames, b.frames);
            assert_eq!(a.twists, b.twists);
            assert_eq!(a.measurement, b.measurement);
            assert_eq!(a.closure_iterations, b.closure_iterations);
        }
        // a pose out of reach: the same error either way
        let mut bad: Vec<Vec<f64>> = cmds.iter().map(|(_, c)| c.clone()).collect();
        bad[17][0] += 5000.0;
        let bad_refs: Vec<&[f64]> = bad.iter().map(Vec::as_slice).collect();
        pool.give(pooled);
        assert_eq!(
            forward_kinematics_many_pooled(&nominal, &bad_refs, &pool)
                .unwrap_err()
                .to_string(),
            forward_kinematics_many(&nominal, &bad_refs)
                .unwrap_err()
                .to_string()
        );
    }
}

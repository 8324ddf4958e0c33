//! Forward and inverse kinematics of the actual (erroneous) robot, with the
//! passive joints of every closed loop solved by Newton on the closure.
//!
//! [`Geometry`] is a model with one value of the source errors (the *actual*
//! robot: `T = exp(δζ^) T_nominal`, `q = command + offset`); [`State`] is one
//! evaluated configuration (Pinocchio's `Data`): joint values, the pose of
//! every joint frame and the spatial unit twist of every joint, all in `{R_0}`.

pub mod nongeometric;

use nalgebra::{DMatrix, DVector, Matrix6};

use crate::error::{Error, Result};
use crate::robot::Model;
use crate::se3::{exp_se3, left_jacobian_se3, log_se3, log_so3, rotation_matrix, Pose, Twist};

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
}

impl<'m> Geometry<'m> {
    /// The nominal robot (all source errors zero).
    pub fn nominal(model: &'m Model) -> Self {
        Self::new(model, &vec![0.0; model.n_parameters()])
            .expect("zero errors have the right length")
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
#[derive(Debug, Clone)]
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
    /// The platform frame in `{R_0}` (None for a serial robot).
    pub fn platform(&self, model: &Model) -> Option<Pose> {
        model.platform.map(|p| self.frames[model.main][p.joint])
    }
}

/// Fills the frames and twists of every limb at joint values `q`.
pub fn compute_state(geom: &Geometry, q: Vec<Vec<f64>>) -> State {
    let model = geom.model;
    let mut frames = Vec::with_capacity(model.limbs.len());
    let mut twists = Vec::with_capacity(model.limbs.len());
    let mut ends = Vec::with_capacity(model.limbs.len());
    for (li, limb) in model.limbs.iter().enumerate() {
        let ts = &geom.transforms[li];
        let mut g = Pose::identity();
        let mut fr = Vec::with_capacity(limb.joints.len() + 1);
        let mut tw = Vec::with_capacity(limb.joints.len());
        fr.push(g);
        for (j, joint) in limb.joints.iter().enumerate() {
            let a = g * ts[j];
            tw.push(joint.kind.spatial_twist(&a));
            g = a * joint.displacement(q[li][j]);
            fr.push(g);
        }
        ends.push(g * ts[limb.joints.len()]);
        frames.push(fr);
        twists.push(tw);
    }
    let measurement = model.base_in_world * ends[model.main] * model.tool_in_measurement.inverse();
    State {
        q,
        frames,
        twists,
        ends,
        measurement,
        closure_iterations: 0,
    }
}

/// Closure residual of every closing limb: `log(end · (platform · attach)⁻¹)`, spatial, stacked.
fn closure_residual(model: &Model, s: &State) -> DVector<f64> {
    let closing: Vec<usize> = (0..model.limbs.len())
        .filter(|&l| model.limbs[l].closes_on_platform)
        .collect();
    let mut r = DVector::zeros(6 * closing.len());
    if let Some(platform) = s.platform(model) {
        for (i, &l) in closing.iter().enumerate() {
            let target = platform * model.limbs[l].attach;
            let e = log_se3(&(s.ends[l] * target.inverse()));
            r.fixed_rows_mut::<6>(6 * i).copy_from(&e);
        }
    }
    r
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
    let model = geom.model;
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
    let mut q: Vec<Vec<f64>> = match warm {
        Some(w) => w.q.clone(),
        None => model
            .limbs
            .iter()
            .map(|l| l.joints.iter().map(|j| j.home).collect())
            .collect(),
    };
    check_command_limits(model, commands)?;
    for (c, &(l, j)) in commands.iter().zip(&model.actuated) {
        q[l][j] = c + geom.offset(l, j);
    }
    let mut state = compute_state(geom, q);
    if !model.passive.is_empty() {
        solve_closure(geom, &mut state)?;
    }
    check_limits(model, &state, commands)?;
    let m = &state.measurement;
    if !(m.translation.vector.iter().all(|x| x.is_finite())
        && m.rotation.coords.iter().all(|x| x.is_finite()))
    {
        return Err(Error::Closure {
            reason: "the pose overflowed (commands or geometry far beyond any robot)".into(),
        });
    }
    Ok(state)
}

fn solve_closure(geom: &Geometry, state: &mut State) -> Result<()> {
    let model = geom.model;
    let closing: Vec<usize> = (0..model.limbs.len())
        .filter(|&l| model.limbs[l].closes_on_platform)
        .collect();
    let n_eq = 6 * closing.len();
    let n_unk = model.passive.len();
    let mut prev = f64::INFINITY;
    // chord Newton: the LU of the closure Jacobian is reused while the
    // residual keeps falling tenfold per step, refactored otherwise
    let mut lu: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>> = None;
    let opts = geom.closure;
    for it in 0..opts.max_iterations {
        let r = closure_residual(model, state);
        let norm = r.amax();
        if !norm.is_finite() {
            break;
        }
        if norm < opts.tolerance && (norm > 0.5 * prev || norm < 1e-13) {
            state.closure_iterations = it;
            return Ok(());
        }
        let reuse = n_eq == n_unk && lu.is_some() && norm < 0.1 * prev;
        prev = norm;
        if reuse {
            let step = lu
                .as_ref()
                .expect("reuse")
                .solve(&(-&r))
                .ok_or_else(|| Error::Closure {
                    reason: "singular closure Jacobian (singular configuration)".into(),
                })?;
            let mut q = std::mem::take(&mut state.q);
            for (c, &(l, j)) in model.passive.iter().enumerate() {
                q[l][j] += step[c];
            }
            *state = compute_state(geom, q);
            continue;
        }
        let mut jac = DMatrix::zeros(n_eq, n_unk);
        for (c, &(l, j)) in model.passive.iter().enumerate() {
            let xi = state.twists[l][j];
            if l == model.main {
                for i in 0..closing.len() {
                    jac.fixed_view_mut::<6, 1>(6 * i, c).copy_from(&(-xi));
                }
            } else {
                let i = closing
                    .iter()
                    .position(|&x| x == l)
                    .expect("passive joint on a closing limb");
                jac.fixed_view_mut::<6, 1>(6 * i, c).copy_from(&xi);
            }
        }
        let step = if n_eq == n_unk {
            let f = jac.lu();
            let step = f.solve(&(-&r));
            lu = Some(f);
            step
        } else {
            jac.svd(true, true).solve(&(-&r), 1e-12).ok()
        };
        let step = step.ok_or_else(|| Error::Closure {
            reason: "singular closure Jacobian (singular configuration)".into(),
        })?;
        if step.amax() > 1e4 || !step.amax().is_finite() {
            return Err(Error::Closure {
                reason: format!("Newton diverged at iteration {it}"),
            });
        }
        let mut q = std::mem::take(&mut state.q);
        for (c, &(l, j)) in model.passive.iter().enumerate() {
            q[l][j] += step[c];
        }
        *state = compute_state(geom, q);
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
fn check_limits(model: &Model, s: &State, commands: &[f64]) -> Result<()> {
    for (l, limb) in model.limbs.iter().enumerate() {
        for (j, joint) in limb.joints.iter().enumerate() {
            let v = match model.actuated.iter().position(|&x| x == (l, j)) {
                Some(c) => commands[c],
                None => s.q[l][j],
            };
            check_joint_limit(limb, joint, v)?;
        }
    }
    Ok(())
}

/// The commands of the actuated joints against their limits, before any
/// closure is solved: a command far outside them is named as such, not as
/// a closure that fails to converge.
fn check_command_limits(model: &Model, commands: &[f64]) -> Result<()> {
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
const CHUNK: usize = 12;

/// Forward kinematics at many commands, in parallel over deterministic
/// chunks. An error names the pose by its position in the set.
pub fn forward_kinematics_many(geom: &Geometry, commands: &[&[f64]]) -> Result<Vec<State>> {
    use rayon::prelude::*;
    let idx: Vec<usize> = (0..commands.len()).collect();
    let chunks: Vec<Result<Vec<State>>> = idx
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut out: Vec<State> = Vec::with_capacity(chunk.len());
            for &k in chunk {
                let s = forward_kinematics(geom, commands[k], out.last()).map_err(|e| {
                    Error::UnreachableInSet {
                        index: k,
                        reason: e.to_string(),
                    }
                })?;
                out.push(s);
            }
            Ok(out)
        })
        .collect();
    let mut states = Vec::with_capacity(commands.len());
    for c in chunks {
        states.extend(c?);
    }
    Ok(states)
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

//! Non-geometric joint errors: terms that add to a joint's angle a value
//! that depends on the configuration, `q_i' = q_i + Σ_e p_e f_e(q)`, linear
//! in their parameters `p_e`.
//!
//! - **Joint compliance** (`compliance`, per joint i): `f = τ_i(q)`, the
//!   gravity torque about joint i (N·m), so `p = 1/stiffness` (rad/N·m).
//!   With the nominal joint frames at the commanded configuration, joint i's
//!   axis `z_i` through `o_i` (`{R_0}`) and the centre of mass `c_j` (mm) of
//!   every body j ≥ i carried by it:
//!   `τ_i = z_i · Σ_{j≥i} ((c_j − o_i)/1000) × (m_j g)`, g in `{R_0}`.
//! - **Cyclic error** (`cyclic`, per joint i and order n ≥ 1, two
//!   parameters): `f = sin(n q_i)` and `f = cos(n q_i)`. Order 1 is the
//!   once-per-turn error of an eccentric encoder or bearing; higher orders
//!   are the periodic errors of a gear or an encoder track (the UR10 of
//!   `examples/ur10` shows one at 17 per turn on its shoulder-lift joint, the
//!   same in two series measured from two tracker stations).

use nalgebra::Point3;

use crate::error::{Error, Result};
use crate::kinematics::{forward_kinematics, Geometry, State};
use crate::robot::Model;
use crate::se3::Pose;

/// One non-geometric parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Term {
    /// Gravity torque of joint `joint` (0-based command index), rad/(N·m).
    Compliance {
        /// The joint's 0-based index in the command order.
        joint: usize,
    },
    /// `sin(order · q)` of joint `joint`, rad.
    CyclicSin {
        /// The joint's 0-based index in the command order.
        joint: usize,
        /// Periods per turn of the joint (1 = once per turn).
        order: u32,
    },
    /// `cos(order · q)` of joint `joint`, rad.
    CyclicCos {
        /// The joint's 0-based index in the command order.
        joint: usize,
        /// Periods per turn of the joint (1 = once per turn).
        order: u32,
    },
}

/// A cyclic error to model: a joint (1-based, as the command-line lists
/// give it) and its order (periods per turn).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cyclic {
    /// The joint, 1-based.
    pub joint: usize,
    /// Periods per turn, ≥ 1.
    pub order: u32,
}

impl Cyclic {
    /// The once-per-turn error of joint `joint` (1-based).
    pub fn once_per_turn(joint: usize) -> Self {
        Cyclic { joint, order: 1 }
    }

    /// Parses `J` (order 1) or `J:N` (order N), e.g. `1` or `2:17`.
    pub fn parse(s: &str) -> Option<Self> {
        let (j, n) = match s.trim().split_once(':') {
            Some((j, n)) => (j.trim(), n.trim().parse().ok()?),
            None => (s.trim(), 1),
        };
        Some(Cyclic {
            joint: j.parse().ok()?,
            order: n,
        })
    }
}

impl Term {
    /// The command index the term acts on.
    pub fn joint(self) -> usize {
        match self {
            Term::Compliance { joint }
            | Term::CyclicSin { joint, .. }
            | Term::CyclicCos { joint, .. } => joint,
        }
    }

    /// Name in parameter files, e.g. `compliance.elbow`,
    /// `cyclic_sin.shoulder_pan` (order 1), `cyclic_cos_17.shoulder_lift`.
    pub fn name(self, model: &Model) -> String {
        let j = model
            .actuated_joints()
            .nth(self.joint())
            .map_or("?", |j| j.name.as_str());
        match self {
            Term::Compliance { .. } => format!("compliance.{j}"),
            Term::CyclicSin { order: 1, .. } => format!("cyclic_sin.{j}"),
            Term::CyclicCos { order: 1, .. } => format!("cyclic_cos.{j}"),
            Term::CyclicSin { order, .. } => format!("cyclic_sin_{order}.{j}"),
            Term::CyclicCos { order, .. } => format!("cyclic_cos_{order}.{j}"),
        }
    }

    /// Parses a name written by [`Term::name`].
    pub fn parse(model: &Model, s: &str) -> Option<Term> {
        let (kind, j) = s.split_once('.')?;
        let joint = model.actuated_joints().position(|x| x.name == j)?;
        if kind == "compliance" {
            return Some(Term::Compliance { joint });
        }
        // `cyclic_sin` (order 1) or `cyclic_sin_N`, N > 1 written as `name` writes it
        let wave_order = kind.strip_prefix("cyclic_")?;
        let (wave, order) = match wave_order.split_once('_') {
            None => (wave_order, 1),
            Some((w, n)) => (
                w,
                n.parse::<u32>()
                    .ok()
                    .filter(|o| *o > 1 && o.to_string() == n)?,
            ),
        };
        match wave {
            "sin" => Some(Term::CyclicSin { joint, order }),
            "cos" => Some(Term::CyclicCos { joint, order }),
            _ => None,
        }
    }
}

/// The terms selected by joint lists (1-based joint numbers), checked
/// against the model: compliance needs link masses, both need a serial arm,
/// a cyclic order is 1..=360 and each (joint, order) is given once.
pub fn select_terms(model: &Model, compliance: &[usize], cyclic: &[Cyclic]) -> Result<Vec<Term>> {
    let n = model.n_commands();
    let check = |opt: &str, j: usize| -> Result<usize> {
        if j == 0 || j > n {
            return Err(Error::Option {
                option: opt.into(),
                reason: format!("joint {j}: the robot has joints 1..{n}"),
            });
        }
        Ok(j - 1)
    };
    if (!compliance.is_empty() || !cyclic.is_empty())
        && (model.limbs.len() != 1 || model.limbs[0].joints.iter().any(|j| !j.actuated))
    {
        return Err(Error::Option {
            option: if compliance.is_empty() {
                "cyclic"
            } else {
                "compliance"
            }
            .into(),
            reason: "non-geometric terms are modelled for serial arms only".into(),
        });
    }
    let mut out = Vec::new();
    for (k, &j) in compliance.iter().enumerate() {
        if compliance[..k].contains(&j) {
            return Err(Error::Option {
                option: "compliance".into(),
                reason: format!("joint {j} is given twice"),
            });
        }
        if model.setup.links.len() != model.limbs[0].joints.len() {
            return Err(Error::Option {
                option: "compliance".into(),
                reason: format!(
                    "robot '{}' gives no link masses (mass and com per joint in its description)",
                    model.name
                ),
            });
        }
        out.push(Term::Compliance {
            joint: check("compliance", j)?,
        });
    }
    for (k, c) in cyclic.iter().enumerate() {
        let joint = check("cyclic", c.joint)?;
        if !(1..=360).contains(&c.order) {
            return Err(Error::Option {
                option: "cyclic".into(),
                reason: format!(
                    "joint {}: order {} (periods per turn) must be 1..360",
                    c.joint, c.order
                ),
            });
        }
        if cyclic[..k].contains(c) {
            return Err(Error::Option {
                option: "cyclic".into(),
                reason: format!("joint {} order {} is given twice", c.joint, c.order),
            });
        }
        let order = c.order;
        out.push(Term::CyclicSin { joint, order });
        out.push(Term::CyclicCos { joint, order });
    }
    Ok(out)
}

/// Gravity torque (N·m) about every joint of a serial arm at the nominal
/// robot and `commands`.
pub fn gravity_torques(model: &Model, commands: &[f64]) -> Result<Vec<f64>> {
    let geom = Geometry::nominal(model);
    let s = forward_kinematics(&geom, commands, None)?;
    let l = &model.limbs[0];
    let n = l.joints.len();
    let g = model.setup.gravity;
    let coms: Vec<_> = (0..n)
        .map(|j| (s.frames[0][j + 1] * Point3::from(model.setup.links[j].com)).coords)
        .collect();
    Ok((0..n)
        .map(|i| {
            let a = s.frames[0][i] * l.transforms[i];
            let z = a.rotation * nalgebra::Vector3::z();
            let o = a.translation.vector;
            let m: nalgebra::Vector3<f64> = (i..n)
                .map(|j| ((coms[j] - o) / 1000.0).cross(&(g * model.setup.links[j].mass)))
                .sum();
            z.dot(&m)
        })
        .collect())
}

/// The feature `f_e(q)` of every term at `commands`.
pub fn features(model: &Model, terms: &[Term], commands: &[f64]) -> Result<Vec<f64>> {
    let tau = if terms.iter().any(|t| matches!(t, Term::Compliance { .. })) {
        Some(gravity_torques(model, commands)?)
    } else {
        None
    };
    Ok(terms
        .iter()
        .map(|t| match *t {
            Term::Compliance { joint } => tau.as_ref().expect("computed")[joint],
            Term::CyclicSin { joint, order } => (f64::from(order) * commands[joint]).sin(),
            Term::CyclicCos { joint, order } => (f64::from(order) * commands[joint]).cos(),
        })
        .collect())
}

/// The commands the geometric model sees: `commands + Σ p_e f_e`.
pub fn effective_commands(
    terms: &[Term],
    values: &[f64],
    features: &[f64],
    commands: &[f64],
) -> Vec<f64> {
    let mut q = commands.to_vec();
    for ((t, v), f) in terms.iter().zip(values).zip(features) {
        q[t.joint()] += v * f;
    }
    q
}

/// A calibrated robot: source errors and non-geometric terms.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// Source errors, canonical order (mm, rad).
    pub values: Vec<f64>,
    /// The non-geometric terms, in the order of `extra`.
    pub terms: Vec<Term>,
    /// One value per term.
    pub extra: Vec<f64>,
}

impl Calibration {
    /// The nominal robot, no terms.
    pub fn nominal(model: &Model) -> Self {
        Calibration {
            values: vec![0.0; model.n_parameters()],
            terms: Vec::new(),
            extra: Vec::new(),
        }
    }
}

/// Predicted measurement frame `{R_m}` in `{R_w}` at `commands`.
pub fn predict_state(
    model: &Model,
    geom: &Geometry,
    cal: &Calibration,
    commands: &[f64],
) -> Result<(State, Vec<f64>)> {
    let f = features(model, &cal.terms, commands)?;
    let q = effective_commands(&cal.terms, &cal.extra, &f, commands);
    let s = forward_kinematics(geom, &q, None)?;
    Ok((s, f))
}

/// Predicted pose of `{R_m}` for each command vector.
pub fn predict_poses(model: &Model, cal: &Calibration, commands: &[Vec<f64>]) -> Result<Vec<Pose>> {
    let geom = Geometry::new(model, &cal.values)?;
    commands
        .iter()
        .map(|c| predict_state(model, &geom, cal, c).map(|(s, _)| s.measurement))
        .collect()
}

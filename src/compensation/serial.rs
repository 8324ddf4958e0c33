//! Compensation of a calibrated serial arm on real targets: for each target
//! pose, the commands that make the calibrated model (non-geometric terms
//! included) reach it, by damped least squares ([`damped_descent`]) from a seed:
//! - the given seed commands of the pose (e.g. the controller's joints), or
//! - the closed-form UR solution ([`UrIk`]) of the target on the nominal arm
//!   with the calibrated base and target frames, the branch nearest the
//!   home configuration, or
//! - the home configuration when the arm has no closed form.
//!
//! A target the calibrated model cannot reach exactly — a pose the real
//! arm reached at a singular configuration, where the reachable set folds,
//! can lie a few hundredths of a mm beyond the model's — gets the commands
//! of the closest reachable pose instead: the minimum of the weighted pose
//! error `|dr|² + (w |dθ|)²` (mm, rad; `w` = [`SerialOptions::rot_weight`])
//! over the best of several starts (the seed, every closed-form branch,
//! small turns of the joints the singularity involves), returned as
//! [`Compensated`] with `approximate` saying why. It is a failure only when
//! that pose is farther than the acceptance ([`ACCEPT_MM`], [`ACCEPT_DEG`])
//! or when a joint stops at its limit.
//!
//! Every pose is tried; failures are returned one by one, so the caller
//! writes the rest and lists the failed ones.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::identification::general::base_of;
use crate::ik::damped::{damped_descent, restarts, Descent, DescentOptions, ROT_WEIGHT};
use crate::ik::ur_closed_form::UrIk;
use crate::kinematics::nongeometric::{predict_state, Calibration};
use crate::kinematics::{pose_error, Geometry, TargetPose};
use crate::robot::Model;
use crate::se3::{exp_se3, Pose, Twist};

/// Default acceptance of an approximate pose, position (mm): a target
/// whose closest reachable pose is farther than this is a failure. 1 mm is
/// about twice the calibrated UR10's held-out RMS error (0.4-0.75 mm) and
/// ten times its repeatability: a residual below it is of the order of
/// what the model misses anyway, one above it means the target is not a
/// pose this arm reaches (a wrong frame, a typing error).
pub const ACCEPT_MM: f64 = 1.0;
/// Default acceptance of an approximate pose, orientation (deg): 0.1° is
/// 1.7 mrad, the orientation counterpart of [`ACCEPT_MM`] at the weight
/// [`ROT_WEIGHT`] (1 mrad ~ 1 mm), and about twice the calibrated UR10's
/// held-out orientation RMS error (0.05-0.08°).
pub const ACCEPT_DEG: f64 = 0.1;

/// How serial targets are compensated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SerialOptions {
    /// Weight of the orientation error against the position error (mm per
    /// rad) in the minimised pose error; [`ROT_WEIGHT`] = 1000 by default.
    pub rot_weight: f64,
    /// The largest position residual (mm) an approximate pose may keep.
    pub accept_mm: f64,
    /// The largest orientation residual (deg) an approximate pose may keep.
    pub accept_deg: f64,
}

impl Default for SerialOptions {
    fn default() -> Self {
        SerialOptions {
            rot_weight: ROT_WEIGHT,
            accept_mm: ACCEPT_MM,
            accept_deg: ACCEPT_DEG,
        }
    }
}

impl SerialOptions {
    fn check(&self) -> Result<()> {
        for (option, v) in [
            ("rot_weight", self.rot_weight),
            ("accept_mm", self.accept_mm),
            ("accept_deg", self.accept_deg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Option {
                    option: option.into(),
                    reason: format!("{v} given; a positive finite number is needed"),
                });
            }
        }
        Ok(())
    }
}

/// The compensation of one target.
#[derive(Debug, Clone, PartialEq)]
pub struct Compensated {
    /// The commands (command order, mm and rad).
    pub commands: Vec<f64>,
    /// Position error the calibrated model keeps at `commands` (mm).
    pub residual_mm: f64,
    /// Orientation error the calibrated model keeps at `commands` (deg).
    pub residual_deg: f64,
    /// `None` when the target is reached (to 1e-4 mm and 1e-7 rad at
    /// worst, 1e-6 mm and 1e-9 rad as a rule); otherwise the commands are
    /// those of the closest reachable pose and this says why the target
    /// is not reached (the singular configuration: which joint, which
    /// condition).
    pub approximate: Option<String>,
}

/// The target frame `{R_m}` in the flange frame that `cal` describes.
fn tool_of(model: &Model, cal: &Calibration) -> Pose {
    let l = &model.limbs[model.main];
    let n = l.joints.len();
    let s = model.structural_index(model.main, n);
    let t = l.transforms[n];
    t.inverse()
        * exp_se3(&Twist::from_column_slice(&cal.values[s..s + 6]))
        * t
        * model.tool_in_measurement.inverse()
}

/// Fixed-point iteration on the nominal closed form: the flange target
/// `F` is corrected by what the calibrated robot misses,
/// `F ← F · G(q)⁻¹ · G*` (G the calibrated pose as a flange pose, G* the
/// target's), `q = UrIk(F)` on the branch nearest `start`. Near a wrist
/// singularity this moves joints 4 and 6 as far as needed, which a local
/// descent from a singular seed cannot.
#[allow(clippy::too_many_arguments)]
fn closed_form_seed(
    model: &Model,
    geom: &Geometry,
    cal: &Calibration,
    ur: &UrIk,
    x: &Pose,
    y: &Pose,
    target: &Pose,
    start: &[f64],
) -> Option<Vec<f64>> {
    let goal = x.inverse() * target * y.inverse();
    let mut f = goal;
    let mut q = ur.solve_near(&f, start)?.to_vec();
    for _ in 0..30 {
        let (s, _) = predict_state(model, geom, cal, &q).ok()?;
        let e = pose_error(target, &s.measurement);
        if e.fixed_rows::<3>(0).norm() < 1e-7 && e.fixed_rows::<3>(3).norm() < 1e-10 {
            break;
        }
        let g = x.inverse() * s.measurement * y.inverse();
        f = f * g.inverse() * goal;
        q = ur.solve_near(&f, &q)?.to_vec();
    }
    Some(q)
}

/// What every target of one call shares.
struct Context<'a> {
    model: &'a Model,
    geom: Geometry<'a>,
    cal: &'a Calibration,
    ur: Option<UrIk>,
    x: Pose,
    y: Pose,
    opts: SerialOptions,
}

/// The commands for every target; `seeds[k]` seeds target k when given.
/// One result per target, in order: [`Compensated`] (exact or
/// approximate), or [`Error::Unreachable`] naming the pose.
///
/// # Errors
/// The outer error when the calibration does not fit the model, or an
/// option of `opts` is not a positive finite number.
pub fn compensate_serial(
    model: &Model,
    cal: &Calibration,
    targets: &[TargetPose],
    seeds: Option<&[Vec<f64>]>,
    opts: &SerialOptions,
) -> Result<Vec<Result<Compensated>>> {
    opts.check()?;
    if let Some(s) = seeds {
        if s.len() != targets.len() {
            return Err(Error::Option {
                option: "seeds".into(),
                reason: format!("{} seeds for {} targets", s.len(), targets.len()),
            });
        }
    }
    let ctx = Context {
        model,
        geom: Geometry::new(model, &cal.values)?,
        cal,
        ur: UrIk::from_model(model),
        x: base_of(model, &cal.values),
        y: tool_of(model, cal),
        opts: *opts,
    };
    let home = model.home_commands();
    Ok(targets
        .par_iter()
        .enumerate()
        .map(|(k, t)| {
            let start = seeds.map_or(&home, |s| &s[k]);
            compensate_one(&ctx, t, start)
        })
        .collect())
}

fn degrees(d: &Descent) -> f64 {
    d.rot_rad.to_degrees()
}

fn exact(d: Descent) -> Compensated {
    Compensated {
        residual_mm: d.pos_mm,
        residual_deg: degrees(&d),
        commands: d.commands,
        approximate: None,
    }
}

/// Keeps the lower weighted error of `best` and `d`.
fn keep(best: &mut Option<Descent>, d: Descent, w: f64) {
    if best.as_ref().is_none_or(|b| d.cost(w) < b.cost(w)) {
        *best = Some(d);
    }
}

fn compensate_one(ctx: &Context, t: &TargetPose, start: &[f64]) -> Result<Compensated> {
    let (model, geom, cal) = (ctx.model, &ctx.geom, ctx.cal);
    let w = ctx.opts.rot_weight;
    let fast = DescentOptions {
        rot_weight: w,
        ..DescentOptions::default()
    };
    let fine = DescentOptions {
        exact_jacobian: true,
        ..fast
    };
    let descend =
        |s: &[f64], o: &DescentOptions| damped_descent(model, geom, cal, &t.pose, s, &t.id, o);
    let first = match &ctx.ur {
        Some(ur) => closed_form_seed(model, geom, cal, ur, &ctx.x, &ctx.y, &t.pose, start)
            .unwrap_or_else(|| start.to_vec()),
        None => start.to_vec(),
    };
    // 1. the seed and its fixed restarts: the first that reaches the target wins
    let mut found: Vec<Descent> = Vec::new();
    let mut first_err: Option<Error> = None;
    let mut starts = vec![first.clone()];
    starts.extend(restarts(&first));
    // 2. the given seed and every closed-form branch
    starts.push(start.to_vec());
    if let Some(ur) = &ctx.ur {
        let goal = ctx.x.inverse() * t.pose * ctx.y.inverse();
        let tau = std::f64::consts::TAU;
        for mut b in ur.solve_all(&goal, start[5]) {
            for i in 0..6 {
                b[i] += ((start[i] - b[i]) / tau).round() * tau;
            }
            starts.push(b.to_vec());
        }
    }
    for s in &starts {
        match descend(s, &fast) {
            Ok(d) if d.reached() => return Ok(exact(d)),
            Ok(d) => found.push(d),
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    if found.is_empty() {
        return Err(first_err.unwrap_or_else(|| Error::Unreachable {
            pose: t.id.clone(),
            reason: "no start could be evaluated".into(),
        }));
    }
    // 3. the closest reachable pose: the minima polished on the exact residual
    // (the analytic Jacobian leaves the non-geometric terms out, which moves
    // a non-zero minimum), the best of them turned a little on the joints
    // of its singularity and polished again
    found.sort_by(|a, b| a.cost(w).total_cmp(&b.cost(w)));
    let mut best: Option<Descent> = None;
    let bound = 4.0 * found[0].cost(w) + 1e-12;
    for d in found.iter().filter(|d| d.cost(w) <= bound).take(6) {
        if let Ok(p) = descend(&d.commands, &fine) {
            keep(&mut best, p, w);
        }
        keep(&mut best, d.clone(), w);
    }
    let mut best = best.expect("found is not empty");
    if best.reached() {
        return Ok(exact(best));
    }
    // a target ten times the acceptance away fails whatever a small turn
    // gains: spare the polishing of every start
    let hopeless =
        best.pos_mm > 10.0 * ctx.opts.accept_mm || degrees(&best) > 10.0 * ctx.opts.accept_deg;
    let sing = singularity(ctx, &best.commands);
    for j in sing.joints.clone().into_iter().filter(|_| !hopeless) {
        for d in [1e-3, -1e-3, 1e-2, -1e-2, 5e-2, -5e-2] {
            let mut s = best.commands.clone();
            s[j] += d;
            if let Ok(p) = descend(&s, &fine) {
                if p.cost(w) < best.cost(w) {
                    best = p;
                }
            }
        }
    }
    if best.reached() {
        return Ok(exact(best));
    }
    let sing = singularity(ctx, &best.commands);
    let (pos, deg) = (best.pos_mm, degrees(&best));
    if let Some(stop) = at_limit(model, &best.commands) {
        return Err(Error::Unreachable {
            pose: t.id.clone(),
            reason: format!(
                "{stop}; the closest pose within the limits is {pos:.4} mm / {deg:.5}° off"
            ),
        });
    }
    if pos > ctx.opts.accept_mm || deg > ctx.opts.accept_deg {
        return Err(Error::Unreachable {
            pose: t.id.clone(),
            reason: format!(
                "the closest reachable pose is {pos:.4} mm / {deg:.5}° off, beyond the acceptance {} mm / {}° ({})",
                ctx.opts.accept_mm, ctx.opts.accept_deg, sing.text
            ),
        });
    }
    Ok(Compensated {
        residual_mm: pos,
        residual_deg: deg,
        commands: best.commands,
        approximate: Some(sing.text),
    })
}

/// A joint that stops at its limits at `q` (within 1e-5 rad or mm: the
/// descent rejects every step across a limit, so it creeps up to it).
fn at_limit(model: &Model, q: &[f64]) -> Option<String> {
    for (c, &(l, j)) in q.iter().zip(&model.actuated) {
        let joint = &model.limbs[l].joints[j];
        if let Some((lo, hi)) = joint.limits {
            if c - lo < 1e-5 || hi - c < 1e-5 {
                return Some(format!(
                    "joint {} stops at its limit ({c:.6} in [{lo}, {hi}] {})",
                    joint.name,
                    match joint.unit() {
                        crate::robot::Unit::Mm => "mm",
                        crate::robot::Unit::Rad => "rad",
                    }
                ));
            }
        }
    }
    None
}

/// What makes a configuration singular, in words, and the joints to turn
/// to leave it.
struct Singularity {
    text: String,
    joints: Vec<usize>,
}

/// The conditions of a UR arm (det J ∝ s3 · s5 · (a2 c2 + a3 c23 + d5 s234))
/// met at `q` and, for any arm, the weakest joint motion of the weighted
/// Jacobian (central differences of the pose).
fn singularity(ctx: &Context, q: &[f64]) -> Singularity {
    let model = ctx.model;
    let name = |k: usize| {
        let (l, j) = model.actuated[k];
        model.limbs[l].joints[j].name.clone()
    };
    let mut parts = Vec::new();
    let mut joints = Vec::new();
    if let Some(ur) = &ctx.ur {
        let (s3, c3) = q[2].sin_cos();
        if s3.abs() < 1e-2 {
            parts.push(format!(
                "arm {} ({} = {:.4}°)",
                if c3 > 0.0 { "stretched" } else { "folded" },
                name(2),
                q[2].to_degrees()
            ));
            joints.push(2);
        }
        if q[4].sin().abs() < 1e-2 {
            parts.push(format!(
                "{} and {} axes aligned ({} = {:.4}°)",
                name(3),
                name(5),
                name(4),
                q[4].to_degrees()
            ));
            joints.extend([3, 4, 5]);
        }
        let r =
            ur.a2 * q[1].cos() + ur.a3 * (q[1] + q[2]).cos() + ur.d5 * (q[1] + q[2] + q[3]).sin();
        if r.abs() < 5.0 {
            parts.push(format!(
                "wrist over the {} axis ({r:.3} mm off it)",
                name(0)
            ));
            joints.extend([0, 1]);
        }
    }
    let w = ctx.opts.rot_weight;
    let pose = |q: &[f64]| {
        predict_state(model, &ctx.geom, ctx.cal, q)
            .ok()
            .map(|(s, _)| s.measurement)
    };
    let weak = pose(q).and_then(|p0| {
        let h = 1e-7;
        let mut j = nalgebra::DMatrix::zeros(6, q.len());
        for c in 0..q.len() {
            let mut a = q.to_vec();
            let mut b = q.to_vec();
            a[c] += h;
            b[c] -= h;
            let e = pose_error(&pose(&a)?, &p0) - pose_error(&pose(&b)?, &p0);
            for i in 0..6 {
                j[(i, c)] = e[i] / (2.0 * h) * if i < 3 { 1.0 } else { w };
            }
        }
        let svd = j.svd(false, true);
        let v_t = svd.v_t?;
        let (k, smin) = svd
            .singular_values
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .map(|(k, s)| (k, *s))?;
        let smax = svd.singular_values.max();
        Some((smin / smax, v_t.row(k).clone_owned()))
    });
    if let Some((ratio, v)) = weak {
        let big: Vec<usize> = (0..q.len()).filter(|&c| v[c].abs() >= 0.3).collect();
        let motion: Vec<String> = big
            .iter()
            .map(|&c| format!("{} {:+.2}", name(c), v[c]))
            .collect();
        if ratio < 1e-3 {
            parts.push(format!("weakest joint motion {}", motion.join(", ")));
        }
        for c in big {
            if !joints.contains(&c) {
                joints.push(c);
            }
        }
        let text = if parts.is_empty() {
            format!(
                "no singular condition found: a local minimum of the pose error (σmin/σmax = {ratio:.1e})"
            )
        } else {
            format!(
                "singular configuration: {} (σmin/σmax = {ratio:.1e})",
                parts.join("; ")
            )
        };
        return Singularity { text, joints };
    }
    let text = if parts.is_empty() {
        "no singular condition found: a local minimum of the pose error".to_string()
    } else {
        format!("singular configuration: {}", parts.join("; "))
    };
    Singularity { text, joints }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::builtin::load_robot;
    use crate::se3::pose_from_parts;
    use nalgebra::Vector3;
    use std::f64::consts::FRAC_PI_2;

    /// The nominal UR10 measured at its wrist centre (the point of joint 5's
    /// axis at `d5` above joint 4's, on joint 6's axis, `d6` behind the
    /// flange), the arm straight up: that point is then as high as the arm
    /// can bring it (`d1 + |a2| + |a3| + d5`), whatever joints 5 and 6 do.
    fn candle() -> (Model, Calibration, Vec<f64>, Pose) {
        let mut m = load_robot("ur10").unwrap();
        m.tool_in_measurement = Pose::translation(0.0, 0.0, 92.2);
        let cal = Calibration::nominal(&m);
        let q = vec![0.0, -FRAC_PI_2, 0.0, -FRAC_PI_2, FRAC_PI_2, 0.0];
        let geom = Geometry::new(&m, &cal.values).unwrap();
        let top = predict_state(&m, &geom, &cal, &q).unwrap().0.measurement;
        let p = top.translation.vector;
        assert!((p.z - (127.3 + 612.0 + 572.3 + 115.7)).abs() < 1e-9, "{p}");
        (m, cal, q, top)
    }

    fn above(top: &Pose, id: &str, dz: f64) -> TargetPose {
        TargetPose {
            id: id.into(),
            pose: pose_from_parts(
                &crate::se3::rotation_matrix(top),
                &(top.translation.vector + Vector3::new(0.0, 0.0, dz)),
            ),
        }
    }

    #[test]
    fn a_target_just_above_the_stretched_arm_is_approximate_and_one_far_above_fails() {
        let (m, cal, q, top) = candle();
        // no reachable point is higher than `top`, and the orientation is
        // the target's there: the closest reachable pose is `dz` off, 0°
        let targets = [
            above(&top, "top", 0.0),
            above(&top, "near", 0.05),
            above(&top, "far", 5.0),
        ];
        let opts = SerialOptions::default();
        for seeds in [None, Some(vec![q.clone(); 3])] {
            let res = compensate_serial(&m, &cal, &targets, seeds.as_deref(), &opts).unwrap();
            let exact = res[0].as_ref().unwrap();
            assert!(
                exact.approximate.is_none() && exact.residual_mm < 1e-4,
                "{exact:?}"
            );
            let near = res[1].as_ref().unwrap();
            let why = near.approximate.as_deref().expect("approximate");
            assert!(
                (near.residual_mm - 0.05).abs() < 1e-6 && near.residual_deg < 1e-6,
                "{near:?}"
            );
            assert!(
                why.contains("singular configuration") && why.contains("arm stretched (elbow"),
                "{why}"
            );
            let e = res[2].as_ref().unwrap_err().to_string();
            assert!(
                e.contains("'far'") && e.contains("beyond the acceptance 1 mm / 0.1°"),
                "{e}"
            );
            assert!(e.contains("5.0000 mm"), "{e}");
            eprintln!("near: {why}\nfar: {e}");
        }
        // a wider acceptance takes the far target too
        let wide = SerialOptions {
            accept_mm: 10.0,
            ..opts
        };
        let res = compensate_serial(&m, &cal, &targets[2..], None, &wide).unwrap();
        let far = res[0].as_ref().unwrap();
        assert!(
            (far.residual_mm - 5.0).abs() < 1e-6 && far.approximate.is_some(),
            "{far:?}"
        );
        let bad = SerialOptions {
            accept_deg: f64::NAN,
            ..opts
        };
        assert!(compensate_serial(&m, &cal, &targets, None, &bad).is_err());
    }

    #[test]
    fn a_target_behind_a_joint_limit_fails_naming_the_joint() {
        let (mut m, cal, mut q, top) = candle();
        // the elbow may not stretch: the candle is out of its range
        m.limbs[0].joints[2].limits = Some((0.02, 3.0));
        q[2] = 0.1;
        let res = compensate_serial(
            &m,
            &cal,
            &[above(&top, "top", 0.0)],
            Some(&[q]),
            &SerialOptions::default(),
        )
        .unwrap();
        let e = res[0].as_ref().unwrap_err().to_string();
        eprintln!("{e}");
        assert!(
            e.contains("'top'") && e.contains("elbow stops at its limit"),
            "{e}"
        );
    }
}

//! Calibration of a serial arm from measured data of any kind (6-D poses or
//! reflector points), with registration of the tracker-to-base and
//! flange-to-target transforms and optional non-geometric joint terms.
//!
//! # Model and parameters
//! The predicted measurement is the model's forward kinematics at the
//! effective commands `q' = q + Σ p_e f_e(q)` ([`crate::kinematics::nongeometric`]). The
//! parameters are the robot's source errors (canonical order; the base
//! `{R_0}` in `{R_w}` is `base_in_world · exp(δζ_01)` applied before `T_01`,
//! the target in the flange frame is carried by `δζ` of the last
//! transform) plus the non-geometric values. Large registration results are
//! stored as (large) source errors of the first and last transforms, so a
//! parameter file alone says where the base and the target are.
//!
//! # Residual
//! Per pose: position (mm) and `w · log(R_meas R_predᵀ)` (rad × w, default
//! w = 1000 mm/rad, i.e. 1 mrad counts as 1 mm); per point: its position (mm).
//! With `use_std`, each row is divided by its standard deviation (floored
//! at `std_floor`, mm, or mrad for orientation rows).
//!
//! # Estimation
//! The estimated geometric set is the irreducible set of `H` about the
//! nominal robot at these commands ([`crate::identification::identifiability::analyse`]; 30 for a
//! 6R arm measured in full pose, 27 with one point). Levenberg-Marquardt in
//! unit-scaled columns, analytic Jacobian: `B` of the error model, point rows
//! `dr − [R p]× dθ`, a non-geometric column is the joint's offset column
//! times its feature.
//!
//! # Registration
//! Frames flagged `estimate` in the description are first estimated in
//! closed form ([`crate::measurement::handeye`]) from the nominal flange poses, then refined
//! with everything else by the same LM.

use nalgebra::{DMatrix, DVector, Matrix3, Point3, Vector3};

use crate::error::{Error, Result};
use crate::error_model::pose_error_jacobian;
use crate::identification::identifiability::{analyse, Identifiability};
use crate::kinematics::nongeometric::Term;
pub use crate::kinematics::nongeometric::{predict_poses, predict_state, Calibration};
use crate::kinematics::{forward_kinematics, pose_error, Geometry};
use crate::linalg::unit_columns;
use crate::measurement::handeye::{base_and_point_from_points, base_and_tool_from_poses};
use crate::measurement::kinds::{Measured, Observation};
use crate::robot::Model;
use crate::se3::{exp_se3, hat3, log_se3, rotation_matrix, Pose, Twist};

/// Options of [`calibrate`].
#[derive(Debug, Clone)]
pub struct CalibrateOptions {
    /// mm per rad of orientation residual (default 1000).
    pub rot_weight: f64,
    /// Weight rows by the files' standard deviations (default false).
    pub use_std: bool,
    /// Floor of the standard deviations (mm; mrad for orientation), default 0.01.
    pub std_floor: f64,
    /// Non-geometric terms to estimate.
    pub terms: Vec<Term>,
    /// LM iterations at most (default 100).
    pub max_iterations: usize,
    /// Estimate base/tool even if the description says known.
    pub force_register: bool,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        CalibrateOptions {
            rot_weight: 1000.0,
            use_std: false,
            std_floor: 0.01,
            terms: Vec::new(),
            max_iterations: 100,
            force_register: false,
        }
    }
}

/// The result of [`calibrate`].
#[derive(Debug, Clone)]
pub struct Calibrated {
    /// The identified calibration: source errors (canonical order, mm, rad) with the registered
    /// base and target, and the non-geometric term values.
    pub calibration: Calibration,
    /// The identifiability analysis of the geometric source errors about the nominal robot at these
    /// commands.
    pub identifiability: Identifiability,
    /// Canonical indices of the geometric parameters estimated.
    pub estimated: Vec<usize>,
    /// RMS position (mm) and orientation (rad) residuals on the data.
    pub residual_rms: (f64, f64),
    /// The same before the LM (after the closed-form registration).
    pub initial_rms: (f64, f64),
    /// Levenberg-Marquardt iterations of the final run (all estimated parameters).
    pub iterations: usize,
}

fn row_weights(o: &Observation, opts: &CalibrateOptions) -> Vec<f64> {
    let n = o.rows();
    match (&o.std, opts.use_std) {
        (Some(s), true) => (0..n)
            .map(|i| {
                let is_rot = matches!(o.measured, Measured::Pose(_)) && i >= 3;
                let sd = if is_rot {
                    (s[i] * opts.rot_weight).max(opts.std_floor)
                } else {
                    s[i].max(opts.std_floor)
                };
                1.0 / sd
            })
            .collect(),
        _ => vec![1.0; n],
    }
}

/// Residual rows (measured − predicted) and, for `cols` (geometric canonical
/// indices, then `extra_cols` term indices), their Jacobian.
pub(crate) fn linearise(
    model: &Model,
    cal: &Calibration,
    obs: &[Observation],
    cols: &[usize],
    extra_cols: &[usize],
    opts: &CalibrateOptions,
    jac: bool,
) -> Result<(DVector<f64>, DMatrix<f64>)> {
    use rayon::prelude::*;
    let geom = Geometry::new(model, &cal.values)?;
    let nrows: usize = obs.iter().map(Observation::rows).sum();
    let ncols = cols.len() + extra_cols.len();
    let blocks: Vec<Result<(DVector<f64>, DMatrix<f64>)>> = obs
        .par_iter()
        .map(|o| {
            let (s, f) =
                predict_state(model, &geom, cal, &o.commands).map_err(|e| Error::Unreachable {
                    pose: o.id.clone(),
                    reason: e.to_string(),
                })?;
            let w = row_weights(o, opts);
            let m = s.measurement;
            let b = if jac {
                Some(pose_error_jacobian(&geom, &s, &m)?)
            } else {
                None
            };
            let col = |c: usize| -> nalgebra::Vector6<f64> {
                let b = b.as_ref().expect("jacobian");
                if c < cols.len() {
                    b.column(cols[c]).into_owned()
                } else {
                    let t = cal.terms[extra_cols[c - cols.len()]];
                    let (l, j) = model.actuated[t.joint()];
                    let oi = model.offset_index(l, j).expect("actuated");
                    b.column(oi).into_owned() * f[extra_cols[c - cols.len()]]
                }
            };
            match &o.measured {
                Measured::Pose(p) => {
                    let e = pose_error(p, &m);
                    let mut r = DVector::zeros(6);
                    for i in 0..6 {
                        let k = if i < 3 { 1.0 } else { opts.rot_weight };
                        r[i] = e[i] * k * w[i];
                    }
                    let mut jm = DMatrix::zeros(if jac { 6 } else { 0 }, ncols);
                    if jac {
                        for c in 0..ncols {
                            let v = col(c);
                            for i in 0..6 {
                                let k = if i < 3 { 1.0 } else { opts.rot_weight };
                                jm[(i, c)] = v[i] * k * w[i];
                            }
                        }
                    }
                    Ok((r, jm))
                }
                Measured::Points(pts) => {
                    let rm = rotation_matrix(&m);
                    let n = pts.len();
                    let mut r = DVector::zeros(3 * n);
                    let mut jm = DMatrix::zeros(if jac { 3 * n } else { 0 }, ncols);
                    let cols_v: Vec<nalgebra::Vector6<f64>> = if jac {
                        (0..ncols).map(col).collect()
                    } else {
                        Vec::new()
                    };
                    for (k, p) in pts.iter().enumerate() {
                        let local = model.points[k];
                        let pred = (m * Point3::from(local)).coords;
                        let d = p - pred;
                        let hx = hat3(&(rm * local));
                        for a in 0..3 {
                            r[3 * k + a] = d[a] * w[3 * k + a];
                        }
                        for (c, v) in cols_v.iter().enumerate() {
                            let dr = v.fixed_rows::<3>(0) - hx * v.fixed_rows::<3>(3);
                            for a in 0..3 {
                                jm[(3 * k + a, c)] = dr[a] * w[3 * k + a];
                            }
                        }
                    }
                    Ok((r, jm))
                }
            }
        })
        .collect();
    let mut r = DVector::zeros(nrows);
    let mut j = DMatrix::zeros(if jac { nrows } else { 0 }, ncols);
    let mut at = 0;
    for b in blocks {
        let (rb, jb) = b?;
        r.rows_mut(at, rb.len()).copy_from(&rb);
        if jac {
            j.view_mut((at, 0), (jb.nrows(), ncols)).copy_from(&jb);
        }
        at += rb.len();
    }
    Ok((r, j))
}

/// Levenberg-Marquardt over `cols` and `extra_cols`; returns the iteration count.
fn lm(
    model: &Model,
    cal: &mut Calibration,
    obs: &[Observation],
    cols: &[usize],
    extra_cols: &[usize],
    opts: &CalibrateOptions,
) -> Result<usize> {
    let (mut r, mut j) = linearise(model, cal, obs, cols, extra_cols, opts, true)?;
    let mut cost = r.norm_squared();
    let mut mu = 1e-5;
    let mut it = 0;
    while it < opts.max_iterations {
        it += 1;
        let (js, scales) = unit_columns(&j);
        let jtj = js.transpose() * &js;
        let jtr = js.transpose() * &r;
        let mut accepted = false;
        while mu < 1e8 {
            let mut a = jtj.clone();
            for i in 0..a.nrows() {
                a[(i, i)] += mu * (1.0 + a[(i, i)]);
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&jtr)) else {
                mu *= 10.0;
                continue;
            };
            let mut trial = cal.clone();
            for (c, &i) in cols.iter().enumerate() {
                trial.values[i] += step[c] / scales[c];
            }
            for (c, &e) in extra_cols.iter().enumerate() {
                trial.extra[e] += step[cols.len() + c] / scales[cols.len() + c];
            }
            match linearise(model, &trial, obs, cols, extra_cols, opts, false) {
                Ok((rt, _)) if rt.norm_squared() < cost => {
                    let tc = rt.norm_squared();
                    let gain = (cost - tc) / cost.max(1e-300);
                    *cal = trial;
                    cost = tc;
                    mu = (mu / 4.0).max(1e-12);
                    accepted = true;
                    if gain < 1e-12 {
                        return Ok(it);
                    }
                    break;
                }
                _ => mu *= 10.0,
            }
        }
        if !accepted {
            break;
        }
        (r, j) = linearise(model, cal, obs, cols, extra_cols, opts, true)?;
    }
    Ok(it)
}

/// RMS of position (mm) and orientation (rad) residuals of `cal` on `obs`.
pub fn residual_rms(model: &Model, cal: &Calibration, obs: &[Observation]) -> Result<(f64, f64)> {
    let commands: Vec<Vec<f64>> = obs.iter().map(|o| o.commands.clone()).collect();
    let pred = predict_poses(model, cal, &commands)?;
    let (mut sp, mut sr, mut np, mut nr) = (0.0, 0.0, 0usize, 0usize);
    for (o, m) in obs.iter().zip(&pred) {
        match &o.measured {
            Measured::Pose(p) => {
                let e = pose_error(p, m);
                sp += e.fixed_rows::<3>(0).norm_squared();
                sr += e.fixed_rows::<3>(3).norm_squared();
                np += 1;
                nr += 1;
            }
            Measured::Points(pts) => {
                for (k, p) in pts.iter().enumerate() {
                    sp += (p - (m * Point3::from(model.points[k])).coords).norm_squared();
                    np += 1;
                }
            }
        }
    }
    Ok((
        (sp / np.max(1) as f64).sqrt(),
        if nr == 0 {
            0.0
        } else {
            (sr / nr as f64).sqrt()
        },
    ))
}

/// The identifiability of the geometric source errors from these
/// observations (rows of their kind, nominal robot): 30 for a 6R arm in full
/// pose (4R + 2P + 6), 27 with one point (4R + 2P + 3).
pub fn data_identifiability(
    model: &Model,
    obs: &[Observation],
    opts: &CalibrateOptions,
) -> Result<Identifiability> {
    Ok(analyse(model, &nominal_h(model, obs, opts)?))
}

/// `H` (nominal robot) rows of the data's kind: for the identifiability analysis.
fn nominal_h(model: &Model, obs: &[Observation], opts: &CalibrateOptions) -> Result<DMatrix<f64>> {
    let all: Vec<usize> = (0..model.n_parameters()).collect();
    let cal = Calibration::nominal(model);
    let (_, j) = linearise(model, &cal, obs, &all, &[], opts, true)?;
    Ok(j)
}

/// The flange pose (nominal, `{R_0}`) and the nominal target-in-flange.
fn nominal_flange(model: &Model, commands: &[f64]) -> Result<Pose> {
    let s = forward_kinematics(&Geometry::nominal(model), commands, None)?;
    Ok(s.tool(model))
}

/// Sets the base source errors (`δζ_01`) so that `{R_0}` sits at `x` in `{R_w}`.
pub fn set_base(model: &Model, values: &mut [f64], x: &Pose) {
    // base_in_world · exp(δ) · T01 = x · T01  =>  exp(δ) = base⁻¹ x
    let d = log_se3(&(model.base_in_world.inverse() * x));
    let s = model.structural_index(model.main, 0);
    values[s..s + 6].copy_from_slice(d.as_slice());
}

/// The base `{R_0}` in `{R_w}` that `values` describe.
pub fn base_of(model: &Model, values: &[f64]) -> Pose {
    let s = model.structural_index(model.main, 0);
    model.base_in_world * exp_se3(&Twist::from_column_slice(&values[s..s + 6]))
}

/// Sets the last transform's source errors so that `{R_m}` sits at `y` in the flange frame.
pub fn set_tool(model: &Model, values: &mut [f64], y: &Pose) {
    let l = &model.limbs[model.main];
    let n = l.joints.len();
    let t = l.transforms[n];
    // exp(δ) T y_nom = T y  =>  exp(δ) = T y y_nom⁻¹ T⁻¹, y_nom = tool_in_measurement⁻¹
    let y_nom = model.tool_in_measurement.inverse();
    let d = log_se3(&(t * y * y_nom.inverse() * t.inverse()));
    let s = model.structural_index(model.main, n);
    values[s..s + 6].copy_from_slice(d.as_slice());
}

/// The closed-form registration of the frames to estimate, as source errors.
pub fn register_frames(
    model: &Model,
    obs: &[Observation],
    base: bool,
    tool: bool,
) -> Result<Vec<f64>> {
    let mut values = vec![0.0; model.n_parameters()];
    if !base && !tool {
        return Ok(values);
    }
    let flange: Vec<Pose> = obs
        .iter()
        .map(|o| nominal_flange(model, &o.commands))
        .collect::<Result<_>>()?;
    let y_nom = model.tool_in_measurement.inverse();
    let x_nom = model.base_in_world;
    let poses: Vec<Pose> = obs
        .iter()
        .filter_map(|o| match &o.measured {
            Measured::Pose(p) => Some(*p),
            _ => None,
        })
        .collect();
    let (x, y) = if poses.len() == obs.len() {
        base_and_tool_from_poses(
            &flange,
            &poses,
            (!base).then_some(x_nom),
            (!tool).then_some(y_nom),
        )
        .map_err(|why| Error::Identification {
            reason: format!("registration: {why}; the frames cannot be estimated from these poses in closed form (measure poses that turn the wrist about two axes, or give the frames in the robot description as known)"),
        })?
    } else {
        // the first point of each observation
        let pts: Vec<Vector3<f64>> = obs
            .iter()
            .map(|o| match &o.measured {
                Measured::Points(p) => p[0],
                Measured::Pose(p) => p.translation.vector,
            })
            .collect();
        let y0 = (y_nom * Point3::from(model.points.first().copied().unwrap_or_default())).coords;
        let (x, yp) =
            base_and_point_from_points(&flange, &pts, y0, (!base).then_some(x_nom), !tool);
        // keep the described orientation of {R_m}; move it so the first point lands on yp
        let r = rotation_matrix(&y_nom);
        let p0 = model.points.first().copied().unwrap_or_default();
        let y = crate::se3::pose_from_parts(&r, &(yp - r * p0));
        (x, y)
    };
    if base {
        set_base(model, &mut values, &x);
    }
    if tool {
        set_tool(model, &mut values, &y);
    }
    Ok(values)
}

/// Checks that the observations have the kind the robot declares.
pub fn check_kind(model: &Model, obs: &[Observation], file: &str) -> Result<()> {
    use crate::robot::MeasurementKind as K;
    for o in obs {
        let ok = match (&o.measured, model.setup.kind) {
            (Measured::Pose(_), K::Pose | K::Points) => true,
            (Measured::Points(p), K::Position) => p.len() == model.points.len(),
            _ => false,
        };
        if !ok {
            return Err(Error::File {
                file: file.into(),
                reason: format!(
                    "pose '{}' is a {} measurement; robot '{}' declares measurement kind '{}' with {} point(s)",
                    o.id,
                    match &o.measured {
                        Measured::Pose(_) => "6-D pose".to_string(),
                        Measured::Points(p) => format!("{}-point", p.len()),
                    },
                    model.name,
                    model.setup.kind.name(),
                    model.points.len()
                ),
            });
        }
    }
    Ok(())
}

/// Identifies the robot from `obs`: closed-form registration of the frames
/// the description marks `estimate`, then LM on the irreducible set, the
/// registration and the non-geometric terms.
pub fn calibrate(
    model: &Model,
    obs: &[Observation],
    opts: &CalibrateOptions,
) -> Result<Calibrated> {
    if obs.is_empty() {
        return Err(Error::Identification {
            reason: "no measured pose".into(),
        });
    }
    let (eb, et) = (
        model.setup.estimate_base || opts.force_register,
        model.setup.estimate_tool || opts.force_register,
    );
    let values = register_frames(model, obs, eb, et)?;
    let h = nominal_h(model, obs, opts)?;
    let id = analyse(model, &h);
    // data poorer than the robot's excitation plan is refused, naming what it
    // cannot identify, as for the paper robot (a robot whose excitation
    // cannot be planned is not held to it)
    if let Ok((reference, n_excitation)) = excitation_with_count(model) {
        if id.rank < reference.rank {
            return Err(super::refusal(
                model,
                &h,
                (&reference, n_excitation),
                &id,
                obs.len(),
            ));
        }
    }
    let mut cols = id.irreducible.clone();
    cols.sort_unstable();
    let n_rows: usize = obs.iter().map(Observation::rows).sum();
    if n_rows < cols.len() + opts.terms.len() {
        return Err(Error::Identification {
            reason: format!(
                "{} residual rows for {} parameters: add poses",
                n_rows,
                cols.len() + opts.terms.len()
            ),
        });
    }
    let mut cal = Calibration {
        values,
        terms: opts.terms.clone(),
        extra: vec![0.0; opts.terms.len()],
    };
    let initial_rms = residual_rms(model, &cal, obs)?;
    // the frames alone first (robust from a far guess), then everything
    let n = model.limbs[model.main].joints.len();
    let mut frame_cols = Vec::new();
    if eb {
        let s = model.structural_index(model.main, 0);
        frame_cols.extend(s..s + 6);
    }
    if et {
        let s = model.structural_index(model.main, n);
        let pos_only = obs
            .iter()
            .all(|o| matches!(o.measured, Measured::Points(_)));
        frame_cols.extend(if pos_only { s..s + 3 } else { s..s + 6 });
    }
    if !frame_cols.is_empty() {
        lm(model, &mut cal, obs, &frame_cols, &[], opts)?;
    }
    let extra_cols: Vec<usize> = (0..opts.terms.len()).collect();
    let iterations = lm(model, &mut cal, obs, &cols, &extra_cols, opts)?;
    let residual = residual_rms(model, &cal, obs)?;
    Ok(Calibrated {
        calibration: cal,
        estimated: cols,
        identifiability: id,
        residual_rms: residual,
        initial_rms,
        iterations,
    })
}

/// Default orientation weight (mm per rad) of a base re-registration: 0,
/// the new station from the measured positions alone.
///
/// A re-registration serves position accuracy at the new station, and the
/// base that minimises the position residual is the one that gives it. The
/// orientation residual left by a calibrated model is configuration-dependent
/// model error (0.04° on the UR10, about 20× the probe's stated σ), and
/// weighting it pulls the base translation towards poses where that error is
/// large. Measured on the UR10's series D (632 poses, `tests/ur10.rs`):
/// position RMS 0.492 mm with positions only, 0.511 mm at the
/// variance-component weight of the training residuals (about 470 mm/rad),
/// 0.532 mm at 1000 mm/rad; orientation RMS 0.075°, 0.067°, 0.066°. A user
/// who needs the orientation at the new station gives a weight
/// (`--register-rot-weight`).
pub const REGISTER_ROT_WEIGHT: f64 = 0.0;

/// The options of a base re-registration at orientation weight `w` (mm per
/// rad, 0 = positions only).
pub fn registration_options(w: f64) -> CalibrateOptions {
    CalibrateOptions {
        // a zero weight would leave the rotation rows empty; 1e-6 keeps them defined
        rot_weight: w.max(1e-6),
        ..CalibrateOptions::default()
    }
}

/// Whether points span more than a line: three or more, the second
/// principal spread above [`crate::measurement::COLLINEAR_TOL`] of the
/// first and above 1 mm (repeated visits of one configuration are a point
/// cloud of tracker noise, not a plane).
fn spans_a_plane(points: &[nalgebra::Vector3<f64>]) -> bool {
    if points.len() < 3 {
        return false;
    }
    let e = crate::linalg::principal_spreads(points);
    e[1] > 1.0 && e[1] > crate::measurement::COLLINEAR_TOL * e[0]
}

/// Refits only the six base parameters (`δζ_01`) for a new tracker station,
/// from a closed-form start, keeping everything else (weights of `opts`:
/// [`registration_options`]).
pub fn register_base(
    model: &Model,
    cal: &Calibration,
    obs: &[Observation],
    opts: &CalibrateOptions,
) -> Result<Calibration> {
    if model.platform.is_some() {
        // one base transform is the main limb's: the other limbs' would stay
        return Err(Error::Identification {
            reason: format!(
                "a base refit moves a serial arm's base; robot '{}' stands on several limbs, each with its own base transform: identify it again at the new station",
                model.name
            ),
        });
    }
    // the base (6 dof) needs a full pose, or three points not on one line
    let points: Vec<nalgebra::Vector3<f64>> = obs
        .iter()
        .flat_map(|o| match &o.measured {
            Measured::Points(p) => p.clone(),
            Measured::Pose(_) => Vec::new(),
        })
        .collect();
    let any_pose = obs.iter().any(|o| matches!(o.measured, Measured::Pose(_)));
    if !any_pose && !spans_a_plane(&points) {
        return Err(Error::Identification {
            reason: format!(
                "{} measured point(s) on {} pose(s) do not fix the base's six degrees of freedom: three points not on one line are needed, at distinct configurations",
                points.len(),
                obs.len()
            ),
        });
    }
    let mut out = cal.clone();
    // closed form: X from the calibrated flange poses; M = X F' Y'
    let s = model.structural_index(model.main, 0);
    let mut no_base = cal.clone();
    no_base.values[s..s + 6].fill(0.0);
    let commands: Vec<Vec<f64>> = obs.iter().map(|o| o.commands.clone()).collect();
    let pred = predict_poses(model, &no_base, &commands)?; // = base_nom · G_k
    let g: Vec<Pose> = pred
        .iter()
        .map(|p| model.base_in_world.inverse() * p)
        .collect();
    let x = match obs.iter().all(|o| matches!(o.measured, Measured::Pose(_))) {
        true => {
            let ms: Vec<Pose> = obs
                .iter()
                .map(|o| match &o.measured {
                    Measured::Pose(p) => *p,
                    _ => unreachable!(),
                })
                .collect();
            crate::measurement::handeye::chordal_mean(
                &ms.iter()
                    .zip(&g)
                    .map(|(m, g)| m * g.inverse())
                    .collect::<Vec<_>>(),
            )
        }
        false => {
            let (mut a, mut b) = (Vec::new(), Vec::new());
            for (o, g) in obs.iter().zip(&g) {
                if let Measured::Points(p) = &o.measured {
                    for (k, pk) in p.iter().enumerate() {
                        a.push((g * Point3::from(model.points[k])).coords);
                        b.push(*pk);
                    }
                }
            }
            crate::measurement::handeye::rigid_fit(&a, &b)
        }
    };
    set_base(model, &mut out.values, &x);
    let cols: Vec<usize> = (s..s + 6).collect();
    lm(model, &mut out, obs, &cols, &[], opts)?;
    Ok(out)
}

/// A rotation matrix check used by tests: `R` orthonormal.
pub fn is_rotation(r: &Matrix3<f64>) -> bool {
    (r.transpose() * r - Matrix3::identity()).amax() < 1e-9 && (r.determinant() - 1.0).abs() < 1e-9
}

/// The identifiability of a serial arm at its reference excitation with its
/// own measurement kind (points or a full pose per configuration): the rows
/// at the excitation commands, whatever was measured there.
pub fn excitation_identifiability(model: &Model) -> Result<Identifiability> {
    excitation_with_count(model).map(|(id, _)| id)
}

/// [`excitation_identifiability`] with the number of excitation poses.
fn excitation_with_count(model: &Model) -> Result<(Identifiability, usize)> {
    let poses = crate::plan::excitation_poses(model)?;
    let obs: Vec<Observation> = poses
        .iter()
        .enumerate()
        .map(|(k, p)| Observation {
            id: format!("e{k}"),
            commands: p.commands.clone(),
            measured: match model.setup.kind {
                crate::robot::MeasurementKind::Position => {
                    Measured::Points(vec![nalgebra::Vector3::zeros(); model.points.len()])
                }
                _ => Measured::Pose(p.reference),
            },
            std: None,
        })
        .collect();
    Ok((
        data_identifiability(model, &obs, &CalibrateOptions::default())?,
        poses.len(),
    ))
}

//! Identification of the irreducible source errors from measured poses
//! (Eqs. (26)–(27) and (31)–(32)): the least-squares estimator on the
//! irreducible set, with standard errors and the refusals of data that
//! cannot support it.
//!
//! The pose errors are formed about the current estimate and the commands
//! actually sent: `δP_k = log-error(T_measured,k ; T_model,k)`, and
//! `H` is `B` about the current estimate at those commands (with the model
//! pose as reference, so `J_l⁻¹ = I`), so the same routine serves every
//! measure-identify-compensate loop.

pub mod diagnosis;
pub mod general;
pub mod identifiability;
pub mod map;
pub mod nominal;
pub mod practical;
pub mod robust;
pub mod screen;

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3};

use crate::error::{Error, Result};
use crate::identification::diagnosis::{diagnose, Scaling};
use crate::identification::identifiability::{analyse, rank_by_gap, Identifiability};
use crate::identification::map::Need;
use crate::kinematics::{forward_kinematics_many, pose_error, Geometry};
use crate::linalg::{col_piv_qr, singular_values, thin_svd, unit_columns, ThinSvd};
use crate::plan::excitation_poses;
use crate::robot::Model;
use crate::se3::{hat3, rotation_matrix, Pose};

use crate::measurement::MeasuredPose;
pub use nominal::NominalLinearisation;

/// `δP` about `geom` at the measured poses, by forward kinematics only.
pub fn pose_residuals(geom: &Geometry, poses: &[MeasuredPose]) -> Result<DVector<f64>> {
    let commands: Vec<&[f64]> = poses.iter().map(|p| p.commands.as_slice()).collect();
    let states = forward_kinematics_many(geom, &commands)
        .map_err(|e| e.name_pose(|k| poses[k].id.clone()))?;
    Ok(residual_of(poses, &states))
}

/// `δP`: each measured pose's error against the model's pose in its state.
fn residual_of(poses: &[MeasuredPose], states: &[crate::kinematics::State]) -> DVector<f64> {
    let mut dp = DVector::zeros(6 * poses.len());
    for (k, (p, s)) in poses.iter().zip(states).enumerate() {
        dp.fixed_rows_mut::<6>(6 * k)
            .copy_from(&pose_error(&p.attained, &s.measurement));
    }
    dp
}

/// A measured pose this far from the nominal robot's at its commands (deg,
/// mm) is not a robot's error: a swap of two reflectors of a symmetric
/// layout (the paper tool's m2 and m3) registers as a half turn with no
/// residual, commands of another pose, another robot. Smaller gross errors
/// are left to the robust fit.
pub const GROSS_POSE_ERROR: (f64, f64) = (30.0, 200.0);

/// Refuses the first pose whose error against the nominal robot (`dp0`,
/// six rows per pose) is beyond [`GROSS_POSE_ERROR`], naming it.
fn check_gross_pose_errors(poses: &[MeasuredPose], dp0: &DVector<f64>) -> Result<()> {
    for (k, p) in poses.iter().enumerate() {
        let e = dp0.fixed_rows::<6>(6 * k);
        let (dr, dth) = (
            e.fixed_rows::<3>(0).norm(),
            e.fixed_rows::<3>(3).norm().to_degrees(),
        );
        if dth > GROSS_POSE_ERROR.0 || dr > GROSS_POSE_ERROR.1 {
            return Err(Error::Measurement {
                pose: p.id.clone(),
                reason: format!(
                    "measured {dr:.1} mm and {dth:.1} deg from where the nominal robot is at its commands (more than {} deg or {} mm): swapped reflectors (on a symmetric layout a swap registers as a half turn), the commands of another pose, or another robot?",
                    GROSS_POSE_ERROR.0, GROSS_POSE_ERROR.1
                ),
            });
        }
    }
    Ok(())
}

/// `H` and `δP` about `geom` at the measured poses: `δP_k` is the measured
/// pose's error against the model's pose at the same commands.
pub fn jacobian_and_residual(
    geom: &Geometry,
    poses: &[MeasuredPose],
) -> Result<(DMatrix<f64>, DVector<f64>)> {
    jacobian_and_residual_from(geom, poses, None).map(|(h, dp, _)| (h, dp))
}

/// [`jacobian_and_residual`] with every pose's closure warm-started from its
/// state of a previous linearisation (when given); returns the states too,
/// for the next one.
pub fn jacobian_and_residual_from(
    geom: &Geometry,
    poses: &[MeasuredPose],
    warm: Option<&[crate::kinematics::State]>,
) -> Result<(DMatrix<f64>, DVector<f64>, Vec<crate::kinematics::State>)> {
    let commands: Vec<&[f64]> = poses.iter().map(|p| p.commands.as_slice()).collect();
    let states = match warm {
        Some(w) => crate::kinematics::forward_kinematics_from_states(geom, &commands, w),
        None => forward_kinematics_many(geom, &commands),
    };
    jacobian_and_residual_at(geom, poses, states)
}

/// `H` and `δP` of the solved `states` of `poses` (an unreachable pose
/// named by its id), with the states.
fn jacobian_and_residual_at(
    geom: &Geometry,
    poses: &[MeasuredPose],
    states: Result<Vec<crate::kinematics::State>>,
) -> Result<(DMatrix<f64>, DVector<f64>, Vec<crate::kinematics::State>)> {
    let states = states.map_err(|e| e.name_pose(|k| poses[k].id.clone()))?;
    let (h, dp) = jacobian_and_residual_of_states(geom, poses, &states, &[])?;
    Ok((h, dp, states))
}

/// [`jacobian_and_residual_from`] from home, the states taken from `pool`
/// (the same numbers, to the bit).
pub(crate) fn jacobian_and_residual_pooled(
    geom: &Geometry,
    poses: &[MeasuredPose],
    pool: &crate::kinematics::StatePool,
) -> Result<(DMatrix<f64>, DVector<f64>, Vec<crate::kinematics::State>)> {
    let commands: Vec<&[f64]> = poses.iter().map(|p| p.commands.as_slice()).collect();
    let states = crate::kinematics::forward_kinematics_many_pooled(geom, &commands, pool);
    jacobian_and_residual_at(geom, poses, states)
}

/// `H` (each pose's `B` about its own predicted pose, Eq. (27)) and `δP` of
/// solved states, one per measured pose, each pose's six rows whitened by
/// `weights[k]` (none when `weights` is empty; [`whiten`] on the stacked
/// rows gives the same numbers, here each block is whitened where it is
/// computed, in parallel).
fn jacobian_and_residual_of_states(
    geom: &Geometry,
    poses: &[MeasuredPose],
    states: &[crate::kinematics::State],
    weights: &[Matrix6<f64>],
) -> Result<(DMatrix<f64>, DVector<f64>)> {
    let h = crate::error_model::stacked_error_jacobian(geom, states, weights)?;
    let mut dp = residual_of(poses, states);
    whiten_residual(&mut dp, weights);
    Ok((h, dp))
}

/// `H` and `δP` ([`jacobian_and_residual`]) at the successive geometries of
/// one estimator on one data set, every pose's closure warm-started from its
/// state at the last linearisation (an estimator's steps move the geometry
/// little, so the closure starts next to its answer).
/// The states are double-buffered: a linearisation solves into the spare
/// set, starting from copies of the current states, and the two swap when
/// it succeeds — a failed one (a rejected trial) leaves the warm starts as
/// they were, and after the first call nothing is allocated for the states.
/// Started from a [`crate::kinematics::StatePool`]'s states, it gives all
/// of them back to it when dropped.
pub(crate) struct WarmLinearisation<'p> {
    states: std::sync::Mutex<Option<WarmStates>>,
    pool: Option<&'p crate::kinematics::StatePool>,
}

/// The current warm starts and the spare states a linearisation solves into.
struct WarmStates {
    current: Vec<crate::kinematics::State>,
    spare: Vec<crate::kinematics::State>,
}

impl Drop for WarmLinearisation<'_> {
    fn drop(&mut self) {
        let (Some(pool), Some(w)) = (
            self.pool,
            self.states
                .get_mut()
                .unwrap_or_else(|e| e.into_inner())
                .take(),
        ) else {
            return;
        };
        let mut all = w.current;
        all.extend(w.spare);
        pool.give(all);
    }
}

impl<'p> WarmLinearisation<'p> {
    /// Starting from the states of a first linearisation, solving into
    /// spare states of `pool` (their storage reused), to which every state
    /// goes back when this is dropped.
    pub(crate) fn from_states(
        states: Vec<crate::kinematics::State>,
        pool: &'p crate::kinematics::StatePool,
    ) -> Self {
        let spare = pool.take(states.len());
        WarmLinearisation {
            states: std::sync::Mutex::new(Some(WarmStates {
                current: states,
                spare,
            })),
            pool: Some(pool),
        }
    }

    /// Solving first from home (as [`crate::kinematics::forward_kinematics_many`]),
    /// into states of `pool` where given (their storage reused; the same
    /// numbers, to the bit), to which every state goes back when this is
    /// dropped.
    pub(crate) fn from_home(pool: Option<&'p crate::kinematics::StatePool>) -> Self {
        WarmLinearisation {
            states: std::sync::Mutex::new(None),
            pool,
        }
    }

    /// The states solved at `geom` (warm-started where there are states,
    /// else from home, into states of `pool` where given), made current.
    fn solve<'s>(
        warm: &'s mut Option<WarmStates>,
        pool: Option<&crate::kinematics::StatePool>,
        geom: &Geometry,
        poses: &[MeasuredPose],
    ) -> Result<&'s [crate::kinematics::State]> {
        let commands: Vec<&[f64]> = poses.iter().map(|p| p.commands.as_slice()).collect();
        let named = |e: Error| e.name_pose(|k| poses[k].id.clone());
        match warm {
            Some(w) => {
                crate::kinematics::forward_kinematics_from_states_into(
                    geom,
                    &commands,
                    &w.current,
                    &mut w.spare,
                )
                .map_err(named)?;
                std::mem::swap(&mut w.current, &mut w.spare);
            }
            None => {
                // without a pool, an empty one (`forward_kinematics_many`)
                let empty = crate::kinematics::StatePool::default();
                let pool = pool.unwrap_or(&empty);
                *warm = Some(WarmStates {
                    current: crate::kinematics::forward_kinematics_many_pooled(
                        geom, &commands, pool,
                    )
                    .map_err(named)?,
                    spare: pool.take(commands.len()),
                });
            }
        }
        Ok(warm.as_ref().map_or(&[], |w| w.current.as_slice()))
    }

    /// The whitened `(W H, W δP)` about `geom` (rows of pose k multiplied by
    /// `weights[k]`, none when `weights` is empty), or only `W δP` (forward
    /// kinematics, an empty `H`) when `need` says so; keeps the states.
    pub(crate) fn whitened(
        &self,
        geom: &Geometry,
        poses: &[MeasuredPose],
        weights: &[Matrix6<f64>],
        need: Need,
    ) -> Result<(DMatrix<f64>, DVector<f64>)> {
        let mut warm = self.states.lock().unwrap_or_else(|e| e.into_inner());
        let states = Self::solve(&mut warm, self.pool, geom, poses)?;
        match need {
            Need::JacobianAndResidual => {
                jacobian_and_residual_of_states(geom, poses, states, weights)
            }
            Need::Residual => {
                let mut dp = residual_of(poses, states);
                whiten_residual(&mut dp, weights);
                Ok((DMatrix::zeros(0, 0), dp))
            }
        }
    }
}

/// An estimator of the source errors. With the `cli` feature it is also the
/// `--method` flag (its values are the kebab-case variant names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Method {
    /// Least squares on the irreducible set (Eq. (32)).
    Ls,
    /// Generalised least squares: each pose's six rows whitened by the
    /// covariance of its pose error, propagated from the tracker's point noise
    /// through the registration (mm and rad rows made commensurable).
    Wls,
    /// The paper's two-step estimator (Eqs. (31)–(36)): LS for the parameters free
    /// of multicollinearity, principal-component regression for those the
    /// diagnosis flags.
    StepwisePca,
    /// Ridge regression on the irreducible set, λ by generalised cross-validation.
    Ridge,
    /// Truncated SVD of all live columns at the rank cut (minimum-norm solution).
    Tsvd,
    /// Levenberg-Marquardt on the nonlinear actual-robot model (weighted as `wls`).
    Lm,
    /// Maximum a posteriori over every source error: Gaussian prior of each
    /// parameter's tolerance (the robot description's `[priors]`), LM on the
    /// nonlinear model with the prior as rows, rows whitened (see [`map`]).
    Map,
    /// The paper's two-step estimator exactly as published: unweighted rows
    /// (1 mm counts as 1 rad), kept for fidelity.
    StepwisePcaPaper,
}

impl Method {
    /// All methods, in the order reports list them.
    pub const ALL: [Method; 8] = [
        Method::Ls,
        Method::Wls,
        Method::StepwisePca,
        Method::Ridge,
        Method::Tsvd,
        Method::Lm,
        Method::Map,
        Method::StepwisePcaPaper,
    ];

    /// The name of the method (as files and reports spell it).
    pub fn name(self) -> &'static str {
        match self {
            Method::Ls => "ls",
            Method::Wls => "wls",
            Method::StepwisePca => "stepwise-pca",
            Method::Ridge => "ridge",
            Method::Tsvd => "tsvd",
            Method::Lm => "lm",
            Method::Map => "map",
            Method::StepwisePcaPaper => "stepwise-pca-paper",
        }
    }

    /// Parses a method name.
    pub fn parse(s: &str) -> Result<Method> {
        Method::ALL
            .iter()
            .copied()
            .find(|m| m.name() == s)
            .ok_or_else(|| Error::Option {
                option: "method".into(),
                reason: format!(
                    "'{s}' is not one of {}",
                    Method::ALL.map(|m| m.name()).join(", ")
                ),
            })
    }

    /// Whether the rows are whitened by the covariance of each measured pose
    /// (every estimator but the paper's own variant: mm and rad rows made
    /// commensurable, no "1 mm = 1 rad" trap).
    pub fn weighted(self) -> bool {
        !matches!(self, Method::StepwisePcaPaper)
    }
}

/// Options of [`identify`]. Defaults are documented on each field.
#[derive(Debug, Clone)]
pub struct Options {
    /// The estimator (default `map`, as the `identify` command's: it
    /// predicts best on every check set, issue 9).
    pub method: Method,
    /// Gauss-Newton relinearisations of the linear methods (default 1: the
    /// paper's linear estimator; `lm` iterates on its own).
    pub iterations: usize,
    /// Tracker noise per point and axis (mm) for the `wls`/`lm` weights (default 0.010).
    pub tracker_sigma: f64,
    /// Column scaling of the stepwise-PCA diagnosis and regression (default unit).
    pub pca_scaling: Scaling,
    /// Principal components dropped in the PCA step (default: one per
    /// relationship the diagnosis counts, i.e. per condition index above 30 κ_J).
    pub pca_drop: Option<usize>,
    /// What is computed besides the estimate (default [`Report::Full`]).
    pub report: Report,
}

/// What an identification computes besides the estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Report {
    /// Everything: the data's identifiability (and the refusal of data
    /// poorer than the reference), notes, standard errors, the covariance
    /// (map) and the flat directions.
    Full,
    /// The estimate, its residual and the data's identifiability (the
    /// refusal of data poorer than the reference, and its notes), without the
    /// posterior and the flat directions: `covariance` is None (map), the
    /// standard errors are None (map), `flat` is empty. What the loops of an
    /// experiment read.
    Estimate,
    /// `map` only: the estimate and its residual (no posterior), for data known to identify
    /// at least the reference set — they contain poses identified before,
    /// as a pooled loop's do (a superset of rows has at least the rank of
    /// its subset). The data's own identifiability analysis (the nominal
    /// robot's `H` at these commands and its QR) and the flat directions (an
    /// SVD) are skipped: `identifiability` is the reference's, and `flat` and
    /// `notes` are empty. The closures are solved first at the initial
    /// estimate, not at the nominal robot, so the estimate equals
    /// [`Report::Full`]'s to the closure's tolerance (tested to 1e-9 of the
    /// parameter's prior sigma). What a Monte Carlo study needs.
    EstimateOfIdentifiedData,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            method: Method::Map,
            iterations: 1,
            tracker_sigma: 0.010,
            pca_scaling: Scaling::Unit,
            pca_drop: None,
            report: Report::Full,
        }
    }
}

impl Options {
    /// Checks the options, naming the one out of range.
    ///
    /// # Errors
    /// [`Error::Option`]: `iterations` outside 1..=100, or a `tracker_sigma`
    /// that is not a positive number of at most 100 mm.
    pub fn validate(&self) -> Result<()> {
        if !(1..=100).contains(&self.iterations) {
            return Err(Error::Option {
                option: "iterations".into(),
                reason: format!(
                    "{}: between 1 and 100 Gauss-Newton relinearisations",
                    self.iterations
                ),
            });
        }
        if !(self.tracker_sigma.is_finite()
            && self.tracker_sigma > 0.0
            && self.tracker_sigma <= 100.0)
        {
            return Err(Error::Option {
                option: "tracker_sigma".into(),
                reason: format!(
                    "{}: a positive tracker noise of at most 100 mm per point and axis",
                    crate::error::shown_number(self.tracker_sigma)
                ),
            });
        }
        Ok(())
    }
}

/// The result of an identification.
#[derive(Debug, Clone)]
pub struct Identification {
    /// All source errors: initial + increment (mm, rad).
    pub values: Vec<f64>,
    /// Standard error of each irreducible parameter (of the unbiased LS/GLS
    /// estimate on the irreducible set; biased estimators trade some for bias).
    ///
    /// `σ² (Hᵀ W H)⁻¹` with `σ²` the residual variance per degree of
    /// freedom. For the weighted methods (`wls`, `lm`) the rows are whitened
    /// by the tracker's stated noise, so `σ² ≈ 1` when the model fits; `σ²`
    /// is then floored at 1: residuals may widen the standard errors, never
    /// narrow them below what the stated noise implies (checked against the
    /// Monte Carlo scatter in `tests/independent.rs`).
    pub standard_errors: Vec<Option<f64>>,
    /// The rank and irreducible set the estimate is on (the robot's excitation-plan set when the data supports it).
    pub identifiability: Identifiability,
    /// Canonical indices of the parameters the method estimated.
    pub estimated: Vec<usize>,
    /// RMS of the position (mm) and orientation (rad) residuals after the fit.
    pub residual_rms: (f64, f64),
    /// Warnings (residual far above the repeat noise, naming the worst poses).
    pub warnings: Vec<String>,
    /// How the estimator stopped.
    pub convergence: Convergence,
    /// Information (e.g. more directions identified than the reference set).
    pub notes: Vec<String>,
    /// Posterior covariance of every source error (n x n, mm and rad): `map` only.
    pub covariance: Option<DMatrix<f64>>,
    /// The practically unidentifiable directions of the irreducible set at
    /// the measured noise ([`practical`]), worst first.
    pub flat: Vec<practical::FlatDirection>,
}

/// Why an iterative estimator stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Stop {
    /// The linear methods: the requested number of Gauss–Newton steps was taken.
    Steps,
    /// A step gained less than [`LM_MIN_GAIN`] of the cost: converged.
    Converged,
    /// No step reduced the cost, even damped to [`LM_MAX_DAMPING`]: at a minimum
    /// to the precision of the model.
    NoDescent,
    /// [`LM_MAX_ITERATIONS`] steps without converging.
    IterationLimit,
}

/// The convergence report of an identification.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Convergence {
    /// Steps taken (Gauss–Newton or Levenberg–Marquardt).
    pub iterations: usize,
    /// Largest component of the last accepted step: mm or rad for the linear
    /// methods, the unit-scaled space of the damping for `lm`, prior sigmas
    /// for `map`.
    pub final_step: f64,
    /// Why it stopped.
    pub stop: Stop,
}

/// Largest number of Levenberg–Marquardt steps.
pub const LM_MAX_ITERATIONS: usize = 50;
/// A Levenberg–Marquardt step that lowers the cost by less than this fraction has converged.
pub const LM_MIN_GAIN: f64 = 1e-6;
/// Damping beyond which Levenberg–Marquardt stops looking for a descent step.
pub const LM_MAX_DAMPING: f64 = 1e4;

/// Least squares on the irreducible set, `iterations` Gauss-Newton steps
/// (1 = the paper's linear estimator), about `initial`.
pub fn identify_ls(
    model: &Model,
    poses: &[MeasuredPose],
    initial: &[f64],
    iterations: usize,
) -> Result<Identification> {
    identify(
        model,
        poses,
        initial,
        &Options {
            method: Method::Ls,
            iterations,
            ..Options::default()
        },
    )
}

/// Covariance (6x6, mm and rad, `{R_w}`) of the registered pose error of
/// `pose` from isotropic point noise `sigma` (mm), averaged over `reps`.
/// A robot measured as 6-D poses (no reflectors) has `sigma` per position
/// axis and `sigma / ROT_WEIGHT` rad per rotation axis
/// ([`crate::ik::damped::ROT_WEIGHT`]: 1 mrad counts as 1 mm, as in the
/// serial arms' fit).
pub fn registration_covariance(
    model: &Model,
    pose: &Pose,
    sigma: f64,
    reps: usize,
) -> Matrix6<f64> {
    if model.points.is_empty() {
        let rot = 1.0 / crate::ik::damped::ROT_WEIGHT;
        let d = nalgebra::Vector6::new(1.0, 1.0, 1.0, rot * rot, rot * rot, rot * rot);
        return Matrix6::from_diagonal(&d) * (sigma * sigma / reps.max(1) as f64);
    }
    let r = rotation_matrix(pose);
    let n = model.points.len() as f64;
    let c = model.points.iter().sum::<Vector3<f64>>() / n;
    let mut info = Matrix3::zeros();
    for p in &model.points {
        let a = hat3(&(r * (p - c)));
        info += a.transpose() * a;
    }
    // invertible for any validated reflector layout (three or more points,
    // not on one line: `robot::Description::build` refuses the others); for
    // a hand-made model with collinear points the rotation about their line
    // is unmeasured: it gets a variance of 1e12 rad², i.e. no weight
    let cov_th = info.try_inverse().unwrap_or_else(|| {
        let e = info.symmetric_eigen();
        let var = e.eigenvalues.map(|l| {
            if l > 1e-12 * e.eigenvalues.max() {
                1.0 / l
            } else {
                1e12
            }
        });
        e.eigenvectors * Matrix3::from_diagonal(&var) * e.eigenvectors.transpose()
    });
    let m = hat3(&(r * (-c)));
    let cov_p = Matrix3::identity() / n + m * cov_th * m.transpose();
    let cross = -m * cov_th;
    let mut cov = Matrix6::zeros();
    cov.fixed_view_mut::<3, 3>(0, 0).copy_from(&cov_p);
    cov.fixed_view_mut::<3, 3>(0, 3).copy_from(&cross);
    cov.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&cross.transpose());
    cov.fixed_view_mut::<3, 3>(3, 3).copy_from(&cov_th);
    cov * (sigma * sigma / reps.max(1) as f64)
}

/// The whitening `Σ^{-1/2}` of each measured pose's six rows: `Σ` the
/// registration covariance of its pose from tracker noise `sigma` (mm),
/// averaged over its visits.
pub fn pose_whitening(model: &Model, poses: &[MeasuredPose], sigma: f64) -> Vec<Matrix6<f64>> {
    use rayon::prelude::*;
    // one 6 x 6 eigendecomposition per pose, each on its own: in parallel
    poses
        .par_iter()
        .map(|p| {
            whitening_matrix(&registration_covariance(
                model,
                &p.attained,
                sigma,
                p.repeats.len(),
            ))
        })
        .collect()
}

/// `Σ^{-1/2}` of a covariance (symmetric): the whitening of a pose's rows.
pub fn whitening_matrix(cov: &Matrix6<f64>) -> Matrix6<f64> {
    let e = cov.symmetric_eigen();
    let d = e.eigenvalues.map(|l| 1.0 / l.max(1e-300).sqrt());
    e.eigenvectors * Matrix6::from_diagonal(&d) * e.eigenvectors.transpose()
}

/// Multiplies each pose's six rows of `h` and `dp` by its whitening matrix.
/// An empty `h` (a residual alone) stays empty.
pub(crate) fn whiten(h: &mut DMatrix<f64>, dp: &mut DVector<f64>, w: &[Matrix6<f64>]) {
    let m = h.nrows();
    if m > 0 && !w.is_empty() {
        assert_eq!(m, 6 * w.len(), "six rows per whitening matrix");
        // pose k's six rows are contiguous in every column, m apart
        let data = h.as_mut_slice();
        for (k, wk) in w.iter().enumerate() {
            whiten_sixes(wk, &mut data[6 * k..], m);
        }
    }
    whiten_residual(dp, w);
}

/// `v ← W v` for each six-vector `v` of `data` starting every `stride`
/// numbers (a 6 x n block's columns: stride 6): the one product every
/// whitening of `B` rows takes, so that a block whitened where it is
/// computed and the same rows whitened in a stacked `H` are the same bits.
pub(crate) fn whiten_sixes(w: &Matrix6<f64>, data: &mut [f64], stride: usize) {
    let w: &[f64; 36] = w.as_slice().try_into().expect("a 6 x 6 matrix");
    crate::linalg::kernels::six_by_six_times(w, data, stride);
}

/// The residual part of [`whiten`]: each pose's six rows of `dp` times its matrix.
fn whiten_residual(dp: &mut DVector<f64>, w: &[Matrix6<f64>]) {
    for (k, wk) in w.iter().enumerate() {
        let dk = wk * dp.fixed_rows::<6>(6 * k);
        dp.fixed_rows_mut::<6>(6 * k).copy_from(&dk);
    }
}

/// Columns `cols` of `h`.
fn columns(h: &DMatrix<f64>, cols: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(h.nrows(), cols.len(), |i, c| h[(i, cols[c])])
}

/// `V f(Σ) Uᵀ y` for an SVD filter; singular values below the rounding
/// floor `σ_1 · 1e-13` are filtered out whatever `f` says.
fn svd_filter(svd: &ThinSvd, y: &DVector<f64>, f: impl Fn(usize, f64) -> f64) -> DVector<f64> {
    let uty = svd.u.transpose() * y;
    let floor = if svd.s.is_empty() {
        0.0
    } else {
        svd.s[0] * 1e-13
    };
    let z = DVector::from_fn(svd.s.len(), |i, _| {
        if svd.s[i] > floor {
            f(i, svd.s[i]) * uty[i]
        } else {
            0.0
        }
    });
    &svd.v * z
}

/// λ minimising the generalised cross-validation score of ridge regression.
pub fn gcv_lambda(svd: &ThinSvd, y: &DVector<f64>) -> f64 {
    let uty = svd.u.transpose() * y;
    let out_of_span = (y.norm_squared() - uty.norm_squared()).max(0.0);
    let m = y.len() as f64;
    let (Some(&smax), Some(&smin)) = (svd.s.iter().next(), svd.s.iter().next_back()) else {
        return 0.0;
    };
    let smin = smin.max(1e-300);
    let (lo, hi) = ((smin * smin * 1e-4).ln(), (smax * smax).ln());
    let mut best = (f64::INFINITY, 0.0);
    for i in 0..=200 {
        let lambda = (lo + (hi - lo) * i as f64 / 200.0).exp();
        let mut rss = out_of_span;
        let mut dof = 0.0;
        for (j, s) in svd.s.iter().enumerate() {
            let f = s * s / (s * s + lambda);
            rss += ((1.0 - f) * uty[j]).powi(2);
            dof += f;
        }
        let g = m * rss / (m - dof).powi(2);
        if g < best.0 {
            best = (g, lambda);
        }
    }
    best.1
}

/// The SVD of the unit-scaled irreducible columns of one H, with the scales:
/// shared by the estimate and its standard errors.
struct ScaledSvd {
    svd: ThinSvd,
    scales: Vec<f64>,
}

impl ScaledSvd {
    fn new(h: &DMatrix<f64>, cols: &[usize]) -> Self {
        let (scaled, scales) = unit_columns(&columns(h, cols));
        ScaledSvd {
            svd: thin_svd(&scaled),
            scales,
        }
    }
}

/// One linear increment of `method` (scaled space in, parameter space out).
fn linear_step(
    model: &Model,
    h: &DMatrix<f64>,
    dp: &DVector<f64>,
    id: &Identifiability,
    opts: &Options,
    irr_svd: &ScaledSvd,
) -> Result<(Vec<usize>, DVector<f64>)> {
    let irr = &id.irreducible;
    let (svd, scales) = (&irr_svd.svd, &irr_svd.scales);
    let unscale = |x: DVector<f64>, sc: &[f64]| DVector::from_fn(x.len(), |i, _| x[i] / sc[i]);
    Ok(match opts.method {
        Method::Ls | Method::Wls | Method::Lm | Method::Map => (
            irr.clone(),
            unscale(svd_filter(svd, dp, |_, s| 1.0 / s), scales),
        ),
        Method::Ridge => {
            let lambda = gcv_lambda(svd, dp);
            (
                irr.clone(),
                unscale(svd_filter(svd, dp, |_, s| s / (s * s + lambda)), scales),
            )
        }
        Method::Tsvd => {
            let (live_scaled, live_scales) = unit_columns(&columns(h, &id.live));
            let svd = thin_svd(&live_scaled);
            let k = id.rank;
            (
                id.live.clone(),
                unscale(
                    svd_filter(&svd, dp, |i, s| if i < k { 1.0 / s } else { 0.0 }),
                    &live_scales,
                ),
            )
        }
        Method::StepwisePca | Method::StepwisePcaPaper => {
            // diagnosis on the irreducible set; χ2 = the parameters it flags
            let diag = diagnose(model, h, irr, opts.pca_scaling);
            let flagged = diag.collinear_parameters();
            // default: one component per relationship that names parameters (a
            // spread one flags no column of H'2 and must not cost a component)
            let drop = opts.pca_drop.unwrap_or_else(|| {
                diag.limbs
                    .iter()
                    .flat_map(|l| &l.groups)
                    .filter(|g| !g.parameters.is_empty())
                    .count()
            });
            // step 1 (Eq. (32)): LS on everything, keep χ̂1
            let x_ls = unscale(svd_filter(svd, dp, |_, s| 1.0 / s), scales);
            let c2: Vec<usize> = (0..irr.len())
                .filter(|&c| flagged.contains(&irr[c]))
                .collect();
            let c1: Vec<usize> = (0..irr.len())
                .filter(|&c| !flagged.contains(&irr[c]))
                .collect();
            if drop > c2.len() {
                // only explicit: the default counts the flagged groups
                return Err(Error::Option {
                    option: "pca_drop".into(),
                    reason: format!(
                        "{drop}: the diagnosis flags {} parameter(s) of this data, so at most {} principal component(s) can be dropped",
                        c2.len(),
                        c2.len()
                    ),
                });
            }
            let mut x = x_ls.clone();
            if !c2.is_empty() {
                // step 2 (Eqs. (33)–(35)): PCR of the rest on H'2
                let p1: Vec<usize> = c1.iter().map(|&c| irr[c]).collect();
                let p2: Vec<usize> = c2.iter().map(|&c| irr[c]).collect();
                let x1 = DVector::from_fn(c1.len(), |i, _| x_ls[c1[i]]);
                let r2 = dp - columns(h, &p1) * x1;
                let h2 = columns(h, &p2);
                let (h2s, sc2) = match opts.pca_scaling {
                    Scaling::Unit => unit_columns(&h2),
                    Scaling::Paper => (h2.clone(), vec![1.0; p2.len()]),
                };
                let svd2 = thin_svd(&h2s);
                let keep = svd2.s.len().saturating_sub(drop);
                let x2 = unscale(
                    svd_filter(&svd2, &r2, |i, s| if i < keep { 1.0 / s } else { 0.0 }),
                    &sc2,
                );
                for (i, &c) in c2.iter().enumerate() {
                    x[c] = x2[i];
                }
            }
            (irr.clone(), x)
        }
    })
}

/// Identifies the source errors from measured poses about `initial`.
///
/// # Errors
/// [`Error::Identification`] when this data identifies fewer parameters than
/// the robot's excitation plan does, naming those it cannot.
pub fn identify(
    model: &Model,
    poses: &[MeasuredPose],
    initial: &[f64],
    opts: &Options,
) -> Result<Identification> {
    identify_with(model, &Reference::new(model)?, poses, initial, opts)
}

/// The identifiability of a robot at its excitation plan: what any data set
/// is measured against. Computed once per robot and reused over loops.
#[derive(Debug, Clone)]
pub struct Reference {
    identifiability: Identifiability,
    poses: usize,
    /// The identifications' spare closure states (their storage recycled
    /// from one identification against this reference to the next).
    states: crate::kinematics::StatePool,
}

impl Reference {
    /// The reference of `model` (H at [`excitation_poses`] about the nominal robot).
    pub fn new(model: &Model) -> Result<Self> {
        let exc = excitation_poses(model)?;
        let (h, _) = crate::error_model::identification_jacobian(&Geometry::nominal(model), &exc)?;
        Ok(Reference {
            identifiability: analyse(model, &h),
            poses: exc.len(),
            states: crate::kinematics::StatePool::default(),
        })
    }

    /// The identifiability at the excitation (its rank is what any data set
    /// must reach).
    pub fn identifiability(&self) -> &Identifiability {
        &self.identifiability
    }
}

/// [`identify`] against a precomputed [`Reference`].
pub fn identify_with(
    model: &Model,
    reference: &Reference,
    poses: &[MeasuredPose],
    initial: &[f64],
    opts: &Options,
) -> Result<Identification> {
    identify_with_nominal(model, reference, poses, initial, opts, None)
}

/// [`identify_with`], the nominal robot's linearisation taken from `nominal`
/// (when given) for the poses sent its commands (a prefix of them, or all):
/// the same identification to the bit, without solving those closures
/// again. For loops and studies that come back to a plan's nominal commands.
///
/// # Errors
/// As [`identify`]; a linearisation of another robot is refused.
pub fn identify_with_nominal(
    model: &Model,
    reference: &Reference,
    poses: &[MeasuredPose],
    initial: &[f64],
    opts: &Options,
    nominal: Option<&NominalLinearisation>,
) -> Result<Identification> {
    // the whole identification runs on the thread pool: its parallel parts
    // (closures, H, the analysis beside the fit) then hand work between the
    // pool's threads, not back and forth to a caller's thread that is not
    // one of them (each such hand-over wakes a sleeping thread)
    rayon::scope(|_| {
        opts.validate()?;
        // the initial estimate: one finite value per source error, within bounds
        Geometry::new(model, initial)?;
        if poses.is_empty() {
            return Err(Error::Identification {
                reason: "no measured poses".into(),
            });
        }
        let (reference_rank, n_excitation) = (&reference.identifiability, reference.poses);
        // The irreducible set is a property of the structure and the poses: decided
        // on the nominal robot at these commands (about an actual robot the
        // structurally zero columns are only nearly zero), then kept for every step.
        // The robot's reference set (of its excitation plan) is preferred when this
        // data supports it: the set, and so the meaning of the estimate, then stays
        // the same from loop to loop.
        let weights: Vec<Matrix6<f64>> = if opts.method.weighted() {
            pose_whitening(model, poses, opts.tracker_sigma)
        } else {
            Vec::new()
        };
        if opts.report == Report::EstimateOfIdentifiedData {
            if opts.method != Method::Map {
                return Err(Error::Option {
                    option: "report".into(),
                    reason: format!("the estimate alone is for map, not {}", opts.method.name()),
                });
            }
            // nothing here reads the nominal H (no analysis): the closures are
            // solved first at the initial estimate, the linearisations warm-started from there
            let est = map::map_estimate_whitened(
                model,
                poses,
                initial,
                &weights,
                Some(&reference.states),
            )?;
            return Ok(map_identification(
                model,
                poses,
                &weights,
                (est, None),
                reference_rank.clone(),
                Vec::new(),
                Vec::new(),
            ));
        }
        let pool = &reference.states;
        let (h0, dp0, states0, kept_analysis) =
            nominal::nominal_linearisation(model, poses, nominal, pool)?;
        check_gross_pose_errors(poses, &dp0)?;
        let warm = WarmLinearisation::from_states(states0, pool);
        let linearise = |values: &[f64], need: Need| -> Result<(DMatrix<f64>, DVector<f64>)> {
            if values.iter().all(|v| *v == 0.0) {
                let (mut h, mut dp) = (h0.clone(), dp0.clone());
                whiten(&mut h, &mut dp, &weights);
                return Ok((h, dp));
            }
            warm.whitened(&Geometry::new(model, values)?, poses, &weights, need)
        };
        let refuse = |data: &Identifiability| {
            refusal(
                model,
                &h0,
                (reference_rank, n_excitation),
                data,
                poses.len(),
            )
        };
        if poses.len() * 6 < reference_rank.rank {
            // fewer rows than the reference rank: refused whatever the data
            // (below), so without a fit
            return Err(refuse(
                &kept_analysis.unwrap_or_else(|| analyse(model, &h0)),
            ));
        }
        let mut notes = Vec::new();
        let full = opts.report == Report::Full;
        // map needs the data's identifiability only to refuse poor data and to
        // name the flat directions: computed beside the fit
        let (data_id, map_fit, beside) = if opts.method == Method::Map {
            let mean = vec![0.0; model.n_parameters()];
            let sigmas = model.prior_sigmas.as_slice();
            match kept_analysis {
                Some(a) => (
                    a,
                    Some(map::map_estimate(initial, &mean, sigmas, &linearise)),
                    Beside::default(),
                ),
                None => {
                    let (a, f, b) = map_beside_analysis(model, &h0, full, |hook| {
                        map::map_estimate_hooked(initial, &mean, sigmas, &linearise, Some(hook))
                    });
                    (a, Some(f), b)
                }
            }
        } else {
            let a = kept_analysis.unwrap_or_else(|| analyse(model, &h0));
            (a, None, Beside::default())
        };
        if data_id.rank > reference_rank.rank && poses.len() * 6 >= data_id.rank {
            // the data identify more directions than the excitation plan: say so
            let extra: Vec<&str> = data_id
                .irreducible
                .iter()
                .filter(|i| !reference_rank.irreducible.contains(i))
                .map(|&i| model.parameters[i].name.as_str())
                .collect();
            notes.push(format!(
                "these {} poses identify {} source errors, more than the {} of the robot's reference set ({}-pose excitation plan); {} (its irreducible set has these outside the reference set: {})",
                poses.len(),
                data_id.rank,
                reference_rank.rank,
                n_excitation,
                if opts.method == Method::Map {
                    "map estimates every source error, the data deciding all of these".to_string()
                } else {
                    format!("all {} are estimated", data_id.rank)
                },
                extra.join(", ")
            ));
        }
        let id = if opts.method == Method::Map
            && data_id.rank >= reference_rank.rank
            && poses.len() * 6 >= reference_rank.rank
        {
            // MAP needs no irreducible set (this one only names the flat
            // directions), but data poorer than the excitation plan is refused as
            // for every method: the prior would hide it behind a nominal-looking estimate
            data_id
        } else if data_id.rank > reference_rank.rank && poses.len() * 6 >= data_id.rank {
            // the data identify more directions than the excitation plan: use them all
            data_id
        } else {
            let (scaled, _) = unit_columns(&columns(&h0, &reference_rank.irreducible));
            let (rank, _) = rank_by_gap(&singular_values(&scaled), h0.nrows());
            if rank == reference_rank.rank && poses.len() * 6 >= reference_rank.rank {
                reference_rank.clone()
            } else {
                if data_id.rank < reference_rank.rank || poses.len() * 6 < reference_rank.rank {
                    return Err(refuse(&data_id));
                }
                data_id
            }
        };
        if let Some(est) = map_fit {
            let est = est?;
            // the posterior (an inverse) and the flat directions' SVD, side by
            // side; a lean report reads neither
            // what was computed beside the fit stands if it was of the fit's
            // last linearisation, factor and irreducible set
            let kept_spectrum = beside
                .flat
                .filter(|(h, cols, _)| est.last_linearisation(h) && *cols == id.irreducible);
            let (spectrum, posterior) = rayon::join(
                || match kept_spectrum {
                    Some((_, _, spectrum)) => spectrum,
                    None => full
                        .then(|| {
                            practical::flat_spectrum(
                                &est.whitened_h,
                                &id.irreducible,
                                &model.prior_sigmas,
                            )
                        })
                        .flatten(),
                },
                || {
                    full.then(|| map::map_posterior_with(&est, beside.inverse))
                        .transpose()
                },
            );
            let posterior = posterior?;
            let flat = match (&spectrum, &posterior) {
                (Some(s), Some((_, noise_factor))) => {
                    practical::flat_directions_of(s, *noise_factor)
                }
                _ => Vec::new(),
            };
            let covariance = posterior.map(|(c, _)| c);
            return Ok(map_identification(
                model,
                poses,
                &weights,
                (est, covariance),
                id,
                notes,
                flat,
            ));
        }
        let mut values = initial.to_vec();
        let mut estimated = Vec::new();
        // the SVD of the last linearisation's (weighted) irreducible columns, for the standard errors
        let (irr_svd, convergence) = if opts.method == Method::Lm {
            estimated = id.irreducible.clone();
            let (h, convergence) = lm(&mut values, &id.irreducible, &linearise)?;
            (ScaledSvd::new(&h, &id.irreducible), convergence)
        } else {
            let mut last = None;
            let mut final_step = 0.0f64;
            for _ in 0..opts.iterations {
                let (h, dp) = linearise(&values, Need::JacobianAndResidual)?;
                let sv = ScaledSvd::new(&h, &id.irreducible);
                let (cols, x) = linear_step(model, &h, &dp, &id, opts, &sv)?;
                for (c, &i) in cols.iter().enumerate() {
                    values[i] += x[c];
                }
                final_step = x.amax();
                estimated = cols;
                last = Some(sv);
            }
            let convergence = Convergence {
                iterations: opts.iterations,
                final_step,
                stop: Stop::Steps,
            };
            // `opts.validate` guarantees at least one step
            (
                last.ok_or_else(|| Error::Option {
                    option: "iterations".into(),
                    reason: "0: at least one step".into(),
                })?,
                convergence,
            )
        };
        // the nonlinear residual at the final estimate (forward kinematics only)
        let dp = pose_residuals(&Geometry::new(model, &values)?, poses)?;
        let mut dpw = dp.clone();
        for (k, w) in weights.iter().enumerate() {
            let d = w * dpw.fixed_rows::<6>(6 * k);
            dpw.fixed_rows_mut::<6>(6 * k).copy_from(&d);
        }
        let (svd, scales) = (&irr_svd.svd, &irr_svd.scales);
        // the part of the residual no LS step could remove: dpw - U Uᵀ dpw
        let resid_w = &dpw - &svd.u * (svd.u.transpose() * &dpw);
        let dof = (resid_w.len() - id.rank).max(1) as f64;
        let sigma2 = if weights.is_empty() {
            resid_w.norm_squared() / dof
        } else {
            (resid_w.norm_squared() / dof).max(1.0)
        };
        let mut standard_errors = vec![None; model.n_parameters()];
        for (c, &i) in id.irreducible.iter().enumerate() {
            let var: f64 = (0..id.rank)
                .map(|k| (svd.v[(c, k)] / svd.s[k]).powi(2))
                .sum::<f64>()
                * sigma2;
            standard_errors[i] = Some(var.sqrt() / scales[c]);
        }
        let (residual_rms, warnings) = residual_report(poses, &dp);
        // the flat directions at the measured noise, from the nominal linearisation
        let flat = if opts.report != Report::Full {
            Vec::new()
        } else {
            let mut hw = h0.clone();
            let mut d0 = dp0.clone();
            if weights.is_empty() {
                whiten(
                    &mut hw,
                    &mut d0,
                    &pose_whitening(model, poses, opts.tracker_sigma),
                );
            } else {
                whiten(&mut hw, &mut d0, &weights);
            }
            let nf = if weights.is_empty() { 1.0 } else { sigma2 };
            practical::flat_directions(&hw, &id.irreducible, &model.prior_sigmas, nf)
        };
        Ok(Identification {
            values,
            standard_errors,
            identifiability: id,
            estimated,
            residual_rms,
            warnings,
            convergence,
            notes,
            covariance: None,
            flat,
        })
    })
}

/// A whitened `W H`, columns of it, and their flat directions' spectrum.
type SpectrumOf = (
    std::sync::Arc<DMatrix<f64>>,
    Vec<usize>,
    Option<practical::FlatSpectrum>,
);

/// What [`map_beside_analysis`] computed beside the fit for a full report,
/// from what the fit told as it went ([`map::Fresh`]): the flat directions'
/// spectrum of a linearisation on the data's irreducible set, and the
/// inverse of an undamped factor. Each stands only if it is of the fit's
/// last linearisation, set and factor (checked where they are used).
#[derive(Default)]
struct Beside {
    /// `(W H, columns, flat_spectrum(W H, columns))`.
    flat: Option<SpectrumOf>,
    /// `(factor, its inverse)`.
    inverse: Option<(std::sync::Arc<crate::linalg::Cholesky>, DMatrix<f64>)>,
}

/// The data's identifiability analysis of `h0` beside a MAP fit (`fit`,
/// given the hook it calls as it goes): the analysis's tall
/// factorisation on the other thread from the start, its rest (singular
/// values, pivoted QR) once the fit has taken its second linearisation
/// (the other thread then helps with that linearisation's closures first,
/// and finishes the analysis while the fit factors `JᵀJ` alone). Whatever
/// the order the two meet in, the analysis is [`analyse`]'s, to the bit.
///
/// With `full` (a full report), the other thread goes on, still beside the
/// fit, with the flat directions' spectrum of that linearisation on the
/// data's irreducible set, and inverts the undamped factor of `JᵀJ + I`
/// the fit makes of it ([`Beside`]): the work a full report does after the
/// fit, started while the fit takes its last steps (the same numbers).
fn map_beside_analysis<F>(
    model: &Model,
    h0: &DMatrix<f64>,
    full: bool,
    fit: impl FnOnce(&(dyn Fn(map::Fresh) + Sync)) -> F + Send,
) -> (Identifiability, F, Beside)
where
    F: Send,
{
    use crate::identification::identifiability::{analyse_start, Factored};
    #[derive(Default)]
    struct Split {
        factored: Option<Factored>,
        /// The fit's latest linearisation after its first.
        relinearised: Option<std::sync::Arc<DMatrix<f64>>>,
        done: Option<Identifiability>,
        beside: Beside,
    }
    let split = std::sync::Mutex::new(Split::default());
    let lock = || split.lock().unwrap_or_else(|e| e.into_inner());
    // the analysis's rest, then (full) the spectrum of the latest linearisation
    let finish = |factored: Factored| {
        let id = factored.finish(model);
        let cols = id.irreducible.clone();
        let h = {
            let mut st = lock();
            st.done = Some(id);
            st.relinearised.clone()
        };
        if let Some(h) = h.filter(|_| full) {
            let spectrum = practical::flat_spectrum(&h, &cols, &model.prior_sigmas);
            lock().beside.flat = Some((h, cols, spectrum));
        }
    };
    let f = rayon::scope(|s| {
        s.spawn(|_| {
            let factored = analyse_start(model, h0);
            let mut st = lock();
            if st.relinearised.is_some() {
                drop(st);
                finish(factored);
            } else {
                st.factored = Some(factored);
            }
        });
        let hook = |fresh: map::Fresh| match fresh {
            map::Fresh::Linearised(h) => {
                let mut st = lock();
                if st.relinearised.replace(h).is_some() {
                    return;
                }
                if let Some(factored) = st.factored.take() {
                    s.spawn(move |_| finish(factored));
                }
            }
            map::Fresh::Factored(c) => {
                // the factors after the first linearisation's are the
                // candidates for the last
                if full && lock().relinearised.is_some() {
                    s.spawn(move |_| {
                        let inv = c.inverse();
                        lock().beside.inverse = Some((c, inv));
                    });
                }
            }
        };
        fit(&hook)
    });
    let st = split.into_inner().unwrap_or_else(|e| e.into_inner());
    let id = match (st.done, st.factored) {
        (Some(id), _) => id,
        (None, Some(factored)) => factored.finish(model),
        (None, None) => analyse(model, h0),
    };
    (id, f, st.beside)
}

/// The [`Identification`] of a MAP fit: residual report from the last
/// linearisation's whitened residual (no more FK), standard errors from the
/// posterior covariance where there is one (a lean report has none).
fn map_identification(
    model: &Model,
    poses: &[MeasuredPose],
    weights: &[Matrix6<f64>],
    (est, covariance): (map::MapEstimate, Option<DMatrix<f64>>),
    identifiability: Identifiability,
    notes: Vec<String>,
    flat: Vec<practical::FlatDirection>,
) -> Identification {
    let mut dp = est.whitened_residual;
    for (k, w) in weights.iter().enumerate() {
        let d = w.try_inverse().unwrap_or_else(Matrix6::zeros) * dp.fixed_rows::<6>(6 * k);
        dp.fixed_rows_mut::<6>(6 * k).copy_from(&d);
    }
    let (residual_rms, warnings) = residual_report(poses, &dp);
    let n = model.n_parameters();
    Identification {
        standard_errors: match &covariance {
            Some(c) => (0..n).map(|i| Some(c[(i, i)].max(0.0).sqrt())).collect(),
            None => vec![None; n],
        },
        values: est.values,
        identifiability,
        estimated: (0..n).collect(),
        residual_rms,
        warnings,
        notes,
        covariance,
        flat,
        convergence: est.convergence,
    }
}

/// `H` and `δP` (weighted) about a parameter vector.
type Linearise<'a> = map::WhitenedLinearise<'a>;

/// Levenberg-Marquardt over the parameters `cols`, damped in the space of
/// unit-scaled columns (Marquardt's diagonal scaling). Stops when a step
/// gains less than 1e-6 of the cost, or when the damping needed for any gain
/// exceeds 1e4 (no progress left at the noise floor).
/// Returns the (weighted) H at the final values.
fn lm(
    values: &mut [f64],
    cols: &[usize],
    linearise: &Linearise,
) -> Result<(DMatrix<f64>, Convergence)> {
    let (mut h, mut dp) = linearise(values, Need::JacobianAndResidual)?;
    let mut cost = dp.norm_squared();
    let mut mu = 1e-6;
    let mut report = Convergence {
        iterations: 0,
        final_step: 0.0,
        stop: Stop::IterationLimit,
    };
    for it in 0..LM_MAX_ITERATIONS {
        report.iterations = it + 1;
        let (j, scales) = unit_columns(&columns(&h, cols));
        let jtj = j.transpose() * &j;
        let jtr = j.transpose() * &dp;
        let mut a = jtj;
        for i in 0..a.nrows() {
            a[(i, i)] += mu;
        }
        let Some(step) = a.cholesky().map(|c| c.solve(&jtr)) else {
            mu = (mu * 10.0).max(1e-9);
            continue;
        };
        let mut trial = values.to_vec();
        for (c, &i) in cols.iter().enumerate() {
            trial[i] += step[c] / scales[c];
        }
        // a trial outside the workspace or where the closure fails is a rejected step
        let accepted = match linearise(&trial, Need::JacobianAndResidual) {
            Ok((ht, dt)) if dt.norm_squared() < cost => {
                let tc = dt.norm_squared();
                let converged = (cost - tc) < LM_MIN_GAIN * cost.max(1e-300);
                values.copy_from_slice(&trial);
                (h, dp, cost) = (ht, dt, tc);
                mu = (mu / 3.0).max(1e-12);
                report.final_step = step.amax();
                if converged {
                    report.stop = Stop::Converged;
                    break;
                }
                true
            }
            _ => false,
        };
        if !accepted {
            mu = (mu * 10.0).max(1e-9);
            if mu > LM_MAX_DAMPING {
                report.stop = Stop::NoDescent;
                break;
            }
        }
    }
    Ok((h, report))
}

/// RMS of the position and orientation residuals, and a warning when the
/// position RMS is far above the noise the repeats show.
fn residual_report(poses: &[MeasuredPose], resid: &DVector<f64>) -> ((f64, f64), Vec<String>) {
    let n = poses.len() as f64;
    let (mut sp, mut sr) = (0.0, 0.0);
    let mut per_pose = Vec::with_capacity(poses.len());
    for k in 0..poses.len() {
        let p = resid.fixed_rows::<3>(6 * k).norm();
        let r = resid.fixed_rows::<3>(6 * k + 3).norm();
        sp += p * p;
        sr += r * r;
        per_pose.push((p, k));
    }
    let rms = ((sp / n).sqrt(), (sr / n).sqrt());
    let mut warnings = Vec::new();
    let spreads: Vec<f64> = poses
        .iter()
        .flat_map(|p| p.spread().into_iter().map(|s| s.0))
        .collect();
    if !spreads.is_empty() {
        let noise = (spreads.iter().map(|s| s * s).sum::<f64>() / spreads.len() as f64)
            .sqrt()
            .max(1e-6);
        if rms.0 > 10.0 * noise {
            per_pose.sort_by(|a, b| b.0.total_cmp(&a.0));
            let worst: Vec<String> = per_pose
                .iter()
                .take(5)
                .map(|(p, k)| format!("{} ({p:.4} mm)", poses[*k].id))
                .collect();
            warnings.push(format!(
                "position residual RMS {:.4} mm is {:.0}x the repeat noise {noise:.4} mm: unmodelled errors or bad data; worst poses: {}",
                rms.0,
                rms.0 / noise,
                worst.join(", ")
            ));
        }
    }
    (rms, warnings)
}

/// The refusal of data that cannot support the identification, naming the
/// parameters it cannot tell apart.
pub(crate) fn refusal(
    model: &Model,
    h: &DMatrix<f64>,
    (reference, n_excitation): (&Identifiability, usize),
    data: &Identifiability,
    n_poses: usize,
) -> Error {
    // pivot the reference irreducible columns on this data: those left after its rank are lost
    let cols = &reference.irreducible;
    let hr = DMatrix::from_fn(h.nrows(), cols.len(), |i, c| h[(i, cols[c])]);
    let (scaled, _) = unit_columns(&hr);
    let offsets: Vec<usize> = (0..cols.len())
        .filter(|&c| model.parameters[cols[c]].is_offset())
        .collect();
    let qr = col_piv_qr(&scaled, &offsets, None);
    let r0 = qr.r_diag.first().copied().unwrap_or(1.0).max(1e-300);
    // a pivot far weaker than the reference's weakest is lost; so is every
    // column the QR never reached (fewer rows than columns)
    let weakest = reference.pivot_strength.last().copied().unwrap_or(1e-7) * 1e-2;
    let lost: Vec<&str> = qr
        .perm
        .iter()
        .enumerate()
        .filter(|(k, _)| qr.r_diag.get(*k).is_none_or(|r| r / r0 < weakest))
        .map(|(_, &c)| model.parameters[cols[c]].name.as_str())
        .collect();
    let lost = if lost.is_empty() {
        "(a combination of the irreducible set)".to_string()
    } else {
        lost.join(", ")
    };
    Error::Identification {
        reason: format!(
            "these {n_poses} poses identify {} of the {} irreducible source errors (the {}-pose excitation plan identifies {}); not identifiable from this data: {lost}. Add poses that move every actuated joint.",
            data.rank,
            reference.rank,
            n_excitation,
            reference.rank
        ),
    }
}

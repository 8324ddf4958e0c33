//! The maximum a posteriori estimate of every source error (`--method map`).
//!
//! Each parameter has a zero-mean Gaussian prior of its manufacturing
//! tolerance `σ_i` (`Model::prior_sigmas`, from the robot description); each
//! pose's six residual rows are whitened by the covariance of its measured
//! pose error (`registration_covariance`). The estimate minimises
//!
//! `f(x) = Σ_k ‖W_k δP_k(x)‖² + Σ_i (x_i / σ_i)²`
//!
//! over all parameters (174 for the paper robot) by Levenberg-Marquardt on
//! the nonlinear actual-robot model, with the prior as extra rows. It needs no
//! irreducible set: the data decide the directions they determine and the
//! prior the rest (structurally zero columns stay at the prior mean, the
//! nearly flat directions are pinned at their tolerance), so the estimate means
//! the same thing in every loop and stays physically plausible.
//!
//! # Equations
//! In the prior-scaled coordinates `z = S⁻¹ x` (`S = diag σ`), with the whitened
//! Jacobian `J = W H S` and residual `r = W δP`, each step solves
//! `(JᵀJ + I + μI) Δz = Jᵀ r − z`; for a linear model the fixed point is the
//! closed form `x̂ = (Hᵀ W H + P⁻¹)⁻¹ Hᵀ W y` (`P = S²`, tested). The posterior
//! covariance is `Σ_x = s² S (JᵀJ + I)⁻¹ S`, with `s² = max(1, ‖r‖² / (m − p_eff))`
//! and `p_eff = tr(J (JᵀJ + I)⁻¹ Jᵀ)` (the noise is not assumed smaller than
//! the tracker's; joint noise shows up as `s² > 1`).

use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Matrix6};

use crate::error::{Error, Result};
use crate::kinematics::{forward_kinematics, Geometry};
use crate::linalg::{gram, Cholesky};
use crate::robot::Model;

/// What a [`WhitenedLinearise`] call must deliver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Need {
    /// `W H` and `W δP`.
    JacobianAndResidual,
    /// `W δP` only (forward kinematics, no `B`): the returned `H` is ignored
    /// and may be empty.
    Residual,
}

/// The whitened `(W H, W δP)` (unscaled columns, all parameters) at a
/// parameter vector, or only `W δP` when [`Need::Residual`] asks.
pub type WhitenedLinearise<'a> = dyn Fn(&[f64], Need) -> Result<(DMatrix<f64>, DVector<f64>)> + 'a;

/// What the hook of [`map_estimate_hooked`] is told, as it happens: each
/// fresh linearisation after the first (its whitened `W H`), and each
/// undamped factor of `JᵀJ + I` (the one the posterior inverts when it is
/// the last). Work beside the fit may start from them; the fit's result
/// says whether they were its last ([`MapEstimate::last_linearisation`],
/// [`MapEstimate::last_factor`]).
pub enum Fresh {
    /// A linearisation after the first.
    Linearised(Arc<DMatrix<f64>>),
    /// The Cholesky factor of `JᵀJ + I` (no damping) of the current linearisation.
    Factored(Arc<Cholesky>),
}

/// A MAP fit.
#[derive(Debug, Clone)]
pub struct MapFit {
    /// Every source error (mm, rad).
    pub values: Vec<f64>,
    /// Posterior covariance (n x n, mm and rad).
    pub covariance: DMatrix<f64>,
    /// The whitened `W H` of the last linearisation (unscaled columns).
    pub whitened_h: DMatrix<f64>,
    /// The whitened residual `W δP` at the estimate.
    pub whitened_residual: DVector<f64>,
    /// The noise scale factor `s²` applied to the covariance.
    pub noise_factor: f64,
    /// Gauss-Newton / LM iterations taken.
    pub iterations: usize,
    /// How the solver stopped (steps, last step in prior sigmas, why).
    pub convergence: super::Convergence,
}

/// Iteration limits of [`map_solve`].
pub const MAX_ITERATIONS: usize = 30;

/// The largest undamped Gauss-Newton step (in prior sigmas) over which the
/// model counts as linear, off a linearisation the fit has stepped to: its
/// trial is evaluated by the residual alone, and the steps after it reuse
/// that linearisation's `J` and factors (chord Gauss-Newton) with the
/// residual at each new point. A trial of [`CHORD_BELOW_AT_START`] or more
/// counts only where the cost fell as the linear model predicted
/// ([`LINEAR_DECREASE`]). A chord trial that is not taken: after chord
/// steps, Gauss-Newton from a fresh linearisation at the current point; on
/// a fresh `J`, a trial that lowered the cost is linearised and taken as a
/// Gauss-Newton step, and one that did not is damped as any rejected step.
///
/// The chord's fixed point is the Gauss-Newton one up to the change of `J`
/// over the steps that remain. Measured on the paper robot (80 fits from
/// zero: truth seeds 1-12 on the 10°-tilted grid, 1-4 on the paper's grid
/// and on a 30° tilt, at 1× and at 0.3×, 0.6× and 2× the design errors),
/// against fits that relinearise after every step: the estimates agree to
/// 6.1e-3 posterior sigmas and the posterior sigmas to 2.6e-3 of
/// themselves, five times inside what the stopping rule leaves (a
/// decrease below 1e-3 χ², about 0.03 sigmas). The cost decrease of the
/// steps is the linear model's to 3.5e-5 of itself even on the first step
/// at the design errors (1.2-1.9 sigmas; 1.2e-4 at twice them), and the
/// second step from zero is 0.06-0.97 sigmas: with the start's limit here
/// too, 7 of the 20 fits at the design errors took a second full
/// linearisation, about 1.5× the time of the others.
const CHORD_BELOW: f64 = 1.0;

/// How closely (relative) the cost must fall as the linear model predicts
/// for a step of [`CHORD_BELOW_AT_START`] to [`CHORD_BELOW`] prior sigmas to
/// count as linear. The paper robot's such steps (the 80 fits of
/// [`CHORD_BELOW`]) fall as predicted to 1.3e-6 at the design errors and to
/// 5.7e-6 at twice them (their decreases are 1e2-1e5 χ²; the closures'
/// tolerance moves a cost by about 1e-5 χ²); the unit test's model whose
/// quadratic terms are 20 % of its linear ones, to 2.3e-2 (a step of 0.36
/// sigmas): it takes a Gauss-Newton step there, and without this check its
/// estimate misses the optimality condition (`gᵀA⁻¹g` = 9e-3).
const LINEAR_DECREASE: f64 = 1e-4;

/// [`CHORD_BELOW`] for the linearisation the fit starts from. From zero it
/// is the nominal robot's, where the passive joints' error columns vanish
/// (they couple to the pose only about an actual geometry), so chord steps
/// off it would leave those errors at their prior mean: it counts as
/// linear only over short steps, a start already near the estimate (a
/// pooled loop from the last one).
const CHORD_BELOW_AT_START: f64 = 0.25;

/// The MAP estimate from `initial` with prior mean `mean` and sigmas `sigmas`:
/// `linearise` gives the whitened `(W H, W δP)` (unscaled columns, all
/// parameters). [`map_estimate`], then [`map_posterior`].
pub fn map_solve(
    initial: &[f64],
    mean: &[f64],
    sigmas: &[f64],
    linearise: &WhitenedLinearise,
) -> Result<MapFit> {
    map_estimate(initial, mean, sigmas, linearise)?.with_posterior()
}

/// The iterations of a MAP fit, before its posterior: what
/// [`map_posterior`] needs, and what may be computed beside it from the
/// last linearisation (the flat directions).
pub struct MapEstimate {
    /// Every source error (mm, rad).
    pub values: Vec<f64>,
    /// The whitened `W H` of the last linearisation (unscaled columns).
    pub whitened_h: Arc<DMatrix<f64>>,
    /// The whitened residual `W δP` at the estimate.
    pub whitened_residual: DVector<f64>,
    /// The prior sigmas `S` of the fit (the posterior's scale).
    sigmas: Vec<f64>,
    /// The Cholesky factor of `JᵀJ + (1 + μ) I` there, with its μ.
    factor: Option<(f64, Arc<Cholesky>)>,
    /// How the solver stopped (its iterations too).
    pub convergence: super::Convergence,
}

impl MapEstimate {
    /// Whether `h` (told by [`Fresh::Linearised`]) is the last linearisation.
    pub fn last_linearisation(&self, h: &Arc<DMatrix<f64>>) -> bool {
        Arc::ptr_eq(&self.whitened_h, h)
    }

    /// Whether `f` (told by [`Fresh::Factored`]) is the factor the
    /// posterior inverts.
    pub fn last_factor(&self, f: &Arc<Cholesky>) -> bool {
        matches!(&self.factor, Some((mu, c)) if *mu == 0.0 && Arc::ptr_eq(c, f))
    }

    /// The fit, with the posterior of [`map_posterior`].
    ///
    /// # Errors
    /// As [`map_posterior`].
    pub fn with_posterior(self) -> Result<MapFit> {
        let (covariance, noise_factor) = map_posterior(&self)?;
        Ok(MapFit {
            values: self.values,
            covariance,
            whitened_h: Arc::unwrap_or_clone(self.whitened_h),
            whitened_residual: self.whitened_residual,
            noise_factor,
            iterations: self.convergence.iterations,
            convergence: self.convergence,
        })
    }
}

/// The iterations of [`map_solve`] (Levenberg-Marquardt and chord
/// Gauss-Newton steps, below a step of `CHORD_BELOW` = 1 prior sigma off a
/// linearisation the fit has stepped to where the cost falls as predicted
/// (`LINEAR_DECREASE`), below `CHORD_BELOW_AT_START` = 0.25 off its
/// start's).
pub fn map_estimate(
    initial: &[f64],
    mean: &[f64],
    sigmas: &[f64],
    linearise: &WhitenedLinearise,
) -> Result<MapEstimate> {
    map_estimate_hooked(initial, mean, sigmas, linearise, None)
}

/// [`map_estimate`], telling `hook` (when given) what it has just made
/// ([`Fresh`]): each fresh linearisation after the first (the fit's second
/// core is then free of its closures for a while, as the fit factors `JᵀJ`
/// alone, which is when work beside it is best started), and each undamped
/// factor.
pub fn map_estimate_hooked(
    initial: &[f64],
    mean: &[f64],
    sigmas: &[f64],
    linearise: &WhitenedLinearise,
    hook: Option<&(dyn Fn(Fresh) + Sync)>,
) -> Result<MapEstimate> {
    let tell = |fresh: Fresh| {
        if let Some(f) = hook {
            f(fresh);
        }
    };
    let n = initial.len();
    if mean.len() != n || sigmas.len() != n || sigmas.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(Error::Identification {
            reason: format!(
                "the prior needs a positive sigma for each of the {n} parameters ({} given)",
                sigmas.len()
            ),
        });
    }
    let mut x = initial.to_vec();
    let z_of = |x: &[f64]| DVector::from_fn(n, |i, _| (x[i] - mean[i]) / sigmas[i]);
    let (h0, mut r) = linearise(&x, Need::JacobianAndResidual)?;
    let mut h = Arc::new(h0);
    let mut cost = r.norm_squared() + z_of(&x).norm_squared();
    let mut mu = 0.0;
    let mut iterations = 0;
    let (mut stop, mut final_step) = (super::Stop::IterationLimit, 0.0f64);
    // the Cholesky factor of JᵀJ + (1 + μ) I at the last linearisation, with its μ
    let mut factor: Option<(f64, Arc<Cholesky>)> = None;
    // J (and its factors) are of an earlier point than x: chord steps
    let mut stale = false;
    // J is of a point the fit has stepped to, not of its start
    let mut moved = false;
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        if factor.as_ref().is_none_or(|(m, _)| *m != mu) {
            let mut a = scaled_gram(&h, sigmas);
            for i in 0..n {
                a[(i, i)] += 1.0 + mu;
            }
            match Cholesky::new(a) {
                Some(c) => {
                    let c = Arc::new(c);
                    if mu == 0.0 {
                        tell(Fresh::Factored(c.clone()));
                    }
                    factor = Some((mu, c));
                }
                None => {
                    factor = None;
                    mu = (mu * 10.0).max(1e-6);
                    continue;
                }
            }
        }
        let Some((_, chol)) = factor.as_ref() else {
            continue;
        };
        let g = scale_rows(h.tr_mul(&r), sigmas) - z_of(&x);
        let dz = chol.solve(&g);
        // the decrease the linear model predicts (cost units: χ²); below 1e-3
        // nothing of statistical meaning is left to gain (the step moves the
        // estimate by about 0.03 posterior sigmas)
        let decrease = g.dot(&dz);
        if decrease < 1e-3 {
            stop = super::Stop::Converged;
            break;
        }
        let trial: Vec<f64> = (0..n).map(|i| x[i] + sigmas[i] * dz[i]).collect();
        // the step's largest component, in prior sigmas
        let step = dz.amax();
        let cost_at = |rt: &DVector<f64>| rt.norm_squared() + z_of(&trial).norm_squared();
        let linear_below = if moved {
            CHORD_BELOW
        } else {
            CHORD_BELOW_AT_START
        };
        if mu == 0.0 && step < linear_below {
            // a small undamped step: the residual alone at the trial, and the
            // next steps on this linearisation's J and factors (chord)
            let mut descent = false;
            if let Ok((_, rt)) = linearise(&trial, Need::Residual) {
                let tc = cost_at(&rt);
                // beyond the start's limit a step counts as linear only where
                // the cost fell as the linear model predicted
                let linear = step < CHORD_BELOW_AT_START
                    || ((cost - tc) / decrease - 1.0).abs() <= LINEAR_DECREASE;
                if tc <= cost && linear {
                    (x, r, cost) = (trial, rt, tc);
                    final_step = step;
                    stale = true;
                    continue;
                }
                descent = tc <= cost;
            }
            if stale {
                // J is of an earlier point: Gauss-Newton from a fresh one here
                let (hf, rf) = linearise(&x, Need::JacobianAndResidual)?;
                (h, r, moved) = (Arc::new(hf), rf, true);
                tell(Fresh::Linearised(h.clone()));
                cost = r.norm_squared() + z_of(&x).norm_squared();
                (factor, stale) = (None, false);
                continue;
            }
            if !descent {
                // no descent on a fresh linearisation: damp as any rejected step
                mu = 1e-3;
                continue;
            }
            // a descent the linear model did not predict closely: a
            // Gauss-Newton step, linearised at the trial (below)
        }
        // linearise at the trial at once (H with the residual) and keep it
        // when the cost fell; a trial where the closure fails is a rejected step
        let accepted = match linearise(&trial, Need::JacobianAndResidual) {
            Ok((ht, rt)) => {
                let tc = cost_at(&rt);
                if tc <= cost {
                    (x, h, r, cost) = (trial, Arc::new(ht), rt, tc);
                    final_step = step;
                    true
                } else {
                    false
                }
            }
            Err(_) => false,
        };
        if accepted {
            tell(Fresh::Linearised(h.clone()));
            (factor, stale, moved) = (None, false, true);
            mu = if mu > 0.0 { mu / 3.0 } else { 0.0 };
        } else {
            mu = (mu * 10.0).max(1e-3);
            if mu > 1e8 {
                stop = super::Stop::NoDescent;
                break;
            }
        }
    }
    Ok(MapEstimate {
        values: x,
        whitened_h: h,
        whitened_residual: r,
        sigmas: sigmas.to_vec(),
        factor,
        convergence: super::Convergence {
            iterations,
            final_step,
            stop,
        },
    })
}

/// The posterior covariance and noise factor `s²` of a MAP estimate at its
/// last linearisation: `(JᵀJ + I)⁻¹` (from the iterations' factor when it
/// is undamped), and `p_eff = tr(J (JᵀJ + I)⁻¹ Jᵀ) = n − tr (JᵀJ + I)⁻¹`.
pub fn map_posterior(est: &MapEstimate) -> Result<(DMatrix<f64>, f64)> {
    map_posterior_with(est, None)
}

/// [`map_posterior`], with the inverse of the factor it would invert when
/// given (`(factor, its inverse)`, computed beside the fit) and that factor
/// is the estimate's last ([`MapEstimate::last_factor`]).
pub(crate) fn map_posterior_with(
    est: &MapEstimate,
    inverted: Option<(Arc<Cholesky>, DMatrix<f64>)>,
) -> Result<(DMatrix<f64>, f64)> {
    let (n, sigmas) = (est.values.len(), &est.sigmas);
    let inv = match (&est.factor, inverted.filter(|(f, _)| est.last_factor(f))) {
        (_, Some((_, inv))) => inv,
        (Some((mu, chol)), None) if *mu == 0.0 => chol.inverse(),
        _ => {
            let mut a = scaled_gram(&est.whitened_h, sigmas);
            for i in 0..n {
                a[(i, i)] += 1.0;
            }
            let chol = Cholesky::new(a).ok_or_else(|| Error::Identification {
                reason: "the posterior information matrix is not positive definite".into(),
            })?;
            chol.inverse()
        }
    };
    let p_eff = n as f64 - inv.trace();
    let r = &est.whitened_residual;
    let m = r.len() as f64;
    let noise_factor = if m > p_eff + 1.0 {
        (r.norm_squared() / (m - p_eff)).max(1.0)
    } else {
        1.0
    };
    let covariance = DMatrix::from_fn(n, n, |a, b| {
        sigmas[a] * inv[(a, b)] * sigmas[b] * noise_factor
    });
    Ok((covariance, noise_factor))
}

/// A column of the prior-scaled `J = W H S` whose squared norm `c²` is at
/// most this carries no information beside its prior: leaving its products
/// with the other columns out of `JᵀJ` changes `JᵀJ + I` by a matrix of norm
/// at most `c ‖J‖`, and the estimate and posterior of the other parameters by
/// at most `c²` of themselves (`JᵀJ + I ⪰ I`, so the column's Schur
/// complement lies between 1 and `1 + c²`), far under rounding; its own
/// estimate moves by its gradient alone (the coupling left out is of `c`
/// prior sigmas at most), and its posterior covariance with the others, at
/// most `c σ_i σ_k`, is zero. On the paper robot, linearised about the
/// nominal geometry (every first linearisation of a fit from zero), 84 of
/// its 174 columns (the passive joints' errors) are below 1e-20 at the
/// default plans, the next smallest above 40; about an actual geometry the
/// errors couple them to the pose (squared norms of 0.2 and more) and they
/// are kept.
pub(crate) const NEGLIGIBLE_COLUMN: f64 = 1e-18;

/// `(H S)ᵀ (H S) = S HᵀH S` for `S = diag(s)` (the Gram matrix of the
/// prior-scaled `J = H S`), without the scaled copy of `H`. Exactly
/// symmetric. A column of `J` of squared norm at most [`NEGLIGIBLE_COLUMN`]
/// keeps only its diagonal entry (that squared norm): its row and column are
/// zero elsewhere, so the Gram products are of the other columns only, and
/// the Cholesky factor, which skips zeros, works on those alone (on the
/// paper robot about the nominal geometry 90 of 174 columns: a quarter of
/// the products).
pub(crate) fn scaled_gram(h: &DMatrix<f64>, s: &[f64]) -> DMatrix<f64> {
    let n = h.ncols();
    let norms: Vec<f64> = h
        .column_iter()
        .zip(s)
        .map(|(c, sc)| c.norm_squared() * sc * sc)
        .collect();
    // a NaN is kept, to reach the factor that refuses it
    let kept: Vec<usize> = (0..n)
        .filter(|&j| norms[j] > NEGLIGIBLE_COLUMN || norms[j].is_nan())
        .collect();
    // every column kept: the Gram matrix scaled in place (no n x n copy);
    // else the kept columns' Gram products spread into a zero matrix, each
    // dropped column keeping its squared norm on the diagonal
    let (mut a, kept_gram) = if kept.len() == n {
        (gram(h), None)
    } else {
        let mut a = DMatrix::zeros(n, n);
        for (j, &nj) in norms.iter().enumerate() {
            a[(j, j)] = nj;
        }
        (a, Some(gram(&h.select_columns(&kept))))
    };
    for (b, &cj) in kept.iter().enumerate() {
        for (r, &ci) in kept.iter().enumerate() {
            let g = kept_gram.as_ref().map_or(a[(ci, cj)], |g| g[(r, b)]);
            a[(ci, cj)] = g * (s[ci] * s[cj]);
        }
    }
    a
}

/// `diag(s) v`.
fn scale_rows(mut v: DVector<f64>, s: &[f64]) -> DVector<f64> {
    for (x, sc) in v.iter_mut().zip(s) {
        *x *= sc;
    }
    v
}

/// The MAP fit of `model` to measured poses from `initial`, rows whitened by
/// `weights` (one 6x6 per pose, `Σ⁻¹ᐟ²`), each pose's rows also multiplied
/// by `pose_weights[k]` (1 without robust reweighting).
pub fn map_fit(
    model: &Model,
    poses: &[super::MeasuredPose],
    initial: &[f64],
    weights: &[Matrix6<f64>],
    pose_weights: &[f64],
) -> Result<MapFit> {
    // each pose's whitening times its robust weight
    let rows: Vec<Matrix6<f64>> = weights
        .iter()
        .zip(pose_weights)
        .map(|(w, p)| w * *p)
        .collect();
    map_estimate_whitened(model, poses, initial, &rows, None)?.with_posterior()
}

/// The iterations of [`map_fit`] (no posterior) with each pose's rows
/// whitened by `rows[k]` (no robust weights), about the prior mean zero,
/// every closure solved first at `initial` and warm-started from there
/// (the states taken from `pool` and given back to it, where given).
pub(crate) fn map_estimate_whitened(
    model: &Model,
    poses: &[super::MeasuredPose],
    initial: &[f64],
    rows: &[Matrix6<f64>],
    pool: Option<&crate::kinematics::StatePool>,
) -> Result<MapEstimate> {
    let mean = vec![0.0; model.n_parameters()];
    let warm = super::WarmLinearisation::from_home(pool);
    let linearise = |x: &[f64], need: Need| -> Result<(DMatrix<f64>, DVector<f64>)> {
        warm.whitened(&Geometry::new(model, x)?, poses, rows, need)
    };
    map_estimate(initial, &mean, &model.prior_sigmas, &linearise)
}

/// Predicted uncertainty of the measurement frame's pose at some commands.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct PoseUncertainty {
    /// `sqrt(tr Σ_pp)`: RMS length of the position error (mm).
    pub pos_rms_mm: f64,
    /// `sqrt(tr Σ_θθ)`: RMS angle of the orientation error (deg).
    pub ori_rms_deg: f64,
    /// 1σ along the worst position axis (mm).
    pub pos_worst_axis_mm: f64,
}

/// `B Σ_x Bᵀ` at `commands` about the estimate `geom`: the covariance
/// (6x6, mm and rad) of the model's predicted pose, from the posterior
/// covariance `cov` of the source errors.
pub fn predicted_pose_covariance(
    geom: &Geometry,
    commands: &[f64],
    cov: &DMatrix<f64>,
) -> Result<Matrix6<f64>> {
    let s = forward_kinematics(geom, commands, None)?;
    let b = crate::error_model::pose_error_jacobian(geom, &s, &s.measurement)?;
    let c = &b * cov * b.transpose();
    Ok(Matrix6::from_fn(|i, j| c[(i, j)]))
}

/// [`predicted_pose_covariance`] summarised.
pub fn predicted_uncertainty(
    geom: &Geometry,
    commands: &[f64],
    cov: &DMatrix<f64>,
) -> Result<PoseUncertainty> {
    Ok(summarise_pose_covariance(&predicted_pose_covariance(
        geom, commands, cov,
    )?))
}

/// [`predicted_uncertainty`] at many commands: the poses' `B` stacked, so
/// that `B Σ` is one product (not one thin product per pose), and the
/// closures warm-started pose to pose ([`crate::kinematics::forward_kinematics_many`]).
///
/// # Errors
/// A closure that fails, naming the pose by its position in `commands`.
pub fn predicted_uncertainties(
    geom: &Geometry,
    commands: &[&[f64]],
    cov: &DMatrix<f64>,
) -> Result<Vec<PoseUncertainty>> {
    let states = crate::kinematics::forward_kinematics_many(geom, commands)?;
    let mut b = DMatrix::zeros(6 * states.len(), geom.model.n_parameters());
    for (k, s) in states.iter().enumerate() {
        let bk = crate::error_model::pose_error_jacobian(geom, s, &s.measurement)?;
        b.rows_mut(6 * k, 6).copy_from(&bk);
    }
    let bc = &b * cov;
    Ok((0..states.len())
        .map(|k| {
            let c = Matrix6::from_fn(|i, j| bc.row(6 * k + i).dot(&b.row(6 * k + j)));
            summarise_pose_covariance(&c)
        })
        .collect())
}

/// The RMS position and angle, and the worst position axis, of a pose
/// covariance (mm and rad).
fn summarise_pose_covariance(c: &Matrix6<f64>) -> PoseUncertainty {
    let pp = c.fixed_view::<3, 3>(0, 0).into_owned();
    let worst = pp
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .fold(0.0f64, |a, &b| a.max(b));
    PoseUncertainty {
        pos_rms_mm: pp.trace().max(0.0).sqrt(),
        ori_rms_deg: c
            .fixed_view::<3, 3>(3, 3)
            .trace()
            .max(0.0)
            .sqrt()
            .to_degrees(),
        pos_worst_axis_mm: worst.max(0.0).sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::random_matrix;

    /// For a linear model the MAP estimate is `(Hᵀ W H + P⁻¹)⁻¹ Hᵀ W y`:
    /// computed here by a plain inverse, independently of the LM iteration.
    #[test]
    fn map_of_a_linear_model_is_the_closed_form() {
        let (m, n) = (40, 12);
        let h = random_matrix(m, n, 11);
        let mut h = h;
        // a nearly flat direction, as in the paper robot: column 5 ≈ column 2
        for i in 0..m {
            h[(i, 5)] = h[(i, 2)] + 1e-7 * h[(i, 7)];
        }
        let y = random_matrix(m, 1, 12).column(0).into_owned();
        let wdiag: Vec<f64> = (0..m).map(|i| 0.5 + (i % 5) as f64).collect();
        let sigmas: Vec<f64> = (0..n).map(|i| 0.1 + 0.05 * i as f64).collect();
        let wsqrt =
            DMatrix::from_diagonal(&DVector::from_iterator(m, wdiag.iter().map(|w| w.sqrt())));
        let lin = |x: &[f64], _: Need| -> Result<(DMatrix<f64>, DVector<f64>)> {
            let xv = DVector::from_column_slice(x);
            Ok((&wsqrt * &h, &wsqrt * (&y - &h * xv)))
        };
        let fit = map_solve(&vec![0.0; n], &vec![0.0; n], &sigmas, &lin).unwrap();
        let w = DMatrix::from_diagonal(&DVector::from_column_slice(&wdiag));
        let pinv = DMatrix::from_diagonal(&DVector::from_iterator(
            n,
            sigmas.iter().map(|s| 1.0 / (s * s)),
        ));
        let info = h.transpose() * &w * &h + &pinv;
        let inv = info.clone().try_inverse().unwrap();
        let closed = &inv * h.transpose() * &w * &y;
        for i in 0..n {
            assert!(
                (fit.values[i] - closed[i]).abs() < 1e-9 * (1.0 + closed[i].abs()),
                "{i}: {} vs {}",
                fit.values[i],
                closed[i]
            );
        }
        // the covariance is the inverse information (times s² ≥ 1)
        for a in 0..n {
            for b in 0..n {
                let c = inv[(a, b)] * fit.noise_factor;
                assert!((fit.covariance[(a, b)] - c).abs() < 1e-9 * (1.0 + c.abs()));
            }
        }
        // and from a start far away it lands on the same point
        let far: Vec<f64> = (0..n).map(|i| 3.0 * (i as f64 - 5.0)).collect();
        let fit2 = map_solve(&far, &vec![0.0; n], &sigmas, &lin).unwrap();
        for i in 0..n {
            assert!((fit2.values[i] - closed[i]).abs() < 1e-8 * (1.0 + closed[i].abs()));
        }
    }

    /// Columns of negligible information (squared prior-scaled norm 1e-22
    /// and 1e-19, beside a zero one) keep only their diagonal in the Gram
    /// matrix; every other entry is that of `S HᵀH S` computed plainly, and
    /// the MAP estimate and covariance of the linear model are its closed
    /// form with all columns (a plain inverse) to 1e-12 relative.
    #[test]
    fn negligible_columns_leave_the_gram_matrix_and_the_estimate_unchanged() {
        let (m, n) = (60, 9);
        let mut h = random_matrix(m, n, 21);
        let sigmas: Vec<f64> = (0..n).map(|i| 0.2 + 0.1 * i as f64).collect();
        // column 1: c² = 1e-22, column 4: 1e-19 (below the floor), column 6: zero
        for (j, c2) in [(1usize, 1e-22f64), (4, 1e-19), (6, 0.0)] {
            let norm = h.column(j).norm() * sigmas[j];
            let f = c2.sqrt() / norm;
            h.column_mut(j).scale_mut(f);
        }
        let a = scaled_gram(&h, &sigmas);
        let s = DMatrix::from_diagonal(&DVector::from_column_slice(&sigmas));
        let plain = &s * h.transpose() * &h * &s;
        for i in 0..n {
            for j in 0..n {
                let negligible = [1, 4, 6].contains(&i) || [1, 4, 6].contains(&j);
                if negligible && i != j {
                    assert_eq!(a[(i, j)], 0.0, "({i}, {j})");
                    // what is left out is at most c ‖J_j‖
                    assert!(plain[(i, j)].abs() < 1e-9 * (1.0 + plain[(j, j)].sqrt()));
                } else {
                    assert!(
                        (a[(i, j)] - plain[(i, j)]).abs() <= 1e-12 * plain[(i, j)].abs().max(1e-30),
                        "({i}, {j}): {} vs {}",
                        a[(i, j)],
                        plain[(i, j)]
                    );
                }
            }
        }
        // the fit against the closed form with every column
        let y = random_matrix(m, 1, 22).column(0).into_owned();
        let lin = |x: &[f64], _: Need| -> Result<(DMatrix<f64>, DVector<f64>)> {
            Ok((h.clone(), &y - &h * DVector::from_column_slice(x)))
        };
        let fit = map_solve(&vec![0.0; n], &vec![0.0; n], &sigmas, &lin).unwrap();
        let pinv = DMatrix::from_diagonal(&DVector::from_iterator(
            n,
            sigmas.iter().map(|s| 1.0 / (s * s)),
        ));
        let inv = (h.transpose() * &h + &pinv).try_inverse().unwrap();
        let closed = &inv * h.transpose() * &y;
        for i in 0..n {
            // a negligible column's own estimate is within c of a prior sigma
            let c = if [1, 4, 6].contains(&i) { 1e3 } else { 1.0 };
            let scale = c * sigmas[i] * (1.0 + closed[i].abs() / sigmas[i]);
            assert!(
                (fit.values[i] - closed[i]).abs() < 1e-12 * scale,
                "{i}: {} vs {}",
                fit.values[i],
                closed[i]
            );
            for k in 0..n {
                let c = inv[(i, k)] * fit.noise_factor;
                // the covariance of a negligible column with another one,
                // O(c) of σ_i σ_k, is left at zero
                let negligible = i != k && ([1, 4, 6].contains(&i) || [1, 4, 6].contains(&k));
                let scale = sigmas[i] * sigmas[k] * if negligible { 1e3 } else { 1.0 };
                assert!(
                    (fit.covariance[(i, k)] - c).abs() < 1e-12 * scale,
                    "cov ({i}, {k}): {} vs {c}",
                    fit.covariance[(i, k)]
                );
            }
        }
    }

    /// On nonlinear models (quadratic terms of 0.2 %, 4 % and 20 % of the
    /// linear ones) the estimate meets the MAP optimality condition
    /// `J(x̂)ᵀ r(x̂) = x̂ / σ²` with `J` at the estimate itself, to the
    /// solver's tolerance (`gᵀ A⁻¹ g` in χ² units, the chord steps' lag
    /// included); the weakly nonlinear one takes chord steps (fewer
    /// Jacobians than residuals).
    #[test]
    fn map_of_a_nonlinear_model_meets_the_optimality_condition() {
        let (m, n) = (60, 10);
        let h = random_matrix(m, n, 21);
        let truth: Vec<f64> = (0..n).map(|i| 0.3 * (i as f64 - 4.5)).collect();
        let noise = random_matrix(m, 1, 22).column(0) * 0.1;
        for c2 in [0.002, 0.04, 0.2] {
            let f = |x: &[f64]| (&h * DVector::from_column_slice(x)).map(|v| v + c2 * v * v);
            let jac = |x: &[f64]| {
                let l = &h * DVector::from_column_slice(x);
                DMatrix::from_fn(m, n, |i, c| h[(i, c)] * (1.0 + 2.0 * c2 * l[i]))
            };
            let y = f(&truth) + &noise;
            let (jacobians, residuals) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
            let lin = |x: &[f64], need: Need| -> Result<(DMatrix<f64>, DVector<f64>)> {
                residuals.set(residuals.get() + 1);
                let jx = match need {
                    Need::JacobianAndResidual => {
                        jacobians.set(jacobians.get() + 1);
                        jac(x)
                    }
                    Need::Residual => DMatrix::zeros(0, 0),
                };
                Ok((jx, &y - f(x)))
            };
            let sigmas = vec![2.0; n];
            let fit = map_solve(&vec![0.0; n], &vec![0.0; n], &sigmas, &lin).unwrap();
            assert_eq!(fit.convergence.stop, crate::identification::Stop::Converged);
            let x = &fit.values;
            let j = jac(x) * 2.0; // prior-scaled
            let z = DVector::from_iterator(n, x.iter().map(|v| v / 2.0));
            let g = j.transpose() * (&y - f(x)) - &z;
            let mut a = j.transpose() * &j;
            for i in 0..n {
                a[(i, i)] += 1.0;
            }
            let chi2 = g.dot(&(a.try_inverse().unwrap() * &g));
            assert!(chi2 < 1e-3, "c2 = {c2}: gᵀA⁻¹g = {chi2:e}");
            if c2 < 0.01 {
                assert!(
                    jacobians.get() < residuals.get(),
                    "c2 = {c2}: {} Jacobians for {} residuals",
                    jacobians.get(),
                    residuals.get()
                );
            }
        }
    }

    /// `B Σ Bᵀ` with `B` from Richardson central differences of the nonlinear
    /// model, at a tilted pose of an actual robot.
    #[test]
    fn predicted_covariance_matches_finite_differences() {
        let m = crate::robot::builtin::load_robot("paper").unwrap();
        let truth = crate::study::simulation::draw_truth(
            &m,
            &crate::study::simulation::TruthSigmas::default(),
            2,
        );
        let geom = Geometry::new(&m, &truth).unwrap();
        let plan = crate::plan::tilted_grid_plan(&m, &[30.0], 2, 300.0, 0.3);
        let ik = crate::ik::closed_form::NominalIk::for_model(&m);
        let c = ik.solve(&m, &plan[1].pose, "p").unwrap();
        let n = m.n_parameters();
        let a = random_matrix(n, n, 9) * 1e-3;
        let cov = &a * a.transpose();
        let got = predicted_pose_covariance(&geom, &c, &cov).unwrap();
        let s = forward_kinematics(&geom, &c, None).unwrap();
        let fd =
            crate::error_model::finite_difference_jacobian(&geom, &s, &c, &s.measurement).unwrap();
        let expected = &fd * &cov * fd.transpose();
        let scale = expected.abs().max();
        for i in 0..6 {
            for j in 0..6 {
                assert!(
                    (got[(i, j)] - expected[(i, j)]).abs() < 1e-6 * scale,
                    "({i},{j}): {} vs {}",
                    got[(i, j)],
                    expected[(i, j)]
                );
            }
        }
        let u = predicted_uncertainty(&geom, &c, &cov).unwrap();
        assert!(
            (u.pos_rms_mm - (expected[(0, 0)] + expected[(1, 1)] + expected[(2, 2)]).sqrt()).abs()
                < 1e-6 * u.pos_rms_mm
        );
        // and stacked over poses, the same figures pose by pose
        let cs: Vec<Vec<f64>> = plan
            .iter()
            .map(|p| ik.solve(&m, &p.pose, &p.id).unwrap())
            .collect();
        let refs: Vec<&[f64]> = cs.iter().map(|c| c.as_slice()).collect();
        let many = predicted_uncertainties(&geom, &refs, &cov).unwrap();
        assert_eq!(many.len(), plan.len());
        for (c, u) in cs.iter().zip(&many) {
            let one = predicted_uncertainty(&geom, c, &cov).unwrap();
            for (a, b) in [
                (u.pos_rms_mm, one.pos_rms_mm),
                (u.ori_rms_deg, one.ori_rms_deg),
                (u.pos_worst_axis_mm, one.pos_worst_axis_mm),
            ] {
                assert!((a - b).abs() < 1e-9 * b, "{a} vs {b}");
            }
        }
    }

    #[test]
    fn a_bad_prior_is_refused() {
        let lin = |_: &[f64], _: Need| -> Result<(DMatrix<f64>, DVector<f64>)> {
            Ok((DMatrix::zeros(2, 2), DVector::zeros(2)))
        };
        assert!(map_solve(&[0.0; 2], &[0.0; 2], &[1.0, 0.0], &lin).is_err());
        assert!(map_solve(&[0.0; 2], &[0.0; 2], &[1.0], &lin).is_err());
    }
}

//! A screen of a serial-arm calibration's residual for the cyclic joint
//! errors it lacks: which joint, at which order (periods per turn), would
//! lower the residual most if it were added to the model.
//!
//! At the estimate, let `r` be the weighted residual (the rows of
//! [`calibrate`]'s fit) and `J` its Jacobian in the estimated parameters
//! (the irreducible source errors and the model's non-geometric terms). A
//! candidate (joint j, order n) has the two columns `b_j sin(n q_j)` and
//! `b_j cos(n q_j)`, `b_j` the residual's derivative in joint j's offset
//! (the columns the term would add to `J`). With `P = I − Q Qᵀ` the
//! projector off the span of `J`, the least-squares fit of `P r` on the
//! projected pair `P C` is the first Gauss-Newton step of the model with
//! the term added and every other parameter refitted: the screen reports
//! the residual it would leave, and the fitted amplitude `|a|` (rad).
//!
//! Candidates are ranked by the position RMS they would leave: the
//! accuracy sought is positional, and the orientation rows alone can be
//! lowered by terms that turn only the target about the last axis (on the
//! UR10, every order of joint 6 between 8 and 21 takes 7 % off the weighted
//! residual and nothing off the positions: the probe's orientation error,
//! not a joint's). On the UR10's 200 training poses the screen puts joint 2
//! at 17 periods per turn first (position RMS 0.3586 → 0.3288 mm; the
//! nonlinear refit with the term gives 0.3288), as on all 1,495.
//!
//! Orders are chosen by the residual of the data given, so a screen on the
//! training poses alone keeps held-out figures honest; a term it points to
//! is then added with `--cyclic J:N` and judged on held-out data.
//!
//! [`calibrate`]: crate::identification::general::calibrate

use nalgebra::{DVector, Matrix2, Vector2};

use crate::error::Result;
use crate::identification::general::{linearise, CalibrateOptions, Calibrated};
use crate::kinematics::nongeometric::{select_terms, Cyclic, Term};
use crate::measurement::kinds::{Measured, Observation};
use crate::robot::Model;

/// One candidate of [`screen_cyclic`].
#[derive(Debug, Clone, PartialEq)]
pub struct CyclicCandidate {
    /// The joint (1-based) and order.
    pub cyclic: Cyclic,
    /// RMS of the weighted residual rows after the linearised refit with the term.
    pub rms_after: f64,
    /// RMS of the position error per measured point after it (mm).
    pub pos_rms_after_mm: f64,
    /// Amplitude of the fitted term, `√(a_sin² + a_cos²)` (rad).
    pub amplitude_rad: f64,
}

/// The screen of one calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct CyclicScreen {
    /// RMS of the weighted residual rows at the estimate.
    pub rms_before: f64,
    /// RMS of the position error per measured point at the estimate (mm).
    pub pos_rms_before_mm: f64,
    /// Every candidate not already in the model, the lowest position RMS
    /// first (ties in joint, then order).
    pub candidates: Vec<CyclicCandidate>,
}

/// Which residual rows are positions (mm), per observation in order.
fn position_rows(obs: &[Observation]) -> (Vec<bool>, usize) {
    let mut rows = Vec::new();
    let mut points = 0;
    for o in obs {
        match &o.measured {
            Measured::Pose(_) => {
                rows.extend([true, true, true, false, false, false]);
                points += 1;
            }
            Measured::Points(p) => {
                rows.extend(std::iter::repeat_n(true, 3 * p.len()));
                points += p.len();
            }
        }
    }
    (rows, points)
}

/// Screens every joint at orders 1..=`max_order` not already modelled
/// (see the module documentation), at the estimate of `calibrated`, fitted
/// to `obs` with `opts`.
///
/// # Errors
/// An order beyond what [`select_terms`] allows, a robot that is not a
/// serial arm, or a pose the estimate cannot predict.
pub fn screen_cyclic(
    model: &Model,
    calibrated: &Calibrated,
    obs: &[Observation],
    opts: &CalibrateOptions,
    max_order: u32,
) -> Result<CyclicScreen> {
    let cal = &calibrated.calibration;
    let has = |c: &Cyclic| {
        cal.terms.iter().any(|t| {
            matches!(*t, Term::CyclicSin { joint, order } if joint + 1 == c.joint && order == c.order)
        })
    };
    let cands: Vec<Cyclic> = (1..=model.n_commands())
        .flat_map(|joint| (1..=max_order).map(move |order| Cyclic { joint, order }))
        .filter(|c| !has(c))
        .collect();
    let mut trial = cal.clone();
    trial.terms.extend(select_terms(model, &[], &cands)?);
    trial.extra.resize(trial.terms.len(), 0.0);
    let n_model = calibrated.estimated.len() + cal.terms.len();
    let extra_cols: Vec<usize> = (0..trial.terms.len()).collect();
    let (r, j) = linearise(
        model,
        &trial,
        obs,
        &calibrated.estimated,
        &extra_cols,
        opts,
        true,
    )?;
    // an orthonormal basis of the model's columns (unit-scaled: the QR
    // then sees mm and rad columns alike)
    let (model_cols, _) = crate::linalg::unit_columns(&j.columns(0, n_model).into_owned());
    let q = model_cols.qr().q();
    let project = |v: &DVector<f64>| -> DVector<f64> { v - &q * (q.tr_mul(v)) };
    let pr = project(&r);
    let (pos_rows, points) = position_rows(obs);
    let pos_rms = |e: &DVector<f64>| {
        let s: f64 = e
            .iter()
            .zip(&pos_rows)
            .filter(|(_, p)| **p)
            .map(|(x, _)| x * x)
            .sum();
        (s / points.max(1) as f64).sqrt()
    };
    let m = r.len().max(1) as f64;
    let mut candidates: Vec<CyclicCandidate> = cands
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let cs = project(&j.column(n_model + 2 * k).into_owned());
            let cc = project(&j.column(n_model + 2 * k + 1).into_owned());
            let g = Matrix2::new(cs.dot(&cs), cs.dot(&cc), cc.dot(&cs), cc.dot(&cc));
            let b = Vector2::new(cs.dot(&pr), cc.dot(&pr));
            // a pair the model's columns already span leaves the residual as it is
            let a = g.try_inverse().map_or(Vector2::zeros(), |gi| gi * b);
            let e = &pr - &cs * a[0] - &cc * a[1];
            CyclicCandidate {
                cyclic: *c,
                rms_after: (e.norm_squared() / m).sqrt(),
                pos_rms_after_mm: pos_rms(&e),
                amplitude_rad: a.norm(),
            }
        })
        .collect();
    candidates.sort_by(|x, y| x.pos_rms_after_mm.total_cmp(&y.pos_rms_after_mm));
    Ok(CyclicScreen {
        rms_before: (r.norm_squared() / m).sqrt(),
        pos_rms_before_mm: pos_rms(&r),
        candidates,
    })
}

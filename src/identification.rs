//! Identification of the irreducible source errors from measured poses
//! (paper eqs. 26-27 and 31-32): the least-squares estimator on the
//! irreducible set, with standard errors and the refusals of data that
//! cannot support it.
//!
//! The pose errors are formed about the current estimate and the commands
//! actually sent: `δP_k = log-error(T_measured,k ; T_model,k)`, and
//! `H` is `B` about the current estimate at those commands (with the model
//! pose as reference, so `J_l⁻¹ = I`), so the same routine serves every
//! measure-identify-compensate loop.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::error_model::{pose_rows, stack};
use crate::formats::MeasurementRow;
use crate::identifiability::{analyse, Identifiability};
use crate::kinematics::{pose_error, Geometry};
use crate::linalg::{col_piv_qr, thin_svd, unit_columns};
use crate::measurement::{average_poses, register};
use crate::plan::excitation_poses;
use crate::robot::Model;
use crate::se3::Pose;

/// One measured pose: the commands sent and the attained pose (mean of repeats).
#[derive(Debug, Clone)]
pub struct MeasuredPose {
    pub id: String,
    pub commands: Vec<f64>,
    pub attained: Pose,
    /// Repeats' pose errors from their mean (mm, rad), for the noise estimate.
    pub repeat_spread: Vec<(f64, f64)>,
}

/// Registers each row, groups repeats (same pose id and commands) and averages on SE(3).
pub fn measured_poses(model: &Model, rows: &[MeasurementRow]) -> Result<Vec<MeasuredPose>> {
    let mut order = Vec::new();
    let mut groups: BTreeMap<&str, (Vec<f64>, Vec<Pose>)> = BTreeMap::new();
    for r in rows {
        let reg = register(&model.points, &r.points, &r.id)?;
        let g = groups.entry(&r.id).or_insert_with(|| {
            order.push(r.id.as_str());
            (r.commands.clone(), Vec::new())
        });
        if g.0
            .iter()
            .zip(&r.commands)
            .any(|(a, b)| (a - b).abs() > 1e-9)
        {
            return Err(Error::Measurement {
                pose: r.id.clone(),
                reason: format!("rep {} was sent other commands than the first rep", r.rep),
            });
        }
        g.1.push(reg.pose);
    }
    Ok(order
        .into_iter()
        .map(|id| {
            let (commands, poses) = &groups[id];
            let mean = average_poses(poses);
            let spread = poses.iter().map(|p| {
                let e = pose_error(p, &mean);
                (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
            });
            MeasuredPose {
                id: id.to_string(),
                commands: commands.clone(),
                attained: mean,
                repeat_spread: if poses.len() > 1 {
                    spread.collect()
                } else {
                    Vec::new()
                },
            }
        })
        .collect())
}

/// `H` and `δP` about `geom` at the measured poses: `δP_k` is the measured
/// pose's error against the model's pose at the same commands.
pub fn jacobian_and_residual(
    geom: &Geometry,
    poses: &[MeasuredPose],
) -> Result<(DMatrix<f64>, DVector<f64>)> {
    let commands: Vec<&[f64]> = poses.iter().map(|p| p.commands.as_slice()).collect();
    let rows = pose_rows(geom, &commands, None)?;
    let mut dp = DVector::zeros(6 * poses.len());
    for (k, (p, r)) in poses.iter().zip(&rows).enumerate() {
        dp.fixed_rows_mut::<6>(6 * k)
            .copy_from(&pose_error(&p.attained, &r.state.measurement));
    }
    Ok((stack(&rows, geom.model.n_parameters()), dp))
}

/// The result of an identification.
#[derive(Debug, Clone)]
pub struct Identification {
    /// All source errors: initial + increment (mm, rad).
    pub values: Vec<f64>,
    /// Standard error of each irreducible parameter.
    pub standard_errors: Vec<Option<f64>>,
    pub identifiability: Identifiability,
    /// RMS of the position (mm) and orientation (rad) residuals after the fit.
    pub residual_rms: (f64, f64),
    /// Warnings (residual far above the repeat noise, naming the worst poses).
    pub warnings: Vec<String>,
}

/// Least squares on the irreducible set, `iterations` Gauss-Newton steps
/// (1 = the paper's linear estimator), about `initial`.
///
/// # Errors
/// [`Error::Identification`] when this data identifies fewer parameters than
/// the robot's excitation plan does, naming those it cannot.
pub fn identify_ls(
    model: &Model,
    poses: &[MeasuredPose],
    initial: &[f64],
    iterations: usize,
) -> Result<Identification> {
    let mut values = initial.to_vec();
    let (reference_rank, n_excitation) = {
        let exc = excitation_poses(model)?;
        let (h, _) = crate::error_model::identification_jacobian(&Geometry::nominal(model), &exc)?;
        (analyse(model, &h), exc.len())
    };
    // The irreducible set is a property of the structure and the poses: decided
    // on the nominal robot at these commands (about an actual robot the
    // structurally zero columns are only nearly zero), then kept for every step.
    let id = {
        let (h0, _) = jacobian_and_residual(&Geometry::nominal(model), poses)?;
        let id = analyse(model, &h0);
        if id.rank < reference_rank.rank || poses.len() * 6 < reference_rank.rank {
            return Err(refusal(
                model,
                &h0,
                (&reference_rank, n_excitation),
                &id,
                poses.len(),
            ));
        }
        id
    };
    let mut last = None;
    for _ in 0..iterations.max(1) {
        let geom = Geometry::new(model, &values)?;
        let (h, dp) = jacobian_and_residual(&geom, poses)?;
        let hi = DMatrix::from_fn(h.nrows(), id.rank, |i, c| h[(i, id.irreducible[c])]);
        let (scaled, scales) = unit_columns(&hi);
        let svd = thin_svd(&scaled);
        let uty = svd.u.transpose() * &dp;
        let y = DVector::from_fn(id.rank, |i, _| uty[i] / svd.s[i]);
        let x_scaled = &svd.v * y;
        for (c, &i) in id.irreducible.iter().enumerate() {
            values[i] += x_scaled[c] / scales[c];
        }
        let resid = &dp - &scaled * &x_scaled;
        last = Some((resid, svd, scales));
    }
    let (resid, svd, scales) = last.expect("at least one iteration");
    let m = resid.len();
    let dof = (m - id.rank).max(1) as f64;
    let sigma2 = resid.norm_squared() / dof;
    let mut standard_errors = vec![None; model.n_parameters()];
    for (c, &i) in id.irreducible.iter().enumerate() {
        let var: f64 = (0..id.rank)
            .map(|k| (svd.v[(c, k)] / svd.s[k]).powi(2))
            .sum::<f64>()
            * sigma2;
        standard_errors[i] = Some(var.sqrt() / scales[c]);
    }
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
    let residual_rms = ((sp / n).sqrt(), (sr / n).sqrt());
    let mut warnings = Vec::new();
    let spreads: Vec<f64> = poses
        .iter()
        .flat_map(|p| p.repeat_spread.iter().map(|s| s.0))
        .collect();
    if !spreads.is_empty() {
        let noise = (spreads.iter().map(|s| s * s).sum::<f64>() / spreads.len() as f64)
            .sqrt()
            .max(1e-6);
        if residual_rms.0 > 10.0 * noise {
            per_pose.sort_by(|a, b| b.0.total_cmp(&a.0));
            let worst: Vec<String> = per_pose
                .iter()
                .take(5)
                .map(|(p, k)| format!("{} ({p:.4} mm)", poses[*k].id))
                .collect();
            warnings.push(format!(
                "position residual RMS {:.4} mm is {:.0}x the repeat noise {noise:.4} mm: unmodelled errors or bad data; worst poses: {}",
                residual_rms.0,
                residual_rms.0 / noise,
                worst.join(", ")
            ));
        }
    }
    Ok(Identification {
        values,
        standard_errors,
        identifiability: id,
        residual_rms,
        warnings,
    })
}

/// The refusal of data that cannot support the identification, naming the
/// parameters it cannot tell apart.
fn refusal(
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
    let lost: Vec<&str> = qr
        .perm
        .iter()
        .zip(&qr.r_diag)
        .filter(|(_, r)| **r / r0 < reference.pivot_strength.last().copied().unwrap_or(1e-7) * 1e-2)
        .map(|(&c, _)| model.parameters[cols[c]].name.as_str())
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

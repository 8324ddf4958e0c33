//! Robust identification: iteratively reweighted MAP that gives gross
//! outliers (a reflector knocked, a wrong pose) no say, and names them.
//!
//! # Method
//! Each pose's residual is measured by its whitened norm `d_k = ‖W_k δP_k‖`
//! (a χ with 6 degrees of freedom for pure tracker noise), normalised by a
//! robust scale `s = median(d) / 2.3126` (2.3126 is the median of χ₆), so
//! that joint noise or a mis-stated tracker sigma does not flag every pose:
//! `u_k = d_k / s`. Weights: first [`HUBER_STEPS`] Huber steps
//! `w = min(1, a/u)`, then a redescending taper that keeps every pose up
//! to `a` = 4.1 (the 99 % point of χ₆) at full weight and goes smoothly to
//! zero at `b = 2a`: `w = (1 − ((u − a)/(b − a))²)²`. Each pose's six rows are
//! multiplied by `√w_k` and MAP is solved again from the last estimate, until
//! the weights settle. A pose with `w < 0.5` is an outlier; with the raw
//! reflector points ([`name_reflectors`]) the reflector farthest from where
//! the identified model puts it is named.

use nalgebra::{DVector, Matrix6, Vector3};
use serde::Serialize;

use super::{
    identify_with, pose_residuals, pose_whitening, Identification, MeasuredPose, Method, Options,
    Reference,
};
use crate::error::{Error, Result};
use crate::kinematics::{forward_kinematics, Geometry};
use crate::measurement::MeasurementRow;
use crate::robot::Model;

/// Median of χ with 6 degrees of freedom.
pub const CHI6_MEDIAN: f64 = 2.3126;
/// Full weight up to this normalised residual (99 % of χ₆).
pub const FULL_WEIGHT: f64 = 4.1;
/// Zero weight from this normalised residual on.
pub const ZERO_WEIGHT: f64 = 8.2;
/// Huber steps before the redescending ones.
pub const HUBER_STEPS: usize = 2;
/// Reweighting steps at most.
pub const MAX_STEPS: usize = 12;

/// One outlying pose.
#[derive(Debug, Clone, Serialize)]
pub struct Outlier {
    /// Id of the outlying pose.
    pub pose: String,
    /// Position and orientation residual against the robust estimate (mm, deg).
    pub residual_mm: f64,
    /// Orientation residual (deg).
    pub residual_deg: f64,
    /// The normalised residual `u` and the final weight.
    pub normalised: f64,
    /// Final weight of the pose in the reweighted fit (0 = left out).
    pub weight: f64,
    /// The reflector (0-based) farthest from the model's prediction, and how far (mm).
    pub reflector: Option<(usize, f64)>,
}

/// A robust identification: the estimate, the outliers and every pose's weight.
#[derive(Debug, Clone)]
pub struct RobustIdentification {
    /// The estimate with the outliers down-weighted.
    pub identification: Identification,
    /// The poses found outlying, worst first.
    pub outliers: Vec<Outlier>,
    /// Final weight of every pose (order of the poses given).
    pub weights: Vec<f64>,
}

fn taper(u: f64) -> f64 {
    if u <= FULL_WEIGHT {
        1.0
    } else if u >= ZERO_WEIGHT {
        0.0
    } else {
        let t = (u - FULL_WEIGHT) / (ZERO_WEIGHT - FULL_WEIGHT);
        (1.0 - t * t).powi(2)
    }
}

fn huber(u: f64) -> f64 {
    if u <= FULL_WEIGHT {
        1.0
    } else {
        FULL_WEIGHT / u
    }
}

/// Whitened per-pose residual norms at `values`.
fn pose_norms(
    model: &Model,
    poses: &[MeasuredPose],
    values: &[f64],
    w: &[Matrix6<f64>],
) -> Result<(Vec<f64>, DVector<f64>)> {
    let dp = pose_residuals(&Geometry::new(model, values)?, poses)?;
    let d = (0..poses.len())
        .map(|k| (w[k] * dp.fixed_rows::<6>(6 * k)).norm())
        .collect();
    Ok((d, dp))
}

/// Robust (reweighted) MAP identification; `opts.method` must be `map`.
///
/// # Errors
/// Another method, or the errors of [`identify_with`].
pub fn identify_robust(
    model: &Model,
    reference: &Reference,
    poses: &[MeasuredPose],
    initial: &[f64],
    opts: &Options,
) -> Result<RobustIdentification> {
    if opts.method != Method::Map {
        return Err(Error::Option {
            option: "robust".into(),
            reason: format!(
                "robust identification reweights the map estimator; '{}' is not map",
                opts.method.name()
            ),
        });
    }
    let mut id = identify_with(model, reference, poses, initial, opts)?;
    let w = pose_whitening(model, poses, opts.tracker_sigma);
    let mut values = id.values.clone();
    let mut weights = vec![1.0; poses.len()];
    let mut fit = None;
    for step in 0..MAX_STEPS {
        let (d, _) = pose_norms(model, poses, &values, &w)?;
        let s = (crate::linalg::median(&d) / CHI6_MEDIAN).max(1e-12);
        let new: Vec<f64> = d
            .iter()
            .map(|dk| {
                let u = dk / s;
                if step < HUBER_STEPS {
                    huber(u)
                } else {
                    taper(u)
                }
            })
            .collect();
        let change = new
            .iter()
            .zip(&weights)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        weights = new;
        if step >= HUBER_STEPS && change < 1e-3 && fit.is_some() {
            break;
        }
        let roots: Vec<f64> = weights.iter().map(|x| x.sqrt()).collect();
        let f = super::map::map_fit(model, poses, &values, &w, &roots)?;
        values = f.values.clone();
        fit = Some(f);
    }
    let (d, dp) = pose_norms(model, poses, &values, &w)?;
    let s = (crate::linalg::median(&d) / CHI6_MEDIAN).max(1e-12);
    let mut outliers: Vec<Outlier> = (0..poses.len())
        .filter(|&k| weights[k] < 0.5)
        .map(|k| Outlier {
            pose: poses[k].id.clone(),
            residual_mm: dp.fixed_rows::<3>(6 * k).norm(),
            residual_deg: dp.fixed_rows::<3>(6 * k + 3).norm().to_degrees(),
            normalised: d[k] / s,
            weight: weights[k],
            reflector: None,
        })
        .collect();
    outliers.sort_by(|a, b| b.normalised.total_cmp(&a.normalised));
    if let Some(f) = fit {
        // the inliers' residual, and the posterior of the reweighted fit
        let kept: Vec<MeasuredPose> = poses
            .iter()
            .zip(&weights)
            .filter(|(_, w)| **w >= 0.5)
            .map(|(p, _)| p.clone())
            .collect();
        let resid = pose_residuals(&Geometry::new(model, &values)?, &kept)?;
        let (rms, warnings) = super::residual_report(&kept, &resid);
        id.residual_rms = rms;
        id.warnings = warnings;
        id.standard_errors = (0..model.n_parameters())
            .map(|i| Some(f.covariance[(i, i)].max(0.0).sqrt()))
            .collect();
        id.flat = super::practical::flat_directions(
            &f.whitened_h,
            &id.identifiability.irreducible,
            &model.prior_sigmas,
            f.noise_factor,
        );
        id.covariance = Some(f.covariance);
        id.values = values;
    }
    if !outliers.is_empty() {
        id.warnings.push(format!(
            "{} of {} poses are outlying and were given (almost) no weight: {}",
            outliers.len(),
            poses.len(),
            outliers
                .iter()
                .map(|o| format!(
                    "{} ({:.4} mm, {:.4} deg)",
                    o.pose, o.residual_mm, o.residual_deg
                ))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Ok(RobustIdentification {
        identification: id,
        outliers,
        weights,
    })
}

/// Names the reflector of each outlier that lies farthest from where the
/// identified model `estimate` puts it (mean of the visits of that pose in
/// `rows`), with the distance (mm).
pub fn name_reflectors(
    model: &Model,
    estimate: &[f64],
    poses: &[MeasuredPose],
    rows: &[MeasurementRow],
    outliers: &mut [Outlier],
) -> Result<()> {
    let geom = Geometry::new(model, estimate)?;
    for o in outliers.iter_mut() {
        let Some(p) = poses.iter().find(|p| p.id == o.pose) else {
            continue;
        };
        let visits: Vec<&MeasurementRow> = rows.iter().filter(|r| r.id == o.pose).collect();
        if visits.is_empty() {
            continue;
        }
        let predicted = forward_kinematics(&geom, &p.commands, None)?.measurement;
        let mut worst = (0, 0.0);
        for (i, point) in model.points.iter().enumerate() {
            let mean: Vector3<f64> = visits
                .iter()
                .filter_map(|r| r.points.get(i))
                .sum::<Vector3<f64>>()
                / visits.len() as f64;
            let e = (mean
                - predicted
                    .transform_point(&nalgebra::Point3::from(*point))
                    .coords)
                .norm();
            if e > worst.1 {
                worst = (i, e);
            }
        }
        o.reflector = Some(worst);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_weights_are_one_for_inliers_and_zero_for_gross_outliers() {
        assert_eq!(taper(2.0), 1.0);
        assert_eq!(taper(FULL_WEIGHT), 1.0);
        assert_eq!(taper(ZERO_WEIGHT), 0.0);
        assert!(taper(6.0) > 0.0 && taper(6.0) < 1.0);
        assert!((huber(2.0 * FULL_WEIGHT) - 0.5).abs() < 1e-15);
    }
}

//! Held-out prediction on measured data: each measured pose predicted from
//! its joint values by a calibration and compared, per pose and in summary.

use nalgebra::Point3;
use serde::Serialize;

use crate::error::Result;
use crate::identification::general::{calibrate, predict_poses, CalibrateOptions, Calibration};
use crate::kinematics::pose_error;
use crate::measurement::kinds::{Measured, Observation};
use crate::robot::Model;

/// The prediction error of one pose.
#[derive(Debug, Clone, Serialize)]
pub struct PosePrediction {
    /// Identifier of the pose.
    pub id: String,
    /// Measured minus predicted position of `{R_m}` (or of the worst point), mm.
    pub dx_mm: f64,
    /// y component of the position error (mm).
    pub dy_mm: f64,
    /// z component of the position error (mm).
    pub dz_mm: f64,
    /// Norm of the position error (mm).
    pub pos_mm: f64,
    /// Orientation error (deg); None for point measurements.
    pub ori_deg: Option<f64>,
}

/// The summary of a prediction (the `--json` of `kinecal predict`).
#[derive(Debug, Clone, Serialize)]
pub struct PredictionSummary {
    /// Number of poses predicted.
    pub poses: usize,
    /// Mean position error (mm).
    pub pos_mean_mm: f64,
    /// RMS position error (mm).
    pub pos_rms_mm: f64,
    /// Largest position error (mm).
    pub pos_max_mm: f64,
    /// Mean orientation error (deg); None for point measurements.
    pub ori_mean_deg: Option<f64>,
    /// RMS orientation error (deg); None for point measurements.
    pub ori_rms_deg: Option<f64>,
    /// Largest orientation error (deg); None for point measurements.
    pub ori_max_deg: Option<f64>,
    /// The worst poses by position error, worst first (at most 5).
    pub worst: Vec<(String, f64)>,
}

/// Predicts every observation with `cal`.
pub fn predict(
    model: &Model,
    cal: &Calibration,
    obs: &[Observation],
) -> Result<Vec<PosePrediction>> {
    let commands: Vec<Vec<f64>> = obs.iter().map(|o| o.commands.clone()).collect();
    let pred = predict_poses(model, cal, &commands)?;
    Ok(obs
        .iter()
        .zip(&pred)
        .map(|(o, m)| match &o.measured {
            Measured::Pose(p) => {
                let e = pose_error(p, m);
                PosePrediction {
                    id: o.id.clone(),
                    dx_mm: e[0],
                    dy_mm: e[1],
                    dz_mm: e[2],
                    pos_mm: e.fixed_rows::<3>(0).norm(),
                    ori_deg: Some(e.fixed_rows::<3>(3).norm().to_degrees()),
                }
            }
            Measured::Points(pts) => {
                // the point with the largest error stands for the pose
                let (mut best, mut d) = (-1.0, nalgebra::Vector3::zeros());
                for (k, p) in pts.iter().enumerate() {
                    let e = p - (m * Point3::from(model.points[k])).coords;
                    if e.norm() > best {
                        best = e.norm();
                        d = e;
                    }
                }
                PosePrediction {
                    id: o.id.clone(),
                    dx_mm: d.x,
                    dy_mm: d.y,
                    dz_mm: d.z,
                    pos_mm: best,
                    ori_deg: None,
                }
            }
        })
        .collect())
}

fn mean_rms_max(v: &[f64]) -> (f64, f64, f64) {
    let n = v.len().max(1) as f64;
    (
        v.iter().sum::<f64>() / n,
        (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
        v.iter().copied().fold(0.0, f64::max),
    )
}

/// Mean, RMS and max of the errors; the worst five poses.
pub fn summarise(p: &[PosePrediction]) -> PredictionSummary {
    let pos: Vec<f64> = p.iter().map(|x| x.pos_mm).collect();
    let ori: Vec<f64> = p.iter().filter_map(|x| x.ori_deg).collect();
    let (pm, pr, px) = mean_rms_max(&pos);
    let o = (!ori.is_empty()).then(|| mean_rms_max(&ori));
    let mut idx: Vec<usize> = (0..p.len()).collect();
    idx.sort_by(|a, b| p[*b].pos_mm.total_cmp(&p[*a].pos_mm).then(a.cmp(b)));
    PredictionSummary {
        poses: p.len(),
        pos_mean_mm: pm,
        pos_rms_mm: pr,
        pos_max_mm: px,
        ori_mean_deg: o.map(|o| o.0),
        ori_rms_deg: o.map(|o| o.1),
        ori_max_deg: o.map(|o| o.2),
        worst: idx
            .iter()
            .take(5)
            .map(|&i| (p[i].id.clone(), p[i].pos_mm))
            .collect(),
    }
}

/// The per-pose CSV of `kinecal predict --out`.
pub fn format_predictions(p: &[PosePrediction]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from("pose,dx_mm,dy_mm,dz_mm,pos_mm,ori_deg\n");
    for x in p {
        let o = x.ori_deg.map(|v| format!("{v:.6}")).unwrap_or_default();
        writeln!(
            s,
            "{},{:.6},{:.6},{:.6},{:.6},{o}",
            x.id, x.dx_mm, x.dy_mm, x.dz_mm, x.pos_mm
        )
        .unwrap();
    }
    s
}

/// `k` indices spread evenly over `0..n`: `round(i (n−1)/(k−1))`, i = 0..k
/// (in integers, `(2 i (n−1) + k−1) div (2 (k−1))`); all of them when k ≥ n.
pub fn even_subset(n: usize, k: usize) -> Vec<usize> {
    if k >= n {
        return (0..n).collect();
    }
    if k <= 1 {
        return vec![0; k.min(n)];
    }
    (0..k)
        .map(|i| (2 * i * (n - 1) + (k - 1)) / (2 * (k - 1)))
        .collect()
}

/// K-fold cross-validation by configuration: fold f holds out the
/// configurations with index ≡ f (mod K) in order of first appearance (the
/// visits `id#2`, `id#3` of a pose are its configuration's: a held-out
/// configuration is never trained on), trains on the rest and predicts the
/// held-out ones; returns the summary of every fold and of all held-out
/// predictions together.
pub fn cross_validate(
    model: &Model,
    obs: &[Observation],
    k: usize,
    opts: &CalibrateOptions,
) -> Result<(Vec<PredictionSummary>, PredictionSummary)> {
    let k = k.max(2);
    let config = configuration_index(obs);
    let n_config = config.iter().max().map_or(0, |c| c + 1);
    if k > n_config {
        return Err(crate::Error::Option {
            option: "cross_validate".into(),
            reason: format!("{k}: more folds than the {n_config} configurations measured"),
        });
    }
    let mut folds = Vec::new();
    let mut all = Vec::new();
    for f in 0..k {
        let part = |held: bool| -> Vec<Observation> {
            obs.iter()
                .zip(&config)
                .filter(|(_, c)| (*c % k == f) == held)
                .map(|(o, _)| o.clone())
                .collect()
        };
        let (train, held) = (part(false), part(true));
        let cal = calibrate(model, &train, opts)?.calibration;
        let p = predict(model, &cal, &held)?;
        folds.push(summarise(&p));
        all.extend(p);
    }
    Ok((folds, summarise(&all)))
}

/// The configuration of each observation (its id before a `#rep` suffix),
/// numbered in order of first appearance.
fn configuration_index(obs: &[Observation]) -> Vec<usize> {
    let mut seen = std::collections::HashMap::new();
    obs.iter()
        .map(|o| {
            let base = o.id.split_once('#').map_or(o.id.as_str(), |(b, _)| b);
            let next = seen.len();
            *seen.entry(base.to_string()).or_insert(next)
        })
        .collect()
}

/// The predicted 1σ uncertainty of the compensated pose at each target: the
/// identified model `values` compensates each target (iterated Eq. (38)),
/// and the posterior covariance `cov` of the source errors is propagated
/// through `B` at those commands (`identification::map::predicted_uncertainty`).
///
/// # Errors
/// A target the identified model cannot reach, named.
pub fn predicted_uncertainty_at(
    model: &Model,
    values: &[f64],
    cov: &nalgebra::DMatrix<f64>,
    targets: &[crate::kinematics::TargetPose],
) -> Result<Vec<(String, crate::identification::map::PoseUncertainty)>> {
    let comp = crate::compensation::Compensator::new(
        model,
        values,
        crate::compensation::CompensationMethod::Iterated,
    )?;
    let geom = crate::kinematics::Geometry::new(model, values)?;
    targets
        .iter()
        .map(|t| {
            let c = comp.compensate(&t.pose, &t.id)?;
            Ok((
                t.id.clone(),
                crate::identification::map::predicted_uncertainty(&geom, &c, cov)?,
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measurement::kinds::Measured;

    /// The visits of a configuration (`id#2`, `id#3`) share its index, so
    /// a fold by configuration never trains on a held-out configuration.
    #[test]
    fn visits_of_a_configuration_share_its_fold() {
        let obs: Vec<Observation> = ["a", "a#2", "b", "c", "b#2", "a#3", "c#2"]
            .iter()
            .map(|id| Observation {
                id: id.to_string(),
                commands: vec![0.0; 6],
                measured: Measured::Pose(crate::se3::Pose::identity()),
                std: None,
            })
            .collect();
        assert_eq!(configuration_index(&obs), vec![0, 0, 1, 2, 1, 0, 2]);
        let model = crate::load_robot("ur10").unwrap();
        let e = cross_validate(&model, &obs, 4, &CalibrateOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("4: more folds than the 3 configurations"), "{e}");
    }
}

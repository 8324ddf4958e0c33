//! Accuracy and repeatability of measured (or simulated) poses against their
//! targets, per layer and over all poses, like the paper's Table 6, with the
//! ISO 9283 pose accuracy (AP) and repeatability (RP).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::kinematics::pose_error;
use crate::kinematics::TargetPose;
use crate::measurement::average_poses;
use crate::measurement::MeasurementRow;
use crate::robot::Model;
use crate::se3::{log_so3, rotation_matrix, Pose, Twist};

/// One pose's result.
#[derive(Debug, Clone)]
pub struct PoseResult {
    /// Identifier of the pose.
    pub id: String,
    /// The target pose of `{R_m}` in `{R_w}`.
    pub target: Pose,
    /// The attained pose (mean of the repeats on SE(3)).
    pub attained: Pose,
    /// `δρ` of the attained pose against the target (mm, rad).
    pub error: Twist,
    /// Distances (mm) and angles (rad) of each repeat from the mean.
    pub spread: Vec<(f64, f64)>,
}

/// Summary statistics of a set of poses.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Stats {
    /// Number of poses.
    pub poses: usize,
    /// Largest position error |dr| (mm).
    pub pos_max_mm: f64,
    /// Mean position error |dr| (mm).
    pub pos_mean_mm: f64,
    /// RMS of the position errors |dr| (mm).
    pub pos_rms_mm: f64,
    /// Largest orientation error |dθ| (deg).
    pub ori_max_deg: f64,
    /// Mean orientation error |dθ| (deg).
    pub ori_mean_deg: f64,
    /// RMS of the orientation errors |dθ| (deg).
    pub ori_rms_deg: f64,
    /// ISO 9283 pose accuracy AP_p: largest distance of a pose's mean from its target (mm).
    pub ap_mm: f64,
    /// ISO 9283 repeatability RP_l = l̄ + 3 S_l, largest over poses (mm); 0 without repeats.
    pub rp_mm: f64,
    /// The orientation analogue (deg): l̄ + 3 S of each repeat's rotation angle
    /// from the mean orientation. (ISO 9283 states RP_a, RP_b, RP_c per axis;
    /// this is their single-angle form.)
    pub rp_deg: f64,
    /// Mean distance of repeats from their mean, l̄, averaged over poses (mm).
    pub lbar_mm: f64,
    /// Mean angle of repeats from their mean (deg).
    pub lbar_deg: f64,
}

/// Per-layer and overall statistics.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// Statistics over all poses.
    pub all: Stats,
    /// Statistics per layer, keyed by the targets' z in `{R_w}` (mm, to 0.1 mm; [`layer_key`]).
    pub layers: BTreeMap<String, Stats>,
    /// Every pose's result, in order (not serialised).
    #[serde(skip)]
    pub poses: Vec<PoseResult>,
}

/// The layer key of a target: its z in `{R_w}`, rounded to 0.1 mm.
pub fn layer_key(target: &Pose) -> String {
    let z = (target.translation.vector.z * 10.0).round() / 10.0 + 0.0;
    format!("{z}")
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (m, sd)
}

/// Statistics over pose results.
pub fn stats(results: &[&PoseResult]) -> Stats {
    let pos: Vec<f64> = results
        .iter()
        .map(|r| r.error.fixed_rows::<3>(0).norm())
        .collect();
    let ori: Vec<f64> = results
        .iter()
        .map(|r| r.error.fixed_rows::<3>(3).norm().to_degrees())
        .collect();
    let n = results.len().max(1) as f64;
    // NaN-propagating: a figure over poses that include a NaN is NaN, never
    // the max of the others (`f64::max` would drop it)
    let max = |v: &[f64]| {
        v.iter().copied().fold(0.0, |a: f64, x| {
            if x.is_nan() || a.is_nan() {
                f64::NAN
            } else {
                a.max(x)
            }
        })
    };
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    let mut rp = (0.0f64, 0.0f64);
    let mut lbar = (0.0, 0.0);
    let mut with_reps = 0usize;
    for r in results.iter().filter(|r| r.spread.len() > 1) {
        let d: Vec<f64> = r.spread.iter().map(|s| s.0).collect();
        let a: Vec<f64> = r.spread.iter().map(|s| s.1.to_degrees()).collect();
        let (md, sd) = mean_sd(&d);
        let (ma, sa) = mean_sd(&a);
        rp = (rp.0.max(md + 3.0 * sd), rp.1.max(ma + 3.0 * sa));
        lbar = (lbar.0 + md, lbar.1 + ma);
        with_reps += 1;
    }
    let k = with_reps.max(1) as f64;
    Stats {
        poses: results.len(),
        pos_max_mm: max(&pos),
        pos_mean_mm: pos.iter().sum::<f64>() / n,
        pos_rms_mm: rms(&pos),
        ori_max_deg: max(&ori),
        ori_mean_deg: ori.iter().sum::<f64>() / n,
        ori_rms_deg: rms(&ori),
        ap_mm: max(&pos),
        rp_mm: rp.0,
        rp_deg: rp.1,
        lbar_mm: lbar.0 / k,
        lbar_deg: lbar.1 / k,
    }
}

/// Summarises pose results per layer and overall.
pub fn summarise(poses: Vec<PoseResult>) -> Evaluation {
    let all = stats(&poses.iter().collect::<Vec<_>>());
    let mut groups: BTreeMap<String, Vec<&PoseResult>> = BTreeMap::new();
    for p in &poses {
        groups.entry(layer_key(&p.target)).or_default().push(p);
    }
    let layers = groups.into_iter().map(|(k, v)| (k, stats(&v))).collect();
    Evaluation { all, layers, poses }
}

/// One pose result from repeated attained poses.
pub fn pose_result(id: &str, target: &Pose, attained: &[Pose]) -> PoseResult {
    let mean = average_poses(attained);
    let spread = if attained.len() > 1 {
        attained
            .iter()
            .map(|p| {
                let d = (p.translation.vector - mean.translation.vector).norm();
                let a = log_so3(&(rotation_matrix(p) * rotation_matrix(&mean).transpose())).norm();
                (d, a)
            })
            .collect()
    } else {
        Vec::new()
    };
    PoseResult {
        id: id.to_string(),
        target: *target,
        attained: mean,
        error: pose_error(&mean, target),
        spread,
    }
}

/// Full pose of every measurement (`how`), repeats grouped by pose and
/// compared with the targets.
pub fn evaluate_measurements(
    model: &Model,
    rows: &[MeasurementRow],
    targets: &[TargetPose],
    how: crate::measurement::FullPose,
) -> Result<Evaluation> {
    let by_id: BTreeMap<&str, &TargetPose> = targets.iter().map(|t| (t.id.as_str(), t)).collect();
    let mut results = Vec::new();
    for p in crate::measurement::measured_poses(model, rows, how)? {
        let t = by_id.get(p.id.as_str()).ok_or_else(|| Error::Measurement {
            pose: p.id.clone(),
            reason: "measured but not among the target poses".into(),
        })?;
        results.push(pose_result(&p.id, &t.pose, &p.repeats));
    }
    Ok(summarise(results))
}

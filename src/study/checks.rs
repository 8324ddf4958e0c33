//! Check sets of the experiment: where a calibration is verified beyond the
//! paper's two layers. Each is a plan of target poses, all reachable by the
//! nominal robot (closed-form IK inside the joint limits):
//! - `paper`: the paper's verification layers z = ±30 (72 poses, Table 6);
//! - `tilt10`, `tilt30`: the same poses with the tool tilted 10° / 30° about
//!   x, -x, y, -y, z, -z in turn;
//! - `wide`: the largest 6 x 6 grid at z = 0 (from ±425 mm down in 25 mm steps)
//!   every pose of which is reachable;
//! - `high`: a 6 x 6 grid on z = ±100 (from ±375 mm down);
//! - `random`: 72 seeded random poses in the task workspace
//!   (500 x 500 x 120 mm) with the tool tilted up to 30° about a random axis.

use nalgebra::Vector3;

use crate::ik::closed_form::NominalIk;
use crate::kinematics::TargetPose;
use crate::linalg::rng::Rng;
use crate::plan::{tilted_grid_plan, verification_plan};
use crate::robot::Model;
use crate::se3::{exp_so3, pose_from_parts, rotation_matrix};

/// A named check set.
#[derive(Debug, Clone)]
pub struct CheckSet {
    /// Name of the set (`paper`, `tilt10`, `tilt30`, `wide`, `high`, `random`).
    pub name: String,
    /// Its target poses, `{R_m}` in `{R_w}`.
    pub plan: Vec<TargetPose>,
    /// The set is the verification plan in force ([`verification_plan`] by
    /// default), which an experiment verifies in every loop anyway.
    pub is_verification_plan: bool,
}

/// Whether the nominal robot reaches every pose of `plan` (with a margin:
/// a grid at the edge of the limits may not be compensable).
fn reachable(model: &Model, ik: &NominalIk, plan: &[TargetPose]) -> bool {
    let (nominal, mut warm) = (crate::kinematics::Geometry::nominal(model), None);
    plan.iter()
        .all(|p| ik.solve_with(&nominal, &p.pose, &p.id, &mut warm).is_ok())
}

/// The largest grid of `layers` from half-side `start` down by 25 mm that is reachable.
fn largest_grid(
    model: &Model,
    ik: &NominalIk,
    layers: &[f64],
    start: f64,
) -> Option<Vec<TargetPose>> {
    let mut half = start;
    while half >= 50.0 {
        let plan = tilted_grid_plan(model, layers, 6, 2.0 * half, 0.0);
        if reachable(model, ik, &plan) {
            return Some(plan);
        }
        half -= 25.0;
    }
    None
}

/// `n` random reachable poses in the task workspace about the reference
/// pose, tilted up to `tilt_max` (rad) about a random axis, seeded.
pub fn random_tilted_poses(model: &Model, n: usize, tilt_max: f64, seed: u64) -> Vec<TargetPose> {
    let ik = NominalIk::for_model(model);
    let reference = model.reference_pose();
    let r0 = rotation_matrix(&reference);
    let mut rng = Rng::new(seed);
    let (nominal, mut warm) = (crate::kinematics::Geometry::nominal(model), None);
    let mut out = Vec::with_capacity(n);
    for _ in 0..50 * n {
        if out.len() == n {
            break;
        }
        let d = Vector3::new(
            250.0 * (2.0 * rng.uniform() - 1.0),
            250.0 * (2.0 * rng.uniform() - 1.0),
            60.0 * (2.0 * rng.uniform() - 1.0),
        );
        let axis = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        let angle = tilt_max * rng.uniform();
        let axis = if axis.norm() > 1e-9 {
            axis.normalize()
        } else {
            Vector3::x()
        };
        let pose = pose_from_parts(
            &(exp_so3(&(axis * angle)) * r0),
            &(reference.translation.vector + d),
        );
        let t = TargetPose {
            id: format!("r{:03}", out.len()),
            pose,
        };
        if ik.solve_with(&nominal, &t.pose, &t.id, &mut warm).is_ok() {
            out.push(t);
        }
    }
    out
}

/// The check sets of `model` (those it can reach; a set with no reachable
/// grid is left out).
pub fn check_sets(model: &Model) -> Vec<CheckSet> {
    let ik = NominalIk::for_model(model);
    let mut out = Vec::new();
    let paper = verification_plan(model);
    if reachable(model, &ik, &paper) {
        out.push(CheckSet {
            name: "paper".into(),
            plan: paper,
            is_verification_plan: true,
        });
    }
    for deg in [10.0f64, 30.0] {
        let plan = tilted_grid_plan(model, &[30.0, -30.0], 6, 500.0, deg.to_radians());
        if reachable(model, &ik, &plan) {
            out.push(CheckSet {
                name: format!("tilt{deg}"),
                plan,
                is_verification_plan: false,
            });
        }
    }
    if let Some(plan) = largest_grid(model, &ik, &[0.0], 425.0) {
        out.push(CheckSet {
            name: "wide".into(),
            plan,
            is_verification_plan: false,
        });
    }
    if let Some(plan) = largest_grid(model, &ik, &[100.0, -100.0], 375.0) {
        out.push(CheckSet {
            name: "high".into(),
            plan,
            is_verification_plan: false,
        });
    }
    let random = random_tilted_poses(model, 72, 30f64.to_radians(), 77);
    if !random.is_empty() {
        out.push(CheckSet {
            name: "random".into(),
            plan: random,
            is_verification_plan: false,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::builtin::load_robot;

    #[test]
    fn the_paper_robot_has_every_check_set_and_they_are_deterministic() {
        let m = load_robot("paper").unwrap();
        let sets = check_sets(&m);
        let names: Vec<&str> = sets.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            ["paper", "tilt10", "tilt30", "wide", "high", "random"]
        );
        for s in &sets {
            assert!(s.plan.len() >= 36, "{}", s.name);
        }
        let again = check_sets(&m);
        for (a, b) in sets.iter().zip(&again) {
            for (p, q) in a.plan.iter().zip(&b.plan) {
                assert_eq!(p.pose, q.pose);
            }
        }
        // the random poses are tilted up to 30°, and some beyond 15°
        let r0 = rotation_matrix(&m.reference_pose());
        let tilts: Vec<f64> = sets[5]
            .plan
            .iter()
            .map(|p| crate::se3::log_so3(&(rotation_matrix(&p.pose) * r0.transpose())).norm())
            .collect();
        assert!(tilts.iter().all(|t| *t <= 30f64.to_radians() + 1e-12));
        assert!(tilts.iter().any(|t| *t > 15f64.to_radians()));
    }
}

//! Measurement plans: grids of target poses over layers of the task
//! workspace, all at the reference orientation (paper Section 5).

use nalgebra::Vector3;

use crate::kinematics::{forward_kinematics, Geometry};
use crate::robot::Model;
use crate::se3::{Pose, Translation3Ext};

/// One target pose of a plan.
#[derive(Debug, Clone)]
pub struct PlanPose {
    /// Identifier naming layer and grid position, e.g. `z+60_x-250_y+150`.
    pub id: String,
    /// Target pose of `{R_m}` in `{R_w}`.
    pub pose: Pose,
}

/// The reference pose of the measurement frame: its pose at the home configuration.
pub fn reference_pose(model: &Model) -> Pose {
    let geom = Geometry::nominal(model);
    forward_kinematics(&geom, &model.home_commands(), None)
        .expect("the home configuration of a validated model closes")
        .measurement
}

/// A `grid x grid` plan of side `size` (mm) on each layer (z offsets, mm),
/// centred on the reference pose, at the reference orientation.
pub fn grid_plan(model: &Model, layers: &[f64], grid: usize, size: f64) -> Vec<PlanPose> {
    let reference = reference_pose(model);
    let mut out = Vec::with_capacity(layers.len() * grid * grid);
    let coord = |i: usize| {
        if grid == 1 {
            0.0
        } else {
            -size / 2.0 + size * i as f64 / (grid - 1) as f64
        }
    };
    for &z in layers {
        for ix in 0..grid {
            for iy in 0..grid {
                let (x, y) = (coord(ix), coord(iy));
                let pose = reference.translated(&Vector3::new(x, y, z));
                out.push(PlanPose {
                    id: format!("z{z:+}_x{x:+}_y{y:+}"),
                    pose,
                });
            }
        }
    }
    out
}

/// The paper's 108 identification poses (layers +60, 0, -60).
pub fn identification_plan(model: &Model) -> Vec<PlanPose> {
    grid_plan(model, &[60.0, 0.0, -60.0], 6, 500.0)
}

/// The paper's 72 verification poses (layers +30, -30).
pub fn verification_plan(model: &Model) -> Vec<PlanPose> {
    grid_plan(model, &[30.0, -30.0], 6, 500.0)
}

/// The poses that excite the source errors for identifiability analysis:
/// for a robot with a platform, the 108-pose identification grid (nominal
/// inverse kinematics); for a serial arm, 108 seeded random configurations
/// within ±40° (or ±40 mm) of home, since a fixed-orientation grid does not
/// move a wrist enough to tell its parameters apart.
pub fn excitation_poses(model: &Model) -> crate::Result<Vec<crate::error_model::PoseCommand>> {
    use crate::error_model::PoseCommand;
    use crate::kinematics::inverse_kinematics;
    let geom = Geometry::nominal(model);
    if model.platform.is_some() {
        identification_plan(model)
            .iter()
            .map(|p| {
                inverse_kinematics(&geom, &p.pose, None, &p.id).map(|(commands, _)| PoseCommand {
                    commands,
                    reference: p.pose,
                })
            })
            .collect()
    } else {
        let mut rng = crate::rng::Rng::new(1);
        (0..108)
            .map(|_| {
                let commands: Vec<f64> = model
                    .actuated_joints()
                    .map(|j| {
                        let span = if j.kind == crate::robot::JointKind::Revolute {
                            0.7
                        } else {
                            40.0
                        };
                        j.home + span * (2.0 * rng.uniform() - 1.0)
                    })
                    .collect();
                let reference = forward_kinematics(&geom, &commands, None)?.measurement;
                Ok(PoseCommand {
                    commands,
                    reference,
                })
            })
            .collect()
    }
}

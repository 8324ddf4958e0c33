//! Measurement plans: grids of target poses over layers of the task
//! workspace, all at the reference orientation (paper Section 5).

use nalgebra::Vector3;

use crate::kinematics::{forward_kinematics, Geometry, TargetPose};
use crate::robot::Model;

/// A `grid x grid` plan of side `size` (mm) on each layer (z offsets, mm),
/// centred on the reference pose, at the reference orientation.
pub fn grid_plan(model: &Model, layers: &[f64], grid: usize, size: f64) -> Vec<TargetPose> {
    tilted_grid_plan(model, layers, grid, size, 0.0)
}

/// [`grid_plan`] with the orientation of pose k tilted by `tilt` (rad) from the
/// reference, about the `{R_w}` axis x, -x, y, -y, z, -z in turn: a plan
/// that also moves a serial arm's wrist (0 = the reference orientation).
pub fn tilted_grid_plan(
    model: &Model,
    layers: &[f64],
    grid: usize,
    size: f64,
    tilt: f64,
) -> Vec<TargetPose> {
    let reference = model.reference_pose();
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
                let axes = [
                    Vector3::x(),
                    -Vector3::x(),
                    Vector3::y(),
                    -Vector3::y(),
                    Vector3::z(),
                    -Vector3::z(),
                ];
                let r = crate::se3::exp_so3(&(axes[out.len() % 6] * tilt))
                    * crate::se3::rotation_matrix(&reference);
                let pose = crate::se3::pose_from_parts(
                    &r,
                    &(reference.translation.vector + Vector3::new(x, y, z)),
                );
                out.push(TargetPose {
                    id: format!("z{z:+}_x{x:+}_y{y:+}"),
                    pose,
                });
            }
        }
    }
    out
}

/// The largest plan kinecal makes (poses): a million toolpath points are a
/// file of about 60 MB; more is a typing mistake, refused before memory runs out.
pub const MAX_PLAN_POSES: usize = 1_000_000;

/// A grid plan as a user asks for it: layers (mm, relative to the reference
/// pose), points per side, side (mm) and tilt (rad). [`GridSpec::plan`]
/// checks it and makes it.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSpec {
    /// Layer heights z (mm) in `{R_w}` relative to the reference pose.
    pub layers: Vec<f64>,
    /// Grid points per side.
    pub grid: usize,
    /// Side of the grid (mm).
    pub size: f64,
    /// Tilt of pose k about x, -x, y, -y, z, -z in turn (rad).
    pub tilt: f64,
}

impl GridSpec {
    /// The plan, after checking the spec.
    ///
    /// # Errors
    /// [`crate::Error::Option`] naming the field: no layer or a repeated
    /// one, a non-finite number, `grid` 0, a non-positive `size` for more
    /// than one point, a tilt of 90° or more, or more than
    /// [`MAX_PLAN_POSES`] poses.
    pub fn plan(&self, model: &Model) -> crate::Result<Vec<TargetPose>> {
        let bad = |option: &str, reason: String| {
            Err(crate::Error::Option {
                option: option.into(),
                reason,
            })
        };
        let mut sorted = self.layers.clone();
        sorted.sort_by(f64::total_cmp);
        if self.layers.is_empty() || sorted.windows(2).any(|w| w[0] == w[1]) {
            return bad("layers", "give at least one layer, each once".into());
        }
        if let Some(z) = self
            .layers
            .iter()
            .find(|z| !(z.is_finite() && z.abs() <= 1e5))
        {
            return bad(
                "layers",
                format!(
                    "{}: a height in mm (|z| <= 1e5)",
                    crate::error::shown_number(*z)
                ),
            );
        }
        if self.grid == 0 {
            return bad("grid", "at least 1 point per side".into());
        }
        let poses = (self.grid as u128).pow(2) * self.layers.len() as u128;
        if poses > MAX_PLAN_POSES as u128 {
            return bad(
                "grid",
                format!(
                    "{} x {} points on {} layers is {poses} poses, more than {MAX_PLAN_POSES}",
                    self.grid,
                    self.grid,
                    self.layers.len()
                ),
            );
        }
        if !(self.size.is_finite() && (0.0..=1e5).contains(&self.size)) {
            return bad(
                "size",
                format!(
                    "{}: a side in mm, 0 to 1e5",
                    crate::error::shown_number(self.size)
                ),
            );
        }
        if self.grid > 1 && self.size <= 0.0 {
            return bad(
                "size",
                format!(
                    "a {} x {} grid needs a positive side (mm)",
                    self.grid, self.grid
                ),
            );
        }
        if !(self.tilt.is_finite() && self.tilt.abs() < std::f64::consts::FRAC_PI_2) {
            return bad(
                "tilt",
                format!("{:.4} deg: less than 90 deg", self.tilt.to_degrees()),
            );
        }
        Ok(tilted_grid_plan(
            model,
            &self.layers,
            self.grid,
            self.size,
            self.tilt,
        ))
    }
}

/// A polishing toolpath: a boustrophedon raster of `rows` lines of `per_row`
/// poses, `step` (mm) apart along x and `row_gap` (mm) between lines,
/// centred on the reference pose `z` (mm) above it, the tool tilted by
/// `tilt` (rad) about y. Consecutive poses are a step apart, as a
/// controller streams them (the workload of toolpath compensation).
pub fn raster_toolpath(
    model: &Model,
    rows: usize,
    per_row: usize,
    step: f64,
    row_gap: f64,
    z: f64,
    tilt: f64,
) -> Vec<TargetPose> {
    let reference = model.reference_pose();
    let r = crate::se3::exp_so3(&(Vector3::y() * tilt)) * crate::se3::rotation_matrix(&reference);
    let (w, h) = (
        step * per_row.saturating_sub(1) as f64,
        row_gap * rows.saturating_sub(1) as f64,
    );
    (0..rows * per_row)
        .map(|k| {
            let (row, i) = (k / per_row, k % per_row);
            let i = if row % 2 == 0 { i } else { per_row - 1 - i };
            let offset = Vector3::new(step * i as f64 - w / 2.0, row_gap * row as f64 - h / 2.0, z);
            TargetPose {
                id: format!("t{k:07}"),
                pose: crate::se3::pose_from_parts(&r, &(reference.translation.vector + offset)),
            }
        })
        .collect()
}

/// The paper's 108 identification poses (layers +60, 0, -60).
pub fn identification_plan(model: &Model) -> Vec<TargetPose> {
    grid_plan(model, &[60.0, 0.0, -60.0], 6, 500.0)
}

/// The paper's 72 verification poses (layers +30, -30).
pub fn verification_plan(model: &Model) -> Vec<TargetPose> {
    grid_plan(model, &[30.0, -30.0], 6, 500.0)
}

/// The poses that excite the source errors, for the identifiability a data
/// set is measured against: for a robot with a platform, the 108-pose
/// identification grid (nominal inverse kinematics); for a serial arm, or a
/// hybrid robot that cannot reach that grid, 108 seeded random configurations
/// about home that its forward kinematics accepts (±40° / ±40 mm for a serial
/// arm, ±8° / ±20 mm for a hybrid one), since a fixed-orientation grid does
/// not move a wrist enough to tell its parameters apart.
pub fn excitation_poses(model: &Model) -> crate::Result<Vec<crate::error_model::PoseCommand>> {
    use crate::error_model::PoseCommand;
    let geom = Geometry::nominal(model);
    if model.platform.is_some() {
        let ik = crate::ik::closed_form::NominalIk::for_model(model);
        let plan = identification_plan(model);
        let grid: crate::Result<Vec<PoseCommand>> = ik.solve_all(model, &plan).map(|rows| {
            rows.into_iter()
                .zip(&plan)
                .map(|(r, p)| PoseCommand {
                    commands: r.commands,
                    reference: p.pose,
                })
                .collect()
        });
        if grid.is_ok() {
            return grid;
        }
    }
    let (rev, pri) = if model.platform.is_some() {
        (0.14, 20.0)
    } else {
        (0.7, 40.0)
    };
    let mut rng = crate::linalg::rng::Rng::new(1);
    let mut out = Vec::with_capacity(108);
    for _ in 0..20 * 108 {
        let commands: Vec<f64> = model
            .actuated_joints()
            .map(|j| {
                let span = if j.kind == crate::robot::JointKind::Revolute {
                    rev
                } else {
                    pri
                };
                j.home + span * (2.0 * rng.uniform() - 1.0)
            })
            .collect();
        if let Ok(s) = forward_kinematics(&geom, &commands, None) {
            out.push(PoseCommand {
                commands,
                reference: s.measurement,
            });
            if out.len() == 108 {
                return Ok(out);
            }
        }
    }
    Err(crate::Error::Identification {
        reason: format!(
            "could not find 108 reachable configurations about home ({} found)",
            out.len()
        ),
    })
}

//! Measured data of every kind a tracker gives, in one type: a 6-D probe
//! pose, or 1+ reflector points (position only, three rows per point), each
//! with optional per-axis standard deviations.

use nalgebra::Vector3;

use crate::se3::Pose;

/// What was measured at one configuration.
#[derive(Debug, Clone)]
pub enum Measured {
    /// The pose of `{R_m}` in `{R_w}`.
    Pose(Pose),
    /// Reflector points in `{R_w}` (mm), in the order of the model's points.
    Points(Vec<Vector3<f64>>),
}

/// One measured configuration.
#[derive(Debug, Clone)]
pub struct Observation {
    /// Identifier of the pose, as in the measurement file.
    pub id: String,
    /// The commands sent (mm, rad), command order.
    pub commands: Vec<f64>,
    /// What the tracker measured at these commands.
    pub measured: Measured,
    /// Per-row standard deviations (pose: x y z mm, rx ry rz rad; points:
    /// x y z mm per point), when the file gives them.
    pub std: Option<Vec<f64>>,
}

impl Observation {
    /// Number of residual rows.
    pub fn rows(&self) -> usize {
        match &self.measured {
            Measured::Pose(_) => 6,
            Measured::Points(p) => 3 * p.len(),
        }
    }

    /// The same configuration measured by one point: the origin of `{R_m}`
    /// of a pose (drops the orientation); points are kept.
    pub fn position_only(&self) -> Observation {
        match &self.measured {
            Measured::Pose(p) => Observation {
                id: self.id.clone(),
                commands: self.commands.clone(),
                measured: Measured::Points(vec![p.translation.vector]),
                std: self.std.as_ref().map(|s| s[..3].to_vec()),
            },
            Measured::Points(_) => self.clone(),
        }
    }
}

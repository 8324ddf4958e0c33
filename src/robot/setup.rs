//! What a robot description says about its calibration beyond the chain:
//! which kind of measurement it expects, whether the tracker-to-base and
//! flange-to-target transforms are known or to be estimated, and the link
//! masses the joint-compliance model needs.

use nalgebra::Vector3;

/// The kind of tracker measurement a robot expects in `measurements.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementKind {
    /// Three or more reflector points per pose, registered into a full pose
    /// (columns `m1x_mm … mNz_mm`).
    Points,
    /// One or two reflector points per pose, position-only identification
    /// with three rows per point (columns `m1x_mm … m2z_mm`).
    Position,
    /// A 6-D probe pose per pose (columns `x_mm,y_mm,z_mm,qw,qx,qy,qz`).
    Pose,
}

impl MeasurementKind {
    /// The name used in descriptions (`points`, `position`, `pose`).
    pub fn name(self) -> &'static str {
        match self {
            MeasurementKind::Points => "points",
            MeasurementKind::Position => "position",
            MeasurementKind::Pose => "pose",
        }
    }

    /// Parses a description's `measurement.kind`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "points" => Some(MeasurementKind::Points),
            "position" | "point" => Some(MeasurementKind::Position),
            "pose" | "6d" => Some(MeasurementKind::Pose),
            _ => None,
        }
    }

    /// The kind a tool with `n` reflector points measures.
    pub fn for_points(n: usize) -> Self {
        if n >= 3 {
            MeasurementKind::Points
        } else {
            MeasurementKind::Position
        }
    }
}

/// Mass and centre of mass of the body carried by one actuated joint.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkMass {
    /// kg.
    pub mass: f64,
    /// Centre of mass in the frame after the joint's displacement (mm).
    pub com: Vector3<f64>,
}

/// The calibration setup of a robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// The kind of tracker measurement the robot expects.
    pub kind: MeasurementKind,
    /// The tracker-to-base transform `base_in_world` is a guess to be estimated.
    pub estimate_base: bool,
    /// The flange-to-target transform (`tool_in_measurement`) is a guess to be estimated.
    pub estimate_tool: bool,
    /// One entry per joint of the main limb when the description gives masses.
    pub links: Vec<LinkMass>,
    /// Gravity in `{R_0}` (m/s²).
    pub gravity: Vector3<f64>,
    /// Built from a D-H table or a URDF (a serial arm calibrated by
    /// `identification::general`).
    pub serial: bool,
}

impl Setup {
    /// Today's descriptions: everything known, the kind from the point count.
    pub fn for_points(n: usize) -> Self {
        Setup {
            kind: MeasurementKind::for_points(n),
            estimate_base: false,
            estimate_tool: false,
            links: Vec::new(),
            gravity: Vector3::new(0.0, 0.0, -9.81),
            serial: false,
        }
    }
}

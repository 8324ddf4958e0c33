//! The robot as data: the serde schema of a robot description (TOML) and its
//! validation into a [`Model`].
//!
//! A description draws the robot at one **reference configuration** (every
//! joint at its `home` value), all frames in the base frame `{R_0}`:
//! - each joint gives its joint frame (`z` along the joint axis) as placed
//!   *before its own displacement*: a prismatic joint's frame sits where the
//!   slider is at zero stroke, and the link after it at `home` along `z`;
//! - each limb gives its `end` frame (frame n+1);
//! - a limb with `closes_on_platform = true` ends on the platform, the frame
//!   after joint `platform.after_joint` of limb `platform.limb` (the main
//!   limb); the end frame coincides with a platform-fixed frame;
//! - the main limb (the one that carries the tool) is the platform limb for a
//!   hybrid robot, else the only limb; its `end` frame is the tool frame.
//!
//! Units in files: mm for lengths, degrees for revolute home values and limits.

use std::collections::HashSet;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::{Joint, JointKind, Limb, Model, Platform};
use crate::error::{Error, Result};
use crate::se3::{pose_from_parts, Pose};

/// A frame: origin and the x and z axes (y = z × x), in `{R_0}` unless said.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FrameDesc {
    /// Origin of the frame (mm).
    pub origin: [f64; 3],
    /// Unit x axis.
    pub x: [f64; 3],
    /// Unit z axis, orthogonal to x (the joint axis for a joint frame).
    pub z: [f64; 3],
}

/// One joint of a limb.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointDesc {
    /// Joint name, unique in its limb (1-32 letters, digits or '_'); part of parameter and command-column names.
    pub name: String,
    /// `"revolute"` or `"prismatic"`.
    pub kind: String,
    /// Driven by the controller (a command and an offset) or passive (decided by the closure).
    pub actuated: bool,
    /// Joint value at the reference configuration (mm or deg).
    #[serde(default)]
    pub home: f64,
    /// Optional `[min, max]` of the joint value (mm or deg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits: Option<[f64; 2]>,
    /// The joint frame at the reference configuration, before the joint's own displacement (`z` along the axis), in `{R_0}`.
    pub frame: FrameDesc,
}

/// One limb: a chain of joints from the base.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LimbDesc {
    /// Limb name, unique in the robot (1-32 letters, digits or '_').
    pub name: String,
    /// Whether the limb's end frame closes on the platform (a parallel limb; default false).
    #[serde(default)]
    pub closes_on_platform: bool,
    /// The joints, from the base outward.
    pub joints: Vec<JointDesc>,
    /// The end frame (frame n+1) in `{R_0}`; the tool frame `{R_t}` for the main limb.
    pub end: FrameDesc,
}

/// Where the platform of a hybrid robot is.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlatformDesc {
    /// Name of the main limb, the one that carries the platform.
    pub limb: String,
    /// Name of the joint of that limb after which the platform frame sits.
    pub after_joint: String,
}

/// The measurement frame and the reference points of the measurement tool.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MeasurementDesc {
    /// The measurement frame `{R_m}` in the tool frame.
    pub in_tool: FrameDesc,
    /// Reference points (tracker reflectors) in `{R_m}`, mm.
    pub points: Vec<[f64; 3]>,
}

/// A whole robot description.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Description {
    /// Robot name (1-64 characters), written into parameter files.
    pub name: String,
    /// One line on what the robot is (optional).
    #[serde(default)]
    pub summary: String,
    /// The base frame `{R_0}` in the workpiece frame `{R_w}`.
    pub base_in_world: FrameDesc,
    /// Where the platform of a hybrid robot is; None for a serial robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub platform: Option<PlatformDesc>,
    /// The measurement frame `{R_m}` and the tracker reflectors.
    pub measurement: MeasurementDesc,
    /// Prior sizes of the source errors (`robot::priors`); defaults when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub priors: Option<super::priors::PriorsDesc>,
    /// The limbs; the main one carries the platform (hybrid) or is the only one (serial).
    pub limbs: Vec<LimbDesc>,
}

/// What a limb or joint name may be: it becomes part of parameter names and
/// CSV column names.
const NAME_RULE: &str = "names are 1-32 characters of letters, digits and '_'";

/// [`NAME_RULE`] for the other description formats.
pub(crate) fn is_name_pub(s: &str) -> bool {
    is_name(s)
}

fn is_name(s: &str) -> bool {
    !s.is_empty() && s.len() <= 32 && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Names a command column `{name}_{mm|deg}` may not take: the stems of the
/// other columns of the data files (`pose`, `rep`, the pose columns, their
/// standard deviations `std_x`…`std_rz`, the reflector columns `m<k>x` and
/// their standard deviations `m<k>x_std`).
fn is_reserved_column_stem(name: &str) -> bool {
    const FIXED: [&str; 18] = [
        "pose", "rep", "x", "y", "z", "rx", "ry", "rz", "qw", "qx", "qy", "qz", "std_x", "std_y",
        "std_z", "std_rx", "std_ry", "std_rz",
    ];
    if FIXED.contains(&name) {
        return true;
    }
    let b = name.strip_suffix("_std").unwrap_or(name).as_bytes();
    b.len() >= 3
        && b[0] == b'm'
        && matches!(b[b.len() - 1], b'x' | b'y' | b'z')
        && b[1..b.len() - 1].iter().all(u8::is_ascii_digit)
}

/// The checks of the command columns every description format makes: an
/// actuated joint's name is unique across the robot (it names a command
/// column) and is not the stem of a data column ([`is_reserved_column_stem`]).
/// `actuated` holds each actuated joint's field (as its format names it,
/// e.g. `joints[4] (wrist_1)`) and name, in command order.
pub(crate) fn check_command_names(actuated: &[(String, &str)]) -> Result<()> {
    for (k, (field, name)) in actuated.iter().enumerate() {
        if let Some((first, _)) = actuated[..k].iter().find(|(_, n)| n == name) {
            return Err(Error::description(
                format!("{field}.name"),
                format!("'{name}' is also the name of {first}: actuated joints name the command columns, their names must be unique across the robot"),
            ));
        }
        if is_reserved_column_stem(name) {
            return Err(Error::description(
                format!("{field}.name"),
                "an actuated joint names a command column, and this name is one of the data columns (pose, rep, x/y/z, rx/ry/rz, qw/qx/qy/qz, std_x…std_rz, m<k>x/y/z, m<k>x_std…)",
            ));
        }
    }
    Ok(())
}

/// A joint's `[min, max]` as its file writes it (in `unit`): both finite,
/// min < max. `field` names the joint's limits as its format does.
pub(crate) fn check_limits(field: &str, [lo, hi]: [f64; 2], unit: &str) -> Result<()> {
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(Error::description(
            field,
            format!("[{lo}, {hi}] {unit}: need finite min < max"),
        ));
    }
    Ok(())
}

/// A joint's `home` within its checked `[min, max]` ([`check_limits`]), both
/// in `unit`: the reference configuration every plan starts from must be
/// reachable. `field` names the joint.
pub(crate) fn check_home(field: &str, home: f64, [lo, hi]: [f64; 2], unit: &str) -> Result<()> {
    if home < lo || home > hi {
        return Err(Error::description(
            format!("{field}.home"),
            format!("home {home} {unit} lies outside the limits [{lo}, {hi}] {unit}"),
        ));
    }
    Ok(())
}

/// Reflectors closer than this (mm) are one point.
const COINCIDENT_MM: f64 = 1e-3;
/// Reflectors whose spread across their best line is below this fraction of
/// their spread along it are collinear: the rotation about that line is not
/// measured.
const COLLINEAR_RATIO: f64 = 1e-3;

/// No two reflectors of a layout coincide; `field` names the layout.
/// Lengths of a description are mm: vectors `v` not all zero but all
/// below 1 mm (a tool offset of 0.107, reflectors 0.1 apart) are metres.
pub(crate) fn check_lengths_in_mm(v: &[Vector3<f64>], field: &str) -> Result<()> {
    let largest = v.iter().map(|x| x.amax()).fold(0.0, f64::max);
    if largest > 0.0 && largest < 1.0 {
        return Err(Error::description(
            field,
            format!(
                "the largest length is {largest} mm: lengths here are mm, these look like metres"
            ),
        ));
    }
    Ok(())
}

pub(crate) fn check_distinct_reflectors(points: &[Vector3<f64>], field: &str) -> Result<()> {
    check_lengths_in_mm(points, field)?;
    for (i, a) in points.iter().enumerate() {
        for (j, b) in points.iter().enumerate().skip(i + 1) {
            if (a - b).norm() < COINCIDENT_MM {
                return Err(Error::description(
                    field,
                    format!("reflectors {} and {} coincide", i + 1, j + 1),
                ));
            }
        }
    }
    Ok(())
}

/// The reflector layout must define a full pose: at least three points,
/// no two coincident, not all on one line; `field` names the layout.
pub(crate) fn check_reflector_layout(points: &[Vector3<f64>], field: &str) -> Result<()> {
    if points.len() < 3 {
        return Err(Error::description(
            field,
            format!(
                "{} reflector(s): a full pose needs at least three, not on one line",
                points.len()
            ),
        ));
    }
    check_distinct_reflectors(points, field)?;
    let e = crate::linalg::principal_spreads(points);
    if e[1] < COLLINEAR_RATIO * e[0] {
        return Err(Error::description(
            field,
            "the reflectors lie on one line: the rotation about it cannot be measured",
        ));
    }
    Ok(())
}

/// The largest coordinate (mm) a described frame, or a tracker position
/// read from an export, may have: 100 m; beyond is a unit mistake.
pub(crate) const MAX_EXTENT_MM: f64 = 1e5;

/// Tolerance on orthonormality of a described frame.
const ORTHO_TOL: f64 = 1e-9;

impl FrameDesc {
    /// The frame as a pose, refusing axes that are not orthonormal.
    pub fn to_pose(&self, field: &str) -> Result<Pose> {
        let finite = self
            .origin
            .iter()
            .chain(&self.x)
            .chain(&self.z)
            .all(|v| v.is_finite());
        if !finite {
            return Err(Error::description(field, "non-finite number"));
        }
        if let Some(v) = self.origin.iter().find(|v| v.abs() > MAX_EXTENT_MM) {
            return Err(Error::description(
                format!("{field}.origin"),
                format!(
                    "{} mm: beyond 1e5 mm (100 m); a unit mistake?",
                    crate::error::shown_number(*v)
                ),
            ));
        }
        let x = Vector3::from(self.x);
        let z = Vector3::from(self.z);
        for (axis, v) in [("x", &x), ("z", &z)] {
            if (v.norm() - 1.0).abs() > ORTHO_TOL {
                return Err(Error::description(
                    format!("{field}.{axis}"),
                    format!("axis is not a unit vector (norm {:.12})", v.norm()),
                ));
            }
        }
        if x.dot(&z).abs() > ORTHO_TOL {
            return Err(Error::description(
                field,
                format!(
                    "x and z are not orthogonal (x·z = {:.3e}): not a rotation",
                    x.dot(&z)
                ),
            ));
        }
        let y = z.cross(&x);
        let r = Matrix3::from_columns(&[x, y, z]);
        Ok(pose_from_parts(&r, &Vector3::from(self.origin)))
    }

    /// The description of a pose.
    pub fn from_pose(g: &Pose) -> Self {
        let r = crate::se3::rotation_matrix(g);
        let t = g.translation.vector;
        FrameDesc {
            origin: [t.x, t.y, t.z],
            x: [r[(0, 0)], r[(1, 0)], r[(2, 0)]],
            z: [r[(0, 2)], r[(1, 2)], r[(2, 2)]],
        }
    }
}

impl Description {
    /// Parses a TOML description; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| Error::Toml {
            file: file.to_string(),
            reason: e.to_string(),
        })
    }

    /// The description as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a description always serialises")
    }

    /// Validates the description and builds the constant [`Model`].
    pub fn build(&self) -> Result<Model> {
        if self.name.is_empty()
            || self.name.chars().count() > 64
            || self.name.chars().any(char::is_control)
        {
            return Err(Error::description(
                "name",
                "1-64 characters, no control characters",
            ));
        }
        if self.limbs.is_empty() {
            return Err(Error::description(
                "limbs",
                "a robot needs at least one limb",
            ));
        }
        let mut names = HashSet::new();
        let mut limbs = Vec::with_capacity(self.limbs.len());
        for (li, ld) in self.limbs.iter().enumerate() {
            let field = format!("limbs[{li}] ({})", ld.name);
            if !is_name(&ld.name) {
                return Err(Error::description(format!("{field}.name"), NAME_RULE));
            }
            if !names.insert(ld.name.clone()) {
                return Err(Error::description(
                    format!("{field}.name"),
                    "duplicate limb name",
                ));
            }
            limbs.push(build_limb(ld, &field)?);
        }
        let base_in_world = self.base_in_world.to_pose("base_in_world")?;
        let tool_in_measurement = self
            .measurement
            .in_tool
            .to_pose("measurement.in_tool")?
            .inverse();
        let points: Vec<Vector3<f64>> = self
            .measurement
            .points
            .iter()
            .map(|p| Vector3::from(*p))
            .collect();
        if points.iter().any(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(Error::description(
                "measurement.points",
                "non-finite coordinate",
            ));
        }
        check_reflector_layout(&points, "measurement.points")?;
        let (main, platform) = match &self.platform {
            None => {
                if limbs.len() != 1 {
                    return Err(Error::description(
                        "platform",
                        "a robot with several limbs needs a [platform]",
                    ));
                }
                (0, None)
            }
            Some(p) => {
                let main = self
                    .limbs
                    .iter()
                    .position(|l| l.name == p.limb)
                    .ok_or_else(|| {
                        Error::description("platform.limb", format!("no limb named '{}'", p.limb))
                    })?;
                let joint = limbs[main]
                    .joints
                    .iter()
                    .position(|j| j.name == p.after_joint)
                    .ok_or_else(|| {
                        Error::description(
                            "platform.after_joint",
                            format!("limb '{}' has no joint '{}'", p.limb, p.after_joint),
                        )
                    })?;
                (main, Some(Platform { joint: joint + 1 }))
            }
        };
        for (li, l) in limbs.iter().enumerate() {
            if li == main && l.closes_on_platform {
                return Err(Error::description(
                    format!("limbs[{li}] ({}).closes_on_platform", l.name),
                    "the main limb carries the platform; it cannot close on it",
                ));
            }
            if li != main && !l.closes_on_platform {
                return Err(Error::description(
                    format!("limbs[{li}] ({}).closes_on_platform", l.name),
                    "every limb but the main one must close on the platform",
                ));
            }
        }
        let actuated: Vec<(String, &str)> = self
            .limbs
            .iter()
            .enumerate()
            .flat_map(|(li, ld)| {
                ld.joints
                    .iter()
                    .enumerate()
                    .filter(|(_, jd)| jd.actuated)
                    .map(move |(ji, jd)| {
                        (
                            format!("limbs[{li}] ({}).joints[{ji}] ({})", ld.name, jd.name),
                            jd.name.as_str(),
                        )
                    })
            })
            .collect();
        check_command_names(&actuated)?;
        let mut model = Model::assemble(
            self.name.clone(),
            base_in_world,
            tool_in_measurement,
            points,
            limbs,
            main,
            platform,
        )?;
        if let Some(p) = &self.priors {
            model.prior_sigmas = p.sigmas(&model)?;
        }
        Ok(model)
    }
}

fn build_limb(ld: &LimbDesc, field: &str) -> Result<Limb> {
    if ld.joints.is_empty() {
        return Err(Error::description(
            format!("{field}.joints"),
            "a limb needs at least one joint",
        ));
    }
    let mut joints = Vec::with_capacity(ld.joints.len());
    let mut transforms = Vec::with_capacity(ld.joints.len() + 1);
    // pose of the previous joint frame after its home displacement
    let mut prev = Pose::identity();
    for (ji, jd) in ld.joints.iter().enumerate() {
        let jf = format!("{field}.joints[{ji}] ({})", jd.name);
        if !is_name(&jd.name) {
            return Err(Error::description(format!("{jf}.name"), NAME_RULE));
        }
        if let Some(first) = ld.joints[..ji].iter().position(|j| j.name == jd.name) {
            return Err(Error::description(
                format!("{jf}.name"),
                format!(
                    "'{}' is also the name of {field}.joints[{first}] ({}): joint names must be unique in the limb",
                    jd.name, jd.name
                ),
            ));
        }
        let kind = match jd.kind.as_str() {
            "revolute" => JointKind::Revolute,
            "prismatic" => JointKind::Prismatic,
            other => {
                return Err(Error::description(
                    format!("{jf}.kind"),
                    format!("'{other}' is not a joint kind (revolute, prismatic)"),
                ))
            }
        };
        let frame = jd.frame.to_pose(&format!("{jf}.frame"))?;
        let to_internal = |v: f64| {
            if kind == JointKind::Revolute {
                v.to_radians()
            } else {
                v
            }
        };
        if !jd.home.is_finite() {
            return Err(Error::description(format!("{jf}.home"), "non-finite"));
        }
        let home = to_internal(jd.home);
        let unit = if kind == JointKind::Revolute {
            "deg"
        } else {
            "mm"
        };
        let limits = match jd.limits {
            None => None,
            Some(l) => {
                check_limits(&format!("{jf}.limits"), l, unit)?;
                check_home(&jf, jd.home, l, unit)?;
                Some((to_internal(l[0]), to_internal(l[1])))
            }
        };
        transforms.push(prev.inverse() * frame);
        let joint = Joint {
            name: jd.name.clone(),
            kind,
            actuated: jd.actuated,
            home,
            limits,
        };
        prev = frame * joint.displacement(home);
        joints.push(joint);
    }
    let end = ld.end.to_pose(&format!("{field}.end"))?;
    transforms.push(prev.inverse() * end);
    Ok(Limb {
        name: ld.name.clone(),
        joints,
        transforms,
        closes_on_platform: ld.closes_on_platform,
        attach: Pose::identity(),
    })
}

#[cfg(test)]
mod tests {
    use super::super::builtin::builtin_description;

    #[test]
    fn joint_checks_name_both_joints_the_home_and_the_std_columns() {
        let mut d = builtin_description("6r").unwrap();
        let first = d.limbs[0].joints[0].name.clone();
        d.limbs[0].joints[3].name = first.clone();
        let e = d.build().unwrap_err().to_string();
        assert!(
            e.contains(&format!("joints[3] ({first}).name"))
                && e.contains(&format!("joints[0] ({first})")),
            "{e}"
        );
        // a joint std_rx gave a command column std_rx_deg, a measurement std column
        for name in ["std_rx", "std_z", "m3y_std"] {
            let mut d = builtin_description("6r").unwrap();
            d.limbs[0].joints[1].name = name.into();
            let e = d.build().unwrap_err().to_string();
            assert!(e.contains("data columns"), "{name}: {e}");
        }
        let mut d = builtin_description("6r").unwrap();
        let j = &mut d.limbs[0].joints[2];
        j.limits = Some([-10.0, 10.0]);
        j.home = 11.0;
        let e = d.build().unwrap_err().to_string();
        assert!(
            e.contains(".home") && e.contains("home 11") && e.contains("[-10, 10]"),
            "{e}"
        );
    }
}

//! Serial arms from a Denavit-Hartenberg table, standard or modified (Craig).
//!
//! # File format (TOML, recognised by its `convention` key)
//! ```toml
//! name = "ur10"
//! summary = "free text"
//! convention = "standard"        # or "modified" (Craig)
//! gravity = [0.0, 0.0, -9.81]    # optional, in the base frame, m/s²
//!
//! [base]                         # the robot base {R_0} in the tracker frame {R_w}
//! origin = [0.0, 0.0, 0.0]       # mm
//! rpy_deg = [0.0, 0.0, 0.0]      # URDF roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)
//! estimate = true                # a guess: `identify` estimates it from the data
//!
//! [tool]                         # the measurement frame {R_m} (probe, reflector) in the flange frame
//! origin = [0.0, 0.0, 93.0]
//! rpy_deg = [0.0, 0.0, -90.0]
//! estimate = true
//!
//! [measurement]
//! kind = "pose"                  # "pose" (6-D probe), "position" (1-2 points), "points" (3+)
//! points = []                    # reflector points in {R_m}, mm (position: 1-2, points: 3+)
//!
//! [[joints]]                     # one per joint, base to flange
//! name = "shoulder_pan"
//! theta = 0.0                    # deg, constant part of the joint angle
//! d = 127.3                      # mm
//! a = 0.0                        # mm
//! alpha = 90.0                   # deg
//! kind = "revolute"              # optional; "prismatic" makes d the variable
//! home = 0.0                     # optional, deg (mm for prismatic)
//! limits = [-360.0, 360.0]       # optional
//! mass = 7.1                     # optional, kg, link i (after joint i)
//! com = [21.0, 0.0, 27.0]        # optional, mm, in the convention's link frame i
//! ```
//!
//! Refused, naming the row (`joints[i] (name)`) or the block: two joints of
//! one name (both rows named: each names a command column); a joint whose
//! command column `{name}_{deg|mm}` would be a data column (`pose`, `rep`,
//! `x`…`qz`, `std_x`…`std_rz`, `m<k>x`…, as for every description); limits
//! that are not finite min < max; a `home` outside the joint's limits; a
//! mass that is not finite, 0 to 1e4 kg; reflector points that coincide, or
//! (kind `points`) lie on one line.
//!
//! Standard: `A_i = Rz(θ_i + q_i) Tz(d_i) Tx(a_i) Rx(α_i)`, the flange is
//! frame n. Modified (Craig): `A_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i + q_i) Tz(d_i)`,
//! row i holds `(α_{i-1}, a_{i-1}, θ_i, d_i)` and the flange is frame n.
//!
//! The table becomes the same [`Model`] as any description: joint frame i is
//! the frame the joint turns about (z along its axis), every fixed transform
//! between them carries its six source errors, so identifiability and the
//! error layout do not depend on how the robot was written down.

use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;

use super::description::{self, check_command_names, check_home, check_limits};
use super::{Joint, JointKind, Limb, LinkMass, MeasurementKind, Model, Setup};
use crate::error::{Error, Result};
use crate::se3::{pose_from_parts, rot_x, rot_y, rot_z, Pose};

/// Below this longest link length (mm) a D-H table is in metres.
const SHORTEST_ARM_MM: f64 = 5.0;

/// A frame in a D-H file: origin (mm) and URDF roll-pitch-yaw (deg).
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RpyFrame {
    /// Origin of the frame (mm).
    #[serde(default)]
    pub origin: [f64; 3],
    /// URDF roll-pitch-yaw (deg): `R = Rz(y) Ry(p) Rx(r)`.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// The transform is a guess to be estimated from the data.
    #[serde(default)]
    pub estimate: bool,
}

impl RpyFrame {
    /// The frame as a pose (mm, rad); `field` names it in errors.
    pub fn to_pose(&self, field: &str) -> Result<Pose> {
        if !self
            .origin
            .iter()
            .chain(&self.rpy_deg)
            .all(|v| v.is_finite())
        {
            return Err(Error::description(field, "non-finite number"));
        }
        if self.origin.iter().any(|v| v.abs() > 1e5) || self.rpy_deg.iter().any(|v| v.abs() > 1e4) {
            return Err(Error::description(
                field,
                "origin beyond 1e5 mm or an angle beyond 1e4 deg: a unit mistake?",
            ));
        }
        super::description::check_lengths_in_mm(&[Vector3::from(self.origin)], field)?;
        let [r, p, y] = self.rpy_deg.map(f64::to_radians);
        Ok(pose_from_parts(
            &rpy_matrix(r, p, y),
            &Vector3::from(self.origin),
        ))
    }
}

/// URDF's roll-pitch-yaw: `R = Rz(y) Ry(p) Rx(r)` (fixed axes x, y, z).
pub fn rpy_matrix(r: f64, p: f64, y: f64) -> Matrix3<f64> {
    rot_z(y) * rot_y(p) * rot_x(r)
}

/// One row of a D-H table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhJoint {
    /// Joint name: 1-32 letters, digits and `_`, unique in the table, not the stem of a data column (it names a command column).
    pub name: String,
    /// θ: constant part of the joint angle (deg in the file, rad once built).
    #[serde(default)]
    pub theta: f64,
    /// d: offset along the joint axis z (mm).
    #[serde(default)]
    pub d: f64,
    /// a: length along the common normal x (mm; `a_{i-1}` in the modified convention).
    #[serde(default)]
    pub a: f64,
    /// α: twist about x (deg in the file, rad once built; `α_{i-1}` in the modified convention).
    #[serde(default)]
    pub alpha: f64,
    /// `revolute` (default) or `prismatic` (d becomes the variable).
    #[serde(default)]
    pub kind: Option<String>,
    /// Home command: deg for revolute, mm for prismatic (default 0).
    #[serde(default)]
    pub home: f64,
    /// Joint limits `[min, max]`: deg for revolute, mm for prismatic.
    #[serde(default)]
    pub limits: Option<[f64; 2]>,
    /// Mass of link i, carried after joint i (kg); all joints or none.
    #[serde(default)]
    pub mass: Option<f64>,
    /// Centre of mass of link i in the convention's link frame i (mm).
    #[serde(default)]
    pub com: Option<[f64; 3]>,
}

/// The measurement block of a D-H file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhMeasurement {
    /// Measurement kind: `pose` (6-D probe), `position` (1-2 points) or `points` (3+).
    pub kind: String,
    /// Reflector points in the measurement frame `{R_m}` (mm).
    #[serde(default)]
    pub points: Vec<[f64; 3]>,
}

/// A D-H description file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhDescription {
    /// Robot name.
    pub name: String,
    /// Free-text summary.
    #[serde(default)]
    pub summary: String,
    /// D-H convention: `standard` (or `dh`) or `modified` (`craig`, `mdh`).
    pub convention: String,
    /// Gravity in the base frame `{R_0}` (m/s²); default `[0, 0, -9.81]`.
    #[serde(default)]
    pub gravity: Option<[f64; 3]>,
    /// The robot base `{R_0}` in the tracker frame `{R_w}`.
    #[serde(default)]
    pub base: RpyFrame,
    /// The measurement frame `{R_m}` (probe, reflector) in the flange frame.
    #[serde(default)]
    pub tool: RpyFrame,
    /// The measurement block: kind and reflector points.
    pub measurement: DhMeasurement,
    /// One row per joint, base to flange.
    pub joints: Vec<DhJoint>,
}

/// Whether a TOML text is a D-H table (has a top-level `convention` key).
pub fn is_dh_toml(text: &str) -> bool {
    text.parse::<toml::Table>()
        .map(|t| t.contains_key("convention") && t.contains_key("joints"))
        .unwrap_or(false)
}

/// The parts shared by D-H and URDF robots once the chain is known.
pub(crate) struct SerialParts {
    pub name: String,
    pub joints: Vec<Joint>,
    /// `T_{j,j+1}`, n + 1 of them; the last ends on the flange.
    pub transforms: Vec<Pose>,
    pub links: Vec<LinkMass>,
    pub gravity: Vector3<f64>,
    pub base: Pose,
    pub tool: Pose,
    pub estimate_base: bool,
    pub estimate_tool: bool,
    pub kind: MeasurementKind,
    pub points: Vec<Vector3<f64>>,
}

/// Checks the measurement block and returns its kind and points.
pub(crate) fn measurement_block(
    kind: &str,
    points: &[[f64; 3]],
    field: &str,
) -> Result<(MeasurementKind, Vec<Vector3<f64>>)> {
    let k = MeasurementKind::parse(kind).ok_or_else(|| {
        Error::description(
            format!("{field}.kind"),
            format!("'{kind}' is not a measurement kind (pose, position, points)"),
        )
    })?;
    let pts: Vec<Vector3<f64>> = points.iter().map(|p| Vector3::from(*p)).collect();
    if pts.iter().any(|p| !p.iter().all(|v| v.is_finite())) {
        return Err(Error::description(
            format!("{field}.points"),
            "non-finite coordinate",
        ));
    }
    let ok = match k {
        MeasurementKind::Pose => true,
        MeasurementKind::Position => (1..=2).contains(&pts.len()),
        MeasurementKind::Points => pts.len() >= 3,
    };
    if !ok {
        return Err(Error::description(
            format!("{field}.points"),
            format!(
                "kind '{}' needs {} points, {} given",
                k.name(),
                match k {
                    MeasurementKind::Position => "1 or 2",
                    _ => "3 or more",
                },
                pts.len()
            ),
        ));
    }
    let pf = format!("{field}.points");
    match k {
        MeasurementKind::Points => description::check_reflector_layout(&pts, &pf)?,
        _ => description::check_distinct_reflectors(&pts, &pf)?,
    }
    Ok((k, pts))
}

impl SerialParts {
    pub(crate) fn build(self) -> Result<Model> {
        let limb = Limb {
            name: "L1".into(),
            joints: self.joints,
            transforms: self.transforms,
            closes_on_platform: false,
            attach: Pose::identity(),
        };
        let mut model = Model::assemble(
            self.name,
            self.base,
            self.tool.inverse(),
            self.points,
            vec![limb],
            0,
            None,
        )?;
        model.setup = Setup {
            kind: self.kind,
            estimate_base: self.estimate_base,
            estimate_tool: self.estimate_tool,
            links: self.links,
            gravity: self.gravity,
            serial: true,
        };
        Ok(model)
    }
}

/// The largest link mass a description may give (kg).
const MAX_MASS_KG: f64 = 1e4;

/// A link mass (kg) of a serial description: finite, 0 to [`MAX_MASS_KG`];
/// `field` names the joint or link that carries it.
pub(crate) fn check_mass(field: &str, m: f64) -> Result<()> {
    if !(m.is_finite() && (0.0..=MAX_MASS_KG).contains(&m)) {
        return Err(Error::description(
            format!("{field}.mass"),
            format!(
                "{} kg: need a finite mass of 0 to {MAX_MASS_KG:e} kg",
                crate::error::shown_number(m)
            ),
        ));
    }
    Ok(())
}

fn tz(d: f64) -> Pose {
    Pose::translation(0.0, 0.0, d)
}
fn tx(a: f64) -> Pose {
    Pose::translation(a, 0.0, 0.0)
}
fn rz(t: f64) -> Pose {
    pose_from_parts(&rot_z(t), &Vector3::zeros())
}
fn rx(t: f64) -> Pose {
    pose_from_parts(&rot_x(t), &Vector3::zeros())
}

impl DhDescription {
    /// Parses a D-H TOML file; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| Error::Toml {
            file: file.to_string(),
            reason: e.to_string(),
        })
    }

    /// Builds the [`Model`].
    pub fn build(&self) -> Result<Model> {
        let modified = match self.convention.as_str() {
            "standard" | "dh" => false,
            "modified" | "craig" | "mdh" => true,
            other => {
                return Err(Error::description(
                    "convention",
                    format!("'{other}' is not a D-H convention (standard, modified)"),
                ))
            }
        };
        if self.joints.is_empty() {
            return Err(Error::description(
                "joints",
                "a D-H table needs at least one joint",
            ));
        }
        let n = self.joints.len();
        let mut joints = Vec::with_capacity(n);
        // transforms[0] = before joint 1; transforms[i] = between joint i and i+1
        let mut transforms = vec![Pose::identity(); n + 1];
        let mut links = Vec::new();
        let with_mass = self.joints.iter().filter(|j| j.mass.is_some()).count();
        if with_mass != 0 && with_mass != n {
            return Err(Error::description(
                "joints[].mass",
                "give a mass (and com) for every joint or for none",
            ));
        }
        // a D-H table is in mm: lengths all below 5 mm are metres
        let longest = self
            .joints
            .iter()
            .map(|j| j.a.abs().max(j.d.abs()))
            .fold(0.0, f64::max);
        if longest > 0.0 && longest < SHORTEST_ARM_MM {
            return Err(Error::description(
                "joints[].a, joints[].d",
                format!(
                    "the longest link length is {longest} mm: a D-H table is in mm, these look like metres"
                ),
            ));
        }
        for (i, j) in self.joints.iter().enumerate() {
            let f = format!("joints[{i}] ({})", j.name);
            if ![j.theta, j.d, j.a, j.alpha, j.home]
                .iter()
                .all(|v| v.is_finite())
            {
                return Err(Error::description(&f, "non-finite number"));
            }
            // lengths up to 100 m, angles up to 10^4 deg: beyond is a unit mistake
            if j.d.abs() > 1e5 || j.a.abs() > 1e5 {
                return Err(Error::description(
                    &f,
                    "d or a beyond 1e5 mm (100 m): a unit mistake?",
                ));
            }
            if [j.theta, j.alpha, j.home].iter().any(|v| v.abs() > 1e4)
                || j.limits
                    .is_some_and(|l| l.iter().any(|v| !v.is_finite() || v.abs() > 1e5))
                || j.com
                    .is_some_and(|c| c.iter().any(|v| !v.is_finite() || v.abs() > 1e5))
            {
                return Err(Error::description(
                    &f,
                    "a number out of range (angles within ±1e4 deg, limits and com within ±1e5)",
                ));
            }
            let kind = match j.kind.as_deref().unwrap_or("revolute") {
                "revolute" => JointKind::Revolute,
                "prismatic" => JointKind::Prismatic,
                other => {
                    return Err(Error::description(
                        format!("{f}.kind"),
                        format!("'{other}' is not a joint kind (revolute, prismatic)"),
                    ))
                }
            };
            let conv = |v: f64| {
                if kind == JointKind::Revolute {
                    v.to_radians()
                } else {
                    v
                }
            };
            let unit = if kind == JointKind::Revolute {
                "deg"
            } else {
                "mm"
            };
            let limits = match j.limits {
                None => None,
                Some(l) => {
                    check_limits(&format!("{f}.limits"), l, unit)?;
                    check_home(&f, j.home, l, unit)?;
                    Some((conv(l[0]), conv(l[1])))
                }
            };
            if !description::is_name_pub(&j.name) {
                return Err(Error::description(
                    format!("{f}.name"),
                    "names are 1-32 characters of letters, digits and '_'",
                ));
            }
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                actuated: true,
                home: conv(j.home),
                limits,
            });
            let (theta, alpha) = (j.theta.to_radians(), j.alpha.to_radians());
            // the constant part after the joint's own displacement
            let (before, after) = if modified {
                (rx(alpha) * tx(j.a), rz(theta) * tz(j.d))
            } else {
                (Pose::identity(), rz(theta) * tz(j.d) * tx(j.a) * rx(alpha))
            };
            transforms[i] *= before;
            transforms[i + 1] = after;
            if let Some(m) = j.mass {
                let com = j.com.ok_or_else(|| {
                    Error::description(format!("{f}.com"), "a mass needs its centre of mass")
                })?;
                check_mass(&f, m)?;
                links.push(LinkMass {
                    mass: m,
                    com: (after * nalgebra::Point3::from(Vector3::from(com))).coords,
                });
            }
        }
        let named: Vec<(String, &str)> = self
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| (format!("joints[{i}] ({})", j.name), j.name.as_str()))
            .collect();
        check_command_names(&named)?;
        let (kind, points) = measurement_block(
            &self.measurement.kind,
            &self.measurement.points,
            "measurement",
        )?;
        let gravity = Vector3::from(self.gravity.unwrap_or([0.0, 0.0, -9.81]));
        SerialParts {
            name: self.name.clone(),
            joints,
            transforms,
            links,
            gravity,
            base: self.base.to_pose("base")?,
            tool: self.tool.to_pose("tool")?,
            estimate_base: self.base.estimate,
            estimate_tool: self.tool.estimate,
            kind,
            points,
        }
        .build()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ur10() -> DhDescription {
        DhDescription::from_toml(super::super::builtin::BUILTIN_DH[0].1, "ur10").unwrap()
    }

    fn refused(d: &DhDescription) -> String {
        d.build().unwrap_err().to_string()
    }

    #[test]
    fn a_table_in_metres_is_refused() {
        let mut d = ur10();
        for j in &mut d.joints {
            (j.a, j.d) = (j.a / 1000.0, j.d / 1000.0);
        }
        let e = refused(&d);
        assert!(e.contains("joints[].a") && e.contains("metres"), "{e}");
        // a tool origin or reflectors in metres
        let tool = RpyFrame {
            origin: [0.0, 0.0, 0.093],
            ..RpyFrame::default()
        };
        let e = tool.to_pose("tool").unwrap_err().to_string();
        assert!(e.contains("tool") && e.contains("metres"), "{e}");
        let pts = [
            Vector3::new(0.08, 0.0, 0.0),
            Vector3::new(0.0, -0.06, 0.0),
            Vector3::new(0.0, 0.06, 0.01),
        ];
        let e = description::check_reflector_layout(&pts, "measurement.points")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("measurement.points") && e.contains("metres"),
            "{e}"
        );
        // a reflector at the flange origin is mm
        description::check_distinct_reflectors(&[Vector3::zeros()], "p").unwrap();
    }

    #[test]
    fn two_joints_of_one_name_are_refused_naming_both_rows() {
        // wrist_2 renamed wrist_1 gave two wrist_1_deg columns
        let mut d = ur10();
        d.joints[4].name = "wrist_1".into();
        let e = refused(&d);
        assert!(
            e.contains("joints[4] (wrist_1).name") && e.contains("joints[3] (wrist_1)"),
            "{e}"
        );
    }

    #[test]
    fn a_command_column_named_like_a_data_column_is_refused() {
        // a prismatic joint x gave a command column x_mm, read as the measured x
        for (name, kind) in [
            ("x", "prismatic"),
            ("qw", "revolute"),
            ("pose", "revolute"),
            ("m2z", "prismatic"),
            ("std_rx", "revolute"),
            ("m1x_std", "prismatic"),
        ] {
            let mut d = ur10();
            d.joints[5].name = name.into();
            d.joints[5].kind = Some(kind.into());
            let e = refused(&d);
            assert!(
                e.contains(&format!("joints[5] ({name}).name")) && e.contains("data columns"),
                "{name}: {e}"
            );
        }
        let mut d = ur10();
        d.joints[5].name = "m1".into();
        d.build().unwrap();
    }

    #[test]
    fn a_home_outside_the_limits_is_refused() {
        // it used to fail later: "could not find 108 reachable configurations about home"
        let mut d = ur10();
        d.joints[2].limits = Some([-10.0, 10.0]);
        d.joints[2].home = 20.0;
        let e = refused(&d);
        assert!(
            e.contains("joints[2] (elbow).home") && e.contains("20 deg") && e.contains("[-10, 10]"),
            "{e}"
        );
        d.joints[2].home = 10.0;
        d.build().unwrap();
    }

    #[test]
    fn degenerate_reflector_layouts_are_refused() {
        let cases: [(&str, &str, Vec<[f64; 3]>); 3] = [
            (
                "points",
                "coincide",
                vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [10.0, 0.0, 0.0]],
            ),
            (
                "points",
                "one line",
                vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [20.0, 0.0, 0.0]],
            ),
            (
                "position",
                "coincide",
                vec![[5.0, 0.0, 0.0], [5.0, 0.0, 0.0]],
            ),
        ];
        for (kind, word, points) in cases {
            let mut d = ur10();
            d.measurement.kind = kind.into();
            d.measurement.points = points;
            let e = refused(&d);
            assert!(e.contains("measurement.points") && e.contains(word), "{e}");
        }
    }

    #[test]
    fn a_mass_that_is_not_finite_and_non_negative_is_refused() {
        for m in [f64::NAN, -1.0, 2e4] {
            let mut d = ur10();
            d.joints[1].mass = Some(m);
            let e = refused(&d);
            assert!(e.contains("joints[1] (shoulder_lift).mass"), "{e}");
        }
    }
}

//! Import profiles: how to read a tracker export into kinecal's files.
//!
//! ```toml
//! delimiter = ";"            # one character (default ",")
//! decimal = ","              # "." (default) or ","
//! id_prefix = "B"            # pose ids are {id_prefix}{row number, 5 digits}, or:
//! # id_column = "name"       # a column holding the pose ids
//!
//! [joints]                   # the commands, in the robot's command order
//! columns = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
//!            "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
//! names = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]
//! unit = "rad"               # rad | deg (revolute), mm | m (prismatic)
//!
//! [measurement]              # what the tracker measured, in {R_w}
//! kind = "pose"              # pose (6-D probe) | points (reflectors)
//! position = ["measurement_x", "measurement_y", "measurement_z"]
//! position_unit = "mm"       # mm | m
//! orientation = ["measurement_rx", "measurement_ry", "measurement_rz"]
//! angles = "euler"           # quaternion | rotation_vector | euler
//! euler = "intrinsic XYZ"    # intrinsic|extrinsic + any order of X, Y, Z
//! angle_unit = "deg"         # deg | rad (euler and rotation_vector)
//! quaternion_order = "wxyz"  # or "xyzw" (quaternion)
//! std_position = ["measurement_std_x", "measurement_std_y", "measurement_std_z"]   # optional
//! std_orientation = ["measurement_std_rx", "measurement_std_ry", "measurement_std_rz"] # optional, angle_unit
//! # kind = "points": points = [["p1x","p1y","p1z"], ["p2x","p2y","p2z"]]
//!
//! [goal]                     # optional: the commanded pose (kind "pose" only), written to poses.csv
//! position = ["Goal x", "Goal y", "Goal z"]
//! position_unit = "m"
//! orientation = ["Goal roll", "Goal pitch", "Goal yaw"]
//! angles = "euler"
//! euler = "extrinsic XYZ"
//! angle_unit = "rad"
//! ```
//! Intrinsic `ABC` with angles (a, b, c): `R = R_A(a) R_B(b) R_C(c)`;
//! extrinsic `ABC`: `R = R_C(c) R_B(b) R_A(a)` (URDF/UR roll-pitch-yaw is extrinsic XYZ).

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::error::{Error, Result};
use crate::se3::{exp_so3, pose_from_parts, rot_x, rot_y, rot_z, Pose};

/// The joint columns of a profile.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointMap {
    /// Export column names of the joint commands, in the robot's command order.
    pub columns: Vec<String>,
    /// The robot's joint names, one per column.
    pub names: Vec<String>,
    /// Unit of the joint columns: `rad` (default) or `deg` for revolute, `mm` or `m` for prismatic
    /// joints.
    #[serde(default = "default_rad")]
    pub unit: String,
}

fn default_rad() -> String {
    "rad".into()
}
fn default_mm() -> String {
    "mm".into()
}

/// A pose or points block of a profile.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseMap {
    /// `pose` (6-D probe, default) or `points` (reflectors).
    #[serde(default)]
    pub kind: Option<String>,
    /// Column names of the x, y, z position (pose kind).
    #[serde(default)]
    pub position: Vec<String>,
    /// Unit of the position and point columns: `mm` (default) or `m`.
    #[serde(default = "default_mm")]
    pub position_unit: String,
    /// Orientation columns: 3 (euler, rotation_vector) or 4 (quaternion); empty: no orientation
    /// (identity rotation).
    #[serde(default)]
    pub orientation: Vec<String>,
    /// Orientation convention: `quaternion`, `rotation_vector` or `euler`.
    #[serde(default)]
    pub angles: Option<String>,
    /// Euler convention: `intrinsic` or `extrinsic` and an axis order, e.g. `"intrinsic XYZ"`.
    #[serde(default)]
    pub euler: Option<String>,
    /// Unit of the euler, rotation-vector and orientation standard-deviation columns: `deg`
    /// (default) or `rad`.
    #[serde(default)]
    pub angle_unit: Option<String>,
    /// Order of the quaternion columns: `wxyz` (default) or `xyzw`.
    #[serde(default)]
    pub quaternion_order: Option<String>,
    /// Optional columns of the x, y, z position standard deviations (in `position_unit`).
    #[serde(default)]
    pub std_position: Vec<String>,
    /// Optional columns of the rx, ry, rz orientation standard deviations (in `angle_unit`).
    #[serde(default)]
    pub std_orientation: Vec<String>,
    /// Points kind: one `[x, y, z]` column triple per reflector (in `position_unit`), in the
    /// model's point order.
    #[serde(default)]
    pub points: Vec<Vec<String>>,
}

/// An import profile.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Field delimiter, one character (default `,`).
    #[serde(default)]
    pub delimiter: Option<String>,
    /// Decimal mark: `.` (default) or `,` (then the delimiter must not be `,`).
    #[serde(default)]
    pub decimal: Option<String>,
    /// Prefix of generated pose ids `{id_prefix}{row number, 5 digits}` (default `p`).
    #[serde(default)]
    pub id_prefix: Option<String>,
    /// Column holding the pose ids, instead of generated ones.
    #[serde(default)]
    pub id_column: Option<String>,
    /// The joint-command columns and their unit.
    pub joints: JointMap,
    /// What the tracker measured, in `{R_w}`.
    pub measurement: PoseMap,
    /// Optional commanded pose of `{R_m}` in `{R_w}`, written to `poses.csv`.
    #[serde(default)]
    pub goal: Option<PoseMap>,
}

/// How orientation columns become a rotation.
#[derive(Debug, Clone, PartialEq)]
pub enum Angles {
    /// `(w, x, y, z)` positions in the column list.
    Quaternion([usize; 4]),
    /// Rotation vector, radians per unit.
    RotationVector(f64),
    /// Euler: intrinsic?, axis order (0 = x), radians per unit.
    Euler(bool, [usize; 3], f64),
}

fn bad(file: &str, field: &str, reason: impl Into<String>) -> Error {
    Error::File {
        file: file.into(),
        reason: format!("{field}: {}", reason.into()),
    }
}

/// A checked pose block.
#[derive(Debug, Clone)]
pub struct PoseSpec {
    /// Column names of the x, y, z position (empty for points).
    pub position: [String; 3],
    /// Millimetres per file unit of the position and point columns (1 for mm, 1000 for m).
    pub position_scale: f64,
    /// Orientation columns and how they become a rotation; `None`: identity rotation.
    pub orientation: Option<(Vec<String>, Angles)>,
    /// Columns of the position standard deviations (scaled by `position_scale` to mm).
    pub std_position: Option<[String; 3]>,
    /// Columns of the orientation standard deviations and radians per unit.
    pub std_orientation: Option<([String; 3], f64)>,
    /// Points kind: the `[x, y, z]` column triple of each reflector; empty for a pose.
    pub points: Vec<[String; 3]>,
}

fn three(v: &[String], file: &str, field: &str) -> Result<[String; 3]> {
    if v.len() != 3 {
        return Err(bad(
            file,
            field,
            format!("needs 3 column names, {} given", v.len()),
        ));
    }
    Ok([v[0].clone(), v[1].clone(), v[2].clone()])
}

fn angle_scale(u: Option<&str>, file: &str, field: &str) -> Result<f64> {
    match u.unwrap_or("deg") {
        "deg" => Ok(1f64.to_radians()),
        "rad" => Ok(1.0),
        o => Err(bad(
            file,
            field,
            format!("'{o}' is not an angle unit (deg, rad)"),
        )),
    }
}

/// Parses `"intrinsic XYZ"` / `"extrinsic zyx"`.
pub fn parse_euler(s: &str, file: &str, field: &str) -> Result<(bool, [usize; 3])> {
    let mut it = s.split_whitespace();
    let (frame, order) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
    let intrinsic = match frame {
        "intrinsic" => true,
        "extrinsic" => false,
        _ => {
            return Err(bad(
                file,
                field,
                format!("'{s}': write 'intrinsic XYZ' or 'extrinsic ZYX' (any order of X, Y, Z)"),
            ))
        }
    };
    let axes: Vec<usize> = order
        .chars()
        .map(|c| match c.to_ascii_uppercase() {
            'X' => Some(0),
            'Y' => Some(1),
            'Z' => Some(2),
            _ => None,
        })
        .collect::<Option<_>>()
        .ok_or_else(|| {
            bad(
                file,
                field,
                format!("'{order}' is not an axis order of X, Y, Z"),
            )
        })?;
    if axes.len() != 3 || axes[0] == axes[1] || axes[1] == axes[2] {
        return Err(bad(
            file,
            field,
            format!("'{order}': three axes, no two neighbours equal (e.g. XYZ, ZYX, ZXZ)"),
        ));
    }
    Ok((intrinsic, [axes[0], axes[1], axes[2]]))
}

fn axis_rot(axis: usize, a: f64) -> Matrix3<f64> {
    match axis {
        0 => rot_x(a),
        1 => rot_y(a),
        _ => rot_z(a),
    }
}

/// The rotation of Euler angles `a` (rad) about `axes`.
pub fn euler_rotation(intrinsic: bool, axes: [usize; 3], a: [f64; 3]) -> Matrix3<f64> {
    let r: Vec<Matrix3<f64>> = (0..3).map(|i| axis_rot(axes[i], a[i])).collect();
    if intrinsic {
        r[0] * r[1] * r[2]
    } else {
        r[2] * r[1] * r[0]
    }
}

impl PoseMap {
    /// Checks the block; `field` names it in errors.
    pub fn check(&self, file: &str, field: &str) -> Result<PoseSpec> {
        let kind = self.kind.as_deref().unwrap_or("pose");
        let position_scale = match self.position_unit.as_str() {
            "mm" => 1.0,
            "m" => 1000.0,
            o => {
                return Err(bad(
                    file,
                    &format!("{field}.position_unit"),
                    format!("'{o}' is not mm or m"),
                ))
            }
        };
        match kind {
            "pose" => {}
            "points" => {
                if self.points.is_empty() {
                    return Err(bad(
                        file,
                        &format!("{field}.points"),
                        "kind 'points' needs a list of [x, y, z] column triples",
                    ));
                }
                let points = self
                    .points
                    .iter()
                    .map(|p| three(p, file, &format!("{field}.points")))
                    .collect::<Result<_>>()?;
                return Ok(PoseSpec {
                    position: Default::default(),
                    position_scale,
                    orientation: None,
                    std_position: None,
                    std_orientation: None,
                    points,
                });
            }
            o => {
                return Err(bad(
                    file,
                    &format!("{field}.kind"),
                    format!("'{o}' is not pose or points"),
                ))
            }
        }
        let position = three(&self.position, file, &format!("{field}.position"))?;
        // a pose has an orientation (none would be written as the identity),
        // and a pose's standard deviations are six or none (the reader needs all)
        if self.orientation.is_empty() {
            return Err(bad(
                file,
                &format!("{field}.orientation"),
                "a pose needs its orientation columns (with angles = quaternion | rotation_vector | euler); for positions alone use kind = \"points\"",
            ));
        }
        if self.std_position.is_empty() != self.std_orientation.is_empty() {
            return Err(bad(
                file,
                &format!("{field}.std_position, {field}.std_orientation"),
                "give the standard deviations of position and orientation both, or neither",
            ));
        }
        let orientation = if self.orientation.is_empty() {
            None
        } else {
            let f = format!("{field}.angles");
            let angles =
                match self.angles.as_deref() {
                    Some("quaternion") => {
                        if self.orientation.len() != 4 {
                            return Err(bad(
                                file,
                                &format!("{field}.orientation"),
                                "a quaternion needs 4 columns",
                            ));
                        }
                        match self.quaternion_order.as_deref().unwrap_or("wxyz") {
                            "wxyz" => Angles::Quaternion([0, 1, 2, 3]),
                            "xyzw" => Angles::Quaternion([3, 0, 1, 2]),
                            o => {
                                return Err(bad(
                                    file,
                                    &format!("{field}.quaternion_order"),
                                    format!("'{o}' is not wxyz or xyzw"),
                                ))
                            }
                        }
                    }
                    Some("rotation_vector") => {
                        three(&self.orientation, file, &format!("{field}.orientation"))?;
                        Angles::RotationVector(angle_scale(
                            self.angle_unit.as_deref(),
                            file,
                            &format!("{field}.angle_unit"),
                        )?)
                    }
                    Some("euler") => {
                        three(&self.orientation, file, &format!("{field}.orientation"))?;
                        let e = self.euler.as_deref().ok_or_else(|| {
                            bad(
                                file,
                                &format!("{field}.euler"),
                                "angles = 'euler' needs euler = 'intrinsic XYZ' or similar",
                            )
                        })?;
                        let (intr, axes) = parse_euler(e, file, &format!("{field}.euler"))?;
                        Angles::Euler(
                            intr,
                            axes,
                            angle_scale(
                                self.angle_unit.as_deref(),
                                file,
                                &format!("{field}.angle_unit"),
                            )?,
                        )
                    }
                    Some(o) => {
                        return Err(bad(
                            file,
                            &f,
                            format!("'{o}' is not quaternion, rotation_vector or euler"),
                        ))
                    }
                    None => return Err(bad(
                        file,
                        &f,
                        "orientation columns need angles = quaternion | rotation_vector | euler",
                    )),
                };
            Some((self.orientation.clone(), angles))
        };
        let std_position = if self.std_position.is_empty() {
            None
        } else {
            Some(three(
                &self.std_position,
                file,
                &format!("{field}.std_position"),
            )?)
        };
        let std_orientation = if self.std_orientation.is_empty() {
            None
        } else {
            Some((
                three(
                    &self.std_orientation,
                    file,
                    &format!("{field}.std_orientation"),
                )?,
                angle_scale(
                    self.angle_unit.as_deref(),
                    file,
                    &format!("{field}.angle_unit"),
                )?,
            ))
        };
        Ok(PoseSpec {
            position,
            position_scale,
            orientation,
            std_position,
            std_orientation,
            points: Vec::new(),
        })
    }
}

impl PoseMap {
    /// Checks the `[goal]` block: a commanded pose (kind `pose`); reflector
    /// points are what the tracker measures, not what a robot is sent to.
    pub fn check_goal(&self, file: &str) -> Result<PoseSpec> {
        if self.kind.as_deref() == Some("points") {
            return Err(bad(
                file,
                "goal.kind",
                "'points': a goal is a commanded pose (kind 'pose' with position and orientation columns); reflector points belong in [measurement]",
            ));
        }
        self.check(file, "goal")
    }
}

impl PoseSpec {
    /// The pose from the values of its columns (`get` reads a column by name).
    pub fn pose(&self, get: &dyn Fn(&str) -> Result<f64>) -> Result<Pose> {
        let p = Vector3::new(
            get(&self.position[0])?,
            get(&self.position[1])?,
            get(&self.position[2])?,
        ) * self.position_scale;
        let r = match &self.orientation {
            None => Matrix3::identity(),
            Some((cols, angles)) => {
                let v: Vec<f64> = cols.iter().map(|c| get(c)).collect::<Result<_>>()?;
                match angles {
                    Angles::Quaternion(ix) => {
                        let q = Quaternion::new(v[ix[0]], v[ix[1]], v[ix[2]], v[ix[3]]);
                        if (q.norm() - 1.0).abs() > 1e-3 {
                            return Err(Error::Measurement {
                                pose: String::new(),
                                reason: format!("quaternion norm {:.6} is not 1", q.norm()),
                            });
                        }
                        UnitQuaternion::from_quaternion(q)
                            .to_rotation_matrix()
                            .into_inner()
                    }
                    Angles::RotationVector(s) => exp_so3(&(Vector3::new(v[0], v[1], v[2]) * *s)),
                    Angles::Euler(intr, axes, s) => {
                        euler_rotation(*intr, *axes, [v[0] * s, v[1] * s, v[2] * s])
                    }
                }
            }
        };
        Ok(pose_from_parts(&r, &p))
    }
}

impl Profile {
    /// Parses and checks a profile.
    pub fn from_toml(text: &str, file: &str) -> Result<Profile> {
        let p: Profile = toml::from_str(text).map_err(|e| Error::Toml {
            file: file.into(),
            reason: e.to_string(),
        })?;
        if p.delimiter
            .as_deref()
            .is_some_and(|d| d.chars().count() != 1)
        {
            return Err(bad(file, "delimiter", "one character"));
        }
        if !matches!(p.decimal.as_deref(), None | Some(".") | Some(",")) {
            return Err(bad(file, "decimal", "'.' or ','"));
        }
        if p.decimal.as_deref() == Some(",") && p.delimiter.as_deref().unwrap_or(",") == "," {
            return Err(bad(
                file,
                "decimal",
                "a ',' decimal mark needs another delimiter",
            ));
        }
        if p.joints.columns.len() != p.joints.names.len() || p.joints.columns.is_empty() {
            return Err(bad(
                file,
                "joints",
                "columns and names: one name per column, at least one",
            ));
        }
        if !matches!(p.joints.unit.as_str(), "rad" | "deg" | "mm" | "m") {
            return Err(bad(
                file,
                "joints.unit",
                format!("'{}' is not rad, deg, mm or m", p.joints.unit),
            ));
        }
        p.measurement.check(file, "measurement")?;
        if let Some(g) = &p.goal {
            g.check_goal(file)?;
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Unit, UnitQuaternion};

    fn q(axis: usize, a: f64) -> UnitQuaternion<f64> {
        let v = [Vector3::x(), Vector3::y(), Vector3::z()][axis];
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(v), a)
    }

    #[test]
    fn euler_conventions_match_quaternion_products() {
        let (a, b, c) = (0.3, -1.1, 2.4);
        let orders = [[0, 1, 2], [2, 1, 0], [2, 0, 2], [1, 0, 1], [0, 2, 1]];
        for o in orders {
            let intr = (q(o[0], a) * q(o[1], b) * q(o[2], c))
                .to_rotation_matrix()
                .into_inner();
            let extr = (q(o[2], c) * q(o[1], b) * q(o[0], a))
                .to_rotation_matrix()
                .into_inner();
            assert!((euler_rotation(true, o, [a, b, c]) - intr).amax() < 1e-14);
            assert!((euler_rotation(false, o, [a, b, c]) - extr).amax() < 1e-14);
        }
        // extrinsic ZYX of (c, b, a) is intrinsic XYZ of (a, b, c)
        let e = euler_rotation(false, [2, 1, 0], [c, b, a]);
        assert!((e - euler_rotation(true, [0, 1, 2], [a, b, c])).amax() < 1e-14);
        // URDF roll-pitch-yaw is extrinsic XYZ
        let rpy = crate::robot::dh::rpy_matrix(a, b, c);
        assert!((rpy - euler_rotation(false, [0, 1, 2], [a, b, c])).amax() < 1e-14);
    }

    #[test]
    fn euler_orders_are_parsed_and_bad_ones_refused() {
        assert_eq!(
            parse_euler("intrinsic zyx", "f", "e").unwrap(),
            (true, [2, 1, 0])
        );
        assert_eq!(
            parse_euler("extrinsic ZXZ", "f", "e").unwrap(),
            (false, [2, 0, 2])
        );
        for bad in [
            "XYZ",
            "intrinsic XY",
            "intrinsic XXY",
            "intrinsic XYW",
            "outer XYZ",
        ] {
            assert!(parse_euler(bad, "f", "e").is_err(), "{bad}");
        }
    }
}

//! `kinecal import`: a tracker export read by a [`Profile`] into
//! kinecal's `measurements.csv` (and `poses.csv` when the export has goal poses).
//!
//! A UTF-8 byte-order mark before the header is skipped; a `,` decimal mark
//! is read in the numeric columns only (an id keeps its commas). Refused,
//! naming the export's line: a pose id that is empty, repeated, longer than
//! 200 characters, or holds a control character, a `,` or a leading `#`
//! (kinecal's files, split on `,` with `#` comment lines, could not read it
//! back); a measured or goal position beyond 1e5 mm (100 m) once scaled by
//! its `position_unit` (a unit mistake, e.g. `"m"` on data in mm).

use std::collections::HashMap;
use std::path::Path;

use crate::error::{shown_number, Error, Result};
use crate::io::csv::{check_id_to_write, strip_bom, IdSet};
use crate::io::profile::{PoseSpec, Profile};
use crate::kinematics::TargetPose;
use crate::measurement::kinds::{Measured, Observation};
use crate::robot::description::MAX_EXTENT_MM;

/// What an import produced.
#[derive(Debug, Clone)]
pub struct Imported {
    /// Joint names of the commands (profile order).
    pub joint_names: Vec<String>,
    /// Whether the joints are revolute (rad inside) or prismatic (mm).
    pub revolute: bool,
    /// The measured configurations: commands (mm, rad, profile order) and the tracker's measurement
    /// in `{R_w}` (mm).
    pub observations: Vec<Observation>,
    /// The commanded poses (`{R_m}` in `{R_w}`) from the profile's `goal` block, one per row; empty
    /// without it.
    pub goals: Vec<TargetPose>,
}

/// Reads an export with a profile; `file` names it in errors.
pub fn import_text(profile: &Profile, text: &str, file: &str) -> Result<Imported> {
    let delim = profile
        .delimiter
        .as_deref()
        .and_then(|d| d.chars().next())
        .unwrap_or(',');
    let comma = profile.decimal.as_deref() == Some(",");
    let mut lines = strip_bom(text)
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty());
    let (hl, header) = lines.next().ok_or_else(|| Error::File {
        file: file.into(),
        reason: "empty file".into(),
    })?;
    let cols: Vec<String> = header
        .split(delim)
        .map(|c| c.trim().trim_matches('"').to_string())
        .collect();
    let index: HashMap<&str, usize> = cols
        .iter()
        .enumerate()
        .map(|(i, c)| (c.as_str(), i))
        .collect();
    let col = |c: &str| -> Result<usize> {
        index.get(c).copied().ok_or_else(|| Error::Data {
            file: file.into(),
            line: hl,
            column: c.to_string(),
            reason: format!(
                "the profile names this column; the header has: {}",
                cols.join(", ")
            ),
        })
    };
    let meas = profile.measurement.check(file, "measurement")?;
    let goal = profile
        .goal
        .as_ref()
        .map(|g| g.check_goal(file))
        .transpose()?;
    // every column the profile names must exist
    let mut named: Vec<&str> = profile.joints.columns.iter().map(String::as_str).collect();
    for spec in std::iter::once(&meas).chain(goal.as_ref()) {
        named.extend(spec.points.iter().flatten().map(String::as_str));
        if spec.points.is_empty() {
            named.extend(spec.position.iter().map(String::as_str));
        }
        if let Some((o, _)) = &spec.orientation {
            named.extend(o.iter().map(String::as_str));
        }
        if let Some(s) = &spec.std_position {
            named.extend(s.iter().map(String::as_str));
        }
        if let Some((s, _)) = &spec.std_orientation {
            named.extend(s.iter().map(String::as_str));
        }
    }
    if let Some(c) = &profile.id_column {
        named.push(c);
    }
    for c in &named {
        col(c)?;
    }
    let (jscale, revolute) = match profile.joints.unit.as_str() {
        "rad" => (1.0, true),
        "deg" => (1f64.to_radians(), true),
        "mm" => (1.0, false),
        _ => (1000.0, false),
    };
    let prefix = profile.id_prefix.clone().unwrap_or_else(|| "p".into());
    // the column an id error names: the id column, or the generated ids' prefix
    let id_field = profile.id_column.as_deref().unwrap_or("id_prefix");
    let mut seen = IdSet::default();
    let mut observations = Vec::new();
    let mut goals = Vec::new();
    for (row, (ln, raw)) in lines.enumerate() {
        let fields: Vec<&str> = raw
            .split(delim)
            .map(|f| f.trim().trim_matches('"'))
            .collect();
        if fields.len() != cols.len() {
            return Err(Error::Data {
                file: file.into(),
                line: ln,
                column: String::new(),
                reason: format!("{} fields, the header has {}", fields.len(), cols.len()),
            });
        }
        let get = |c: &str| -> Result<f64> {
            // the decimal mark is a number's: ids and other text keep their commas
            let s = &if comma {
                fields[col(c)?].replace(',', ".")
            } else {
                fields[col(c)?].to_string()
            };
            let v: f64 = s.parse().map_err(|_| Error::Data {
                file: file.into(),
                line: ln,
                column: c.into(),
                reason: format!("'{s}' is not a number"),
            })?;
            if !v.is_finite() {
                return Err(Error::Data {
                    file: file.into(),
                    line: ln,
                    column: c.into(),
                    reason: "not finite".into(),
                });
            }
            if v.abs() > crate::io::MAX_VALUE {
                return Err(Error::Data {
                    file: file.into(),
                    line: ln,
                    column: c.into(),
                    reason: format!(
                        "{}: beyond ±{:e} (a corrupted field)",
                        crate::io::shown(s),
                        crate::io::MAX_VALUE
                    ),
                });
            }
            Ok(v)
        };
        let id = match &profile.id_column {
            Some(c) => fields[col(c)?].to_string(),
            None => format!("{prefix}{:05}", row + 1),
        };
        check_id_to_write(&id, file, ln, id_field)?;
        if !seen.insert(&id) {
            return Err(Error::Data {
                file: file.into(),
                line: ln,
                column: id_field.into(),
                reason: format!("duplicate pose '{}'", crate::io::shown(&id)),
            });
        }
        let near = |p: &nalgebra::Vector3<f64>, cols: &[String], spec: &PoseSpec, block: &str| {
            check_extent(p, cols, spec, block, file, ln)
        };
        let commands: Vec<f64> = profile
            .joints
            .columns
            .iter()
            .map(|c| get(c).map(|v| v * jscale))
            .collect::<Result<_>>()?;
        let with_line = |e: Error| match e {
            Error::Measurement { reason, .. } => Error::Data {
                file: file.into(),
                line: ln,
                column: "orientation".into(),
                reason,
            },
            e => e,
        };
        let measured = if meas.points.is_empty() {
            let pose = meas.pose(&get).map_err(with_line)?;
            near(
                &pose.translation.vector,
                &meas.position,
                &meas,
                "measurement",
            )?;
            Measured::Pose(pose)
        } else {
            Measured::Points(
                meas.points
                    .iter()
                    .map(|p| {
                        let v = nalgebra::Vector3::new(get(&p[0])?, get(&p[1])?, get(&p[2])?)
                            * meas.position_scale;
                        near(&v, p, &meas, "measurement")?;
                        Ok(v)
                    })
                    .collect::<Result<_>>()?,
            )
        };
        let std = match (&meas.std_position, &meas.std_orientation) {
            (Some(sp), so) => {
                let mut s: Vec<f64> = sp
                    .iter()
                    .map(|c| get(c).map(|v| v * meas.position_scale))
                    .collect::<Result<_>>()?;
                if let Some((so, sc)) = so {
                    for c in so {
                        s.push(get(c)? * sc);
                    }
                }
                Some(s)
            }
            _ => None,
        };
        if let Some(g) = &goal {
            let pose = g.pose(&get).map_err(with_line)?;
            near(&pose.translation.vector, &g.position, g, "goal")?;
            goals.push(TargetPose {
                id: id.clone(),
                pose,
            });
        }
        observations.push(Observation {
            id,
            commands,
            measured,
            std,
        });
    }
    if observations.is_empty() {
        return Err(Error::File {
            file: file.into(),
            reason: "no data rows".into(),
        });
    }
    Ok(Imported {
        joint_names: profile.joints.names.clone(),
        revolute,
        observations,
        goals,
    })
}

/// Refuses a position `p` (mm, once scaled by the block's `position_unit`)
/// beyond [`MAX_EXTENT_MM`] (100 m) from the tracker: a unit mistake, such
/// as `position_unit = "m"` on an export already in mm.
fn check_extent(
    p: &nalgebra::Vector3<f64>,
    cols: &[String],
    spec: &PoseSpec,
    block: &str,
    file: &str,
    line: usize,
) -> Result<()> {
    match p.iter().find(|v| v.abs() > MAX_EXTENT_MM) {
        None => Ok(()),
        Some(v) => Err(Error::Data {
            file: file.into(),
            line,
            column: cols.join(","),
            reason: format!(
                "{} mm with {block}.position_unit = '{}': beyond {MAX_EXTENT_MM:e} mm (100 m) of the tracker; is the unit setting right?",
                shown_number(*v),
                if spec.position_scale == 1.0 { "mm" } else { "m" }
            ),
        }),
    }
}

/// Reads an export file with a profile file.
pub fn import_files(profile: &Path, input: &Path) -> Result<Imported> {
    let read = |p: &Path| {
        std::fs::read_to_string(p).map_err(|e| Error::Io {
            path: p.display().to_string(),
            cause: e,
        })
    };
    let prof = Profile::from_toml(&read(profile)?, &profile.display().to_string())?;
    import_text(&prof, &read(input)?, &input.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A profile of `;`-separated exports with ids in `name` and a 6-D
    /// pose in mm; `extra` is appended (more keys of `[measurement]`, or
    /// blocks).
    fn profile(top: &str, extra: &str) -> Profile {
        let text = format!(
            r#"delimiter = ";"
{top}
[joints]
columns = ["j1", "j2"]
names = ["a", "b"]
unit = "deg"
[measurement]
kind = "pose"
position = ["x", "y", "z"]
orientation = ["qw", "qx", "qy", "qz"]
angles = "quaternion"
{extra}"#
        );
        Profile::from_toml(&text, "p.toml").unwrap()
    }

    const HEAD: &str = "name;j1;j2;x;y;z;qw;qx;qy;qz\n";

    fn refused(p: &Profile, rows: &str) -> String {
        import_text(p, &format!("{HEAD}{rows}"), "e.csv")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_goal_of_reflector_points_is_refused_at_load() {
        // it used to panic: the pose of a points block read an empty column name
        let text = r#"
[joints]
columns = ["j1"]
names = ["a"]
[measurement]
position = ["x", "y", "z"]
orientation = ["qw", "qx", "qy", "qz"]
angles = "quaternion"
[goal]
kind = "points"
points = [["x", "y", "z"]]
"#;
        let e = Profile::from_toml(text, "p.toml").unwrap_err().to_string();
        assert!(e.contains("p.toml") && e.contains("goal.kind"), "{e}");
        // a pose without orientation columns (it was written as the
        // identity), and standard deviations of position alone (a header of
        // six std columns over rows of three)
        let no_orientation = text.replace(
            "orientation = [\"qw\", \"qx\", \"qy\", \"qz\"]\nangles = \"quaternion\"\n",
            "",
        );
        let e = Profile::from_toml(&no_orientation, "p.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("measurement.orientation"), "{e}");
        let half_std = text.replace(
            "angles = \"quaternion\"\n[goal]",
            "angles = \"quaternion\"\nstd_position = [\"sx\", \"sy\", \"sz\"]\n[goal]",
        );
        let e = Profile::from_toml(&half_std, "p.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("std_orientation") && e.contains("both, or neither"),
            "{e}"
        );
    }

    #[test]
    fn empty_repeated_and_unwritable_ids_are_refused_by_line() {
        let p = profile(r#"id_column = "name""#, "");
        let row = |id: &str| format!("{id};0;0;100;200;300;1;0;0;0\n");
        for (rows, line, want) in [
            (row("a") + &row("a"), 3, "duplicate pose 'a'"),
            (row("a") + &row(""), 3, "empty pose id"),
            (row("b,c"), 2, "may not hold a ','"),
            (row("#b"), 2, "start with '#'"),
        ] {
            let e = refused(&p, &rows);
            assert!(
                e.contains(&format!("e.csv:{line}: column 'name'")) && e.contains(want),
                "{e}"
            );
        }
        let p = profile(r#"id_prefix = "p,""#, "");
        let e = refused(&p, &row("a"));
        assert!(e.contains("column 'id_prefix'") && e.contains("','"), "{e}");
    }

    #[test]
    fn the_decimal_comma_is_read_in_numbers_only_and_a_bom_is_skipped() {
        let p = profile("decimal = \",\"\nid_column = \"name\"", "");
        // an id with a comma is refused as itself, not read as 'b.c'
        let e = refused(&p, "b,c;0;0;100,5;200;300;1;0;0;0\n");
        assert!(e.contains("'b,c'"), "{e}");
        let text = format!("\u{feff}{HEAD}a;0;0;100,5;200;300;1;0;0;0\n");
        let imp = import_text(&p, &text, "e.csv").unwrap();
        assert_eq!(imp.observations[0].id, "a");
        let Measured::Pose(g) = &imp.observations[0].measured else {
            panic!("a pose")
        };
        assert_eq!(g.translation.vector.x, 100.5);
    }

    #[test]
    fn a_position_beyond_100_m_once_scaled_is_refused() {
        // metres asked of data already in mm gave 3,240,873 mm coordinates
        let p = profile("", "position_unit = \"m\"");
        let e = refused(&p, "a;0;0;3240.873;200;300;1;0;0;0\n");
        assert!(
            e.contains("e.csv:2: column 'x,y,z'") && e.contains("measurement.position_unit = 'm'"),
            "{e}"
        );
        let p = profile(
            "",
            "[goal]\nposition = [\"x\", \"y\", \"z\"]\nposition_unit = \"m\"\norientation = [\"qw\", \"qx\", \"qy\", \"qz\"]\nangles = \"quaternion\"",
        );
        let e = refused(&p, "a;0;0;3240.873;200;300;1;0;0;0\n");
        assert!(e.contains("goal.position_unit = 'm'"), "{e}");
        let imp = import_text(
            &profile("", ""),
            &format!("{HEAD}a;0;0;3240.873;200;300;1;0;0;0\n"),
            "e.csv",
        )
        .unwrap();
        assert_eq!(imp.observations.len(), 1);
    }
}

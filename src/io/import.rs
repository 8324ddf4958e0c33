//! `kinecal import`: a tracker export read by a [`Profile`] into
//! kinecal's `measurements.csv` (and `poses.csv` when the export has goal poses).

use std::collections::HashMap;
use std::path::Path;

use crate::error::{Error, Result};
use crate::io::profile::Profile;
use crate::kinematics::TargetPose;
use crate::measurement::kinds::{Measured, Observation};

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
    let mut lines = text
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
    let meas = profile.measurement.check(file, "measurement")?;
    let goal = profile
        .goal
        .as_ref()
        .map(|g| g.check(file, "goal"))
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
    if let Some(c) = named.iter().find(|c| !index.contains_key(**c)) {
        return Err(Error::Data {
            file: file.into(),
            line: hl,
            column: c.to_string(),
            reason: format!(
                "the profile names this column; the header has: {}",
                cols.join(", ")
            ),
        });
    }
    let (jscale, revolute) = match profile.joints.unit.as_str() {
        "rad" => (1.0, true),
        "deg" => (1f64.to_radians(), true),
        "mm" => (1.0, false),
        _ => (1000.0, false),
    };
    let prefix = profile.id_prefix.clone().unwrap_or_else(|| "p".into());
    let mut observations = Vec::new();
    let mut goals = Vec::new();
    for (row, (ln, raw)) in lines.enumerate() {
        let fields: Vec<String> = raw
            .split(delim)
            .map(|f| {
                let f = f.trim().trim_matches('"');
                if comma {
                    f.replace(',', ".")
                } else {
                    f.to_string()
                }
            })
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
            let s = &fields[index[c]];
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
            Some(c) => fields[index[c.as_str()]].clone(),
            None => format!("{prefix}{:05}", row + 1),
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
            Measured::Pose(meas.pose(&get).map_err(with_line)?)
        } else {
            Measured::Points(
                meas.points
                    .iter()
                    .map(|p| {
                        Ok(
                            nalgebra::Vector3::new(get(&p[0])?, get(&p[1])?, get(&p[2])?)
                                * meas.position_scale,
                        )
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
            goals.push(TargetPose {
                id: id.clone(),
                pose: g.pose(&get).map_err(with_line)?,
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

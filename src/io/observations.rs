//! `measurements.csv` of every measurement kind, told apart by its columns:
//!
//! | kind | columns after `pose` (and optional `rep`) and the command columns |
//! |---|---|
//! | 3+ points (full pose by registration) | `m1x_mm,m1y_mm,m1z_mm, …, mNz_mm` |
//! | 1-2 points (position only) | `m1x_mm,m1y_mm,m1z_mm[,m2x_mm,m2y_mm,m2z_mm]` |
//! | 6-D pose | `x_mm,y_mm,z_mm,qw,qx,qy,qz` |
//!
//! Each may carry per-axis standard deviations, used as weights when asked:
//! `m1x_std_mm …` for points, `std_x_mm,std_y_mm,std_z_mm,std_rx_deg,std_ry_deg,std_rz_deg`
//! for a pose (the orientation stds are about the axes of `{R_w}`).
//! Command columns are `{joint}_deg` / `{joint}_mm` as in `commands.csv`.
//! The quaternion is normalised; one further from unit norm than 1e-3 is refused.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::error::{Error, Result};
use crate::io::command_columns;
use crate::measurement::kinds::{Measured, Observation};
use crate::measurement::register;
use crate::robot::{MeasurementKind, Model, Unit};
use crate::se3::Pose;

const POSE_COLS: [&str; 7] = ["x_mm", "y_mm", "z_mm", "qw", "qx", "qy", "qz"];
const POSE_STD: [&str; 6] = [
    "std_x_mm",
    "std_y_mm",
    "std_z_mm",
    "std_rx_deg",
    "std_ry_deg",
    "std_rz_deg",
];

fn data(file: &str, line: usize, column: &str, reason: impl Into<String>) -> Error {
    Error::Data {
        file: file.into(),
        line,
        column: column.into(),
        reason: reason.into(),
    }
}

/// Parses measurements of any kind for `model`; checks the kind against the
/// robot's measurement block.
pub fn parse_observations(model: &Model, text: &str, file: &str) -> Result<Vec<Observation>> {
    let text = crate::io::csv::strip_bom(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hl, header) = lines.next().ok_or_else(|| Error::File {
        file: file.into(),
        reason: "empty file".into(),
    })?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |c: &str| cols.iter().position(|x| *x == c);
    let need = |c: &str| find(c).ok_or_else(|| data(file, hl, c, "missing column"));
    let id_col = need("pose")?;
    let cmd: Vec<usize> = command_columns(model)
        .iter()
        .map(|c| need(c))
        .collect::<Result<_>>()?;
    let file_kind = if find("qw").is_some() {
        MeasurementKind::Pose
    } else {
        let n = (1..)
            .take_while(|k| find(&format!("m{k}x_mm")).is_some())
            .count();
        if n == 0 {
            return Err(Error::File {
                file: file.into(),
                reason: "no measurement columns: x_mm..qz (6-D pose) or m1x_mm.. (points)".into(),
            });
        }
        MeasurementKind::for_points(n)
    };
    let expected = model.setup.kind;
    let n_points = model.points.len();
    let kind_ok = match (file_kind, expected) {
        (MeasurementKind::Pose, MeasurementKind::Pose) => true,
        (MeasurementKind::Points, MeasurementKind::Points)
        | (MeasurementKind::Position, MeasurementKind::Position) => {
            find(&format!("m{n_points}x_mm")).is_some()
                && find(&format!("m{}x_mm", n_points + 1)).is_none()
        }
        _ => false,
    };
    if !kind_ok {
        return Err(Error::File {
            file: file.into(),
            reason: format!(
                "the columns hold '{}' measurements; robot '{}' declares measurement kind '{}' with {} point(s)",
                file_kind.name(),
                model.name,
                expected.name(),
                n_points
            ),
        });
    }
    let (meas_cols, std_cols): (Vec<String>, Vec<String>) = match file_kind {
        MeasurementKind::Pose => (
            POSE_COLS.iter().map(|s| s.to_string()).collect(),
            POSE_STD.iter().map(|s| s.to_string()).collect(),
        ),
        _ => (
            (1..=n_points)
                .flat_map(|k| ["x", "y", "z"].map(|a| format!("m{k}{a}_mm")))
                .collect(),
            (1..=n_points)
                .flat_map(|k| ["x", "y", "z"].map(|a| format!("m{k}{a}_std_mm")))
                .collect(),
        ),
    };
    let mi: Vec<usize> = meas_cols.iter().map(|c| need(c)).collect::<Result<_>>()?;
    // every column once, and none the file's kind does not have
    let commands = command_columns(model);
    let known = |c: &str| {
        c == "pose"
            || c == "rep"
            || commands.iter().any(|x| x == c)
            || meas_cols.iter().any(|x| x == c)
            || std_cols.iter().any(|x| x == c)
    };
    for (i, c) in cols.iter().enumerate() {
        if cols[..i].contains(c) {
            return Err(data(file, hl, c, "duplicate column"));
        }
        if !known(c) {
            return Err(data(
                file,
                hl,
                c,
                format!(
                    "unknown column for robot '{}' ({} measurements): expected pose, rep, {}, {} and optionally {}",
                    model.name,
                    file_kind.name(),
                    commands.join(","),
                    meas_cols.join(","),
                    std_cols.join(",")
                ),
            ));
        }
    }
    let si: Vec<Option<usize>> = std_cols.iter().map(|c| find(c)).collect();
    let has_std = si.iter().all(Option::is_some);
    if !has_std && si.iter().any(Option::is_some) {
        let missing = std_cols
            .iter()
            .zip(&si)
            .find(|(_, s)| s.is_none())
            .map(|(c, _)| c.clone())
            .unwrap_or_default();
        return Err(data(
            file,
            hl,
            &missing,
            "some standard-deviation columns given, this one missing",
        ));
    }
    let units: Vec<Unit> = model.actuated_joints().map(|j| j.unit()).collect();
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let (mut max_coord, mut first_line) = (0.0f64, None);
    for (ln, raw) in lines {
        let f: Vec<&str> = raw.split(',').map(str::trim).collect();
        if f.len() != cols.len() {
            return Err(data(
                file,
                ln,
                "",
                format!("{} fields, the header has {}", f.len(), cols.len()),
            ));
        }
        let num = |i: usize| -> Result<f64> {
            if f[i].is_empty() {
                return Err(data(
                    file,
                    ln,
                    cols[i],
                    "empty value (a lost reflector, a missing joint value): every value is needed here; leave the row out",
                ));
            }
            crate::io::csv::parse_value(f[i]).map_err(|e| data(file, ln, cols[i], e))
        };
        crate::io::csv::check_id(f[id_col], file, ln, "pose")?;
        let mut id = f[id_col].to_string();
        if let Some(r) = find("rep") {
            if f[r] != "1" && !f[r].is_empty() {
                id = format!("{id}#{}", f[r]);
            }
        }
        if !seen.insert(id.clone()) {
            return Err(data(file, ln, "pose", format!("duplicate pose '{id}'")));
        }
        let commands: Vec<f64> = cmd
            .iter()
            .zip(&units)
            .map(|(&i, u)| num(i).map(|v| if *u == Unit::Rad { v.to_radians() } else { v }))
            .collect::<Result<_>>()?;
        let m: Vec<f64> = mi.iter().map(|&i| num(i)).collect::<Result<_>>()?;
        // the largest |coordinate| (mm columns), for the metres check
        let mm = |c: &(usize, &f64)| file_kind != MeasurementKind::Pose || c.0 < 3;
        max_coord = m
            .iter()
            .enumerate()
            .filter(mm)
            .fold(max_coord, |a, (_, v)| a.max(v.abs()));
        first_line.get_or_insert(ln);
        let measured = match file_kind {
            MeasurementKind::Pose => {
                let q = Quaternion::new(m[3], m[4], m[5], m[6]);
                if (q.norm() - 1.0).abs() > 1e-3 {
                    return Err(data(
                        file,
                        ln,
                        "qw",
                        format!("quaternion norm {:.6} is not 1", q.norm()),
                    ));
                }
                Measured::Pose(Pose::from_parts(
                    nalgebra::Translation3::new(m[0], m[1], m[2]),
                    UnitQuaternion::from_quaternion(q),
                ))
            }
            MeasurementKind::Points => {
                let pts: Vec<Vector3<f64>> = m
                    .chunks(3)
                    .map(|c| Vector3::new(c[0], c[1], c[2]))
                    .collect();
                Measured::Pose(register(&model.points, &pts, &id)?.pose)
            }
            MeasurementKind::Position => Measured::Points(
                m.chunks(3)
                    .map(|c| Vector3::new(c[0], c[1], c[2]))
                    .collect(),
            ),
        };
        let std = if has_std {
            let mut s: Vec<f64> = si
                .iter()
                .map(|i| num(i.expect("all")))
                .collect::<Result<_>>()?;
            if let Some(i) = s.iter().position(|v| *v <= 0.0) {
                return Err(data(
                    file,
                    ln,
                    &std_cols[i],
                    "a standard deviation must be > 0",
                ));
            }
            if file_kind == MeasurementKind::Pose {
                for v in &mut s[3..] {
                    *v = v.to_radians();
                }
            }
            // a registered full pose has no per-axis stds of its own
            (file_kind != MeasurementKind::Points).then_some(s)
        } else {
            None
        };
        out.push(Observation {
            id,
            commands,
            measured,
            std,
        });
    }
    if out.is_empty() {
        return Err(Error::File {
            file: file.into(),
            reason: "no data rows".into(),
        });
    }
    let mm_cols: Vec<String> = match file_kind {
        MeasurementKind::Pose => meas_cols[..3].to_vec(),
        _ => meas_cols.clone(),
    };
    crate::io::csv::check_not_metres(file, &mm_cols, max_coord, first_line.unwrap_or(hl))?;
    Ok(out)
}

/// Reads measurements of any kind.
pub fn read_observations(model: &Model, path: &Path) -> Result<Vec<Observation>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.display().to_string(),
        cause: e,
    })?;
    parse_observations(model, &text, &path.display().to_string())
}

/// Writes 6-D pose or point observations (the kind of the first; all must
/// share it). Commands in file units named by `command_names` (deg for
/// revolute joints).
pub fn format_observations(
    command_names: &[String],
    revolute: bool,
    obs: &[Observation],
) -> String {
    let unit = if revolute { "deg" } else { "mm" };
    let mut s = String::new();
    let pose_kind = matches!(obs.first().map(|o| &o.measured), Some(Measured::Pose(_)));
    let npts = match obs.first().map(|o| &o.measured) {
        Some(Measured::Points(p)) => p.len(),
        _ => 0,
    };
    let mut head = vec!["pose".to_string()];
    head.extend(command_names.iter().map(|c| format!("{c}_{unit}")));
    let with_std = obs.iter().all(|o| o.std.is_some()) && !obs.is_empty();
    if pose_kind {
        head.extend(POSE_COLS.iter().map(|c| c.to_string()));
        if with_std {
            head.extend(POSE_STD.iter().map(|c| c.to_string()));
        }
    } else {
        for k in 1..=npts {
            head.extend(["x", "y", "z"].map(|a| format!("m{k}{a}_mm")));
        }
        if with_std {
            for k in 1..=npts {
                head.extend(["x", "y", "z"].map(|a| format!("m{k}{a}_std_mm")));
            }
        }
    }
    s.push_str(&head.join(","));
    s.push('\n');
    for o in obs {
        s.push_str(&o.id);
        for c in &o.commands {
            let v = if revolute { c.to_degrees() } else { *c };
            write!(s, ",{v:.10}").unwrap();
        }
        match &o.measured {
            Measured::Pose(p) => {
                let t = p.translation.vector;
                let q = p.rotation.quaternion();
                write!(
                    s,
                    ",{:.6},{:.6},{:.6},{:.12},{:.12},{:.12},{:.12}",
                    t.x, t.y, t.z, q.w, q.i, q.j, q.k
                )
                .unwrap();
            }
            Measured::Points(pts) => {
                for p in pts {
                    write!(s, ",{:.6},{:.6},{:.6}", p.x, p.y, p.z).unwrap();
                }
            }
        }
        if with_std {
            let sd = o.std.as_ref().expect("all");
            for (i, v) in sd.iter().enumerate() {
                let v = if pose_kind && i >= 3 {
                    v.to_degrees()
                } else {
                    *v
                };
                write!(s, ",{v:.8}").unwrap();
            }
        }
        s.push('\n');
    }
    s
}

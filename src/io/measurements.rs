//! measurements.csv: what the tracker saw, one row per visit: the commands
//! sent and the reflectors in `{R_w}`; a lost reflector drops its pose.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::Vector3;

use crate::error::{Error, Result};
use crate::measurement::{MeasurementRow, RawMeasurement};
use crate::robot::Model;

use super::commands::{
    check_prismatic_not_metres, command_columns, read_command_values, to_file_units,
    write_command_values,
};
use super::csv::*;

/// What a measurements file held: the usable rows and the warnings (lost reflectors).
#[derive(Debug, Clone)]
pub struct Measurements {
    /// The usable rows, in file order; every row of a pose that lost a reflector is left out.
    pub rows: Vec<MeasurementRow>,
    /// One warning per lost reflector (`file:line`, the pose left out, the reflector).
    pub warnings: Vec<String>,
}

fn point_columns(model: &Model) -> Vec<String> {
    (1..=model.points.len())
        .flat_map(|k| ["x", "y", "z"].map(|a| format!("m{k}{a}_mm")))
        .collect()
}

/// The header of measurements.csv for a model.
pub fn measurement_columns(model: &Model) -> Vec<String> {
    let mut cols = vec!["pose".to_string(), "rep".to_string()];
    cols.extend(command_columns(model));
    cols.extend(point_columns(model));
    cols
}

/// Formats measurements.csv; a lost point (None) is written as empty fields.
pub fn format_measurements(model: &Model, rows: &[RawMeasurement]) -> String {
    let mut s = measurement_columns(model).join(",") + "\n";
    for (id, rep, cmd, pts) in rows {
        write!(s, "{id},{rep}").unwrap();
        write_command_values(&mut s, model, cmd);
        for p in pts {
            match p {
                Some(p) => write!(s, ",{:.6},{:.6},{:.6}", p.x, p.y, p.z).unwrap(),
                None => s.push_str(",,,"),
            }
        }
        s.push('\n');
    }
    s
}

/// Parses measurements.csv text. A pose with a lost reflector (empty point)
/// is left out whole, with a warning naming it.
pub fn parse_measurements(model: &Model, text: &str, file: &str) -> Result<Measurements> {
    let cols = measurement_columns(model);
    let t = Table::parse(text, file, &cols)?;
    let cc = command_columns(model);
    let pc = point_columns(model);
    let mut seen = HashSet::new();
    let mut rows = Vec::with_capacity(t.lines.len());
    let mut lost: Vec<(String, usize, String)> = Vec::new();
    let mut coords = Vec::new();
    for line in &t.lines {
        let id = t.id(line)?;
        let rep_text = t.text(line, "rep");
        let rep: u32 = rep_text.parse().map_err(|_| Error::Data {
            file: file.into(),
            line: line.number,
            column: "rep".into(),
            reason: format!("'{rep_text}' is not a repeat number"),
        })?;
        if !seen.insert((id.clone(), rep)) {
            return Err(Error::Data {
                file: file.into(),
                line: line.number,
                column: "rep".into(),
                reason: format!("duplicate (pose, rep) = ({id}, {rep})"),
            });
        }
        let commands = read_command_values(&t, line, model, &cc)?;
        let mut points = Vec::with_capacity(model.points.len());
        let mut missing = None;
        for k in 0..model.points.len() {
            let xyz: Vec<Option<f64>> = (0..3)
                .map(|a| t.number(line, &pc[3 * k + a], true))
                .collect::<Result<_>>()?;
            match (xyz[0], xyz[1], xyz[2]) {
                (Some(x), Some(y), Some(z)) => {
                    coords.extend([x, y, z]);
                    points.push(Vector3::new(x, y, z));
                }
                (None, None, None) => missing = Some(k + 1),
                _ => {
                    let col = (0..3)
                        .find(|&a| xyz[a].is_none())
                        .map(|a| pc[3 * k + a].clone())
                        .unwrap_or_default();
                    return Err(Error::Data {
                        file: file.into(),
                        line: line.number,
                        column: col,
                        reason: "partly empty point".into(),
                    });
                }
            }
        }
        if let Some(k) = missing {
            lost.push((id.clone(), line.number, format!("m{k}")));
        }
        rows.push(MeasurementRow {
            id,
            rep,
            commands,
            points,
        });
    }
    t.check_not_metres(
        &pc,
        coords.iter().fold(0.0, |a: f64, v| a.max(v.abs())),
        t.lines[0].number,
    )?;
    let all: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| to_file_units(model, &r.commands))
        .collect();
    check_prismatic_not_metres(&t, model, &cc, &all)?;
    let lost_ids: HashSet<&String> = lost.iter().map(|(id, _, _)| id).collect();
    let warnings = lost
        .iter()
        .map(|(id, line, point)| {
            format!("{file}:{line}: pose '{id}' left out: reflector {point} lost")
        })
        .collect();
    let rows: Vec<MeasurementRow> = rows
        .into_iter()
        .filter(|r| !lost_ids.contains(&r.id))
        .collect();
    if rows.is_empty() {
        return Err(Error::File {
            file: file.into(),
            reason: "no pose left after dropping lost reflectors".into(),
        });
    }
    Ok(Measurements { rows, warnings })
}

/// Reads measurements.csv.
pub fn read_measurements(model: &Model, path: &Path) -> Result<Measurements> {
    parse_measurements(model, &read_text(path)?, &path.display().to_string())
}

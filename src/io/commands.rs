//! commands.csv: joint commands in the robot's command order, `{joint}_{mm|deg}`.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::Result;
use crate::kinematics::CommandRow;
use crate::robot::{Model, Unit};

use super::csv::*;

/// The command column names of a model: `{joint}_{mm|deg}` in command order.
pub fn command_columns(model: &Model) -> Vec<String> {
    model
        .actuated_joints()
        .map(|j| {
            format!(
                "{}_{}",
                j.name,
                if j.unit() == Unit::Mm { "mm" } else { "deg" }
            )
        })
        .collect()
}

pub(crate) fn to_file_units(model: &Model, c: &[f64]) -> Vec<f64> {
    c.iter()
        .zip(model.actuated_joints())
        .map(|(v, j)| {
            if j.unit() == Unit::Rad {
                v.to_degrees()
            } else {
                *v
            }
        })
        .collect()
}

pub(crate) fn write_command_values(s: &mut String, model: &Model, c: &[f64]) {
    for (v, j) in to_file_units(model, c).iter().zip(model.actuated_joints()) {
        if j.unit() == Unit::Mm {
            write!(s, ",{v:.7}").unwrap();
        } else {
            write!(s, ",{v:.10}").unwrap();
        }
    }
}

/// Formats commands.csv.
pub fn format_commands(model: &Model, rows: &[CommandRow]) -> String {
    let mut s = command_header(model);
    append_commands(&mut s, model, rows);
    s
}

/// The header line of commands.csv.
pub fn command_header(model: &Model) -> String {
    format!("pose,{}\n", command_columns(model).join(","))
}

/// Appends rows of commands.csv (no header).
pub fn append_commands(s: &mut String, model: &Model, rows: &[CommandRow]) {
    for r in rows {
        s.push_str(&r.id);
        write_command_values(s, model, &r.commands);
        s.push('\n');
    }
}

pub(crate) fn read_command_values(
    t: &Table,
    line: &Line,
    model: &Model,
    cols: &[String],
) -> Result<Vec<f64>> {
    cols.iter()
        .zip(model.actuated_joints())
        .map(|(c, j)| {
            t.required(line, c).map(|v| {
                if j.unit() == Unit::Rad {
                    v.to_radians()
                } else {
                    v
                }
            })
        })
        .collect()
}

pub(crate) fn check_prismatic_not_metres(
    t: &Table,
    model: &Model,
    cols: &[String],
    rows: &[Vec<f64>],
) -> Result<()> {
    let mm: Vec<usize> = model
        .actuated_joints()
        .enumerate()
        .filter(|(_, j)| j.unit() == Unit::Mm)
        .map(|(i, _)| i)
        .collect();
    if mm.is_empty() {
        return Ok(());
    }
    let max = rows
        .iter()
        .flat_map(|r| mm.iter().map(move |&i| r[i].abs()))
        .fold(0.0, f64::max);
    let names: Vec<String> = mm.iter().map(|&i| cols[i].clone()).collect();
    t.check_not_metres(&names, max, t.lines[0].number)
}

/// Parses commands.csv text.
pub fn parse_commands(model: &Model, text: &str, file: &str) -> Result<Vec<CommandRow>> {
    let cc = command_columns(model);
    let mut cols = vec!["pose".to_string()];
    cols.extend(cc.iter().cloned());
    let t = Table::parse(text, file, &cols)?;
    let mut seen = crate::io::csv::IdSet::default();
    let mut out = Vec::with_capacity(t.lines.len());
    for line in &t.lines {
        let id = t.unique_id(line, &mut seen)?;
        out.push(CommandRow {
            id,
            commands: read_command_values(&t, line, model, &cc)?,
        });
    }
    let all: Vec<Vec<f64>> = out
        .iter()
        .map(|r| to_file_units(model, &r.commands))
        .collect();
    check_prismatic_not_metres(&t, model, &cc, &all)?;
    Ok(out)
}

/// Reads commands.csv.
pub fn read_commands(model: &Model, path: &Path) -> Result<Vec<CommandRow>> {
    parse_commands(model, &read_text(path)?, &path.display().to_string())
}

//! truth.toml / params.toml: every source error by canonical name (mm, deg),
//! standard errors and the unidentifiable list.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::robot::{Model, Unit};

use super::csv::*;

/// A source-error parameter file: values in canonical order (mm, rad inside),
/// optional standard errors, and the parameters marked unidentifiable.
#[derive(Debug, Clone)]
pub struct ParameterFile {
    /// Name of the robot the values belong to (checked against the model's when read).
    pub robot: String,
    /// Every source error, canonical order (mm, rad inside; mm and deg in the file).
    pub values: Vec<f64>,
    /// Standard error of each identified parameter (mm, rad), None elsewhere.
    pub standard_errors: Vec<Option<f64>>,
    /// Canonical indices of parameters this data could not identify (written as 0).
    pub unidentifiable: Vec<usize>,
    /// Free text of how it was made.
    pub comment: String,
}

fn to_file_unit(model: &Model, i: usize, v: f64) -> f64 {
    if model.parameters[i].unit == Unit::Rad {
        v.to_degrees()
    } else {
        v
    }
}

/// `s` as a TOML basic string, quoted and escaped.
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// Formats a parameter file (TOML; canonical names; mm and deg). Every
/// value is finite by construction ([`ParameterFile::new`] checks it).
pub fn format_parameters(model: &Model, p: &ParameterFile) -> String {
    let mut s = String::new();
    for line in p.comment.lines() {
        writeln!(s, "# {line}").unwrap();
    }
    let names: Vec<String> = p
        .unidentifiable
        .iter()
        .map(|&i| toml_string(&model.parameters[i].name))
        .collect();
    writeln!(
        s,
        "robot = {}\nunits = \"mm and deg\"\nunidentifiable = [{}]\n\n[values]",
        toml_string(&p.robot),
        names.join(", ")
    )
    .unwrap();
    for (i, par) in model.parameters.iter().enumerate() {
        writeln!(
            s,
            "\"{}\" = {:.12e}",
            par.name,
            to_file_unit(model, i, p.values[i])
        )
        .unwrap();
    }
    if p.standard_errors.iter().any(Option::is_some) {
        s.push_str("\n[standard_errors]\n");
        for (i, se) in p.standard_errors.iter().enumerate() {
            if let Some(se) = se {
                writeln!(
                    s,
                    "\"{}\" = {:.6e}",
                    model.parameters[i].name,
                    to_file_unit(model, i, *se)
                )
                .unwrap();
            }
        }
    }
    s
}

/// Parses a parameter file for `model`. Every parameter must be present once.
pub fn parse_parameters(model: &Model, text: &str, file: &str) -> Result<ParameterFile> {
    let bad = |reason: String| Error::File {
        file: file.into(),
        reason,
    };
    let doc: toml::Table = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
    let robot = doc
        .get("robot")
        .and_then(|v| v.as_str())
        .unwrap_or("")
        .to_string();
    if !robot.is_empty() && robot != model.name {
        return Err(bad(format!(
            "parameters of robot '{robot}', not of '{}'",
            model.name
        )));
    }
    if let Some(u) = doc.get("units").and_then(|v| v.as_str()) {
        if u != "mm and deg" {
            return Err(bad(format!("units '{u}': only \"mm and deg\" is read")));
        }
    }
    let read_table = |key: &str, required: bool| -> Result<Vec<Option<f64>>> {
        let mut out = vec![None; model.n_parameters()];
        let Some(t) = doc.get(key) else {
            return if required {
                Err(bad(format!("no [{key}] table")))
            } else {
                Ok(out)
            };
        };
        let t = t
            .as_table()
            .ok_or_else(|| bad(format!("'{key}' is not a table")))?;
        for (name, v) in t {
            let i = model.parameter_index(name).ok_or_else(|| {
                bad(format!(
                    "[{key}] '{name}' is not a parameter of {}",
                    model.name
                ))
            })?;
            let x = v
                .as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .ok_or_else(|| bad(format!("[{key}] '{name}' is not a number")))?;
            if !x.is_finite() {
                return Err(bad(format!("[{key}] '{name}' is not finite")));
            }
            out[i] = Some(if model.parameters[i].unit == Unit::Rad {
                x.to_radians()
            } else {
                x
            });
        }
        if required {
            if let Some(i) = out.iter().position(Option::is_none) {
                return Err(bad(format!("[{key}] lacks '{}'", model.parameters[i].name)));
            }
        }
        Ok(out)
    };
    let values: Vec<f64> = read_table("values", true)?
        .into_iter()
        .map(|v| v.expect("required"))
        .collect();
    let standard_errors = read_table("standard_errors", false)?;
    let mut unidentifiable = Vec::new();
    if let Some(list) = doc.get("unidentifiable").and_then(|v| v.as_array()) {
        for v in list {
            let name = v
                .as_str()
                .ok_or_else(|| bad("unidentifiable: not a name".into()))?;
            unidentifiable.push(
                model
                    .parameter_index(name)
                    .ok_or_else(|| bad(format!("unidentifiable: '{name}' is not a parameter")))?,
            );
        }
    }
    Ok(ParameterFile {
        robot: model.name.clone(),
        values,
        standard_errors,
        unidentifiable,
        comment: String::new(),
    })
}

/// Reads a parameter file.
pub fn read_parameters(model: &Model, path: &Path) -> Result<ParameterFile> {
    parse_parameters(model, &read_text(path)?, &path.display().to_string())
}

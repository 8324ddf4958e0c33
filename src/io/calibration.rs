//! Parameter files of a [`Calibration`]: the usual `params.toml` (every
//! source error by canonical name, mm and deg) plus
//! - `fingerprint`: [`Model::fingerprint`] of the robot it was made for
//!   (checked on reading: a file of another robot, or of the same name with
//!   other nominal frames, is refused);
//! - `robot_source`: the `--robot` it was made with (used when `--robot` is not given);
//! - `[nongeometric]`: the non-geometric terms by name
//!   (`compliance.<joint>` in deg/(N·m); `cyclic_sin.<joint>`,
//!   `cyclic_cos.<joint>` of order 1 and `cyclic_sin_<n>.<joint>`,
//!   `cyclic_cos_<n>.<joint>` of order n > 1, in deg).
//!
//! Registration results live in the source errors of the first transform
//! (the base: `{R_0}` = `base_in_world · exp(δζ_01)`) and of the last one
//! (the target in the flange), so the file alone places the robot.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::identification::general::Calibration;
use crate::io::{format_parameters, parse_parameters, ParameterFile};
use crate::kinematics::nongeometric::Term;
use crate::robot::Model;

/// Formats a calibration as a parameter file.
pub fn format_calibration(
    model: &Model,
    cal: &Calibration,
    estimated: &[usize],
    robot_source: &str,
    comment: &str,
) -> String {
    let file = ParameterFile {
        robot: model.name.clone(),
        values: cal.values.clone(),
        standard_errors: vec![None; model.n_parameters()],
        // not estimated and left at zero; the registration's base and target
        // errors are not estimated by LM when another column carries them,
        // but they hold the closed-form value and are not listed
        unidentifiable: (0..model.n_parameters())
            .filter(|i| !estimated.contains(i) && cal.values[*i] == 0.0)
            .collect(),
        comment: comment.to_string(),
    };
    let mut s = format_parameters(model, &file);
    // top-level keys must precede the tables: insert after the `units` line
    let head = format!(
        "fingerprint = \"{}\"\nrobot_source = \"{}\"\n",
        model.fingerprint(),
        robot_source.replace('\\', "/").replace('"', "")
    );
    if let Some(i) = s.find("units = ") {
        s.insert_str(i, &head);
    }
    if !cal.terms.is_empty() {
        s.push_str("\n[nongeometric]\n");
        for (t, v) in cal.terms.iter().zip(&cal.extra) {
            writeln!(s, "\"{}\" = {:.12e}", t.name(model), v.to_degrees()).unwrap();
        }
    }
    s
}

/// The robot a parameter file names (`robot_source`, else `robot`).
pub fn robot_of(text: &str, file: &str) -> Result<String> {
    let doc: toml::Table = toml::from_str(text).map_err(|e| Error::Toml {
        file: file.into(),
        reason: e.to_string(),
    })?;
    doc.get("robot_source")
        .or_else(|| doc.get("robot"))
        .and_then(|v| v.as_str())
        .map(str::to_string)
        .ok_or_else(|| Error::File {
            file: file.into(),
            reason: "names no robot (robot_source or robot); pass --robot".into(),
        })
}

/// Parses a parameter file into a calibration of `model`.
pub fn parse_calibration(model: &Model, text: &str, file: &str) -> Result<Calibration> {
    let p = parse_parameters(model, text, file)?;
    let doc: toml::Table = toml::from_str(text).map_err(|e| Error::Toml {
        file: file.into(),
        reason: e.to_string(),
    })?;
    if let Some(f) = doc.get("fingerprint").and_then(|v| v.as_str()) {
        if f != model.fingerprint() {
            return Err(Error::File {
                file: file.into(),
                reason: format!(
                    "made for another robot description (fingerprint {f}, robot '{}' has {}): its nominal frames differ",
                    model.name,
                    model.fingerprint()
                ),
            });
        }
    }
    let mut terms = Vec::new();
    let mut extra = Vec::new();
    if let Some(t) = doc.get("nongeometric") {
        let t = t.as_table().ok_or_else(|| Error::File {
            file: file.into(),
            reason: "'nongeometric' is not a table".into(),
        })?;
        for (name, v) in t {
            let term = Term::parse(model, name).ok_or_else(|| Error::File {
                file: file.into(),
                reason: format!(
                    "[nongeometric] '{name}' is not a term of {} (compliance.<joint>, cyclic_sin.<joint>, cyclic_cos.<joint>, cyclic_sin_<n>.<joint>, cyclic_cos_<n>.<joint>)",
                    model.name
                ),
            })?;
            let x = v
                .as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .filter(|x| x.is_finite())
                .ok_or_else(|| Error::File {
                    file: file.into(),
                    reason: format!("[nongeometric] '{name}' is not a finite number"),
                })?;
            if matches!(term, Term::Compliance { .. }) && model.setup.links.is_empty() {
                return Err(Error::File {
                    file: file.into(),
                    reason: format!("'{name}': robot '{}' gives no link masses", model.name),
                });
            }
            terms.push(term);
            extra.push(x.to_radians());
        }
    }
    Ok(Calibration {
        values: p.values,
        terms,
        extra,
    })
}

/// Reads a parameter file into a calibration.
pub fn read_calibration(model: &Model, path: &Path) -> Result<Calibration> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.display().to_string(),
        cause: e,
    })?;
    parse_calibration(model, &text, &path.display().to_string())
}

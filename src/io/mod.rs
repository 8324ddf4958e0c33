//! The files users exchange with kinecal (`shared/design/formats.md`):
//! poses.csv, commands.csv, measurements.csv — read and written here only.
//!
//! Plain CSV with a header row; every column names its unit; `#` starts a
//! comment line; blank lines are skipped; columns match by name in any order.
//! Every bad input is an [`Error::Data`] naming file, line and column.

pub mod covariance;

use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::kinematics::{CommandRow, TargetPose};
use crate::measurement::{MeasurementRow, RawMeasurement};
use crate::robot::{Model, Unit};
use crate::se3::{exp_so3, log_so3, pose_from_parts, rotation_matrix, Pose};

/// Below this every |coordinate| of a mm file looks like metres.
const METRES_SUSPECT: f64 = 5.0;

/// One parsed data line.
#[derive(Debug, Clone)]
struct Line {
    number: usize,
    fields: Vec<String>,
}

/// A parsed CSV table with its header.
#[derive(Debug)]
struct Table {
    file: String,
    columns: Vec<String>,
    lines: Vec<Line>,
}

/// Whether a raw line carries data (not blank, not a `#` comment).
fn is_data(raw: &str) -> bool {
    let t = raw.trim();
    !t.is_empty() && !t.starts_with('#')
}

fn split_fields(raw: &str) -> Vec<String> {
    raw.trim()
        .split(',')
        .map(|f| f.trim().to_string())
        .collect()
}

impl Table {
    /// A table with the header on line `number`, checked against `expected`.
    fn with_header(file: &str, expected: &[String], raw: &str, number: usize) -> Result<Table> {
        let err = |column: &str, reason: String| Error::Data {
            file: file.to_string(),
            line: number,
            column: column.to_string(),
            reason,
        };
        let fields = split_fields(raw);
        for f in &fields {
            if !expected.contains(f) {
                return Err(err(
                    f,
                    format!("unknown column (expected: {})", expected.join(",")),
                ));
            }
        }
        for e in expected {
            if !fields.contains(e) {
                return Err(err(e, "missing column".into()));
            }
        }
        let mut seen = HashSet::new();
        for f in &fields {
            if !seen.insert(f) {
                return Err(err(f, "duplicate column".into()));
            }
        }
        Ok(Table {
            file: file.to_string(),
            columns: fields,
            lines: Vec::new(),
        })
    }

    /// Adds data line `number`; `last_unterminated` when it is the file's last
    /// line and has no newline (a truncated write).
    fn push(&mut self, raw: &str, number: usize, last_unterminated: bool) -> Result<()> {
        let fields = split_fields(raw);
        let n = self.columns.len();
        if fields.len() != n {
            let column = self
                .columns
                .get(fields.len().min(n - 1))
                .cloned()
                .unwrap_or_default();
            let reason = if last_unterminated && fields.len() < n {
                format!("truncated last line: {} of {n} fields", fields.len())
            } else {
                format!("{} fields, the header has {n}", fields.len())
            };
            return Err(Error::Data {
                file: self.file.clone(),
                line: number,
                column,
                reason,
            });
        }
        self.lines.push(Line { number, fields });
        Ok(())
    }

    fn empty_file(file: &str) -> Error {
        Error::File {
            file: file.to_string(),
            reason: "empty file: no header".into(),
        }
    }

    fn no_rows(file: &str) -> Error {
        Error::File {
            file: file.to_string(),
            reason: "no data rows".into(),
        }
    }

    fn parse(text: &str, file: &str, expected: &[String]) -> Result<Table> {
        // a UTF-8 byte-order mark (spreadsheet exports) is not part of the first column's name
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let ends_with_newline = text.ends_with('\n');
        let all: Vec<&str> = text.lines().collect();
        let mut table: Option<Table> = None;
        for (i, raw) in all.iter().enumerate().filter(|(_, r)| is_data(r)) {
            match table.as_mut() {
                None => table = Some(Table::with_header(file, expected, raw, i + 1)?),
                Some(t) => t.push(raw, i + 1, i + 1 == all.len() && !ends_with_newline)?,
            }
        }
        let table = table.ok_or_else(|| Table::empty_file(file))?;
        if table.lines.is_empty() {
            return Err(Table::no_rows(file));
        }
        Ok(table)
    }

    fn index(&self, column: &str) -> usize {
        self.columns
            .iter()
            .position(|c| c == column)
            .expect("checked by parse")
    }

    fn text<'a>(&self, line: &'a Line, column: &str) -> &'a str {
        &line.fields[self.index(column)]
    }

    /// A finite number, or None for an empty field when `optional`.
    fn number(&self, line: &Line, column: &str, optional: bool) -> Result<Option<f64>> {
        let s = self.text(line, column);
        let err = |reason: String| Error::Data {
            file: self.file.clone(),
            line: line.number,
            column: column.into(),
            reason,
        };
        if s.is_empty() {
            return if optional {
                Ok(None)
            } else {
                Err(err("empty value".into()))
            };
        }
        let v: f64 = s
            .parse()
            .map_err(|_| err(format!("'{s}' is not a number")))?;
        if !v.is_finite() {
            return Err(err(format!("'{s}' is not finite")));
        }
        Ok(Some(v))
    }

    fn required(&self, line: &Line, column: &str) -> Result<f64> {
        Ok(self.number(line, column, false)?.expect("required"))
    }

    fn id(&self, line: &Line) -> Result<String> {
        let s = self.text(line, "pose");
        if s.is_empty() {
            return Err(Error::Data {
                file: self.file.clone(),
                line: line.number,
                column: "pose".into(),
                reason: "empty pose id".into(),
            });
        }
        Ok(s.to_string())
    }

    /// The pose id of a line, refusing one already seen in this file.
    fn unique_id(&self, line: &Line, seen: &mut HashSet<String>) -> Result<String> {
        let id = self.id(line)?;
        if !seen.insert(id.clone()) {
            return Err(Error::Data {
                file: self.file.clone(),
                line: line.number,
                column: "pose".into(),
                reason: format!("duplicate pose '{id}'"),
            });
        }
        Ok(id)
    }

    /// Refuses a file whose mm columns all look like metres (`max` is the
    /// largest |value| among them; `line` the first data line).
    fn check_not_metres(&self, columns: &[String], max: f64, line: usize) -> Result<()> {
        if max > 0.0 && max < METRES_SUSPECT {
            return Err(Error::Data {
                file: self.file.clone(),
                line,
                column: columns.join(","),
                reason: format!("every |value| is below {METRES_SUSPECT} (largest {max}): these look like metres, mm are expected"),
            });
        }
        Ok(())
    }
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.display().to_string(),
        source: e,
    })
}

/// Writes `content` to `path`, refusing to overwrite an existing file unless `force`.
pub fn write_new(path: &Path, content: &str, force: bool) -> Result<()> {
    if path.exists() && !force {
        return Err(Error::Exists {
            path: path.display().to_string(),
        });
    }
    // written beside and renamed over: an interrupted write never truncates the old file
    let tmp = std::path::PathBuf::from(format!("{}.kinecal-partial", path.display()));
    std::fs::write(&tmp, content)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            Error::Io {
                path: path.display().to_string(),
                source: e,
            }
        })
}

// ---------------------------------------------------------------- poses.csv

const POSE_COLUMNS: [&str; 7] = ["pose", "x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"];

/// Writes poses.csv; orientation as the rotation vector (deg) of `R R_refᵀ`.
pub fn format_poses(poses: &[TargetPose], reference: &Pose) -> String {
    let mut s = POSE_COLUMNS.join(",") + "\n";
    let rref = rotation_matrix(reference);
    for p in poses {
        let t = p.pose.translation.vector;
        let r = log_so3(&(rotation_matrix(&p.pose) * rref.transpose())).map(f64::to_degrees);
        writeln!(
            s,
            "{},{:.6},{:.6},{:.6},{:.9},{:.9},{:.9}",
            p.id, t.x, t.y, t.z, r.x, r.y, r.z
        )
        .unwrap();
    }
    s
}

/// Parses poses.csv text.
pub fn parse_poses(text: &str, file: &str, reference: &Pose) -> Result<Vec<TargetPose>> {
    let t = Table::parse(text, file, &pose_columns())?;
    let rref = rotation_matrix(reference);
    let mut seen = HashSet::new();
    let mut coords = 0.0f64;
    let out = t
        .lines
        .iter()
        .map(|line| target_pose(&t, line, &rref, &mut seen, &mut coords))
        .collect::<Result<_>>()?;
    t.check_not_metres(&pose_columns()[1..4], coords, t.lines[0].number)?;
    Ok(out)
}

fn pose_columns() -> Vec<String> {
    POSE_COLUMNS.iter().map(|c| c.to_string()).collect()
}

/// One target pose from a line; tracks seen ids and the largest |coordinate|.
fn target_pose(
    t: &Table,
    line: &Line,
    rref: &Matrix3<f64>,
    seen: &mut HashSet<String>,
    max_coord: &mut f64,
) -> Result<TargetPose> {
    let id = t.unique_id(line, seen)?;
    let v: Vec<f64> = POSE_COLUMNS[1..]
        .iter()
        .map(|c| t.required(line, c))
        .collect::<Result<_>>()?;
    *max_coord = v[..3].iter().fold(*max_coord, |a, x| a.max(x.abs()));
    let r = exp_so3(&Vector3::new(v[3], v[4], v[5]).map(f64::to_radians)) * rref;
    Ok(TargetPose {
        id,
        pose: pose_from_parts(&r, &Vector3::new(v[0], v[1], v[2])),
    })
}

/// Reads poses.csv.
pub fn read_poses(path: &Path, reference: &Pose) -> Result<Vec<TargetPose>> {
    parse_poses(&read_text(path)?, &path.display().to_string(), reference)
}

/// poses.csv read in chunks, for toolpaths too long to hold in memory: the
/// same checks as [`read_poses`], the whole-file ones (no rows, metres) in
/// [`PoseStream::finish`].
pub struct PoseStream {
    reader: std::io::BufReader<std::fs::File>,
    table: Table,
    number: usize,
    rref: Matrix3<f64>,
    seen: HashSet<String>,
    max_coord: f64,
    first_line: Option<usize>,
}

impl PoseStream {
    /// Opens `path` and reads up to its header.
    pub fn open(path: &Path, reference: &Pose) -> Result<Self> {
        use std::io::BufRead;
        let file = path.display().to_string();
        let f = std::fs::File::open(path).map_err(|e| Error::Io {
            path: file.clone(),
            source: e,
        })?;
        let mut reader = std::io::BufReader::new(f);
        let mut number = 0;
        let mut raw = String::new();
        loop {
            raw.clear();
            let n = reader.read_line(&mut raw).map_err(|e| Error::Io {
                path: file.clone(),
                source: e,
            })?;
            if n == 0 {
                return Err(Table::empty_file(&file));
            }
            number += 1;
            if is_data(&raw) {
                break;
            }
        }
        let header = raw.strip_prefix('\u{feff}').unwrap_or(&raw);
        let table = Table::with_header(&file, &pose_columns(), header, number)?;
        Ok(PoseStream {
            reader,
            table,
            number,
            rref: rotation_matrix(reference),
            seen: HashSet::new(),
            max_coord: 0.0,
            first_line: None,
        })
    }

    /// The next up to `n` poses; empty at the end of the file.
    pub fn next_chunk(&mut self, n: usize) -> Result<Vec<TargetPose>> {
        use std::io::BufRead;
        self.table.lines.clear();
        let mut raw = String::new();
        while self.table.lines.len() < n {
            raw.clear();
            let read = self.reader.read_line(&mut raw).map_err(|e| Error::Io {
                path: self.table.file.clone(),
                source: e,
            })?;
            if read == 0 {
                break;
            }
            self.number += 1;
            if is_data(&raw) {
                self.first_line.get_or_insert(self.number);
                self.table.push(&raw, self.number, !raw.ends_with('\n'))?;
            }
        }
        let t = &self.table;
        t.lines
            .iter()
            .map(|line| target_pose(t, line, &self.rref, &mut self.seen, &mut self.max_coord))
            .collect()
    }

    /// The whole-file checks, after the last chunk: returns the number of poses.
    pub fn finish(self) -> Result<usize> {
        let first = self
            .first_line
            .ok_or_else(|| Table::no_rows(&self.table.file))?;
        self.table
            .check_not_metres(&pose_columns()[1..4], self.max_coord, first)?;
        Ok(self.seen.len())
    }
}

// ------------------------------------------------------------- commands.csv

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

fn to_file_units(model: &Model, c: &[f64]) -> Vec<f64> {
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

fn write_command_values(s: &mut String, model: &Model, c: &[f64]) {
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

fn read_command_values(t: &Table, line: &Line, model: &Model, cols: &[String]) -> Result<Vec<f64>> {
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

fn check_prismatic_not_metres(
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
    let mut seen = HashSet::new();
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

// --------------------------------------------------------- measurements.csv

/// What a measurements file held: the usable rows and the warnings (lost reflectors).
#[derive(Debug, Clone)]
pub struct Measurements {
    pub rows: Vec<MeasurementRow>,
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

// ------------------------------------------------- truth.toml / params.toml

/// A source-error parameter file: values in canonical order (mm, rad inside),
/// optional standard errors, and the parameters marked unidentifiable.
#[derive(Debug, Clone)]
pub struct ParameterFile {
    pub robot: String,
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

/// Formats a parameter file (TOML; canonical names; mm and deg).
pub fn format_parameters(model: &Model, p: &ParameterFile) -> String {
    let mut s = String::new();
    for line in p.comment.lines() {
        writeln!(s, "# {line}").unwrap();
    }
    let names: Vec<String> = p
        .unidentifiable
        .iter()
        .map(|&i| format!("\"{}\"", model.parameters[i].name))
        .collect();
    writeln!(
        s,
        "robot = \"{}\"\nunits = \"mm and deg\"\nunidentifiable = [{}]\n\n[values]",
        p.robot,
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

//! poses.csv: target poses of `{R_m}` in `{R_w}` (position mm, rotation
//! vector from the reference orientation, deg), whole or streamed in chunks.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::kinematics::TargetPose;
use crate::se3::{exp_so3, log_so3, pose_from_parts, rotation_matrix, Pose};

use super::csv::*;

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
            cause: e,
        })?;
        let mut reader = std::io::BufReader::new(f);
        let mut number = 0;
        let mut raw = String::new();
        loop {
            raw.clear();
            let n = reader.read_line(&mut raw).map_err(|e| Error::Io {
                path: file.clone(),
                cause: e,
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
                cause: e,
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

//! poses.csv: target poses of `{R_m}` in `{R_w}` (position mm, rotation
//! vector from the reference orientation, deg), whole or streamed in chunks.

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
    let mut seen = crate::io::csv::IdSet::default();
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
    seen: &mut crate::io::csv::IdSet,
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

/// `path` opened and read up to its header: the reader, the (empty) table
/// of its columns, the header's line number.
fn open_header(path: &Path) -> Result<(std::io::BufReader<std::fs::File>, Table, usize)> {
    use std::io::BufRead;
    let file = path.display().to_string();
    let io = |e| Error::Io {
        path: file.clone(),
        cause: e,
    };
    let mut reader = std::io::BufReader::new(std::fs::File::open(path).map_err(io)?);
    let (mut raw, mut number) = (String::new(), 0);
    loop {
        raw.clear();
        if reader.read_line(&mut raw).map_err(io)? == 0 {
            return Err(Table::empty_file(&file));
        }
        number += 1;
        if is_data(&raw) {
            break;
        }
    }
    let header = strip_bom(&raw);
    let table = Table::with_header(&file, &pose_columns(), header, number)?;
    Ok((reader, table, number))
}

/// Records in `seen` (hashed) the pose ids of the data lines of `file`
/// before line `number` (already checked by the stream that asks), read
/// again line by line: memory does not grow with the lines before.
fn hash_ids_before(file: &str, number: usize, seen: &mut crate::io::csv::IdSet) -> Result<()> {
    use std::io::BufRead;
    let (mut reader, mut table, mut line_no) = open_header(Path::new(file))?;
    let mut raw = String::new();
    seen.hash_all(std::iter::empty::<&str>());
    while line_no + 1 < number {
        raw.clear();
        let read = reader.read_line(&mut raw).map_err(|e| Error::Io {
            path: file.to_string(),
            cause: e,
        })?;
        if read == 0 {
            break;
        }
        line_no += 1;
        if is_data(&raw) {
            table.lines.clear();
            table.push(&raw, line_no, !raw.ends_with('\n'))?;
            seen.insert(&table.id(&table.lines[0])?);
        }
    }
    Ok(())
}

/// poses.csv read in chunks, for toolpaths too long to hold in memory: the
/// same checks as [`read_poses`], the whole-file ones (no rows, metres) in
/// [`PoseStream::finish`].
pub struct PoseStream {
    reader: std::io::BufReader<std::fs::File>,
    table: Table,
    number: usize,
    rref: Matrix3<f64>,
    seen: crate::io::csv::IdSet,
    max_coord: f64,
    first_line: Option<usize>,
}

impl PoseStream {
    /// Opens `path` and reads up to its header.
    pub fn open(path: &Path, reference: &Pose) -> Result<Self> {
        let (reader, table, number) = open_header(path)?;
        Ok(PoseStream {
            reader,
            table,
            number,
            rref: rotation_matrix(reference),
            seen: crate::io::csv::IdSet::ordered(),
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
        let mut out = Vec::with_capacity(t.lines.len());
        for line in &t.lines {
            if self.seen.breaks_order(&t.id(line)?) {
                // the first id out of order: from here on every id is kept
                // (hashed), those before it read again from the file
                hash_ids_before(&t.file, line.number, &mut self.seen)?;
            }
            out.push(target_pose(
                t,
                line,
                &self.rref,
                &mut self.seen,
                &mut self.max_coord,
            )?);
        }
        Ok(out)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn stream_ids(name: &str, ids: &[&str]) -> Result<usize> {
        let path = std::env::temp_dir().join(format!("kinecal-{}-{name}.csv", std::process::id()));
        let mut text = String::from("pose,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n");
        for (k, id) in ids.iter().enumerate() {
            text.push_str(&format!("{id},{}.0,2.0,3.0,0,0,0\n", k + 10));
        }
        std::fs::write(&path, text).unwrap();
        let mut s = PoseStream::open(&path, &Pose::identity())?;
        let r = (|| {
            while !s.next_chunk(2)?.is_empty() {}
            s.finish()
        })();
        std::fs::remove_file(&path).unwrap();
        r
    }

    #[test]
    fn a_stream_finds_repeated_ids_in_order_or_not() {
        // increasing ids: the ordered mode, nothing kept but the last
        assert_eq!(
            stream_ids("inc", &["t1", "t2", "t3", "t4", "t5"]).unwrap(),
            5
        );
        // out of order but unique: hashed from the break on, the ids before read again
        assert_eq!(
            stream_ids("unordered", &["b", "c", "a", "d", "e"]).unwrap(),
            5
        );
        // a repeat of an id from before the break, and one after it
        for (name, ids, line) in [
            ("before", vec!["b", "c", "d", "a", "c"], 6),
            ("after", vec!["b", "c", "a", "e", "a"], 6),
            ("at-once", vec!["b", "c", "c"], 4),
        ] {
            let e = stream_ids(name, &ids).unwrap_err().to_string();
            assert!(
                e.contains("duplicate pose") && e.contains(&format!(".csv:{line}:")),
                "{name}: {e}"
            );
        }
    }
}

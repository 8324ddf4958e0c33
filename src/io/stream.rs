//! Compensating a toolpath file of any length: `poses.csv` is read in
//! chunks, each chunk compensated in parallel, and the commands streamed to
//! a partial file beside the output, renamed over it at the end. Memory is
//! bounded by the chunk, not by the file.
//!
//! A pose the robot cannot reach is reported by id and the others are still
//! written. A failed or cancelled run removes its partial file; a partial
//! file left by a run that was killed outright is replaced, with a warning.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use super::{append_commands, command_header, PoseStream};
use crate::compensation::Compensator;
use crate::error::{Error, Result};
use crate::robot::Model;

/// Poses read, compensated and written per chunk.
pub const CHUNK_POSES: usize = 10_000;

/// What [`compensate_file`] did.
#[derive(Debug)]
pub struct CompensationReport {
    /// Poses in the file.
    pub poses: usize,
    /// Poses whose commands were written.
    pub written: usize,
    /// The poses that could not be compensated, each naming its id.
    pub failures: Vec<Error>,
    /// Things the user should know (a stale partial file replaced).
    pub warnings: Vec<String>,
}

/// The partial file of an output: `OUT.kinecal-partial`.
pub fn partial_path(out: &Path) -> PathBuf {
    PathBuf::from(format!("{}.kinecal-partial", out.display()))
}

/// Data lines (not blank, not comments) of a text file, read in a stream:
/// the length of a progress bar.
pub fn count_data_lines(path: &Path) -> Result<u64> {
    use std::io::BufRead;
    let io = |e| Error::Io {
        path: path.display().to_string(),
        cause: e,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let mut n = 0u64;
    for line in std::io::BufReader::new(f).lines() {
        let line = line.map_err(io)?;
        let t = line.trim();
        if !t.is_empty() && !t.starts_with('#') {
            n += 1;
        }
    }
    Ok(n.saturating_sub(1))
}

/// Compensates every pose of `poses` with `comp` and writes the commands to
/// `out` (refused if it exists, unless `force`). `progress(n)` is called as
/// `n` more poses are done; setting `cancel` stops the run between chunks,
/// removes the partial file and returns [`Error::Interrupted`].
///
/// # Errors
/// [`Error::Exists`], a bad poses file (named by line), an I/O failure
/// naming the path, or [`Error::Interrupted`]. Poses that cannot be reached
/// are not errors: they are listed in the report, and the rest is written.
pub fn compensate_file(
    model: &Model,
    comp: &Compensator,
    poses: &Path,
    out: &Path,
    force: bool,
    progress: &(dyn Fn(u64) + Sync),
    cancel: &AtomicBool,
) -> Result<CompensationReport> {
    if out.exists() && !force {
        return Err(Error::Exists {
            path: out.display().to_string(),
        });
    }
    let partial = partial_path(out);
    let mut warnings = Vec::new();
    if partial.exists() {
        warnings.push(format!(
            "{} was left by an interrupted run; replaced",
            partial.display()
        ));
    }
    let result = write_partial(model, comp, poses, &partial, progress, cancel);
    let finish = |r: Result<CompensationReport>| -> Result<CompensationReport> {
        let mut report = r?;
        report.warnings = warnings;
        if out.exists() && !force {
            return Err(Error::Exists {
                path: out.display().to_string(),
            });
        }
        std::fs::rename(&partial, out).map_err(|e| Error::Io {
            path: out.display().to_string(),
            cause: e,
        })?;
        Ok(report)
    };
    let done = finish(result);
    if done.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    done
}

fn write_partial(
    model: &Model,
    comp: &Compensator,
    poses: &Path,
    partial: &Path,
    progress: &(dyn Fn(u64) + Sync),
    cancel: &AtomicBool,
) -> Result<CompensationReport> {
    let io = |e| Error::Io {
        path: partial.display().to_string(),
        cause: e,
    };
    let mut stream = PoseStream::open(poses, &model.reference_pose())?;
    let file = std::fs::File::create(partial).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    w.write_all(command_header(model).as_bytes()).map_err(io)?;
    let (mut written, mut failures) = (0, Vec::new());
    loop {
        if cancel.load(Ordering::Relaxed) {
            return Err(Error::Interrupted);
        }
        let chunk = stream.next_chunk(CHUNK_POSES)?;
        if chunk.is_empty() {
            break;
        }
        let mut rows = Vec::with_capacity(chunk.len());
        for r in comp.compensate_batch(&chunk, progress) {
            match r {
                Ok(row) => rows.push(row),
                Err(e) => failures.push(e),
            }
        }
        written += rows.len();
        let mut text = String::new();
        append_commands(&mut text, model, &rows);
        w.write_all(text.as_bytes()).map_err(io)?;
    }
    w.flush().map_err(io)?;
    w.into_inner()
        .map_err(|e| io(e.into_error()))?
        .sync_all()
        .map_err(io)?;
    let poses = stream.finish()?;
    Ok(CompensationReport {
        poses,
        written,
        failures,
        warnings: Vec::new(),
    })
}

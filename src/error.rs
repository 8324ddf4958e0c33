//! The library's error type. Every variant names what the user gave that is
//! wrong: the field, the file and line, the pose or the parameter.

use thiserror::Error;

/// Everything that can go wrong in kinecal's library.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum Error {
    /// A robot description that cannot describe a robot.
    #[error("robot description: {field}: {reason}")]
    Description { field: String, reason: String },
    /// A TOML document that does not parse.
    #[error("{file}: {reason}")]
    Toml { file: String, reason: String },
    /// A data file (CSV) with a bad value, header or line.
    #[error("{file}:{line}: column '{column}': {reason}")]
    Data {
        file: String,
        line: usize,
        column: String,
        reason: String,
    },
    /// A whole data file that is unusable (empty, no rows, wrong kind).
    #[error("{file}: {reason}")]
    File { file: String, reason: String },
    /// A target pose the robot cannot reach.
    #[error("pose '{pose}' is unreachable: {reason}")]
    Unreachable { pose: String, reason: String },
    /// A joint outside its limits.
    #[error("outside the workspace: {reason}")]
    Workspace { reason: String },
    /// The loop-closure equations did not converge or were singular.
    #[error("loop closure failed: {reason}")]
    Closure { reason: String },
    /// A measured point set that does not define a pose.
    #[error("pose '{pose}': {reason}")]
    Measurement { pose: String, reason: String },
    /// Data too poor to identify the parameters asked for.
    #[error("identification refused: {reason}")]
    Identification { reason: String },
    /// A parameter file that does not fit the robot.
    #[error("parameters: {reason}")]
    Parameters { reason: String },
    /// An option value that makes no sense.
    #[error("{option}: {reason}")]
    Option { option: String, reason: String },
    /// An output file that exists and was not to be overwritten.
    #[error("{path} exists; pass --force to overwrite it")]
    Exists { path: String },
    /// An operating-system I/O failure on a named file.
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// `Result` with kinecal's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn description(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Description {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

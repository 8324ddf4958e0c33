//! The library's error type. Every variant names what the user gave that is
//! wrong: the field, the file and line, the pose or the parameter.

use thiserror::Error;

/// Everything that can go wrong in kinecal's library.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum Error {
    /// A robot description that cannot describe a robot.
    #[error("robot description: {field}: {reason}")]
    Description {
        /// The field of the description at fault, as a path (e.g. `limbs[0] (L1).joints[2] (q3).name`).
        field: String,
        /// Why the field cannot describe a robot.
        reason: String,
    },
    /// A TOML document that does not parse.
    #[error("{file}: {reason}")]
    Toml {
        /// The TOML file, as the caller named it.
        file: String,
        /// The TOML parser's message (with line and column).
        reason: String,
    },
    /// A data file (CSV) with a bad value, header or line.
    #[error("{file}:{line}: column '{column}': {reason}")]
    Data {
        /// The data file, as the caller named it.
        file: String,
        /// The line of the file (1-based).
        line: usize,
        /// The column's header name (e.g. `pose`, `m1x_mm`).
        column: String,
        /// What is wrong with the value, header or line.
        reason: String,
    },
    /// A whole data file that is unusable (empty, no rows, wrong kind).
    #[error("{file}: {reason}")]
    File {
        /// The data file, as the caller named it.
        file: String,
        /// Why the whole file is unusable.
        reason: String,
    },
    /// A target pose the robot cannot reach.
    #[error("pose '{pose}' is unreachable: {reason}")]
    Unreachable {
        /// The id of the target pose.
        pose: String,
        /// Why it cannot be reached: the joint outside its limits (in its units) or the closure's failure.
        reason: String,
    },
    /// The pose at position `index` (0-based) of a set the robot cannot
    /// reach; [`Error::name_pose`] turns it into [`Error::Unreachable`] by id.
    #[error("pose #{} of the set is unreachable: {reason}", index + 1)]
    UnreachableInSet {
        /// Position of the pose in its set (0-based).
        index: usize,
        /// Why it cannot be reached.
        reason: String,
    },
    /// A joint outside its limits.
    #[error("outside the workspace: {reason}")]
    Workspace {
        /// The joint (`limb.joint`), its value and its limits (mm or deg).
        reason: String,
    },
    /// The loop-closure equations did not converge or were singular.
    #[error("loop closure failed: {reason}")]
    Closure {
        /// Why the Newton iteration on the closure stopped (divergence, singular closure Jacobian, overflow).
        reason: String,
    },
    /// A measured point set that does not define a pose.
    #[error("pose '{pose}': {reason}")]
    Measurement {
        /// The id of the measured pose.
        pose: String,
        /// Why its reference points give no pose, or why its repeats disagree.
        reason: String,
    },
    /// Data too poor to identify the parameters asked for.
    #[error("identification refused: {reason}")]
    Identification {
        /// Why: the rank of the data against the robot's irreducible set and the source errors it cannot identify, or no poses.
        reason: String,
    },
    /// A parameter file that does not fit the robot.
    #[error("parameters: {reason}")]
    Parameters {
        /// What does not fit: the number of values, a non-finite or out-of-range value, or another robot's name.
        reason: String,
    },
    /// An option value that makes no sense.
    #[error("{option}: {reason}")]
    Option {
        /// The option's name (e.g. `method`, `iterations`, `loops`).
        option: String,
        /// The value given and what is allowed.
        reason: String,
    },
    /// An output file that exists and was not to be overwritten.
    #[error("{path} exists and is kept (not overwritten)")]
    Exists {
        /// The output file's path.
        path: String,
    },
    /// A long run stopped on request (a signal) before it finished.
    #[error("interrupted; nothing written")]
    Interrupted,
    /// An operating-system I/O failure on a named file.
    #[error("{path}: {cause}")]
    Io {
        /// The file or folder.
        path: String,
        /// What the operating system said (shown once: not a `source`).
        cause: std::io::Error,
    },
}

/// A number as a message shows it: plain when moderate, in exponent form
/// when huge or tiny (1e300 is not printed digit by digit).
pub fn shown_number(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `Result` with kinecal's [`enum@Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Names the pose of an [`Error::UnreachableInSet`] by its id
    /// (`id(index)`); other errors pass unchanged.
    pub fn name_pose(self, id: impl Fn(usize) -> String) -> Self {
        match self {
            Error::UnreachableInSet { index, reason } => Error::Unreachable {
                pose: id(index),
                reason,
            },
            e => e,
        }
    }

    pub(crate) fn description(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Description {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

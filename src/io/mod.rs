//! The files users exchange with kinecal (`docs/formats.md`):
//! poses.csv, commands.csv, measurements.csv — read and written here only.
//!
//! Plain CSV with a header row; every column names its unit; `#` starts a
//! comment line; blank lines are skipped; columns match by name in any order.
//! Every bad input is an [`crate::Error::Data`] naming file, line and column.

pub mod calibration;
mod commands;
pub mod covariance;
pub(crate) mod csv;
pub mod import;
pub mod jacobian;
mod measurements;
pub mod observations;
pub mod parameter_files;
mod parameters;
mod poses;
pub mod profile;
pub mod stream;

pub use commands::*;
pub use csv::{shown, write_new, MAX_ID_CHARS, MAX_VALUE};
pub use measurements::*;
pub use parameters::*;
pub use poses::*;

//! # kinecal — kinematic calibration of serial and hybrid robots
//!
//! A library (no terminal I/O) behind the `kinecal` binary. It follows
//! Zhao et al., *Kinematic Calibration Based on the Multicollinearity
//! Diagnosis of a 6-DOF Polishing Hybrid Robot Using a Laser Tracker*
//! (Mathematical Problems in Engineering, 2018), cited as `Eq. (N)`.
//!
//! Conventions:
//! - units inside the code: mm and rad; files name their units (mm, deg);
//! - a twist is `(v; ω)` (translation first), a wrench `(f; m)`;
//! - `{R_w}` the workpiece/measurement frame, `{R_0}` the robot base,
//!   `{R_t}` the tool, `{R_m}` the measurement frame of the three reflectors;
//! - the pose error is `δρ = (dr; dθ)` of `{R_m}`, dr = position of M actual
//!   minus commanded, dθ = vee(log(R_a R_cᵀ)), both in `{R_w}`.
//!
//! Modules, in the order of a calibration (each imports only those above it):
//! 1. [`se3`] — SE(3)/SO(3), twists, wrenches, adjoint, exp/log;
//! 2. [`linalg`] — rank-revealing QR and thin SVD of stacked data;
//! 3. [`robot`] — the constant [`Model`], robots as data, built-ins;
//! 4. [`kinematics`] — the actual robot ([`Geometry`]), forward kinematics
//!    with loop closure ([`State`]);
//! 5. [`error_model`] — `B` (Eqs. (1)–(17)) and the identification Jacobian `H`;
//! 6. [`ik`] — inverse kinematics, Newton and closed form;
//! 7. [`plan`] — which poses to measure: grids on layers, tilts, the robot's
//!    reference excitation;
//! 8. [`measurement`] — full pose from reflectors (Eqs. (18)–(23)), averaging;
//! 9. [`identification`] — identifiability, diagnosis (Eqs. (28)–(30)),
//!    estimators (Eqs. (31)–(36));
//! 10. [`compensation`] — the compensator (Eq. (38)), iterated;
//! 11. [`study`] — the virtual robot and tracker, evaluation, the experiment;
//! 12. [`io`] — the CSV and TOML files (read and written only here);
//! 13. [`report`] — tables as text, JSON, the HTML report.

#![warn(missing_docs)]
pub mod compensation;
pub mod error;
pub mod error_model;
pub mod identification;
pub mod ik;
pub mod io;
pub mod kinematics;
pub mod linalg;
pub mod measurement;
pub mod plan;
pub mod report;
pub mod robot;
pub mod se3;
pub mod study;

pub use error::{Error, Result};
pub use kinematics::{forward_kinematics, Geometry, State};
pub use nalgebra;
pub use robot::{builtin::load_robot, Model};

//! # kinecal — kinematic calibration of serial and hybrid robots
//!
//! A library (no terminal I/O) behind the `kinecal` binary. It follows
//! Zhao et al., *Kinematic Calibration Based on the Multicollinearity
//! Diagnosis of a 6-DOF Polishing Hybrid Robot Using a Laser Tracker*
//! (Mathematical Problems in Engineering, 2018), cited as "paper eq. N".
//!
//! Conventions:
//! - units inside the code: mm and rad; files name their units (mm, deg);
//! - a twist is `(v; ω)` (translation first), a wrench `(f; m)`;
//! - `{R_w}` the workpiece/measurement frame, `{R_0}` the robot base,
//!   `{R_t}` the tool, `{R_m}` the measurement frame of the three reflectors;
//! - the pose error is `δρ = (dr; dθ)` of `{R_m}`, dr = position of M actual
//!   minus commanded, dθ = vee(log(R_a R_cᵀ)), both in `{R_w}`.
//!
//! Modules, in the order of a calibration: [`se3`] (the algebra), [`robot`]
//! (the constant model, robots as data), [`kinematics`] (actual forward and
//! inverse kinematics with loop closure), [`error_model`] (`B` and `H`),
//! [`identifiability`] (the irreducible source errors).

pub mod closed_form_ik;
pub mod compensation;
pub mod diagnosis;
pub mod error;
pub mod error_model;
pub mod evaluation;
pub mod experiment;
pub mod formats;
pub mod identifiability;
pub mod identification;
pub mod kinematics;
pub mod linalg;
pub mod measurement;
pub mod plan;
pub mod report;
pub mod rng;
pub mod robot;
pub mod se3;
pub mod simulation;

pub use error::{Error, Result};

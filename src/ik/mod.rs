//! Inverse kinematics: the commands that bring the measurement frame to a
//! target pose. [`newton`] works for any robot; [`closed_form`] solves the
//! nominal Tricept + spherical-wrist structure directly, and [`NominalIk`]
//! picks the closed form when the description has that structure.

pub mod closed_form;
pub mod damped;
pub mod limbwise;
pub mod newton;
pub mod ur_closed_form;

pub use closed_form::NominalIk;
pub use newton::{
    inverse_kinematics, inverse_kinematics_from, solve_command_step, IK_MAX_ITERATIONS, IK_TOL,
};

//! Calibration studies: measurement plans, the virtual robot and laser
//! tracker, accuracy statistics, and the paper's experiment
//! (measure-identify-compensate loops, Monte Carlo, estimator comparison).

pub mod checks;
pub mod compare;
pub mod evaluation;
pub mod experiment;
pub mod optimal;
pub mod predict;
pub mod simulation;

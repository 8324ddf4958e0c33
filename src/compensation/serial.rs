//! Compensation of a calibrated serial arm on real targets: for each target
//! pose, the commands that make the calibrated model (non-geometric terms
//! included) reach it, by damped least squares ([`damped_ik`]) from a seed:
//! - the given seed commands of the pose (e.g. the controller's joints), or
//! - the closed-form UR solution ([`UrIk`]) of the target on the nominal arm
//!   with the calibrated base and target frames, the branch nearest the
//!   home configuration, or
//! - the home configuration when the arm has no closed form.
//!
//! Every pose is tried; failures are returned one by one, so the caller
//! writes the rest and lists the failed ones.

use rayon::prelude::*;

use crate::error::Result;
use crate::identification::general::base_of;
use crate::ik::damped::damped_ik;
use crate::ik::ur_closed_form::UrIk;
use crate::kinematics::nongeometric::Calibration;
use crate::kinematics::{Geometry, TargetPose};
use crate::robot::Model;
use crate::se3::{exp_se3, Pose, Twist};

/// The target frame `{R_m}` in the flange frame that `cal` describes.
fn tool_of(model: &Model, cal: &Calibration) -> Pose {
    let l = &model.limbs[model.main];
    let n = l.joints.len();
    let s = model.structural_index(model.main, n);
    let t = l.transforms[n];
    t.inverse()
        * exp_se3(&Twist::from_column_slice(&cal.values[s..s + 6]))
        * t
        * model.tool_in_measurement.inverse()
}

/// The commands for every target; `seeds[k]` seeds target k when given.
pub fn compensate_serial(
    model: &Model,
    cal: &Calibration,
    targets: &[TargetPose],
    seeds: Option<&[Vec<f64>]>,
) -> Result<Vec<Result<Vec<f64>>>> {
    let geom = Geometry::new(model, &cal.values)?;
    let ur = UrIk::from_model(model);
    let x = base_of(model, &cal.values);
    let y = tool_of(model, cal);
    let home = model.home_commands();
    Ok(targets
        .par_iter()
        .enumerate()
        .map(|(k, t)| {
            let seed: Vec<f64> = match (seeds, &ur) {
                (Some(s), _) => s[k].clone(),
                (None, Some(ur)) => {
                    let flange = x.inverse() * t.pose * y.inverse();
                    ur.solve_near(&flange, &home)
                        .map(|q| q.to_vec())
                        .unwrap_or_else(|| home.clone())
                }
                (None, None) => home.clone(),
            };
            damped_ik(model, &geom, cal, &t.pose, &seed, &t.id)
        })
        .collect())
}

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

/// Fixed-point iteration on the nominal closed form: the flange target
/// `F` is corrected by what the calibrated robot misses,
/// `F ← F · G(q)⁻¹ · G*` (G the calibrated pose as a flange pose, G* the
/// target's), `q = UrIk(F)` on the branch nearest `start`. Near a wrist
/// singularity this moves joints 4 and 6 as far as needed, which a local
/// descent from a singular seed cannot.
#[allow(clippy::too_many_arguments)]
fn closed_form_seed(
    model: &Model,
    geom: &Geometry,
    cal: &Calibration,
    ur: &UrIk,
    x: &Pose,
    y: &Pose,
    target: &Pose,
    start: &[f64],
) -> Option<Vec<f64>> {
    let goal = x.inverse() * target * y.inverse();
    let mut f = goal;
    let mut q = ur.solve_near(&f, start)?.to_vec();
    for _ in 0..30 {
        let (s, _) = crate::kinematics::nongeometric::predict_state(model, geom, cal, &q).ok()?;
        let e = crate::kinematics::pose_error(target, &s.measurement);
        if e.fixed_rows::<3>(0).norm() < 1e-7 && e.fixed_rows::<3>(3).norm() < 1e-10 {
            break;
        }
        let g = x.inverse() * s.measurement * y.inverse();
        f = f * g.inverse() * goal;
        q = ur.solve_near(&f, &q)?.to_vec();
    }
    Some(q)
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
            let start = seeds.map_or(&home, |s| &s[k]);
            let seed = match &ur {
                Some(ur) => closed_form_seed(model, &geom, cal, ur, &x, &y, &t.pose, start)
                    .unwrap_or_else(|| start.clone()),
                None => start.clone(),
            };
            damped_ik(model, &geom, cal, &t.pose, &seed, &t.id)
        })
        .collect())
}

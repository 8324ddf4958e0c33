//! The analytic error model B against central finite differences of the
//! nonlinear actual-robot kinematics, at all 108 identification poses, about
//! the nominal robot and about an erroneous one (paper eqs. 1-17).

use kinecal::error_model::pose_error_jacobian;
use kinecal::kinematics::{forward_kinematics, inverse_kinematics, pose_error, Geometry};
use kinecal::plan::{grid_plan, identification_plan, PlanPose};
use kinecal::robot::{builtin::load_robot, Model, Unit};
use kinecal::simulation::{draw_truth, TruthSigmas};

/// Max over poses and columns of |B - FD| / scale, scale as in the issue:
/// the column's norm, or for a structurally zero column the largest column
/// norm of the same unit.
fn max_rel_dev(model: &Model, errors: &[f64], plan: &[PlanPose]) -> f64 {
    let nominal = Geometry::nominal(model);
    let geom = Geometry::new(model, errors).unwrap();
    let n = model.n_parameters();
    let mut worst: f64 = 0.0;
    let mut where_ = String::new();
    for p in plan {
        let (cmd, _) = inverse_kinematics(&nominal, &p.pose, None, &p.id).unwrap();
        let reference = p.pose;
        let s = forward_kinematics(&geom, &cmd, None).unwrap();
        let b = pose_error_jacobian(&geom, &s, &reference).unwrap();
        // structural zeros are decided on the nominal robot (the structure)
        let s0 = forward_kinematics(&nominal, &cmd, None).unwrap();
        let b0 = pose_error_jacobian(&nominal, &s0, &reference).unwrap();
        let mut fd = nalgebra::DMatrix::zeros(6, n);
        for j in 0..n {
            // Richardson-extrapolated central differences: O(h^4) truncation,
            // with steps large enough that the closure's rounding noise stays small.
            let h = if model.parameters[j].unit == Unit::Mm { 1e-1 } else { 1e-3 };
            let central = |h: f64| {
                let mut e = errors.to_vec();
                e[j] += h;
                let sp = forward_kinematics(&Geometry::new(model, &e).unwrap(), &cmd, Some(&s)).unwrap();
                e[j] -= 2.0 * h;
                let sm = forward_kinematics(&Geometry::new(model, &e).unwrap(), &cmd, Some(&s)).unwrap();
                (pose_error(&sp.measurement, &reference) - pose_error(&sm.measurement, &reference)) / (2.0 * h)
            };
            let d = (central(h / 2.0) * 4.0 - central(h)) / 3.0;
            fd.column_mut(j).copy_from(&d);
        }
        let unit_max = |u: Unit| {
            (0..n).filter(|&j| model.parameters[j].unit == u).map(|j| b.column(j).norm()).fold(0.0, f64::max)
        };
        let (mm, rad) = (unit_max(Unit::Mm), unit_max(Unit::Rad));
        for j in 0..n {
            let norm = b.column(j).norm();
            let same_unit = if model.parameters[j].unit == Unit::Mm { mm } else { rad };
            // Structurally zero: zero on the nominal robot. About an actual robot,
            // second-order effects of the errors leave such columns at 1e-7..1e-5 of
            // the largest, where the finite differences' own noise (about 1e-11 mm:
            // closure rounding over 1000-mm coordinates, divided by the step) is
            // already 1e-6 of the column; those are scaled like the zero columns.
            let structural_zero = b0.column(j).norm() < 1e-6 * same_unit || norm < 1e-5 * same_unit;
            let scale = if structural_zero { same_unit } else { norm };
            let dev = (b.column(j) - fd.column(j)).amax() / scale;
            if dev > worst {
                worst = dev;
                where_ = format!("{} {} |B_j| {norm:.3e} B {:?} FD {:?}", p.id, model.parameters[j].name, b.column(j).as_slice(), fd.column(j).as_slice());
            }
        }
    }
    eprintln!("worst at {where_}");
    worst
}

#[test]
fn b_matches_finite_differences_about_the_nominal_robot_at_108_poses() {
    let m = load_robot("paper").unwrap();
    let dev = max_rel_dev(&m, &vec![0.0; m.n_parameters()], &identification_plan(&m));
    eprintln!("max relative deviation {dev:.3e}");
    assert!(dev < 1e-6, "max relative deviation {dev:.3e}");
}

#[test]
fn b_matches_finite_differences_about_an_erroneous_robot_at_108_poses() {
    let m = load_robot("paper").unwrap();
    let truth = draw_truth(&m, &TruthSigmas::default(), 11);
    let dev = max_rel_dev(&m, &truth, &identification_plan(&m));
    eprintln!("max relative deviation {dev:.3e}");
    assert!(dev < 1e-6, "max relative deviation {dev:.3e}");
}

#[test]
fn b_matches_finite_differences_for_the_6r_arm() {
    let m = load_robot("6r").unwrap();
    let truth = draw_truth(&m, &TruthSigmas::default(), 2);
    let dev = max_rel_dev(&m, &truth, &grid_plan(&m, &[100.0, 0.0, -100.0], 4, 300.0));
    eprintln!("6r max relative deviation {dev:.3e}");
    eprintln!("max relative deviation {dev:.3e}");
    assert!(dev < 1e-6, "max relative deviation {dev:.3e}");
}

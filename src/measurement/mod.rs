//! Full pose from tracker points (paper Section 3): best-fit rigid
//! registration of the tool's reference points (the default), the paper's
//! plane method (Eqs. (18)–(23), singular when the tool plane passes through the
//! origin of `{R_w}`), and the average of repeated poses on SE(3).

pub mod handeye;
pub mod kinds;

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::se3::{exp_so3, log_so3, pose_from_parts, rotation_matrix, Pose};

/// A registered pose with its per-point residuals.
#[derive(Debug, Clone)]
pub struct Registration {
    /// `{R_m}` in `{R_w}`.
    pub pose: Pose,
    /// |measured - pose · model| per point (mm).
    pub residuals: Vec<f64>,
}

/// Ratio of the second to the first principal spread below which a point set
/// is called collinear.
pub const COLLINEAR_TOL: f64 = 1e-3;

/// A registration residual beyond this (mm) is not a measurement error
/// (a tracker's is hundredths of a mm) but a wrong layout: swapped or
/// mislabelled reflectors (on a symmetric layout a swap can leave only
/// 10-15 mm), another tool's points. A knocked reflector (a few mm) stays
/// below it and is left to the robust identification, which names it.
pub const LAYOUT_MISMATCH_MM: f64 = 10.0;

/// The best-fit rigid transform `T` with `measured ≈ T · model` (Kabsch/SVD,
/// any number of points ≥ 3; reflections excluded).
///
/// # Errors
/// Fewer than three points, or a (near-)collinear measured set.
pub fn register(
    model: &[Vector3<f64>],
    measured: &[Vector3<f64>],
    pose: &str,
) -> Result<Registration> {
    let bad = |reason: String| Error::Measurement {
        pose: pose.to_string(),
        reason,
    };
    if model.len() != measured.len() {
        return Err(bad(format!(
            "{} points measured, the tool has {}",
            measured.len(),
            model.len()
        )));
    }
    if model.len() < 3 {
        return Err(bad("a full pose needs at least three points".into()));
    }
    let n = model.len() as f64;
    let cm = model.iter().sum::<Vector3<f64>>() / n;
    let cq = measured.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    for (p, q) in model.iter().zip(measured) {
        h += (p - cm) * (q - cq).transpose();
    }
    let e = crate::linalg::principal_spreads(measured);
    if e[0] == 0.0 || e[1] < COLLINEAR_TOL * e[0] {
        return Err(bad(format!(
            "measured points are (nearly) collinear (spread ratio {:.1e})",
            e[1] / e[0].max(1e-300)
        )));
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v"));
    let v = vt.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let t = cq - r * cm;
    let g = pose_from_parts(&r, &t);
    let residuals: Vec<f64> = model
        .iter()
        .zip(measured)
        .map(|(p, q)| (g * nalgebra::Point3::from(*p) - nalgebra::Point3::from(*q)).norm())
        .collect();
    let (worst, r) =
        residuals.iter().enumerate().fold(
            (0, 0.0f64),
            |(k, m), (i, &v)| if v > m { (i, v) } else { (k, m) },
        );
    if r > LAYOUT_MISMATCH_MM {
        return Err(bad(format!(
            "reflector m{} lies {r:.1} mm from where the described layout puts it after the best fit (more than {LAYOUT_MISMATCH_MM} mm): swapped or mislabelled reflectors, or another tool's layout?",
            worst + 1
        )));
    }
    Ok(Registration { pose: g, residuals })
}

/// The paper's plane method (Eqs. (18)–(23)) for the three-point tool of the
/// paper (M the midpoint of M2M3, M2M3 along y_m, M1 in the x_m direction):
/// the tool plane `a x + b y + c z = 1` through the three points gives z_m,
/// M2M3 gives y_m.
///
/// # Errors
/// A tool of another layout, or a plane through (near) the origin of `{R_w}`,
/// where Eq. (21) is singular (the whole middle layer of the paper's plan).
pub fn plane_method(model: &[Vector3<f64>], measured: &[Vector3<f64>], pose: &str) -> Result<Pose> {
    let bad = |reason: String| Error::Measurement {
        pose: pose.to_string(),
        reason,
    };
    let layout_ok = model.len() == 3
        && (model[1] + model[2]).norm() < 1e-9
        && model[1].x.abs() < 1e-9
        && model[1].z.abs() < 1e-9
        && model[0].y.abs() < 1e-9
        && model[0].z.abs() < 1e-9;
    if !layout_ok || measured.len() != 3 {
        return Err(bad(
            "the plane method needs the paper's three-point tool (M1 on x_m, M2 M3 on y_m about M)"
                .into(),
        ));
    }
    let a = Matrix3::from_rows(&[
        measured[0].transpose(),
        measured[1].transpose(),
        measured[2].transpose(),
    ]);
    // distance of the plane from the origin, relative to the size of the tool
    let normal = (measured[1] - measured[0]).cross(&(measured[2] - measured[0]));
    let size = (measured[1] - measured[0])
        .norm()
        .max((measured[2] - measured[0]).norm());
    if normal.norm() < COLLINEAR_TOL * size * size {
        return Err(bad("measured points are (nearly) collinear".into()));
    }
    let dist = normal.normalize().dot(&measured[0]).abs();
    if dist < 1e-3 * size {
        return Err(bad(format!(
            "the tool plane passes {dist:.2e} mm from the origin of {{R_w}}: Eq. (21) (a x + b y + c z = 1) is singular; use registration"
        )));
    }
    let x = a
        .lu()
        .solve(&Vector3::new(1.0, 1.0, 1.0))
        .ok_or_else(|| bad("Eq. (21) is singular".into()))?;
    let mut n3 = x.normalize();
    // orient z_m as the tool's (M2 - M1) x (M3 - M1) says
    let model_normal = (model[1] - model[0]).cross(&(model[2] - model[0]));
    if n3.dot(&normal) * model_normal.z < 0.0 {
        n3 = -n3;
    }
    let n2 = (measured[2] - measured[1]).normalize();
    let n1 = n2.cross(&n3);
    let r = Matrix3::from_columns(&[n1, n2, n3]);
    Ok(pose_from_parts(&r, &((measured[1] + measured[2]) * 0.5)))
}

/// The mean of poses on SO(3) x R³: the Karcher mean of the rotations (the
/// rotation minimising the summed squared geodesic distances) and the mean
/// of the positions. Not an average of rotation matrices.
pub fn average_poses(poses: &[Pose]) -> Pose {
    assert!(!poses.is_empty(), "average of no pose");
    let t = poses
        .iter()
        .map(|p| p.translation.vector)
        .sum::<Vector3<f64>>()
        / poses.len() as f64;
    let mut r = rotation_matrix(&poses[0]);
    for _ in 0..20 {
        let d = poses
            .iter()
            .map(|p| log_so3(&(rotation_matrix(p) * r.transpose())))
            .sum::<Vector3<f64>>()
            / poses.len() as f64;
        r = exp_so3(&d) * r;
        if d.norm() < 1e-15 {
            break;
        }
    }
    pose_from_parts(&r, &t)
}

/// How a full pose is obtained from the measured points (the `--full-pose`
/// flag with the `cli` feature).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum FullPose {
    /// Best-fit rigid registration (the default).
    Registration,
    /// The paper's plane method (Eqs. (18)–(23)), singular on the middle layer.
    Plane,
}

/// The pose of `{R_m}` from the measured points of pose `id`.
pub fn full_pose(
    model: &crate::robot::Model,
    points: &[Vector3<f64>],
    id: &str,
    how: FullPose,
) -> Result<Pose> {
    match how {
        FullPose::Registration => register(&model.points, points, id).map(|r| r.pose),
        FullPose::Plane => plane_method(&model.points, points, id),
    }
}

/// One measured pose: the commands sent, every repeat's pose and their mean.
#[derive(Debug, Clone)]
pub struct MeasuredPose {
    /// Identifier of the pose.
    pub id: String,
    /// The commands sent, one per actuated joint in command order (mm, rad).
    pub commands: Vec<f64>,
    /// The mean of the repeats on SE(3).
    pub attained: Pose,
    /// Every repeat's pose.
    pub repeats: Vec<Pose>,
}

impl MeasuredPose {
    /// Distance (mm) and angle (rad) of each repeat from the mean; empty for a single visit.
    pub fn spread(&self) -> Vec<(f64, f64)> {
        if self.repeats.len() < 2 {
            return Vec::new();
        }
        self.repeats
            .iter()
            .map(|p| {
                let d = (p.translation.vector - self.attained.translation.vector).norm();
                let a =
                    log_so3(&(rotation_matrix(p) * rotation_matrix(&self.attained).transpose()))
                        .norm();
                (d, a)
            })
            .collect()
    }
}

/// Full pose of every measurement row, repeats grouped by pose id (they must
/// have been sent the same commands) and averaged on SE(3), in file order.
pub fn measured_poses(
    model: &crate::robot::Model,
    rows: &[MeasurementRow],
    how: FullPose,
) -> Result<Vec<MeasuredPose>> {
    let mut order: Vec<&str> = Vec::new();
    let mut groups: std::collections::HashMap<&str, (Vec<f64>, Vec<Pose>)> =
        std::collections::HashMap::new();
    for r in rows {
        let pose = full_pose(model, &r.points, &r.id, how)?;
        let g = groups.entry(&r.id).or_insert_with(|| {
            order.push(r.id.as_str());
            (r.commands.clone(), Vec::new())
        });
        if g.0
            .iter()
            .zip(&r.commands)
            .any(|(a, b)| (a - b).abs() > 1e-9)
        {
            return Err(Error::Measurement {
                pose: r.id.clone(),
                reason: format!("rep {} was sent other commands than the first rep", r.rep),
            });
        }
        g.1.push(pose);
    }
    Ok(order
        .into_iter()
        .map(|id| {
            let (commands, repeats) = groups.remove(id).expect("grouped");
            MeasuredPose {
                id: id.to_string(),
                commands,
                attained: average_poses(&repeats),
                repeats,
            }
        })
        .collect())
}

/// One tracker measurement of one visit of a pose.
#[derive(Debug, Clone)]
pub struct MeasurementRow {
    /// Identifier of the pose measured.
    pub id: String,
    /// Visit number of that pose (1-based).
    pub rep: u32,
    /// The commands actually sent (mm, rad).
    pub commands: Vec<f64>,
    /// The reference points in `{R_w}` (mm).
    pub points: Vec<Vector3<f64>>,
}

/// One measurement row to write: pose id, rep, commands sent (mm, rad), points (None = lost).
pub type RawMeasurement = (String, u32, Vec<f64>, Vec<Option<Vector3<f64>>>);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se3::{exp_se3, Twist};

    fn tool() -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(80.0, 0.0, 0.0),
            Vector3::new(0.0, -60.0, 0.0),
            Vector3::new(0.0, 60.0, 0.0),
        ]
    }

    fn apply(g: &Pose, pts: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        pts.iter()
            .map(|p| (g * nalgebra::Point3::from(*p)).coords)
            .collect()
    }

    #[test]
    fn registration_recovers_a_known_pose_to_1e_12() {
        let g = exp_se3(&Twist::new(120.0, -40.0, 35.0, 0.3, -2.0, 0.7));
        let reg = register(&tool(), &apply(&g, &tool()), "p").unwrap();
        assert!((reg.pose.to_homogeneous() - g.to_homogeneous()).amax() < 1e-12);
        assert!(reg.residuals.iter().all(|r| *r < 1e-12));
    }

    #[test]
    fn eq_21_plane_method_agrees_with_registration_off_the_singular_layer() {
        let g = exp_se3(&Twist::new(150.0, -50.0, 30.0, 0.01, -0.02, 0.005))
            * exp_se3(&Twist::new(0.0, 0.0, 0.0, std::f64::consts::PI, 0.0, 0.0));
        let m = apply(&g, &tool());
        let a = plane_method(&tool(), &m, "p").unwrap();
        let b = register(&tool(), &m, "p").unwrap().pose;
        assert!((a.to_homogeneous() - b.to_homogeneous()).amax() < 1e-9);
    }

    #[test]
    fn eq_21_plane_method_refuses_the_middle_layer() {
        // tool plane through the origin of {R_w}: z = 0 layer at the reference orientation
        let g = pose_from_parts(
            &crate::se3::rot_x(std::f64::consts::PI),
            &Vector3::new(100.0, 50.0, 0.0),
        );
        let err = plane_method(&tool(), &apply(&g, &tool()), "z0")
            .unwrap_err()
            .to_string();
        assert!(err.contains("singular") && err.contains("z0"), "{err}");
    }

    /// Two reflectors swapped: refused naming the pose and a reflector; one
    /// knocked by 5 mm (an outlier for the robust fit) is registered.
    #[test]
    fn a_measured_layout_that_is_not_the_tools_is_refused() {
        let g = exp_se3(&Twist::new(100.0, -20.0, 300.0, 0.3, -0.2, 0.1));
        let mut m = apply(&g, &tool());
        m.swap(0, 1);
        let err = register(&tool(), &m, "p7").unwrap_err().to_string();
        assert!(
            err.contains("p7") && err.contains("swapped") && err.contains("reflector m"),
            "{err}"
        );
        let mut m = apply(&g, &tool());
        m[1].x += 5.0;
        let reg = register(&tool(), &m, "p8").unwrap();
        assert!(reg.residuals.iter().any(|r| *r > 1.0));
    }

    #[test]
    fn collinear_points_are_refused() {
        let m = vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 1.0, 1.0),
            Vector3::new(2.0, 2.0, 2.0 + 1e-6),
        ];
        let err = register(&tool(), &m, "bad").unwrap_err().to_string();
        assert!(err.contains("collinear"), "{err}");
    }

    #[test]
    fn average_of_poses_is_their_karcher_mean() {
        let base = exp_se3(&Twist::new(10.0, 20.0, 30.0, 0.5, 0.2, -0.1));
        let d = Twist::new(0.1, 0.0, 0.0, 0.01, 0.0, 0.0);
        let a = exp_se3(&d) * base;
        let b = exp_se3(&(-d)) * base;
        let m = average_poses(&[a, b]);
        assert!((rotation_matrix(&m) - rotation_matrix(&base)).amax() < 1e-12);
    }
}

//! Closed-form registration of the tracker-to-base (`X`) and flange-to-target
//! (`Y`) transforms from measured poses `M_k = X F_k Y` (`F_k` the nominal
//! flange pose in the base) or measured points `p_k = X F_k y`.
//!
//! - Poses: the relative motions `A = F_i⁻¹ F_j`, `B = M_i⁻¹ M_j` satisfy
//!   `A Y = Y B` (hand-eye AX = XB). The rotation of `Y` maps the rotation
//!   vectors of B onto those of A (`log R_A = R_Y log R_B`, Kabsch on the
//!   pairs); its translation solves the stacked `(R_A − I) t_Y = R_Y t_B − t_A`
//!   in least squares. `X` is then the chordal mean of `M_k (F_k Y)⁻¹`.
//! - Points: alternating Kabsch (X from the points `F_k y`) and linear least
//!   squares (`y` from `R_Fk y = R_Xᵀ(p_k − t_X) − t_Fk`), from `y = y0`.
//!
//! Pairs `(i, i+k)` for k in {1, 7, 31, 97} whose relative rotation is
//! between 0.2 and 2.8 rad are used: well conditioned, away from π where the
//! rotation vector is ambiguous.

use nalgebra::{DMatrix, DVector, Matrix3, Point3, Vector3};

use crate::se3::{log_so3, pose_from_parts, rotation_matrix, Pose};

/// The rotation `R` minimising `Σ |b_k − R a_k|²` (no centring), reflections excluded.
pub fn kabsch_rotation(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Matrix3<f64> {
    let mut h = Matrix3::zeros();
    for (p, q) in a.iter().zip(b) {
        h += p * q.transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v"));
    let v = vt.transpose();
    let d = (v * u.transpose()).determinant().signum();
    v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose()
}

/// The best rigid transform with `b ≈ T a` (centred Kabsch).
pub fn rigid_fit(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> Pose {
    let n = a.len().max(1) as f64;
    let ca = a.iter().sum::<Vector3<f64>>() / n;
    let cb = b.iter().sum::<Vector3<f64>>() / n;
    let da: Vec<Vector3<f64>> = a.iter().map(|p| p - ca).collect();
    let db: Vec<Vector3<f64>> = b.iter().map(|p| p - cb).collect();
    let r = kabsch_rotation(&da, &db);
    pose_from_parts(&r, &(cb - r * ca))
}

/// Chordal mean of poses: the rotation nearest the summed matrices, the mean translation.
pub fn chordal_mean(poses: &[Pose]) -> Pose {
    let n = poses.len().max(1) as f64;
    let mut s = Matrix3::zeros();
    let mut t = Vector3::zeros();
    for p in poses {
        s += rotation_matrix(p);
        t += p.translation.vector;
    }
    let e = [Vector3::x(), Vector3::y(), Vector3::z()];
    let cols: Vec<Vector3<f64>> = (0..3).map(|i| s * e[i]).collect();
    let r = kabsch_rotation(&e, &cols);
    pose_from_parts(&r, &(t / n))
}

const PAIR_STEPS: [usize; 4] = [1, 7, 31, 97];

/// The smallest spread of the pairs' turn axes (second singular value over
/// the first of their stacked unit axes) for which `A Y = Y B` has one
/// answer. Turns about one axis only leave `Y`'s rotation about it and its
/// offset along it undetermined. The UR10's series B and C spread 0.84
/// and 0.77; series D (ISO cubes, turned about one axis) 0.0004.
pub const MIN_AXIS_SPREAD: f64 = 0.05;

/// `Y` of `A Y = Y B` from motion pairs, or why the pairs cannot give it:
/// fewer than two pairs turning by 0.2..2.8 rad, or turns about one axis
/// only ([`MIN_AXIS_SPREAD`]).
pub fn hand_eye(a: &[Pose], b: &[Pose]) -> Result<Pose, String> {
    let (mut va, mut vb) = (Vec::new(), Vec::new());
    let mut pairs = Vec::new();
    for (ai, bi) in a.iter().zip(b) {
        let (wa, wb) = (log_so3(&rotation_matrix(ai)), log_so3(&rotation_matrix(bi)));
        let ang = wa.norm();
        if (0.2..2.8).contains(&ang) && (wb.norm() - ang).abs() < 0.2 {
            va.push(wa);
            vb.push(wb);
            pairs.push((ai, bi));
        }
    }
    if pairs.len() < 2 {
        return Err("no pair of poses turns the flange by 0.2..2.8 rad".into());
    }
    let axes = DMatrix::from_fn(va.len(), 3, |i, j| va[i][j] / va[i].norm());
    let mut sv: Vec<f64> = axes.singular_values().iter().copied().collect();
    sv.sort_by(|p, q| q.total_cmp(p));
    let spread = sv[1] / sv[0];
    if spread.is_nan() || spread < MIN_AXIS_SPREAD {
        return Err(format!(
            "between these poses the flange turns about one axis only (spread of the turn axes {spread:.4} < {MIN_AXIS_SPREAD}): the target's turn about that axis and its offset along it cannot be told from the base"
        ));
    }
    let r = kabsch_rotation(&vb, &va);
    let mut m = DMatrix::zeros(3 * pairs.len(), 3);
    let mut rhs = DVector::zeros(3 * pairs.len());
    for (k, (ai, bi)) in pairs.iter().enumerate() {
        let ra = rotation_matrix(ai);
        m.view_mut((3 * k, 0), (3, 3))
            .copy_from(&(ra - Matrix3::identity()));
        let v = r * bi.translation.vector - ai.translation.vector;
        rhs.rows_mut(3 * k, 3).copy_from(&v);
    }
    let t = m
        .svd(true, true)
        .solve(&rhs, 1e-12)
        .map_err(|e| format!("the offset of the target frame: {e}"))?;
    Ok(pose_from_parts(&r, &Vector3::new(t[0], t[1], t[2])))
}

/// `(X, Y)` of `M_k = X F_k Y` from nominal flange poses and measured poses.
/// `known_x`/`known_y` fix one of them (then only the other is estimated).
pub fn base_and_tool_from_poses(
    flange: &[Pose],
    measured: &[Pose],
    known_x: Option<Pose>,
    known_y: Option<Pose>,
) -> Result<(Pose, Pose), String> {
    let n = flange.len();
    let y = match (known_x, known_y) {
        (_, Some(y)) => y,
        (Some(x), None) => chordal_mean(
            &(0..n)
                .map(|k| flange[k].inverse() * x.inverse() * measured[k])
                .collect::<Vec<_>>(),
        ),
        (None, None) => {
            let (mut a, mut b) = (Vec::new(), Vec::new());
            for s in PAIR_STEPS {
                for i in 0..n.saturating_sub(s) {
                    a.push(flange[i].inverse() * flange[i + s]);
                    b.push(measured[i].inverse() * measured[i + s]);
                }
            }
            hand_eye(&a, &b)?
        }
    };
    let x = match known_x {
        Some(x) => x,
        None => chordal_mean(
            &(0..n)
                .map(|k| measured[k] * (flange[k] * y).inverse())
                .collect::<Vec<_>>(),
        ),
    };
    Ok((x, y))
}

/// `(X, y)` of `p_k = X F_k y` from nominal flange poses and measured points,
/// starting from `y0` (the point in the flange frame as described).
/// `known_x`/`known_y` fix one of them.
pub fn base_and_point_from_points(
    flange: &[Pose],
    measured: &[Vector3<f64>],
    y0: Vector3<f64>,
    known_x: Option<Pose>,
    known_y: bool,
) -> (Pose, Vector3<f64>) {
    let mut y = y0;
    let mut x = known_x.unwrap_or_else(Pose::identity);
    for _ in 0..200 {
        if known_x.is_none() {
            let q: Vec<Vector3<f64>> = flange
                .iter()
                .map(|f| (f * Point3::from(y)).coords)
                .collect();
            x = rigid_fit(&q, measured);
        }
        if known_y {
            break;
        }
        let xi = x.inverse();
        let mut m = DMatrix::zeros(3 * flange.len(), 3);
        let mut rhs = DVector::zeros(3 * flange.len());
        for (k, f) in flange.iter().enumerate() {
            m.view_mut((3 * k, 0), (3, 3))
                .copy_from(&rotation_matrix(f));
            let v = (xi * Point3::from(measured[k])).coords - f.translation.vector;
            rhs.rows_mut(3 * k, 3).copy_from(&v);
        }
        let Ok(t) = m.svd(true, true).solve(&rhs, 1e-12) else {
            break;
        };
        let ny = Vector3::new(t[0], t[1], t[2]);
        let done = (ny - y).norm() < 1e-9;
        y = ny;
        if done && known_x.is_some() {
            break;
        }
        if done {
            break;
        }
    }
    (x, y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se3::{exp_se3, Twist};

    fn poses(n: usize) -> Vec<Pose> {
        (0..n)
            .map(|k| {
                let t = k as f64;
                exp_se3(&Twist::new(
                    300.0 * (0.7 * t).sin(),
                    200.0 * (1.3 * t).cos(),
                    500.0 + 100.0 * (0.3 * t).sin(),
                    1.1 * (0.9 * t).sin(),
                    0.8 * (1.7 * t).cos(),
                    1.5 * (0.4 * t).sin(),
                ))
            })
            .collect()
    }

    #[test]
    fn hand_eye_recovers_base_and_tool_exactly() {
        let x = exp_se3(&Twist::new(400.0, -3000.0, 200.0, 0.1, -0.2, 2.9));
        let y = exp_se3(&Twist::new(-0.3, 0.6, 93.0, 0.0, 0.0, -1.5));
        let f = poses(60);
        let m: Vec<Pose> = f.iter().map(|f| x * f * y).collect();
        let (xe, ye) = base_and_tool_from_poses(&f, &m, None, None).unwrap();
        assert!((xe.to_homogeneous() - x.to_homogeneous()).amax() < 1e-8);
        assert!((ye.to_homogeneous() - y.to_homogeneous()).amax() < 1e-8);
    }

    #[test]
    fn turns_about_one_axis_are_refused_with_the_reason() {
        // the flange turns about its own z only (a wrist-3 sweep): Y's turn
        // about z and its offset along z are not determined
        let x = exp_se3(&Twist::new(400.0, -3000.0, 200.0, 0.1, -0.2, 2.9));
        let y = exp_se3(&Twist::new(-0.3, 0.6, 93.0, 0.0, 0.0, -1.5));
        let f: Vec<Pose> = (0..40)
            .map(|k| {
                exp_se3(&Twist::new(
                    300.0 + 5.0 * k as f64,
                    -200.0,
                    600.0,
                    0.0,
                    0.0,
                    0.0,
                )) * exp_se3(&Twist::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.37 * k as f64))
            })
            .collect();
        let m: Vec<Pose> = f.iter().map(|f| x * f * y).collect();
        let e = base_and_tool_from_poses(&f, &m, None, None).unwrap_err();
        assert!(e.contains("about one axis only"), "{e}");
        // no turn at all
        let still: Vec<Pose> = f
            .iter()
            .map(|p| pose_from_parts(&Matrix3::identity(), &p.translation.vector))
            .collect();
        let m: Vec<Pose> = still.iter().map(|f| x * f * y).collect();
        let e = base_and_tool_from_poses(&still, &m, None, None).unwrap_err();
        assert!(e.contains("0.2..2.8 rad"), "{e}");
    }

    #[test]
    fn points_registration_recovers_base_and_point() {
        let x = exp_se3(&Twist::new(400.0, -3000.0, 200.0, 0.1, -0.2, 2.9));
        let y = Vector3::new(-0.3, 0.6, 93.0);
        let f = poses(60);
        let p: Vec<Vector3<f64>> = f.iter().map(|f| (x * f * Point3::from(y)).coords).collect();
        let (xe, ye) = base_and_point_from_points(&f, &p, Vector3::zeros(), None, false);
        assert!((xe.to_homogeneous() - x.to_homogeneous()).amax() < 1e-6);
        assert!((ye - y).norm() < 1e-6);
    }
}

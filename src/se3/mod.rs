//! SE(3), SO(3) and screws: the rigid-body algebra everything else stands on.
//!
//! Conventions (used throughout kinecal):
//! - A **twist** is `ξ = (v; ω)`, translation first, as the paper's source
//!   errors `δζ = (δx, δy, δz, δα, δβ, δγ)`. Its matrix form is
//!   `ξ^ = [[ω×, v], [0, 0]]`.
//! - A **wrench** is `w = (f; m)`, force first. A wrench does power
//!   `w · ξ = f·v + m·ω` on a twist; a wrench is *reciprocal* to a twist when
//!   that power is zero.
//! - The **adjoint** of `g = (R, p)` maps twists expressed in the moving frame
//!   to the fixed frame: `Ad_g = [[R, [p×]R], [0, R]]` (Eq. (4)).
//! - Poses are [`Pose`] (`nalgebra::Isometry3<f64>`); lengths in mm, angles in rad.

pub mod trig;

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};

/// A rigid transform (element of SE(3)).
pub type Pose = Isometry3<f64>;
/// A twist `(v; ω)` or a wrench `(f; m)`, six components.
pub type Twist = Vector6<f64>;
/// A wrench `(f; m)`.
pub type Wrench = Vector6<f64>;

/// Angle below which the closed forms switch to their Taylor series.
const SMALL_ANGLE: f64 = 1e-6;

/// The skew-symmetric matrix `[a×]` with `[a×] b = a × b`.
pub fn hat3(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// The inverse of [`hat3`]: reads the vector of a skew-symmetric matrix.
pub fn vee3(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

/// The 4x4 matrix form `ξ^` of a twist.
pub fn hat6(xi: &Twist) -> Matrix4<f64> {
    let w = hat3(&xi.fixed_rows::<3>(3).into_owned());
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    m.fixed_view_mut::<3, 1>(0, 3)
        .copy_from(&xi.fixed_rows::<3>(0));
    m
}

/// The inverse of [`hat6`].
pub fn vee6(m: &Matrix4<f64>) -> Twist {
    let w = vee3(&m.fixed_view::<3, 3>(0, 0).into_owned());
    Twist::new(m[(0, 3)], m[(1, 3)], m[(2, 3)], w.x, w.y, w.z)
}

/// Rodrigues' formula, `exp([ω×])`.
pub fn exp_so3(w: &Vector3<f64>) -> Matrix3<f64> {
    let (a, b, _) = so3_coefficients(w.norm());
    let k = hat3(w);
    Matrix3::identity() + a * k + b * k * k
}

/// The rotation vector of `R` (`log` of SO(3)), with angle in `[0, π]`.
///
/// Accurate near zero (series) and near π (read from the symmetric part).
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let cos = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let skew = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    let sin = 0.5 * skew.norm();
    let theta = sin.atan2(cos);
    if theta < SMALL_ANGLE {
        // θ/sinθ ≈ 1 + θ²/6
        return 0.5 * (1.0 + theta * theta / 6.0) * skew;
    }
    if cos > -0.9 {
        return theta / (2.0 * sin) * skew;
    }
    // Near π: R + Rᵀ = 2 cosθ I + 2(1 - cosθ) a aᵀ.
    let s = (r + r.transpose()) * 0.5;
    let d = (s - Matrix3::identity() * cos) / (1.0 - cos);
    let (mut k, mut best) = (0, d[(0, 0)]);
    for i in 1..3 {
        if d[(i, i)] > best {
            best = d[(i, i)];
            k = i;
        }
    }
    let mut axis = d.column(k).into_owned() / best.max(0.0).sqrt();
    axis.normalize_mut();
    if axis.dot(&skew) < 0.0 {
        axis = -axis;
    }
    theta * axis
}

/// `(sinθ/θ, (1-cosθ)/θ², (θ-sinθ)/θ³)`, with series near zero.
fn so3_coefficients(theta: f64) -> (f64, f64, f64) {
    if theta < 1e-4 {
        let t2 = theta * theta;
        (1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let (s, c) = trig::sin_cos(theta);
        (
            s / theta,
            (1.0 - c) / (theta * theta),
            (theta - s) / (theta * theta * theta),
        )
    }
}

/// The left Jacobian of SO(3): `exp([(φ + δ)×]) ≈ exp([(J_l(φ) δ)×]) exp([φ×])`.
pub fn left_jacobian_so3(phi: &Vector3<f64>) -> Matrix3<f64> {
    let (_, b, c) = so3_coefficients(phi.norm());
    let k = hat3(phi);
    Matrix3::identity() + b * k + c * k * k
}

/// The inverse of [`left_jacobian_so3`]: `log(exp([δ×]) R) ≈ log R + J_l⁻¹(log R) δ`.
pub fn left_jacobian_so3_inv(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta = phi.norm();
    let k = hat3(phi);
    let coef = if theta < 1e-4 {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        let (s, c) = trig::sin_cos(theta);
        1.0 / (theta * theta) - (1.0 + c) / (2.0 * theta * s)
    };
    Matrix3::identity() - 0.5 * k + coef * k * k
}

/// `exp(ξ^)` in closed form (Eq. (2)).
pub fn exp_se3(xi: &Twist) -> Pose {
    let v = xi.fixed_rows::<3>(0).into_owned();
    let w = xi.fixed_rows::<3>(3).into_owned();
    let rot = exp_so3(&w);
    let p = left_jacobian_so3(&w) * v;
    pose_from_parts(&rot, &p)
}

/// `log` of SE(3): the twist `ξ` with `exp(ξ^) = g`, rotation angle in `[0, π]`.
pub fn log_se3(g: &Pose) -> Twist {
    let rot = g.rotation.to_rotation_matrix().into_inner();
    let w = log_so3(&rot);
    let v = left_jacobian_so3_inv(&w) * g.translation.vector;
    Twist::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// The 6x6 adjoint `Ad_g = [[R, [p×]R], [0, R]]` (Eq. (4)).
pub fn adjoint(g: &Pose) -> Matrix6<f64> {
    let r = g.rotation.to_rotation_matrix().into_inner();
    let pr = hat3(&g.translation.vector) * r;
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&pr);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    m
}

/// The small adjoint `ad_ξ = [[ω×, v×], [0, ω×]]`: `ad_ξ η` is the Lie bracket `[ξ, η]`.
pub fn ad(xi: &Twist) -> Matrix6<f64> {
    let v = hat3(&xi.fixed_rows::<3>(0).into_owned());
    let w = hat3(&xi.fixed_rows::<3>(3).into_owned());
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&v);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    m
}

/// The left Jacobian of SE(3): `exp((ζ + δ)^) ≈ exp((J_l(ζ) δ)^) exp(ζ^)`.
///
/// Computed as the series `Σ ad_ζ^k / (k+1)!`, summed until the terms fall
/// below 1e-17 of the identity; exact for any ζ (the series is entire) and
/// fast for the small source errors of calibration (a few terms).
pub fn left_jacobian_se3(zeta: &Twist) -> Matrix6<f64> {
    let a = ad(zeta);
    let mut term = Matrix6::identity();
    let mut sum = Matrix6::identity();
    for k in 1..60 {
        term = term * a / (k as f64 + 1.0);
        sum += term;
        if term.amax() < 1e-17 {
            break;
        }
    }
    sum
}

/// The reciprocal product of two screws, `ξ₁ ∘ ξ₂ = v₁·ω₂ + ω₁·v₂`.
///
/// Zero when the screws are reciprocal (a wrench along ξ₁ does no work on ξ₂).
pub fn reciprocal_product(a: &Twist, b: &Twist) -> f64 {
    a.fixed_rows::<3>(0).dot(&b.fixed_rows::<3>(3))
        + a.fixed_rows::<3>(3).dot(&b.fixed_rows::<3>(0))
}

/// The power `w · ξ = f·v + m·ω` of a wrench `(f; m)` on a twist `(v; ω)`.
pub fn power(w: &Wrench, xi: &Twist) -> f64 {
    w.dot(xi)
}

/// The unit twist of a revolute joint about `axis` through `point` (both in one frame).
pub fn revolute_twist(axis: &Vector3<f64>, point: &Vector3<f64>) -> Twist {
    let v = -axis.cross(point);
    Twist::new(v.x, v.y, v.z, axis.x, axis.y, axis.z)
}

/// The unit twist of a prismatic joint along `axis`.
pub fn prismatic_twist(axis: &Vector3<f64>) -> Twist {
    Twist::new(axis.x, axis.y, axis.z, 0.0, 0.0, 0.0)
}

/// A pose from a rotation matrix (assumed orthonormal) and a translation.
pub fn pose_from_parts(r: &Matrix3<f64>, p: &Vector3<f64>) -> Pose {
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Isometry3::from_parts(Translation3::from(*p), rot)
}

/// The rotation matrix of a pose.
pub fn rotation_matrix(g: &Pose) -> Matrix3<f64> {
    g.rotation.to_rotation_matrix().into_inner()
}

/// Rotation about x by `a` rad.
pub fn rot_x(a: f64) -> Matrix3<f64> {
    exp_so3(&(Vector3::x() * a))
}

/// Rotation about y by `a` rad.
pub fn rot_y(a: f64) -> Matrix3<f64> {
    exp_so3(&(Vector3::y() * a))
}

/// Rotation about z by `a` rad.
pub fn rot_z(a: f64) -> Matrix3<f64> {
    exp_so3(&(Vector3::z() * a))
}

/// Translation of a pose by a vector of the fixed frame.
pub trait Translation3Ext {
    /// `self` moved by `d` (expressed in the fixed frame), orientation kept.
    fn translated(&self, d: &Vector3<f64>) -> Pose;
}

impl Translation3Ext for Pose {
    fn translated(&self, d: &Vector3<f64>) -> Pose {
        Isometry3::from_parts(
            Translation3::from(self.translation.vector + d),
            self.rotation,
        )
    }
}

/// Unit wrenches reciprocal to `twists` (a basis of `{w : w·ξ = 0}`), by
/// Gram–Schmidt. Returns None when the twists are linearly dependent.
pub fn reciprocal_wrenches(twists: &[Twist]) -> Option<Vec<Twist>> {
    let mut out = [Twist::zeros(); 6];
    reciprocal_wrenches_into(twists, &mut out).map(|n| out[..n].to_vec())
}

/// [`reciprocal_wrenches`] without allocating: the `6 - twists.len()`
/// wrenches go to the front of `out`, their count is returned.
///
/// The twists are orthonormalised (Gram–Schmidt, each twice); the
/// complement is completed one unit vector `e_i` at a time, the one that
/// keeps most of its length against the basis so far
/// (`‖e_i − P e_i‖² = 1 − Σ_b b_i²` for an orthonormal basis, so only the
/// chosen one is orthogonalised).
pub fn reciprocal_wrenches_into(twists: &[Twist], out: &mut [Twist; 6]) -> Option<usize> {
    if twists.len() > 6 {
        return None;
    }
    let mut basis = [Twist::zeros(); 6];
    let mut n = 0;
    let orth = |v: &mut Twist, basis: &[Twist]| {
        for _ in 0..2 {
            for b in basis {
                *v -= b * b.dot(v);
            }
        }
    };
    for t in twists {
        let scale = t.norm();
        let mut v = *t;
        orth(&mut v, &basis[..n]);
        if v.norm() < 1e-9 * scale.max(1.0) {
            return None;
        }
        basis[n] = v.normalize();
        n += 1;
    }
    // the squared length of each e_i left outside the basis
    let mut left = [1.0f64; 6];
    for b in &basis[..n] {
        for (l, x) in left.iter_mut().zip(b.iter()) {
            *l -= x * x;
        }
    }
    let mut count = 0;
    while n < 6 {
        let i = (0..6).fold(0, |best, i| if left[i] > left[best] { i } else { best });
        let mut v = Twist::zeros();
        v[i] = 1.0;
        orth(&mut v, &basis[..n]);
        let w = v.normalize();
        for (l, x) in left.iter_mut().zip(w.iter()) {
            *l -= x * x;
        }
        basis[n] = w;
        n += 1;
        out[count] = w;
        count += 1;
    }
    Some(count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn twist_strategy(max_angle: f64) -> impl Strategy<Value = Twist> {
        (
            prop::array::uniform3(-500.0..500.0f64),
            prop::array::uniform3(-1.0..1.0f64),
            0.0..max_angle,
        )
            .prop_map(|(v, w, a)| {
                let w = Vector3::from(w);
                let w = if w.norm() < 1e-9 {
                    Vector3::x()
                } else {
                    w.normalize()
                } * a;
                Twist::new(v[0], v[1], v[2], w.x, w.y, w.z)
            })
    }

    fn close_pose(a: &Pose, b: &Pose, tol: f64) -> bool {
        (a.to_homogeneous() - b.to_homogeneous()).amax() < tol
    }

    proptest! {
        // a fixed seed: the same 256 cases on every run and machine, so the
        // suite is deterministic (a failure found by a random seed goes in as
        // a plain test instead)
        #![proptest_config(ProptestConfig {
            rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_216),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        #[test]
        fn exp_of_log_is_identity_map(xi in twist_strategy(3.1)) {
            let g = exp_se3(&xi);
            let back = exp_se3(&log_se3(&g));
            prop_assert!(close_pose(&g, &back, 1e-9));
        }

        #[test]
        fn log_of_exp_recovers_twist(xi in twist_strategy(3.0)) {
            let back = log_se3(&exp_se3(&xi));
            prop_assert!((back - xi).amax() < 1e-8 * (1.0 + xi.amax()));
        }

        #[test]
        fn eq_4_adjoint_is_a_homomorphism(a in twist_strategy(3.0), b in twist_strategy(3.0)) {
            let (g1, g2) = (exp_se3(&a), exp_se3(&b));
            let lhs = adjoint(&(g1 * g2));
            let rhs = adjoint(&g1) * adjoint(&g2);
            prop_assert!((lhs - rhs).amax() < 1e-9 * (1.0 + lhs.amax()));
        }

        #[test]
        fn eq_4_adjoint_conjugates_twists(a in twist_strategy(3.0), b in twist_strategy(3.0)) {
            // g exp(ξ^) g⁻¹ = exp((Ad_g ξ)^)
            let g = exp_se3(&a);
            let lhs = g * exp_se3(&b) * g.inverse();
            let rhs = exp_se3(&(adjoint(&g) * b));
            prop_assert!(close_pose(&lhs, &rhs, 1e-8));
        }

        #[test]
        fn eq_3_left_jacobian_matches_finite_differences(z in twist_strategy(2.5), d in twist_strategy(1.0)) {
            // d/dt log(exp((ζ + t δ)^) exp(ζ^)⁻¹) at t = 0 equals J_l(ζ) δ.
            let h = 1e-6;
            let d = d / (1.0 + d.norm());
            let g0 = exp_se3(&z).inverse();
            let plus = log_se3(&(exp_se3(&(z + d * h)) * g0));
            let minus = log_se3(&(exp_se3(&(z - d * h)) * g0));
            let fd = (plus - minus) / (2.0 * h);
            let an = left_jacobian_se3(&z) * d;
            prop_assert!((fd - an).amax() < 1e-5 * (1.0 + an.amax()), "fd {fd} an {an}");
        }

        #[test]
        fn so3_left_jacobian_inverse_is_inverse(z in twist_strategy(3.0)) {
            let w = z.fixed_rows::<3>(3).into_owned();
            let p = left_jacobian_so3(&w) * left_jacobian_so3_inv(&w);
            prop_assert!((p - Matrix3::identity()).amax() < 1e-9);
        }

        #[test]
        fn hat_vee_round_trip(z in twist_strategy(3.0)) {
            prop_assert_eq!(vee6(&hat6(&z)), z);
        }
    }

    #[test]
    fn eq_2_exp_matches_the_matrix_exponential_series() {
        let xi = Twist::new(10.0, -20.0, 5.0, 0.3, -0.2, 0.9);
        let m = hat6(&xi);
        let (mut term, mut sum) = (Matrix4::identity(), Matrix4::identity());
        for k in 1..40 {
            term = term * m / k as f64;
            sum += term;
        }
        assert!((exp_se3(&xi).to_homogeneous() - sum).amax() < 1e-10);
    }

    #[test]
    fn log_near_zero_and_pi() {
        for angle in [
            0.0,
            1e-12,
            1e-7,
            1e-3,
            std::f64::consts::PI - 1e-9,
            std::f64::consts::PI,
        ] {
            let w = Vector3::new(0.3, -0.5, 0.8).normalize() * angle;
            let back = log_so3(&exp_so3(&w));
            let same = (back - w).norm() < 1e-8 || (angle > 3.0 && (back + w).norm() < 1e-8);
            assert!(same, "angle {angle}: {back} vs {w}");
        }
    }

    #[test]
    fn reciprocal_wrenches_complete_an_orthonormal_basis_and_refuse_dependent_twists() {
        let mut r = crate::linalg::rng::Rng::new(21);
        for n in 0..=6 {
            for _ in 0..50 {
                let twists: Vec<Twist> = (0..n)
                    .map(|_| Twist::from_fn(|_, _| r.normal() * 100.0))
                    .collect();
                let ws = reciprocal_wrenches(&twists).unwrap();
                assert_eq!(ws.len(), 6 - n);
                for (a, w) in ws.iter().enumerate() {
                    assert!((w.norm() - 1.0).abs() < 1e-12);
                    for t in &twists {
                        assert!(w.dot(t).abs() < 1e-10 * t.norm(), "n = {n}");
                    }
                    for v in &ws[..a] {
                        assert!(w.dot(v).abs() < 1e-12);
                    }
                }
            }
        }
        let t = Twist::new(1.0, 2.0, 3.0, 0.1, 0.2, 0.3);
        assert!(reciprocal_wrenches(&[t, t * 2.0]).is_none());
        assert!(reciprocal_wrenches(&[Twist::zeros()]).is_none());
        assert!(reciprocal_wrenches(&[t; 7]).is_none());
    }

    #[test]
    fn wrench_along_axis_is_reciprocal_to_revolute_through_it() {
        // A pure force through a revolute axis does no work on that joint.
        let axis = Vector3::new(0.0, 0.0, 1.0);
        let point = Vector3::new(100.0, 50.0, 0.0);
        let joint = revolute_twist(&axis, &point);
        let force_dir = Vector3::new(1.0, 0.0, 0.0);
        let moment = point.cross(&force_dir);
        let w = Wrench::new(
            force_dir.x,
            force_dir.y,
            force_dir.z,
            moment.x,
            moment.y,
            moment.z,
        );
        assert!(power(&w, &joint).abs() < 1e-12);
        // reciprocal product of the screw of that force line with the joint
        let line = Twist::new(
            moment.x,
            moment.y,
            moment.z,
            force_dir.x,
            force_dir.y,
            force_dir.z,
        );
        assert!(reciprocal_product(&line, &joint).abs() < 1e-12);
        let off = revolute_twist(&Vector3::y(), &Vector3::new(0.0, 0.0, 10.0));
        assert!(power(&w, &off).abs() > 1.0);
    }
}

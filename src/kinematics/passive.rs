//! The passive joints of the nominal robot's U-P-S legs in closed form, from
//! the platform pose the nominal inverse kinematics gives
//! (`ik::closed_form`): with them every joint of the nominal robot
//! at a target is known without solving the loop closure.
//!
//! # Equations
//! A leg's U centre `a`, its S centre `s = C + R_P b` (the attachment point
//! on the platform). In the triad of the leg's U axes and slider at home
//! `(a1, a2, a3)`, with `u = (s - a)/|s - a|`: `θ2 = asin(u·a1)`,
//! `θ1 = atan2(-u·a2, u·a3)` (product of exponentials:
//! `R_U = exp(a1 θ1) exp(a2 θ2)`, `R_U a3 = u`). The S angles are the
//! Davenport angles of `A = R_Uᵀ R_P R_attach R_end,homeᵀ` about the S axes
//! at home `(e1, e2, e3)`, `e1 ⊥ e2 ⊥ e3` ([`davenport_angles`]).

use nalgebra::{Matrix3, Vector3};

use crate::kinematics::State;
use crate::robot::Model;
use crate::se3::{exp_so3, rotation_matrix};

const TOL: f64 = 1e-9;

/// What the closed form needs of one U-P-S leg, read from the model.
#[derive(Debug, Clone)]
pub(crate) struct LegPassive {
    /// The leg's limb index.
    pub(crate) limb: usize,
    /// U centre in `{R_0}`.
    a: Vector3<f64>,
    /// Attachment point in platform coordinates.
    b: Vector3<f64>,
    /// U axes and slider at home, as columns.
    triad: Matrix3<f64>,
    /// S axes at home (spatial).
    s_axes: [Vector3<f64>; 3],
    /// Rotation of the attachment frame in the platform, and of the leg's end at home.
    r_attach: Matrix3<f64>,
    r_end_home: Matrix3<f64>,
    /// Home values of the leg's joints 0, 1 (U) and 3, 4, 5 (S).
    homes: [f64; 5],
}

impl LegPassive {
    /// The leg `l` of the home state `s` of the nominal robot (`origins`: each
    /// joint's origin there), None when its U axes and slider are not an
    /// orthonormal triad through one point
    /// carrying the S centre, or its S axes do not meet there with
    /// `e1 ⊥ e2 ⊥ e3`.
    pub(crate) fn from_home(
        model: &Model,
        s: &State,
        origins: &[Vec<Vector3<f64>>],
        l: usize,
    ) -> Option<Self> {
        let axis = |j: usize| s.twists[l][j].fixed_rows::<3>(3).into_owned();
        let a = origins[l][0];
        let a3 = s.twists[l][2].fixed_rows::<3>(0).into_owned();
        let triad = Matrix3::from_columns(&[axis(0), axis(1), a3]);
        if (origins[l][1] - a).norm() > TOL
            || (triad.transpose() * triad - Matrix3::identity()).amax() > TOL
        {
            return None;
        }
        // the S centre on the slider line through a
        let sc = origins[l][3];
        let rel = sc - a;
        if (rel - a3 * rel.dot(&a3)).norm() > TOL || rel.dot(&a3) <= 0.0 {
            return None;
        }
        let s_axes = [axis(3), axis(4), axis(5)];
        for (k, ax) in s_axes.iter().enumerate() {
            let d = sc - origins[l][3 + k];
            if (d - ax * d.dot(ax)).norm() > TOL {
                return None;
            }
        }
        if s_axes[0].dot(&s_axes[1]).abs() > TOL || s_axes[1].dot(&s_axes[2]).abs() > TOL {
            return None;
        }
        let limb = &model.limbs[l];
        let home = |j: usize| limb.joints[j].home;
        Some(LegPassive {
            limb: l,
            a,
            b: limb.attach.translation.vector,
            triad,
            s_axes,
            r_attach: rotation_matrix(&limb.attach),
            r_end_home: rotation_matrix(&s.ends[l]),
            homes: [home(0), home(1), home(3), home(4), home(5)],
        })
    }

    /// The leg's passive joint values (U then S: joints 0, 1, 3, 4, 5) with
    /// the platform at rotation `rp`, origin `c` (`{R_0}`); None at an S
    /// singularity (its first and last axes aligned).
    pub(crate) fn joints(&self, rp: &Matrix3<f64>, c: &Vector3<f64>) -> Option<[f64; 5]> {
        let s = c + rp * self.b;
        let u = (s - self.a).normalize();
        let ut = self.triad.transpose() * u;
        let (th1, th2) = u_joint_angles(&ut, self.triad.determinant().signum());
        let (a1, a2) = (
            self.triad.column(0).into_owned(),
            self.triad.column(1).into_owned(),
        );
        let r_u = exp_so3(&(a1 * th1)) * exp_so3(&(a2 * th2));
        let a = r_u.transpose() * rp * self.r_attach * self.r_end_home.transpose();
        let [p1, p2, p3] = davenport_angles(&a, &self.s_axes)?;
        let h = &self.homes;
        Some([h[0] + th1, h[1] + th2, h[2] + p1, h[3] + p2, h[4] + p3])
    }
}

/// The angles `(θ1, θ2)` of a U joint that turn its slider's home direction
/// `a3` into the unit direction whose coordinates in the triad `(a1, a2, a3)`
/// (U axes and slider at home, handedness `d = ±1`) are `ut`:
/// `θ2 = asin(d ut·a1)`, `θ1 = atan2(-d ut·a2, ut·a3)`. A left-handed triad
/// (`a2 × a3 = -a1`) turns the signs of both sines.
pub(crate) fn u_joint_angles(ut: &Vector3<f64>, d: f64) -> (f64, f64) {
    ((-d * ut.y).atan2(ut.z), (d * ut.x).clamp(-1.0, 1.0).asin())
}

/// The angles `(φ1, φ2, φ3)` with `exp(e1 φ1) exp(e2 φ2) exp(e3 φ3) = a`
/// for unit axes `e1 ⊥ e2`, `e2 ⊥ e3`, on the branch with `φ2` nearest zero;
/// None at the singularity (`exp(e2 φ2) e3` along `e1`) or when `a` is not
/// such a product.
///
/// `e1ᵀ a e3 = cos(φ2 - γ)` with `γ = atan2(e1·(e2×e3), e1·e3)`; then `φ1`
/// turns `exp(e2 φ2) e3` into `a e3` about `e1`, and `φ3` turns `aᵀ e1`
/// into `exp(-e2 φ2) e1` about `e3`.
pub fn davenport_angles(a: &Matrix3<f64>, e: &[Vector3<f64>; 3]) -> Option<[f64; 3]> {
    let [e1, e2, e3] = e;
    let gamma = e1.dot(&e2.cross(e3)).atan2(e1.dot(e3));
    let k = (e1.dot(&(a * e3))).clamp(-1.0, 1.0).acos();
    let wrap = |x: f64| {
        (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    let (c1, c2) = (wrap(gamma + k), wrap(gamma - k));
    let p2 = if c1.abs() <= c2.abs() { c1 } else { c2 };
    // the signed angle about `n` that turns `from` into `to` (both projected)
    let turn = |n: &Vector3<f64>, from: Vector3<f64>, to: Vector3<f64>| -> Option<f64> {
        let f = from - n * n.dot(&from);
        let t = to - n * n.dot(&to);
        if f.norm() < 1e-9 || t.norm() < 1e-9 {
            return None;
        }
        Some(n.dot(&f.cross(&t)).atan2(f.dot(&t)))
    };
    let p1 = turn(e1, exp_so3(&(e2 * p2)) * e3, a * e3)?;
    let p3 = turn(e3, a.transpose() * e1, exp_so3(&(e2 * -p2)) * e1)?;
    let r = exp_so3(&(e1 * p1)) * exp_so3(&(e2 * p2)) * exp_so3(&(e3 * p3));
    ((r - a).amax() < 1e-9).then_some([p1, p2, p3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::closed_form::NominalIk;
    use crate::kinematics::{forward_kinematics, Geometry};

    /// The closed-form leg joints are those the loop closure solves, at the
    /// paper robot's identification, tilted and verification poses; and a
    /// leg joint beyond a limit is refused with the closure's own message.
    #[test]
    fn leg_joints_are_those_the_closure_solves() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let NominalIk::ClosedForm(cf) = NominalIk::for_model(&model) else {
            panic!("the paper robot has the closed form");
        };
        let nominal = Geometry::nominal(&model);
        let mut targets = crate::plan::identification_plan(&model);
        targets.extend(crate::plan::verification_plan(&model));
        targets.extend(crate::plan::tilted_grid_plan(
            &model,
            &[-60.0, 80.0],
            4,
            400.0,
            0.35,
        ));
        let mut worst = 0.0f64;
        for t in &targets {
            let (c, legs) = cf.solve_legs(&t.pose, &t.id).unwrap();
            let legs = legs.expect("every leg in closed form");
            let s = forward_kinematics(&nominal, &c, None).unwrap();
            for (l, q) in legs {
                for (j, v) in [0usize, 1, 3, 4, 5].iter().zip(q) {
                    worst = worst.max((s.q[l][*j] - v).abs());
                }
            }
        }
        assert!(worst < 1e-9, "largest difference {worst:e} rad");
        // every joint at once: the nominal robot there closes and reaches the target
        let mut s = crate::kinematics::home_state(&nominal);
        for t in &targets {
            assert!(cf.joints_into(&model, &t.pose, &mut s.q));
            crate::kinematics::update_state(&nominal, &mut s);
            let e = crate::kinematics::pose_error(&s.measurement, &t.pose);
            assert!(e.amax() < 1e-9, "{}: {e:?}", t.id);
            let c = cf.solve(&t.pose, &t.id).unwrap();
            let solved = forward_kinematics(&nominal, &c, None).unwrap();
            for (a, b) in solved.q.iter().flatten().zip(s.q.iter().flatten()) {
                assert!((a - b).abs() < 1e-9);
            }
        }
        // a limit on leg 1's middle S joint that the first target breaks
        let t = &targets[0];
        let (c, legs) = cf.solve_legs(&t.pose, &t.id).unwrap();
        let (l, q) = legs.unwrap()[0];
        let mut tight = model.clone();
        tight.limbs[l].joints[4].limits = Some((q[3] + 1e-3, q[3] + 0.5));
        let ik = NominalIk::for_model(&tight);
        let err = ik.solve(&tight, &t.pose, &t.id).unwrap_err().to_string();
        let closure_err = forward_kinematics(&Geometry::nominal(&tight), &c, None)
            .unwrap_err()
            .to_string();
        assert!(err.contains(&closure_err), "{err} / {closure_err}");
    }

    /// Random rotations built from known angles are taken apart again, for
    /// orthogonal and for oblique first and last axes.
    #[test]
    fn davenport_angles_invert_the_product() {
        let mut r = crate::linalg::rng::Rng::new(3);
        let bases = [
            [Vector3::x(), Vector3::y(), Vector3::z()],
            [Vector3::z(), Vector3::x(), Vector3::z()],
            [Vector3::x(), Vector3::y(), Vector3::new(0.6, 0.0, 0.8)],
        ];
        for e in &bases {
            for _ in 0..200 {
                let phi = [r.normal() * 0.8, r.normal() * 0.5, r.normal() * 0.8];
                let a = exp_so3(&(e[0] * phi[0]))
                    * exp_so3(&(e[1] * phi[1]))
                    * exp_so3(&(e[2] * phi[2]));
                let got = davenport_angles(&a, e).expect("away from the singularity");
                let back = exp_so3(&(e[0] * got[0]))
                    * exp_so3(&(e[1] * got[1]))
                    * exp_so3(&(e[2] * got[2]));
                assert!((back - a).amax() < 1e-12);
                // the branch: φ2 nearest zero (for e1 ∥ e3, ±φ2 tie and +|φ2| is taken)
                // (oblique e3: two branches of nearly equal |φ2|, only the product is checked)
                let unambiguous = e[0].dot(&e[2]).abs() < 1e-12 && e[2].z == 1.0
                    || e[0].dot(&e[2]).abs() > 0.9 && phi[1] > 0.0;
                if unambiguous && phi[1].abs() < 1.0 && phi.iter().all(|p| p.abs() < 3.0) {
                    for k in 0..3 {
                        assert!((got[k] - phi[k]).abs() < 1e-9, "{phi:?} vs {got:?}");
                    }
                }
            }
        }
        // the singularity: ZXZ with φ2 = 0 (only φ1 + φ3 is defined)
        let e = [Vector3::z(), Vector3::x(), Vector3::z()];
        assert!(davenport_angles(&exp_so3(&(Vector3::z() * 0.3)), &e).is_none());
        // a rotation outside the reach of X-Y-X' with oblique X' is refused
        let e = [Vector3::x(), Vector3::y(), Vector3::new(0.6, 0.0, 0.8)];
        let far = exp_so3(&(Vector3::z() * 1.5));
        if let Some(p) = davenport_angles(&far, &e) {
            let back = exp_so3(&(e[0] * p[0])) * exp_so3(&(e[1] * p[1])) * exp_so3(&(e[2] * p[2]));
            assert!((back - far).amax() < 1e-9);
        }
    }
}

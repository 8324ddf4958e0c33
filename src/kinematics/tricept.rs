//! The loop closure of the nominal robot in closed form, for a parallel part
//! of the paper's 3UPS&UP structure (a Tricept): a main U-P limb carrying
//! the platform and three closing U-P-S legs with actuated sliders
//! (`docs/paper-robot.md`). Read from any description with that structure,
//! never keyed on a robot's name.
//!
//! The closure has 18 passive joints, but the platform has three degrees of
//! freedom: the main limb's U angles `θ1, θ2` (displacements from home) and
//! its slider `q4`. With `R_U = exp(a1 θ1) exp(a2 θ2)` (the U axes and the
//! slider at home, `(a1, a2, a3)`), the platform is at
//! `R_P = R_U R_P,home`, `C = O + (q4 + c0) R_U a3`, and leg `i` is as long
//! as its S centre is from its U centre, `l_i = |C + R_P b_i − a_i|`
//! (the equations of the nominal inverse kinematics,
//! `ik::closed_form`, read backwards). [`ParallelPart::platform_at`]
//! solves those three equations for `(θ1, θ2, q4)` by Newton (a 3 x 3
//! Jacobian, `∂s_i/∂θ1 = a1 × (s_i − O)`, `∂s_i/∂θ2 = (exp(a1 θ1) a2) ×
//! (s_i − O)`, `∂s_i/∂q4 = R_U a3`); the legs' passive joints then follow
//! in closed form ([`crate::kinematics::passive`]).
//!
//! The result is the nominal robot's configuration at the commands: the
//! closure of the nominal robot starts at its root, that of an actual robot
//! (millimetres of source errors away) next to it, instead of from home or
//! from a neighbouring pose ([`crate::kinematics::start_closure`]).

use nalgebra::{Matrix3, Vector3};

use crate::kinematics::passive::LegPassive;
use crate::kinematics::{compute_state, Geometry, State};
use crate::robot::{home_values, JointKind, Model};
use crate::se3::{exp_so3, rotation_matrix};

/// Tolerance of the structure checks (mm, rad).
const TOL: f64 = 1e-9;

/// Newton iterations of [`ParallelPart::platform_at`] before it gives up.
const MAX_ITERATIONS: usize = 30;

/// The spatial axis of joint `j` of limb `l` in state `s` (the rotation part
/// of its unit twist).
pub(crate) fn joint_axis(s: &State, l: usize, j: usize) -> Vector3<f64> {
    s.twists[l][j].fixed_rows::<3>(3).into_owned()
}

/// The origin of joint `j` of limb `l` in state `s` of `geom`.
pub(crate) fn joint_origin(geom: &Geometry, s: &State, l: usize, j: usize) -> Vector3<f64> {
    (s.frames[l][j] * geom.transforms[l][j]).translation.vector
}

/// The dimensions of a 3UPS&UP parallel part, read from a model.
#[derive(Debug, Clone)]
pub struct ParallelPart {
    /// The main limb's index.
    pub(crate) main: usize,
    /// U centre of the main limb, in `{R_0}`.
    pub(crate) o: Vector3<f64>,
    /// First and second U axes and the slider axis at home (an orthonormal,
    /// right-handed triad), as columns.
    pub(crate) triad: Matrix3<f64>,
    /// Platform orientation at home.
    pub(crate) rp_home: Matrix3<f64>,
    /// Offset of the platform origin from O along the slider at q4 = 0.
    pub(crate) c0: f64,
    /// U centres `a_i` and platform attachment points `b_i` of the closing legs.
    pub(crate) legs: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// The closing legs' limb indices.
    pub(crate) leg_limbs: Vec<usize>,
    /// Index (into the commands) of each leg's slider.
    pub(crate) leg_commands: [usize; 3],
    /// Home values of the main limb's U angles.
    pub(crate) u_homes: [f64; 2],
    /// Home value of the main limb's slider.
    pub(crate) q4_home: f64,
    /// The closing legs' passive joints in closed form (None when a leg's
    /// structure has none).
    pub(crate) legs_passive: Option<Vec<LegPassive>>,
}

impl ParallelPart {
    /// Recognises the structure in `model`: the platform after the main
    /// limb's joints R, R, P (passive), every later joint of the main limb
    /// actuated, three closing limbs R, R, P (actuated), R, R, R whose U axes
    /// and slider meet at one point and whose S centre is the attachment
    /// point. None for any other robot.
    pub fn from_model(model: &Model) -> Option<Self> {
        use JointKind::{Prismatic as P, Revolute as R};
        let p = model.platform?;
        let m = model.main;
        let main = &model.limbs[m];
        let kinds = |l: &crate::robot::Limb| {
            l.joints
                .iter()
                .map(|j| (j.kind, j.actuated))
                .collect::<Vec<_>>()
        };
        let main_kinds = kinds(main);
        if p.joint != 3
            || main_kinds.len() < 3
            || main_kinds[..3] != [(R, false), (R, false), (P, false)]
            || main_kinds[3..].iter().any(|&(_, actuated)| !actuated)
        {
            return None;
        }
        let leg_limbs: Vec<usize> = (0..model.limbs.len())
            .filter(|&l| model.limbs[l].closes_on_platform)
            .collect();
        let ups = [
            (R, false),
            (R, false),
            (P, true),
            (R, false),
            (R, false),
            (R, false),
        ];
        if leg_limbs.len() != 3 || leg_limbs.iter().any(|&l| kinds(&model.limbs[l]) != ups) {
            return None;
        }
        let geom = Geometry::nominal(model);
        let s = compute_state(&geom, model.limbs.iter().map(home_values).collect());
        let origin = |l: usize, j: usize| joint_origin(&geom, &s, l, j);
        // U joint of the main limb: two axes through one point O, slider through O
        let o = origin(m, 0);
        let a3 = s.twists[m][2].fixed_rows::<3>(0).into_owned();
        let triad = Matrix3::from_columns(&[joint_axis(&s, m, 0), joint_axis(&s, m, 1), a3]);
        if (origin(m, 1) - o).norm() > TOL
            || (triad.transpose() * triad - Matrix3::identity()).amax() > TOL
            || triad.determinant() < 0.0
        {
            return None;
        }
        let platform = s.frames[m][3];
        let rel = platform.translation.vector - o;
        if (rel - a3 * rel.dot(&a3)).norm() > TOL {
            return None;
        }
        let q4_home = main.joints[2].home;
        // legs: U centre at joint 1 (both U axes and the slider start there)
        let mut legs = Vec::new();
        for &l in &leg_limbs {
            let a = origin(l, 0);
            if (origin(l, 1) - a).norm() > TOL || (origin(l, 2) - a).norm() > TOL {
                return None;
            }
            let b = model.limbs[l].attach.translation.vector;
            // the S centre (joint 4 origin) is the attachment point
            if (origin(l, 3) - (platform * nalgebra::Point3::from(b)).coords).norm() > TOL {
                return None;
            }
            legs.push((a, b));
        }
        let origins: Vec<Vec<Vector3<f64>>> = (0..model.limbs.len())
            .map(|l| {
                (0..model.limbs[l].joints.len())
                    .map(|j| origin(l, j))
                    .collect()
            })
            .collect();
        let legs_passive = leg_limbs
            .iter()
            .map(|&l| LegPassive::from_home(model, &s, &origins, l))
            .collect::<Option<Vec<_>>>();
        let pos = |l: usize, j: usize| model.actuated.iter().position(|&x| x == (l, j));
        let leg_commands = [
            pos(leg_limbs[0], 2)?,
            pos(leg_limbs[1], 2)?,
            pos(leg_limbs[2], 2)?,
        ];
        Some(ParallelPart {
            main: m,
            o,
            triad,
            rp_home: rotation_matrix(&platform),
            c0: rel.dot(&a3) - q4_home,
            legs,
            leg_limbs,
            leg_commands,
            u_homes: [main.joints[0].home, main.joints[1].home],
            q4_home,
            legs_passive,
        })
    }

    /// The platform's rotation `R_P` and origin `C` (`{R_0}`) at the main
    /// limb's U displacements `(θ1, θ2)` from home and slider `q4`, with
    /// `R_U = exp(a1 θ1) exp(a2 θ2)` and the rotation `exp(a1 θ1)`.
    fn platform(&self, th1: f64, th2: f64, q4: f64) -> PlatformPose {
        let r1 = exp_so3(&(self.triad.column(0) * th1));
        let r_u = r1 * exp_so3(&(self.triad.column(1) * th2));
        PlatformPose {
            rp: r_u * self.rp_home,
            c: self.o + r_u * self.triad.column(2) * (q4 + self.c0),
            r1,
            r_u,
        }
    }

    /// The legs' lengths (their sliders' values) with the platform at
    /// rotation `rp` and origin `c`: `l_i = |C + R_P b_i − a_i|`.
    pub(crate) fn leg_lengths(&self, rp: &Matrix3<f64>, c: &Vector3<f64>) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (l, (a, b)) in out.iter_mut().zip(&self.legs) {
            *l = (c + rp * b - a).norm();
        }
        out
    }

    /// The main limb's `(θ1 + home, θ2 + home, q4)` at which the legs are
    /// `lengths` long, by Newton from home (see the module's equations);
    /// None when Newton does not converge or its Jacobian is singular (a
    /// singular configuration).
    pub fn platform_at(&self, lengths: [f64; 3]) -> Option<[f64; 3]> {
        let mut x = [0.0, 0.0, self.q4_home];
        let scale = lengths.iter().fold(1.0f64, |m, l| m.max(l.abs()));
        for _ in 0..MAX_ITERATIONS {
            let p = self.platform(x[0], x[1], x[2]);
            let a2 = p.r1 * self.triad.column(1);
            let w = p.r_u * self.triad.column(2);
            let mut jac = Matrix3::zeros();
            let mut f = Vector3::zeros();
            for (i, (a, b)) in self.legs.iter().enumerate() {
                let s = p.c + p.rp * b;
                let d = s - a;
                let len = d.norm();
                let e = d / len;
                let so = s - self.o;
                f[i] = len - lengths[i];
                jac[(i, 0)] = e.dot(&self.triad.column(0).cross(&so));
                jac[(i, 1)] = e.dot(&a2.cross(&so));
                jac[(i, 2)] = e.dot(&w);
            }
            if !f.iter().all(|v| v.is_finite()) {
                return None;
            }
            if f.amax() < 1e-13 * scale {
                return Some([self.u_homes[0] + x[0], self.u_homes[1] + x[1], x[2]]);
            }
            let step = jac.try_inverse()? * (-f);
            if !step.iter().all(|v| v.is_finite()) {
                return None;
            }
            for (x, d) in x.iter_mut().zip(step.iter()) {
                *x += d;
            }
        }
        None
    }

    /// Every joint of the nominal robot at `commands` (command order of
    /// [`Model::actuated`]), written into `q` (per limb, as [`State::q`]):
    /// the actuated joints the commands, the rest as `ParallelPart::passive_into`
    /// at the legs' commanded lengths. False (and `q` untouched) for commands
    /// of another count, or where `ParallelPart::passive_into` has no answer.
    pub fn joints_into(&self, model: &Model, commands: &[f64], q: &mut [Vec<f64>]) -> bool {
        if commands.len() != model.actuated.len()
            || !self.passive_into(self.leg_commands.map(|k| commands[k]), q)
        {
            return false;
        }
        for (c, &(l, j)) in commands.iter().zip(&model.actuated) {
            q[l][j] = *c;
        }
        true
    }

    /// The nominal robot's passive joints with its legs `lengths` long (the
    /// closing legs' order), written into `q`: the main limb's U angles and
    /// slider from [`ParallelPart::platform_at`], the legs' U and S angles in
    /// closed form ([`ParallelPart::legs_into`]). False (and `q` untouched)
    /// where the platform cannot be found or a leg has no closed form.
    pub(crate) fn passive_into(&self, lengths: [f64; 3], q: &mut [Vec<f64>]) -> bool {
        let Some([t1, t2, q4]) = self.platform_at(lengths) else {
            return false;
        };
        let p = self.platform(t1 - self.u_homes[0], t2 - self.u_homes[1], q4);
        if !self.legs_into(&p.rp, &p.c, q) {
            return false;
        }
        q[self.main][..3].copy_from_slice(&[t1, t2, q4]);
        true
    }

    /// The closing legs' passive joints (U then S: joints 0, 1, 3, 4, 5)
    /// with the platform at rotation `rp` and origin `c` (`{R_0}`), written
    /// into `q`. False (and `q` untouched) when a leg's structure has no
    /// closed form, or at an S joint's singularity.
    pub(crate) fn legs_into(
        &self,
        rp: &Matrix3<f64>,
        c: &Vector3<f64>,
        q: &mut [Vec<f64>],
    ) -> bool {
        let Some(legs) = self.legs_passive.as_ref() else {
            return false;
        };
        let mut leg_q = [[0.0; 5]; 3];
        for (leg, out) in legs.iter().zip(leg_q.iter_mut()) {
            match leg.joints(rp, c) {
                Some(v) => *out = v,
                None => return false,
            }
        }
        for (leg, v) in legs.iter().zip(&leg_q) {
            for (j, x) in LEG_PASSIVE.iter().zip(v) {
                q[leg.limb][*j] = *x;
            }
        }
        true
    }
}

/// The joints 0, 1, 3, 4, 5 of a U-P-S leg: its passive ones.
pub(crate) const LEG_PASSIVE: [usize; 5] = [0, 1, 3, 4, 5];

/// The platform at one value of the main limb's joints, with the rotations
/// its Jacobian needs.
struct PlatformPose {
    rp: Matrix3<f64>,
    c: Vector3<f64>,
    /// `exp(a1 θ1)`.
    r1: Matrix3<f64>,
    /// `R_U = exp(a1 θ1) exp(a2 θ2)`.
    r_u: Matrix3<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ik::NominalIk;
    use crate::kinematics::{
        forward_kinematics, forward_kinematics_into, home_state, start_closure,
    };

    /// The paper robot's plans (identification, verification, a 20° tilted
    /// grid beyond the layers): commands from the nominal inverse kinematics.
    fn paper_commands(model: &Model) -> Vec<Vec<f64>> {
        let mut targets = crate::plan::identification_plan(model);
        targets.extend(crate::plan::verification_plan(model));
        targets.extend(crate::plan::tilted_grid_plan(
            model,
            &[-90.0, 0.0, 90.0],
            5,
            600.0,
            20f64.to_radians(),
        ));
        let ik = NominalIk::for_model(model);
        targets
            .iter()
            .filter_map(|t| ik.solve(model, &t.pose, &t.id).ok())
            .collect()
    }

    /// The closed form is the closure's root: at every pose of the paper
    /// robot's plans, its joints equal those Newton on the 18 passive joints
    /// solves from home (an independent computation), the platform's three
    /// unknowns give back the commanded leg lengths, and the closure started
    /// there takes no factorisation and at most one step.
    #[test]
    fn the_closed_form_is_the_closure_of_the_nominal_robot() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let part = ParallelPart::from_model(&model).expect("the paper robot's structure");
        let nominal = Geometry::nominal(&model);
        let commands = paper_commands(&model);
        assert!(commands.len() > 150, "{} poses", commands.len());
        let mut worst = 0.0f64;
        for c in &commands {
            let mut newton = home_state(&nominal);
            forward_kinematics_into(&nominal, c, &mut newton).unwrap();
            let mut q = newton.q.clone();
            for v in q.iter_mut().flatten() {
                *v = f64::NAN;
            }
            assert!(part.joints_into(&model, c, &mut q));
            for (a, b) in q.iter().flatten().zip(newton.q.iter().flatten()) {
                worst = worst.max((a - b).abs());
            }
            let lengths = part.leg_commands.map(|k| c[k]);
            let [t1, t2, q4] = part.platform_at(lengths).unwrap();
            let p = part.platform(t1 - part.u_homes[0], t2 - part.u_homes[1], q4);
            let back = part.leg_lengths(&p.rp, &p.c);
            for (l, b) in lengths.iter().zip(back) {
                assert!((l - b).abs() < 1e-10, "{l} vs {b}");
            }
            let started = forward_kinematics(&nominal, c, None).unwrap();
            assert!(
                started.closure_iterations <= 1,
                "{}",
                started.closure_iterations
            );
        }
        assert!(worst < 1e-9, "largest joint difference {worst:e}");
    }

    /// An actual robot (source errors of a few tenths of a millimetre and
    /// milliradians) started from the nominal closed form reaches the same
    /// pose as from home; leg lengths no platform can have give None, and
    /// other structures (a serial arm) have no parallel part.
    #[test]
    fn an_actual_robot_starts_next_to_its_root_and_the_impossible_is_refused() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let mut r = crate::linalg::rng::Rng::new(11);
        let errors: Vec<f64> = model
            .parameters
            .iter()
            .map(|p| match p.unit {
                crate::robot::Unit::Mm => 0.3 * r.normal(),
                crate::robot::Unit::Rad => 1e-3 * r.normal(),
            })
            .collect();
        let actual = Geometry::new(&model, &errors).unwrap();
        for c in paper_commands(&model).iter().step_by(7) {
            let mut from_home = home_state(&actual);
            forward_kinematics_into(&actual, c, &mut from_home).unwrap();
            let mut started = home_state(&actual);
            assert!(start_closure(&actual, c, &mut started));
            forward_kinematics_into(&actual, c, &mut started).unwrap();
            let e = crate::kinematics::pose_error(&started.measurement, &from_home.measurement);
            assert!(e.amax() < 1e-10, "{e:?}");
            assert!(started.closure_iterations <= from_home.closure_iterations);
        }
        let part = ParallelPart::from_model(&model).unwrap();
        assert!(part.platform_at([1.0, 1.0, 1.0]).is_none());
        assert!(part.platform_at([1e6, 10.0, 1e6]).is_none());
        let mut q = home_state(&Geometry::nominal(&model)).q;
        let before = q.clone();
        assert!(!part.joints_into(&model, &[1.0, 1.0, 1.0, 0.0, 0.0, 0.0], &mut q));
        assert_eq!(q, before, "nothing written");
        let ur10 = crate::robot::builtin::load_robot("ur10").unwrap();
        assert!(ParallelPart::from_model(&ur10).is_none());
        let mut s = home_state(&Geometry::nominal(&ur10));
        assert!(!start_closure(&Geometry::nominal(&ur10), &[0.0; 6], &mut s));
    }
}

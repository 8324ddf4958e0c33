//! Closed-form nominal inverse kinematics of a "Tricept + spherical wrist"
//! hybrid robot (the paper's 3UPS&UP + RRR; `docs/paper-robot.md`, *Nominal
//! inverse kinematics*).
//!
//! The solver is not keyed on a robot's name: [`TriceptWristIk::from_model`]
//! recognises the structure in any description (three closing U-P-S limbs
//! with the actuated slider, a main U-P limb carrying the platform, three
//! actuated wrist revolutes whose axes meet in one point) and reads every
//! dimension from the model; it returns None for any other robot, which then
//! uses Newton ([`crate::ik::inverse_kinematics`]).
//!
//! # Equations
//! `W = M + R_m p_W` (the wrist centre, fixed in the tool); in `{R_0}`,
//! `q4 = |W - O| - d_CW`, `w = (W - O)/|W - O|`; in the triad of the U axes
//! `(a1, a2, z_P)`: `θ2 = asin(w·a1)`, `θ1 = atan2(-w·a2, w·z_P)`;
//! `C = O + q4 w`, `l_i = |C + R_P b_i - a_i|`; the wrist angles solve
//! `R_P exp(θ4 e4) exp(θ5 e5) exp(θ6 e6) R_t,ref = R_t` on the branch nearest zero.

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::ik::ur_closed_form::UrIk;
use crate::kinematics::tricept::{joint_axis, joint_origin, ParallelPart, LEG_PASSIVE};
use crate::kinematics::{compute_state, Geometry};
use crate::robot::{home_values, JointKind, Model};
use crate::se3::{exp_so3, rotation_matrix, Pose};

const TOL: f64 = 1e-9;

/// The dimensions the closed form needs, read from a model.
#[derive(Debug, Clone)]
pub struct TriceptWristIk {
    /// The parallel part (U centre and triad of the main limb, the legs).
    part: ParallelPart,
    /// Distance from the platform origin C to the wrist centre W along the slider.
    d_cw: f64,
    /// Wrist axes at home in the wrist basis F = [e5, e4 × e5, e4]: e6 there, and F.
    u6: Vector3<f64>,
    f: Matrix3<f64>,
    /// Tool orientation relative to the platform at home (platform coordinates).
    rt_ref: Matrix3<f64>,
    /// Wrist centre in the measurement frame.
    w_in_m: Vector3<f64>,
    /// The tool frame's rotation in the measurement frame.
    r_tm: Matrix3<f64>,
    /// Command order: indices (into the 6 commands) of l1, l2, l3, θ4, θ5, θ6.
    order: [usize; 6],
    /// Home values of θ1, θ2 (UP limb) and θ4, θ5, θ6 (wrist): the closed form
    /// solves displacements from home.
    homes: [f64; 5],
    /// Limits of θ1, θ2, q4 (UP limb) and of the six commands (closed-form order).
    limits: [Option<(f64, f64)>; 9],
    /// Names of those nine joints, for errors.
    names: [String; 9],
    base_in_world: Pose,
}

impl TriceptWristIk {
    /// Recognises the structure in `model`; None when it is another robot.
    pub fn from_model(model: &Model) -> Option<Self> {
        let part = ParallelPart::from_model(model)?;
        let m = model.main;
        let main = &model.limbs[m];
        if main.joints.len() != 6
            || main.joints[3..]
                .iter()
                .any(|j| j.kind != JointKind::Revolute)
        {
            return None;
        }
        let geom = Geometry::nominal(model);
        let q: Vec<Vec<f64>> = model.limbs.iter().map(home_values).collect();
        let s = compute_state(&geom, q);
        let origin = |l: usize, j: usize| joint_origin(&geom, &s, l, j);
        let platform = s.frames[m][3];
        let c_home = platform.translation.vector;
        let (rp_home, a3) = (part.rp_home, part.triad.column(2).into_owned());
        // wrist: the three axes meet at W, on the slider axis
        let w = origin(m, 4);
        for j in [3, 4, 5] {
            let (pt, ax) = (origin(m, j), joint_axis(&s, m, j));
            let d = (w - pt) - ax * (w - pt).dot(&ax);
            if d.norm() > TOL {
                return None;
            }
        }
        let d_cw = (w - c_home).dot(&a3);
        if ((w - c_home) - a3 * d_cw).norm() > TOL {
            return None;
        }
        let to_p = |v: Vector3<f64>| rp_home.transpose() * v;
        let (e4, e5, e6) = (
            to_p(joint_axis(&s, m, 3)),
            to_p(joint_axis(&s, m, 4)),
            to_p(joint_axis(&s, m, 5)),
        );
        if e4.dot(&e5).abs() > TOL || e6.dot(&e5).abs() > TOL {
            return None;
        }
        let f = Matrix3::from_columns(&[e5, e4.cross(&e5), e4]);
        let u6 = f.transpose() * e6;
        let tool = s.ends[m];
        let rt_ref = rp_home.transpose() * rotation_matrix(&tool);
        let meas_in_base = tool * model.tool_in_measurement.inverse();
        let w_in_m = (meas_in_base.inverse() * nalgebra::Point3::from(w)).coords;
        // command order
        let pos = |l: usize, j: usize| model.actuated.iter().position(|&x| x == (l, j));
        let mut order = [0; 6];
        order[..3].copy_from_slice(&part.leg_commands);
        for (k, j) in [3, 4, 5].iter().enumerate() {
            order[3 + k] = pos(m, *j)?;
        }
        let closing = &part.leg_limbs;
        let joint = |l: usize, j: usize| &model.limbs[l].joints[j];
        let nine: [(usize, usize); 9] = [
            (m, 0),
            (m, 1),
            (m, 2),
            (closing[0], 2),
            (closing[1], 2),
            (closing[2], 2),
            (m, 3),
            (m, 4),
            (m, 5),
        ];
        let limits = nine.map(|(l, j)| joint(l, j).limits);
        let names = nine.map(|(l, j)| format!("{}.{}", model.limbs[l].name, joint(l, j).name));
        let homes = [
            joint(m, 0).home,
            joint(m, 1).home,
            joint(m, 3).home,
            joint(m, 4).home,
            joint(m, 5).home,
        ];
        Some(TriceptWristIk {
            homes,
            limits,
            names,
            d_cw,
            u6,
            f,
            rt_ref,
            w_in_m,
            r_tm: rotation_matrix(&model.tool_in_measurement),
            order,
            base_in_world: model.base_in_world,
            part,
        })
    }

    /// The nominal commands (mm, rad; command order of the model) that bring
    /// the measurement frame to `target` (`{R_w}`).
    ///
    /// Checks the limits of the nine joints it computes (the UP limb's U
    /// angles and slider, the three legs, the wrist); the UPS legs' passive
    /// U and S angles are checked by [`NominalIk::solve`].
    ///
    /// # Errors
    /// [`Error::Unreachable`] naming `pose` outside the wrist's or the UP limb's range.
    pub fn solve(&self, target: &Pose, pose: &str) -> Result<Vec<f64>> {
        self.solve_array(target, pose).map(|c| c.to_vec())
    }

    /// [`TriceptWristIk::solve`] without allocating (a controller's loop).
    ///
    /// # Errors
    /// As [`TriceptWristIk::solve`].
    pub fn solve_array(&self, target: &Pose, pose: &str) -> Result<[f64; 6]> {
        self.solve_parts(target, pose).map(|p| p.commands)
    }

    /// The commands with the platform's rotation and origin (`{R_0}`), and
    /// the values of the main limb's six joints.
    fn solve_parts(&self, target: &Pose, pose: &str) -> Result<Parts> {
        let bad = |reason: &str| Error::Unreachable {
            pose: pose.to_string(),
            reason: reason.to_string(),
        };
        let m_base = self.base_in_world.inverse() * target;
        let r_m = rotation_matrix(&m_base);
        let w = m_base.translation.vector + r_m * self.w_in_m;
        let d = w - self.part.o;
        let dist = d.norm();
        let q4 = dist - self.d_cw - self.part.c0;
        let wt = self.part.triad.transpose() * (d / dist);
        if wt.x.is_nan() || wt.x.abs() > 1.0 || wt.z <= 0.0 || q4 <= 0.0 {
            return Err(bad("the platform cannot point there"));
        }
        let (th1, th2) = crate::kinematics::passive::u_joint_angles(&wt, 1.0);
        let (a1, a2) = (
            self.part.triad.column(0).into_owned(),
            self.part.triad.column(1).into_owned(),
        );
        let rp = exp_so3(&(a1 * th1)) * exp_so3(&(a2 * th2)) * self.part.rp_home;
        let c = self.part.o + d / dist * (q4 + self.part.c0);
        let mut cmd = [0.0; 6];
        cmd[..3].copy_from_slice(&self.part.leg_lengths(&rp, &c));
        // wrist: A = Rz(θ4) Rx(θ5) Rot(u6, θ6) in the basis F
        let a = self.f.transpose()
            * rp.transpose()
            * r_m
            * self.r_tm
            * self.rt_ref.transpose()
            * self.f;
        let v = a * self.u6;
        let g = self.u6.z.atan2(self.u6.y);
        if v.z.abs() > 1.0 + 1e-12 {
            return Err(bad("the wrist cannot reach this orientation"));
        }
        let th5 = v.z.clamp(-1.0, 1.0).asin() - g;
        let rho = (th5 + g).cos();
        if rho.abs() < 1e-9 {
            return Err(bad("wrist singularity (axes 4 and 6 aligned)"));
        }
        let th4 = (-v.x).atan2(v.y);
        let b = exp_so3(&(Vector3::x() * -th5)) * exp_so3(&(Vector3::z() * -th4)) * a;
        let bx = b.column(0);
        let perp = self.u6.cross(&Vector3::x());
        let th6 = bx.dot(&perp).atan2(bx.x);
        cmd[3] = self.homes[2] + th4;
        cmd[4] = self.homes[3] + th5;
        cmd[5] = self.homes[4] + th6;
        let values = [
            self.homes[0] + th1,
            self.homes[1] + th2,
            q4,
            cmd[0],
            cmd[1],
            cmd[2],
            cmd[3],
            cmd[4],
            cmd[5],
        ];
        for ((v, lim), name) in values
            .iter()
            .zip(&self.limits)
            .zip(self.names.iter().enumerate())
        {
            if let Some((lo, hi)) = lim {
                if v < lo || v > hi {
                    // the slider and the legs are in mm, the rest in deg
                    let (k, unit) = if matches!(name.0, 2..=5) {
                        (1.0, "mm")
                    } else {
                        (180.0 / std::f64::consts::PI, "deg")
                    };
                    return Err(Error::Unreachable {
                        pose: pose.to_string(),
                        reason: format!(
                            "joint {} = {:.4} {unit} outside its limits [{:.4}, {:.4}] {unit}",
                            name.1,
                            v * k,
                            lo * k,
                            hi * k
                        ),
                    });
                }
            }
        }
        let mut out = [0.0; 6];
        for (k, &i) in self.order.iter().enumerate() {
            out[i] = cmd[k];
        }
        let main = [values[0], values[1], values[2], cmd[3], cmd[4], cmd[5]];
        Ok(Parts {
            commands: out,
            rp,
            c,
            main,
        })
    }

    /// The passive joints of every closing leg at `target` in closed form:
    /// `(limb, values of its joints 0, 1, 3, 4, 5)` (U then S angles, rad),
    /// with the commands. None when a leg's structure has no closed form, or
    /// at an S joint's singularity.
    ///
    /// # Errors
    /// As [`TriceptWristIk::solve`].
    #[allow(clippy::type_complexity)]
    pub fn solve_legs(
        &self,
        target: &Pose,
        pose: &str,
    ) -> Result<([f64; 6], Option<Vec<(usize, [f64; 5])>>)> {
        let p = self.solve_parts(target, pose)?;
        let legs = self.part.legs_passive.as_ref().and_then(|legs| {
            legs.iter()
                .map(|leg| leg.joints(&p.rp, &p.c).map(|q| (leg.limb, q)))
                .collect::<Option<Vec<_>>>()
        });
        Ok((p.commands, legs))
    }

    /// Every joint of the nominal robot at `target`, written into `q` (per
    /// limb, as [`crate::kinematics::State::q`]) without allocating: a start
    /// for the loop closure of an actual robot near it. False (and `q` left
    /// as it was) when the target is out of reach or a leg has no closed form.
    pub fn joints_into(&self, model: &Model, target: &Pose, q: &mut [Vec<f64>]) -> bool {
        let Ok(p) = self.solve_parts(target, "") else {
            return false;
        };
        if !self.part.legs_into(&p.rp, &p.c, q) {
            return false;
        }
        q[model.main].copy_from_slice(&p.main);
        for (&l, &k) in self.part.leg_limbs.iter().zip(&self.order[..3]) {
            q[l][2] = p.commands[k];
        }
        true
    }
}

/// The nominal inverse kinematics' result: commands (model order), the
/// platform's rotation and origin (`{R_0}`), the main limb's joint values.
struct Parts {
    commands: [f64; 6],
    rp: Matrix3<f64>,
    c: Vector3<f64>,
    main: [f64; 6],
}

/// Whether a passive joint of a limb that closes on the platform has limits.
fn closing_limbs_have_limits(model: &Model) -> bool {
    model
        .limbs
        .iter()
        .filter(|l| l.closes_on_platform)
        .any(|l| l.joints.iter().any(|j| !j.actuated && j.limits.is_some()))
}

/// A serial arm's reach (mm): the measurement frame is never farther from
/// the base than its fixed transforms' and tool's lengths together, plus
/// its prismatic joints' largest extension; None for a hybrid robot or a
/// prismatic joint without limits.
fn serial_reach(model: &Model) -> Option<f64> {
    if model.platform.is_some() || model.limbs.len() != 1 {
        return None;
    }
    let limb = &model.limbs[0];
    let mut reach: f64 = limb
        .transforms
        .iter()
        .map(|t| t.translation.vector.norm())
        .sum::<f64>()
        + model.tool_in_measurement.translation.vector.norm();
    for j in &limb.joints {
        if j.kind == JointKind::Prismatic {
            let (lo, hi) = j.limits?;
            reach += lo.abs().max(hi.abs());
        }
    }
    Some(reach)
}

/// The nominal inverse kinematics of a model: the closed form where the
/// structure has one, else Newton on the nominal robot (from home, or for a
/// UR-type arm where that fails, from its closed-form branch nearest home).
#[derive(Debug, Clone)]
pub enum NominalIk {
    /// The closed form of a Tricept + spherical wrist (the paper's 3UPS&UP + RRR), dimensions read from the model.
    ClosedForm(Box<TriceptWristIk>),
    /// Newton on the nominal robot ([`crate::ik::inverse_kinematics`]), for any other structure.
    Newton,
}

impl NominalIk {
    /// The solver for `model`.
    pub fn for_model(model: &Model) -> Self {
        TriceptWristIk::from_model(model)
            .map_or(NominalIk::Newton, |c| NominalIk::ClosedForm(Box::new(c)))
    }

    /// Nominal commands for every target, in order.
    ///
    /// # Errors
    /// The first target that cannot be reached, named.
    pub fn solve_all(
        &self,
        model: &Model,
        targets: &[crate::kinematics::TargetPose],
    ) -> Result<Vec<crate::kinematics::CommandRow>> {
        let (nominal, mut warm) = (Geometry::nominal(model), None);
        targets
            .iter()
            .map(|t| {
                self.solve_with(&nominal, &t.pose, &t.id, &mut warm)
                    .map(|commands| crate::kinematics::CommandRow {
                        id: t.id.clone(),
                        commands,
                    })
            })
            .collect()
    }

    /// Nominal commands for `target` (`{R_w}`), every joint checked against
    /// its limits: the closed form checks the joints it computes (the UP
    /// limb and the commands); when a closing limb's passive joints (the U
    /// and S angles of a UPS leg) have limits, the nominal forward
    /// kinematics at the commands solves and checks them too.
    ///
    /// # Errors
    /// [`Error::Unreachable`] naming `pose`, with the joint and its limits.
    pub fn solve(&self, model: &Model, target: &Pose, pose: &str) -> Result<Vec<f64>> {
        self.solve_with(&Geometry::nominal(model), target, pose, &mut None)
    }

    /// [`NominalIk::solve`] for a sequence of targets: `nominal` is the
    /// nominal geometry (made once for all), `warm` the state of the last
    /// pose checked, from which the check of the passive joints starts (and
    /// which it updates).
    ///
    /// # Errors
    /// As [`NominalIk::solve`].
    pub fn solve_with(
        &self,
        nominal: &Geometry,
        target: &Pose,
        pose: &str,
        warm: &mut Option<crate::kinematics::State>,
    ) -> Result<Vec<f64>> {
        let model = nominal.model;
        if let NominalIk::ClosedForm(cf) = self {
            if closing_limbs_have_limits(model) {
                // every passive joint in closed form: checked without the closure
                if let (c, Some(legs)) = cf.solve_legs(target, pose)? {
                    for (l, q) in legs {
                        let limb = &model.limbs[l];
                        for (j, v) in LEG_PASSIVE.iter().zip(q) {
                            crate::kinematics::check_joint_limit(limb, &limb.joints[*j], v)
                                .map_err(|e| Error::Unreachable {
                                    pose: pose.to_string(),
                                    reason: e.to_string(),
                                })?;
                        }
                    }
                    return Ok(c.to_vec());
                }
            }
        }
        let c = self.solve_unchecked(model, target, pose)?;
        if matches!(self, NominalIk::ClosedForm(_)) && closing_limbs_have_limits(model) {
            let s =
                crate::kinematics::forward_kinematics(nominal, &c, warm.as_ref()).map_err(|e| {
                    Error::Unreachable {
                        pose: pose.to_string(),
                        reason: e.to_string(),
                    }
                })?;
            *warm = Some(s);
        }
        Ok(c)
    }

    /// Every joint of the nominal robot at `target` into `q` (per limb), for
    /// the closed form ([`TriceptWristIk::joints_into`]); false otherwise.
    pub fn joints_into(&self, model: &Model, target: &Pose, q: &mut [Vec<f64>]) -> bool {
        match self {
            NominalIk::ClosedForm(c) => c.joints_into(model, target, q),
            NominalIk::Newton => false,
        }
    }

    /// [`NominalIk::solve`] without the check of the closing limbs' passive
    /// joints: a starting point for Newton on another geometry (the
    /// compensator), where the forward kinematics checks every limit anyway.
    pub fn solve_unchecked(&self, model: &Model, target: &Pose, pose: &str) -> Result<Vec<f64>> {
        match self {
            NominalIk::ClosedForm(c) => c.solve(target, pose),
            NominalIk::Newton => {
                let nominal = Geometry::nominal(model);
                crate::ik::inverse_kinematics(&nominal, target, None, pose)
                    .or_else(|from_home| {
                        if let Some(reach) = serial_reach(model) {
                            let d = (target.translation.vector
                                - model.base_in_world.translation.vector)
                                .norm();
                            if d > reach {
                                return Err(Error::Unreachable {
                                    pose: pose.to_string(),
                                    reason: format!(
                                        "out of the arm's reach: {d:.1} mm from its base, which no configuration of its {reach:.1} mm of links and tool reaches"
                                    ),
                                });
                            }
                        }
                        // Newton from home fails where home is singular (a UR
                        // arm stretched, as a URDF's zero joints put it):
                        // from the closed form's branch nearest home instead
                        let Some(ur) = UrIk::from_model(model) else {
                            return Err(from_home);
                        };
                        let flange =
                            model.base_in_world.inverse() * target * model.tool_in_measurement;
                        match ur.solve_near(&flange, &model.home_commands()) {
                            Some(seed) => {
                                crate::ik::inverse_kinematics(&nominal, target, Some(&seed), pose)
                            }
                            None => Err(Error::Unreachable {
                                pose: pose.to_string(),
                                reason: format!(
                                    "out of the arm's reach: its closed form (UR) has no solution there (Newton from home: {from_home})"
                                ),
                            }),
                        }
                    })
                    .map(|(c, _)| c)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reach bounds every configuration's distance from the base (its
    /// definition, checked by forward kinematics at seeded configurations),
    /// and a target beyond it is refused as out of reach, not as a joint limit.
    #[test]
    fn a_target_beyond_the_reach_of_a_serial_arm_is_said_to_be() {
        let model = crate::robot::builtin::load_robot("ur10").unwrap();
        let reach = serial_reach(&model).unwrap();
        let nominal = Geometry::nominal(&model);
        let mut rng = crate::linalg::rng::Rng::new(3);
        let mut farthest = 0.0f64;
        for _ in 0..500 {
            let q: Vec<f64> = (0..6)
                .map(|_| (2.0 * rng.normal()).clamp(-6.0, 6.0))
                .collect();
            let s = crate::kinematics::forward_kinematics(&nominal, &q, None).unwrap();
            let d =
                (s.measurement.translation.vector - model.base_in_world.translation.vector).norm();
            farthest = farthest.max(d);
        }
        assert!(
            farthest <= reach && farthest > 0.8 * reach,
            "{farthest} of {reach}"
        );
        let far = Pose::translation(reach + 1.0, 0.0, 0.0);
        let e = NominalIk::for_model(&model)
            .solve(&model, &far, "far")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("'far'") && e.contains("out of the arm's reach"),
            "{e}"
        );
        assert!(serial_reach(&crate::robot::builtin::load_robot("paper").unwrap()).is_none());
    }
}

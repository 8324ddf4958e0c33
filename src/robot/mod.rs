//! The constant robot [`Model`]: limbs of joints and fixed transforms, the
//! platform of a hybrid robot, the measurement frame, and the layout of the
//! source-error parameter vector.
//!
//! Each limb is the chain `T01 J1(q1) T12 J2(q2) … Tn,n+1` (Eq. (1)):
//! frame j sits on joint j with `z_j` along its axis; `J(q)` turns about or
//! slides along local `z`. The actual robot has
//! `T_actual = exp(δζ^) T_nominal` on every fixed transform (δζ expressed in
//! frame j, translation first) and `q_actual = command + offset` on every
//! actuated joint. The model is never mutated: parameter values live in a
//! separate vector laid out by [`Model::parameters`].

pub mod builtin;
pub mod description;
pub mod dh;
pub mod priors;
pub mod setup;
pub mod urdf;

use nalgebra::{Matrix6, Vector3};

use crate::error::{Error, Result};
use crate::se3::{prismatic_twist, Pose, Twist};

pub use description::Description;
pub use setup::{LinkMass, MeasurementKind, Setup};

/// Revolute (about local z) or prismatic (along local z).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Turns about local z (value in rad).
    Revolute,
    /// Slides along local z (value in mm).
    Prismatic,
}

impl JointKind {
    /// `Ad_a ξ_local`: the spatial unit twist of a joint whose frame is at
    /// `a`, without forming the 6x6 adjoint. A revolute about `z_a` through
    /// `p_a` has `(p × z; z)`, a prismatic `(z; 0)`.
    pub fn spatial_twist(self, a: &Pose) -> Twist {
        let z = z_axis(a);
        match self {
            JointKind::Revolute => {
                let v = a.translation.vector.cross(&z);
                Twist::new(v.x, v.y, v.z, z.x, z.y, z.z)
            }
            JointKind::Prismatic => Twist::new(z.x, z.y, z.z, 0.0, 0.0, 0.0),
        }
    }
}

/// The z axis of `a` in its reference frame: the third column of its
/// rotation, from the unit quaternion `(w, x, y, z)` directly.
fn z_axis(a: &Pose) -> nalgebra::Vector3<f64> {
    let q = a.rotation.quaternion();
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    nalgebra::Vector3::new(
        2.0 * (x * z + w * y),
        2.0 * (y * z - w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// One joint of a limb.
#[derive(Debug, Clone)]
pub struct Joint {
    /// Joint name, unique in its limb.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Driven by the controller (carries an offset) or passive (decided by closure).
    pub actuated: bool,
    /// Joint value at the reference configuration (mm or rad).
    pub home: f64,
    /// Optional joint range (mm or rad).
    pub limits: Option<(f64, f64)>,
}

impl Joint {
    /// The unit twist of the joint in its own frame: `e_z` rotation or slide.
    pub fn local_twist(&self) -> Twist {
        match self.kind {
            JointKind::Revolute => Twist::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
            JointKind::Prismatic => prismatic_twist(&Vector3::z()),
        }
    }

    /// `J(q)`: the displacement of the joint at value `q`.
    pub fn displacement(&self, q: f64) -> Pose {
        match self.kind {
            JointKind::Revolute => {
                let (s, c) = crate::se3::trig::sin_cos(0.5 * q);
                let rot = nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
                    c, 0.0, 0.0, s,
                ));
                Pose::from_parts(nalgebra::Translation3::identity(), rot)
            }
            JointKind::Prismatic => Pose::translation(0.0, 0.0, q),
        }
    }

    /// `a · J(q)` ([`Joint::displacement`]) without the general product:
    /// a turn about `a`'s own z changes only its rotation (a quaternion
    /// product with two nonzero terms), a slide along it only its origin.
    /// The inner loop of the forward kinematics.
    pub fn displaced(&self, a: &Pose, q: f64) -> Pose {
        match self.kind {
            JointKind::Revolute => {
                let (s, c) = crate::se3::trig::sin_cos(0.5 * q);
                let r = a.rotation.quaternion();
                let rot = nalgebra::Quaternion::new(
                    r.w * c - r.k * s,
                    r.i * c + r.j * s,
                    r.j * c - r.i * s,
                    r.k * c + r.w * s,
                );
                Pose::from_parts(a.translation, nalgebra::UnitQuaternion::new_unchecked(rot))
            }
            JointKind::Prismatic => {
                let z = z_axis(a);
                Pose::from_parts(
                    nalgebra::Translation3::from(a.translation.vector + z * q),
                    a.rotation,
                )
            }
        }
    }

    /// Millimetres for a prismatic joint, radians for a revolute one.
    pub fn unit(&self) -> Unit {
        match self.kind {
            JointKind::Revolute => Unit::Rad,
            JointKind::Prismatic => Unit::Mm,
        }
    }
}

/// A chain of joints from the base.
#[derive(Debug, Clone)]
pub struct Limb {
    /// Limb name, unique in the robot.
    pub name: String,
    /// The joints `J1 … Jn` of the chain, Eq. (1), from the base outward.
    pub joints: Vec<Joint>,
    /// `T_{j,j+1}`, j = 0..n: n+1 fixed transforms (nominal).
    pub transforms: Vec<Pose>,
    /// Whether the end frame closes on the platform.
    pub closes_on_platform: bool,
    /// For a closing limb: the end frame in the platform frame (nominal).
    pub attach: Pose,
}

/// The platform of a hybrid robot: the frame after joint `joint` (1-based
/// count of joints) of the main limb.
#[derive(Debug, Clone, Copy)]
pub struct Platform {
    /// Number of main-limb joints before the platform frame (1-based count).
    pub joint: usize,
}

/// Unit of a parameter inside the code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Millimetres (lengths, prismatic offsets).
    Mm,
    /// Radians (angles, revolute offsets).
    Rad,
}

/// What a source-error parameter is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParameterKind {
    /// Offset of actuated joint `joint` (0-based) of `limb`.
    Offset {
        /// Limb index (0-based).
        limb: usize,
        /// Joint index in the limb (0-based).
        joint: usize,
    },
    /// Component `component` (0..6: dx dy dz dα dβ dγ) of transform `T_{k,k+1}` of `limb`.
    Structural {
        /// Limb index (0-based).
        limb: usize,
        /// k of the transform `T_{k,k+1}` (0-based; k = 0 leaves the base).
        transform: usize,
        /// 0..6: dx dy dz (mm) dα dβ dγ (rad) of `δζ`, in frame k.
        component: usize,
    },
}

/// One source-error parameter.
#[derive(Debug, Clone)]
pub struct Parameter {
    /// Canonical name, e.g. `L1.off_l1`, `L4.T23.dx`.
    pub name: String,
    /// The paper's notation, e.g. `δς_{3,1}`, `^2δx_{3,4}`.
    pub paper: String,
    /// A joint offset or a structural error, and where.
    pub kind: ParameterKind,
    /// Its unit inside the code (mm or rad).
    pub unit: Unit,
}

impl Parameter {
    /// The limb the parameter belongs to.
    pub fn limb(&self) -> usize {
        match self.kind {
            ParameterKind::Offset { limb, .. } | ParameterKind::Structural { limb, .. } => limb,
        }
    }
    /// Whether this is a joint offset.
    pub fn is_offset(&self) -> bool {
        matches!(self.kind, ParameterKind::Offset { .. })
    }
}

const COMPONENTS: [&str; 6] = ["dx", "dy", "dz", "da", "db", "dg"];
const PAPER_COMPONENTS: [&str; 6] = ["δx", "δy", "δz", "δα", "δβ", "δγ"];

/// The constant description of a robot (Pinocchio's `Model`).
#[derive(Debug, Clone)]
pub struct Model {
    /// Robot name (from the description).
    pub name: String,
    /// `{R_0}` in `{R_w}`.
    pub base_in_world: Pose,
    /// The tool frame in the measurement frame (inverse of `{R_m}` in `{R_t}`).
    pub tool_in_measurement: Pose,
    /// Reference points of the measurement tool in `{R_m}`, mm.
    pub points: Vec<Vector3<f64>>,
    /// The limbs, in description order.
    pub limbs: Vec<Limb>,
    /// Index of the main limb (carries the tool).
    pub main: usize,
    /// The platform of a hybrid robot; None for a serial robot.
    pub platform: Option<Platform>,
    /// Measurement kind, which frames are to be estimated, link masses.
    pub setup: Setup,
    /// `(limb, joint)` of each actuated joint, in command order.
    pub actuated: Vec<(usize, usize)>,
    /// `(limb, joint)` of each passive joint, in closure-unknown order.
    pub passive: Vec<(usize, usize)>,
    /// All source-error parameters, canonical order.
    pub parameters: Vec<Parameter>,
    /// Prior standard deviation of every parameter (canonical order, mm and
    /// rad): the description's `[priors]`, else the defaults of [`priors`].
    pub prior_sigmas: Vec<f64>,
    /// Index of the first structural parameter of `T_{k,k+1}` of each limb.
    structural_start: Vec<Vec<usize>>,
    /// Index of the offset of each joint (None when passive).
    offset_index: Vec<Vec<Option<usize>>>,
}

impl Model {
    pub(crate) fn assemble(
        name: String,
        base_in_world: Pose,
        tool_in_measurement: Pose,
        points: Vec<Vector3<f64>>,
        mut limbs: Vec<Limb>,
        main: usize,
        platform: Option<Platform>,
    ) -> Result<Model> {
        let mut actuated = Vec::new();
        let mut passive = Vec::new();
        for (li, l) in limbs.iter().enumerate() {
            for (ji, j) in l.joints.iter().enumerate() {
                if j.actuated {
                    actuated.push((li, ji));
                } else {
                    if li == main && platform.is_none_or(|p| ji >= p.joint) {
                        return Err(Error::description(
                            format!("limbs[{li}] ({}).joints[{ji}] ({}).actuated", l.name, j.name),
                            "a passive joint on the main limb must lie before the platform: nothing decides it",
                        ));
                    }
                    passive.push((li, ji));
                }
            }
        }
        if actuated.is_empty() {
            return Err(Error::description(
                "limbs",
                "the robot has no actuated joint",
            ));
        }
        // Parameters: offsets first, then per limb the six components of every transform.
        let mut parameters = Vec::new();
        let mut offset_index: Vec<Vec<Option<usize>>> =
            limbs.iter().map(|l| vec![None; l.joints.len()]).collect();
        for &(li, ji) in &actuated {
            let j = &limbs[li].joints[ji];
            offset_index[li][ji] = Some(parameters.len());
            parameters.push(Parameter {
                name: format!("{}.off_{}", limbs[li].name, j.name),
                paper: format!("δς_{{{},{}}}", ji + 1, li + 1),
                kind: ParameterKind::Offset {
                    limb: li,
                    joint: ji,
                },
                unit: j.unit(),
            });
        }
        let mut structural_start = Vec::new();
        for (li, l) in limbs.iter().enumerate() {
            let mut starts = Vec::new();
            for k in 0..l.transforms.len() {
                starts.push(parameters.len());
                for (c, comp) in COMPONENTS.iter().enumerate() {
                    parameters.push(Parameter {
                        name: format!("{}.T{}{}.{}", l.name, k, k + 1, comp),
                        paper: format!("^{}{}_{{{},{}}}", k, PAPER_COMPONENTS[c], k + 1, li + 1),
                        kind: ParameterKind::Structural {
                            limb: li,
                            transform: k,
                            component: c,
                        },
                        unit: if c < 3 { Unit::Mm } else { Unit::Rad },
                    });
                }
            }
            structural_start.push(starts);
        }
        let setup = Setup::for_points(points.len());
        let mut model = Model {
            name,
            base_in_world,
            tool_in_measurement,
            setup,
            points,
            limbs: Vec::new(),
            main,
            platform,
            actuated,
            passive,
            parameters,
            prior_sigmas: Vec::new(),
            structural_start,
            offset_index,
        };
        // Attachment of closing limbs: their end frame in the platform frame at the reference.
        if let Some(p) = platform {
            let platform_ref = chain_pose(&limbs[main], &home_values(&limbs[main]), p.joint);
            for l in limbs.iter_mut().filter(|l| l.closes_on_platform) {
                let end = chain_pose(l, &home_values(l), l.joints.len() + 1);
                l.attach = platform_ref.inverse() * end;
            }
        }
        model.limbs = limbs;
        model.prior_sigmas = priors::class_sigmas(&model, &priors::PriorClasses::default());
        check_platform_is_fixed(&model)?;
        Ok(model)
    }

    /// The reference pose of the measurement frame `{R_m}` in `{R_w}`: its
    /// pose at the home configuration, where every closing limb meets the
    /// platform by construction (their attachments are defined there), so no
    /// closure needs solving.
    pub fn reference_pose(&self) -> Pose {
        let main = &self.limbs[self.main];
        let end = chain_pose(main, &home_values(main), main.joints.len() + 1);
        self.base_in_world * end * self.tool_in_measurement.inverse()
    }

    /// Number of source-error parameters.
    pub fn n_parameters(&self) -> usize {
        self.parameters.len()
    }

    /// Number of actuated joints (length of a command vector).
    pub fn n_commands(&self) -> usize {
        self.actuated.len()
    }

    /// Index of the first of the six parameters of `T_{k,k+1}` of `limb`.
    pub fn structural_index(&self, limb: usize, k: usize) -> usize {
        self.structural_start[limb][k]
    }

    /// Index of the offset of `joint` of `limb`, if it is actuated.
    pub fn offset_index(&self, limb: usize, joint: usize) -> Option<usize> {
        self.offset_index[limb][joint]
    }

    /// A fingerprint of the nominal geometry, the frames and the measurement
    /// points (FNV-1a of their values rounded to 1e-9): a parameter file
    /// records it, and a file made for another robot is refused.
    pub fn fingerprint(&self) -> String {
        let mut h: u64 = 0xcbf29ce484222325;
        let mut feed = |v: f64| {
            let q = (v * 1e9).round() as i64;
            for b in q.to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x100000001b3);
            }
        };
        let pose = |g: &crate::se3::Pose, feed: &mut dyn FnMut(f64)| {
            for v in g.to_homogeneous().iter() {
                feed(*v);
            }
        };
        pose(&self.base_in_world, &mut feed);
        pose(&self.tool_in_measurement, &mut feed);
        for l in &self.limbs {
            for t in &l.transforms {
                pose(t, &mut feed);
            }
        }
        for p in &self.points {
            for v in p.iter() {
                feed(*v);
            }
        }
        format!("{h:016x}")
    }

    /// Index of a parameter by canonical name.
    pub fn parameter_index(&self, name: &str) -> Option<usize> {
        self.parameters.iter().position(|p| p.name == name)
    }

    /// The commands of the reference configuration.
    pub fn home_commands(&self) -> Vec<f64> {
        self.actuated
            .iter()
            .map(|&(l, j)| self.limbs[l].joints[j].home)
            .collect()
    }

    /// The actuated joints, in command order.
    pub fn actuated_joints(&self) -> impl Iterator<Item = &Joint> {
        self.actuated.iter().map(|&(l, j)| &self.limbs[l].joints[j])
    }
}

/// The wrenches that fix the platform, one row each, with the limb each comes
/// from: for every closing limb those reciprocal to its passive joints (a UPS
/// limb's actuation wrench along the leg), for the main limb those reciprocal
/// to its passive joints before the platform (the UP limb's constraint wrenches).
pub fn platform_wrenches(model: &Model, twists: &[Vec<Twist>]) -> Result<Vec<(usize, Twist)>> {
    let mut out = Vec::new();
    for_each_platform_wrench(model, twists, |l, w| out.push((l, *w)))?;
    Ok(out)
}

/// The six wrenches of [`platform_wrenches`] as the rows of `W` (Eq. (11)),
/// with the limb of each row, without allocating (the error model's inner
/// loop). An error when the limbs do not impose exactly six.
pub fn platform_wrench_matrix(
    model: &Model,
    twists: &[Vec<Twist>],
) -> Result<([usize; 6], Matrix6<f64>)> {
    let (mut limbs, mut w, mut n) = ([0usize; 6], Matrix6::zeros(), 0usize);
    for_each_platform_wrench(model, twists, |l, wr| {
        if n < 6 {
            limbs[n] = l;
            w.row_mut(n).copy_from(&wr.transpose());
        }
        n += 1;
    })?;
    if n != 6 {
        return Err(Error::Closure {
            reason: format!("the limbs impose {n} wrenches on the platform here, not 6"),
        });
    }
    Ok((limbs, w))
}

/// Calls `sink(limb, wrench)` for every wrench of [`platform_wrenches`], in order.
fn for_each_platform_wrench(
    model: &Model,
    twists: &[Vec<Twist>],
    mut sink: impl FnMut(usize, &Twist),
) -> Result<()> {
    let Some(p) = model.platform else {
        return Ok(());
    };
    for (l, limb) in model.limbs.iter().enumerate() {
        let upto = if l == model.main {
            p.joint
        } else {
            limb.joints.len()
        };
        let dependent = || {
            Error::description(
                format!("limbs ({})", limb.name),
                "its passive joint axes are linearly dependent",
            )
        };
        let (mut passive, mut n) = ([Twist::zeros(); 6], 0usize);
        for j in (0..upto).filter(|&j| !limb.joints[j].actuated) {
            if n == 6 {
                return Err(dependent());
            }
            passive[n] = twists[l][j];
            n += 1;
        }
        let mut ws = [Twist::zeros(); 6];
        let count =
            crate::se3::reciprocal_wrenches_into(&passive[..n], &mut ws).ok_or_else(dependent)?;
        for w in &ws[..count] {
            sink(l, w);
        }
    }
    Ok(())
}

/// Checks at the reference configuration that the limbs fix the platform: six
/// independent wrenches in all (Eq. (11) needs `[J_Pa; J_Pc]` invertible).
fn check_platform_is_fixed(model: &Model) -> Result<()> {
    if model.platform.is_none() {
        return Ok(());
    }
    let twists: Vec<Vec<Twist>> = model.limbs.iter().map(home_twists).collect();
    let ws = platform_wrenches(model, &twists)?;
    if ws.len() != 6 {
        return Err(Error::description(
            "limbs",
            format!(
                "the limbs impose {} wrenches on the platform, 6 are needed to fix it (actuated + constraint)",
                ws.len()
            ),
        ));
    }
    let a = Matrix6::from_fn(|i, j| ws[i].1[j]);
    let sv = a.svd(false, false).singular_values;
    let (mx, mn) = (sv.max(), sv.min());
    if mn < 1e-9 * mx {
        return Err(Error::description(
            "limbs",
            format!("the limbs do not fix the platform at the reference configuration (wrench matrix condition {:.1e})", mx / mn),
        ));
    }
    Ok(())
}

/// Spatial unit twists (`{R_0}`) of a nominal limb's joints at their home values.
fn home_twists(l: &Limb) -> Vec<Twist> {
    let mut g = Pose::identity();
    l.transforms
        .iter()
        .zip(&l.joints)
        .map(|(t, j)| {
            let a = g * t;
            g = a * j.displacement(j.home);
            j.kind.spatial_twist(&a)
        })
        .collect()
}

/// The home values of a limb's joints.
pub(crate) fn home_values(l: &Limb) -> Vec<f64> {
    l.joints.iter().map(|j| j.home).collect()
}

/// Pose (in `{R_0}`) of the frame after joint `upto` (1-based; `n+1` = end
/// frame) of a nominal limb at joint values `q`.
pub(crate) fn chain_pose(l: &Limb, q: &[f64], upto: usize) -> Pose {
    let n = l.joints.len();
    let mut g = Pose::identity();
    for ((t, j), qk) in l.transforms.iter().zip(&l.joints).zip(q).take(upto.min(n)) {
        g = g * t * j.displacement(*qk);
    }
    if upto > n {
        g *= l.transforms[n];
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::se3::exp_se3;

    fn test_joint(kind: JointKind) -> Joint {
        Joint {
            name: "j".into(),
            kind,
            actuated: true,
            home: 0.0,
            limits: None,
        }
    }

    #[test]
    fn eq_1_joint_displacement_is_the_exponential_of_its_twist() {
        for kind in [JointKind::Revolute, JointKind::Prismatic] {
            let j = test_joint(kind);
            for q in [-2.5, -0.3, 0.0, 1e-9, 0.7, 3.0, 250.0] {
                let a = j.displacement(q).to_homogeneous();
                let b = exp_se3(&(j.local_twist() * q)).to_homogeneous();
                assert!((a - b).amax() < 1e-12, "{kind:?} {q}");
            }
        }
    }

    /// The specialised `a · J(q)` and z axis against the general product and
    /// the rotation matrix, at random frames.
    #[test]
    fn displaced_is_the_product_with_the_displacement() {
        let mut r = crate::linalg::rng::Rng::new(8);
        for kind in [JointKind::Revolute, JointKind::Prismatic] {
            let j = test_joint(kind);
            for _ in 0..100 {
                let xi = crate::se3::Twist::from_fn(|_, _| r.normal() * 2.0);
                let a = exp_se3(&xi);
                let q = r.normal() * 2.0;
                let got = j.displaced(&a, q).to_homogeneous();
                let want = (a * j.displacement(q)).to_homogeneous();
                assert!((got - want).amax() < 1e-12 * (1.0 + want.amax()));
                let z = a.to_homogeneous().fixed_view::<3, 1>(0, 2).into_owned();
                assert!((z_axis(&a) - z).amax() < 1e-14);
            }
        }
    }
}

//! The virtual robot: seeded draws of the source errors (the "truth") with the
//! default sigmas of `docs/paper-robot.md`.

use crate::error::{Error, Result};
use crate::linalg::rng::Rng;
use crate::robot::{JointKind, Model, ParameterKind, Unit};

/// Standard deviations of the truth source errors (mm, rad).
#[derive(Debug, Clone, Copy)]
pub struct TruthSigmas {
    /// Offsets of prismatic actuated joints (mm).
    pub prismatic_offset: f64,
    /// Offsets of revolute actuated joints (rad).
    pub revolute_offset: f64,
    /// Structural translations (mm).
    pub translation: f64,
    /// Structural rotations (rad).
    pub rotation: f64,
}

impl Default for TruthSigmas {
    /// `docs/paper-robot.md`: legs 0.5 mm, wrist 2 mrad, 0.15 mm, 1.8 mrad.
    fn default() -> Self {
        TruthSigmas {
            prismatic_offset: 0.5,
            revolute_offset: 2e-3,
            translation: 0.15,
            rotation: 1.8e-3,
        }
    }
}

impl TruthSigmas {
    /// These sigmas times `k`.
    ///
    /// # Errors
    /// [`Error::Option`] unless `0 <= k <= 100` (larger errors are no
    /// calibration: the robot would not reach its own plan).
    pub fn scaled(self, k: f64) -> Result<Self> {
        if !(k.is_finite() && (0.0..=100.0).contains(&k)) {
            return Err(Error::Option {
                option: "scale".into(),
                reason: format!(
                    "{}: a factor between 0 and 100 on the default sigmas",
                    crate::error::shown_number(k)
                ),
            });
        }
        Ok(TruthSigmas {
            prismatic_offset: self.prismatic_offset * k,
            revolute_offset: self.revolute_offset * k,
            translation: self.translation * k,
            rotation: self.rotation * k,
        })
    }
}

/// Draws every source error from a zero-mean Gaussian (canonical order).
pub fn draw_truth(model: &Model, sigmas: &TruthSigmas, seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    model
        .parameters
        .iter()
        .map(|p| {
            let sigma = match p.kind {
                ParameterKind::Offset { limb, joint } => match model.limbs[limb].joints[joint].kind
                {
                    JointKind::Prismatic => sigmas.prismatic_offset,
                    JointKind::Revolute => sigmas.revolute_offset,
                },
                ParameterKind::Structural { .. } => match p.unit {
                    Unit::Mm => sigmas.translation,
                    Unit::Rad => sigmas.rotation,
                },
            };
            sigma * rng.normal()
        })
        .collect()
}

/// The virtual tracker and the robot's repeatability.
#[derive(Debug, Clone, Copy)]
pub struct TrackerSettings {
    /// Measurements per pose.
    pub reps: u32,
    /// Tracker noise per point and axis (mm, 1 sigma).
    pub tracker_sigma: f64,
    /// Per-visit joint noise of prismatic joints (mm, 1 sigma).
    pub prismatic_noise: f64,
    /// Per-visit joint noise of revolute joints (rad, 1 sigma).
    pub revolute_noise: f64,
    /// Probability that a reflector is lost on a visit.
    pub lost_rate: f64,
}

impl Default for TrackerSettings {
    /// `docs/paper-robot.md`: 3 reps, 0.010 mm tracker, 1.4e-3 mm legs, 1.4e-5 rad wrist.
    fn default() -> Self {
        TrackerSettings {
            reps: 3,
            tracker_sigma: 0.010,
            prismatic_noise: 1.4e-3,
            revolute_noise: 1.4e-5,
            lost_rate: 0.0,
        }
    }
}

impl TrackerSettings {
    /// Checks every setting, naming the one out of range.
    ///
    /// # Errors
    /// [`Error::Option`]: `reps` outside 1..=1000, a noise that is negative,
    /// not finite or above 100 mm / 0.1 rad (no tracker or robot is that
    /// poor: such a value is a unit mistake), `lost_rate` outside `[0, 1)`.
    pub fn validate(&self) -> Result<()> {
        let bad = |option: &str, reason: String| {
            Err(Error::Option {
                option: option.into(),
                reason,
            })
        };
        if !(1..=1000).contains(&self.reps) {
            return bad(
                "reps",
                format!("{}: between 1 and 1000 visits per pose", self.reps),
            );
        }
        for (name, v, max, unit) in [
            ("tracker_sigma", self.tracker_sigma, 100.0, "mm"),
            ("joint_noise (prismatic)", self.prismatic_noise, 100.0, "mm"),
            ("joint_noise (revolute)", self.revolute_noise, 0.1, "rad"),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return bad(
                    name,
                    format!(
                        "{}: a standard deviation between 0 and {max} {unit}",
                        crate::error::shown_number(v)
                    ),
                );
            }
        }
        if !(self.lost_rate.is_finite() && (0.0..1.0).contains(&self.lost_rate)) {
            return bad(
                "lost_rate",
                format!("{}: a probability in [0, 1)", self.lost_rate),
            );
        }
        Ok(())
    }
}

pub use crate::measurement::RawMeasurement as SimulatedRow;

/// Sends `commands` to the actual robot `truth` and returns what the tracker
/// sees, `reps` visits each with joint noise, point noise and lost reflectors.
/// Seeded: the same inputs give the same numbers.
pub fn simulate_measurements(
    truth: &crate::kinematics::Geometry,
    commands: &[(String, Vec<f64>)],
    settings: &TrackerSettings,
    seed: u64,
) -> crate::Result<Vec<SimulatedRow>> {
    settings.validate()?;
    let model = truth.model;
    if model.points.is_empty() {
        // a file of no measurement columns would pass for a simulation
        return Err(crate::Error::Description {
            field: "measurement".into(),
            reason: format!(
                "robot '{}' is measured as 6-D poses (kind = \"{}\"); the virtual tracker measures reflector points: give the description's reflectors (kind = \"points\", points = [[x, y, z], ...] in mm in the flange frame) to rehearse its calibration",
                model.name,
                model.setup.kind.name()
            ),
        });
    }
    let mut rng = Rng::new(seed ^ 0x5EED_7A4C);
    let mut out = Vec::with_capacity(commands.len() * settings.reps as usize);
    // each pose's first visit starts the closure from the nominal robot's
    // joints at its commands (closed form, where the robot has one: a
    // calibration error from the root), else from the pose solved last (the
    // poses of a plan are neighbours); the next visits from the first (a
    // joint noise away); in place: one state for the whole plan
    let mut s = crate::kinematics::home_state(truth);
    for (id, cmd) in commands {
        for rep in 1..=settings.reps {
            let noisy: Vec<f64> = cmd
                .iter()
                .zip(model.actuated_joints())
                .map(|(c, j)| {
                    let s = if j.kind == JointKind::Prismatic {
                        settings.prismatic_noise
                    } else {
                        settings.revolute_noise
                    };
                    c + s * rng.normal()
                })
                .collect();
            if rep == 1 {
                crate::kinematics::start_closure(truth, &noisy, &mut s);
            }
            crate::kinematics::forward_kinematics_into(truth, &noisy, &mut s).map_err(|e| {
                crate::Error::Unreachable {
                    pose: id.clone(),
                    reason: format!("the virtual robot cannot go there: {e}"),
                }
            })?;
            let pts = model
                .points
                .iter()
                .map(|p| {
                    let q = (s.measurement * nalgebra::Point3::from(*p)).coords;
                    let noise = nalgebra::Vector3::new(rng.normal(), rng.normal(), rng.normal())
                        * settings.tracker_sigma;
                    let lost = settings.lost_rate > 0.0 && rng.uniform() < settings.lost_rate;
                    (!lost).then_some(q + noise)
                })
                .collect();
            out.push((id.clone(), rep, cmd.clone(), pts));
        }
    }
    Ok(out)
}

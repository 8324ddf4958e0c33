//! The virtual robot: seeded draws of the source errors (the "truth") with the
//! default sigmas of `paper-robot.md`.

use crate::rng::Rng;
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
    /// `paper-robot.md`: legs 0.5 mm, wrist 2 mrad, 0.15 mm, 1.8 mrad.
    fn default() -> Self {
        TruthSigmas { prismatic_offset: 0.5, revolute_offset: 2e-3, translation: 0.15, rotation: 1.8e-3 }
    }
}

impl TruthSigmas {
    /// These sigmas times `k`.
    pub fn scaled(self, k: f64) -> Self {
        TruthSigmas {
            prismatic_offset: self.prismatic_offset * k,
            revolute_offset: self.revolute_offset * k,
            translation: self.translation * k,
            rotation: self.rotation * k,
        }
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
                ParameterKind::Offset { limb, joint } => match model.limbs[limb].joints[joint].kind {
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

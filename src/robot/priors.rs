//! Prior sizes of the source errors: one zero-mean Gaussian per parameter,
//! the manufacturing and assembly tolerances one would assume for the robot
//! before any measurement. They are what the MAP estimator
//! (`identification::map`) pins the directions the data cannot determine to,
//! and what the noise-aware identifiability (`identification::practical`)
//! measures the data against.
//!
//! # In a description
//! ```toml
//! [priors]                      # every field optional; units of files (mm, deg)
//! prismatic_offset_mm = 1.0     # zero of an actuated slider (leg offsets)
//! revolute_offset_deg = 0.2     # zero of an actuated revolute (encoder offsets)
//! translation_mm = 0.2          # every translation component of a fixed transform
//! rotation_deg = 0.15           # every rotation component of a fixed transform
//! [priors.parameters]           # per-parameter overrides, canonical names
//! "L1.T56.dy" = 0.5
//! ```
//!
//! # Defaults and their reason (1 σ)
//! - leg / slider offsets 1.0 mm: the zero of a linear encoder is set at
//!   assembly against a gauge; the leg length between a U and an S centre
//!   stacks the tolerances of two joint housings and the tube (about ±1 mm
//!   is what a machine of this size is built to before calibration);
//! - revolute encoder offsets 0.2° (3.5 mrad): mounting an absolute encoder
//!   or setting a reference mark without a fixture;
//! - link translations 0.2 mm: IT8-IT9 machining of 300-800 mm dimensions plus
//!   bearing seats and bolted joints;
//! - link rotations 0.15° (2.6 mrad): squareness and parallelism of bores and
//!   faces over 100-300 mm bases.
//!
//! The defaults are deliberately wider than the virtual robot's truth sigmas
//! (0.5 mm, 2 mrad, 0.15 mm, 1.8 mrad of `paper-robot.md`): a prior must be an
//! honest tolerance, not the answer.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{JointKind, Model, ParameterKind, Unit};
use crate::error::{Error, Result};

/// The `[priors]` section of a description (mm and deg).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PriorsDesc {
    /// Prior σ of a prismatic joint's offset (mm); default when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prismatic_offset_mm: Option<f64>,
    /// Prior σ of a revolute joint's offset (deg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub revolute_offset_deg: Option<f64>,
    /// Prior σ of each translation error of a fixed transform (mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translation_mm: Option<f64>,
    /// Prior σ of each rotation error of a fixed transform (deg).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_deg: Option<f64>,
    /// Per-parameter overrides by canonical name (mm or deg by the parameter's unit).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub parameters: BTreeMap<String, f64>,
}

/// Prior standard deviations per parameter class (mm and rad inside).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PriorClasses {
    /// Prior σ of a prismatic joint's offset (mm).
    pub prismatic_offset: f64,
    /// Prior σ of a revolute joint's offset (rad).
    pub revolute_offset: f64,
    /// Prior σ of a fixed transform's translation errors (mm).
    pub translation: f64,
    /// Prior σ of a fixed transform's rotation errors (rad).
    pub rotation: f64,
}

impl Default for PriorClasses {
    /// The documented defaults of this module.
    fn default() -> Self {
        PriorClasses {
            prismatic_offset: 1.0,
            revolute_offset: 0.2f64.to_radians(),
            translation: 0.2,
            rotation: 0.15f64.to_radians(),
        }
    }
}

fn positive(field: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::description(
            format!("priors.{field}"),
            format!("{v}: a prior size must be a positive number"),
        ))
    }
}

/// The prior sigma of every parameter of `model` (canonical order, mm and
/// rad) from the class sizes.
pub fn class_sigmas(model: &Model, c: &PriorClasses) -> Vec<f64> {
    model
        .parameters
        .iter()
        .map(|p| match p.kind {
            ParameterKind::Offset { limb, joint } => match model.limbs[limb].joints[joint].kind {
                JointKind::Prismatic => c.prismatic_offset,
                JointKind::Revolute => c.revolute_offset,
            },
            ParameterKind::Structural { .. } => match p.unit {
                Unit::Mm => c.translation,
                Unit::Rad => c.rotation,
            },
        })
        .collect()
}

impl PriorsDesc {
    /// Prior sigmas of every parameter of `model`: defaults, then the class
    /// sizes given, then the per-parameter overrides.
    ///
    /// # Errors
    /// A non-positive size, or an override naming no parameter of the robot.
    pub fn sigmas(&self, model: &Model) -> Result<Vec<f64>> {
        let d = PriorClasses::default();
        let c = PriorClasses {
            prismatic_offset: match self.prismatic_offset_mm {
                Some(v) => positive("prismatic_offset_mm", v)?,
                None => d.prismatic_offset,
            },
            revolute_offset: match self.revolute_offset_deg {
                Some(v) => positive("revolute_offset_deg", v)?.to_radians(),
                None => d.revolute_offset,
            },
            translation: match self.translation_mm {
                Some(v) => positive("translation_mm", v)?,
                None => d.translation,
            },
            rotation: match self.rotation_deg {
                Some(v) => positive("rotation_deg", v)?.to_radians(),
                None => d.rotation,
            },
        };
        let mut s = class_sigmas(model, &c);
        for (name, &v) in &self.parameters {
            let i = model.parameter_index(name).ok_or_else(|| {
                Error::description(
                    format!("priors.parameters.\"{name}\""),
                    "no source error of this robot has that name",
                )
            })?;
            let v = positive(&format!("parameters.\"{name}\""), v)?;
            s[i] = match model.parameters[i].unit {
                Unit::Mm => v,
                Unit::Rad => v.to_radians(),
            };
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::builtin::load_robot;

    #[test]
    fn overrides_and_classes_apply_in_the_units_of_files() {
        let model = load_robot("paper").unwrap();
        let mut d = PriorsDesc {
            rotation_deg: Some(0.5),
            ..Default::default()
        };
        d.parameters.insert("L1.T56.dy".into(), 0.7);
        d.parameters.insert("L4.off_th4".into(), 1.0);
        let s = d.sigmas(&model).unwrap();
        let at = |n: &str| s[model.parameter_index(n).unwrap()];
        assert_eq!(at("L1.T56.dy"), 0.7);
        assert!((at("L4.off_th4") - 1f64.to_radians()).abs() < 1e-15);
        assert!((at("L2.T01.da") - 0.5f64.to_radians()).abs() < 1e-15);
        assert_eq!(at("L2.off_l2"), 1.0);
        assert_eq!(at("L2.T01.dx"), 0.2);
    }

    #[test]
    fn bad_priors_are_refused_by_name() {
        let model = load_robot("paper").unwrap();
        let mut d = PriorsDesc::default();
        d.parameters.insert("L9.T00.dx".into(), 0.1);
        let e = d.sigmas(&model).unwrap_err().to_string();
        assert!(e.contains("L9.T00.dx"), "{e}");
        let d = PriorsDesc {
            translation_mm: Some(-1.0),
            ..Default::default()
        };
        let e = d.sigmas(&model).unwrap_err().to_string();
        assert!(e.contains("translation_mm"), "{e}");
    }
}

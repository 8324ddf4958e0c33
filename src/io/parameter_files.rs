//! Making parameter files from what the library computes: a drawn truth or
//! an identification. Non-finite numbers never reach a file.

use super::ParameterFile;
use crate::error::{Error, Result};
use crate::identification::Identification;
use crate::robot::Model;

impl ParameterFile {
    /// A parameter file of `values` for `model`, checked: one finite value
    /// per source error. A standard error that is not finite is no standard
    /// error (the direction is not determined): it is dropped and the
    /// parameter listed as unidentifiable.
    ///
    /// # Errors
    /// [`Error::Parameters`] on a length mismatch or a non-finite value.
    pub fn new(
        model: &Model,
        values: Vec<f64>,
        standard_errors: Vec<Option<f64>>,
        unidentifiable: Vec<usize>,
        comment: String,
    ) -> Result<Self> {
        let n = model.n_parameters();
        if values.len() != n || standard_errors.len() != n {
            return Err(Error::Parameters {
                reason: format!(
                    "{} values and {} standard errors for a robot of {n} source errors",
                    values.len(),
                    standard_errors.len()
                ),
            });
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::Parameters {
                reason: format!(
                    "{} is not finite: nothing written",
                    model.parameters[i].name
                ),
            });
        }
        let mut unidentifiable = unidentifiable;
        let standard_errors = standard_errors
            .into_iter()
            .enumerate()
            .map(|(i, se)| match se {
                Some(v) if !v.is_finite() => {
                    unidentifiable.push(i);
                    None
                }
                s => s,
            })
            .collect();
        unidentifiable.sort_unstable();
        unidentifiable.dedup();
        Ok(ParameterFile {
            robot: model.name.clone(),
            values,
            standard_errors,
            unidentifiable,
            comment,
        })
    }

    /// The file of an identification: its values, standard errors, and the
    /// parameters it did not estimate (kept at their initial value).
    pub fn identified(model: &Model, est: &Identification, comment: String) -> Result<Self> {
        let estimated: std::collections::HashSet<usize> = est.estimated.iter().copied().collect();
        let unidentifiable = (0..model.n_parameters())
            .filter(|i| !estimated.contains(i))
            .collect();
        Self::new(
            model,
            est.values.clone(),
            est.standard_errors.clone(),
            unidentifiable,
            comment,
        )
    }
}

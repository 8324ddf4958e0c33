//! The multicollinearity diagnosis (Eqs. (28)–(30), Tables 3-4): the
//! condition of the offset columns `κ_J`, the condition indices of each
//! limb's structural-error columns, and Belsley's variance-decomposition
//! proportions, which name the source errors caught in each near-dependency.
//!
//! # Equations
//! `H = [J' G'_1 … G'_4]` (Eq. (28)). For a block `X` with SVD `X = U diag(μ) Vᵀ`,
//! the condition indices are `η_j = μ_max / μ_j` (Eq. (29)); a relationship is
//! counted for each `η_j > 30 κ_J`. The variance of the estimate of
//! parameter k is `σ² Σ_j v_kj² / μ_j²`, and
//! `π_jk = (v_kj² / μ_j²) / Σ_j' (v_kj'² / μ_j'²)` is the share of it that
//! comes from `μ_j` (Belsley, Kuh & Welsch 1980). The paper's Eq. (30) sums over
//! the parameter index k instead of the singular-value index j; here each
//! parameter's proportions sum to one over j, as Belsley defines them.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::linalg::{thin_svd, unit_columns};
use crate::robot::Model;

/// How columns are scaled before the diagnosis (the `--scaling` flag with
/// the `cli` feature).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Scaling {
    /// Raw columns, mm and rad (the paper's magnitudes).
    Paper,
    /// Columns scaled to unit length (Belsley's standard).
    Unit,
}

/// Condition indices and variance-decomposition proportions of one block.
#[derive(Debug, Clone, Serialize)]
pub struct Civdp {
    /// Canonical indices of the block's columns.
    pub columns: Vec<usize>,
    /// Singular values, nonincreasing.
    pub singular_values: Vec<f64>,
    /// `η_j = μ_max / μ_j`.
    pub condition_indices: Vec<f64>,
    /// `π[j][k]`: share of parameter k's variance from singular value j.
    pub proportions: Vec<Vec<f64>>,
}

/// CIVDP of the columns `cols` of `h` (by SVD).
pub fn civdp(h: &DMatrix<f64>, cols: &[usize], scaling: Scaling) -> Civdp {
    if cols.is_empty() || h.nrows() == 0 {
        // a limb with no irreducible structural column has nothing to diagnose
        return Civdp {
            columns: cols.to_vec(),
            singular_values: Vec::new(),
            condition_indices: Vec::new(),
            proportions: Vec::new(),
        };
    }
    let x = DMatrix::from_fn(h.nrows(), cols.len(), |i, c| h[(i, cols[c])]);
    let x = match scaling {
        Scaling::Paper => x,
        Scaling::Unit => unit_columns(&x).0,
    };
    let svd = thin_svd(&x);
    let mu: Vec<f64> = svd.s.iter().copied().collect();
    let p = cols.len();
    // φ_kj = v_kj² / μ_j², normalised over j for each parameter k
    let phi_kj = |k: usize, j: usize| (svd.v[(k, j)] / mu[j]).powi(2);
    let totals: Vec<f64> = (0..p)
        .map(|k| (0..mu.len()).map(|j| phi_kj(k, j)).sum())
        .collect();
    let phi: Vec<Vec<f64>> = (0..mu.len())
        .map(|j| (0..p).map(|k| phi_kj(k, j) / totals[k]).collect())
        .collect();
    let max = mu.first().copied().unwrap_or(1.0);
    Civdp {
        columns: cols.to_vec(),
        condition_indices: mu.iter().map(|m| max / m).collect(),
        singular_values: mu,
        proportions: phi,
    }
}

/// The multicollinearity diagnosis of a set of commands on the nominal robot
/// (Tables 2–4): `H` at the commands (Eq. (27)), its irreducible set, and
/// the CIVDP of each limb (Eqs. (28)–(30)). One pipeline for `diagnose`
/// and the experiment ([`diagnose_nominal`]).
pub fn diagnose_commands(
    model: &Model,
    commands: &[&[f64]],
    scaling: Scaling,
) -> crate::error::Result<(
    crate::identification::identifiability::Identifiability,
    Diagnosis,
)> {
    let nominal = crate::identification::NominalLinearisation::new(model, commands)?;
    let d = diagnose_nominal(model, &nominal, scaling);
    Ok((nominal.identifiability().clone(), d))
}

/// [`diagnose_commands`] of a nominal linearisation already computed.
pub fn diagnose_nominal(
    model: &Model,
    nominal: &crate::identification::NominalLinearisation,
    scaling: Scaling,
) -> Diagnosis {
    diagnose(
        model,
        nominal.h(),
        &nominal.identifiability().irreducible,
        scaling,
    )
}

#[cfg(test)]
mod empty_tests {
    use super::*;

    #[test]
    fn an_empty_block_has_nothing_to_diagnose() {
        let c = civdp(&DMatrix::zeros(6, 3), &[], Scaling::Unit);
        assert!(c.condition_indices.is_empty() && c.proportions.is_empty());
    }
}

/// One near-dependency: a large condition index and the parameters whose
/// variance it dominates (π > 0.5).
#[derive(Debug, Clone, Serialize)]
pub struct CollinearGroup {
    /// The condition index `η_j = μ_max / μ_j` (above `30 κ_J`), Eq. (29).
    pub condition_index: f64,
    /// Canonical indices of the parameters with a variance-decomposition proportion above 0.5 from this `μ_j`, Eq. (30).
    pub parameters: Vec<usize>,
}

/// The diagnosis of one limb's structural-error columns.
#[derive(Debug, Clone, Serialize)]
pub struct LimbDiagnosis {
    /// The limb's name.
    pub limb: String,
    /// Condition indices and variance-decomposition proportions of the limb's structural-error block `G'_i` (Eqs. (29)–(30)).
    pub civdp: Civdp,
    /// Condition indices above the threshold.
    pub relationships: usize,
    /// The near-dependencies, one per condition index above the threshold.
    pub groups: Vec<CollinearGroup>,
}

/// The whole diagnosis.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnosis {
    /// How the columns were scaled before the SVD.
    pub scaling: Scaling,
    /// Condition number of the offset columns `J'`.
    pub kappa_j: f64,
    /// `30 κ_J`.
    pub threshold: f64,
    /// The diagnosis of each limb's block `G'_i` of `H` (Eq. (28)), in model order.
    pub limbs: Vec<LimbDiagnosis>,
}

impl Diagnosis {
    /// Canonical indices of every parameter caught in a collinear group.
    pub fn collinear_parameters(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .limbs
            .iter()
            .flat_map(|l| l.groups.iter().flat_map(|g| g.parameters.iter().copied()))
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// Variance proportion above which a parameter belongs to a near-dependency.
pub const VDP_THRESHOLD: f64 = 0.5;
/// The factor on `κ_J` above which a condition index counts.
pub const CI_FACTOR: f64 = 30.0;

/// Diagnoses `h` on the irreducible set `irreducible` (Eq. (28) split by limb).
pub fn diagnose(
    model: &Model,
    h: &DMatrix<f64>,
    irreducible: &[usize],
    scaling: Scaling,
) -> Diagnosis {
    let offsets: Vec<usize> = irreducible
        .iter()
        .copied()
        .filter(|&i| model.parameters[i].is_offset())
        .collect();
    let j = civdp(h, &offsets, scaling);
    let kappa_j = j.condition_indices.last().copied().unwrap_or(1.0);
    let threshold = CI_FACTOR * kappa_j;
    let limbs = model
        .limbs
        .iter()
        .enumerate()
        .map(|(l, limb)| {
            let cols: Vec<usize> = irreducible
                .iter()
                .copied()
                .filter(|&i| !model.parameters[i].is_offset() && model.parameters[i].limb() == l)
                .collect();
            let c = civdp(h, &cols, scaling);
            let mut groups = Vec::new();
            for (jdx, &ci) in c.condition_indices.iter().enumerate() {
                if ci > threshold {
                    let parameters: Vec<usize> = (0..cols.len())
                        .filter(|&k| c.proportions[jdx][k] > VDP_THRESHOLD)
                        .map(|k| cols[k])
                        .collect();
                    groups.push(CollinearGroup {
                        condition_index: ci,
                        parameters,
                    });
                }
            }
            LimbDiagnosis {
                limb: limb.name.clone(),
                relationships: groups.len(),
                civdp: c,
                groups,
            }
        })
        .collect();
    Diagnosis {
        scaling,
        kappa_j,
        threshold,
        limbs,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::random_matrix as random;

    #[test]
    fn eq_30_proportions_match_an_eigen_decomposition_of_xtx() {
        let x = random(50, 6, 3);
        let cols: Vec<usize> = (0..6).collect();
        let c = civdp(&x, &cols, Scaling::Paper);
        // independent: eigenvectors t_j and eigenvalues λ_j = μ_j² of XᵀX
        let eig = (x.transpose() * &x).symmetric_eigen();
        let mut order: Vec<usize> = (0..6).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        for k in 0..6 {
            let total: f64 = order
                .iter()
                .map(|&j| eig.eigenvectors[(k, j)].powi(2) / eig.eigenvalues[j])
                .sum();
            for (jj, &j) in order.iter().enumerate() {
                let pi = eig.eigenvectors[(k, j)].powi(2) / eig.eigenvalues[j] / total;
                assert!((pi - c.proportions[jj][k]).abs() < 1e-9, "j {jj} k {k}");
            }
        }
        for (jj, &j) in order.iter().enumerate() {
            assert!((eig.eigenvalues[j].sqrt() - c.singular_values[jj]).abs() < 1e-9);
        }
        // each parameter's proportions sum to one
        for k in 0..6 {
            assert!(((0..6).map(|j| c.proportions[j][k]).sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn eq_29_a_planted_near_dependency_is_named() {
        // column 4 ≈ column 1 + 2 column 3: one large condition index, naming 1, 3, 4
        let mut x = random(80, 6, 7);
        let noise = random(80, 1, 8);
        for i in 0..80 {
            x[(i, 4)] = x[(i, 1)] + 2.0 * x[(i, 3)] + 1e-5 * noise[(i, 0)];
        }
        let c = civdp(&x, &(0..6).collect::<Vec<_>>(), Scaling::Unit);
        let last = c.condition_indices.len() - 1;
        assert!(c.condition_indices[last] > 1e4, "{:?}", c.condition_indices);
        assert!(c.condition_indices[last - 1] < 100.0);
        let named: Vec<usize> = (0..6).filter(|&k| c.proportions[last][k] > 0.5).collect();
        assert_eq!(named, vec![1, 3, 4]);
    }
}

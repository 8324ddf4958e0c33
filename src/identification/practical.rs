//! Noise-aware (practical) identifiability: a direction of the parameter
//! space counts as identified only if the data determine it better than its
//! prior (its manufacturing tolerance) at the measured noise. The structural
//! rank rule of [`super::identifiability`] cuts only at the rounding-level gap,
//! so it keeps directions that the noise fills.
//!
//! # Equations
//! With the whitened Jacobian `W H` (rows scaled so the measurement noise
//! has unit covariance, times `1/s` for a noise factor `s² ≥ 1`), the prior
//! scales `S = diag σ` and a set of columns `C` (the irreducible set), the
//! data information in prior units is `F = S_C (W H_C)ᵀ (W H_C) S_C / s²`.
//! Along an eigenvector `v` of `F` with eigenvalue `λ`, the data alone give a
//! standard deviation `1/√λ` prior sigmas. The direction is **practically
//! unidentifiable** when `1/√λ > 1`: the data know less than the tolerance.
//! Such a direction is named by the columns that trade against each other
//! along it: with `u_i = v_i ‖J_i‖` (the direction in unit-scaled columns,
//! as the rank rule and the CIVDP see them), the parameters that carry at
//! least [`MEMBER_SHARE`] of `‖u‖²`, heaviest first (`L1.off_l1 ~ L1.T56.dy`).

use nalgebra::DMatrix;
use serde::Serialize;

use crate::robot::Model;

/// Share of a direction's squared norm a parameter needs to be named in it.
pub const MEMBER_SHARE: f64 = 0.1;

/// One practically unidentifiable direction.
#[derive(Debug, Clone, Serialize)]
pub struct FlatDirection {
    /// Canonical indices of its members, heaviest first.
    pub parameters: Vec<usize>,
    /// The component of each member in unit-scaled columns (`u_i / ‖u‖`).
    pub weights: Vec<f64>,
    /// Data-only standard deviation along it over the prior's (`1/√λ`; > 1).
    pub ratio: f64,
}

impl FlatDirection {
    /// `L1.off_l1 ~ L1.T56.dy`.
    pub fn name(&self, model: &Model) -> String {
        self.parameters
            .iter()
            .map(|&i| model.parameters[i].name.as_str())
            .collect::<Vec<_>>()
            .join(" ~ ")
    }
}

/// The practically unidentifiable directions among the columns `cols` of the
/// whitened `wh` (`W H`, all parameters), for prior sigmas `sigmas` (all
/// parameters) and noise factor `noise_factor` (`s²`, 1 at the tracker's
/// noise). Sorted by ratio, worst first. [`flat_spectrum`], then
/// [`flat_directions_of`].
pub fn flat_directions(
    wh: &DMatrix<f64>,
    cols: &[usize],
    sigmas: &[f64],
    noise_factor: f64,
) -> Vec<FlatDirection> {
    flat_spectrum(wh, cols, sigmas).map_or_else(Vec::new, |s| flat_directions_of(&s, noise_factor))
}

/// The singular value decomposition behind [`flat_directions`], which does
/// not depend on the noise factor (so it may be computed beside it).
pub struct FlatSpectrum {
    /// `J = W H S` on the columns, prior-scaled.
    j: DMatrix<f64>,
    /// The canonical index of each column of `J`.
    cols: Vec<usize>,
    /// The norm of each column of `J`.
    norms: Vec<f64>,
    /// The singular values of `J`, nonincreasing.
    sv: nalgebra::DVector<f64>,
    /// Its right singular vectors.
    v: DMatrix<f64>,
}

/// The spectrum of the prior-scaled columns `cols` of `wh`: None without
/// columns or rows.
pub fn flat_spectrum(wh: &DMatrix<f64>, cols: &[usize], sigmas: &[f64]) -> Option<FlatSpectrum> {
    if cols.is_empty() || wh.nrows() == 0 {
        return None;
    }
    let j = DMatrix::from_fn(wh.nrows(), cols.len(), |i, c| {
        wh[(i, cols[c])] * sigmas[cols[c]]
    });
    // F = JᵀJ / s² through the SVD of J (the normal matrix would lose the
    // small eigenvalues to rounding: its condition is the square of J's)
    let norms: Vec<f64> = (0..cols.len()).map(|c| j.column(c).norm()).collect();
    let (sv, v) = crate::linalg::singular_values_and_vectors(&j);
    Some(FlatSpectrum {
        j,
        cols: cols.to_vec(),
        norms,
        sv,
        v,
    })
}

/// The flat directions of a spectrum at noise factor `noise_factor`.
pub fn flat_directions_of(spectrum: &FlatSpectrum, noise_factor: f64) -> Vec<FlatDirection> {
    let FlatSpectrum {
        j,
        cols,
        norms,
        sv,
        v: sv_v,
    } = spectrum;
    let nf = noise_factor.max(1e-300);
    // singular values J lacks (fewer rows than columns) are zero
    let lambda = |k: usize| sv.get(k).map_or(0.0, |s| s * s / nf);
    let flat: Vec<usize> = (0..sv_v.ncols()).filter(|&k| lambda(k) < 1.0).collect();
    if flat.is_empty() {
        return Vec::new();
    }
    // The flat subspace V (p x k) is what the data leave to the prior; its
    // eigenvectors mix directions of nearly equal eigenvalues (the mirrored
    // limbs 2 and 3). A sparse basis of the same subspace: pivot the k
    // parameters that weigh most in it (column-pivoted QR of Vᵀ) and take
    // B = V V[piv, :]⁻¹, each column 1 at its own pivot and 0 at the others.
    let v = DMatrix::from_fn(cols.len(), flat.len(), |i, c| sv_v[(i, flat[c])]);
    let k = flat.len();
    let piv = crate::linalg::col_piv_qr(&v.transpose(), &[], Some(k)).perm;
    let vp = DMatrix::from_fn(k, k, |a, b| v[(piv[a], b)]);
    let basis = match vp.try_inverse() {
        Some(inv) => &v * inv,
        None => v.clone(),
    };
    let mut out = Vec::new();
    for c in 0..k {
        let b = basis.column(c);
        let b = b / b.norm().max(1e-300);
        let info = (j * &b).norm_squared() / nf;
        let ratio = 1.0 / info.max(1e-300).sqrt();
        if ratio <= 1.0 {
            continue;
        }
        let u: Vec<f64> = (0..cols.len()).map(|i| b[i] * norms[i]).collect();
        let un = u.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-300);
        let mut members: Vec<(usize, f64)> = (0..cols.len())
            .filter(|&i| (u[i] / un).powi(2) >= MEMBER_SHARE)
            .map(|i| (i, u[i] / un))
            .collect();
        members.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()).then(a.0.cmp(&b.0)));
        // a deterministic sign: the heaviest member positive
        let sign = members.first().map_or(1.0, |m| m.1.signum());
        out.push(FlatDirection {
            parameters: members.iter().map(|m| cols[m.0]).collect(),
            weights: members.iter().map(|m| m.1 * sign).collect(),
            ratio,
        });
    }
    out.sort_by(|a, b| b.ratio.total_cmp(&a.ratio));
    out
}

/// The whitened `W H` of poses at given commands, as the tracker would
/// measure them (isotropic point noise `sigma` mm, `reps` repeats averaged),
/// about the nominal robot: for plans, before any measurement.
pub fn whitened_plan_jacobian(
    model: &Model,
    poses: &[crate::error_model::PoseCommand],
    sigma: f64,
    reps: usize,
) -> crate::Result<DMatrix<f64>> {
    let geom = crate::kinematics::Geometry::nominal(model);
    let (mut h, _) = crate::error_model::identification_jacobian(&geom, poses)?;
    for (k, p) in poses.iter().enumerate() {
        let w = super::whitening_matrix(&super::registration_covariance(
            model,
            &p.reference,
            sigma,
            reps,
        ));
        let hk = w * h.rows(6 * k, 6);
        h.rows_mut(6 * k, 6).copy_from(&hk);
    }
    Ok(h)
}

/// Lines of text naming each direction with its ratio.
pub fn flat_directions_text(model: &Model, flat: &[FlatDirection]) -> String {
    if flat.is_empty() {
        return "every identifiable direction is determined better than its prior\n".into();
    }
    let mut s = format!(
        "{} direction(s) of the irreducible set are practically unidentifiable (the data determine them worse than the prior tolerance; data σ / prior σ):\n",
        flat.len()
    );
    for f in flat {
        s.push_str(&format!("  {:<40} {:>10.1}\n", f.name(model), f.ratio));
    }
    s
}

/// The flat directions of a plan before any measurement: poses at given
/// commands on the nominal robot, tracker noise `sigma` (mm) per point and
/// axis, `reps` visits per pose, the priors of the description; on the
/// plan's own irreducible set. What `model` and `diagnose` report.
pub fn plan_flat_directions(
    model: &Model,
    poses: &[crate::error_model::PoseCommand],
    sigma: f64,
    reps: usize,
) -> crate::Result<Vec<FlatDirection>> {
    if model.points.len() < 3 {
        return Err(crate::Error::Identification {
            reason: "the noise-aware identifiability of a plan needs the noise of a reflector layout (three or more points)".into(),
        });
    }
    let wh = whitened_plan_jacobian(model, poses, sigma, reps)?;
    let id = crate::identification::identifiability::analyse(model, &wh);
    Ok(flat_directions(
        &wh,
        &id.irreducible,
        &model.prior_sigmas,
        1.0,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::random_matrix;

    /// The paper robot at its 108-pose grid (3 repeats, 0.010 mm tracker):
    /// the three worst directions are each leg offset against its own
    /// S joint's `T56.dy`, as the rank rule's σ/σ1 of 4e-6..6e-7 foretold.
    #[test]
    fn the_paper_robots_flat_directions_are_named() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let poses = crate::plan::excitation_poses(&model).unwrap();
        let wh = whitened_plan_jacobian(&model, &poses, 0.010, 3).unwrap();
        let id = super::super::identifiability::analyse(&model, &wh);
        assert_eq!(id.rank, 49);
        let flat = flat_directions(&wh, &id.irreducible, &model.prior_sigmas, 1.0);
        let names: Vec<String> = flat.iter().map(|f| f.name(&model)).collect();
        eprintln!("{}", flat_directions_text(&model, &flat));
        let mut worst3: Vec<Vec<&str>> = flat[..3]
            .iter()
            .map(|f| {
                let mut v: Vec<&str> = f
                    .parameters
                    .iter()
                    .map(|&i| model.parameters[i].name.as_str())
                    .collect();
                v.sort_unstable();
                v
            })
            .collect();
        worst3.sort();
        assert_eq!(
            worst3,
            vec![
                vec!["L1.T56.dy", "L1.off_l1"],
                vec!["L2.T56.dy", "L2.off_l2"],
                vec!["L3.T56.dy", "L3.off_l3"]
            ],
            "{names:?}"
        );
        for f in &flat[..3] {
            assert!(f.ratio > 10.0, "{}", f.ratio);
        }
    }

    #[test]
    fn a_planted_flat_pair_is_named_with_its_ratio() {
        // columns 1 and 4 differ by 1e-6: the direction (e1 - e4)/√2 has
        // λ = ‖h1 - h4‖²/2 in prior units (σ = 1)
        let mut h = random_matrix(60, 6, 3);
        let d = random_matrix(60, 1, 4);
        for i in 0..60 {
            h[(i, 4)] = h[(i, 1)] + 1e-6 * d[(i, 0)];
        }
        let flat = flat_directions(&h, &[0, 1, 2, 3, 4, 5], &[1.0; 6], 1.0);
        assert_eq!(flat.len(), 1);
        let mut p = flat[0].parameters.clone();
        p.sort();
        assert_eq!(p, vec![1, 4]);
        // independently: 1 / the smallest singular value of H (σ = 1)
        let smin = h.clone().svd(false, false).singular_values.min();
        let expected = 1.0 / smin;
        assert!(
            (flat[0].ratio / expected - 1.0).abs() < 1e-6,
            "{} vs {expected}",
            flat[0].ratio
        );
        // a prior 1e7 times wider makes the data better than the prior again
        let flat = flat_directions(&h, &[0, 1, 2, 3, 4, 5], &[1e7; 6], 1.0);
        assert!(flat.is_empty());
        // and a noise 1e8 times larger in variance makes every direction flat
        assert_eq!(
            flat_directions(&h, &[0, 1, 2, 3, 4, 5], &[1e7; 6], 1e22).len(),
            6
        );
    }
}

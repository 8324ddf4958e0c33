//! Dense linear algebra on stacked data: a rank-revealing column-pivoted QR
//! (pivoting on the largest remaining column norm, which nalgebra's `ColPivQR`
//! does not do) and a thin SVD of tall matrices through QR first.
//!
//! kinecal uses nalgebra for everything: its fixed-size types serve the
//! geometry, and for the stacked identification matrices (648 x 100 and
//! so) a QR to the small square factor followed by its SVD keeps the cost
//! well inside the budgets, without a second matrix type system.

pub mod kernels;
pub mod qr;
pub(crate) mod rng;
pub mod spd;

pub use qr::{qr_r, qr_r_of};
pub use spd::{cholesky_inverse, gram, Cholesky};

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// LU factorisation with partial pivoting of the n x n column-major matrix
/// `a`, in place (`P A = L U`, L unit lower, both in `a`); `piv[k]` is the
/// row swapped with row k at step k. Allocation-free, for the small square
/// systems of the kinematics' inner loops (the loop closure's 18 x 18).
/// Returns false when a pivot is zero or not finite (a singular matrix).
pub fn lu_factor_in_place(a: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    debug_assert!(a.len() == n * n && piv.len() == n);
    for k in 0..n {
        let col_k = &a[k * n..(k + 1) * n];
        let (mut p, mut best) = (k, col_k[k].abs());
        for (i, v) in col_k.iter().enumerate().skip(k + 1) {
            if v.abs() > best {
                best = v.abs();
                p = i;
            }
        }
        piv[k] = p;
        if !(best > 0.0 && best.is_finite()) {
            return false;
        }
        if p != k {
            for col in a.chunks_exact_mut(n) {
                col.swap(k, p);
            }
        }
        let (left, right) = a.split_at_mut((k + 1) * n);
        let col_k = &mut left[k * n..];
        let d = 1.0 / col_k[k];
        for v in &mut col_k[k + 1..] {
            *v *= d;
        }
        let lower = &col_k[k + 1..];
        for col_j in right.chunks_exact_mut(n) {
            let f = col_j[k];
            if f != 0.0 {
                for (x, l) in col_j[k + 1..].iter_mut().zip(lower) {
                    *x -= l * f;
                }
            }
        }
    }
    true
}

/// Solves `A x = b` in place (`b` becomes x) with the factors of [`lu_factor_in_place`].
pub fn lu_solve_in_place(a: &[f64], n: usize, piv: &[usize], b: &mut [f64]) {
    for (k, &p) in piv.iter().enumerate().take(n) {
        b.swap(k, p);
    }
    for (j, col) in a.chunks_exact(n).enumerate() {
        let bj = b[j];
        if bj != 0.0 {
            for (x, l) in b[j + 1..].iter_mut().zip(&col[j + 1..]) {
                *x -= l * bj;
            }
        }
    }
    for (j, col) in a.chunks_exact(n).enumerate().rev() {
        b[j] /= col[j];
        let bj = b[j];
        for (x, u) in b[..j].iter_mut().zip(&col[..j]) {
            *x -= u * bj;
        }
    }
}

/// Householder QR with column pivoting: `A P = Q R`, |R_11| ≥ |R_22| ≥ … .
#[derive(Debug, Clone)]
pub struct ColPivQr {
    /// Column order: `perm[k]` is the column of A pivoted k-th.
    pub perm: Vec<usize>,
    /// |R_kk| in pivot order.
    pub r_diag: Vec<f64>,
}

/// Column-pivoted QR of `a`. The columns in `first` are pivoted before all
/// others (greedily among themselves by remaining norm), then the rest.
/// Stops after `max_steps` pivots (all by default).
pub fn col_piv_qr(a: &DMatrix<f64>, first: &[usize], max_steps: Option<usize>) -> ColPivQr {
    let (m, n) = a.shape();
    let mut r = a.clone();
    let mut perm: Vec<usize> = (0..n).collect();
    let mut norms: Vec<f64> = (0..n).map(|j| r.column(j).norm_squared()).collect();
    let steps = max_steps.unwrap_or(n).min(m).min(n);
    let mut r_diag = Vec::with_capacity(steps);
    let forced: Vec<bool> = (0..n).map(|j| first.contains(&j)).collect();
    let mut n_forced = first.len();
    for k in 0..steps {
        // choose pivot among remaining columns (forced ones first); norms
        // within 1e-9 (relative) of each other tie, and a tie goes to the
        // column first in canonical order: columns of equal norm (unit-scaled
        // ones, symmetric limbs) must not be chosen by rounding noise
        let mut best = k;
        let mut best_norm = -1.0;
        for j in k..n {
            let eligible = n_forced == 0 || forced[perm[j]];
            if !eligible {
                continue;
            }
            let tie = (norms[j] - best_norm).abs() <= 1e-9 * best_norm.abs();
            if (tie && perm[j] < perm[best]) || (!tie && norms[j] > best_norm) {
                best_norm = norms[j];
                best = j;
            }
        }
        n_forced = n_forced.saturating_sub(1);
        r.swap_columns(k, best);
        perm.swap(k, best);
        norms.swap(k, best);
        // Householder reflection on column k, rows k..m
        let x = r.view((k, k), (m - k, 1)).into_owned();
        let alpha = -x[0].signum() * x.norm();
        let mut v = x;
        v[0] -= alpha;
        let vn = v.norm_squared();
        r_diag.push(alpha.abs());
        if vn > 0.0 {
            let mut block = r.view_mut((k, k), (m - k, n - k));
            // w = (2 / |v|²) blockᵀ v, (n-k) x 1; then block -= v wᵀ in
            // place: the same products and differences, without an
            // (m-k) x (n-k) temporary per step
            let w = block.tr_mul(&v) * (2.0 / vn);
            block.ger(-1.0, &v.column(0), &w.column(0), 1.0);
        }
        // the remaining norms, recomputed (not downdated: a downdate of a
        // column that has become dependent keeps rounding noise of its
        // original norm, which can outrank a weak but genuine column)
        for (j, norm) in norms.iter_mut().enumerate().skip(k + 1) {
            *norm = r.view((k + 1, j), (m - k - 1, 1)).norm_squared();
        }
    }
    ColPivQr { perm, r_diag }
}

/// Thin SVD `A = U Σ Vᵀ` with singular values in nonincreasing order.
#[derive(Debug, Clone)]
pub struct ThinSvd {
    /// `U` (m x r, r = min(m, n)): the left singular vectors, orthonormal columns.
    pub u: DMatrix<f64>,
    /// `Σ`: the r singular values, nonincreasing.
    pub s: DVector<f64>,
    /// `V` (n x r): the right singular vectors, orthonormal columns.
    pub v: DMatrix<f64>,
}

/// Thin SVD of a tall (or any) matrix; for tall ones through QR first.
///
/// A matrix with a non-finite entry has no SVD: nalgebra's iteration would
/// not end on it. It gets singular values and vectors of NaN at once, which
/// every rank decision downstream reads as nothing identified.
pub fn thin_svd(a: &DMatrix<f64>) -> ThinSvd {
    let (u, s, v) = svd_parts(a, true);
    ThinSvd {
        u: u.unwrap_or_else(|| DMatrix::zeros(a.nrows(), 0)),
        s,
        v,
    }
}

/// The singular values (nonincreasing) and right singular vectors `V` of
/// [`thin_svd`], without forming `U` (for a tall matrix neither `Q` nor `U`
/// is formed: about half the work).
pub fn singular_values_and_vectors(a: &DMatrix<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let (_, s, v) = svd_parts(a, false);
    (s, v)
}

/// `(U if asked, Σ, V)`, sorted nonincreasing.
fn svd_parts(a: &DMatrix<f64>, with_u: bool) -> (Option<DMatrix<f64>>, DVector<f64>, DMatrix<f64>) {
    let (m, n) = a.shape();
    let k = m.min(n);
    if !a.iter().all(|x| x.is_finite()) {
        return (
            with_u.then(|| DMatrix::from_element(m, k, f64::NAN)),
            DVector::from_element(k, f64::NAN),
            DMatrix::from_element(n, k, f64::NAN),
        );
    }
    if m == 0 || n == 0 {
        return (
            with_u.then(|| DMatrix::zeros(m, 0)),
            DVector::zeros(0),
            DMatrix::zeros(n, 0),
        );
    }
    let (u, s, v) = if m > 2 * n && !with_u {
        let svd = qr_r(a).svd(false, true);
        (None, svd.singular_values, svd.v_t.expect("v").transpose())
    } else if m > 2 * n {
        let qr = a.clone().qr();
        let r = qr.r();
        let svd = r.svd(with_u, true);
        (
            svd.u.map(|su| qr.q() * su),
            svd.singular_values,
            svd.v_t.expect("v").transpose(),
        )
    } else {
        let svd = a.clone().svd(with_u, true);
        (svd.u, svd.singular_values, svd.v_t.expect("v").transpose())
    };
    // sort nonincreasing
    let mut idx: Vec<usize> = (0..s.len()).collect();
    idx.sort_by(|&i, &j| s[j].total_cmp(&s[i]));
    (
        u.map(|u| DMatrix::from_fn(u.nrows(), idx.len(), |r, c| u[(r, idx[c])])),
        DVector::from_iterator(idx.len(), idx.iter().map(|&i| s[i])),
        DMatrix::from_fn(v.nrows(), idx.len(), |r, c| v[(r, idx[c])]),
    )
}

/// Singular values (nonincreasing) only.
///
/// NaN for a matrix with a non-finite entry (see [`thin_svd`]).
pub fn singular_values(a: &DMatrix<f64>) -> Vec<f64> {
    let (m, n) = a.shape();
    if m == 0 || n == 0 {
        return Vec::new();
    }
    if !a.iter().all(|x| x.is_finite()) {
        return vec![f64::NAN; m.min(n)];
    }
    let s = if m > 2 * n {
        qr_r(a).singular_values()
    } else {
        a.singular_values()
    };
    let mut v: Vec<f64> = s.iter().copied().collect();
    v.sort_by(|a, b| b.total_cmp(a));
    v
}

/// The columns of `a` scaled to unit norm, with the scales (zero columns keep scale 1).
pub fn unit_columns(a: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>) {
    let mut b = a.clone();
    let scales = unit_columns_in_place(&mut b);
    (b, scales)
}

/// [`unit_columns`] in place: the scales.
pub fn unit_columns_in_place(b: &mut DMatrix<f64>) -> Vec<f64> {
    let scales: Vec<f64> = (0..b.ncols())
        .map(|j| b.column(j).norm())
        .map(|s| if s > 0.0 { s } else { 1.0 })
        .collect();
    for (j, s) in scales.iter().enumerate() {
        b.column_mut(j).unscale_mut(*s);
    }
    scales
}

/// The median of a slice (NaN-free).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// An `m x n` matrix of seeded standard-normal entries (for tests).
/// The principal spreads of a point set, largest first: the square roots
/// of the eigenvalues of `Σ (p − c)(p − c)ᵀ` about the centroid `c` (the
/// first alone is nonzero for points on one line). At least one point.
pub fn principal_spreads(points: &[Vector3<f64>]) -> [f64; 3] {
    let c = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let scatter: Matrix3<f64> = points.iter().map(|p| (p - c) * (p - c).transpose()).sum();
    let mut e = scatter.symmetric_eigenvalues().map(|v| v.max(0.0).sqrt());
    e.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    [e[0], e[1], e[2]]
}

#[cfg(test)]
pub(crate) fn random_matrix(m: usize, n: usize, seed: u64) -> DMatrix<f64> {
    let mut r = crate::linalg::rng::Rng::new(seed);
    DMatrix::from_fn(m, n, |_, _| r.normal())
}

#[cfg(test)]
mod tests {
    use super::random_matrix as random;
    use super::*;

    #[test]
    fn pivoted_qr_reveals_rank_and_orders_diagonal() {
        // rank-5 matrix of 12 columns: |R_kk| falls off after 5 and is nonincreasing
        let a = random(40, 5, 1) * random(5, 12, 2);
        let qr = col_piv_qr(&a, &[], None);
        for w in qr.r_diag[..6].windows(2) {
            assert!(w[1] <= w[0] * (1.0 + 1e-12), "{:?}", qr.r_diag);
        }
        assert!(qr.r_diag[4] > 1e-6 * qr.r_diag[0]);
        assert!(qr.r_diag[5] < 1e-10 * qr.r_diag[0]);
        // the permutation is one
        let mut p = qr.perm.clone();
        p.sort();
        assert_eq!(p, (0..12).collect::<Vec<_>>());
    }

    #[test]
    fn forced_columns_come_first() {
        let a = random(30, 6, 3);
        let qr = col_piv_qr(&a, &[4, 1], None);
        let mut head = qr.perm[..2].to_vec();
        head.sort();
        assert_eq!(head, vec![1, 4]);
    }

    #[test]
    fn thin_svd_reconstructs_and_matches_eigen() {
        let a = random(60, 7, 4);
        let svd = thin_svd(&a);
        let back = &svd.u * DMatrix::from_diagonal(&svd.s) * svd.v.transpose();
        assert!((back - &a).amax() < 1e-12);
        let mut eig: Vec<f64> = (a.transpose() * &a)
            .symmetric_eigenvalues()
            .iter()
            .map(|l| l.sqrt())
            .collect();
        eig.sort_by(|x, y| y.total_cmp(x));
        for (s, e) in svd.s.iter().zip(&eig) {
            assert!((s - e).abs() < 1e-10 * eig[0]);
        }
        assert_eq!(singular_values(&a).len(), 7);
    }

    #[test]
    fn in_place_lu_solves_like_nalgebras_lu() {
        for (n, seed) in [(1, 1), (6, 2), (18, 3), (24, 4)] {
            let a = random_matrix(n, n, seed);
            let b = random_matrix(n, 1, seed + 100);
            let mut f = a.as_slice().to_vec();
            let mut piv = vec![0; n];
            assert!(lu_factor_in_place(&mut f, n, &mut piv));
            let mut x = b.as_slice().to_vec();
            lu_solve_in_place(&f, n, &piv, &mut x);
            let reference = a.clone().lu().solve(&b).unwrap();
            for (u, v) in x.iter().zip(reference.iter()) {
                assert!(
                    (u - v).abs() < 1e-9 * (1.0 + v.abs()),
                    "n = {n}: {u} vs {v}"
                );
            }
            // and the solution satisfies the system
            let r = &a * DMatrix::from_column_slice(n, 1, &x) - &b;
            assert!(r.amax() < 1e-9, "n = {n}");
        }
        // a singular matrix is refused, not divided by zero
        let mut s = vec![1.0, 2.0, 2.0, 4.0];
        assert!(!lu_factor_in_place(&mut s, 2, &mut [0, 0]));
    }

    #[test]
    fn a_dependent_column_does_not_outrank_a_weak_genuine_one() {
        // c0 = u, c1 = u / 2 (dependent), c2 = u / 2 + 1e-9 v (weak, genuine):
        // after c0 the second pivot must be c2, whose remaining norm is 1e-9,
        // not c1, whose remaining norm is rounding noise
        for seed in 0..20 {
            let u = random_matrix(40, 1, 700 + seed).normalize();
            let mut v = random_matrix(40, 1, 900 + seed);
            v -= &u * u.dot(&v);
            let v = v.normalize();
            let c1 = &u * 0.5;
            let c2 = &u * 0.5 + &v * 1e-9;
            let a = DMatrix::from_columns(&[u.column(0), c1.column(0), c2.column(0)]);
            let qr = col_piv_qr(&a, &[], None);
            assert_eq!(
                qr.perm[..2],
                [0, 2],
                "seed {seed}: {:?} {:?}",
                qr.perm,
                qr.r_diag
            );
            assert!(
                (qr.r_diag[1] - 1e-9).abs() < 1e-12,
                "seed {seed}: {:?}",
                qr.r_diag
            );
        }
    }
}

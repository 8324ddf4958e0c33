//! Symmetric positive definite kernels of the normal equations: the Gram
//! matrix `AᵀA` of a tall stacked matrix, the Cholesky factor `A = L Lᵀ`
//! with its solve, and the inverse of an SPD matrix from that factor (the
//! posterior covariance of a MAP fit).
//!
//! The Gram matrices go through nalgebra's GEMM (matrixmultiply underneath,
//! which picks its SIMD kernel at run time) on strided views, so no
//! transposed copy is made and only the blocks on and below the diagonal are
//! multiplied. The factor's column updates hold 32 rows in registers over
//! the earlier columns ([`crate::linalg::kernels::cholesky_column_update`],
//! the same additions as an `axpy` per column), the substitutions are
//! `axpy` loops over contiguous column tails ([`crate::linalg::kernels`],
//! AVX-512 or AVX2 where the processor has it).

use nalgebra::{DMatrix, DMatrixView, DVector};

use crate::linalg::kernels::{axpy, cholesky_column_update};

/// Columns per block of [`gram`]: the blocks above the diagonal (about a
/// third of the work for 174 columns) are mirrored, not multiplied.
const BLOCK: usize = 48;

/// The dimension up to which nalgebra's GEMM takes its generic loop, which
/// must not see the strided view of `Aᵀ` (it assumes unit row strides): such
/// blocks are dot products here, larger ones go to matrixmultiply.
const GEMM_MIN: usize = 5;

/// `AᵀA` (n x n, exactly symmetric) of `a` (m x n).
pub fn gram(a: &DMatrix<f64>) -> DMatrix<f64> {
    gram_of(a, false)
}

/// [`gram`]; with `lower` (a square lower-triangular `a`), the rows above
/// each block's first column, zero there, are left out of its product.
fn gram_of(a: &DMatrix<f64>, lower: bool) -> DMatrix<f64> {
    let (m, n) = a.shape();
    let mut g = DMatrix::zeros(n, n);
    if m == 0 || n == 0 {
        return g;
    }
    // Aᵀ as a view: element (i, r) is a[(r, i)] = data[r + i m]
    let at = DMatrixView::from_slice_with_strides(a.as_slice(), n, m, m, 1);
    for j0 in (0..n).step_by(BLOCK) {
        let w = BLOCK.min(n - j0);
        // rows of A that can be nonzero in columns j0..
        let r0 = if lower { j0.min(m) } else { 0 };
        if m - r0 > GEMM_MIN && w > GEMM_MIN && n - j0 > GEMM_MIN {
            // G[j0.., j0..j0+w] = A[r0.., j0..]ᵀ A[r0.., j0..j0+w]
            g.view_mut((j0, j0), (n - j0, w)).gemm(
                1.0,
                &at.view((j0, r0), (n - j0, m - r0)),
                &a.view((r0, j0), (m - r0, w)),
                0.0,
            );
        } else {
            for c in j0..j0 + w {
                for i in c..n {
                    g[(i, c)] = a
                        .column(i)
                        .rows(r0, m - r0)
                        .dot(&a.column(c).rows(r0, m - r0));
                }
            }
        }
    }
    mirror_lower(&mut g);
    g
}

/// Copies the lower triangle of the square `g` onto its upper one.
fn mirror_lower(g: &mut DMatrix<f64>) {
    let n = g.nrows();
    for j in 1..n {
        for i in 0..j {
            g[(i, j)] = g[(j, i)];
        }
    }
}

/// The lower Cholesky factor `L` of a symmetric positive definite matrix
/// (`A = L Lᵀ`), column-major; only the lower triangle of `A` is read.
#[derive(Debug, Clone)]
pub struct Cholesky {
    /// `L` on and below the diagonal; above it, whatever `A` held there.
    l: DMatrix<f64>,
}

impl Cholesky {
    /// Factors `a` in place (left-looking: column j is its lower part less
    /// `Σ_{k<j} L[j.., k] L[j, k]`, then scaled by the root of its
    /// diagonal). None when a pivot is not positive or not finite: `a` is
    /// not positive definite (to rounding) or holds a NaN.
    pub fn new(mut a: DMatrix<f64>) -> Option<Self> {
        let n = a.nrows();
        assert_eq!(a.ncols(), n, "Cholesky of a non-square matrix");
        let data = a.as_mut_slice();
        for j in 0..n {
            let (done, rest) = data.split_at_mut(j * n);
            let col = &mut rest[j..n];
            cholesky_column_update(done, n, j, col);
            let d = col[0];
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let d = d.sqrt();
            col[0] = d;
            let inv = 1.0 / d;
            for c in &mut col[1..] {
                *c *= inv;
            }
        }
        Some(Cholesky { l: a })
    }

    /// The factor, lower triangle (the upper one is not zeroed).
    pub fn l_dirty(&self) -> &DMatrix<f64> {
        &self.l
    }

    /// `A⁻¹ b`: forward substitution with `L` (column by column), then back
    /// substitution with `Lᵀ` (a dot product down each column).
    pub fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let n = self.l.nrows();
        assert_eq!(b.len(), n, "Cholesky solve: wrong length");
        let ls = self.l.as_slice();
        let mut x = b.clone();
        let xs = x.as_mut_slice();
        for k in 0..n {
            let col = &ls[k * n..(k + 1) * n];
            let xk = xs[k] / col[k];
            xs[k] = xk;
            axpy(-xk, &col[k + 1..], &mut xs[k + 1..]);
        }
        for k in (0..n).rev() {
            let col = &ls[k * n..(k + 1) * n];
            let dot: f64 = col[k + 1..]
                .iter()
                .zip(&xs[k + 1..])
                .map(|(l, x)| l * x)
                .sum();
            xs[k] = (xs[k] - dot) / col[k];
        }
        x
    }

    /// `A⁻¹` ([`cholesky_inverse`]).
    pub fn inverse(&self) -> DMatrix<f64> {
        cholesky_inverse(&self.l)
    }
}

/// `A⁻¹ = L⁻ᵀ L⁻¹` from the lower Cholesky factor `l` of `A` (`A = L Lᵀ`):
/// `L⁻¹` by forward substitution on the columns of the identity (`n³/6`
/// multiply-adds on contiguous columns), then its Gram matrix. Exactly
/// symmetric. `l` must have a nonzero diagonal (a Cholesky factor has).
pub fn cholesky_inverse(l: &DMatrix<f64>) -> DMatrix<f64> {
    let n = l.nrows();
    debug_assert_eq!(l.ncols(), n);
    // column j of L⁻¹ solves L x = e_j; it is zero above row j
    let mut inv = DMatrix::<f64>::zeros(n, n);
    let ls = l.as_slice();
    for j in 0..n {
        let x = &mut inv.as_mut_slice()[j * n..(j + 1) * n];
        x[j] = 1.0;
        for k in j..n {
            let col = &ls[k * n..(k + 1) * n];
            let xk = x[k] / col[k];
            x[k] = xk;
            if xk != 0.0 {
                axpy(-xk, &col[k + 1..], &mut x[k + 1..]);
            }
        }
    }
    gram_of(&inv, true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::random_matrix;

    #[test]
    fn gram_is_the_product_with_the_transpose() {
        for (m, n) in [(648, 174), (30, 7), (5, 5), (100, 48), (100, 49), (3, 0)] {
            let a = random_matrix(m, n, 11 + n as u64);
            let g = gram(&a);
            let reference = a.transpose() * &a;
            let scale = reference.amax().max(1.0);
            assert!((&g - &reference).amax() <= 1e-13 * scale, "{m} x {n}");
            assert_eq!(g, g.transpose(), "exactly symmetric");
        }
    }

    /// `BᵀB + shift I` of a seeded (n + 3) x n `B`: positive definite.
    fn spd(n: usize, seed: u64, shift: f64) -> DMatrix<f64> {
        let b = random_matrix(n + 3, n, seed);
        let mut a = b.transpose() * &b;
        for i in 0..n {
            a[(i, i)] += shift;
        }
        a
    }

    #[test]
    fn the_cholesky_factor_and_solve_match_nalgebra_and_refuse_indefinite_matrices() {
        for n in [1usize, 2, 17, 174] {
            let a = spd(n, 40 + n as u64, 0.5);
            let ours = Cholesky::new(a.clone()).unwrap();
            let theirs = a.clone().cholesky().unwrap();
            let l = ours.l_dirty().lower_triangle();
            let scale = l.amax();
            assert!((&l - theirs.l()).amax() <= 1e-13 * scale, "n = {n}");
            let rhs = DVector::from_fn(n, |i, _| (i as f64 * 0.7).sin());
            let x = ours.solve(&rhs);
            assert!(
                (&a * &x - &rhs).amax() <= 1e-10 * (1.0 + x.amax()),
                "n = {n}"
            );
            assert!((&x - theirs.solve(&rhs)).amax() <= 1e-10 * (1.0 + x.amax()));
        }
        // indefinite, singular and NaN matrices are refused
        let indefinite = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(Cholesky::new(indefinite).is_none());
        assert!(Cholesky::new(DMatrix::zeros(3, 3)).is_none());
        let mut nan = DMatrix::<f64>::identity(3, 3);
        nan[(2, 1)] = f64::NAN;
        assert!(Cholesky::new(nan).is_none());
    }

    #[test]
    fn cholesky_inverse_inverts() {
        for n in [1usize, 2, 17, 174] {
            let a = spd(n, 5 + n as u64, 1.0);
            let chol = a.clone().cholesky().unwrap();
            let inv = cholesky_inverse(&chol.l());
            let reference = chol.inverse();
            let scale = reference.amax();
            assert!((&inv - &reference).amax() <= 1e-11 * scale, "n = {n}");
            assert!(
                (&a * &inv - DMatrix::identity(n, n)).amax() < 1e-9,
                "n = {n}"
            );
            assert_eq!(inv, inv.transpose());
        }
    }
}

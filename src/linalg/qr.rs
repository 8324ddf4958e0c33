//! The triangular factor `R` of a tall matrix, by blocked Householder QR.
//!
//! `A = Q R` with `Q` never formed: what the rank, the singular values and
//! the pivoted QR of an identification Jacobian need (they depend on `A`
//! only through `AᵀA = RᵀR`). Panels of [`PANEL`] columns are reduced by
//! Householder reflections one column at a time; the rest of the matrix is
//! then updated by the panel's reflections together, in the compact WY form
//! `H_1 ⋯ H_b = I − V T Vᵀ` (Schreiber and Van Loan 1989; LAPACK's `dlarft`
//! / `dlarfb`), as matrix products. Same reflections as nalgebra's
//! unblocked `QR`, and its signs (`R_kk ≥ 0`), in another order of
//! operations: the factors agree to rounding (tested). On a 648 × 174
//! Jacobian it takes 25 M instructions against nalgebra's 62 M (callgrind);
//! panels of 16 and 8 columns cost the same instructions, 32 a quarter more
//! (the panel itself is matrix-vector work). In time, 8 is the fastest
//! here: on the paper robot's identification Jacobians (648 rows, the 90
//! live columns of the analysis and the 52 of the flat directions) the
//! panel of 8 took 595 and 256 µs, of 16 773 and 349 µs, of 6 620 and
//! 260 µs, of 32 886 and 369 µs (`RAYON_NUM_THREADS=1`, medians of 300):
//! the trailing update's products have the panel width as their inner
//! dimension, and a wider one did not pay for its longer panel.

use nalgebra::{DMatrix, DMatrixView};

use crate::linalg::kernels::{axpy, dot};

/// Columns reduced per panel.
pub const PANEL: usize = 8;

/// Below this size a matrix product is done by loops (nalgebra's small
/// generic GEMM must not see a strided operand: see `linalg::spd`).
const GEMM_MIN: usize = 5;

/// The Householder reflection of `x`: `(β, τ)` with `(I − τ v vᵀ) x = β e_1`,
/// `β = −sign(x_0) ‖x‖` (sign(0) = +1), `v = (1, x[1..] / (x_0 − β))`
/// written over `x[1..]`. As in nalgebra, `x = β e_1` is reflected too
/// (`β = −x_0`), and only a zero `x` is left as it is (`τ = 0`).
fn reflect(x: &mut [f64]) -> (f64, f64) {
    let alpha = x[0];
    let tail = dot(&x[1..], &x[1..]);
    let norm = (alpha * alpha + tail).sqrt();
    if norm == 0.0 {
        return (0.0, 0.0);
    }
    let beta = -alpha.signum() * norm;
    let tau = (beta - alpha) / beta;
    let scale = 1.0 / (alpha - beta);
    for v in &mut x[1..] {
        *v *= scale;
    }
    (beta, tau)
}

/// `R` (min(m, n) × n, upper triangular) of `a = Q R`.
pub fn qr_r(a: &DMatrix<f64>) -> DMatrix<f64> {
    qr_r_of(a.clone())
}

/// [`qr_r`] of a matrix given away: factored in its own storage.
pub fn qr_r_of(mut w: DMatrix<f64>) -> DMatrix<f64> {
    let (m, n) = w.shape();
    let k = m.min(n);
    let mut taus = [0.0; PANEL];
    let mut j0 = 0;
    while j0 < k {
        let nb = PANEL.min(k - j0);
        let mv = m - j0;
        // the panel, one column at a time
        for j in j0..j0 + nb {
            let (beta, tau) = reflect(&mut w.column_mut(j).as_mut_slice()[j..]);
            taus[j - j0] = tau;
            if tau != 0.0 {
                for c in j + 1..j0 + nb {
                    let (vj, ac) = column_pair(&mut w, j, c);
                    let s = ac[j] + dot(&vj[j + 1..m], &ac[j + 1..m]);
                    let f = tau * s;
                    ac[j] -= f;
                    axpy(-f, &vj[j + 1..m], &mut ac[j + 1..m]);
                }
            }
            w[(j, j)] = beta;
        }
        let n2 = n - j0 - nb;
        if n2 > 0 {
            // V (mv × nb): unit lower trapezoidal, the panel's reflectors
            let mut v = DMatrix::zeros(mv, nb);
            for c in 0..nb {
                v[(c, c)] = 1.0;
                for r in c + 1..mv {
                    v[(r, c)] = w[(j0 + r, j0 + c)];
                }
            }
            // T (nb × nb, upper): H_1 ⋯ H_nb = I − V T Vᵀ
            let mut t = DMatrix::zeros(nb, nb);
            for i in 0..nb {
                t[(i, i)] = taus[i];
                if i == 0 || taus[i] == 0.0 {
                    continue;
                }
                let z: Vec<f64> = (0..i)
                    .map(|p| {
                        -taus[i] * dot(&v.column(p).as_slice()[i..], &v.column(i).as_slice()[i..])
                    })
                    .collect();
                for r in 0..i {
                    t[(r, i)] = (r..i).map(|p| t[(r, p)] * z[p]).sum();
                }
            }
            // A₂ ← Qᵀ A₂ = A₂ − V (Tᵀ (Vᵀ A₂))
            let vt = DMatrixView::from_slice_with_strides(v.as_slice(), nb, mv, mv, 1);
            let mut y = DMatrix::zeros(nb, n2);
            let big = mv > GEMM_MIN && nb > GEMM_MIN && n2 > GEMM_MIN;
            {
                let a2 = w.view((j0, j0 + nb), (mv, n2));
                if big {
                    y.gemm(1.0, &vt, &a2, 0.0);
                } else {
                    for c in 0..n2 {
                        for r in 0..nb {
                            y[(r, c)] = v.column(r).dot(&a2.column(c));
                        }
                    }
                }
            }
            let y = t.transpose() * y;
            let mut a2 = w.view_mut((j0, j0 + nb), (mv, n2));
            if big {
                a2.gemm(-1.0, &v, &y, 1.0);
            } else {
                for c in 0..n2 {
                    for p in 0..nb {
                        let f = y[(p, c)];
                        for r in 0..mv {
                            a2[(r, c)] -= v[(r, p)] * f;
                        }
                    }
                }
            }
        }
        j0 += nb;
    }
    // nalgebra's sign convention: each reflection is applied times the sign
    // of its β, so that R_kk ≥ 0, and a zero column leaves the sign as it
    // was; its row k is ours times the sign of the last nonzero β up to k
    let mut sign = 1.0;
    let mut r = DMatrix::zeros(k, n);
    for row in 0..k {
        if w[(row, row)] != 0.0 {
            sign = w[(row, row)].signum();
        }
        for c in row..n {
            r[(row, c)] = sign * w[(row, c)];
        }
    }
    r
}

/// Columns `j < c` of `w` as (read, write) slices.
fn column_pair(w: &mut DMatrix<f64>, j: usize, c: usize) -> (&[f64], &mut [f64]) {
    let m = w.nrows();
    let (left, right) = w.as_mut_slice().split_at_mut(c * m);
    (&left[j * m..(j + 1) * m], &mut right[..m])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::rng::Rng;

    fn random(m: usize, n: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = Rng::new(seed);
        DMatrix::from_fn(m, n, |_, _| rng.normal())
    }

    fn assert_same_r(a: &DMatrix<f64>) {
        let ours = qr_r(a);
        let theirs = a.clone().qr().r();
        assert_eq!(ours.shape(), theirs.shape());
        let scale = a.amax().max(1e-300);
        let dev = (&ours - &theirs).amax() / scale;
        assert!(dev < 1e-12, "{:?}: {dev:e}", a.shape());
    }

    #[test]
    fn r_is_nalgebras_r_on_tall_wide_and_square_matrices() {
        for (m, n, seed) in [
            (648, 174, 1),
            (1944, 150, 2),
            (100, 33, 3),
            (70, 64, 4),
            (40, 40, 5),
            (37, 3, 6),
            (10, 40, 7),
            (1, 1, 8),
        ] {
            assert_same_r(&random(m, n, seed));
        }
    }

    #[test]
    fn r_is_a_qr_factor_with_zero_and_dependent_columns() {
        // structurally zero columns, and columns that are combinations of
        // earlier ones (an identification Jacobian's unidentifiable
        // directions). Beyond the first dependent column R is not unique (its
        // reflection is of a residual of rounding noise), so there R is
        // checked for what every use of it needs: RᵀR = AᵀA and the
        // singular values
        let mut a = random(300, 80, 9);
        a.column_mut(5).fill(0.0);
        a.column_mut(40).fill(0.0);
        let c = a.column(3) * 2.0 - a.column(7) * 0.5;
        a.set_column(60, &c);
        let c = a.column(61).clone_owned();
        a.set_column(62, &c);
        let r = qr_r(&a);
        let theirs = a.clone().qr().r();
        let rows = (r.rows(0, 60) - theirs.rows(0, 60)).amax();
        assert!(
            rows < 1e-12 * a.amax(),
            "rows before the first dependent column: {rows:e}"
        );
        let ata = a.transpose() * &a;
        let d = (r.transpose() * &r - &ata).amax();
        assert!(d < 1e-12 * ata.amax(), "{d:e}");
        let (s1, s2) = (r.singular_values(), theirs.singular_values());
        let mut s1: Vec<f64> = s1.iter().copied().collect();
        let mut s2: Vec<f64> = s2.iter().copied().collect();
        s1.sort_by(f64::total_cmp);
        s2.sort_by(f64::total_cmp);
        for (x, y) in s1.iter().zip(&s2) {
            assert!((x - y).abs() < 1e-12 * s2[s2.len() - 1], "{x} {y}");
        }
        // the zero and dependent columns have zero diagonal (to rounding)
        for c in [5, 40] {
            assert!(r[(c, c)].abs() < 1e-12, "{c}: {}", r[(c, c)]);
        }
        for c in [60, 62] {
            assert!(
                r[(c, c)].abs() < 1e-12 * a.column(c).norm(),
                "{c}: {}",
                r[(c, c)]
            );
        }
        assert_eq!(qr_r(&DMatrix::zeros(50, 10)), DMatrix::<f64>::zeros(10, 10));
    }
}

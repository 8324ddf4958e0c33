//! The vector loops of kinecal's own dense kernels (`dot`, `axpy`, the
//! Cholesky column update and the thin product `six_rows_times_thin`),
//! compiled for the baseline x86-64 (SSE2, two doubles per instruction) and
//! with AVX2 (four), the column update also with AVX-512 (eight), the
//! widest chosen at run time from what the processor has. Every version
//! does the same operations in the same order (the loops have no fused
//! multiply-add, the four running sums of `dot` stay four lanes, each entry
//! of the column update and each of the 36 sums of the thin product is one
//! running sum), so the results are the same to the bit; only the vector
//! width differs (the thin product's AVX2 version, written with the
//! intrinsics, holds its 36 sums in nine registers where the compiled loop
//! takes twelve). Other architectures take the portable loop. (AVX-512
//! versions of `axpy` and the thin product were measured slower here, on
//! their short vectors, and are not used.)

/// `aᵀb` over the common length, with four running sums (a single sum is one
/// add per 4 cycles of latency; four let the compiler vectorise). The
/// callers pass equal lengths (checked in debug builds).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len(), "dot of slices of different lengths");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { dot_avx2(a, b) };
        }
    }
    dot_loop(a, b)
}

/// `y += f x` over the common length (equal lengths, checked in debug builds).
pub fn axpy(f: f64, x: &[f64], y: &mut [f64]) {
    debug_assert_eq!(x.len(), y.len(), "axpy of slices of different lengths");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { axpy_avx2(f, x, y) };
        }
    }
    axpy_loop(f, x, y)
}

/// `A Uᵀ` (6 x 6, column-major) of a 6 x n column-major `a` and an n x 6
/// `u` given as its n rows: one sequential pass over `a`, the 36 sums held
/// in registers (the thin product of a greedy design step,
/// the study module's `optimal`).
pub fn six_rows_times_thin(a: &[f64], u: &[[f64; 6]]) -> [f64; 36] {
    debug_assert_eq!(a.len(), 6 * u.len(), "a is 6 x n");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { six_rows_times_thin_avx2(a, u) };
        }
    }
    six_rows_times_thin_loop(a, u)
}

/// [`six_rows_times_thin_loop`] with its 36 running sums in nine AVX2
/// registers, in the order of the result (column-major: sum `6 j + i` is
/// entry (i, j)). Register `3 p + 1` holds entries (4, 2p), (5, 2p),
/// (0, 2p + 1), (1, 2p + 1): rows 4, 5, 0, 1 of a's column times
/// `u[2p], u[2p], u[2p + 1], u[2p + 1]`. Each sum takes the same products
/// in the same order as the portable loop (a multiply, then an add), so
/// the bits are the same; the loop's six 6-long sums would take two
/// registers each (four lanes and two).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn six_rows_times_thin_avx2(a: &[f64], u: &[[f64; 6]]) -> [f64; 36] {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_blend_pd, _mm256_loadu_pd, _mm256_mul_pd,
        _mm256_permute2f128_pd, _mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd,
    };
    let mut acc = [_mm256_setzero_pd(); 9];
    for (x, uc) in a.chunks_exact(6).zip(u) {
        // SAFETY: `x` has six entries, so the four from 0 and the four
        // from 2 are in bounds.
        let (x0, x2) = unsafe {
            (
                _mm256_loadu_pd(x.as_ptr()),
                _mm256_loadu_pd(x.as_ptr().add(2)),
            )
        };
        // rows 4, 5 (the upper half of x2), then 0, 1 (the lower half of x0)
        let x4 = _mm256_permute2f128_pd::<0x21>(x2, x0);
        for p in 0..3 {
            let (lo, hi): (__m256d, __m256d) =
                (_mm256_set1_pd(uc[2 * p]), _mm256_set1_pd(uc[2 * p + 1]));
            acc[3 * p] = _mm256_add_pd(acc[3 * p], _mm256_mul_pd(x0, lo));
            let mixed = _mm256_blend_pd::<0b1100>(lo, hi);
            acc[3 * p + 1] = _mm256_add_pd(acc[3 * p + 1], _mm256_mul_pd(x4, mixed));
            acc[3 * p + 2] = _mm256_add_pd(acc[3 * p + 2], _mm256_mul_pd(x2, hi));
        }
    }
    let mut v = [0.0; 36];
    for (k, r) in acc.iter().enumerate() {
        // SAFETY: entries 4k..4k + 4 of the 36 are in bounds for k < 9.
        unsafe { _mm256_storeu_pd(v.as_mut_ptr().add(4 * k), *r) };
    }
    v
}

#[inline(always)]
fn six_rows_times_thin_loop(a: &[f64], u: &[[f64; 6]]) -> [f64; 36] {
    let mut acc = [[0.0f64; 6]; 6];
    for (x, uc) in a.chunks_exact(6).zip(u) {
        for (col, &ucj) in acc.iter_mut().zip(uc) {
            for (s, xi) in col.iter_mut().zip(x) {
                *s += xi * ucj;
            }
        }
    }
    let mut v = [0.0; 36];
    for (j, col) in acc.iter().enumerate() {
        v[6 * j..6 * j + 6].copy_from_slice(col);
    }
    v
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn dot_avx2(a: &[f64], b: &[f64]) -> f64 {
    dot_loop(a, b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn axpy_avx2(f: f64, x: &[f64], y: &mut [f64]) {
    axpy_loop(f, x, y)
}

#[inline(always)]
fn dot_loop(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[inline(always)]
fn axpy_loop(f: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += f * xi;
    }
}

/// Rows of a column that [`cholesky_column_update`] keeps in registers
/// while it runs over the earlier columns.
const COLUMN_CHUNK: usize = 32;

/// The left-looking Cholesky update of column `j` of a column-major n x n
/// matrix: `col[i - j] += (−L[j, k]) L[i, k]` for every `k < j` in order
/// (a `k` with `L[j, k] = 0` skipped) and every row `i >= j`, where
/// `done` holds the columns `0..j` (`L[i, k] = done[k n + i]`) and `col`
/// the rows `j..n` of column j.
///
/// Each entry goes through exactly the additions of an [`axpy`] per `k`
/// (the same products, the same order, no fused multiply-add), so the
/// bits are those of that loop; the rows are taken 32 at a time and held
/// in registers over all `k`, instead of loading and storing the column
/// once per `k`. AVX-512 where the processor has it, else AVX2, else the
/// portable loop.
pub fn cholesky_column_update(done: &[f64], n: usize, j: usize, col: &mut [f64]) {
    assert!(
        done.len() >= j * n && col.len() == n - j,
        "cholesky_column_update: shapes"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor has AVX-512F (checked just above).
            return unsafe { column_update_avx512(done, n, j, col) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { column_update_avx2(done, n, j, col) };
        }
    }
    column_update_loop(done, n, j, col)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn column_update_avx512(done: &[f64], n: usize, j: usize, col: &mut [f64]) {
    column_update_loop(done, n, j, col)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn column_update_avx2(done: &[f64], n: usize, j: usize, col: &mut [f64]) {
    column_update_loop(done, n, j, col)
}

#[inline(always)]
fn column_update_loop(done: &[f64], n: usize, j: usize, col: &mut [f64]) {
    let mut chunks = col.chunks_exact_mut(COLUMN_CHUNK);
    let mut r = j;
    for chunk in &mut chunks {
        let mut acc = [0.0f64; COLUMN_CHUNK];
        acc.copy_from_slice(chunk);
        for k in 0..j {
            let ljk = done[k * n + j];
            if ljk != 0.0 {
                let f = -ljk;
                let x = &done[k * n + r..k * n + r + COLUMN_CHUNK];
                for (a, xi) in acc.iter_mut().zip(x) {
                    *a += f * xi;
                }
            }
        }
        chunk.copy_from_slice(&acc);
        r += COLUMN_CHUNK;
    }
    let tail = chunks.into_remainder();
    let len = tail.len();
    for k in 0..j {
        let ljk = done[k * n + j];
        if ljk != 0.0 {
            axpy_loop(-ljk, &done[k * n + r..k * n + r + len], tail);
        }
    }
}

/// `v ← W v` for each six-vector `v` of `data` that starts every `stride`
/// numbers (`stride ≥ 6`; a 6 x n column-major block: 6), `w` the 6 x 6
/// matrix column-major: the whitening of a pose's rows. `W v` is the sum
/// of `W`'s columns times `v`'s entries, in order (no fused multiply-add),
/// the same bits on every processor; AVX2 where the processor has it.
pub fn six_by_six_times(w: &[f64; 36], data: &mut [f64], stride: usize) {
    assert!(stride >= 6, "six_by_six_times: stride below 6");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { six_by_six_avx2(w, data, stride) };
        }
    }
    six_by_six_loop(w, data, stride)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn six_by_six_avx2(w: &[f64; 36], data: &mut [f64], stride: usize) {
    six_by_six_loop(w, data, stride)
}

#[inline(always)]
fn six_by_six_loop(w: &[f64; 36], data: &mut [f64], stride: usize) {
    for six in data.chunks_mut(stride) {
        let Some(six) = six.get_mut(..6) else {
            break;
        };
        let x: [f64; 6] = [six[0], six[1], six[2], six[3], six[4], six[5]];
        six.copy_from_slice(&six_times(w, &x));
    }
}

/// `W x` for one six-vector, `w` column-major: the sum of `W`'s columns
/// times `x`'s entries, in order, each a multiplication then an addition
/// (the arithmetic of [`six_by_six_times`], for a caller that holds its
/// six-vectors elsewhere).
#[inline(always)]
pub fn six_times(w: &[f64; 36], x: &[f64; 6]) -> [f64; 6] {
    let mut o = [0.0f64; 6];
    for (k, xk) in x.iter().enumerate() {
        let col = &w[6 * k..6 * k + 6];
        for i in 0..6 {
            o[i] += col[i] * xk;
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whitening kernel is the 6 x 6 matrix product, the dispatched
    /// version the portable loop to the bit, and a stride leaves the
    /// numbers between the six-vectors alone.
    #[test]
    fn six_by_six_times_is_the_matrix_product() {
        let mut r = crate::linalg::rng::Rng::new(17);
        let w = nalgebra::Matrix6::from_fn(|_, _| r.normal());
        let wa: [f64; 36] = w.as_slice().try_into().unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        // a last chunk shorter than the stride: a whole six-vector in it is
        // transformed, a shorter rest left alone
        for (len, stride) in [(37usize, 10usize), (34, 10), (46, 8), (5, 6), (12, 6)] {
            let data: Vec<f64> = (0..len).map(|_| r.normal() * 5.0).collect();
            let mut got = data.clone();
            six_by_six_times(&wa, &mut got, stride);
            let mut portable = data.clone();
            six_by_six_loop(&wa, &mut portable, stride);
            assert_eq!(
                bits(&got),
                bits(&portable),
                "{len} numbers, stride {stride}"
            );
        }
        for (n, stride) in [
            (0usize, 6usize),
            (1, 6),
            (2, 6),
            (5, 6),
            (174, 6),
            (7, 10),
            (6, 8),
        ] {
            let data: Vec<f64> = (0..n * stride).map(|_| r.normal() * 5.0).collect();
            let mut got = data.clone();
            six_by_six_times(&wa, &mut got, stride);
            let mut portable = data.clone();
            six_by_six_loop(&wa, &mut portable, stride);
            assert_eq!(bits(&got), bits(&portable), "n = {n}, stride {stride}");
            for c in 0..n {
                let v = nalgebra::Vector6::from_column_slice(&data[c * stride..c * stride + 6]);
                let want = w * v;
                for i in 0..6 {
                    assert!((got[c * stride + i] - want[i]).abs() <= 1e-12 * (1.0 + want[i].abs()));
                }
                assert_eq!(
                    got[c * stride + 6..(c + 1) * stride],
                    data[c * stride + 6..(c + 1) * stride]
                );
            }
        }
    }

    #[test]
    fn the_dispatched_loops_equal_the_portable_ones_to_the_bit() {
        let mut r = crate::linalg::rng::Rng::new(4);
        for n in [0usize, 1, 3, 4, 5, 17, 174, 1001] {
            let a: Vec<f64> = (0..n).map(|_| r.normal()).collect();
            let b: Vec<f64> = (0..n).map(|_| r.normal() * 1e3).collect();
            assert_eq!(dot(&a, &b).to_bits(), dot_loop(&a, &b).to_bits(), "n = {n}");
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - naive).abs() <= 1e-9 * (1.0 + naive.abs()));
            let (mut y1, mut y2) = (b.clone(), b.clone());
            axpy(-0.37, &a, &mut y1);
            axpy_loop(-0.37, &a, &mut y2);
            assert_eq!(y1, y2);
            for k in 0..n {
                assert_eq!(y1[k], b[k] + (-0.37 * a[k]));
            }
        }
    }

    /// The chunked column update is the axpy loop over the earlier
    /// columns, to the bit (with zero entries skipped as there).
    #[test]
    fn the_cholesky_column_update_is_the_axpy_loop_to_the_bit() {
        let mut r = crate::linalg::rng::Rng::new(21);
        for n in [1usize, 5, 31, 32, 33, 70, 174] {
            let mut m: Vec<f64> = (0..n * n).map(|_| r.normal()).collect();
            // a zero multiplier is skipped
            if n > 3 {
                m[n + 2] = 0.0;
            }
            for j in [0, n / 3, n / 2, n - 1] {
                let (done, rest) = m.split_at(j * n);
                let mut want = rest[j..n].to_vec();
                for k in 0..j {
                    let ljk = done[k * n + j];
                    if ljk != 0.0 {
                        axpy_loop(-ljk, &done[k * n + j..(k + 1) * n], &mut want);
                    }
                }
                let mut got = rest[j..n].to_vec();
                cholesky_column_update(done, n, j, &mut got);
                let mut portable = rest[j..n].to_vec();
                column_update_loop(done, n, j, &mut portable);
                assert_eq!(got, want, "n = {n}, j = {j}");
                assert_eq!(portable, want, "n = {n}, j = {j}");
            }
        }
    }

    #[test]
    fn six_rows_times_thin_is_the_matrix_product() {
        let mut r = crate::linalg::rng::Rng::new(9);
        for n in [0usize, 1, 2, 5, 90, 174] {
            let a = nalgebra::DMatrix::from_fn(6, n, |_, _| r.normal());
            let u = nalgebra::DMatrix::from_fn(n, 6, |_, _| r.normal() * 10.0);
            let rows: Vec<[f64; 6]> = (0..n).map(|c| std::array::from_fn(|j| u[(c, j)])).collect();
            let got = six_rows_times_thin(a.as_slice(), &rows);
            let portable = six_rows_times_thin_loop(a.as_slice(), &rows);
            assert_eq!(got.map(f64::to_bits), portable.map(f64::to_bits), "n = {n}");
            let want = &a * &u;
            for (k, (g, w)) in got.iter().zip(want.iter()).enumerate() {
                assert!(
                    (g - w).abs() <= 1e-12 * (1.0 + w.abs()),
                    "n = {n}, {k}: {g} {w}"
                );
            }
        }
    }
}

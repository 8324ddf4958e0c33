//! The vector loops of kinecal's own dense kernels (`dot`, `axpy`), compiled
//! twice: for the baseline x86-64 (SSE2, two doubles per instruction) and
//! with AVX2 (four), the second chosen at run time when the processor has
//! it. Both versions do the same operations in the same order (the loops
//! have no fused multiply-add and the four running sums of `dot` stay four
//! lanes), so the results are the same to the bit; only the vector width
//! differs. Other architectures take the portable loop.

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

#[cfg(test)]
mod tests {
    use super::*;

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
}

//! The dense kernels of identification, nalgebra (as kinecal calls it) against
//! faer (single-threaded, `Par::Seq`), on the real identification Jacobian of
//! the paper robot about its nominal geometry: the 108 excitation poses
//! (648 x 174) and a 9-layer grid of 324 poses (1944 x 174). Issue 11, item 1:
//! the comparison that decides which library does the stacked QR/SVD.
//!
//! Each operation is one criterion group holding both libraries at both sizes
//! (the thin R also kinecal's own blocked QR, `linalg::qr_r`, which `analyse`
//! and the singular values use),
//! so the ratio is read in one run. Before any timing, the setup asserts once
//! that the two give the same answer to 1e-9 relative to the largest entry
//! (singular values, |R_kk|, JᵀJ, (JᵀJ + I)⁻¹), so the work compared is equal.
//! Both sides copy the input into a fresh matrix each iteration (nalgebra's
//! factorisations consume theirs); faer's scratch space is allocated once.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::hint::black_box;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::linalg::svd::ComputeSvdVectors;
use faer::prelude::*;
use faer::{Accum, Mat};
use nalgebra::DMatrix;

use kinecal::error_model::{identification_jacobian, PoseCommand};
use kinecal::ik::closed_form::NominalIk;
use kinecal::kinematics::Geometry;
use kinecal::linalg::{col_piv_qr, singular_values};
use kinecal::plan::{excitation_poses, tilted_grid_plan};
use kinecal::robot::builtin::load_robot;

const PAR: Par = Par::Seq;

fn to_faer(a: &DMatrix<f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

/// `|x - y| <= tol * max |x|` entry by entry.
fn assert_close(what: &str, x: &[f64], y: &[f64], tol: f64) {
    assert_eq!(x.len(), y.len(), "{what}: lengths");
    let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let worst = x
        .iter()
        .zip(y)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f64, f64::max);
    assert!(
        worst <= tol * scale,
        "{what}: nalgebra and faer differ by {worst:e} (scale {scale:e})"
    );
}

// ---- nalgebra (as kinecal calls it) ----

fn na_qr_r_diag(a: &DMatrix<f64>) -> Vec<f64> {
    a.clone()
        .qr()
        .r()
        .diagonal()
        .iter()
        .map(|v| v.abs())
        .collect()
}

fn na_normal(a: &DMatrix<f64>) -> DMatrix<f64> {
    a.tr_mul(a)
}

fn na_chol_inverse(n: &DMatrix<f64>) -> DMatrix<f64> {
    let shifted = n + DMatrix::identity(n.nrows(), n.ncols());
    nalgebra::Cholesky::new(shifted)
        .expect("JᵀJ + I is positive definite")
        .inverse()
}

// ---- faer, Par::Seq, scratch allocated once ----

struct FaerQr {
    block: usize,
    coeff: Mat<f64>,
    buf: MemBuffer,
}

impl FaerQr {
    fn new(m: usize, n: usize) -> Self {
        let block = faer::linalg::qr::no_pivoting::factor::recommended_block_size::<f64>(m, n);
        let req = faer::linalg::qr::no_pivoting::factor::qr_in_place_scratch::<f64>(
            m,
            n,
            block,
            PAR,
            Default::default(),
        );
        FaerQr {
            block,
            coeff: Mat::zeros(block, m.min(n)),
            buf: MemBuffer::new(req),
        }
    }

    /// The factored matrix (R in its upper triangle).
    fn run(&mut self, a: MatRef<'_, f64>) -> Mat<f64> {
        debug_assert_eq!(self.coeff.nrows(), self.block);
        let mut qr = a.to_owned();
        faer::linalg::qr::no_pivoting::factor::qr_in_place(
            qr.as_mut(),
            self.coeff.as_mut(),
            PAR,
            MemStack::new(&mut self.buf),
            Default::default(),
        );
        qr
    }
}

struct FaerColPivQr {
    coeff: Mat<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    buf: MemBuffer,
}

impl FaerColPivQr {
    fn new(m: usize, n: usize) -> Self {
        let block = faer::linalg::qr::col_pivoting::factor::recommended_block_size::<f64>(m, n);
        let req = faer::linalg::qr::col_pivoting::factor::qr_in_place_scratch::<usize, f64>(
            m,
            n,
            block,
            PAR,
            Default::default(),
        );
        FaerColPivQr {
            coeff: Mat::zeros(block, m.min(n)),
            perm: vec![0; n],
            perm_inv: vec![0; n],
            buf: MemBuffer::new(req),
        }
    }

    /// The factored matrix (R in its upper triangle) and the pivot order.
    fn run(&mut self, a: MatRef<'_, f64>) -> (Mat<f64>, Vec<usize>) {
        let mut qr = a.to_owned();
        let (_, perm) = faer::linalg::qr::col_pivoting::factor::qr_in_place(
            qr.as_mut(),
            self.coeff.as_mut(),
            &mut self.perm,
            &mut self.perm_inv,
            PAR,
            MemStack::new(&mut self.buf),
            Default::default(),
        );
        let order = perm.arrays().0.to_vec();
        (qr, order)
    }
}

struct FaerSingularValues {
    s: faer::diag::Diag<f64>,
    buf: MemBuffer,
}

impl FaerSingularValues {
    fn new(m: usize, n: usize) -> Self {
        let req = faer::linalg::svd::svd_scratch::<f64>(
            m,
            n,
            ComputeSvdVectors::No,
            ComputeSvdVectors::No,
            PAR,
            Default::default(),
        );
        FaerSingularValues {
            s: faer::diag::Diag::zeros(m.min(n)),
            buf: MemBuffer::new(req),
        }
    }

    /// Nonincreasing singular values.
    fn run(&mut self, a: MatRef<'_, f64>) -> ColRef<'_, f64> {
        faer::linalg::svd::svd(
            a,
            self.s.as_mut(),
            None,
            None,
            PAR,
            MemStack::new(&mut self.buf),
            Default::default(),
        )
        .expect("svd converges");
        self.s.column_vector()
    }
}

fn faer_normal(a: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::zeros(a.ncols(), a.ncols());
    matmul(out.as_mut(), Accum::Replace, a.transpose(), a, 1.0, PAR);
    out
}

struct FaerCholInverse {
    buf: MemBuffer,
}

impl FaerCholInverse {
    fn new(n: usize) -> Self {
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            n,
            PAR,
            Default::default(),
        )
        .or(faer::linalg::cholesky::llt::inverse::inverse_scratch::<f64>(n, PAR));
        FaerCholInverse {
            buf: MemBuffer::new(req),
        }
    }

    /// The Cholesky factor L of N + I (in the lower triangle).
    fn factor(&mut self, n: MatRef<'_, f64>) -> Mat<f64> {
        let mut l = n.to_owned();
        for k in 0..l.nrows() {
            l[(k, k)] += 1.0;
        }
        faer::linalg::cholesky::llt::factor::cholesky_in_place(
            l.as_mut(),
            Default::default(),
            PAR,
            MemStack::new(&mut self.buf),
            Default::default(),
        )
        .expect("JᵀJ + I is positive definite");
        l
    }

    /// (N + I)⁻¹ from its factor, the lower triangle (faer writes only that half).
    fn inverse(&mut self, l: MatRef<'_, f64>) -> Mat<f64> {
        let dim = l.nrows();
        let mut inv = Mat::zeros(dim, dim);
        faer::linalg::cholesky::llt::inverse::inverse(
            inv.as_mut(),
            l,
            PAR,
            MemStack::new(&mut self.buf),
        );
        inv
    }

    fn run(&mut self, n: MatRef<'_, f64>) -> Mat<f64> {
        let l = self.factor(n);
        self.inverse(l.as_ref())
    }
}

fn upper_diag_abs(r: MatRef<'_, f64>) -> Vec<f64> {
    (0..r.nrows().min(r.ncols()))
        .map(|k| r[(k, k)].abs())
        .collect()
}

fn lower_entries(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.ncols();
    (0..n)
        .flat_map(|j| (j..a.nrows()).map(move |i| (i, j)))
        .map(|ij| a[ij])
        .collect()
}

fn lower_entries_faer(a: MatRef<'_, f64>) -> Vec<f64> {
    let n = a.ncols();
    (0..n)
        .flat_map(|j| (j..a.nrows()).map(move |i| (i, j)))
        .map(|(i, j)| a[(i, j)])
        .collect()
}

/// The two identification Jacobians: the 108 excitation poses, and a 9-layer
/// (+60 .. -60 mm) 6 x 6 grid of 324 poses solved by the nominal closed form.
fn jacobians() -> Vec<(String, DMatrix<f64>)> {
    let m = load_robot("paper").unwrap();
    let nominal = Geometry::nominal(&m);
    let poses = excitation_poses(&m).unwrap();
    let (h, _) = identification_jacobian(&nominal, &poses).unwrap();
    let layers: Vec<f64> = (0..9).map(|k| 60.0 - 15.0 * k as f64).collect();
    let ik = NominalIk::for_model(&m);
    let big: Vec<PoseCommand> = tilted_grid_plan(&m, &layers, 6, 500.0, 0.0)
        .iter()
        .map(|p| PoseCommand {
            commands: ik.solve(&m, &p.pose, &p.id).unwrap(),
            reference: p.pose,
        })
        .collect();
    let (h3, _) = identification_jacobian(&nominal, &big).unwrap();
    assert_eq!(h.shape(), (648, 174));
    assert_eq!(h3.shape(), (1944, 174));
    [h, h3]
        .into_iter()
        .map(|h| (format!("{}x{}", h.nrows(), h.ncols()), h))
        .collect()
}

const TOL: f64 = 1e-9;

fn benches(c: &mut Criterion) {
    let cases: Vec<(String, DMatrix<f64>, Mat<f64>)> = jacobians()
        .into_iter()
        .map(|(name, h)| {
            let f = to_faer(&h);
            (name, h, f)
        })
        .collect();

    // equal work: both libraries' answers agree before anything is timed
    for (name, h, f) in &cases {
        let (m, n) = h.shape();
        // faer's unpivoted QR skips a numerically dependent column (its R is
        // in echelon form, the rank in QrInfo) where nalgebra goes on with a
        // reflector made of rounding noise: on this rank-deficient J the two
        // R agree column by column only up to the first dependent column,
        // and both are exact factors, RᵀR = JᵀJ
        let gram = na_normal(h);
        let r_na = h.clone().qr().r();
        let r_kc = kinecal::linalg::qr_r(h);
        assert_close(
            &format!("QR RᵀR (kinecal qr_r) {name}"),
            gram.as_slice(),
            r_kc.tr_mul(&r_kc).as_slice(),
            TOL,
        );
        let r_fa = FaerQr::new(m, n).run(f.as_ref());
        let r_fa = DMatrix::from_fn(n, n, |i, j| if i <= j { r_fa[(i, j)] } else { 0.0 });
        assert_close(
            &format!("QR RᵀR (nalgebra) {name}"),
            gram.as_slice(),
            r_na.tr_mul(&r_na).as_slice(),
            TOL,
        );
        assert_close(
            &format!("QR RᵀR (faer) {name}"),
            gram.as_slice(),
            r_fa.tr_mul(&r_fa).as_slice(),
            TOL,
        );
        let na = na_qr_r_diag(h);
        let first_dependent = na.iter().position(|&d| d <= 1e-9 * na[0]).unwrap_or(n);
        assert!(first_dependent > 0);
        let fa: Vec<f64> = r_fa.diagonal().iter().map(|v| v.abs()).collect();
        assert_close(
            &format!("QR |R_kk| before the first dependent column {name}"),
            &na[..first_dependent],
            &fa[..first_dependent],
            TOL,
        );

        // column-pivoted: ties (columns of equal norm, symmetric limbs) go to
        // the first column in canonical order in kinecal and to rounding noise
        // in faer, so the pivot orders differ while |R_kk| agree; past the
        // numerical rank the pivots are noise. Checked: the steps before
        // either reaches 1e-9 |R_11| agree, the numerical ranks agree, and the
        // sorted |R_kk| agree
        let kc = col_piv_qr(h, &[], None);
        let (r, _) = FaerColPivQr::new(m, n).run(f.as_ref());
        let fa = upper_diag_abs(r.as_ref());
        let floor = 1e-9 * kc.r_diag[0];
        let lead = kc
            .r_diag
            .iter()
            .zip(&fa)
            .position(|(a, b)| a.min(*b) <= floor)
            .unwrap_or(n);
        assert!(lead > 0);
        assert_close(
            &format!("col-piv QR |R_kk|, leading {lead} steps {name}"),
            &kc.r_diag[..lead],
            &fa[..lead],
            TOL,
        );
        let rank = |d: &[f64]| d.iter().filter(|&&v| v > floor).count();
        assert_eq!(
            rank(&kc.r_diag),
            rank(&fa),
            "col-piv QR numerical rank {name}"
        );
        let sorted = |d: &[f64]| {
            let mut d = d.to_vec();
            d.sort_by(|a, b| b.total_cmp(a));
            d
        };
        assert_close(
            &format!("col-piv QR sorted |R_kk| {name}"),
            &sorted(&kc.r_diag),
            &sorted(&fa),
            TOL,
        );
        eprintln!(
            "{name}: nalgebra QR |R_kk| > 1e-9 |R_11|: {}, first dependent column {first_dependent}; \
             col-piv numerical rank {}, pivots agree for {lead} steps",
            n - (0..n).filter(|&k| na[k] <= 1e-9 * na[0]).count(),
            rank(&fa)
        );

        let ks = singular_values(h);
        let fs: Vec<f64> = FaerSingularValues::new(m, n)
            .run(f.as_ref())
            .iter()
            .copied()
            .collect();
        assert_close(&format!("singular values {name}"), &ks, &fs, TOL);

        let nn = na_normal(h);
        let fnn = faer_normal(f.as_ref());
        let fnn_entries: Vec<f64> = (0..n)
            .flat_map(|j| (0..n).map(move |i| (i, j)))
            .map(|(i, j)| fnn[(i, j)])
            .collect();
        assert_close(&format!("JᵀJ {name}"), nn.as_slice(), &fnn_entries, TOL);
        let gemm = h.transpose() * h;
        assert_close(
            &format!("JᵀJ by gemm {name}"),
            nn.as_slice(),
            gemm.as_slice(),
            TOL,
        );

        // Cholesky: the factors agree to 1e-9; the inverse is as exact as
        // κ(JᵀJ + I) ≈ σ_max² allows (each library is within about κ ε of the
        // true inverse), so the two inverses are held to 10 κ ε
        let mut fc = FaerCholInverse::new(n);
        let shifted = &nn + DMatrix::identity(n, n);
        let l_na = nalgebra::Cholesky::new(shifted).unwrap().l();
        let l_fa = fc.factor(fnn.as_ref());
        assert_close(
            &format!("Cholesky L of JᵀJ + I {name}"),
            &lower_entries(&l_na),
            &lower_entries_faer(l_fa.as_ref()),
            TOL,
        );
        let kappa = ks[0] * ks[0] + 1.0;
        let inv_tol = 10.0 * kappa * f64::EPSILON;
        let ni = na_chol_inverse(&nn);
        let fi = fc.inverse(l_fa.as_ref());
        assert_close(
            &format!("(JᵀJ + I)⁻¹ {name}"),
            &lower_entries(&ni),
            &lower_entries_faer(fi.as_ref()),
            inv_tol,
        );
        let fi = fc.run(fnn.as_ref());
        assert_close(
            &format!("(JᵀJ + I)⁻¹ (run) {name}"),
            &lower_entries(&ni),
            &lower_entries_faer(fi.as_ref()),
            inv_tol,
        );
        eprintln!("{name}: κ(JᵀJ + I) = {kappa:.3e}, inverses held to {inv_tol:.1e}");
    }

    let mut g = c.benchmark_group("Householder QR (thin R)");
    for (name, h, f) in &cases {
        g.bench_with_input(BenchmarkId::new("nalgebra", name), h, |b, h| {
            b.iter(|| black_box(h).clone().qr().r())
        });
        g.bench_with_input(
            BenchmarkId::new("kinecal qr_r (blocked)", name),
            h,
            |b, h| b.iter(|| kinecal::linalg::qr_r(black_box(h))),
        );
        let mut fq = FaerQr::new(h.nrows(), h.ncols());
        g.bench_with_input(BenchmarkId::new("faer", name), f, |b, f| {
            b.iter(|| fq.run(black_box(f).as_ref()))
        });
    }
    g.finish();

    let mut g = c.benchmark_group("column-pivoted QR");
    for (name, h, f) in &cases {
        g.bench_with_input(BenchmarkId::new("kinecal", name), h, |b, h| {
            b.iter(|| col_piv_qr(black_box(h), &[], None))
        });
        let mut fq = FaerColPivQr::new(h.nrows(), h.ncols());
        g.bench_with_input(BenchmarkId::new("faer", name), f, |b, f| {
            b.iter(|| fq.run(black_box(f).as_ref()))
        });
    }
    g.finish();

    let mut g = c.benchmark_group("singular values");
    for (name, h, f) in &cases {
        g.bench_with_input(BenchmarkId::new("kinecal (nalgebra)", name), h, |b, h| {
            b.iter(|| singular_values(black_box(h)))
        });
        let mut fs = FaerSingularValues::new(h.nrows(), h.ncols());
        g.bench_with_input(BenchmarkId::new("faer", name), f, |b, f| {
            b.iter(|| fs.run(black_box(f).as_ref())[0])
        });
    }
    g.finish();

    let mut g = c.benchmark_group("normal matrix JtJ");
    for (name, h, f) in &cases {
        g.bench_with_input(BenchmarkId::new("nalgebra", name), h, |b, h| {
            b.iter(|| na_normal(black_box(h)))
        });
        // nalgebra's tr_mul is dot products; its `*` is a gemm (matrixmultiply)
        g.bench_with_input(
            BenchmarkId::new("nalgebra transpose * (gemm)", name),
            h,
            |b, h| {
                b.iter(|| {
                    let h = black_box(h);
                    h.transpose() * h
                })
            },
        );
        g.bench_with_input(
            BenchmarkId::new("kinecal gram (lower blocks)", name),
            h,
            |b, h| b.iter(|| kinecal::linalg::gram(black_box(h))),
        );
        g.bench_with_input(BenchmarkId::new("faer", name), f, |b, f| {
            b.iter(|| faer_normal(black_box(f).as_ref()))
        });
    }
    g.finish();

    // JᵀJ is 174 x 174 for both sizes; the 648-row one is timed
    let mut g = c.benchmark_group("Cholesky + inverse of JtJ + I");
    let (_, h, f) = &cases[0];
    let (nn, fnn) = (na_normal(h), faer_normal(f.as_ref()));
    let name = format!("{0}x{0}", h.ncols());
    g.bench_with_input(BenchmarkId::new("nalgebra", &name), &nn, |b, nn| {
        b.iter(|| na_chol_inverse(black_box(nn)))
    });
    // what the MAP fit calls: kinecal's factor (AVX2 loops where the
    // processor has them), then its inverse from the factor
    g.bench_with_input(BenchmarkId::new("kinecal", &name), &nn, |b, nn| {
        b.iter(|| {
            let shifted = black_box(nn) + DMatrix::identity(nn.nrows(), nn.ncols());
            kinecal::linalg::Cholesky::new(shifted)
                .expect("JᵀJ + I is positive definite")
                .inverse()
        })
    });
    let mut fc = FaerCholInverse::new(h.ncols());
    g.bench_with_input(BenchmarkId::new("faer", &name), &fnn, |b, fnn| {
        b.iter(|| fc.run(black_box(fnn).as_ref()))
    });
    g.finish();
}

criterion_group!(all, benches);
criterion_main!(all);

//! The loop closure's Newton system by blocks: each closing limb's own
//! passive joints eliminated through the wrenches its joints cannot resist,
//! leaving a small system in the main limb's passive joints (the platform's
//! own coordinates: 3 for the 3UPS&UP, instead of 18 unknowns).
//!
//! # Equations
//! Closing limb `i` has the twists `A_i` (6 x k_i) of its passive joints, the
//! main limb's passive joints before the platform the twists `C` (6 x m); its
//! six closure rows read `A_i δ_i - C δ_m = b_i` (`b = -r`, the negated
//! residual). With `A_i = Q_i [R_i; 0]` (Householder) and `N_i` the last
//! `6 - k_i` columns of `Q_i` (`N_iᵀ A_i = 0`: the wrenches reciprocal to
//! the limb's joints, in the residual's coordinates):
//! - `(N_iᵀ C) δ_m = -N_iᵀ b_i` stacked over the limbs: an m x m system
//!   (`m = Σ (6 - k_i)`; LU);
//! - then `R_i δ_i = Q_i[:, ..k_i]ᵀ (b_i + C δ_m)` per limb.
//!
//! This is the dense LU's answer (tested against it) at about a fifth of
//! its cost; robots whose closure has another structure keep the dense LU.

use crate::kinematics::{closing_block, State};
use crate::robot::Model;

/// The block factors of one closure Jacobian, and their layout.
#[derive(Debug)]
pub(crate) struct BlockFactors {
    /// Per closing block: the indices (into `model.passive`) of its own
    /// columns; those of the shared ones.
    own: Vec<[usize; 6]>,
    shared: [usize; 6],
    /// Per closing block: passive joints of its own (k_i ≤ 5).
    k: Vec<usize>,
    /// Per closing block: `Q_i` (6 x 6) and `R_i` (upper k_i x k_i of a 6 x 6).
    q: Vec<Cols6>,
    r: Vec<Cols6>,
    /// Shared twists `C` (columns 0..m).
    c: Cols6,
    m: usize,
    /// LU of `S = [N_iᵀ C]` (m x m, column-major) and its pivots.
    s: [f64; 36],
    piv: [usize; 6],
    /// Scratch: the right-hand side by blocks.
    rhs: Vec<f64>,
}

// Clone by fields, so that `clone_from` (a state's warm start copied into
// a state of the same robot) reuses the vectors instead of allocating.
impl Clone for BlockFactors {
    fn clone(&self) -> Self {
        BlockFactors {
            own: self.own.clone(),
            shared: self.shared,
            k: self.k.clone(),
            q: self.q.clone(),
            r: self.r.clone(),
            c: self.c,
            m: self.m,
            s: self.s,
            piv: self.piv,
            rhs: self.rhs.clone(),
        }
    }

    fn clone_from(&mut self, src: &Self) {
        self.own.clone_from(&src.own);
        self.shared = src.shared;
        self.k.clone_from(&src.k);
        self.q.clone_from(&src.q);
        self.r.clone_from(&src.r);
        self.c = src.c;
        self.m = src.m;
        self.s = src.s;
        self.piv = src.piv;
        self.rhs.clone_from(&src.rhs);
    }
}

impl BlockFactors {
    /// The layout of `model`'s closure, None when it is not of this block
    /// structure (a passive joint neither in a closing limb nor in the main
    /// limb, a limb with six or more passive joints, or `Σ (6 - k_i)` not the
    /// number of shared joints).
    pub(crate) fn for_model(model: &Model) -> Option<Self> {
        let n_blocks = model.limbs.iter().filter(|l| l.closes_on_platform).count();
        let mut k = vec![0usize; n_blocks];
        let mut m = 0;
        let mut own = vec![[0usize; 6]; n_blocks];
        let mut shared = [0usize; 6];
        for (c, &(l, _)) in model.passive.iter().enumerate() {
            match closing_block(model, l) {
                Some(i) if k[i] < 6 => {
                    own[i][k[i]] = c;
                    k[i] += 1;
                }
                None if l == model.main && m < 6 => {
                    shared[m] = c;
                    m += 1;
                }
                _ => return None,
            }
        }
        let reciprocal: usize = k.iter().map(|&ki| 6usize.saturating_sub(ki)).sum();
        if n_blocks == 0 || k.iter().any(|&ki| ki >= 6) || reciprocal != m || m > 6 {
            return None;
        }
        Some(BlockFactors {
            own,
            shared,
            q: vec![[[0.0; 6]; 6]; n_blocks],
            r: vec![[[0.0; 6]; 6]; n_blocks],
            k,
            c: [[0.0; 6]; 6],
            m,
            s: [0.0; 36],
            piv: [0; 6],
            rhs: vec![0.0; 6 * n_blocks],
        })
    }

    /// Factors the closure Jacobian of `s`; false when it is singular.
    pub(crate) fn factor(&mut self, model: &Model, s: &State) -> bool {
        let twist = |c: usize| -> [f64; 6] {
            let (l, j) = model.passive[c];
            s.twists[l][j].into()
        };
        for (i, r) in self.r.iter_mut().enumerate() {
            for (t, col) in r.iter_mut().enumerate().take(self.k[i]) {
                *col = twist(self.own[i][t]);
            }
        }
        for t in 0..self.m {
            self.c[t] = twist(self.shared[t]);
        }
        let mut scale = 0.0f64;
        for i in 0..self.k.len() {
            let ki = self.k[i];
            let (q, r) = (&mut self.q[i], &mut self.r[i]);
            if !householder_qr(r, ki, q) {
                return false;
            }
            for (t, col) in r.iter().enumerate().take(ki) {
                scale = scale.max(col[t].abs());
            }
        }
        // the reduced system S = [N_iᵀ C], row by row
        let m = self.m;
        let mut row = 0;
        for i in 0..self.k.len() {
            for u in self.k[i]..6 {
                for t in 0..m {
                    self.s[t * m + row] = dot6(&self.q[i][u], &self.c[t]);
                }
                row += 1;
            }
        }
        if m > 0 && !crate::linalg::lu_factor_in_place(&mut self.s[..m * m], m, &mut self.piv[..m])
        {
            return false;
        }
        // a leg's own columns must be independent (a zero pivot of R_i)
        (0..self.k.len())
            .all(|i| (0..self.k[i]).all(|t| self.r[i][t][t].abs() > 1e-14 * scale.max(1.0)))
    }

    /// Solves `J δ = b` in place: `b` (the closure rows, 6 per closing block)
    /// becomes `δ` (one per passive joint, in `model.passive` order).
    pub(crate) fn solve(&mut self, b: &mut [f64]) {
        let m = self.m;
        let n_blocks = self.k.len();
        self.rhs.copy_from_slice(&b[..6 * n_blocks]);
        let block = |rhs: &[f64], i: usize| -> [f64; 6] {
            let mut x = [0.0; 6];
            x.copy_from_slice(&rhs[6 * i..6 * i + 6]);
            x
        };
        // δ_m from S δ_m = -Nᵀ b
        let mut dm = [0.0f64; 6];
        let mut row = 0;
        for i in 0..n_blocks {
            let bi = block(&self.rhs, i);
            for u in self.k[i]..6 {
                dm[row] = -dot6(&self.q[i][u], &bi);
                row += 1;
            }
        }
        if m > 0 {
            crate::linalg::lu_solve_in_place(&self.s[..m * m], m, &self.piv[..m], &mut dm[..m]);
        }
        let mut c_dm = [0.0f64; 6];
        for (col, d) in self.c.iter().zip(&dm).take(m) {
            for (x, ci) in c_dm.iter_mut().zip(col) {
                *x += ci * d;
            }
        }
        // δ_i from R_i δ_i = Q_i[:, ..k_i]ᵀ (b_i + C δ_m)
        for i in 0..n_blocks {
            let ki = self.k[i];
            let mut bi = block(&self.rhs, i);
            for (x, y) in bi.iter_mut().zip(&c_dm) {
                *x += y;
            }
            let mut y = [0.0f64; 6];
            for (t, yt) in y.iter_mut().enumerate().take(ki) {
                *yt = dot6(&self.q[i][t], &bi);
            }
            let r = &self.r[i];
            for t in (0..ki).rev() {
                let mut v = y[t];
                for u in t + 1..ki {
                    v -= r[u][t] * y[u];
                }
                y[t] = v / r[t][t];
            }
            for t in 0..ki {
                b[self.own[i][t]] = y[t];
            }
        }
        for t in 0..m {
            b[self.shared[t]] = dm[t];
        }
    }
}

/// A 6 x 6 matrix as its columns (fixed-size arrays: the loops below are
/// free of bounds checks and vectorise).
pub(crate) type Cols6 = [[f64; 6]; 6];

fn dot6(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Householder QR of the first `k` columns of `a` in place: `a` becomes `R`
/// (upper, k x k in its top-left), `q` the full orthogonal `Q` (6 x 6) with
/// `A = Q [R; 0]`. False when a column is not finite.
fn householder_qr(a: &mut Cols6, k: usize, q: &mut Cols6) -> bool {
    // one instance per column count, so that the loops over the columns
    // and reflectors have fixed bounds (the same operations in the same
    // order as with a run-time count)
    match k {
        0 => householder_qr_of::<0>(a, q),
        1 => householder_qr_of::<1>(a, q),
        2 => householder_qr_of::<2>(a, q),
        3 => householder_qr_of::<3>(a, q),
        4 => householder_qr_of::<4>(a, q),
        5 => householder_qr_of::<5>(a, q),
        _ => householder_qr_of::<6>(a, q),
    }
}

/// [`householder_qr`] of the first `K` columns (`K ≤ 6`).
fn householder_qr_of<const K: usize>(a: &mut Cols6, q: &mut Cols6) -> bool {
    for (c, col) in q.iter_mut().enumerate() {
        *col = [0.0; 6];
        col[c] = 1.0;
    }
    for t in 0..K {
        // v: the reflector, zero above row t
        let mut v = [0.0f64; 6];
        v[t..].copy_from_slice(&a[t][t..]);
        let norm2 = dot6(&v, &v);
        if !norm2.is_finite() {
            return false;
        }
        if norm2 == 0.0 {
            continue;
        }
        let alpha = if v[t] > 0.0 {
            -norm2.sqrt()
        } else {
            norm2.sqrt()
        };
        v[t] -= alpha;
        let vv = dot6(&v, &v);
        if vv == 0.0 {
            continue;
        }
        let beta = 2.0 / vv;
        // A[:, t..k] -= beta v (vᵀ A)
        for col in a.iter_mut().take(K).skip(t) {
            let d = beta * dot6(&v, col);
            for (x, vi) in col.iter_mut().zip(&v) {
                *x -= d * vi;
            }
        }
        // Q -= beta (Q v) vᵀ
        let mut w = [0.0f64; 6];
        for (col, vi) in q.iter().zip(&v) {
            for (wr, x) in w.iter_mut().zip(col) {
                *wr += vi * x;
            }
        }
        for (col, vi) in q.iter_mut().zip(&v) {
            let f = beta * vi;
            for (x, wr) in col.iter_mut().zip(&w) {
                *x -= f * wr;
            }
        }
    }
    // below the diagonal of R: exact zeros
    for (c, col) in a.iter_mut().enumerate().take(K) {
        for x in col.iter_mut().skip(c + 1) {
            *x = 0.0;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{closure_jacobian, forward_kinematics, Geometry};

    /// The block solve is the dense one (nalgebra's LU of the 18 x 18
    /// closure Jacobian) at poses of the nominal and of an actual robot.
    #[test]
    fn block_solve_is_the_dense_solve() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let truth = crate::study::simulation::draw_truth(
            &model,
            &crate::study::simulation::TruthSigmas::default(),
            3,
        );
        let ik = crate::ik::closed_form::NominalIk::for_model(&model);
        let plan = crate::plan::tilted_grid_plan(&model, &[-50.0, 70.0], 3, 400.0, 0.3);
        let mut r = crate::linalg::rng::Rng::new(6);
        let mut blocks =
            BlockFactors::for_model(&model).expect("the 3UPS&UP has the block structure");
        let n = model.passive.len();
        for values in [vec![0.0; model.n_parameters()], truth] {
            let geom = Geometry::new(&model, &values).unwrap();
            for t in &plan {
                let c = ik.solve(&model, &t.pose, &t.id).unwrap();
                let s = forward_kinematics(&geom, &c, None).unwrap();
                let mut dense = vec![0.0; n * n];
                closure_jacobian(&model, &s, n, &mut dense);
                let j = nalgebra::DMatrix::from_column_slice(n, n, &dense);
                let b: Vec<f64> = (0..n).map(|_| r.normal()).collect();
                let want = j
                    .clone()
                    .lu()
                    .solve(&nalgebra::DVector::from_column_slice(&b))
                    .unwrap();
                assert!(blocks.factor(&model, &s));
                let mut got = b.clone();
                blocks.solve(&mut got);
                let err = (0..n).map(|k| (got[k] - want[k]).abs()).fold(0.0, f64::max);
                assert!(err < 1e-9 * want.amax().max(1.0), "{}: {err:e}", t.id);
                // and it solves the system
                let resid = &j * nalgebra::DVector::from_column_slice(&got)
                    - nalgebra::DVector::from_column_slice(&b);
                assert!(resid.amax() < 1e-9, "{}", t.id);
            }
        }
    }

    #[test]
    fn householder_qr_factors() {
        let mut r = crate::linalg::rng::Rng::new(4);
        let mat = |c: &Cols6| nalgebra::Matrix6::from_fn(|i, j| c[j][i]);
        for k in 1..=5 {
            let a0 = nalgebra::Matrix6::from_fn(|_, c| {
                if c < k {
                    r.normal() * 300.0_f64.powi((c % 2) as i32)
                } else {
                    0.0
                }
            });
            let mut a: Cols6 = [[0.0; 6]; 6];
            for (c, col) in a.iter_mut().enumerate() {
                for (i, x) in col.iter_mut().enumerate() {
                    *x = a0[(i, c)];
                }
            }
            let mut q: Cols6 = [[0.0; 6]; 6];
            assert!(householder_qr(&mut a, k, &mut q));
            let (a, q) = (mat(&a), mat(&q));
            assert!((q.transpose() * q - nalgebra::Matrix6::identity()).amax() < 1e-14);
            let back = q * a;
            assert!((back - a0).amax() < 1e-12 * a0.amax());
            // the last 6 - k columns of Q are orthogonal to A
            for u in k..6 {
                for c in 0..k {
                    assert!(q.column(u).dot(&a0.column(c)).abs() < 1e-12 * a0.amax());
                }
            }
        }
    }
}

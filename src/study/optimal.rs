//! Optimal pose selection: N poses out of reachable candidates that make
//! the identification most informative (`plan --optimal N`).
//!
//! # Criterion (Bayesian D-optimality)
//! With the prior-scaled, whitened rows of candidate k, `J_k = W_k B_k S`
//! (6 x n; `W_k` the whitening of its registered pose at the tracker's
//! noise, `S = diag σ` the prior sizes), the posterior information of a
//! selection `Q` is `M(Q) = I + Σ_{k∈Q} J_kᵀ J_k`, and the design maximises
//! `log det M(Q)`: the volume of the posterior of every source error shrinks
//! most. The prior makes the criterion finite for any N (no irreducible set
//! needed), and it weighs mm and rad by their tolerances.
//!
//! Adding k changes it by `log det(I_6 + J_k M⁻¹ J_kᵀ)`, removing one by
//! `−log det(I_6 − J_k M⁻¹ J_kᵀ)` (the matrix determinant lemma; `M⁻¹` is
//! kept up to date by Woodbury's identity). Greedy forward selection, then
//! Fedorov exchange passes (swap a selected pose for a candidate while that
//! gains more than 1e-9) until none improves.

use std::collections::BinaryHeap;

use nalgebra::{DMatrix, Matrix6, Vector3};

use crate::error::{Error, Result};
use crate::error_model::pose_rows;
use crate::identification::{registration_covariance, whiten_sixes, whitening_matrix};
use crate::ik::closed_form::NominalIk;
use crate::kinematics::{Geometry, TargetPose};
use crate::linalg::kernels::{axpy, six_by_six_times, six_rows_times_thin};
use crate::linalg::rng::Rng;
use crate::robot::Model;
use crate::se3::{exp_so3, pose_from_parts, rotation_matrix};

/// The selection and its criterion.
#[derive(Debug, Clone)]
pub struct Design {
    /// Indices into the candidates, in selection order.
    pub chosen: Vec<usize>,
    /// `log det M` of the selection.
    pub log_det: f64,
    /// Exchange swaps made after the greedy pass.
    pub swaps: usize,
}

/// Candidate poses: the paper's 6 x 6 grid on the layers z = 60, 0, -60, each
/// position at the reference orientation and tilted by `tilt_max/2` and
/// `tilt_max` (rad) about a seeded random horizontal-or-vertical axis; only
/// those the nominal robot reaches inside its joint limits (252 to 324 poses).
pub fn tilted_candidates(model: &Model, tilt_max: f64, seed: u64) -> Vec<TargetPose> {
    let ik = NominalIk::for_model(model);
    let reference = model.reference_pose();
    let r0 = rotation_matrix(&reference);
    let (nominal, mut warm) = (Geometry::nominal(model), None);
    let mut rng = Rng::new(seed);
    let mut out = Vec::new();
    for z in [60.0, 0.0, -60.0] {
        for ix in 0..6 {
            for iy in 0..6 {
                let (x, y) = (-250.0 + 100.0 * ix as f64, -250.0 + 100.0 * iy as f64);
                for (j, frac) in [0.0, 0.5, 1.0].iter().enumerate() {
                    let axis = Vector3::new(rng.normal(), rng.normal(), rng.normal());
                    let axis = if axis.norm() > 1e-9 {
                        axis.normalize()
                    } else {
                        Vector3::x()
                    };
                    let pose = pose_from_parts(
                        &(exp_so3(&(axis * (tilt_max * frac))) * r0),
                        &(reference.translation.vector + Vector3::new(x, y, z)),
                    );
                    let t = TargetPose {
                        id: format!("z{z:+}_x{x:+}_y{y:+}_t{j}"),
                        pose,
                    };
                    if ik.solve_with(&nominal, &t.pose, &t.id, &mut warm).is_ok() {
                        out.push(t);
                    }
                }
            }
        }
    }
    out
}

/// The prior-scaled whitened rows `J_k` (6 x n) of each candidate, about
/// the nominal robot at its nominal commands (`reps` repeats of a tracker of
/// `sigma` mm). Unreachable candidates are refused by name.
pub fn candidate_rows(
    model: &Model,
    candidates: &[TargetPose],
    sigma: f64,
    reps: usize,
) -> Result<Vec<DMatrix<f64>>> {
    let commands: Vec<Vec<f64>> = NominalIk::for_model(model)
        .solve_all(model, candidates)?
        .into_iter()
        .map(|r| r.commands)
        .collect();
    let refs: Vec<&[f64]> = commands.iter().map(|c| c.as_slice()).collect();
    let references: Vec<_> = candidates.iter().map(|c| c.pose).collect();
    let poses = pose_rows(&Geometry::nominal(model), &refs, Some(&references))?;
    Ok(poses
        .into_iter()
        .zip(candidates)
        .map(|(row, c)| {
            let w = whitening_matrix(&registration_covariance(model, &c.pose, sigma, reps));
            let mut j = DMatrix::from_vec(6, row.b.ncols(), row.b.data.into());
            whiten_sixes(&w, j.as_mut_slice(), 6);
            for (mut col, s) in j.column_iter_mut().zip(&model.prior_sigmas) {
                col.scale_mut(*s);
            }
            j
        })
        .collect())
}

/// `log det M` of a selection, from scratch (Cholesky of `I + Σ JᵀJ`).
pub fn log_det(rows: &[DMatrix<f64>], chosen: &[usize]) -> f64 {
    let n = rows.first().map_or(0, |r| r.ncols());
    let mut m = DMatrix::identity(n, n);
    for &k in chosen {
        m += rows[k].transpose() * &rows[k];
    }
    match m.cholesky() {
        Some(c) => 2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>(),
        None => f64::NEG_INFINITY,
    }
}

/// `log det` of a symmetric 6 x 6 matrix (−∞ when it is not positive definite).
fn log_det6(m: &Matrix6<f64>) -> f64 {
    m.cholesky().map_or(f64::NEG_INFINITY, |c| {
        2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>()
    })
}

/// A column of the stacked candidate rows whose squared norm, summed over
/// every candidate, is at most this carries no information: dropping it
/// changes `log det M` of any selection by at most that much (`M ⪰ I`, so
/// the column's Schur complement lies between 1 and `1 + c²`), far under
/// the rounding of any gain compared ([`NEAR_TIE`]). On the paper robot 84
/// of its 174 columns (the passive joints' errors) sum to at most 3e-21,
/// the next to 65. The floor of the MAP fit's Gram matrix, for the same reason.
const NEGLIGIBLE_COLUMN: f64 = crate::identification::map::NEGLIGIBLE_COLUMN;

/// The candidates' rows restricted to the columns that carry information
/// (above [`NEGLIGIBLE_COLUMN`]), each candidate's 6 x p block
/// column-major and contiguous: the design's working rows.
struct Informative {
    /// Columns kept.
    p: usize,
    /// Candidates.
    n: usize,
    /// Candidate k's block: its p columns from `p k`.
    columns: Vec<[f64; 6]>,
}

impl Informative {
    fn new(rows: &[DMatrix<f64>]) -> Self {
        Self::above(rows, NEGLIGIBLE_COLUMN)
    }

    /// The columns whose squared norm over all candidates exceeds `floor`.
    fn above(rows: &[DMatrix<f64>], floor: f64) -> Self {
        let n = rows.first().map_or(0, |r| r.ncols());
        let mut norms = vec![0.0; n];
        for r in rows {
            for (s, c) in norms.iter_mut().zip(r.as_slice().chunks_exact(6)) {
                *s += c.iter().map(|x| x * x).sum::<f64>();
            }
        }
        let kept: Vec<usize> = (0..n).filter(|&j| norms[j] > floor).collect();
        let mut columns = Vec::with_capacity(kept.len() * rows.len());
        for r in rows {
            let all = r.as_slice();
            columns.extend(kept.iter().map(|&j| {
                let c: [f64; 6] = std::array::from_fn(|i| all[6 * j + i]);
                c
            }));
        }
        Informative {
            p: kept.len(),
            n: rows.len(),
            columns,
        }
    }

    fn len(&self) -> usize {
        self.n
    }

    /// Candidate k's 6 x p block, by columns.
    fn rows(&self, k: usize) -> &[[f64; 6]] {
        &self.columns[self.p * k..self.p * (k + 1)]
    }
}

/// The greedy/exchange working set: `M⁻¹` and, for every candidate, the
/// 6 x 6 block `G_k = J_k M⁻¹ J_kᵀ`, so that the gain of adding (s = 1) or
/// removing (s = −1) candidate k is `log det(I + s G_k)` at 6 x 6 cost.
///
/// Adding or removing candidate a updates both by Woodbury's identity with
/// `U = J_a M⁻¹` and `S = I + s G_a`: `M⁻¹ ← M⁻¹ − s Uᵀ S⁻¹ U` and
/// `G_k ← G_k − s V_k S⁻¹ V_kᵀ`, `V_k = J_k Uᵀ`: one 6 x n x 6 product
/// per candidate and step instead of a 6 x n x n one. Everything is over
/// the informative columns alone ([`Informative`]).
#[derive(Clone)]
struct DesignState<'r> {
    rows: &'r Informative,
    minv: DMatrix<f64>,
    blocks: Vec<Matrix6<f64>>,
}

/// The factors of one addition or removal ([`DesignState::step`]): `Uᵀ`
/// by its n rows, and `s S⁻¹`.
struct Step {
    u_rows: Vec<[f64; 6]>,
    inv_s: Matrix6<f64>,
}

impl<'r> DesignState<'r> {
    /// The empty selection: `M = I`.
    fn new(rows: &'r Informative) -> Self {
        let blocks = (0..rows.len())
            .map(|k| {
                let j = rows.rows(k);
                Matrix6::from_column_slice(&six_rows_times_thin(j.as_flattened(), j))
            })
            .collect();
        DesignState {
            rows,
            minv: DMatrix::identity(rows.p, rows.p),
            blocks,
        }
    }

    /// `log det(I + s G_k)`: the change of the criterion when k is added (s = 1) or removed (s = −1).
    fn gain(&self, k: usize, s: f64) -> f64 {
        log_det6(&(Matrix6::identity() + self.blocks[k] * s))
    }

    /// Adds (s = 1) or removes (s = −1) candidate `a`: `M⁻¹` and every
    /// block `G_k`.
    fn apply(&mut self, a: usize, s: f64) {
        let step = self.step(a, s);
        for k in 0..self.blocks.len() {
            self.update_block(k, &step);
        }
    }

    /// Adds (s = 1) or removes (s = −1) candidate `a` to `M⁻¹` alone (its
    /// block `G_a` must be up to date: it gives `S`), and returns the
    /// step's factors, with which [`DesignState::update_block`]
    /// brings any block `G_k` past this step, now or later (the same
    /// operations either way).
    ///
    /// The products are thin (six columns): `Uᵀ = M⁻¹ J_aᵀ` and the update
    /// of `M⁻¹` are column loops ([`axpy`]), `V_k = J_k Uᵀ` one sequential
    /// pass over a candidate's rows ([`six_rows_times_thin`]). General matrix
    /// products would repack their operands at every step.
    fn step(&mut self, a: usize, s: f64) -> Step {
        let small = Matrix6::identity() + self.blocks[a] * s;
        let inv_s = small.try_inverse().unwrap_or_else(Matrix6::zeros) * s;
        let (ja, n) = (self.rows.rows(a), self.minv.nrows());
        // Uᵀ = M⁻¹ J_aᵀ (n x 6; M⁻¹ is symmetric)
        let mut ut = DMatrix::zeros(n, 6);
        for (m_t, ja_t) in self.minv.column_iter().zip(ja) {
            for (i, &f) in ja_t.iter().enumerate() {
                axpy(f, m_t.as_slice(), ut.column_mut(i).as_mut_slice());
            }
        }
        let u_rows: Vec<[f64; 6]> = (0..n)
            .map(|c| std::array::from_fn(|j| ut[(c, j)]))
            .collect();
        // M⁻¹ -= Uᵀ (s S⁻¹) U
        let w = &ut * inv_s; // n x 6
        for (c, uc) in u_rows.iter().enumerate() {
            let mut m_c = self.minv.column_mut(c);
            for (j, &ucj) in uc.iter().enumerate() {
                axpy(-ucj, w.column(j).as_slice(), m_c.as_mut_slice());
            }
        }
        Step { u_rows, inv_s }
    }

    /// `G_k ← G_k − V_k (s S⁻¹) V_kᵀ`, `V_k = J_k Uᵀ`, of one step.
    fn update_block(&mut self, k: usize, step: &Step) {
        // W = V_k (s S⁻¹), then W V_kᵀ: each a 6 x 6 times six 6-vectors
        // (column-major arrays)
        let v = six_rows_times_thin(self.rows.rows(k).as_flattened(), &step.u_rows);
        let mut w: [f64; 36] = step.inv_s.as_slice().try_into().expect("a 6 x 6 matrix");
        six_by_six_times(&v, &mut w, 6);
        let mut wvt: [f64; 36] = std::array::from_fn(|i| v[6 * (i % 6) + i / 6]);
        six_by_six_times(&w, &mut wvt, 6);
        self.blocks[k] -= Matrix6::from_column_slice(&wvt);
    }

    /// The free candidate of the largest gain (ties to the lowest index).
    fn best_addition(&self, taken: &[bool]) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for k in (0..self.blocks.len()).filter(|&k| !taken[k]) {
            let g = self.gain(k, 1.0);
            if best.is_none_or(|b| g > b.1) {
                best = Some((k, g));
            }
        }
        best
    }
}

/// Each candidate's rows are 6 x p, one p for all (what [`candidate_rows`] gives).
fn check_candidate_rows(rows: &[DMatrix<f64>]) -> Result<()> {
    let p = rows.first().map_or(0, |r| r.ncols());
    match rows.iter().position(|r| r.shape() != (6, p)) {
        Some(k) => Err(Error::Parameters {
            reason: format!(
                "candidate {k} has {} x {} rows, not 6 x {p} (six rows, as many columns as candidate 0)",
                rows[k].nrows(),
                rows[k].ncols()
            ),
        }),
        None => Ok(()),
    }
}

/// Chooses `n` of the candidates (rows of [`candidate_rows`]) by greedy
/// D-optimality and exchange.
///
/// # Errors
/// `n` of zero or more than the candidates; candidates' rows not all
/// 6 x p of one p.
pub fn d_optimal(rows: &[DMatrix<f64>], n: usize) -> Result<Design> {
    check_candidate_rows(rows)?;
    if n == 0 || n > rows.len() {
        return Err(Error::Option {
            option: "optimal".into(),
            reason: format!(
                "{n} poses out of {} reachable candidates: choose between 1 and {}",
                rows.len(),
                rows.len()
            ),
        });
    }
    let informative = Informative::new(rows);
    let mut state = DesignState::new(&informative);
    let mut chosen: Vec<usize> = Vec::with_capacity(n);
    let mut taken = vec![false; rows.len()];
    for _ in 0..n {
        let (k, _) = state.best_addition(&taken).expect("n <= candidates");
        state.apply(k, 1.0);
        taken[k] = true;
        chosen.push(k);
    }
    // exchange: remove the pose whose loss is smallest net of the best addition
    let mut swaps = 0;
    for _pass in 0..20 {
        let mut improved = false;
        for slot in chosen.iter_mut() {
            let out = *slot;
            let loss = state.gain(out, -1.0);
            let mut without = state.clone();
            without.apply(out, -1.0);
            taken[out] = false;
            let (k, gain) = without.best_addition(&taken).expect("a free candidate");
            // loss = log det(I - J M⁻¹ Jᵀ) ≤ 0: the criterion drops by -loss when `out` leaves
            if k != out && gain + loss > 1e-9 {
                without.apply(k, 1.0);
                state = without;
                taken[k] = true;
                *slot = k;
                swaps += 1;
                improved = true;
            } else {
                taken[out] = true;
            }
        }
        if !improved {
            break;
        }
    }
    Ok(Design {
        log_det: log_det(rows, &chosen),
        chosen,
        swaps,
    })
}

/// The relative distance below the best current gain within which a
/// stale bound is brought up to date before the best is chosen
/// ([`greedy_order`]): many times the rounding of a gain.
const NEAR_TIE: f64 = 1e-12;

/// A candidate's last computed gain in [`greedy_order`]'s max-heap: the
/// largest gain first, ties to the lowest index (a NaN gain as −∞).
#[derive(Clone, Copy)]
struct Bound {
    gain: f64,
    index: usize,
}

impl Bound {
    fn new(gain: f64, index: usize) -> Self {
        let gain = if gain.is_nan() {
            f64::NEG_INFINITY
        } else {
            gain
        };
        Bound { gain, index }
    }
}

impl Ord for Bound {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.gain
            .total_cmp(&other.gain)
            .then_with(|| other.index.cmp(&self.index))
    }
}

impl PartialOrd for Bound {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl PartialEq for Bound {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other).is_eq()
    }
}

impl Eq for Bound {}

/// Candidate `k`'s block brought through the steps it has missed, and its
/// gain now.
fn refreshed(state: &mut DesignState, steps: &[Step], done: &mut [usize], k: usize) -> Bound {
    for step in &steps[done[k]..] {
        state.update_block(k, step);
    }
    done[k] = steps.len();
    Bound::new(state.gain(k, 1.0), k)
}

/// The first `n` poses of the greedy D-optimal pass (no exchange): each
/// prefix is the greedy design of its size, for studies of error against
/// the number of poses.
///
/// Lazy: a candidate's gain only falls as poses are added (`log det` is
/// submodular), so its last computed gain bounds it. Each step brings up to
/// date the candidate of the largest bound (ties to the lowest index) until
/// that one's gain is current, and also every candidate whose bound is
/// within `NEAR_TIE` (1e-12, relative) of it (in floating point a gain may rise by a
/// rounding step); the best is then the greedy choice, as if every gain had
/// been recomputed. A candidate's block goes through the same steps in the
/// same order either way, so its gain is the same to the bit (the eager
/// pass, [`d_optimal`]'s, is tested against this). The bounds are kept in
/// a max-heap, so a step costs its block updates, not a scan of every
/// candidate per update.
///
/// # Errors
/// Candidates' rows not all 6 x p of one p.
pub fn greedy_order(rows: &[DMatrix<f64>], n: usize) -> Result<Vec<usize>> {
    check_candidate_rows(rows)?;
    Ok(greedy_order_of(&Informative::new(rows), n))
}

/// [`greedy_order`] of the working rows.
fn greedy_order_of(rows: &Informative, n: usize) -> Vec<usize> {
    let mut state = DesignState::new(rows);
    let mut steps: Vec<Step> = Vec::new();
    // the steps each block has been through
    let mut done = vec![0usize; rows.len()];
    // every free candidate once, by its last computed gain (its bound)
    let mut heap: BinaryHeap<Bound> = (0..rows.len())
        .map(|k| Bound::new(state.gain(k, 1.0), k))
        .collect();
    let mut near_ties: Vec<Bound> = Vec::new();
    let mut out = Vec::with_capacity(n.min(rows.len()));
    while out.len() < n.min(rows.len()) {
        let Some(best) = heap.pop() else { break };
        if done[best.index] < steps.len() {
            // the best bound is stale: bring it up to date and look again
            heap.push(refreshed(&mut state, &steps, &mut done, best.index));
            continue;
        }
        // the best is current; so must be every bound within rounding of
        // it (a block update can raise a computed gain by a rounding step)
        let near = best.gain - NEAR_TIE * best.gain.abs();
        near_ties.clear();
        while heap.peek().is_some_and(|b| b.gain >= near) {
            near_ties.extend(heap.pop());
        }
        let mut stale = false;
        for b in near_ties.drain(..) {
            heap.push(if done[b.index] < steps.len() {
                stale = true;
                refreshed(&mut state, &steps, &mut done, b.index)
            } else {
                b
            });
        }
        if stale {
            heap.push(best);
            continue;
        }
        steps.push(state.step(best.index, 1.0));
        out.push(best.index);
    }
    out
}

/// `plan --optimal N`: the chosen poses of the candidates, in selection order.
pub fn optimal_plan(
    model: &Model,
    candidates: &[TargetPose],
    n: usize,
    sigma: f64,
    reps: usize,
) -> Result<(Vec<TargetPose>, Design)> {
    if candidates.is_empty() {
        return Err(Error::Option {
            option: "candidates".into(),
            reason: "no candidate pose".into(),
        });
    }
    if model.setup.kind == crate::robot::MeasurementKind::Position {
        // the criterion weighs six rows per pose (a registered full pose)
        return Err(Error::Option {
            option: "optimal".into(),
            reason: format!(
                "the D-optimal design is of full-pose measurements; robot '{}' measures {} reflector position(s) per pose: use a grid plan",
                model.name,
                model.points.len()
            ),
        });
    }
    let rows = candidate_rows(model, candidates, sigma, reps)?;
    let design = d_optimal(&rows, n)?;
    Ok((
        design
            .chosen
            .iter()
            .map(|&k| candidates[k].clone())
            .collect(),
        design,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::random_matrix;

    #[test]
    fn the_incremental_criterion_matches_the_determinant_from_scratch() {
        // 30 candidates of 6 x 8 rows: greedy + exchange, log det checked by Cholesky
        let rows: Vec<DMatrix<f64>> = (0..30).map(|k| random_matrix(6, 8, 100 + k)).collect();
        let d = d_optimal(&rows, 5).unwrap();
        assert!((d.log_det - log_det(&rows, &d.chosen)).abs() < 1e-9);
        // the exchange leaves no single swap that improves it
        for slot in 0..5 {
            for k in 0..30 {
                if d.chosen.contains(&k) {
                    continue;
                }
                let mut alt = d.chosen.clone();
                alt[slot] = k;
                assert!(
                    log_det(&rows, &alt) <= d.log_det + 1e-7,
                    "swap {slot} -> {k}"
                );
            }
        }
        assert!(d_optimal(&rows, 0).is_err() && d_optimal(&rows, 31).is_err());
    }

    /// The lazy greedy pass chooses what the eager one (every gain
    /// recomputed at every step) chooses, on the paper robot's candidates
    /// and on random ones.
    /// A robot measured as 6-D poses has no reflectors to propagate the
    /// tracker noise through: its rows are finite (they were NaN, and every
    /// design of the built-in UR10 had log det -inf, the choice arbitrary),
    /// and the design beats the first candidates of the grid.
    #[test]
    fn a_robot_measured_as_poses_has_a_finite_design() {
        let model = crate::robot::builtin::load_robot("ur10").unwrap();
        let ik = NominalIk::for_model(&model);
        let cands: Vec<TargetPose> = tilted_candidates(&model, 20f64.to_radians(), 1)
            .into_iter()
            .filter(|c| ik.solve(&model, &c.pose, &c.id).is_ok())
            .collect();
        assert!(cands.len() > 60, "{} reachable candidates", cands.len());
        let rows = candidate_rows(&model, &cands, 0.010, 1).unwrap();
        assert!(rows.iter().all(|r| r.iter().all(|x| x.is_finite())));
        let d = d_optimal(&rows, 30).unwrap();
        let first: Vec<usize> = (0..30).collect();
        assert!(d.log_det.is_finite() && d.log_det > log_det(&rows, &first) + 1.0);
    }

    #[test]
    fn a_design_for_position_measurements_is_refused() {
        let mut model = crate::robot::builtin::load_robot("ur10").unwrap();
        model.setup.kind = crate::robot::MeasurementKind::Position;
        model.points = vec![Vector3::new(0.0, 0.0, 50.0)];
        let c = vec![TargetPose {
            id: "a".into(),
            pose: model.reference_pose(),
        }];
        let e = optimal_plan(&model, &c, 1, 0.01, 1)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("full-pose") && e.contains("1 reflector position"),
            "{e}"
        );
    }

    #[test]
    fn the_lazy_greedy_order_is_the_eager_one() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let cands = tilted_candidates(&model, 20f64.to_radians(), 1);
        let paper = candidate_rows(&model, &cands, 0.010, 1).unwrap();
        let random: Vec<DMatrix<f64>> = (0..60).map(|k| random_matrix(6, 20, 900 + k)).collect();
        for (rows, n) in [(&paper, 54), (&random, 40)] {
            let informative = Informative::new(rows);
            let mut eager = DesignState::new(&informative);
            let mut taken = vec![false; rows.len()];
            let mut want = Vec::new();
            for _ in 0..n {
                let (k, _) = eager.best_addition(&taken).unwrap();
                eager.apply(k, 1.0);
                taken[k] = true;
                want.push(k);
            }
            assert_eq!(greedy_order(rows, n).unwrap(), want);
        }
    }

    /// The columns left out as negligible change no choice: on the paper
    /// robot (84 of 174 columns below 1e-20) the greedy order over the
    /// informative columns is the order over all of them.
    #[test]
    fn negligible_columns_change_no_choice() {
        let model = crate::robot::builtin::load_robot("paper").unwrap();
        let cands = tilted_candidates(&model, 20f64.to_radians(), 1);
        let rows = candidate_rows(&model, &cands, 0.010, 1).unwrap();
        let (kept, all) = (Informative::new(&rows), Informative::above(&rows, -1.0));
        assert_eq!((kept.p, all.p), (90, model.n_parameters()));
        assert_eq!(greedy_order_of(&kept, 54), greedy_order_of(&all, 54));
    }

    #[test]
    fn candidates_of_other_shapes_are_refused_naming_the_candidate() {
        let mut rows: Vec<DMatrix<f64>> = (0..5).map(|k| random_matrix(6, 10, 40 + k)).collect();
        rows[3] = random_matrix(5, 10, 1);
        for e in [
            d_optimal(&rows, 2).unwrap_err(),
            greedy_order(&rows, 2).unwrap_err(),
        ] {
            assert!(e.to_string().contains("candidate 3 has 5 x 10 rows"), "{e}");
        }
        rows[3] = random_matrix(6, 9, 1);
        assert!(greedy_order(&rows, 2).is_err());
    }

    #[test]
    fn the_greedy_order_is_the_greedy_choice_by_determinants_from_scratch() {
        let rows: Vec<DMatrix<f64>> = (0..25).map(|k| random_matrix(6, 10, 300 + k)).collect();
        let order = greedy_order(&rows, 8).unwrap();
        let mut naive: Vec<usize> = Vec::new();
        for _ in 0..8 {
            let k = (0..rows.len())
                .filter(|k| !naive.contains(k))
                .max_by(|&a, &b| {
                    let with = |k: usize| {
                        let mut s = naive.clone();
                        s.push(k);
                        log_det(&rows, &s)
                    };
                    with(a).total_cmp(&with(b)).then(b.cmp(&a))
                })
                .unwrap();
            naive.push(k);
        }
        assert_eq!(order, naive);
    }

    #[test]
    fn d_optimal_beats_random_choices_of_the_same_size_on_the_paper_robot() {
        let m = crate::robot::builtin::load_robot("paper").unwrap();
        let cands = tilted_candidates(&m, 20f64.to_radians(), 1);
        assert!(cands.len() >= 200, "{}", cands.len());
        let rows = candidate_rows(&m, &cands, 0.010, 3).unwrap();
        let d = d_optimal(&rows, 18).unwrap();
        let mut rng = Rng::new(5);
        for _ in 0..10 {
            let mut pick: Vec<usize> = Vec::new();
            while pick.len() < 18 {
                let k = (rng.uniform() * cands.len() as f64) as usize % cands.len();
                if !pick.contains(&k) {
                    pick.push(k);
                }
            }
            assert!(log_det(&rows, &pick) < d.log_det);
        }
    }
}

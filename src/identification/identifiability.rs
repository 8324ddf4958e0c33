//! Which source errors the data can tell apart: structurally zero columns,
//! the numerical rank of the identification Jacobian `H`, and an irreducible
//! set chosen by column-pivoted QR with the joint offsets first.
//!
//! # The rank rule
//! Columns of `H` are scaled to unit norm (mm and rad columns become
//! commensurable). A column is structurally zero when its norm is below
//! [`ZERO_COLUMN_TOL`] times the largest column norm of its unit. The rank is
//! decided by the largest gap `σ_k / σ_{k+1}` in the singular values of the
//! scaled live columns, among the `k` with `σ_{k+1} / σ_1 <` [`RANK_FLOOR`];
//! when no gap exceeds [`MIN_GAP`] the matrix has full column rank. The
//! irreducible set is the first `rank` pivots of a QR with column pivoting on
//! the largest remaining norm, the offset columns forced first.

use nalgebra::DMatrix;

use crate::error::Result;
use crate::error_model::{identification_jacobian, PoseCommand};
use crate::kinematics::Geometry;
use crate::linalg::{col_piv_qr, singular_values, unit_columns_in_place};
use crate::robot::{Model, Unit};

/// A column below this fraction of the largest column of its unit is structurally zero.
pub const ZERO_COLUMN_TOL: f64 = 1e-9;
/// Singular values above this fraction of the largest are never cut.
pub const RANK_FLOOR: f64 = 1e-4;
/// A gap must be at least this large to cut the rank.
pub const MIN_GAP: f64 = 1e3;

/// The identifiability of the source errors from one set of poses.
#[derive(Debug, Clone)]
pub struct Identifiability {
    /// Canonical indices of the columns that are not structurally zero.
    pub live: Vec<usize>,
    /// Canonical indices of the structurally zero columns.
    pub zero: Vec<usize>,
    /// Singular values of the unit-scaled live columns, nonincreasing.
    pub singular_values: Vec<f64>,
    /// The numerical rank.
    pub rank: usize,
    /// `σ_rank / σ_{rank+1}` (infinite at full rank).
    pub gap: f64,
    /// The irreducible set: canonical indices, in pivot order.
    pub irreducible: Vec<usize>,
    /// |R_kk| / |R_11| of the pivots, in pivot order (how well each is determined).
    pub pivot_strength: Vec<f64>,
}

/// Columns of `h` that are structurally zero, by unit.
pub fn zero_columns(model: &Model, h: &DMatrix<f64>) -> Vec<bool> {
    let norms: Vec<f64> = (0..h.ncols()).map(|j| h.column(j).norm()).collect();
    let unit_max = |u: Unit| {
        (0..h.ncols())
            .filter(|&j| model.parameters[j].unit == u)
            .map(|j| norms[j])
            .fold(0.0, f64::max)
    };
    let (mm, rad) = (unit_max(Unit::Mm), unit_max(Unit::Rad));
    (0..h.ncols())
        .map(|j| {
            let scale = if model.parameters[j].unit == Unit::Mm {
                mm
            } else {
                rad
            };
            norms[j] <= ZERO_COLUMN_TOL * scale
        })
        .collect()
}

/// The rank by the singular-value gap rule of this module: `(rank, gap)`.
/// `rows` is the row count of the matrix: singular values below
/// `σ_1 · rows · ε` (LAPACK's rank tolerance) are rounding noise and are
/// clamped to that floor before the gaps are measured.
pub fn rank_by_gap(s: &[f64], rows: usize) -> (usize, f64) {
    if s.is_empty() || s[0] == 0.0 {
        return (0, f64::INFINITY);
    }
    let noise = s[0] * rows.max(s.len()) as f64 * f64::EPSILON;
    let mut best = (s.len(), f64::INFINITY, 0.0);
    for k in 1..s.len() {
        if s[k] / s[0] >= RANK_FLOOR || s[k - 1] <= noise {
            continue;
        }
        let gap = s[k - 1] / s[k].max(noise);
        if gap > best.2 {
            best = (k, gap, gap);
        }
    }
    if best.2 < MIN_GAP {
        (s.len(), f64::INFINITY)
    } else {
        (best.0, best.1)
    }
}

/// Analyses an identification Jacobian.
pub fn analyse(model: &Model, h: &DMatrix<f64>) -> Identifiability {
    analyse_start(model, h).finish(model)
}

/// The first half of [`analyse`]: the structurally zero columns and the
/// triangular factor of the unit-scaled live ones (the tall
/// factorisation, most of the work). [`Factored::finish`] is the rest.
pub struct Factored {
    live: Vec<usize>,
    zero: Vec<usize>,
    /// Rows of `H`.
    rows: usize,
    /// `R` of the scaled live columns (or those columns themselves, when
    /// they are not tall or not finite).
    small: DMatrix<f64>,
}

/// [`analyse`] up to the triangular factor ([`Factored`]).
pub fn analyse_start(model: &Model, h: &DMatrix<f64>) -> Factored {
    let zero_mask = zero_columns(model, h);
    let live: Vec<usize> = (0..h.ncols()).filter(|&j| !zero_mask[j]).collect();
    let zero: Vec<usize> = (0..h.ncols()).filter(|&j| zero_mask[j]).collect();
    let mut scaled = DMatrix::from_fn(h.nrows(), live.len(), |i, c| h[(i, live[c])]);
    unit_columns_in_place(&mut scaled);
    // Everything below depends on the scaled columns only through their
    // inner products, which the triangular factor R of `scaled = Q R` keeps:
    // the singular values and the pivoted QR are taken of R (live x live),
    // one tall factorisation instead of three. (The pivoted QR names the
    // same set on R as on the tall matrix because its ties, of unit-norm
    // columns, go to canonical order, not to rounding.)
    let small = if scaled.nrows() > scaled.ncols() && scaled.iter().all(|x| x.is_finite()) {
        crate::linalg::qr_r_of(scaled)
    } else {
        scaled
    };
    Factored {
        live,
        zero,
        rows: h.nrows(),
        small,
    }
}

impl Factored {
    /// The rest of [`analyse`]: the singular values and the rank, the
    /// pivoted QR that names the irreducible set.
    pub fn finish(self, model: &Model) -> Identifiability {
        let Factored {
            live,
            zero,
            rows,
            small,
        } = self;
        let sv = singular_values(&small);
        let (rank, gap) = rank_by_gap(&sv, rows);
        let offsets: Vec<usize> = (0..live.len())
            .filter(|&c| model.parameters[live[c]].is_offset())
            .collect();
        let qr = col_piv_qr(&small, &offsets, Some(rank));
        let irreducible: Vec<usize> = qr.perm[..rank].iter().map(|&c| live[c]).collect();
        let r0 = qr.r_diag.first().copied().unwrap_or(1.0);
        let pivot_strength = qr.r_diag.iter().map(|r| r / r0).collect();
        Identifiability {
            live,
            zero,
            singular_values: sv,
            rank,
            gap,
            irreducible,
            pivot_strength,
        }
    }
}

/// Builds `H` about the nominal robot at the given poses and analyses it.
pub fn analyse_poses(
    model: &Model,
    poses: &[PoseCommand],
) -> Result<(DMatrix<f64>, Identifiability)> {
    let geom = Geometry::nominal(model);
    let (h, _) = identification_jacobian(&geom, poses)?;
    let id = analyse(model, &h);
    Ok((h, id))
}

/// The count of irreducible parameters per limb (limb order of the model).
pub fn per_limb(model: &Model, id: &Identifiability) -> Vec<(String, usize)> {
    model
        .limbs
        .iter()
        .enumerate()
        .map(|(l, limb)| {
            (
                limb.name.clone(),
                id.irreducible
                    .iter()
                    .filter(|&&i| model.parameters[i].limb() == l)
                    .count(),
            )
        })
        .collect()
}

/// A robot's identifiability at its reference excitation
/// ([`crate::plan::excitation_poses`]), with the check of the analytic
/// error model there: what `kinecal model` reports.
#[derive(Debug, Clone)]
pub struct RobotIdentifiability {
    /// Poses of the excitation.
    pub poses: usize,
    /// Rows and columns of `H`.
    pub jacobian_shape: (usize, usize),
    /// The analysis of `H` at the excitation.
    pub identifiability: Identifiability,
    /// Irreducible parameters per limb, limb order.
    pub per_limb: Vec<(String, usize)>,
    /// Largest deviation of the analytic `B` from finite differences,
    /// relative to its column scale, and where it occurs.
    pub fd_max_rel_dev: (f64, String),
}

/// Analyses `model` at its reference excitation: `H`, rank, irreducible set
/// and the finite-difference check of the analytic error model.
pub fn analyse_robot(model: &Model) -> Result<RobotIdentifiability> {
    let poses = crate::plan::excitation_poses(model)?;
    let (h, id) = analyse_poses(model, &poses)?;
    let fd = crate::error_model::finite_difference_check(&Geometry::nominal(model), &poses)?;
    Ok(RobotIdentifiability {
        poses: poses.len(),
        jacobian_shape: (h.nrows(), h.ncols()),
        per_limb: per_limb(model, &id),
        identifiability: id,
        fd_max_rel_dev: fd,
    })
}

//! The analytic linear error model `δρ = B δχ` (Eqs. (1)–(17)) and the
//! identification Jacobian `H` (Eqs. (26)–(27)).
//!
//! # Equations
//! A source error `δζ` of the fixed transform `T_{k,k+1}` (left-multiplied,
//! expressed in frame k) moves every frame after it by the spatial twist
//! `Ad_{g_k} J_l(ζ_k) δζ` (Eq. (3); `J_l` is the left Jacobian of SE(3), the
//! identity about the nominal robot, so `B` stays exact about an actual robot).
//! An actuated joint's offset moves them by its unit twist `ξ_j δς_j` (Eq. (7)).
//!
//! For the platform of a hybrid robot, each limb gives
//! `δρ_P = Σ_passive ξ_j δq_j + Σ (its errors)`; taking the product with the
//! wrenches reciprocal to the limb's passive joints removes the unknown passive
//! motions (Eq. (11)): `W δρ_P = [wᵀ Σ(errors of its limb)]`, a 6x6 system
//! (the actuation wrench of each UPS limb, the three constraint wrenches of
//! the UP limb). The serial chain after the platform adds its own errors
//! (Eqs. (13)–(14)). The twist is then expressed at the point M and in `{R_w}`
//! (Eqs. (16)–(17)), and `dθ = log(R_a R_cᵀ)` gets its SO(3) Jacobian `J_l⁻¹`.

use nalgebra::{DMatrix, Matrix3, Matrix6, OMatrix, U6};

use crate::error::{Error, Result};
use crate::kinematics::{forward_kinematics, forward_kinematics_many, pose_error, Geometry, State};
use crate::robot::Model;
use crate::se3::{adjoint, hat3, left_jacobian_so3_inv, rotation_matrix, Pose, Twist};

/// A 6 x n matrix: one pose's rows of the error model.
pub type PoseJacobian = OMatrix<f64, U6, nalgebra::Dyn>;

/// `Ad_gᵀ w`: the wrench `w` (in `{R_0}`) expressed in the frame `g`, so
/// that `w · (Ad_g ξ) = (Ad_gᵀ w) · ξ` without forming the 6x6 adjoint.
fn wrench_in_frame(g: &Pose, w: &Twist) -> Twist {
    let f = w.fixed_rows::<3>(0).into_owned();
    let m = w.fixed_rows::<3>(3).into_owned();
    let rt = g.rotation.inverse();
    let fl = rt * f;
    let ml = rt * (m - g.translation.vector.cross(&f));
    Twist::new(fl.x, fl.y, fl.z, ml.x, ml.y, ml.z)
}

/// `map · (the tool's spatial error twist per unit of each source error)`
/// (6 x n) at state `s` (Eqs. (11)–(14)); `map` is the identity for the
/// spatial twists in `{R_0}`, or the map to `δρ` at M (Eq. (16)). With
/// `offsets_only`, only the offset columns are filled.
///
/// Before the platform each error reaches the tool through the wrenches of
/// its limb: `W δρ_P = [wᵀ Ad J_l δζ]` (Eq. (11)), so its column is
/// `Σ_r (map W⁻¹)_{:,r} (J_lᵀ Ad_gᵀ w_r)ᵀ e_c`, the wrench taken into the
/// error's frame instead of the error twist into `{R_0}`; after the
/// platform, the column is `map Ad_g J_l e_c` directly.
fn error_rows(
    geom: &Geometry,
    s: &State,
    map: &Matrix6<f64>,
    offsets_only: bool,
) -> Result<PoseJacobian> {
    let mut out = PoseJacobian::zeros(geom.model.n_parameters());
    error_columns(geom, s, map, offsets_only, &mut out)?;
    Ok(out)
}

/// Where [`error_columns`] puts the parts of `B`'s columns (a parameter may
/// receive several parts).
trait ColumnSink {
    /// Adds `v` to the column of parameter `i`.
    fn column(&mut self, i: usize, v: &Twist);
    /// Adds `block` to the six columns from parameter `start` on (a fixed
    /// transform's `δζ`).
    fn block(&mut self, start: usize, block: &Matrix6<f64>);
}

impl ColumnSink for PoseJacobian {
    fn column(&mut self, i: usize, v: &Twist) {
        let mut c = self.column_mut(i);
        c += v;
    }
    fn block(&mut self, start: usize, block: &Matrix6<f64>) {
        let mut b = self.fixed_view_mut::<6, 6>(0, start);
        b += block;
    }
}

/// Gives the offset columns of `B` to `add(command, column)`.
struct CommandSink<'a, F: FnMut(usize, &Twist)> {
    model: &'a Model,
    add: &'a mut F,
}

impl<F: FnMut(usize, &Twist)> ColumnSink for CommandSink<'_, F> {
    fn column(&mut self, i: usize, v: &Twist) {
        let model = self.model;
        let c = model
            .actuated
            .iter()
            .position(|&(l, j)| model.offset_index(l, j) == Some(i));
        if let Some(c) = c {
            (self.add)(c, v);
        }
    }
    /// A fixed transform's `δζ` columns are no command's.
    fn block(&mut self, _start: usize, _block: &Matrix6<f64>) {}
}

/// The columns of [`error_rows`], each added into `sink` (an offset's
/// column alone, the six columns of a fixed transform's `δζ` as a block),
/// without allocating.
fn error_columns(
    geom: &Geometry,
    s: &State,
    map: &Matrix6<f64>,
    offsets_only: bool,
    sink: &mut impl ColumnSink,
) -> Result<()> {
    let model = geom.model;
    let main = model.main;
    let main_len = model.limbs[main].joints.len();
    let after = match model.platform {
        None => 0,
        Some(p) => {
            let (wrench_limbs, w) = crate::robot::platform_wrench_matrix(model, &s.twists)?;
            let inv = w.try_inverse().ok_or_else(|| Error::Closure {
                reason: "the platform is not fixed here (singular wrench matrix)".into(),
            })?;
            let m1 = map * inv;
            for (l, limb) in model.limbs.iter().enumerate() {
                let len = limb.joints.len();
                let (nt, nj) = if l == main {
                    (p.joint, p.joint)
                } else {
                    (len + 1, len)
                };
                // the limb's wrenches (rows of W) and their columns of map W⁻¹
                let (mut rows, mut n_rows) = ([(Twist::zeros(), Twist::zeros()); 6], 0);
                for r in (0..6).filter(|&r| wrench_limbs[r] == l) {
                    rows[n_rows] = (w.row(r).transpose(), m1.column(r).into_owned());
                    n_rows += 1;
                }
                let rows = &rows[..n_rows];
                if !offsets_only {
                    for k in 0..nt {
                        let (g, jl) = (&s.frames[l][k], &geom.left_jacobians[l][k]);
                        // Σ_r (map W⁻¹)_{:,r} (J_lᵀ Ad_gᵀ w_r)ᵀ
                        let mut block = Matrix6::zeros();
                        for (wr, col_r) in rows {
                            let row = jl.tr_mul(&wrench_in_frame(g, wr));
                            block.ger(1.0, col_r, &row, 1.0);
                        }
                        sink.block(model.structural_index(l, k), &block);
                    }
                }
                for j in 0..nj {
                    if let Some(i) = model.offset_index(l, j) {
                        for (wr, col_r) in rows {
                            sink.column(i, &(col_r * wr.dot(&s.twists[l][j])));
                        }
                    }
                }
            }
            p.joint
        }
    };
    if !offsets_only {
        for k in after..main_len + 1 {
            let block: Matrix6<f64> =
                map * adjoint(&s.frames[main][k]) * geom.left_jacobians[main][k];
            sink.block(model.structural_index(main, k), &block);
        }
    }
    for j in after..main_len {
        if let Some(i) = model.offset_index(main, j) {
            sink.column(i, &(map * s.twists[main][j]));
        }
    }
    Ok(())
}

/// The spatial error twist of the tool frame (`{R_0}`, 6 x n) per unit of
/// each source error, at state `s` (Eq. (14) before Eq. (16)).
/// With `offsets_only`, only the offset columns are filled (the rest stay zero).
pub fn tool_error_twists(geom: &Geometry, s: &State, offsets_only: bool) -> Result<PoseJacobian> {
    error_rows(geom, s, &Matrix6::identity(), offsets_only)
}

/// `B` (6 x n): the derivative of the measurement frame's pose error
/// `δρ = (dr; dθ)` against `reference` (`{R_w}`) with respect to every source
/// error, about the actual robot `geom` at state `s` (Eqs. (14)–(17)).
/// Rows: dr_x, dr_y, dr_z (mm), dθ_x, dθ_y, dθ_z (rad); columns canonical.
pub fn pose_error_jacobian(geom: &Geometry, s: &State, reference: &Pose) -> Result<PoseJacobian> {
    error_rows(geom, s, &measurement_map(geom.model, s, reference), false)
}

/// `H` (6N x n, Eq. (27)) of solved states, each pose's `B` taken about its
/// own predicted pose (`reference` = the state's measurement frame, as an
/// identification linearises) and its six rows multiplied by `rows[k]`
/// where given (the whitening; none past the end of `rows`).
///
/// The same numbers, to the bit, as stacking [`pose_error_jacobian`]'s
/// blocks ([`stack_blocks`]) each multiplied by its matrix: every pose adds
/// its columns straight into its six rows of `H`, in parallel, so no block
/// is allocated, zeroed or copied.
///
/// # Errors
/// As [`pose_error_jacobian`] (a singular wrench matrix).
pub fn stacked_error_jacobian(
    geom: &Geometry,
    states: &[State],
    rows: &[Matrix6<f64>],
) -> Result<DMatrix<f64>> {
    use rayon::prelude::*;
    let n = geom.model.n_parameters();
    let m = 6 * states.len();
    let mut h = DMatrix::zeros(m, n);
    let shared = SharedColumns {
        data: h.as_mut_ptr(),
    };
    states.par_iter().enumerate().try_for_each(|(k, s)| {
        let map = measurement_map(geom.model, s, &s.measurement);
        // SAFETY: `h` (m x n, column-major) outlives the loop, and pose k
        // reaches only its own rows 6k..6k+6 (below m) of the n columns
        // through this sink: no two poses touch the same number, and
        // nothing else reads `h` meanwhile.
        let mut sink = unsafe { shared.pose_rows(6 * k, m, n) };
        error_columns(geom, s, &map, false, &mut sink)?;
        if let Some(w) = rows.get(k) {
            sink.times(w.as_slice().try_into().expect("a 6 x 6 matrix"));
        }
        Ok(())
    })?;
    Ok(h)
}

/// The storage of a column-major matrix that [`stacked_error_jacobian`]'s
/// poses write into at once, each its own rows.
struct SharedColumns {
    data: *mut f64,
}

// SAFETY: the poses sharing it write disjoint numbers ([`PoseRows`]).
unsafe impl Sync for SharedColumns {}

impl SharedColumns {
    /// The six rows from `first` of the `n` columns of `stride` rows.
    ///
    /// # Safety
    /// `first + 6 <= stride`, the storage holds `stride * n` numbers, and no
    /// other reference reaches these rows while the sink lives.
    unsafe fn pose_rows(&self, first: usize, stride: usize, n: usize) -> PoseRows {
        debug_assert!(first + 6 <= stride);
        PoseRows {
            // SAFETY: within the storage (first < stride <= stride * n)
            first: unsafe { self.data.add(first) },
            stride,
            n,
        }
    }
}

/// One pose's six rows of a stacked `H`: the six numbers from `first` of
/// each of `n` columns, `stride` apart.
struct PoseRows {
    first: *mut f64,
    stride: usize,
    n: usize,
}

impl PoseRows {
    /// The six numbers of column `c`.
    fn six(&mut self, c: usize) -> &mut [f64; 6] {
        assert!(c < self.n, "column {c} of {}", self.n);
        // SAFETY: column c < n of the storage ([`SharedColumns::pose_rows`]),
        // six numbers this pose alone reaches
        unsafe { &mut *self.first.add(c * self.stride).cast::<[f64; 6]>() }
    }

    /// Each column's six numbers `x ← W x`, `w` column-major (the
    /// arithmetic of the whitening's kernel,
    /// [`crate::linalg::kernels::six_by_six_times`]).
    fn times(&mut self, w: &[f64; 36]) {
        for c in 0..self.n {
            let x = self.six(c);
            *x = crate::linalg::kernels::six_times(w, x);
        }
    }
}

impl ColumnSink for PoseRows {
    fn column(&mut self, i: usize, v: &Twist) {
        for (x, a) in self.six(i).iter_mut().zip(v.iter()) {
            *x += a;
        }
    }
    fn block(&mut self, start: usize, block: &Matrix6<f64>) {
        for (c, col) in block.column_iter().enumerate() {
            self.column(start + c, &col.into_owned());
        }
    }
}

/// The map from a spatial twist of `{R_0}` to `δρ` at M in `{R_w}` (Eqs. (16)–(17)).
fn measurement_map(model: &Model, s: &State, reference: &Pose) -> Matrix6<f64> {
    let r_w0 = rotation_matrix(&model.base_in_world);
    let p_m = s.measurement_in_base(model).translation.vector;
    let phi = crate::kinematics::pose_error(&s.measurement, reference)
        .fixed_rows::<3>(3)
        .into_owned();
    let jinv = left_jacobian_so3_inv(&phi) * r_w0;
    // v_M = v - p_M × ω  (point velocity at M), then rotate into {R_w}
    let pos = r_w0 * Matrix3::identity();
    let pos_w = -r_w0 * hat3(&p_m);
    let mut map = Matrix6::zeros();
    map.fixed_view_mut::<3, 3>(0, 0).copy_from(&pos);
    map.fixed_view_mut::<3, 3>(0, 3).copy_from(&pos_w);
    map.fixed_view_mut::<3, 3>(3, 3).copy_from(&jinv);
    map
}

/// The command Jacobian `J` (6 x m): `δρ` per unit of each command (the offset
/// columns of `B`, since `q = command + offset`; Eq. (37)).
pub fn command_jacobian(
    geom: &Geometry,
    s: &State,
    reference: &Pose,
) -> Result<nalgebra::DMatrix<f64>> {
    let model = geom.model;
    let mut j = DMatrix::zeros(6, model.n_commands());
    command_columns(geom, s, reference, &mut |c, v| {
        let mut col = j.column_mut(c);
        col += v;
    })?;
    Ok(j)
}

/// [`command_jacobian`] of a robot with six commands, on the stack (the
/// compensator's inner loop allocates nothing).
///
/// # Errors
/// As [`command_jacobian`], and when the robot does not have six commands.
pub fn command_jacobian6(geom: &Geometry, s: &State, reference: &Pose) -> Result<Matrix6<f64>> {
    if geom.model.n_commands() != 6 {
        return Err(Error::Parameters {
            reason: format!("{} commands, not 6", geom.model.n_commands()),
        });
    }
    let mut j = Matrix6::zeros();
    command_columns(geom, s, reference, &mut |c, v| {
        let mut col = j.column_mut(c);
        col += v;
    })?;
    Ok(j)
}

/// The offset columns of `B`, each given to `add(command, column)`.
fn command_columns(
    geom: &Geometry,
    s: &State,
    reference: &Pose,
    add: &mut impl FnMut(usize, &Twist),
) -> Result<()> {
    let model = geom.model;
    let map = measurement_map(model, s, reference);
    error_columns(geom, s, &map, true, &mut CommandSink { model, add })
}

/// One pose of an identification data set: the commands sent and the pose they
/// were meant to reach (`{R_w}`).
#[derive(Debug, Clone)]
pub struct PoseCommand {
    /// The commands sent, one per actuated joint in command order (mm, rad).
    pub commands: Vec<f64>,
    /// The pose of `{R_m}` in `{R_w}` the commands were meant to reach.
    pub reference: Pose,
}

/// One evaluated pose of [`pose_rows`]: its state, `B` about it, and the
/// pose error against its reference.
pub struct PoseRow {
    /// The forward kinematics at the pose's commands (loop closure solved).
    pub state: State,
    /// `B` (6 x n) of `δρ = B δχ` at this pose about its reference, Eq. (16).
    pub b: PoseJacobian,
    /// The pose error `δρ = (dr; dθ)` of `{R_m}` against the reference, in `{R_w}` (mm, rad).
    pub error: Twist,
}

/// Forward kinematics, `B` and the pose error at each of `commands` (in
/// parallel), against `references[k]`, or against the pose itself when
/// `references` is None (then `J_l⁻¹ = I` and the error is zero).
pub fn pose_rows(
    geom: &Geometry,
    commands: &[&[f64]],
    references: Option<&[Pose]>,
) -> Result<Vec<PoseRow>> {
    pose_rows_from(geom, commands, references, None)
}

/// [`pose_rows`] with each pose's closure warm-started from its state in
/// `warm` (e.g. the previous iteration of an identification), when given.
pub fn pose_rows_from(
    geom: &Geometry,
    commands: &[&[f64]],
    references: Option<&[Pose]>,
    warm: Option<&[State]>,
) -> Result<Vec<PoseRow>> {
    use rayon::prelude::*;
    let states = match warm {
        Some(w) => crate::kinematics::forward_kinematics_from_states(geom, commands, w)?,
        None => forward_kinematics_many(geom, commands)?,
    };
    states
        .into_par_iter()
        .enumerate()
        .map(|(k, s)| {
            let reference = references.map_or(s.measurement, |r| r[k]);
            let b = pose_error_jacobian(geom, &s, &reference)?;
            let error = pose_error(&s.measurement, &reference);
            Ok(PoseRow { state: s, b, error })
        })
        .collect()
}

/// The poses the nominal model (or any `geom`) reaches at named commands,
/// as [`PoseCommand`]s about themselves: what `H` at given commands needs.
///
/// # Errors
/// [`Error::Unreachable`] naming the pose whose commands do not close.
pub fn pose_commands(
    geom: &Geometry,
    rows: &[crate::kinematics::CommandRow],
) -> Result<Vec<PoseCommand>> {
    rows.iter()
        .map(|r| {
            let s =
                forward_kinematics(geom, &r.commands, None).map_err(|e| Error::Unreachable {
                    pose: r.id.clone(),
                    reason: e.to_string(),
                })?;
            Ok(PoseCommand {
                commands: r.commands.clone(),
                reference: s.measurement,
            })
        })
        .collect()
}

/// Stacks the rows of [`pose_rows`] into `H` (6N x n, Eq. (27)).
pub fn stack(rows: &[PoseRow], n: usize) -> DMatrix<f64> {
    stack_blocks(rows.iter().map(|r| &r.b), rows.len(), n)
}

/// `count` blocks `B` (6 x n each) stacked into one 6·count x n matrix, in
/// one pass down its columns (each block's column is six contiguous
/// numbers there as in the block): no zero-filled matrix written twice.
pub fn stack_blocks<'b>(
    blocks: impl Iterator<Item = &'b PoseJacobian> + Clone,
    count: usize,
    n: usize,
) -> DMatrix<f64> {
    let mut data = Vec::with_capacity(6 * count * n);
    for c in 0..n {
        for b in blocks.clone() {
            data.extend_from_slice(b.column(c).as_slice());
        }
    }
    assert_eq!(data.len(), 6 * count * n, "blocks of 6 x {n}");
    DMatrix::from_vec(6 * count, n, data)
}

/// The identification Jacobian `H` (6N x n, Eq. (27)) about `geom`, with the
/// model's predicted pose errors `δρ_model` (6N) of the same poses.
pub fn identification_jacobian(
    geom: &Geometry,
    poses: &[PoseCommand],
) -> Result<(DMatrix<f64>, Vec<f64>)> {
    let commands: Vec<&[f64]> = poses.iter().map(|p| p.commands.as_slice()).collect();
    let references: Vec<Pose> = poses.iter().map(|p| p.reference).collect();
    let rows = pose_rows(geom, &commands, Some(&references))?;
    let pred = rows.iter().flat_map(|r| r.error.iter().copied()).collect();
    Ok((stack(&rows, geom.model.n_parameters()), pred))
}

/// Central finite differences of the nonlinear pose error with respect to
/// every source error (Richardson-extrapolated, O(h⁴)): the independent
/// check of [`pose_error_jacobian`]. Steps: 0.1 mm and 1 mrad, large enough
/// that the closure's rounding noise (about 1e-12 mm) stays below 1e-10.
pub fn finite_difference_jacobian(
    geom: &Geometry,
    s: &State,
    commands: &[f64],
    reference: &Pose,
) -> Result<PoseJacobian> {
    let model = geom.model;
    let n = model.n_parameters();
    let mut fd = PoseJacobian::zeros(n);
    for j in 0..n {
        let h = if model.parameters[j].unit == crate::robot::Unit::Mm {
            1e-1
        } else {
            1e-3
        };
        let central = |h: f64| -> Result<Twist> {
            let mut e = geom.errors.clone();
            e[j] += h;
            let sp = forward_kinematics(&Geometry::new(model, &e)?, commands, Some(s))?;
            e[j] -= 2.0 * h;
            let sm = forward_kinematics(&Geometry::new(model, &e)?, commands, Some(s))?;
            Ok(
                (pose_error(&sp.measurement, reference) - pose_error(&sm.measurement, reference))
                    / (2.0 * h),
            )
        };
        let d = (central(h / 2.0)? * 4.0 - central(h)?) / 3.0;
        fd.column_mut(j).copy_from(&d);
    }
    Ok(fd)
}

/// The largest deviation of `B` from its finite differences over `poses`,
/// relative to each column's scale: its norm, or for a structurally zero
/// column (zero on the nominal robot, or below 1e-5 of the largest column of
/// its unit, where the differences' own noise is already 1e-6 of it) the
/// largest column norm of the same unit. Returns `(deviation, where)`.
pub fn finite_difference_check(geom: &Geometry, poses: &[PoseCommand]) -> Result<(f64, String)> {
    use crate::robot::Unit;
    let model = geom.model;
    let nominal = Geometry::nominal(model);
    let n = model.n_parameters();
    let mut worst = (0.0, String::new());
    for (k, p) in poses.iter().enumerate() {
        let s = forward_kinematics(geom, &p.commands, None)?;
        let b = pose_error_jacobian(geom, &s, &p.reference)?;
        let s0 = forward_kinematics(&nominal, &p.commands, None)?;
        let b0 = pose_error_jacobian(&nominal, &s0, &p.reference)?;
        let fd = finite_difference_jacobian(geom, &s, &p.commands, &p.reference)?;
        let unit_max = |u: Unit| {
            (0..n)
                .filter(|&j| model.parameters[j].unit == u)
                .map(|j| b.column(j).norm())
                .fold(0.0, f64::max)
        };
        let (mm, rad) = (unit_max(Unit::Mm), unit_max(Unit::Rad));
        for j in 0..n {
            let norm = b.column(j).norm();
            let same_unit = if model.parameters[j].unit == Unit::Mm {
                mm
            } else {
                rad
            };
            let structural_zero = b0.column(j).norm() < 1e-6 * same_unit || norm < 1e-5 * same_unit;
            let scale = if structural_zero { same_unit } else { norm };
            let dev = (b.column(j) - fd.column(j)).amax() / scale;
            if dev > worst.0 {
                worst = (
                    dev,
                    format!("pose {k}, column {}", model.parameters[j].name),
                );
            }
        }
    }
    Ok(worst)
}

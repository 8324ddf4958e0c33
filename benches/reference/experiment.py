#!/usr/bin/env python3
"""Reference implementation of `kinecal experiment` in plain NumPy/SciPy.

What it computes
----------------
The paper's experiment on the virtual robot (Zhao et al. 2018, Section 5;
kinecal's `src/study/experiment.rs`), on the paper robot exactly as kinecal
builds it: the 3UPS&UP parallel mechanism with its 3-DOF wrist, geometry read
from `robots/paper.toml` (the frames of docs/paper-robot.md).

1. Model. Every limb is the chain `T01 J1(q1) T12 ... T56 J6(q6) T67`; the
   actual robot has `T = exp(dzeta^) T_nominal` on every fixed transform
   (dzeta = (dx, dy, dz, da, db, dg), left-multiplied) and
   `q = command + offset` on the six actuated joints: the 174 source errors
   of docs/paper-robot.md, in kinecal's canonical order. Forward kinematics
   solves the 18 passive joints (U and S joints of the three UPS legs, U joint
   and slider of the UP limb) from the loop closure of the three legs on the
   platform by Newton, with the spatial twists of the passive joints as the
   closure Jacobian (kinecal: `kinematics::forward_kinematics`). Everything
   is batched over poses (and over finite-difference perturbations).
2. Truth. Source errors drawn from zero-mean Gaussians: leg offsets 0.5 mm,
   wrist offsets 2 mrad, structural translations 0.15 mm, rotations 1.8 mrad
   (`TruthSigmas::default`), from NumPy's generator with `--truth-seed`.
3. Plans. 108 identification poses (6 x 6 grid of side 500 mm on the layers
   z = 60, 0, -60) and 72 verification poses (z = +30, -30), all at the
   reference orientation; nominal commands by the closed-form inverse
   kinematics of docs/paper-robot.md (checked here against forward
   kinematics).
4. Measurement. Each pose visited 3 times; each visit adds joint noise
   (legs 1.4e-3 mm, wrist 1.4e-5 rad, 1 sigma) to the commands, runs the
   truth robot, and the tracker sees the three reflectors M1..M3 with
   0.010 mm isotropic noise; the points are registered to a full pose
   (Kabsch) and the visits averaged (mean position, Karcher mean rotation)
   (`study::simulation`, `measurement::register`, `average_poses`).
5. Identifiable subset. The Jacobian of the pose error over all 174 source
   errors, by central finite differences of the nonlinear model about the
   nominal robot at the 108 poses; structurally zero columns dropped; the rank
   by kinecal's rule (unit-scaled columns, largest singular-value gap among
   those below 1e-4 of sigma_1); the subset = the first `rank` pivots of a
   column-pivoted QR with the six joint offsets forced first
   (`identification::identifiability`). Fixed for all loops, like kinecal's
   `Reference`.
6. Identification. Weighted nonlinear least squares on the subset: rows of
   each pose whitened by the covariance the tracker noise gives the
   registered pose (`registration_covariance`), Gauss-Newton with a
   finite-difference Jacobian of the residual of the nonlinear model
   (re-linearised every step, step halving if the cost rises, stop when a
   step gains < 1e-6 of the cost). kinecal's default `lm` uses the analytic
   error model B with Levenberg-Marquardt instead; the minimum sought is the
   same. Each loop starts from the previous estimate.
7. Compensation. Newton on the identified model from the closed-form
   nominal commands (command Jacobian by central differences) until the
   predicted pose error is below 1e-6 mm / 1e-9 rad
   (`compensation::CompensationMethod::Iterated`), for the 108
   identification poses (the next loop's commands) and the 72 verification
   poses.
8. Verification. The truth robot at the compensated verification commands
   (noise-free, like kinecal's Table 6) against the targets: max and mean
   position (mm) and orientation (deg) error, before calibration (nominal
   commands) and after every loop.

Random numbers are NumPy's, not kinecal's xoshiro256**, so the figures agree
with kinecal's in kind (millimetres before, about 0.01 mm after), not digit
for digit. Needs only numpy and scipy (and Python >= 3.11 for tomllib).

    python3 benches/reference/experiment.py [--truth-seed 5] [--seed 1] [--loops 3]

prints the figures and the CPU time (time.process_time()) it took.
"""
import os

# single-threaded BLAS/LAPACK before numpy loads (the CPU time is then one core's)
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import math
import sys
import time
import tomllib

import numpy as np
import scipy.linalg as sla

HERE = os.path.dirname(os.path.abspath(__file__))
ROBOT_FILE = os.path.join(HERE, "..", "..", "robots", "paper.toml")

# ---------------------------------------------------------------- SE(3), batched
# Poses are 4x4 homogeneous matrices; twists (v; w), translation first.


def hat(w):
    z = np.zeros(w.shape[:-1] + (3, 3))
    z[..., 0, 1], z[..., 0, 2] = -w[..., 2], w[..., 1]
    z[..., 1, 0], z[..., 1, 2] = w[..., 2], -w[..., 0]
    z[..., 2, 0], z[..., 2, 1] = -w[..., 1], w[..., 0]
    return z


def _so3_coeffs(w):
    """A = sin t / t, B = (1 - cos t) / t^2, C = (t - sin t) / t^3 (series near 0)."""
    t2 = np.sum(w * w, axis=-1)
    t = np.sqrt(t2)
    small = t < 1e-4
    ts = np.where(small, 1.0, t)
    A = np.where(small, 1 - t2 / 6, np.sin(ts) / ts)
    B = np.where(small, 0.5 - t2 / 24, (1 - np.cos(ts)) / ts**2)
    C = np.where(small, 1 / 6 - t2 / 120, (ts - np.sin(ts)) / ts**3)
    return A[..., None, None], B[..., None, None], C[..., None, None]


def exp_so3(w):
    A, B, _ = _so3_coeffs(w)
    K = hat(w)
    return np.eye(3) + A * K + B * (K @ K)


def exp_se3(xi):
    v, w = xi[..., :3], xi[..., 3:]
    A, B, C = _so3_coeffs(w)
    K = hat(w)
    KK = K @ K
    T = np.zeros(xi.shape[:-1] + (4, 4))
    T[..., :3, :3] = np.eye(3) + A * K + B * KK
    T[..., :3, 3] = ((np.eye(3) + B * K + C * KK) @ v[..., None])[..., 0]
    T[..., 3, 3] = 1.0
    return T


def log_so3(R):
    """Rotation vector of R (angles well below pi, as everywhere here)."""
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) * 0.5, -1, 1)
    s = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                  R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    sin = 0.5 * np.linalg.norm(s, axis=-1)
    t = np.arctan2(sin, c)
    if np.any(t > math.pi - 1e-3):
        raise ValueError("rotation too close to pi for this log")
    small = t < 1e-6
    f = np.where(small, 0.5 * (1 + t * t / 6), t / (2 * np.where(small, 1.0, sin)))
    return f[..., None] * s


def log_se3(T):
    w = log_so3(T[..., :3, :3])
    t2 = np.sum(w * w, axis=-1)
    t = np.sqrt(t2)
    small = t < 1e-4
    ts = np.where(small, 1.0, t)
    # J_l^{-1} = I - K/2 + D K^2, D = (1 - t sin t / (2 (1 - cos t))) / t^2
    D = np.where(small, 1 / 12 + t2 / 720,
                 (1 - ts * np.sin(ts) / (2 * (1 - np.cos(ts)))) / ts**2)
    K = hat(w)
    Jinv = np.eye(3) - 0.5 * K + D[..., None, None] * (K @ K)
    v = (Jinv @ T[..., :3, 3, None])[..., 0]
    return np.concatenate([v, w], axis=-1)


def inv_pose(T):
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -(Rt @ T[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def pose_error(actual, reference):
    """delta rho = (dr; dtheta): position difference and log(R_a R_r^T), in {R_w}."""
    dr = actual[..., :3, 3] - reference[..., :3, 3]
    dth = log_so3(actual[..., :3, :3] @ np.swapaxes(reference[..., :3, :3], -1, -2))
    return np.concatenate([dr, dth], axis=-1)


def rot_z(q):
    c, s = np.cos(q), np.sin(q)
    T = np.zeros(np.shape(q) + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 1, 0], T[..., 1, 1] = c, -s, s, c
    T[..., 2, 2] = T[..., 3, 3] = 1.0
    return T


def trans_z(q):
    T = np.zeros(np.shape(q) + (4, 4))
    T[..., 0, 0] = T[..., 1, 1] = T[..., 2, 2] = T[..., 3, 3] = 1.0
    T[..., 2, 3] = q
    return T


# ---------------------------------------------------------------- the robot


def frame(desc):
    x, z = np.array(desc["x"], float), np.array(desc["z"], float)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    T[:3, 3] = desc["origin"]
    return T


class Robot:
    """The paper robot from robots/paper.toml: nominal transforms, joints,
    parameter layout (kinecal's canonical order), platform attachments."""

    def __init__(self, path):
        with open(path, "rb") as f:
            d = tomllib.load(f)
        self.base = frame(d["base_in_world"])
        self.in_tool = frame(d["measurement"]["in_tool"])  # {R_m} in {R_t}
        self.points = np.array(d["measurement"]["points"], float)
        self.limbs = []
        for ld in d["limbs"]:
            joints, transforms, prev = [], [], np.eye(4)
            for jd in ld["joints"]:
                rev = jd["kind"] == "revolute"
                k = math.pi / 180 if rev else 1.0
                F = frame(jd["frame"])
                transforms.append(inv_pose(prev) @ F)
                home = jd["home"] * k
                joints.append(dict(name=jd["name"], rev=rev, act=jd["actuated"], home=home,
                                   lim=(jd["limits"][0] * k, jd["limits"][1] * k)))
                prev = F @ (rot_z(home) if rev else trans_z(home))
            transforms.append(inv_pose(prev) @ frame(ld["end"]))
            self.limbs.append(dict(name=ld["name"], joints=joints, T=transforms,
                                   closes=ld.get("closes_on_platform", False)))
        names = [l["name"] for l in self.limbs]
        self.main = names.index(d["platform"]["limb"])
        self.pj = [j["name"] for j in self.limbs[self.main]["joints"]].index(
            d["platform"]["after_joint"]) + 1  # joints before the platform frame
        # parameters: offsets of actuated joints, then 6 per transform per limb
        self.names, self.is_mm = [], []
        self.act, self.pas = [], []
        self.off_index = {}
        for li, l in enumerate(self.limbs):
            for ji, j in enumerate(l["joints"]):
                (self.act if j["act"] else self.pas).append((li, ji))
        for li, ji in self.act:
            j = self.limbs[li]["joints"][ji]
            self.off_index[(li, ji)] = len(self.names)
            self.names.append(f"{self.limbs[li]['name']}.off_{j['name']}")
            self.is_mm.append(not j["rev"])
        self.struct = []  # start index of T_{k,k+1} of each limb
        for l in self.limbs:
            starts = []
            for k in range(len(l["T"])):
                starts.append(len(self.names))
                for ci, c in enumerate(("dx", "dy", "dz", "da", "db", "dg")):
                    self.names.append(f"{l['name']}.T{k}{k + 1}.{c}")
                    self.is_mm.append(ci < 3)
            self.struct.append(starts)
        self.is_mm = np.array(self.is_mm)
        self.n = len(self.names)
        self.closing = [li for li, l in enumerate(self.limbs) if l["closes"]]
        # attachment of each closing limb: its end in the platform frame at home
        home = [np.array([j["home"] for j in l["joints"]]) for l in self.limbs]
        P = self._chain_nominal(self.main, home[self.main], self.pj)
        self.attach = {li: inv_pose(P) @ self._chain_nominal(li, home[li], None)
                       for li in self.closing}
        self.home_passive = np.array([self.limbs[l]["joints"][j]["home"] for l, j in self.pas])

    def _chain_nominal(self, li, q, upto):
        l = self.limbs[li]
        g = np.eye(4)
        n = len(l["joints"]) if upto is None else upto
        for j in range(n):
            jt = l["joints"][j]
            g = g @ l["T"][j] @ (rot_z(q[j]) if jt["rev"] else trans_z(q[j]))
        return g @ l["T"][n] if upto is None else g

    def transforms(self, P):
        """Actual transforms exp(dzeta^) T_nominal for parameter rows P (B, n)."""
        return [[exp_se3(P[:, s:s + 6]) @ T for s, T in zip(starts, l["T"])]
                for starts, l in zip(self.struct, self.limbs)]


class ClosureError(RuntimeError):
    pass


def _state(robot, Ts, q):
    """Chains of every limb at joint values q[l][j] (B,): ends, platform, passive twists."""
    ends, twists, platform = {}, {}, None
    for li, l in enumerate(robot.limbs):
        g = None
        for j, jt in enumerate(l["joints"]):
            a = Ts[li][j] if g is None else g @ Ts[li][j]
            if not jt["act"]:
                z, p = a[..., :3, 2], a[..., :3, 3]
                twists[(li, j)] = (np.concatenate([np.cross(p, z), z], -1) if jt["rev"]
                                   else np.concatenate([z, np.zeros_like(z)], -1))
            g = a @ (rot_z(q[li][j]) if jt["rev"] else trans_z(q[li][j]))
            if li == robot.main and j + 1 == robot.pj:
                platform = g
        ends[li] = g @ Ts[li][len(l["joints"])]
    return ends, platform, twists


def forward_kinematics(robot, P, cmd, qp0=None, max_it=40):
    """Actual robot with source errors P (B, n) or (1, n) at commands cmd (B, 6).

    Newton on the loop closure for the passive joints (from qp0 or home);
    returns the measurement frame {R_m} in {R_w} (B, 4, 4) and the passive
    joint values (B, 18). Raises ClosureError on non-convergence or limits.
    """
    B = cmd.shape[0]
    Ts = robot.transforms(P)
    qp = np.tile(robot.home_passive, (B, 1)) if qp0 is None else qp0.copy()
    q = [[None] * len(l["joints"]) for l in robot.limbs]
    for c, (li, j) in enumerate(robot.act):
        q[li][j] = cmd[:, c] + P[:, robot.off_index[(li, j)]]
    nc = len(robot.closing)
    prev = np.full(B, np.inf)
    done = np.zeros(B, bool)
    for it in range(max_it):
        for c, (li, j) in enumerate(robot.pas):
            q[li][j] = qp[:, c]
        ends, plat, tw = _state(robot, Ts, q)
        r = np.concatenate([log_se3(ends[l] @ inv_pose(plat @ robot.attach[l]))
                            for l in robot.closing], axis=-1)
        m = np.max(np.abs(r), axis=-1)
        # a row is solved when below 1e-9 and no longer improving (rounding level)
        done |= (m < 1e-9) & ((m > 0.5 * prev) | (m < 1e-13))
        if done.all():
            break
        prev = m
        J = np.zeros((B, 6 * nc, len(robot.pas)))
        for c, (li, j) in enumerate(robot.pas):
            if li == robot.main:
                for i in range(nc):
                    J[:, 6 * i:6 * i + 6, c] = -tw[(li, j)]
            else:
                i = robot.closing.index(li)
                J[:, 6 * i:6 * i + 6, c] = tw[(li, j)]
        step = np.linalg.solve(J, -r[..., None])[..., 0]
        qp = qp + np.where(done[:, None], 0.0, step)  # solved rows stay put
    else:
        raise ClosureError(f"closure did not converge in {max_it} Newton iterations")
    for c, (li, j) in enumerate(robot.pas):
        lo, hi = robot.limbs[li]["joints"][j]["lim"]
        if np.any((qp[:, c] < lo) | (qp[:, c] > hi)):
            raise ClosureError(f"passive joint {robot.limbs[li]['name']}."
                               f"{robot.limbs[li]['joints'][j]['name']} outside its limits")
    for c, (li, j) in enumerate(robot.act):
        lo, hi = robot.limbs[li]["joints"][j]["lim"]
        if np.any((cmd[:, c] < lo) | (cmd[:, c] > hi)):
            raise ClosureError("command outside its limits")
    M = robot.base @ ends[robot.main] @ robot.in_tool
    return M, qp


# ---------------------------------------------------------------- plans and nominal IK


def grid_plan(robot, layers, grid=6, size=500.0):
    ref = robot.base @ robot._chain_nominal(
        robot.main, np.array([j["home"] for j in robot.limbs[robot.main]["joints"]]), None
    ) @ robot.in_tool
    out, ids = [], []
    coords = [-size / 2 + size * i / (grid - 1) for i in range(grid)]
    for z in layers:
        for x in coords:
            for y in coords:
                T = ref.copy()
                T[:3, 3] += (x, y, z)
                out.append(T)
                ids.append(z)
    return np.array(out), np.array(ids)


def nominal_ik(targets):
    """Closed-form inverse kinematics of docs/paper-robot.md (nominal robot)."""
    g, h = math.pi / 6, 800.0
    Rw0 = exp_so3(np.array([0, 0, math.pi / 2])) @ exp_so3(np.array([math.pi - g, 0, 0]))
    Ow = np.array([-(h + 345) * math.sin(g), 0, (h + 345) * math.cos(g) + 525])
    u6 = np.array([0, math.cos(g), math.sin(g)])
    Rtref = np.column_stack([-u6, [1, 0, 0], [0, -math.sin(g), math.cos(g)]])
    out = []
    for T in targets:
        zt = T[:3, 2]
        W = T[:3, 3] - 120 * zt - 405 * zt
        W0 = Rw0.T @ (W - Ow)
        q4 = np.linalg.norm(W0) - 345
        w = W0 / np.linalg.norm(W0)
        th2, th1 = math.asin(w[0]), math.atan2(-w[1], w[2])
        RP = exp_so3(np.array([th1, 0, 0])) @ exp_so3(np.array([0, th2, 0]))
        C = q4 * w
        legs = []
        for i in range(3):
            phi = math.pi / 2 + i * 2 * math.pi / 3
            e = np.array([math.cos(phi), math.sin(phi), 0])
            legs.append(np.linalg.norm(C + RP @ (135 * e) - 350 * e))
        G = RP.T @ (Rw0.T @ T[:3, :3]) @ Rtref.T  # = Rz(th4) Rx(th5) Rot(u6, th6)
        v = G @ u6
        th5 = math.asin(np.clip(v[2], -1, 1)) - g
        th4 = math.atan2(-v[0], v[1])
        Rc = (exp_so3(np.array([0, 0, th4])) @ exp_so3(np.array([th5, 0, 0]))).T @ G
        e = np.array([1.0, 0, 0])
        th6 = math.atan2(u6 @ np.cross(e, Rc @ e), e @ Rc @ e)
        out.append(legs + [th4, th5, th6])
    return np.array(out)


# ---------------------------------------------------------------- measurement


def register(model_pts, measured):
    """Kabsch: the rigid T with measured ~ T model (batched over (N, k, 3))."""
    cm = model_pts.mean(axis=0)
    cq = measured.mean(axis=1)
    H = np.einsum("ki,nkj->nij", model_pts - cm, measured - cq[:, None, :])
    U, _, Vt = np.linalg.svd(H)
    V = np.swapaxes(Vt, -1, -2)
    d = np.sign(np.linalg.det(V @ np.swapaxes(U, -1, -2)))
    D = np.zeros_like(H)
    D[:, 0, 0] = D[:, 1, 1] = 1.0
    D[:, 2, 2] = d
    R = V @ D @ np.swapaxes(U, -1, -2)
    T = np.zeros((len(H), 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = cq - (R @ cm)
    T[:, 3, 3] = 1.0
    return T


def average_poses(reps):
    """Mean of poses (R, N, 4, 4) on SO(3) x R^3: mean position, Karcher mean rotation."""
    out = reps[0].copy()
    out[:, :3, 3] = reps[:, :, :3, 3].mean(axis=0)
    R = reps[0, :, :3, :3]
    for _ in range(20):
        d = np.mean([log_so3(r[:, :3, :3] @ np.swapaxes(R, -1, -2)) for r in reps], axis=0)
        R = exp_so3(d) @ R
        if np.max(np.abs(d)) < 1e-15:
            break
    out[:, :3, :3] = R
    return out


def simulate(robot, truth, cmd, rng, reps=3, sigma=0.010, leg=1.4e-3, wrist=1.4e-5):
    """What the tracker sees at cmd on the truth robot, registered and averaged."""
    noise = np.array([leg if not robot.limbs[l]["joints"][j]["rev"] else wrist
                      for l, j in robot.act])
    poses, qp = [], None
    for _ in range(reps):
        noisy = cmd + noise * rng.standard_normal(cmd.shape)
        M, qp = forward_kinematics(robot, truth[None], noisy, qp)
        pts = np.einsum("nij,kj->nki", M[:, :3, :3], robot.points) + M[:, None, :3, 3]
        pts = pts + sigma * rng.standard_normal(pts.shape)
        poses.append(register(robot.points, pts))
    return average_poses(np.array(poses))


def whitening(robot, poses, sigma=0.010, reps=3):
    """Sigma^{-1/2} (6x6) of each registered pose error from the point noise."""
    c = robot.points.mean(axis=0)
    W = []
    for T in poses:
        R = T[:3, :3]
        info = sum(hat(R @ (p - c)).T @ hat(R @ (p - c)) for p in robot.points)
        cth = np.linalg.inv(info)
        m = hat(R @ (-c))
        cov = np.zeros((6, 6))
        cov[:3, :3] = np.eye(3) / len(robot.points) + m @ cth @ m.T
        cov[:3, 3:] = -m @ cth
        cov[3:, :3] = cov[:3, 3:].T
        cov[3:, 3:] = cth
        e, V = np.linalg.eigh(cov * sigma**2 / reps)
        W.append(V @ np.diag(1 / np.sqrt(e)) @ V.T)
    return np.array(W)


# ---------------------------------------------------------------- identification

H_MM, H_RAD = 1e-3, 1e-5  # central-difference steps (mm, rad)
CHUNK = 6000  # rows of one batched forward kinematics


class Counter:
    fk = 0  # forward kinematics evaluated (poses)


def residual(robot, x, cmd, measured, qp0=None):
    """r(x) = pose error of the measured poses against the model x at cmd (N, 6),
    with the model poses and passive joints."""
    M, qp = forward_kinematics(robot, x[None], cmd, qp0)
    Counter.fk += len(cmd)
    return pose_error(measured, M), M, qp


def fd_jacobian(robot, x, cmd, reference, qp, cols):
    """d pose(model x)/dx over cols by central differences: (N, 6, len(cols)).

    Every perturbed model is a full forward kinematics (closure re-solved by
    Newton, warm-started from the unperturbed passive joints)."""
    N = len(cmd)
    out = np.zeros((N, 6, len(cols)))
    per = max(1, CHUNK // (2 * N))
    for k0 in range(0, len(cols), per):
        cs = cols[k0:k0 + per]
        m = len(cs)
        P = np.tile(x, (2 * m * N, 1))
        for i, c in enumerate(cs):
            h = H_MM if robot.is_mm[c] else H_RAD
            P[(2 * i) * N:(2 * i + 1) * N, c] += h
            P[(2 * i + 1) * N:(2 * i + 2) * N, c] -= h
        M, _ = forward_kinematics(robot, P, np.tile(cmd, (2 * m, 1)), np.tile(qp, (2 * m, 1)))
        Counter.fk += len(P)
        e = pose_error(M, np.tile(reference, (2 * m, 1, 1))).reshape(m, 2, N, 6)
        for i, c in enumerate(cs):
            h = H_MM if robot.is_mm[c] else H_RAD
            out[:, :, k0 + i] = (e[i, 0] - e[i, 1]) / (2 * h)
    return out


def identifiable_subset(robot, cmd):
    """Structural zeros, rank (kinecal's gap rule) and the offsets-first pivoted-QR subset."""
    x = np.zeros(robot.n)
    M0, qp = forward_kinematics(robot, x[None], cmd)
    H = fd_jacobian(robot, x, cmd, M0, qp, list(range(robot.n))).reshape(-1, robot.n)
    norms = np.linalg.norm(H, axis=0)
    scale = np.where(robot.is_mm, norms[robot.is_mm].max(), norms[~robot.is_mm].max())
    live = np.flatnonzero(norms > 1e-7 * scale)
    Hs = H[:, live] / norms[live]
    s = sla.svd(Hs, compute_uv=False)
    noise = s[0] * max(Hs.shape) * np.finfo(float).eps
    rank, gap = len(s), np.inf
    best = 0.0
    for k in range(1, len(s)):
        if s[k] / s[0] >= 1e-4 or s[k - 1] <= noise:
            continue
        gk = s[k - 1] / max(s[k], noise)
        if gk > best:
            best, rank, gap = gk, k, gk
    if best < 1e3:
        rank, gap = len(s), np.inf
    # offsets first, then column pivoting on what they leave
    off = [i for i, c in enumerate(live) if c < len(robot.act)]
    rest = [i for i in range(len(live)) if i not in off]
    Q0, _ = np.linalg.qr(Hs[:, off])
    Hr = Hs[:, rest] - Q0 @ (Q0.T @ Hs[:, rest])
    _, _, piv = sla.qr(Hr, mode="economic", pivoting=True)
    chosen = [live[i] for i in off] + [live[rest[p]] for p in piv[:rank - len(off)]]
    return dict(live=len(live), zero=robot.n - len(live), rank=rank, gap=gap, s=s,
                subset=np.array(chosen))


def identify(robot, x0, cmd, measured, subset, max_it=20):
    """Weighted nonlinear least squares (Gauss-Newton, FD Jacobian) on the subset."""
    W = whitening(robot, measured)
    x = x0.copy()
    r, M, qp = residual(robot, x, cmd, measured)
    wr = lambda r: np.einsum("nij,nj->ni", W, r).ravel()
    cost = np.sum(wr(r) ** 2)
    steps = 0
    for _ in range(max_it):
        # r(x + dx) ~ r(x) - H dx with H = d pose(model)/dx
        H = fd_jacobian(robot, x, cmd, M, qp, list(subset))
        Hw = np.einsum("nij,njk->nik", W, H).reshape(-1, len(subset))
        sc = np.linalg.norm(Hw, axis=0)
        dx = sla.lstsq(Hw / sc, wr(r), lapack_driver="gelsd")[0] / sc
        t = 1.0
        while True:
            xt = x.copy()
            xt[subset] += t * dx
            rt, Mt, qpt = residual(robot, xt, cmd, measured, qp)
            ct = np.sum(wr(rt) ** 2)
            if ct < cost or t < 1e-3:
                break
            t *= 0.5
        steps += 1
        if ct >= cost:
            break
        gain = (cost - ct) / cost
        x, r, M, qp, cost = xt, rt, Mt, qpt, ct
        if gain < 1e-6:
            break
    pos = np.sqrt(np.mean(np.sum(r[:, :3] ** 2, -1)))
    ori = np.sqrt(np.mean(np.sum(r[:, 3:] ** 2, -1)))
    return x, steps, (pos, ori)


# ---------------------------------------------------------------- compensation and evaluation


def compensate(robot, x, targets, tol=(1e-6, 1e-9), max_it=20):
    """Newton on the identified model x from the closed-form nominal commands."""
    c = nominal_ik(targets)
    N, qp = len(c), None
    h = np.array([H_MM if not robot.limbs[l]["joints"][j]["rev"] else H_RAD
                  for l, j in robot.act])
    for _ in range(max_it):
        M, qp = forward_kinematics(robot, x[None], c, qp)
        Counter.fk += N
        e = pose_error(M, targets)
        if (np.linalg.norm(e[:, :3], axis=1).max() < tol[0]
                and np.linalg.norm(e[:, 3:], axis=1).max() < tol[1]):
            return c
        cp = np.concatenate([c + h * np.eye(6)[k] * s for k in range(6) for s in (1, -1)])
        Mp, _ = forward_kinematics(robot, x[None], cp, np.tile(qp, (12, 1)))
        Counter.fk += len(cp)
        ep = pose_error(Mp, np.tile(targets, (12, 1, 1))).reshape(6, 2, N, 6)
        J = np.stack([(ep[k, 0] - ep[k, 1]) / (2 * h[k]) for k in range(6)], axis=-1)
        c = c - np.linalg.solve(J, e[..., None])[..., 0]
    raise RuntimeError("compensation did not converge")


def accuracy(robot, truth, cmd, targets):
    M, _ = forward_kinematics(robot, truth[None], cmd)
    Counter.fk += len(cmd)
    e = pose_error(M, targets)
    p = np.linalg.norm(e[:, :3], axis=1)
    o = np.degrees(np.linalg.norm(e[:, 3:], axis=1))
    return dict(pos_max=p.max(), pos_mean=p.mean(), ori_max=o.max(), ori_mean=o.mean())


def fmt(a):
    return (f"{a['pos_max']:10.4f} {a['pos_mean']:10.4f} {a['ori_max']:10.4f} "
            f"{a['ori_mean']:10.4f}")


def draw_truth(robot, rng):
    sig = []
    for i in range(robot.n):
        if i < len(robot.act):
            sig.append(0.5 if robot.is_mm[i] else 2e-3)
        else:
            sig.append(0.15 if robot.is_mm[i] else 1.8e-3)
    return np.array(sig) * rng.standard_normal(robot.n)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--truth-seed", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1, help="noise seed (loop k uses seed + k)")
    ap.add_argument("--loops", type=int, default=3)
    a = ap.parse_args()
    t0 = time.process_time()
    robot = Robot(ROBOT_FILE)
    truth = draw_truth(robot, np.random.default_rng(a.truth_seed))
    id_t, _ = grid_plan(robot, [60.0, 0.0, -60.0])
    ver_t, ver_z = grid_plan(robot, [30.0, -30.0])
    id_c, ver_c = nominal_ik(id_t), nominal_ik(ver_t)
    # the closed form against forward kinematics of the nominal robot
    zero = np.zeros(robot.n)
    chk = max(np.abs(pose_error(forward_kinematics(robot, zero[None], c)[0], t)).max()
              for c, t in ((id_c, id_t), (ver_c, ver_t)))
    print(f"reference experiment (numpy {np.__version__}, scipy "
          f"{__import__('scipy').__version__}) — paper robot, {robot.n} source errors, "
          f"truth seed {a.truth_seed}, noise seed {a.seed}, {a.loops} loops")
    print(f"nominal closed-form IK vs forward kinematics: max |error| {chk:.1e} (mm/rad)")
    ident = identifiable_subset(robot, id_c)
    sub = ident["subset"]
    print(f"finite-difference H at the 108 poses: {ident['zero']} structurally zero columns, "
          f"rank {ident['rank']} (gap {ident['gap']:.1e}, sigma_rank/sigma_1 "
          f"{ident['s'][ident['rank'] - 1] / ident['s'][0]:.1e})")
    per_limb = {l["name"]: sum(1 for i in sub if robot.names[i].startswith(l["name"] + "."))
                for l in robot.limbs}
    print("identifiable subset per limb: " + ", ".join(f"{k} {v}" for k, v in per_limb.items()))
    before_id = accuracy(robot, truth, id_c, id_t)
    before = accuracy(robot, truth, ver_c, ver_t)
    print()
    print("                                 pos max   pos mean    ori max   ori mean")
    print("                                      mm         mm        deg        deg")
    print(f"  identification poses, before {fmt(before_id)}")
    print(f"  verification, before         {fmt(before)}")
    x = np.zeros(robot.n)
    cmd = id_c
    rows = []
    for k in range(a.loops):
        rng = np.random.default_rng(a.seed + k)
        measured = simulate(robot, truth, cmd, rng)
        seen = pose_error(measured, id_t)
        x, steps, rms = identify(robot, x, cmd, measured, sub)
        cmd = compensate(robot, x, id_t)
        ver = accuracy(robot, truth, compensate(robot, x, ver_t), ver_t)
        rows.append((k + 1, np.linalg.norm(seen[:, :3], axis=1).max(),
                     np.degrees(np.linalg.norm(seen[:, 3:], axis=1).max()), steps, rms, ver))
        print(f"  verification, after loop {k + 1}  {fmt(ver)}")
    print()
    print("per loop   seen max mm  seen max deg  GN steps   resid mm   resid deg   verif mm  verif deg")
    for k, sm, sd, st, rms, ver in rows:
        print(f"  {k:4d}   {sm:11.4f}  {sd:12.4f}  {st:8d}  {rms[0]:9.4f}  {math.degrees(rms[1]):10.5f}"
              f"  {ver['pos_max']:9.4f}  {ver['ori_max']:9.4f}")
    cpu = time.process_time() - t0
    print()
    print(f"forward kinematics evaluated: {Counter.fk} poses (closure by Newton each)")
    print(f"cpu seconds: {cpu:.2f}")


if __name__ == "__main__":
    sys.exit(main())

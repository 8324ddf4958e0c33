"""Writes robots/paper.toml and robots/6r.toml, the built-in descriptions.

paper.toml: exactly the geometry of docs/paper-robot.md (frames of
every joint at the reference pose, in {R_0}). 6r.toml: a UR5-like 6R arm
(UR5 Denavit-Hartenberg dimensions) drawn at a non-singular home pose.
Joint limits of the paper robot are not in the paper: legs and the UP slider
450-1300 mm, U joints +-45 deg, S joints +-60 deg, wrist +-120 deg (kinecal's choice,
generous around the 500 x 500 x 120 mm task workspace). Run once: `python3 robots/generate.py`; the Rust tests check the result
against the design note independently.
"""
import math, os

class V(list):
    """A tiny vector/matrix helper so the script needs nothing but Python."""
    def __add__(s, o): return V(a + b for a, b in zip(s, o))
    def __sub__(s, o): return V(a - b for a, b in zip(s, o))
    def __mul__(s, k): return V(a * k for a in s)
    __rmul__ = __mul__
    def __neg__(s): return V(-a for a in s)

def cross(a, b): return V([a[1]*b[2]-a[2]*b[1], a[2]*b[0]-a[0]*b[2], a[0]*b[1]-a[1]*b[0]])
def norm(a): return math.sqrt(sum(x * x for x in a))
def matmul(A, B): return [[sum(A[i][k] * B[k][j] for k in range(len(B))) for j in range(len(B[0]))] for i in range(len(A))]
def col(A, j): return V(A[i][j] for i in range(3))
def eye(n): return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]

def fmt(v):
    return "[" + ", ".join(repr(float(x)) if abs(x) > 1e-15 else "0.0" for x in v) + "]"

def frame(origin, R):
    return f"{{ origin = {fmt(origin)}, x = {fmt(col(R, 0))}, z = {fmt(col(R, 2))} }}"

def axes(x, y, z):
    return [[x[i], y[i], z[i]] for i in range(3)]

def joint(name, kind, actuated, home, origin, R, limits=None):
    lim = f"limits = [{limits[0]!r}, {limits[1]!r}]\n" if limits else ""
    return (f"[[limbs.joints]]\nname = \"{name}\"\nkind = \"{kind}\"\nactuated = {str(actuated).lower()}\n"
            f"home = {home!r}\n{lim}frame = {frame(origin, R)}\n")

# Prior sizes of the source errors, 1 sigma, in the units of files (src/robot/priors.rs
# gives the reasons): the manufacturing and assembly tolerances assumed before calibration.
PRIORS = ["[priors]", "prismatic_offset_mm = 1.0", "revolute_offset_deg = 0.2",
          "translation_mm = 0.2", "rotation_deg = 0.15", ""]

def paper():
    g = math.pi / 6; h = 800.0
    Rz = lambda a: V([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    Rx = lambda a: V([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    Rw0 = matmul(Rz(math.pi / 2), Rx(math.pi - g))
    Ow = V([-(h + 345) * math.sin(g), 0, (h + 345) * math.cos(g) + 525])
    out = ['name = "paper"',
           'summary = "6-DOF polishing hybrid robot: 3UPS&UP parallel mechanism + 3-DOF wrist (Zhao et al. 2018), geometry of docs/paper-robot.md"',
           f"base_in_world = {frame(Ow, Rw0)}", "",
           "[platform]", 'limb = "L4"', 'after_joint = "q4"', "",
           "[measurement]", f"in_tool = {frame([0, 0, 120], eye(3))}",
           "points = [[80.0, 0.0, 0.0], [0.0, -60.0, 0.0], [0.0, 60.0, 0.0]]", ""] + PRIORS
    for i in (1, 2, 3):
        phi = math.pi / 2 + (i - 1) * 2 * math.pi / 3
        a = 350 * V([math.cos(phi), math.sin(phi), 0])
        s = V([0, 0, h]) + 135 * V([math.cos(phi), math.sin(phi), 0])
        L = norm(s - a); u = (s - a) * (1.0 / L)
        t = V([-math.sin(phi), math.cos(phi), 0]); n = cross(t, u)
        out += ["[[limbs]]", f'name = "L{i}"', "closes_on_platform = true",
                f"end = {frame(s, eye(3))}", ""]
        out.append(joint(f"u{i}a", "revolute", False, 0.0, a, axes(u, n, t), (-45.0, 45.0)))
        out.append(joint(f"u{i}b", "revolute", False, 0.0, a, axes(t, u, n), (-45.0, 45.0)))
        out.append(joint(f"l{i}", "prismatic", True, L, a, axes(n, t, u), (450.0, 1300.0)))
        out.append(joint(f"s{i}a", "revolute", False, 0.0, s, axes(n, t, u), (-60.0, 60.0)))
        out.append(joint(f"s{i}b", "revolute", False, 0.0, s, axes(t, u, n), (-60.0, 60.0)))
        out.append(joint(f"s{i}c", "revolute", False, 0.0, s, axes(u, n, t), (-60.0, 60.0)))
    x0, y0, z0 = (V(r) for r in eye(3))
    O = V([0.0, 0.0, 0.0]); C = V([0, 0, h]); W = V([0, 0, h + 345])
    u6 = V([0, math.cos(g), math.sin(g)]); zt = V([0, -math.sin(g), math.cos(g)])
    Q = W + 405 * zt
    out += ["[[limbs]]", 'name = "L4"', f"end = {frame(Q, axes(u6 * -1.0, x0, zt))}", ""]
    out.append(joint("th1", "revolute", False, 0.0, O, axes(y0, z0, x0), (-45.0, 45.0)))
    out.append(joint("th2", "revolute", False, 0.0, O, axes(z0, x0, y0), (-45.0, 45.0)))
    out.append(joint("q4", "prismatic", False, h, O, eye(3), (450.0, 1300.0)))
    out.append(joint("th4", "revolute", True, 0.0, C, eye(3), (-120.0, 120.0)))
    out.append(joint("th5", "revolute", True, 0.0, W, axes(y0, z0, x0), (-120.0, 120.0)))
    out.append(joint("th6", "revolute", True, 0.0, W, axes(x0, zt * -1.0, u6), (-120.0, 120.0)))
    return "\n".join(out)

def six_r():
    d = [89.159, 0, 0, 109.15, 94.65, 82.3]
    a = [0, -425.0, -392.25, 0, 0, 0]
    al = [math.pi / 2, 0, 0, math.pi / 2, -math.pi / 2, 0]
    home = [0.0, -60.0, 90.0, -120.0, -90.0, 0.0]
    def dh(th, d, a, al):
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(al), math.sin(al)
        return [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
    out = ['name = "6r"', 'summary = "UR5-like 6R serial arm (UR5 D-H dimensions), full-pose measurement"',
           f"base_in_world = {frame([0, 0, 0], eye(3))}", "",
           "[measurement]", f"in_tool = {frame([0, 0, 100], eye(3))}",
           "points = [[80.0, 0.0, 0.0], [0.0, -60.0, 0.0], [0.0, 60.0, 0.0]]", ""] + PRIORS + [
           "[[limbs]]", 'name = "L1"']
    T = eye(4); frames = []
    for k in range(6):
        frames.append([r[:] for r in T])  # joint k+1 frame: z along its axis, before its own rotation
        T = matmul(T, dh(math.radians(home[k]), d[k], a[k], al[k]))
        # joint frame after rotation has the same origin/z; the next joint frame is DH frame k+1
    out.append(f"end = {frame([T[i][3] for i in range(3)], [r[:3] for r in T[:3]])}\n")
    for k in range(6):
        F = frames[k]
        out.append(joint(f"q{k+1}", "revolute", True, home[k], [F[i][3] for i in range(3)], [r[:3] for r in F[:3]]))
    return "\n".join(out)

here = os.path.dirname(os.path.abspath(__file__))
open(os.path.join(here, "paper.toml"), "w").write(paper() + "\n")
open(os.path.join(here, "6r.toml"), "w").write(six_r() + "\n")

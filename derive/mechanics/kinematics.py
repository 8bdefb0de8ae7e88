"""The joint model and the forward kinematics of a serial chain, written once for SymPy, CasADi and floats.

**One joint model.** Joint i carries link i's frame by

    T_i(q_i) = B_i · M_i(q_i + offset_i) · E_i,

B_i a fixed transform (translation, then rotation) from the parent link's frame to the joint frame, M_i the
joint's motion — a rotation by the angle q_i + offset_i about a unit axis u_i (revolute), or a translation by q_i
along it (prismatic) — and E_i a fixed transform from the moved joint frame to the link frame. A URDF joint is
B_i = its ``<origin>`` (xyz, R = Rz(yaw) Ry(pitch) Rx(roll)), u_i = its ``<axis>``, offset 0, E_i = identity
(:mod:`armgen.derive.mechanics.urdf`). DH rows are translated into it (u = z):

- modified (Craig) DH, Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i + q_i) Tz(d_i): B_i = Rx(α_{i−1}) with the translation
  (a_{i−1}, −sin α_{i−1} d_i, cos α_{i−1} d_i), offset θ_i, E_i = identity (prismatic: B_i also holds Rz(θ_i) and
  q_i adds to d_i);
- standard DH, Rz(θ_i + q_i) Tz(d_i) Tx(a_i) Rx(α_i), joint i turning about z of frame i−1: B_i = identity,
  offset θ_i, E_i = Tz(d_i) Tx(a_i) Rx(α_i) (prismatic: B_i = Rz(θ_i)). E_i is joint i+1's fixed transform
  written on link i's side, which keeps link i's mass data in its own frame, as the DH table gives it.

Link i's COM, mass and inertia live in link frame i.

Every function works on plain nested lists of scalars (SymPy expressions, the derivation's dual numbers, CasADi
SX or floats). Products with the exact constants 0 and ±1 are skipped (:func:`mul`), so that a coordinate axis or an
identity transform costs nothing. Numbers of the model itself (rotations from angles) are computed in plain Python
float arithmetic with correctly rounded cos and sin (:mod:`armgen.derive.exactmath`), values within ``tol`` of 0 or
±1 snapped to them exactly: the same on every CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from armgen.derive import exactmath
from armgen.derive.mechanics.robot import Robot

Vec = list
Mat = list
IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
ZERO = (0.0, 0.0, 0.0)


def snap(x: float, tol: float = 1e-12) -> float:
    """Round a float trigonometric value to exactly 0, ±1 when within ``tol`` (keeps symbolic
    expressions free of 6e-17 junk terms from cos(π/2))."""
    for r in (0.0, 1.0, -1.0):
        if abs(x - r) < tol:
            return r
    return x


def _const(x):
    """``x`` as a float when it is an exact number (Python or SymPy), else None (an expression)."""
    if isinstance(x, (int, float)):
        return float(x)
    if getattr(x, "is_Number", False) is True:
        return float(x)
    return None


def mul(a, b):
    """a · b, skipping the product when either factor is exactly 0 or ±1 (operand order kept)."""
    ca, cb = _const(a), _const(b)
    if ca == 0.0 or cb == 0.0:
        return 0
    if ca == 1.0:
        return b
    if cb == 1.0:
        return a
    if ca == -1.0:
        return -b
    if cb == -1.0:
        return -a
    return a * b


def add(terms):
    """The sum of ``terms``, exact zeros left out (0 for none)."""
    out = 0
    for t in terms:
        if _const(t) != 0.0:
            out = t if _const(out) == 0.0 else out + t
    return out


def matmul(A: Mat, B: Mat) -> Mat:
    """Product of two nested-list matrices."""
    return [[add(mul(A[i][k], B[k][j]) for k in range(len(B))) for j in range(len(B[0]))] for i in range(len(A))]


def matvec(A: Mat, v: Vec) -> Vec:
    """Matrix times vector (nested lists)."""
    return [add(mul(A[i][k], v[k]) for k in range(len(v))) for i in range(len(A))]


def transpose(A: Mat) -> Mat:
    """Transpose of a nested-list matrix."""
    return [list(r) for r in zip(*A)]


def cross(a: Vec, b: Vec) -> Vec:
    """Cross product a × b."""
    return [add([mul(a[1], b[2]), -mul(a[2], b[1])]), add([mul(a[2], b[0]), -mul(a[0], b[2])]),
            add([mul(a[0], b[1]), -mul(a[1], b[0])])]


def is_identity(R) -> bool:
    """Whether a numeric 3x3 rotation is exactly the identity."""
    return all(float(R[i][j]) == (1.0 if i == j else 0.0) for i in range(3) for j in range(3))


# --- numeric rotations (plain floats, deterministic) ---------------------------------------------------------------

def cos_sin(angle: float, tol: float = 1e-12) -> tuple[float, float]:
    """Correctly rounded cos and sin of ``angle`` (rad), snapped to 0, ±1 within ``tol``."""
    return snap(exactmath.cos(angle), tol), snap(exactmath.sin(angle), tol)


def rot_x(angle: float, tol: float = 1e-12) -> Mat:
    """Rx(angle) as floats."""
    c, s = cos_sin(angle, tol)
    return [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]


def rot_z(angle: float, tol: float = 1e-12) -> Mat:
    """Rz(angle) as floats."""
    c, s = cos_sin(angle, tol)
    return [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]


def rpy_matrix(roll: float, pitch: float, yaw: float, tol: float = 1e-12) -> Mat:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's convention) as floats, entries within ``tol`` of 0, ±1 snapped."""
    cr, sr = cos_sin(roll, tol)
    cp, sp = cos_sin(pitch, tol)
    cy, sy = cos_sin(yaw, tol)
    rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]]
    ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]]
    rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]]
    return [[snap(float(x), tol) for x in row] for row in matmul(matmul(rz, ry), rx)]


def axis_rotation(u: Sequence[float], c, s) -> Mat:
    """Rotation by the angle whose cosine and sine are ``c``, ``s`` about the unit axis ``u`` (numbers):
    R = u uᵀ + (I − u uᵀ) c + [u]× s (Rodrigues). Exact for a coordinate axis: Rz is
    [[c, −s, 0], [s, c, 0], [0, 0, 1]]."""
    ux, uy, uz = (float(x) for x in u)
    skew = [[0.0, -uz, uy], [uz, 0.0, -ux], [-uy, ux, 0.0]]
    out = []
    for i in range(3):
        row = []
        for j in range(3):
            uu = float(u[i]) * float(u[j])
            row.append(add([uu, mul((1.0 if i == j else 0.0) - uu, c), mul(skew[i][j], s)]))
        out.append(row)
    return out


def numeric_axis_motion(kind: str, u: Sequence[float], value: float) -> tuple[Mat, Vec]:
    """(R, p) of a joint's motion by ``value`` (rad or m) about/along ``u``, as floats (a locked joint)."""
    if kind == "prismatic":
        return [list(r) for r in IDENTITY], [float(x) * value for x in u]
    c, s = cos_sin(value)
    return [[float(x) for x in row] for row in axis_rotation(u, c, s)], [0.0, 0.0, 0.0]


# --- the joint model ------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class JointModel:
    """One joint, T(q) = B · M(q + offset) · E: fixed transform B (``rotation``, ``translation``), motion about/along
    the unit ``axis``, fixed transform E to the link frame (``after_rotation``, ``after_translation``; standard DH rows
    only, ``has_after``). Rotations, the axis and the offset are numbers; translations may hold symbols (the DH
    lengths a, d of the derivation)."""

    kind: str
    rotation: tuple = IDENTITY
    translation: tuple = ZERO
    axis: tuple = (0.0, 0.0, 1.0)
    offset: float = 0.0       # added to a revolute joint's variable (rad): M(q + offset); DH's θ
    after_rotation: tuple = IDENTITY
    after_translation: tuple = ZERO
    has_after: bool = False   # the link frame is E from the moved joint frame (standard DH rows), else that frame

    def link_axis(self) -> list:
        """The joint's unit axis in the link frame, Eᵀ u (numbers: M leaves u alone)."""
        return matvec(transpose(self.after_rotation), self.axis)

    def coordinate_axis(self) -> tuple[int, float] | None:
        """(k, ±1) when the axis is ±e_k exactly, else None."""
        for k in range(3):
            if abs(float(self.axis[k])) == 1.0:
                return k, float(self.axis[k])
        return None


def dh_joint(convention: str, kind: str, a, alpha: float, d, theta: float) -> JointModel:
    """A DH row (lengths ``a``, ``d`` numbers or symbols; angles numbers, rad) as a :class:`JointModel`: θ is the
    revolute joint's offset, d the prismatic joint's (in the fixed transforms)."""
    c_a, s_a = cos_sin(alpha)
    offset = theta if kind == "revolute" else 0.0
    if convention == "standard":
        B = IDENTITY if kind == "revolute" else _tuple(rot_z(theta))
        return JointModel(kind, rotation=B, offset=offset, after_rotation=_tuple(rot_x(alpha)),
                          after_translation=(a, 0, d), has_after=True)
    B = rot_x(alpha) if kind == "revolute" else matmul(rot_x(alpha), rot_z(theta))
    return JointModel(kind, rotation=_tuple(B), translation=(a, mul(-s_a, d), mul(c_a, d)), offset=offset)


def _tuple(M) -> tuple:
    return tuple(tuple(r) for r in M)


def joint_models(robot: Robot, lengths: Sequence[tuple[Any, Any]] | None = None) -> list[JointModel]:
    """The robot's joints in the one joint model: DH rows translated (``lengths[i] = (a_i, d_i)`` may replace the
    file's lengths with symbols), URDF joints as read (:mod:`armgen.derive.mechanics.urdf`)."""
    out = []
    for i, link in enumerate(robot.links):
        if link.frame is not None:
            f = link.frame
            out.append(JointModel(link.joint, rotation=f.rotation, translation=f.translation, axis=f.axis))
        else:
            a, d = lengths[i] if lengths is not None else (link.a, link.d)
            out.append(dh_joint(robot.convention, link.joint, a, link.alpha, d, link.theta))
    return out


def local_transform(jm: JointModel, q_i, sin: Callable, cos: Callable) -> tuple[Mat, Vec]:
    """(R, p) of the link frame in the parent frame, B · M(q_i + offset) · E, multiplied out."""
    if jm.kind == "revolute":
        c, s = cos(q_i), sin(q_i)
        if jm.offset != 0.0:
            c_o, s_o = cos_sin(jm.offset)
            c, s = add([mul(c, c_o), -mul(s, s_o)]), add([mul(s, c_o), mul(c, s_o)])
        M = axis_rotation(jm.axis, c, s)
        R = M if is_identity(jm.after_rotation) else matmul(M, jm.after_rotation)
        p = matvec(M, jm.after_translation)
    else:
        R = [list(r) for r in jm.after_rotation]
        p = [add([mul(u, q_i), t]) for u, t in zip(jm.axis, jm.after_translation)]
    if not is_identity(jm.rotation):
        R = matmul(jm.rotation, R)
        p = matvec(jm.rotation, p)
    p = [add([t, x]) for t, x in zip(jm.translation, p)]
    return R, p


@dataclass
class ChainKinematics:
    """Per-link kinematics in the base frame: rotations R_i, COM positions, joint axes and origins."""

    R: list          # R[i]: rotation of frame i+1 (link i+1), 3x3
    com: list        # COM of link i+1 in the base frame
    axes: list       # axis of joint j+1 in the base frame
    origins: list    # a point on the axis of joint j+1 in the base frame
    origin_frames: list | None = None  # origin of frame i+1 in the base frame
    local_R: list | None = None        # rotation of frame i+1 in frame i (depends on q_{i+1} only)


def chain_kinematics(robot: Robot, q: Sequence[Any], sin: Callable, cos: Callable,
                     lengths: Sequence[tuple[Any, Any]] | None = None,
                     coms: Sequence[Sequence[Any]] | None = None,
                     intern: Callable[[Any], Any] | None = None) -> ChainKinematics:
    """Forward kinematics of ``robot`` at joint positions ``q`` (rad or m); lengths in m.

    ``lengths[i] = (a_i, d_i)`` (DH robots) and ``coms[i]`` may replace the file's values with symbols; angles,
    axes and URDF origins stay numeric (they fix the chain's structure). ``intern``, when given, is applied to each
    COM and, for joints whose link frame is the moved joint frame (URDF, modified DH), to every entry of each
    frame's rotation and origin as soon as it is computed (the symbolic derivation uses it to name intermediate
    expressions and keep them small).
    """
    keep = intern if intern is not None else (lambda x: x)
    R = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    o = [0, 0, 0]
    out = ChainKinematics([], [], [], [], [], [])
    for i, jm in enumerate(joint_models(robot, lengths)):
        Rl, pl = local_transform(jm, q[i], sin, cos)
        out.local_R.append(Rl)
        o_new = [add([o[k], add(mul(R[k][m], pl[m]) for m in range(3))]) for k in range(3)]
        R_new = matmul(R, Rl)
        axis_k = jm.coordinate_axis()
        if not jm.has_after:
            o_new = [keep(x) for x in o_new]
            R_new = [[keep(x) for x in row] for row in R_new]
        if not jm.has_after and axis_k is not None:
            # the moved frame's column k is the axis (M leaves ±e_k alone), and its origin lies on it
            k, sign = axis_k
            out.axes.append([R_new[r][k] if sign > 0 else -R_new[r][k] for r in range(3)])
            out.origins.append(list(o_new))
        else:
            w = matvec(jm.rotation, jm.axis)
            out.axes.append(matvec(R, w))
            base = matvec(R, jm.translation)
            out.origins.append([add([o[k], base[k]]) for k in range(3)])
        R, o = R_new, o_new
        c = coms[i] if coms is not None else robot.links[i].com
        out.R.append(R)
        out.origin_frames.append(o)
        out.com.append([keep(add([o[k], add(mul(R[k][m], c[m]) for m in range(3))])) for k in range(3)])
    return out


def link_jacobians(robot: Robot, kin: ChainKinematics, i: int) -> tuple[Mat, Mat]:
    """Linear (COM) and angular Jacobians of link ``i`` (0-based), base frame, 3 x n nested lists."""
    n = robot.n
    Jv = [[0] * n for _ in range(3)]
    Jw = [[0] * n for _ in range(3)]
    for j in range(i + 1):
        z = kin.axes[j]
        if robot.links[j].joint == "revolute":
            r = [add([kin.com[i][k], -kin.origins[j][k]]) for k in range(3)]
            col = cross(z, r)
            for k in range(3):
                Jv[k][j] = col[k]
                Jw[k][j] = z[k]
        else:
            for k in range(3):
                Jv[k][j] = z[k]
    return Jv, Jw


def numeric_mass_matrix(robot: Robot, q: Sequence[float]) -> np.ndarray:
    """D(q) evaluated in floating point (kg m^2), for validation and tests."""
    kin = chain_kinematics(robot, list(map(float, q)), math.sin, math.cos)
    D = np.diag([l.motor_inertia for l in robot.links]).astype(float)
    for i, link in enumerate(robot.links):
        Jv, Jw = (np.array(J, dtype=float) for J in link_jacobians(robot, kin, i))
        R = np.array(kin.R[i], dtype=float)
        D += link.mass * Jv.T @ Jv + Jw.T @ R @ link.inertia_tensor() @ R.T @ Jw
    return D

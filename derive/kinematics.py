"""Forward kinematics and link Jacobians of a DH chain, written once for SymPy and for floats.

Every function works on plain nested lists of scalars, so the same code serves the symbolic
derivation (SymPy expressions) and numeric checks (floats, ``math`` functions).

Conventions (SPEC §4):
- standard DH: A_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i); joint i turns about z of frame i−1.
- modified (Craig) DH: A_i = Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i); joint i turns about z of frame i.
- A revolute joint's variable adds to θ, a prismatic joint's to d. Link i's COM, mass and inertia
  live in frame i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .robot import Robot

Vec = list
Mat = list


def snap(x: float, tol: float = 1e-12) -> float:
    """Round a float trigonometric value to exactly 0, ±1 when within ``tol`` (keeps symbolic
    expressions free of 6e-17 junk terms from cos(π/2))."""
    for r in (0.0, 1.0, -1.0):
        if abs(x - r) < tol:
            return r
    return x


def matmul(A: Mat, B: Mat) -> Mat:
    """Product of two nested-list matrices."""
    return [[sum(A[i][k] * B[k][j] for k in range(len(B))) for j in range(len(B[0]))] for i in range(len(A))]


def matvec(A: Mat, v: Vec) -> Vec:
    """Matrix times vector (nested lists)."""
    return [sum(A[i][k] * v[k] for k in range(len(v))) for i in range(len(A))]


def transpose(A: Mat) -> Mat:
    """Transpose of a nested-list matrix."""
    return [list(r) for r in zip(*A)]


def cross(a: Vec, b: Vec) -> Vec:
    """Cross product a × b."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _rot_pos(c_t, s_t, d, a, c_a: float, s_a: float, convention: str):
    if convention == "standard":
        R = [[c_t, -s_t * c_a, s_t * s_a], [s_t, c_t * c_a, -c_t * s_a], [0, s_a, c_a]]
        p = [a * c_t, a * s_t, d]
    else:
        R = [[c_t, -s_t, 0], [s_t * c_a, c_t * c_a, -s_a], [s_t * s_a, c_t * s_a, c_a]]
        p = [a, -s_a * d, c_a * d]
    return R, p


@dataclass
class ChainKinematics:
    """Per-link kinematics in the base frame: rotations R_i, COM positions, joint axes and origins."""

    R: list          # R[i]: rotation of frame i+1 (link i+1), 3x3
    com: list        # COM of link i+1 in the base frame
    axes: list       # axis of joint j+1 in the base frame
    origins: list    # a point on the axis of joint j+1 in the base frame


def chain_kinematics(robot: Robot, q: Sequence[Any], sin: Callable, cos: Callable,
                     lengths: Sequence[tuple[Any, Any]] | None = None,
                     coms: Sequence[Sequence[Any]] | None = None,
                     intern: Callable[[Any], Any] | None = None) -> ChainKinematics:
    """Forward kinematics of ``robot`` at joint positions ``q`` (rad or m); lengths in m.

    ``lengths[i] = (a_i, d_i)`` and ``coms[i]`` may replace the file's values with symbols; α and the
    θ offsets stay numeric (they fix the chain's structure). ``intern``, when given, is applied to every
    entry of each frame's rotation and origin and to each COM as soon as it is computed (the symbolic
    derivation uses it to name intermediate expressions and keep them small).
    """
    keep = intern if intern is not None else (lambda x: x)
    R = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    o = [0, 0, 0]
    out = ChainKinematics([], [], [], [])
    for i, link in enumerate(robot.links):
        a, d = lengths[i] if lengths is not None else (link.a, link.d)
        c_a, s_a = snap(math.cos(link.alpha)), snap(math.sin(link.alpha))
        if link.joint == "revolute":
            c_o, s_o = snap(math.cos(link.theta)), snap(math.sin(link.theta))
            cq, sq = cos(q[i]), sin(q[i])
            c_t, s_t = cq * c_o - sq * s_o, sq * c_o + cq * s_o
            d_tot = d
        else:
            c_t, s_t = snap(math.cos(link.theta)), snap(math.sin(link.theta))
            d_tot = d + q[i]
        Ri, pi = _rot_pos(c_t, s_t, d_tot, a, c_a, s_a, robot.convention)
        if robot.convention == "standard":
            out.axes.append([R[0][2], R[1][2], R[2][2]])
            out.origins.append(list(o))
            o = [o[k] + sum(R[k][m] * pi[m] for m in range(3)) for k in range(3)]
            R = matmul(R, Ri)
        else:
            o = [keep(o[k] + sum(R[k][m] * pi[m] for m in range(3))) for k in range(3)]
            R = [[keep(x) for x in row] for row in matmul(R, Ri)]
            out.axes.append([R[0][2], R[1][2], R[2][2]])
            out.origins.append(list(o))
        c = coms[i] if coms is not None else link.com
        out.R.append(R)
        out.com.append([keep(o[k] + sum(R[k][m] * c[m] for m in range(3))) for k in range(3)])
    return out


def link_jacobians(robot: Robot, kin: ChainKinematics, i: int) -> tuple[Mat, Mat]:
    """Linear (COM) and angular Jacobians of link ``i`` (0-based), base frame, 3 x n nested lists."""
    n = robot.n
    Jv = [[0] * n for _ in range(3)]
    Jw = [[0] * n for _ in range(3)]
    for j in range(i + 1):
        z = kin.axes[j]
        if robot.links[j].joint == "revolute":
            r = [kin.com[i][k] - kin.origins[j][k] for k in range(3)]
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

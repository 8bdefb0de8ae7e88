"""Symbolic Euler–Lagrange dynamics (SymPy): D(q), C(q, dq), G(q), F(dq) with symbolic link parameters.

The plant is D(q) ddq + C(q, dq) dq + G(q) + F(dq) = τ (SPEC §4) with

- D = Σ_i (m_i Jv_iᵀ Jv_i + Jω_iᵀ R_i I_i R_iᵀ Jω_i) + diag(motor inertia),
- C from the Christoffel symbols of D, C_kj = Σ_i ½(∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k) dq_i,
  so that Ḋ − 2C is skew-symmetric,
- G = ∂V/∂q = −Σ_i m_i Jv_iᵀ g, V the potential energy, g the base-frame gravity vector,
- F = viscous·dq + coulomb·tanh(dq/smoothing).

Parameter vector ``p``: every link parameter that is non-zero in the robot file is a symbol, in this
order per link (link 1 first): ``a, d, mass, com.x, com.y, com.z, inertia.ixx, inertia.iyy,
inertia.izz, inertia.ixy, inertia.ixz, inertia.iyz, motor_inertia, viscous, coulomb, smoothing``,
named ``link<i>.<field>``. A zero in the file is a structural zero (it keeps expressions small and
cannot be varied); α, the θ offsets (and d offsets of prismatic joints only through ``d``) and
gravity are fixed. ``smoothing`` is a parameter only where ``coulomb`` is non-zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .kinematics import chain_kinematics, link_jacobians
from .robot import Robot

PARAM_FIELDS = ("a", "d", "mass", "com.x", "com.y", "com.z", "inertia.ixx", "inertia.iyy", "inertia.izz",
                "inertia.ixy", "inertia.ixz", "inertia.iyz", "motor_inertia", "viscous", "coulomb", "smoothing")


def link_values(robot: Robot, i: int) -> dict[str, float]:
    """The numeric values of link ``i``'s (0-based) parameters, keyed by ``PARAM_FIELDS``."""
    l = robot.links[i]
    vals = [l.a, l.d, l.mass, *l.com, *l.inertia, l.motor_inertia, l.viscous, l.coulomb, l.smoothing]
    return dict(zip(PARAM_FIELDS, vals))


@dataclass
class Parameters:
    """The layout of ``p``: names, SymPy symbols and the robot file's values, in order."""

    names: list[str]
    symbols: list[sp.Symbol]
    values: list[float]

    def index(self, name: str) -> int:
        """Position of parameter ``name`` in ``p``."""
        return self.names.index(name)


def robot_parameters(robot: Robot) -> tuple[Parameters, list[dict[str, sp.Expr]]]:
    """Build the parameter vector of ``robot`` and, per link, the expression of each field (a symbol, or 0)."""
    names, syms, vals, per_link = [], [], [], []
    for i in range(robot.n):
        v = link_values(robot, i)
        fields = {}
        for f in PARAM_FIELDS:
            free = v[f] != 0.0 and not (f == "smoothing" and v["coulomb"] == 0.0)
            if free:
                name = f"link{i + 1}.{f}"
                s = sp.Symbol(name.replace(".", "_"), real=True)
                names.append(name), syms.append(s), vals.append(float(v[f]))
                fields[f] = s
            else:
                fields[f] = sp.Float(v[f]) if f == "smoothing" else sp.Integer(0)
        per_link.append(fields)
    return Parameters(names, syms, vals), per_link


@dataclass
class SymbolicDynamics:
    """D, C, G, F of a robot as SymPy matrices in q, dq and the parameter symbols."""

    robot: Robot
    q: list[sp.Symbol]
    dq: list[sp.Symbol]
    params: Parameters
    D: sp.Matrix
    C: sp.Matrix
    G: sp.Matrix
    F: sp.Matrix


def derive(robot: Robot) -> SymbolicDynamics:
    """Derive the Euler–Lagrange matrices of ``robot`` symbolically (no ``simplify``; sharing of
    identical subexpressions is kept by the SymPy→CasADi translation)."""
    n = robot.n
    q = [sp.Symbol(f"q{i + 1}", real=True) for i in range(n)]
    dq = [sp.Symbol(f"dq{i + 1}", real=True) for i in range(n)]
    params, fields = robot_parameters(robot)
    kin = chain_kinematics(robot, q, sp.sin, sp.cos,
                           lengths=[(f["a"], f["d"]) for f in fields],
                           coms=[(f["com.x"], f["com.y"], f["com.z"]) for f in fields])
    D = sp.zeros(n, n)
    G = sp.zeros(n, 1)
    g = [sp.Float(x) if x != 0 else 0 for x in robot.gravity]
    for i in range(n):
        f = fields[i]
        Jv, Jw = link_jacobians(robot, kin, i)
        Jv, Jw = sp.Matrix(Jv), sp.Matrix(Jw)
        R = sp.Matrix(kin.R[i])
        I = sp.Matrix([[f["inertia.ixx"], f["inertia.ixy"], f["inertia.ixz"]],
                       [f["inertia.ixy"], f["inertia.iyy"], f["inertia.iyz"]],
                       [f["inertia.ixz"], f["inertia.iyz"], f["inertia.izz"]]])
        if f["mass"] != 0:
            D += f["mass"] * (Jv.T * Jv)
            G -= f["mass"] * (Jv.T * sp.Matrix(g))
        if any(x != 0 for x in I):
            Jl = R.T * Jw  # angular velocity Jacobian in the link frame
            D += Jl.T * I * Jl
        D[i, i] += f["motor_inertia"]
    dD = [[[sp.diff(D[a, b], q[k]) if b >= a else None for k in range(n)] for b in range(n)] for a in range(n)]

    def dDdq(a, b, k):
        return dD[a][b][k] if b >= a else dD[b][a][k]

    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sum(sp.Rational(1, 2) * (dDdq(k, j, i) + dDdq(k, i, j) - dDdq(i, j, k)) * dq[i]
                          for i in range(n))
    F = sp.Matrix([f["viscous"] * dq[i] + f["coulomb"] * sp.tanh(dq[i] / f["smoothing"])
                   for i, f in enumerate(fields)])
    return SymbolicDynamics(robot, q, dq, params, D, C, G, F)

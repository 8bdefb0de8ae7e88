"""The physically consistent full set of a fit (:func:`consistent`, from :mod:`.estimate`'s least squares): every
body's pseudo-inertia J = [[Σ, h], [hᵀ, m]] (Σ = ½ tr(I) 1 − I; Wensing, Kim & Slotine 2017) positive semidefinite, friction and motor inertia ≥ 0, nearest the
data: minimise ‖R A π − Qᵀ y_w‖²/‖y_w‖² (the weighted base fit in its triangular form, β = A π) plus
1e-9 ‖N Nᵀ(π − π₀)‖²/‖π₀‖² (π₀ the input robot's, N an orthonormal basis of A's null space), which picks the
parameters the data cannot see nearest the input robot without moving the identifiable ones. J ⪰ 0 is written
J(π) = U Uᵀ with U upper triangular, diagonal ≥ 0 (the Cholesky factor of Rucker & Wensing 2022's log-Cholesky
parameterisation, its logarithms left out), as equality constraints in (π, U), solved by CasADi's own IPOPT (no
new dependency, exact Hessians). The bodies are then taken from U Uᵀ, so J ⪰ 0 holds exactly. IPOPT on the
unconstrained log-Cholesky form (θ ↦ π) crawled on the UR5 (437 iterations for 5e-4 relative error in β on noiseless
data: the exponentials make the problem badly scaled); with π among the variables the objective is a convex
quadratic and IPOPT converges in tens of iterations. It starts from π₀ moved by the least change that fits β
exactly, each body made positive definite where it is not. The same problem (:func:`consistent_fit`) gives a payload
on a known arm its consistent estimate: one body (mass ≥ 1e-6 kg), the friction ≥ 0, A = 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from armgen.derive.identification.base import BaseParameters
from armgen.derive.identification.estimate import LeastSquares

REGULARISATION = 1e-9


def pseudo_inertia(pi10) -> np.ndarray:
    """The 4x4 pseudo-inertia [[Σ, h], [hᵀ, m]] (Σ = ½ tr(I) 1 − I, I about the frame's origin) of ten barycentric
    parameters; positive semidefinite exactly when the parameters are those of a physical mass distribution."""
    m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz = (float(x) for x in pi10)
    I = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def barycentric_of_pseudo(J: np.ndarray) -> np.ndarray:
    """The ten barycentric parameters of a 4x4 pseudo-inertia (inverse of :func:`pseudo_inertia`)."""
    S = J[:3, :3]
    I = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], J[0, 3], J[1, 3], J[2, 3], I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


@dataclass
class Consistent:
    """The physically consistent full set: ``pi`` and IPOPT's ``status``."""

    pi: np.ndarray
    status: str
    success: bool = field(default=True)


def consistent(base: BaseParameters, n: int, friction: bool, ls: LeastSquares, prior: np.ndarray) -> Consistent:
    """The physically consistent full π of a robot nearest the data (module docstring): ``ls`` the weighted
    least-squares fit of the base parameters (its R, Qᵀ y_w and ‖y_w‖²), ``prior`` the input robot's π; bodies
    first (ten parameters each), then (with ``friction``) viscous, Coulomb and motor inertia per joint, ≥ 0."""
    P = len(base.names)
    A = np.zeros((base.rank, P))
    A[np.arange(base.rank), list(base.independent)] = 1.0
    if base.dependent:
        A[:, list(base.dependent)] = base.K
    return consistent_fit(A, ls, prior, bodies=[10 * i for i in range(n)],
                          nonnegative=range(10 * n, P) if friction else ())


def consistent_fit(A: np.ndarray, ls: LeastSquares, prior: np.ndarray, bodies, nonnegative=(),
                   min_mass: float = 0.0) -> Consistent:
    """The π nearest the data with β = A π (``ls`` the weighted least-squares fit of β: its R, Qᵀ y_w and ‖y_w‖²)
    whose bodies (the ten barycentric parameters at each offset in ``bodies``) have positive semidefinite
    pseudo-inertias and mass ≥ ``min_mass`` (kg), the entries ``nonnegative`` ≥ 0, and where the data say nothing,
    nearest ``prior`` (module docstring). The one definition of the consistent fit: the full robot
    (:func:`consistent`) and a payload on a known arm use it."""
    import casadi as ca
    R, target, scale = ls.R, ls.target, max(ls.scale, 1e-300)
    P = A.shape[1]
    bodies, nonnegative = [int(b) for b in bodies], [int(k) for k in nonnegative]
    nb = len(bodies)
    prior = np.asarray(prior, float)
    # the start: the prior moved by the least change that fits the unconstrained optimum exactly (then, where that
    # is physically consistent, it is the answer up to the regularisation), each body's pseudo-inertia that is not
    # positive definite replaced by its nearest positive definite one (eigenvalues raised to 1e-6 of the largest)
    start = prior + np.linalg.pinv(A) @ (ls.beta - A @ prior)
    start[nonnegative] = np.maximum(start[nonnegative], 0.0)
    for b in bodies:
        start[b:b + 10] = _positive_body(start[b:b + 10], min_mass)
    # the regularisation acts on the null space of A only (what the data cannot see; none for a payload, whose
    # ten parameters and friction are all identifiable), scaled by the prior's norm, or (a zero prior) the start's
    ref = float(prior @ prior) if float(prior @ prior) > 0 else max(float(start @ start), 1e-300)
    sv, V = np.linalg.svd(A, full_matrices=True)[1:]
    N = V[int(np.sum(sv > 1e-10 * max(float(sv[0]), 1e-300))):].T if len(sv) else np.eye(P)
    # variables: π itself and, per body, an upper triangular U (diagonal ≥ 0) with J(π) = U Uᵀ (so J ⪰ 0;
    # U's last diagonal entry is √m, bounded below by √min_mass)
    pi = ca.SX.sym("pi", P)
    u = ca.SX.sym("u", 10 * nb)
    g, x0u, lbu = [], [], []
    for i, b in enumerate(bodies):
        ui = u[10 * i:10 * i + 10]
        U = ca.SX.zeros(4, 4)
        for k, (r, c) in enumerate(_UPPER):
            U[r, c] = ui[k]
        D = _pseudo_sx(pi[b:b + 10]) - ca.mtimes(U, U.T)
        g += [D[r, c] for r, c in _UPPER]
        x0u.append(_cholesky_upper(start[b:b + 10], min_mass))
        lbu += [(math.sqrt(min_mass) if r == 3 else 0.0) if r == c else -np.inf for r, c in _UPPER]
    g = ca.vertcat(*g)
    beta = ca.mtimes(ca.DM(A), pi)
    e = ca.mtimes(ca.DM(R), beta) - ca.DM(target)
    d = ca.mtimes(ca.DM(N.T), pi - ca.DM(prior))
    f = ca.dot(e, e) / scale + REGULARISATION * ca.dot(d, d) / ref
    lbp = [-np.inf] * P
    for k in nonnegative:
        lbp[k] = 0.0
    x = ca.vertcat(pi, u)
    solver = ca.nlpsol("consistent", "ipopt", {"x": x, "f": f, "g": g},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.max_iter": 500,
                        "ipopt.tol": 1e-14, "ipopt.bound_relax_factor": 0.0})
    sol = solver(x0=np.concatenate([start] + x0u), lbx=lbp + lbu, ubx=[np.inf] * (P + 10 * nb), lbg=0, ubg=0)
    stats = solver.stats()
    x_opt = np.ravel(np.array(sol["x"]))
    value = x_opt[:P].copy()
    for i, b in enumerate(bodies):   # each body from its U: J = U Uᵀ exactly, PSD whatever the tolerance
        U = np.zeros((4, 4))
        for k, (r, c) in enumerate(_UPPER):
            U[r, c] = x_opt[P + 10 * i + k]
        U[3, 3] = max(U[3, 3], math.sqrt(min_mass))
        value[b:b + 10] = barycentric_of_pseudo(U @ U.T)
    value[nonnegative] = np.maximum(value[nonnegative], 0.0)
    return Consistent(value, str(stats.get("return_status", "")), bool(stats.get("success", False)))


_UPPER = [(r, c) for r in range(4) for c in range(r, 4)]


def _pseudo_sx(b):
    import casadi as ca
    m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz = (b[k] for k in range(10))
    tr = 0.5 * (Ixx + Iyy + Izz)
    return ca.vertcat(ca.horzcat(tr - Ixx, -Ixy, -Ixz, hx), ca.horzcat(-Ixy, tr - Iyy, -Iyz, hy),
                      ca.horzcat(-Ixz, -Iyz, tr - Izz, hz), ca.horzcat(hx, hy, hz, m))


def _positive_body(pi10, min_mass: float = 0.0) -> np.ndarray:
    """``pi10`` if its pseudo-inertia is positive definite with mass ≥ ``min_mass``, else the body of the nearest
    such pseudo-inertia (eigenvalues below 1e-6 of the largest raised to it; the mass to ``min_mass``)."""
    J = pseudo_inertia(pi10)
    w, V = np.linalg.eigh(J)
    floor = 1e-6 * max(float(np.max(np.abs(w))), 1e-300)
    if w[0] >= floor and J[3, 3] >= min_mass:
        return np.asarray(pi10, float)
    J = (V * np.maximum(w, floor)) @ V.T
    J[3, 3] = max(J[3, 3], min_mass + floor)
    return barycentric_of_pseudo(J)


def _cholesky_upper(pi10, min_mass: float = 0.0) -> list:
    """The upper triangular U (entries in ``_UPPER`` order) with U Uᵀ the pseudo-inertia of ``pi10`` (shifted to be
    positive definite, and its mass to at least ``min_mass``, where it is not)."""
    J = pseudo_inertia(pi10)
    w = np.linalg.eigvalsh(J)
    eps = 1e-9 * max(1.0, float(np.max(np.abs(w))))
    if w[0] < eps:
        J = J + (eps - w[0]) * np.eye(4)
    if J[3, 3] < min_mass:
        J[3, 3] = min_mass + eps
    E = np.eye(4)[::-1]
    U = E @ np.linalg.cholesky(E @ J @ E) @ E
    return [float(U[r, c]) for r, c in _UPPER]

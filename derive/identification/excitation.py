"""Excitation motions: a periodic Fourier series per joint (Swevers, Ganseman, Tükel, De Schutter & Van Brussel 1997)
that makes the base-parameter fit well conditioned.

Joint j follows q_j(t) = c_j + s_j Σ_k (a_jk sin(k ω_f t) + b_jk cos(k ω_f t)), k = 1 … K, ω_f = 2π / period. For any
coefficients (a, b), the scale s_j and centre c_j put the motion inside the joint's limits shrunk by the margin:
positions in [lower + margin·(upper − lower)/2, upper − margin·(upper − lower)/2] (a joint without position limits:
±π around 0), |dq_j| ≤ (1 − margin)·velocity limit, |ddq_j| ≤ (1 − margin)·acceleration limit, on a grid of
``GRID`` points per period (the largest of the three constraints sets s_j, so the motion uses its limits fully).
The objective is the condition number of the base regressor Y_b stacked over the grid with each column scaled to
unit norm (so that units do not count), log-minimised over (a, b) by L-BFGS (gradients: CasADi's reverse mode through the motion and the regressor, and
the extreme singular vectors),
started from each of the ``LOCAL_RUNS`` best of ``STARTS`` random-phase motions (the best result kept). :func:`random_condition` gives the median over random-phase
motions (the same limits and scaling) for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armgen.derive.errors import InputError
from armgen.derive.identification.base import BaseParameters
from armgen.derive.identification.regressor import Regressor

GRID = 100
STARTS = 10
LOCAL_RUNS = 3
DEFAULT_PERIOD = 10.0
DEFAULT_HARMONICS = 5
DEFAULT_MARGIN = 0.1
FREE_RANGE = math.pi


@dataclass(frozen=True)
class Limits:
    """Per joint: position range (lower, upper), velocity and acceleration limits (margins applied)."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def excitation_limits(robot, max_acceleration=None, max_velocity=None, margin: float = DEFAULT_MARGIN) -> Limits:
    """The limits an excitation keeps (module docstring): the robot's, ``max_acceleration`` (rad/s², one number or
    one per joint) where it gives none or a higher one, ``max_velocity`` likewise. Raises :class:`InputError` for a
    joint without an acceleration or velocity limit from either."""
    n = robot.n
    if not (isinstance(margin, (int, float)) and 0.0 <= margin < 1.0):
        raise InputError(f"must be in [0, 1) (got {margin!r})", field="margin")

    def per_joint(value, what):
        if value is None:
            return [None] * n
        v = np.broadcast_to(np.asarray(value, float), (n,)) if np.ndim(value) == 0 or len(value) == n else None
        if v is None or not np.all(np.isfinite(v)) or not np.all(v > 0):
            raise InputError(f"must be one positive number or {n} (got {value!r})", field=what)
        return list(v)

    acc, vel = per_joint(max_acceleration, "max_acceleration"), per_joint(max_velocity, "max_velocity")
    lo, hi, v, a = [], [], [], []
    for j, link in enumerate(robot.links):
        L = link.limits
        l = L.lower if L.lower is not None else -FREE_RANGE
        u = L.upper if L.upper is not None else FREE_RANGE
        half = 0.5 * (u - l) * margin
        lo.append(l + half)
        hi.append(u - half)
        vv = [x for x in (L.velocity, vel[j]) if x is not None]
        aa = [x for x in (L.acceleration, acc[j]) if x is not None]
        if not vv:
            raise InputError(f"{robot.label(j)} has no velocity limit: give max_velocity", field="max_velocity")
        if not aa:
            raise InputError(f"{robot.label(j)} has no acceleration limit: give max_acceleration (rad/s²)",
                             field="max_acceleration")
        v.append((1 - margin) * min(vv))
        a.append((1 - margin) * min(aa))
    return Limits(np.array(lo), np.array(hi), np.array(v), np.array(a))


@dataclass(frozen=True)
class Excitation:
    """An excitation motion: per joint ``centre`` (rad) and the scaled coefficients ``a``, ``b`` (n x K, rad) of
    sin and cos of k ω_f t, its ``period`` (s), the ``condition`` number of its column-scaled base regressor and
    ``random`` the median of random Fourier motions' under the same limits."""

    period: float
    centre: np.ndarray
    a: np.ndarray
    b: np.ndarray
    condition: float
    random: float

    def values(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, dq, ddq at times ``t`` (each len(t) x n)."""
        return _series(np.asarray(t, float), self.period, self.centre, self.a, self.b)


def _series(t, period, centre, a, b):
    K = a.shape[1]
    w = 2 * math.pi / period * np.arange(1, K + 1)
    S, C = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    q = centre + S @ a.T + C @ b.T
    dq = (C * w) @ a.T - (S * w) @ b.T
    ddq = -(S * w ** 2) @ a.T - (C * w ** 2) @ b.T
    return q, dq, ddq


def feasible(coef: np.ndarray, n: int, K: int, period: float, limits: Limits):
    """(centre, a, b) of raw coefficients ``coef`` (2·n·K) scaled and centred into ``limits`` (module docstring)."""
    a, b = coef[:n * K].reshape(n, K), coef[n * K:].reshape(n, K)
    t = np.arange(GRID) * (period / GRID)
    q, dq, ddq = _series(t, period, np.zeros(n), a, b)
    span = np.maximum(q.max(0) - q.min(0), 1e-300)
    s = np.min([(limits.upper - limits.lower) / span, limits.velocity / np.maximum(np.abs(dq).max(0), 1e-300),
                limits.acceleration / np.maximum(np.abs(ddq).max(0), 1e-300)], axis=0)
    centre = 0.5 * (limits.upper + limits.lower) - s * 0.5 * (q.max(0) + q.min(0))
    return centre, a * s[:, None], b * s[:, None]


def condition_number(reg: Regressor, base: BaseParameters, period, centre, a, b) -> float:
    """The condition number of the column-scaled base regressor stacked over the grid."""
    t = np.arange(GRID) * (period / GRID)
    W = base.columns(reg.stacked(*_series(t, period, centre, a, b)))
    norms = np.linalg.norm(W, axis=0)
    if np.any(norms == 0):
        return math.inf
    s = np.linalg.svd(W / norms, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def random_phase(n: int, K: int, rng) -> np.ndarray:
    """Raw coefficients of a random-phase Fourier motion: every harmonic of every joint with the same amplitude and
    a uniformly random phase (a multisine; :func:`feasible` then scales it into the limits)."""
    phase = rng.uniform(0, 2 * math.pi, (n, K))
    return np.concatenate([np.cos(phase).ravel(), np.sin(phase).ravel()])


def random_condition(reg, base, limits, period, K, count=10, seed=1) -> float:
    """The median condition number of ``count`` random-phase Fourier motions (:func:`random_phase`) under the same
    limits and scaling."""
    rng = np.random.default_rng(seed)
    n = reg.robot.n
    return float(np.median([condition_number(reg, base, period, *feasible(random_phase(n, K, rng), n, K, period,
                                                                           limits)) for _ in range(count)]))


def _symbolic(reg: Regressor, base: BaseParameters, limits: Limits, period: float, K: int):
    """CasADi Functions of the raw coefficients c: ``W(c)`` the stacked base regressor of :func:`feasible`'s motion
    over the grid (rows in any order: the condition number does not see it) and ``grad(c, G)`` = (∂W/∂c)ᵀ G (one
    reverse sweep)."""
    import casadi as ca
    n, P = reg.robot.n, reg.n_params
    c = ca.MX.sym("c", 2 * n * K)
    a = ca.reshape(c[:n * K], K, n).T
    b = ca.reshape(c[n * K:], K, n).T
    t = np.arange(GRID) * (period / GRID)
    w = 2 * math.pi / period * np.arange(1, K + 1)
    S, C = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    q = ca.mtimes(ca.DM(S), a.T) + ca.mtimes(ca.DM(C), b.T)                 # GRID x n
    dq = ca.mtimes(ca.DM(C * w), a.T) - ca.mtimes(ca.DM(S * w), b.T)
    ddq = -ca.mtimes(ca.DM(S * w ** 2), a.T) - ca.mtimes(ca.DM(C * w ** 2), b.T)
    cols_q, cols_dq, cols_ddq = [], [], []
    for j in range(n):
        hi, lo = ca.mmax(q[:, j]), ca.mmin(q[:, j])
        sj = ca.fmin(ca.fmin((limits.upper[j] - limits.lower[j]) / (hi - lo),
                             limits.velocity[j] / ca.mmax(ca.fabs(dq[:, j]))),
                     limits.acceleration[j] / ca.mmax(ca.fabs(ddq[:, j])))
        centre = 0.5 * (limits.upper[j] + limits.lower[j]) - sj * 0.5 * (hi + lo)
        cols_q.append(centre + sj * q[:, j])
        cols_dq.append(sj * dq[:, j])
        cols_ddq.append(sj * ddq[:, j])
    Q, DQ, DDQ = (ca.horzcat(*x).T for x in (cols_q, cols_dq, cols_ddq))      # n x GRID
    out = reg.function.map(GRID)(Q, DQ, DDQ)                                     # n x (GRID·P)
    Wt = ca.reshape(out.T, P, GRID * n)                                          # row j: parameter j
    W = Wt[list(base.independent), :].T
    G = ca.MX.sym("G", W.shape[0], W.shape[1])
    return (ca.Function("W", [c], [W]),
            ca.Function("grad", [c, G], [ca.jtimes(W, c, G, True)]))


def _log_condition_and_gradient(Wf, gf, c):
    """log cond of the column-scaled W(c) and its gradient in c (singular vectors of the extreme singular values)."""
    W = np.array(Wf(c))
    D = np.linalg.norm(W, axis=0)
    if np.any(D == 0):
        return 1e3, np.zeros_like(c)
    Ws = W / D
    U, s, Vt = np.linalg.svd(Ws, full_matrices=False)
    if s[-1] <= 0:
        return 1e3, np.zeros_like(c)
    Gs = np.outer(U[:, 0], Vt[0]) / s[0] - np.outer(U[:, -1], Vt[-1]) / s[-1]
    G = Gs / D - W * (np.sum(Gs * W, axis=0) / D ** 3)
    return float(math.log(s[0] / s[-1])), np.ravel(np.array(gf(c, G)))


def optimise(reg: Regressor, base: BaseParameters, limits: Limits, period: float = DEFAULT_PERIOD,
             harmonics: int = DEFAULT_HARMONICS, seed: int = 0, max_iterations: int = 200) -> Excitation:
    """The excitation of least condition number (module docstring)."""
    from scipy.optimize import minimize
    if not (isinstance(harmonics, int) and not isinstance(harmonics, bool) and 1 <= harmonics <= 20):
        raise InputError(f"must be an integer in [1, 20] (got {harmonics!r})", field="harmonics")
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise InputError(f"must be a positive time in s (got {period!r})", field="period")
    n, K = reg.robot.n, int(harmonics)
    Wf, gf = _symbolic(reg, base, limits, float(period), K)
    rng = np.random.default_rng(seed)
    starts = [random_phase(n, K, rng) for _ in range(STARTS)]
    starts.sort(key=lambda c: _log_condition_and_gradient(Wf, gf, c)[0])
    best = None
    for x0 in starts[:LOCAL_RUNS]:
        res = minimize(lambda c: _log_condition_and_gradient(Wf, gf, c), x0, jac=True, method="L-BFGS-B",
                       options={"maxiter": max_iterations})
        if best is None or res.fun < best.fun:
            best = res
    centre, a, b = feasible(best.x, n, K, period, limits)
    return Excitation(float(period), centre, a, b, condition_number(reg, base, period, centre, a, b),
                      random_condition(reg, base, limits, period, K))

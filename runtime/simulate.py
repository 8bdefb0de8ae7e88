"""CVODES integration of a closed loop on the output grid t_k = k·dt (SPEC §6).

The horizon is integrated in chunks of output samples, each a call of one CasADi ``cvodes``
integrator with the chunk's start time as a parameter. A failure in a chunk keeps every sample
already computed: :class:`IntegrationError` carries the partial trajectory and the time reached.
"""

from __future__ import annotations

import re
import sys
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from armgen.derive.closed_loop import ClosedLoop
from armgen.derive.errors import IntegrationError

CHUNK = 500  # output samples per integrator call (5 s at dt = 0.01 s)


@dataclass
class Trajectory:
    """Samples of a closed-loop run. Arrays are (samples, joints); ``theta_norm`` is ‖Θ̂‖₂."""

    scheme: str
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_d: np.ndarray
    dq_d: np.ndarray
    tau: np.ndarray
    u: np.ndarray
    theta_norm: np.ndarray
    wall_time: float = 0.0
    stats: dict = field(default_factory=dict)
    complete: bool = True
    error: str | None = None


def _integrator(ode_fn: ca.Function, nx: int, npar: int, m: int, dt: float, rtol: float, atol: float,
                max_steps: int):
    x, p, t, t0 = ca.MX.sym("x", nx), ca.MX.sym("p", npar), ca.MX.sym("t"), ca.MX.sym("t0")
    dae = {"x": x, "p": ca.vertcat(p, t0), "t": t, "ode": ode_fn(t + t0, x, p)}
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps, "linear_solver": "csparse",
            "newton_scheme": "direct", "disable_internal_warnings": True, "print_stats": False,
            "show_eval_warnings": False, "regularity_check": False}
    return ca.integrator("closed_loop", "cvodes", dae, 0.0, list(np.arange(1, m + 1) * dt), opts)


def describe_cvodes_error(exc: Exception, max_steps: int) -> str:
    """A readable reason for a CVODES failure (CasADi's message names a C++ source line)."""
    text = str(exc)
    found = re.search(r"CV_[A-Z_]+", text)
    for code, why in (("CV_TOO_MUCH_WORK", f"more than {max_steps} internal steps between two output samples "
                                           "(stiff or nearly discontinuous dynamics, e.g. a tiny friction smoothing)"),
                      ("CV_ERR_FAILURE", "repeated error-test failures (the solution varies too fast)"),
                      ("CV_CONV_FAILURE", "repeated Newton convergence failures"),
                      ("RHSFUNC", "the right-hand side returned NaN or inf"),
                      ("non-finite", "the state became NaN or infinite")):
        if code in text:
            return f"{found.group(0) if found else code}: {why}"
    return text.strip().splitlines()[-1] if text.strip() else "CVODES failed"


def _advance(cache, rhs, x, p, k, m, dt, rtol, atol, max_steps) -> np.ndarray:
    """Integrate m output steps from sample k; returns the m new states (rows)."""
    if m not in cache:
        cache[m] = _integrator(rhs, x.size, p.size, m, dt, rtol, atol, max_steps)
    res = cache[m](x0=x, p=np.concatenate([p, [k * dt]]))
    xf = np.asarray(res["xf"]).T
    if not np.all(np.isfinite(xf)):
        raise RuntimeError("non-finite state")
    return xf


def simulate(cl: ClosedLoop, horizon: float, dt: float, *, rhs: ca.Function | None = None,
             p: np.ndarray | None = None, x0: np.ndarray | None = None, rtol: float = 1e-8,
             atol: float = 1e-8, max_steps: int = 100000, progress: bool = False,
             out: ca.Function | None = None) -> Trajectory:
    """Integrate ``cl`` from t = 0 to ``horizon`` (s), sampling every ``dt`` (s).

    ``rhs``/``out`` replace the in-memory Functions (e.g. compiled ones with the same signature);
    ``p``/``x0`` replace the closed loop's parameter values and initial state. Raises
    :class:`IntegrationError` (with ``partial``, the trajectory so far) when CVODES fails.
    """
    rhs = rhs if rhs is not None else cl.rhs
    out = out if out is not None else cl.out
    p = np.asarray(cl.p_value if p is None else p, dtype=float)
    x = np.asarray(cl.x0 if x0 is None else x0, dtype=float)
    N = int(round(horizon / dt))
    nx = x.size
    X = np.empty((N + 1, nx))
    X[0] = x
    cache: dict[int, ca.Function] = {}
    start = time.perf_counter()
    k = 0
    error = None
    while k < N:
        m = min(CHUNK, N - k)
        try:
            X[k + 1:k + m + 1] = _advance(cache, rhs, X[k], p, k, m, dt, rtol, atol, max_steps)
        except RuntimeError:
            # redo the failed chunk one output step at a time: keep every sample CVODES reached
            for _ in range(m):
                try:
                    X[k + 1] = _advance(cache, rhs, X[k], p, k, 1, dt, rtol, atol, max_steps)[0]
                except RuntimeError as exc:
                    error = describe_cvodes_error(exc, max_steps)
                    break
                k += 1
            if error is not None:
                break
            continue
        k += m
        if progress and sys.stderr.isatty():
            print(f"\r  {cl.scheme}: t = {k * dt:7.2f} / {N * dt:.2f} s", end="", file=sys.stderr, flush=True)
    if progress:
        print(("" if sys.stderr.isatty() else f"  {cl.scheme}: t = {k * dt:.2f} / {N * dt:.2f} s")
              + f" ({time.perf_counter() - start:.1f} s)", file=sys.stderr)
    wall = time.perf_counter() - start
    traj = _trajectory(cl, out, X[:k + 1], np.arange(k + 1) * dt, p, wall)
    if error is not None:
        traj.complete, traj.error = False, error
        raise IntegrationError(f"CVODES failed in scheme {cl.scheme}: {error}", t_fail=k * dt, partial=traj)
    return traj


def _trajectory(cl: ClosedLoop, out: ca.Function, X: np.ndarray, t: np.ndarray, p: np.ndarray,
                wall: float) -> Trajectory:
    M, n = cl.n_theta, cl.n
    fm = out.map(len(t))
    tau, q_d, dq_d, u = (np.asarray(v).T for v in fm(t[None, :], X.T, np.repeat(p[:, None], len(t), axis=1)))
    return Trajectory(cl.scheme, t, X[:, M:M + n], X[:, M + n:], q_d, dq_d, tau, u,
                      np.linalg.norm(X[:, :M], axis=1) if M else np.zeros(len(t)), wall)

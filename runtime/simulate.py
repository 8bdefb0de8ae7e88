"""CVODES integration of a closed loop on the output grid t_k = k·dt (docs/conventions.md §5).

The whole horizon is one call of a CasADi ``cvodes`` integrator through ``Function.buffer()``:
CVODES writes each output sample straight into a NumPy array as it reaches it, so a failure keeps
every sample already computed (:class:`IntegrationError` carries the partial trajectory and the
time reached) and no DM is converted. BDF order is capped at 4 (``MAX_ORDER``): on the stiff
high-gain closed loops BDF5 fails more error tests and takes more steps (benchmarks/why_steps.py).
CasADi's regularity check stops CVODES at the first NaN or inf of the right-hand side (without it
CVODES retried up to ``max_steps`` times per sample: minutes for the 629-state loops).
"""

from __future__ import annotations

import re
import time
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from armgen.derive.errors import InputError, IntegrationError

from armgen.runtime.interrupts import noticing
from armgen.runtime.progress import ProgressLine, reached_line  # noqa: F401 - reached_line: re-exported
from armgen.runtime.quiet import held_output
from armgen.runtime.trajectory import Trajectory  # noqa: F401 - re-exported: where runs' samples are defined

if TYPE_CHECKING:  # pragma: no cover
    from armgen.derive.control.closed_loop import ClosedLoop


MAX_ORDER = 4  # BDF order cap (CVODES default 5)


def cvodes_options(rtol: float, atol: float, max_steps: int, **extra) -> dict:
    """The options of every CVODES integrator armgen makes (continuous runs, the sampled loop's plant across a
    sample): relative and absolute tolerances (a study's ``rtol``, ``atol``), at most ``max_steps`` internal
    steps per output, BDF order at most :data:`MAX_ORDER`, a direct sparse Newton solve (csparse), CasADi's
    regularity check on (the first NaN or inf stops CVODES), its warnings and statistics not printed.
    ``extra`` adds to or overrides them (``max_step_size``, ``max_order``)."""
    return {"abstol": atol, "reltol": rtol, "max_num_steps": max_steps, "max_order": MAX_ORDER,
            "linear_solver": "csparse", "newton_scheme": "direct", "disable_internal_warnings": True,
            "print_stats": False, "show_eval_warnings": False, "regularity_check": True, **extra}


def cvodes_integrator(ode_fn: ca.Function, nx: int, npar: int, N: int, dt: float, rtol: float, atol: float,
                      max_steps: int, *, t0: float = 0.0, grid: list[float] | None = None,
                      **options) -> ca.Function:
    """armgen's CVODES integrator of dx/dt = ode_fn(t, x, p) (``nx`` states, ``npar`` parameters) from
    t = ``t0``, with outputs at t_k = k·dt (s), k = 1..N (or at the times ``grid``); ``max_steps`` internal steps
    between two outputs. ``options`` add to or override the CVODES options."""
    grid = list(np.arange(1, N + 1) * dt) if grid is None else grid
    opts = cvodes_options(rtol, atol, max_steps, **options)
    x, p, t = ca.MX.sym("x", nx), ca.MX.sym("p", npar), ca.MX.sym("t")
    dae = {"x": x, "p": p, "t": t, "ode": ode_fn(t, x, p)}
    return ca.integrator("closed_loop", "cvodes", dae, t0, grid, opts)


def integration_segments(N: int, dt: float, breakpoints) -> list[tuple[float, float, int, int]]:
    """The pieces CVODES integrates in turn on the output grid t_k = k·dt, k = 0…N, stopped and restarted at every
    breakpoint inside (0, N·dt) (a jump of the desired acceleration or of the disturbance): per piece (its start
    time and end time (s), the first and last output index it writes)."""
    T = N * dt
    stops = sorted({float(b) for b in breakpoints if 1e-12 * T < b < T * (1 - 1e-12)}) + [T]
    out, t_a, k_done = [], 0.0, 0
    for b in stops:
        k_hi = min(N, int(np.floor(b / dt + 1e-9)))
        between = abs(k_hi * dt - b) > 1e-9 * max(1.0, b)
        if k_hi > k_done or between:
            out.append((t_a, b, k_done + 1, k_hi))
        t_a, k_done = b, k_hi
    return out


def describe_cvodes_error(exc: Exception | str, max_steps: int) -> str:
    """A readable reason for a CVODES failure (CasADi's message names a C++ source line)."""
    text = str(exc)
    found = re.search(r"CV_[A-Z_]+", text)
    for code, why in (("CV_TOO_MUCH_WORK", f"more than {max_steps} internal steps between two output samples "
                                           "(stiff or nearly discontinuous dynamics, e.g. a tiny friction smoothing)"),
                      ("CV_ERR_FAILURE", "repeated error-test failures (the solution varies too fast)"),
                      ("CV_CONV_FAILURE", "repeated Newton convergence failures"),
                      ("RHSFUNC", "the right-hand side could not be evaluated (NaN or inf in dx/dt)"),
                      ("non-finite", "the state became NaN or infinite")):
        if code in text:
            return f"{found.group(0) if found else code}: {why}"
    return text.strip().splitlines()[-1] if text.strip() else "CVODES failed"


def integrate_into(integrator: ca.Function, x0: np.ndarray, p: np.ndarray, X: np.ndarray) -> tuple[str | None, dict]:
    """Run ``integrator`` (from :func:`cvodes_integrator`) from ``x0``: CVODES writes output sample k
    into row k of ``X`` (N x nx, C order) as it reaches it, so after a failure the rows reached are
    filled and the rest keep what they held. Returns (CVODES error text or None, CVODES statistics).

    A signal whose Python handler raises (Ctrl-C: ``KeyboardInterrupt``; the CLI's SIGTERM/SIGHUP:
    :class:`armgen.runtime.interrupts.Terminated`; a SIGALRM handler's ``TimeoutError``) raises that exception:
    in the main thread CasADi turns it into a right-hand-side failure, CV_RHSFUNC_FAIL, which would otherwise
    read as a numerical failure (:func:`armgen.runtime.interrupts.noticing`). What CasADi prints while the call
    fails (``rhs failed: KeyboardInterrupt``) is dropped: the caller reports the failure
    (:func:`armgen.runtime.quiet.held_output`)."""
    buf, trigger = integrator.buffer()
    x0, p = np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(p, dtype=float)
    buf.set_arg(integrator.index_in("x0"), memoryview(x0))
    buf.set_arg(integrator.index_in("p"), memoryview(p))
    buf.set_res(integrator.index_out("xf"), memoryview(X))
    with noticing():
        try:
            with held_output():
                trigger()
            error = None
        except RuntimeError as exc:
            error = str(exc)
    return error, buf.stats()


def cvodes_stats(st: dict) -> dict:
    """The CVODES counters a user looks at, from the statistics of :func:`integrate_into` (after some
    failures CasADi leaves them at zero)."""
    keys = {"steps": "nsteps", "rhs_evals": "nfevals", "newton_matrix_setups": "nlinsetups",
            "error_test_failures": "netfails", "newton_failures": "nncfails"}
    return {k: int(st.get(v, 0)) for k, v in keys.items()}


def simulate(cl: ClosedLoop, horizon: float, dt: float, *, rhs: ca.Function | None = None,
             p: np.ndarray | None = None, x0: np.ndarray | None = None, rtol: float = 1e-8,
             atol: float = 1e-8, max_steps: int = 100000, progress: bool = False,
             out: ca.Function | None = None, breakpoints=(), p_for=None) -> Trajectory:
    """Integrate ``cl`` from t = 0 to ``horizon`` (s), sampling every ``dt`` (s); CVODES is stopped and restarted
    at each of ``breakpoints`` (s: where the desired acceleration or the disturbance jumps, and where a long table's
    data block changes). ``p_for(t0, t1)``, when given, is the parameter vector of the piece [t0, t1] (its motions'
    data blocks for that window, :meth:`armgen.derive.motions.Motion.window`).

    ``rhs``/``out`` replace the in-memory Functions (default ``cl.cvodes_rhs`` and ``cl.out``; e.g.
    compiled ones with the same signature);
    ``p``/``x0`` replace the closed loop's parameter values and initial state. Raises
    :class:`IntegrationError` (with ``partial``, the trajectory so far) when CVODES fails.
    """
    rhs = rhs if rhs is not None else cl.cvodes_rhs
    out = out if out is not None else cl.out
    p = np.asarray(cl.p_value if p is None else p, dtype=float)
    x = np.asarray(cl.x0 if x0 is None else x0, dtype=float)
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"must be a positive number of seconds (got {dt})", field="dt")
    N = int(round(horizon / dt)) if np.isfinite(horizon) else 0
    if N < 1:
        raise InputError(f"must be at least one output step dt = {dt:g} s (got {horizon})", field="horizon")
    for name, v in (("x0", x), ("p", p)):
        if not np.all(np.isfinite(v)):
            raise InputError(f"must be finite (entry {int(np.argmin(np.isfinite(v)))} is {v[~np.isfinite(v)][0]})",
                             field=name)
    nx = x.size
    X = np.full((N + 1, nx), np.nan)
    X[0] = x
    start = time.perf_counter()
    segments = integration_segments(N, dt, breakpoints)
    line = ProgressLine(progress)   # CVODES starts now; the final line overwrites this one on a terminal
    line.show(f"  {cl.scheme}: integrating {N * dt:.2f} s ...")
    if len(segments) == 1 and p_for is None:
        error, st = integrate_into(cvodes_integrator(rhs, nx, p.size, N, dt, rtol, atol, max_steps), x, p, X[1:])
    else:
        error, st = _integrate_segments(rhs, segments, dt, x, p, X, rtol, atol, max_steps, p_for)
    finite = np.all(np.isfinite(X), axis=1)
    k = N if finite.all() else int(np.argmin(finite)) - 1  # the last sample before the first non-finite row (x0 is finite)
    if error is None and k < N:
        error = "non-finite state"
    if error is not None:
        error = describe_cvodes_error(error, max_steps)
    wall = time.perf_counter() - start
    line.show(reached_line(cl.scheme, k * dt, N * dt, wall), always=True, end=True)
    traj = _trajectory(cl, out, X[:k + 1], np.arange(k + 1) * dt, p, wall, p_for, segments)
    traj.stats = cvodes_stats(st)
    if error is not None:
        traj.complete, traj.error = False, error
        raise IntegrationError(f"CVODES failed in scheme {cl.scheme}: {error}", t_fail=k * dt, partial=traj)
    return traj


def _integrate_segments(rhs, segments, dt, x, p, X, rtol, atol, max_steps, p_for=None) -> tuple[str | None, dict]:
    """:func:`integrate_into` piece by piece (:func:`integration_segments`), each piece started afresh from where
    the one before ended (with ``p_for(t0, t1)`` as its p when given); the statistics summed. Stops at the first
    failure."""
    totals: dict = {}
    for t_a, t_b, k_lo, k_hi in segments:
        if p_for is not None:
            p = np.ascontiguousarray(p_for(t_a, t_b), dtype=float)
        grid = [k * dt for k in range(k_lo, k_hi + 1)]
        if not grid or abs(grid[-1] - t_b) > 1e-9 * max(1.0, t_b):
            grid.append(t_b)
        Y = np.full((len(grid), x.size), np.nan)
        integ = cvodes_integrator(rhs, x.size, p.size, 0, dt, rtol, atol, max_steps, t0=t_a, grid=grid)
        error, st = integrate_into(integ, x, p, Y)
        X[k_lo:k_hi + 1] = Y[:k_hi - k_lo + 1]
        for key, v in st.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                totals[key] = totals.get(key, 0) + v
        if error is not None or not np.all(np.isfinite(Y[-1])):
            return error, totals
        x = np.ascontiguousarray(Y[-1])
    return None, totals


def _trajectory(cl: ClosedLoop, out: ca.Function, X: np.ndarray, t: np.ndarray, p: np.ndarray,
                wall: float, p_for=None, segments=()) -> Trajectory:
    M, n = cl.n_theta, cl.n
    cols = [np.empty((len(t), n)) for _ in range(4)]  # tau, q_d, dq_d, u
    buf, trigger = out.buffer()
    tk, xk, row = np.zeros(1), np.zeros(X.shape[1]), [np.zeros(n) for _ in range(4)]
    p = np.array(p, dtype=float)
    for i, a in enumerate((tk, xk, p)):
        buf.set_arg(i, memoryview(a))
    for i, r in enumerate(row):
        buf.set_res(i, memoryview(r))
    # with windowed motions: each sample evaluated with its integration piece's p (k = 0 with the first's)
    starts = {k_lo: (t_a, t_b) for t_a, t_b, k_lo, _ in segments} if p_for is not None and segments else {}
    if starts:
        starts[0] = segments[0][:2]
    for k in range(len(t)):  # one call per sample: out.map(N) of a compiled Function takes ~0.4 s to build
        if k in starts:
            p[:] = p_for(*starts[k])
        tk[0], xk[:] = t[k], X[k]
        trigger()
        for c, r in zip(cols, row):
            c[k] = r
    tau, q_d, dq_d, u = cols
    state = cl.state
    return Trajectory(cl.scheme, t, X[:, state.slice("q")], X[:, state.slice("dq")], q_d, dq_d, tau, u,
                      _row_norms(X[:, state.slice("theta")]) if M else np.zeros(len(t)), wall)


def _row_norms(A: np.ndarray) -> np.ndarray:
    """‖row‖₂ of every row of ``A``, without the temporary ``A * A`` that ``np.linalg.norm(A, axis=1)`` makes
    (20 MB for the 625 Θ̂ of 4,001 samples)."""
    return np.sqrt(np.einsum("ij,ij->i", A, A))

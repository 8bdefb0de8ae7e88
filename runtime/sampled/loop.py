"""Sampled-data runs: the discrete controller at t_k = kH in closed loop with the continuous plant.

At every sample t_k = k·H (k = 0 … N, N = horizon/H):

1. the controller reads the plant's q(t_k), dq(t_k) — exactly, or through the study's measurement model
   (:mod:`armgen.runtime.sampled.measurement`: encoder quantisation, a differenced or noisy velocity),
2. computes τ_k and advances Θ̂ by the exact zero-order-hold update (:mod:`armgen.runtime.sampled.law`: the
   CasADi law, or the exported C itself, double or float; with the study's safeguards),
3. τ_k is held over [t_k, t_{k+1}) (with the measurement model's computation delay: τ_{k−1}, and zero torque over
   the first sample) while the plant — friction and disturbance as in the continuous run — is
   integrated to t_{k+1} (:mod:`armgen.runtime.sampled.plant_step`: Radau IIA compiled, or CVODES restarted at each
   torque jump, the reference).

The loop over samples runs inside CasADi: one MX Function per chunk of samples (``mapaccum`` of the body
above), so no Python runs between the samples of a chunk. With the Radau plant step, a chunk in which a
Newton iteration did not converge to the study's tolerances, or any value is not finite, or the exported
step returned an error, is recomputed sample by sample with CVODES; CVODES then decides. A run that fails
(CVODES fails, a state or torque is not finite, the exported step returns an error) keeps every sample reached
and names the time (:class:`SampledRun`).

Metrics (:func:`integrate_sampled`): peak, RMS and total variation of τ over every controller
sample τ_k (the output grid would hide a torque flipping every sample), E_p and E_v from the true plant state at every
t_k in the window. The CSV and figure keep the study's output step dt (every dt/H-th sample); with the measurement model
on they also hold what the controller read (``q_meas<j>``, ``dq_meas<j>``); e stays q_d − q of the plant.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from armgen.derive.control import registry
from armgen.derive.codegen.layout import Layout
from armgen.derive.control.closed_loop import parameter_layout, robot_functions
from armgen.derive.control.layouts import parameter_parts
from armgen.derive.control.controllers import controller_layout, controller_of
from armgen.derive.errors import InputError
from armgen.derive.study import MAX_VALUES, Study

from armgen.derive.control import estimators
from armgen.runtime.sampled import measurement
from armgen.runtime.sampled.plant_step import CvodesStep, compiled_radau_step, substeps
from armgen.runtime.quiet import held_output
from armgen.runtime.sampled.law import COEFFICIENTS, Law, casadi_law, exported_law, law_coefficients
from armgen.runtime.sampled.sampling import SamplingChoice
from armgen.runtime.interrupts import noticing
from armgen.runtime.loops import SchemeResult, horizon_window
from armgen.runtime.metrics import compute_metrics, ep_per_period
from armgen.runtime.progress import ProgressLine, reached_line
from armgen.runtime.simulate import Trajectory

CHUNK = 1000            # samples per CasADi call, a power of 10 (a bad chunk is recomputed sample by sample)
Y_FIELDS = 3            # per sample after q, dq, tau: ‖Θ̂_k‖, the law's return code, the Radau residual
# the per-run vector hk: [H, the law's coef (e^{−λH}, φ, θ_max, rate limit), rtol, atol]


@dataclass
class SampledRun:
    """Samples of a sampled run, one row per t_k reached (arrays (samples, joints)); ``complete`` is false
    when it failed at ``t_fail`` (the last sample kept, s) for ``error``. ``q_meas`` and ``dq_meas`` are what the
    controller read (None without a measurement model)."""

    scheme: str
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    theta_norm: np.ndarray
    wall_time: float
    stats: dict = field(default_factory=dict)
    complete: bool = True
    error: str | None = None
    t_fail: float | None = None
    q_meas: np.ndarray | None = None
    dq_meas: np.ndarray | None = None


def sampled_state_layout(n: int, n_theta: int, memory: int, estimator: int = 0) -> Layout:
    """The sampled loop's state by name: ``q`` (rad), ``dq`` (rad/s), ``theta`` (the law's rule weights Θ̂_k),
    ``memory`` (the measurement model's, :func:`armgen.runtime.sampled.measurement.initial_memory`) and
    ``estimator`` (the law's velocity estimator's memory z_k, :mod:`armgen.derive.control.estimators`)."""
    lay = Layout()
    for name, size in (("q", n), ("dq", n), ("theta", n_theta), ("memory", memory), ("estimator", estimator)):
        lay.add(name, size)
    return lay


def initial_estimator_state(study: Study, law: Law, h: float) -> np.ndarray:
    """The law's velocity estimator's memory z_0 at the first encoder reading of q(0) at the sample time ``h``
    (s; empty without an estimator)."""
    if not law.n_est:
        return np.zeros(0)
    init, _ = estimators.estimator_functions(study.sampling, h, study.n)
    return np.asarray(init(measurement.quantise(study.sampling, np.asarray(study.q0, dtype=float)))).ravel()


#: the per-run constants ``hk`` of a sample (:meth:`SampledLoop.hk`): the sample time H (s), the law's coefficients
#: (:func:`armgen.runtime.sampled.law.law_coefficients`) and the plant step's rtol, atol
HK = Layout([("H", 1), ("law", COEFFICIENTS), ("tol", 2)])
HK_LAW = HK.slice("law")
HK_TOL = HK.slice("tol")


class SampledLoop:
    """One scheme's sampled loop: the law, the plant steps, the parameter vector ``p`` (the continuous
    closed loop's layout: plant parameters, controller parameters, ``disturbance_scale``), the initial state
    x0 = [q(0); dq(0); Θ̂(0); the measurement model's memory
    (:func:`armgen.runtime.sampled.measurement.initial_memory`)].

    ``sampling`` (:class:`armgen.runtime.sampled.sampling.SamplingChoice`, a sampled one) says how: the sample time,
    the controller's precision, the plant integrator and whether the exported C runs; a given ``law`` replaces the
    law it would pick."""

    def __init__(self, study: Study, scheme: str, sampling: SamplingChoice, *, law: Law | None = None,
                 compiled: bool = True, max_steps: int = 100000, quiet: bool = True):
        if not isinstance(sampling, SamplingChoice) or sampling.continuous:
            raise ValueError(f"a sampled loop needs a sampled SamplingChoice (got {sampling!r})")
        self.study, self.scheme, self.sampling = study, scheme, sampling
        self.sample_time = float(sampling.sample_time)
        self.controller = controller_of(scheme)
        self.integrator, self.max_steps, self.quiet, self.compiled = sampling.integrator, max_steps, quiet, compiled
        self.layout, self.p_value = parameter_layout(study, scheme)
        if law is None:
            law = exported_law(study, scheme, sampling.precision, self.sample_time, quiet=quiet) \
                if sampling.exported or sampling.precision == "float" \
                else casadi_law(study, scheme, compiled=compiled, quiet=quiet, sample_time=self.sample_time)
        self.law = law
        self.n, self.n_theta = study.n, law.n_theta
        theta0 = study.theta0 if self.n_theta else np.zeros(0)
        self.sensor = study.sampling if study.sampling.measurement else None
        memory = measurement.initial_memory(self.sensor, study.q0)
        z0 = initial_estimator_state(study, law, self.sample_time)
        self.state = sampled_state_layout(self.n, self.n_theta, memory.size, z0.size)
        self.x0 = self.state.pack({"q": study.q0, "dq": study.dq0, "theta": theta0, "memory": memory,
                                   "estimator": z0})
        self.parts = parameter_parts(self.layout)   # p's plant, controller and disturbance_scale parts
        self._steps: dict[str, object] = {}
        self._chunks: dict[tuple[str, int], ca.Function] = {}

    @property
    def name(self) -> str:
        return f"{self.study.name}_{self.scheme}_sampled"

    def run(self, study: Study, *, horizon: float | None = None, progress: bool = False,
            p: np.ndarray | None = None) -> SchemeResult:
        """:func:`integrate_sampled` of this loop (the :class:`armgen.runtime.loops.Loop` interface)."""
        return integrate_sampled(study, self, horizon=horizon, progress=progress, p=p)

    def step(self, kind: str):
        """The plant step ``kind`` (``radau``, ``cvodes``, or ``hold``: the state unchanged), built on first use."""
        if kind not in self._steps:
            if kind == "hold":   # no plant: the controller's part of a sample alone
                self._steps[kind] = lambda q, dq, tau, tk, h, pp, sd, tol: (ca.vertcat(q, dq), ca.MX(0))
            elif kind == "radau":
                self._steps[kind] = compiled_radau_step(self.study, self.scheme, substeps(self.sample_time),
                                                        compiled=self.compiled, quiet=self.quiet)
            else:
                self._steps[kind] = CvodesStep(self.study, self.scheme, compiled=self.compiled, max_steps=self.max_steps,
                                               quiet=self.quiet)
        return self._steps[kind]

    def chunk(self, kind: str, K: int) -> ca.Function:
        """``chunk(x_k0, k0, p, hk, W)`` → (x_{k0+K}, Y): K = 10^j samples from k0 with the plant step ``kind``; Y
        has one column per sample (:func:`loop_body`); ``hk`` = [H, the law's coef, rtol, atol] (:meth:`hk`), W the
        velocity noise of the K samples (n × K, rad/s; zero without a measurement model).

        Built as nested ``mapaccum`` s of 10 (CasADi's ``mapaccum(1000)`` takes ~1 s to construct; ten of ten of
        ten, 10 ms), every level kept."""
        key = (kind, K)
        if key not in self._chunks:
            f, size = loop_body(self, self.step(kind)), 1
            self._chunks[(kind, 1)] = f
            while size < K:
                acc = f.mapaccum(f"{self.name}_{kind}_acc{size * 10}", 10, [0], [0])
                x, k0 = ca.MX.sym("x", f.numel_in(0)), ca.MX.sym("k0")
                p, hk = ca.MX.sym("p", f.numel_in(2)), ca.MX.sym("hk", f.numel_in(3))
                W = ca.MX.sym("W", self.n, 10 * size)
                X, Y = acc(x, k0 + ca.DM(np.arange(10) * size).T, p, hk, W)
                size *= 10
                f = ca.Function(f"{self.name}_{kind}_chunk{size}", [x, k0, p, hk, W], [X[:, -1], Y],
                                ["x", "k0", "p", "hk", "W"], ["x_end", "Y"])
                self._chunks[(kind, size)] = f
            if key not in self._chunks:
                raise ValueError(f"chunk sizes are powers of 10 (got {K})")
        return self._chunks[key]

    def prepare(self, chunk: int = CHUNK) -> "SampledLoop":
        """Build (and compile) everything a run may use, now: the chunks of its plant step up to ``chunk`` samples
        and the CVODES reference step the fallback recomputes a bad chunk with. Call it in the main thread before
        handing the loop to worker threads (``armgen table1 --jobs``): a build in a worker thread could neither
        be interrupted cleanly (its compiler's process group is killed on a signal only in the main thread) nor
        share its cache entry with another thread building the same one. Returns the loop."""
        self.chunk(self.integrator, chunk)
        self.chunk("cvodes", 1)
        return self

    def hk(self, p: np.ndarray, safeguards: dict | None = None) -> np.ndarray:
        """[H, e^{−λH}, φ, θ_max, rate limit, rtol, atol] for the parameter vector ``p`` (λ read from it) and
        ``safeguards`` ({"theta_max": …, "rate_limit": …}; default the study's; absent or None: off, ∞). The
        exported C ignores the coefficients: it has its own compiled in."""
        lam = float(p[self.layout.slice("lambda")][0])
        sg = self.study.safeguards if safeguards is None else safeguards
        return np.array([self.sample_time, *law_coefficients(lam, self.sample_time, sg.get("theta_max"),
                                                             sg.get("rate_limit")), self.study.rtol, self.study.atol])


def loop_body(loop: SampledLoop, plant_step) -> ca.Function:
    """``body(x_k, k, p, hk, w_k)`` → (x_{k+1}, y_k) of one sample (also the chunk of one sample); x = [q; dq; Θ̂;
    the measurement model's memory], w_k the sample's velocity noise (rad/s), y_k = [q(t_k); dq(t_k); τ_k; ‖Θ̂_k‖;
    rc; Radau residual] and, with a measurement model, [q_meas; dq_meas] (what the controller read)."""
    study, n, M, state, parts = loop.study, loop.n, loop.n_theta, loop.state, loop.parts
    mem = state.slice("memory").stop - state.slice("memory").start
    x, k = ca.MX.sym("x", state.size), ca.MX.sym("k")
    p, hk, w = ca.MX.sym("p", loop.p_value.size), ca.MX.sym("hk", HK.size), ca.MX.sym("w", n)
    h = hk[HK.slice("H")][0]
    t = k * h
    q, dq, theta, memory, z = (x[state.slice(name)] for name in ("q", "dq", "theta", "memory", "estimator"))
    q_d, dq_d, ddq_d = study.trajectory.expressions(t, p[parts["trajectory"]])
    q_meas, dq_meas = measurement.read(loop.sensor, q, dq, memory, w, h)   # what the controller reads at t_k
    tau, theta_next, rc, z_next, dq_meas = loop.law(t, q_meas, dq_meas, q_d, dq_d, ddq_d, theta,
                                                    p[parts["controller"]], hk[HK_LAW], z)   # dq_meas: the law's
    tau_applied = measurement.applied_torque(loop.sensor, tau, memory)     # held over [t_k, t_{k+1})
    x_next, residual = plant_step(q, dq, tau_applied, t, h, p[parts["plant"]],
                                  ca.vertcat(p[parts["disturbance_scale"]], p[parts["disturbance"]]),
                                  hk[HK_TOL])
    y = [q, dq, tau, ca.norm_2(theta) if M else ca.MX(0), rc, residual]
    state_next = [x_next, theta_next]
    if mem:
        y += [q_meas, dq_meas]
        state_next.append(measurement.next_memory(loop.sensor, q_meas, tau))
    state_next.append(z_next)
    return ca.Function(f"{loop.name}_body", [x, k, p, hk, w], [ca.vertcat(*state_next), ca.vertcat(*y)],
                       ["x", "k", "p", "hk", "w"], ["x_next", "y"])


def _first_bad(Y: np.ndarray, n: int, tol_residual: bool) -> int | None:
    """Index of the first sample (row of Y) that is not finite, has a return code, or (Radau) a residual > 1."""
    bad = ~np.all(np.isfinite(Y[:, :3 * n + 1]), axis=1) | (Y[:, 3 * n + 1] != 0)
    if tol_residual:
        bad |= ~(Y[:, 3 * n + 2] <= 1.0)
    idx = np.flatnonzero(bad)
    return int(idx[0]) if idx.size else None


def _why(y: np.ndarray, n: int, t: float) -> str:
    """Why sample row ``y`` at ``t`` ends the run."""
    rc = y[3 * n + 1]
    if not np.all(np.isfinite(y[:2 * n])):
        what = "the plant state is not finite"
    elif rc == 1:
        what = "the exported step returned ERR_INPUT (a non-finite input)"
    elif rc == 2 or not np.all(np.isfinite(y[2 * n:3 * n])):
        what = "the controller's torque is not finite" + (" (the exported step returned ERR_OUTPUT)" if rc == 2 else "")
    else:
        what = "the sample failed"
    return _diverged(t, f"{what} at t = {t:.6g} s")


def _diverged(t: float, detail: str) -> str:
    """The error of a sampled run that failed after reaching t (s)."""
    return f"the sampled loop diverged at t = {t:.6g} s: {detail}"


def memory_problem(n: int, horizon: float, H: float, *, sensor: bool = False) -> str | None:
    """Why a sampled run of ``n`` joints over ``horizon`` s at ``H`` s would keep too many numbers in memory (its
    per-sample rows and the samples' q, dq, q_d, dq_d, ddq_d, τ; with a measurement model (``sensor``) also what
    the controller read and the velocity noise), or None."""
    S = int(round(horizon / H)) + 1
    kept = S * (9 * n + Y_FIELDS + (3 * n if sensor else 0))
    if kept <= MAX_VALUES:
        return None
    return (f"{S:.3g} samples of H = {H:g} s over {horizon:g} s would keep {kept:.3g} numbers in "
            f"memory, above {MAX_VALUES:g}: choose a shorter horizon or a longer H")


def run_sampled(loop: SampledLoop, horizon: float, *, p: np.ndarray | None = None, progress: bool = False,
                chunk: int = CHUNK, safeguards: dict | None = None, x0: np.ndarray | None = None) -> SampledRun:
    """Run ``loop`` from t = 0 to ``horizon`` (s): samples k = 0 … N, N = round(horizon/H) (τ_N is computed,
    the plant is not advanced past the horizon). ``p`` replaces the study's parameter vector and ``safeguards``
    the study's safeguards of the CasADi law (a sweep point; :meth:`SampledLoop.hk`), ``x0`` the loop's initial
    state.
    Never raises for a failing loop: the :class:`SampledRun` keeps the samples reached and names the time."""
    H, n = loop.sample_time, loop.n
    N = int(round(horizon / H))
    if not (np.isfinite(horizon) and N >= 1):
        raise InputError(f"must be at least one sample time H = {H:g} s (got {horizon})", field="horizon")
    p = np.asarray(loop.p_value if p is None else p, dtype=float)
    if not np.all(np.isfinite(p)):
        raise InputError("must be finite", field="p")
    hk = loop.hk(p, safeguards)
    S = N + 1
    problem = memory_problem(n, horizon, H, sensor=loop.sensor is not None)
    if problem:
        raise InputError(problem, field="horizon")
    width = 3 * n + Y_FIELDS + (2 * n if loop.sensor else 0)
    Y = np.full((S, width), np.nan)
    W = measurement.velocity_noise(loop.sensor, S, n)   # (n, S): every sample's velocity noise, seeded
    x = np.array(loop.x0 if x0 is None else x0, dtype=float)
    pd, hkd = ca.DM(p), ca.DM(hk)
    from armgen.runtime.loops import p_for_window
    p_for = p_for_window(loop.study, loop.layout, p)
    fast = loop.integrator == "radau"
    stats = {"samples": 0, "fallback_chunks": 0, "integrator": loop.integrator, "law": loop.law.label}
    error, t_fail = None, None
    start = time.perf_counter()
    line = ProgressLine(progress)
    line.show(f"  {loop.scheme}: sampling {N * H:.2f} s at H = {H:g} s ({loop.law.label}, {loop.integrator}) ...")
    k = 0   # samples [0, k) are done
    with noticing() as noticed:   # a signal's exception (Ctrl-C, SIGTERM, a SIGALRM timeout) ends the run as itself
        while k < S and error is None:
            K = chunk
            span = loop.study.trajectory.span(k * H), loop.study.disturbance.span(k * H)
            # the largest power of 10 that fits (1000s, then 100s, 10s, 1s), and whose time one data block of each
            # windowed motion holds (:meth:`armgen.derive.motions.Motion.window`)
            while K > S - k or (K > 1 and (k + K) * H > min(span)):
                K //= 10
            if p_for is not None:
                pd = ca.DM(p_for(k * H, (k + K) * H))
            try:
                with held_output():
                    xe, Yc = loop.chunk(loop.integrator, K)(x, k, pd, hkd, W[:, k:k + K])
                Yc = np.asarray(Yc).T
                clean = _first_bad(Yc, n, fast) is None
            except RuntimeError:   # CVODES failed inside the chunk: found sample by sample below
                clean = False
            noticed.check()        # not a failure of the loop: no recomputation
            if clean:
                Y[k:k + K] = Yc
                x = np.asarray(xe).ravel()
                k += K
            else:
                stats["fallback_chunks"] += 1
                x, k, error = _one_by_one(loop, x, k, K, pd, hkd, W, Y)   # pd: the chunk's window holds each
                noticed.check()
    kept = k
    wall = time.perf_counter() - start
    t = np.arange(S) * H
    if error is not None:
        t_fail = float(t[kept - 1]) if kept else 0.0
    stats["samples"] = kept
    line.show(reached_line(loop.scheme, (kept - 1) * H if kept else 0.0, N * H, wall)
              + (f"  FAILED: {error}" if error else ""), always=True, end=True)
    Y = Y[:kept]
    m0 = 3 * n + Y_FIELDS   # the measurement model's columns
    return SampledRun(loop.scheme, t[:kept], Y[:, :n], Y[:, n:2 * n], Y[:, 2 * n:3 * n], Y[:, 3 * n], wall, stats,
                      error is None, error, t_fail, *((Y[:, m0:m0 + n], Y[:, m0 + n:m0 + 2 * n]) if loop.sensor
                                                      else (None, None)))


def _one_by_one(loop: SampledLoop, x, k, K, pd, hkd, W, Y) -> tuple[np.ndarray, int, str | None]:
    """Recompute samples k … k+K−1 one at a time with CVODES (the reference), writing rows of ``Y``; stop at the
    first failure. Returns (state, next sample, error or None)."""
    n, H = loop.n, loop.sample_time
    one = loop.chunk("cvodes", 1)
    for j in range(k, k + K):
        try:
            with held_output():
                xe, yj = one(x, j, pd, hkd, W[:, j])
        except RuntimeError as exc:
            code = re.search(r"CV_[A-Z_]+", str(exc))
            _, yj = loop.chunk("hold", 1)(x, j, pd, hkd, W[:, j])   # sample j was reached: keep q_j, dq_j and τ_j
            yj = np.asarray(yj).ravel()
            if _first_bad(yj[None, :], n, False) is not None:
                return x, j, _why(yj, n, j * H)
            Y[j] = yj
            tau = ", ".join(f"{v:.3g}" for v in yj[2 * n:3 * n])
            return x, j + 1, _diverged(j * H, f"the plant cannot be integrated over [{j * H:.6g}, {(j + 1) * H:.6g}] s "
                                              f"under the held torque ({tau}) N m (CVODES: "
                                              f"{code.group(0) if code else str(exc).strip().splitlines()[-1]})")
        yj = np.asarray(yj).ravel()
        if _first_bad(yj[None, :], n, False) is not None:
            return x, j, _why(yj, n, j * H)
        Y[j] = yj
        x = np.asarray(xe).ravel()
    return x, k + K, None


def compensation_function(study: Study, pc: np.ndarray) -> ca.Function:
    """``u(q, dq, q_d, dq_d, ddq_d, tau)`` → the compensation u (rad/s²) that the law's τ holds, for the
    controller parameters ``pc``: u = D̂(q)⁻¹(τ − Ĉ(q, dq) dq − Ĝ(q)) − (ddq_d + Kv de + Kp e) (SX)."""
    n = study.n
    model = robot_functions(study.model)
    lay = controller_layout(study, model)
    q, dq, q_d, dq_d, ddq_d, tau = (ca.SX.sym(nm, n) for nm in ("q", "dq", "q_d", "dq_d", "ddq_d", "tau"))
    pc = np.asarray(pc, dtype=float)
    pm = ca.DM([pc[lay.slice(f"model.{nm}")][0] for nm in model.params.names]) if model.params.names \
        else ca.DM(0, 1)
    H = ca.mtimes(model["coriolis_p"](q, dq, pm), dq) + model["gravity_p"](q, pm)
    v = ddq_d + ca.DM(pc[lay.slice("Kv")]) * (dq_d - dq) + ca.DM(pc[lay.slice("Kp")]) * (q_d - q)
    u = ca.solve(model["mass_p"](q, pm), tau - H) - v
    return ca.Function("compensation", [q, dq, q_d, dq_d, ddq_d, tau], [u])


def sampled_trajectories(loop: SampledLoop, run: SampledRun, p: np.ndarray | None = None
                         ) -> tuple[Trajectory, Trajectory]:
    """(every sample, the output grid) of a run as :class:`Trajectory` s. The grid keeps the study's output step
    dt (every dt/H-th sample; H divides dt) with the compensation u of :func:`compensation_function` (from what
    the controller read); the per-sample one has u = 0 (not computed) and is what the metrics read. Both carry
    ``q_meas``, ``dq_meas`` when the study has a measurement model."""
    study = loop.study
    p = np.asarray(loop.p_value if p is None else p, dtype=float)
    des = study.trajectory.values(run.t)
    meas = run.q_meas is not None
    samples = Trajectory(run.scheme, run.t, run.q, run.dq, des[0].T, des[1].T, run.tau, np.zeros_like(run.tau),
                         run.theta_norm, run.wall_time, dict(run.stats), run.complete, run.error, run.q_meas,
                         run.dq_meas)
    every = int(round(study.dt / loop.sample_time))
    idx = np.arange(0, len(run.t), every)
    q_read, dq_read = (run.q_meas, run.dq_meas) if meas else (run.q, run.dq)
    u = np.zeros((idx.size, loop.n))
    if idx.size and registry.controller(loop.controller).compensated:
        comp = compensation_function(study, p[loop.parts["controller"]]).map(idx.size)
        u = np.asarray(comp(q_read[idx].T, dq_read[idx].T, des[0][:, idx], des[1][:, idx], des[2][:, idx],
                            run.tau[idx].T)).T
    grid = Trajectory(run.scheme, run.t[idx], run.q[idx], run.dq[idx], des[0][:, idx].T, des[1][:, idx].T,
                      run.tau[idx], u, run.theta_norm[idx], run.wall_time, dict(run.stats), run.complete, run.error,
                      run.q_meas[idx] if meas else None, run.dq_meas[idx] if meas else None)
    return samples, grid


def integrate_sampled(study: Study, loop: "SampledLoop", *, horizon: float | None = None, progress: bool = False,
                      p: np.ndarray | None = None, window: tuple[float, float] | None = None,
                      safeguards: dict | None = None, x0: np.ndarray | None = None) -> SchemeResult:
    """Run a sampled loop and compute its metrics over every controller sample (:mod:`armgen.runtime.sampled.loop`),
    over ``window`` (s; default the last period of the horizon). ``p``, ``safeguards`` and ``x0`` replace the
    study's (a sweep point; :func:`armgen.runtime.sampled.loop.run_sampled`)."""
    T, last_period = horizon_window(study, horizon)
    window = last_period if window is None else window
    run = run_sampled(loop, T, p=p, progress=progress, safeguards=safeguards, x0=x0)
    samples, grid = sampled_trajectories(loop, run, p)
    H = loop.sample_time
    metrics = None
    if run.error is None:
        metrics = compute_metrics(samples, window, H)
    return SchemeResult(loop.scheme, grid, metrics, ep_per_period(samples, study.cycle), run.error, run.t_fail,
                        samples, H)

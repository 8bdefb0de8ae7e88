"""The loops a run integrates, behind one interface, and what a run of one gives.

Every loop — the continuous closed loop in memory, its compiled form found in the build cache
(:class:`armgen.runtime.loop_cache.CachedLoop`), and the sampled loop (:class:`armgen.runtime.sampled.loop.SampledLoop`)
— answers the same questions (:class:`Loop`): its scheme, joints ``n`` and rule weights ``n_theta``, its initial
state ``x0`` laid out as ``state`` (a :class:`~armgen.derive.codegen.layout.Layout`: continuous
``[theta; q; dq]``, sampled ``[q; dq; theta; memory]``), its parameter vector ``p_value`` laid out as ``layout``, its
``sample_time`` (None: continuous), and ``run(study, …)`` → :class:`SchemeResult`. Callers read blocks by name and
never tell the kinds apart.
"""

from __future__ import annotations

import math

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from armgen.derive.errors import IntegrationError
from armgen.runtime.metrics import Metrics, compute_metrics, ep_per_period
from armgen.runtime.simulate import Trajectory, simulate

if TYPE_CHECKING:  # pragma: no cover
    import casadi as ca

    from armgen.derive.codegen.layout import Layout
    from armgen.derive.study import Study


@dataclass
class SchemeResult:
    """One scheme's run: trajectory on the output grid (possibly partial), metrics (None when it failed),
    error; for a sampled run also every controller sample (``samples``) and the sample time H (s)."""

    scheme: str
    trajectory: Trajectory
    metrics: Metrics | None
    ep_periods: np.ndarray
    error: str | None = None
    t_fail: float | None = None
    samples: Trajectory | None = None
    sample_time: float | None = None


def horizon_window(study: "Study", horizon: float | None) -> tuple[float, tuple[float, float]]:
    """The horizon (s) and evaluation window (s): the study's, or ``horizon`` with its last period (the whole run
    for a motion that does not repeat)."""
    T = study.horizon if horizon is None else float(horizon)
    if horizon is None:
        return T, study.window
    return T, ((max(0.0, T - study.period), T) if study.periodic else (0.0, T))


def last_period(study: "Study", window: tuple[float, float], horizon: float) -> bool:
    """Whether ``window`` (s) is the last period of a run of ``horizon`` s of a periodic motion (how the figures
    name it; else it is "the evaluation window")."""
    return bool(study.periodic and abs((window[1] - window[0]) - study.period) <= 1e-9 * max(1.0, study.period)
                and abs(window[1] - horizon) <= 1e-9 * max(1.0, horizon))


def breakpoints(study: "Study", horizon: float) -> tuple[float, ...]:
    """Where CVODES is restarted (s): the jumps of the desired acceleration and of the disturbance
    (:attr:`armgen.derive.motions.Motion.breakpoints`), and where a long table's data block changes
    (:meth:`~armgen.derive.motions.Motion.window_edges`)."""
    out = set(study.trajectory.breakpoints) | set(study.disturbance.breakpoints)
    for m in (study.trajectory, study.disturbance):
        out |= set(m.window_edges(horizon))
    return tuple(sorted(out))


def windowed(study: "Study") -> bool:
    """Whether a motion of the study enters p a window at a time (a table longer than a data block)."""
    return bool(study.trajectory.window_edges(math.inf) or study.disturbance.window_edges(math.inf))


def p_for_window(study: "Study", layout: "Layout", p: np.ndarray):
    """``p_for(t0, t1)``: ``p`` with its motions' data blocks (:data:`~armgen.derive.control.layouts.MOTION_BLOCKS`)
    for the window [t0, t1] (s); None when the study has no windowed motion."""
    if not windowed(study):
        return None
    from armgen.derive.control.layouts import study_motions
    names = [b for b, _ in layout.blocks]
    motions = {block: m for block, m in study_motions(study).items() if block in names}

    def p_for(t0: float, t1: float) -> np.ndarray:
        out = np.array(p, dtype=float)
        for block, motion in motions.items():
            out[layout.slice(block)] = motion.window(t0, t1)
        return out
    return p_for


class Loop(Protocol):
    """What every loop offers (module docstring)."""

    scheme: str
    n: int
    n_theta: int
    x0: np.ndarray
    p_value: np.ndarray

    @property
    def layout(self) -> "Layout": ...

    @property
    def state(self) -> "Layout": ...

    @property
    def sample_time(self) -> float | None: ...

    def run(self, study: "Study", *, horizon: float | None = None, progress: bool = False,
            p: np.ndarray | None = None) -> SchemeResult: ...


class ContinuousLoop(NamedTuple):
    """A continuous closed loop ready to integrate: its description (a
    :class:`~armgen.derive.control.closed_loop.ClosedLoop` or a cached record's
    :class:`~armgen.runtime.loop_cache.CachedLoop`), the right-hand side CVODES integrates (with its Newton matrix)
    and the output Function (τ, q_d, dq_d, u)."""

    closed_loop: object
    rhs: "ca.Function"
    out: "ca.Function"

    scheme = property(lambda self: self.closed_loop.scheme)
    n = property(lambda self: self.closed_loop.n)
    n_theta = property(lambda self: self.closed_loop.n_theta)
    x0 = property(lambda self: self.closed_loop.x0)
    p_value = property(lambda self: self.closed_loop.p_value)
    layout = property(lambda self: self.closed_loop.layout)
    state = property(lambda self: self.closed_loop.state)
    sample_time = property(lambda self: None)

    def run(self, study: "Study", *, horizon: float | None = None, progress: bool = False,
            p: np.ndarray | None = None) -> SchemeResult:
        """Integrate with CVODES at the study's tolerances over the horizon (the study's or ``horizon`` s) and
        compute the metrics over the window; a failed integration gives its partial trajectory and the error."""
        T, window = horizon_window(study, horizon)
        try:
            p_run = self.p_value if p is None else p
            tr = simulate(self.closed_loop, T, study.dt, rhs=self.rhs, out=self.out, p=p, rtol=study.rtol,
                          atol=study.atol, progress=progress, breakpoints=breakpoints(study, T),
                          p_for=p_for_window(study, self.layout, p_run))
            return SchemeResult(self.scheme, tr, compute_metrics(tr, window, study.dt), ep_per_period(tr, study.cycle))
        except IntegrationError as exc:
            tr = exc.partial
            return SchemeResult(self.scheme, tr, None, ep_per_period(tr, study.cycle), f"CVODES failed: {tr.error}",
                                exc.t_fail)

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
    """The horizon (s) and evaluation window (s): the study's, or ``horizon`` with its last period."""
    T = study.horizon if horizon is None else float(horizon)
    return T, (study.window if horizon is None else (max(0.0, T - study.period), T))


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
            tr = simulate(self.closed_loop, T, study.dt, rhs=self.rhs, out=self.out, p=p, rtol=study.rtol,
                          atol=study.atol, progress=progress)
            return SchemeResult(self.scheme, tr, compute_metrics(tr, window, study.dt), ep_per_period(tr, study.period))
        except IntegrationError as exc:
            tr = exc.partial
            return SchemeResult(self.scheme, tr, None, ep_per_period(tr, study.period), f"CVODES failed: {tr.error}",
                                exc.t_fail)

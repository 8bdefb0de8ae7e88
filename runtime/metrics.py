"""Tracking metrics of paper eq. 32 and torque metrics (docs/conventions.md §5).

E_p,j = mean over the window's samples of (q_d,j − q_j)² (rad²); E_v,j likewise with velocities
((rad/s)²). Beside them: the peak |τ_j| over the whole run (transient included, N m), and the RMS
and the total variation Σ_k |τ_j(t_{k+1}) − τ_j(t_k)| of τ_j over the window (N m), so that no
reduction is bought with a torque blow-up or chattering.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from armgen.runtime.trajectory import Trajectory


@dataclass
class Metrics:
    """Per-joint metrics of one run (lists, one entry per joint)."""

    Ep: list[float]
    Ev: list[float]
    peak_tau: list[float]
    rms_tau: list[float]
    tv_tau: list[float]

    def as_dict(self) -> dict:
        """Plain dict for JSON."""
        return asdict(self)


def window_mask(t: np.ndarray, window: tuple[float, float], dt: float) -> np.ndarray:
    """Samples with t0 ≤ t ≤ t1 (half a step of slack for rounding)."""
    t0, t1 = window
    return (t >= t0 - 0.5 * dt) & (t <= t1 + 0.5 * dt)


def compute_metrics(tr: Trajectory, window: tuple[float, float], dt: float) -> Metrics:
    """Metrics of a trajectory over the evaluation window ``window`` = (t0, t1) in s."""
    w = window_mask(tr.t, window, dt)
    if w.sum() < 2:
        raise ValueError(f"the window [{window[0]:g}, {window[1]:g}] s holds fewer than two samples")
    e, de, tau = tr.q_d[w] - tr.q[w], tr.dq_d[w] - tr.dq[w], tr.tau[w]
    return Metrics(
        Ep=list(map(float, np.mean(e**2, axis=0))),
        Ev=list(map(float, np.mean(de**2, axis=0))),
        peak_tau=list(map(float, np.max(np.abs(tr.tau), axis=0))),
        rms_tau=list(map(float, np.sqrt(np.mean(tau**2, axis=0)))),
        tv_tau=list(map(float, np.sum(np.abs(np.diff(tau, axis=0)), axis=0))),
    )


def ep_per_period(tr: Trajectory, period: float) -> np.ndarray:
    """E_p per joint for each full period [kT, (k+1)T) of the run: array (periods, joints); no rows for a run
    shorter than one period, including a failed run that kept no sample."""
    if tr.t.size == 0:
        return np.zeros((0, tr.q.shape[1] if tr.q.ndim == 2 else 0))
    k = np.floor(tr.t / period + 1e-9).astype(int)
    full = int(np.floor(tr.t[-1] / period + 1e-9))
    e2 = (tr.q_d - tr.q) ** 2
    return np.array([e2[k == i].mean(axis=0) for i in range(full)]) if full else np.zeros((0, tr.q.shape[1]))

"""The samples of a closed-loop run (:class:`Trajectory`), on NumPy arrays only: the figure child process unpickles
them without importing CasADi."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Trajectory:
    """Samples of a closed-loop run. Arrays are (samples, joints); ``theta_norm`` is ‖Θ̂‖₂; ``q_meas``, ``dq_meas``:
    what a sampled controller read through the study's measurement model (None without one)."""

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
    q_meas: np.ndarray | None = None
    dq_meas: np.ndarray | None = None

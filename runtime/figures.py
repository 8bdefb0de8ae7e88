"""Figures like the paper's figures 3–6: desired and actual positions, errors and torques per joint."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .results import atomic_path  # noqa: E402
from .simulate import Trajectory  # noqa: E402

TITLES = {"nominal": "Case 1: computed torque, exact model", "uncompensated": "Case 2: computed torque, uncertain robot",
          "fuzzy": "Case 3: computed torque + adaptive fuzzy", "fbc": "Case 4: FBC (fuzzy on q, dq + H-infinity)",
          "ffc": "Case 4: FFC (fuzzy on q_d, dq_d + H-infinity)"}


def plot_trajectory(tr: Trajectory, path: Path, title: str | None = None, samples: Trajectory | None = None) -> Path:
    """Write a PNG with one column per joint: q_d and q (rad), e = q_d − q (rad), τ (N m) against t (s).

    For a sampled run, ``samples`` (every controller sample) gives the torque panel: τ_k held over each sample,
    so a torque that flips every sample shows (the output grid would hide it)."""
    n = tr.q.shape[1]
    fig, axes = plt.subplots(3, n, figsize=(5.5 * n, 8), sharex=True, squeeze=False)
    for j in range(n):
        ax = axes[0, j]
        ax.plot(tr.t, tr.q_d[:, j], "k--", lw=1.2, label="desired $q_d$")
        ax.plot(tr.t, tr.q[:, j], "C0", lw=1.0, label="actual $q$")
        ax.set_ylabel(f"joint {j + 1} position (rad)")
        ax.legend(loc="upper right", fontsize=8)
        axes[1, j].plot(tr.t, tr.q_d[:, j] - tr.q[:, j], "C3", lw=1.0)
        axes[1, j].set_ylabel(f"error $e_{j + 1}$ (rad)")
        if samples is None:
            axes[2, j].plot(tr.t, tr.tau[:, j], "C2", lw=1.0)
        else:
            axes[2, j].step(samples.t, samples.tau[:, j], "C2", lw=0.8, where="post")
        axes[2, j].set_ylabel(f"torque $\\tau_{j + 1}$ (N m)" + (" per sample" if samples is not None else ""))
        axes[2, j].set_xlabel("time (s)")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    fig.suptitle(title or TITLES.get(tr.scheme, tr.scheme))
    # fixed margins: tight_layout would draw the 3 x n axes of ~10^4 samples once more only to measure them
    w = 5.5 * n  # figure width, inches: 0.9 in on the left for tick and axis labels, 0.15 in on the right
    fig.subplots_adjust(left=0.9 / w, right=1 - 0.15 / w, bottom=0.07, top=0.93, wspace=0.28, hspace=0.12)
    return save_png(fig, path, tight=False)


def save_png(fig, path: Path, tight: bool = True) -> Path:
    """Lay out ``fig`` (``tight_layout`` unless ``tight`` is false), write it as a 110 dpi PNG atomically, close it."""
    if tight:
        fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path

"""Figures like the paper's figures 3–6: desired and actual positions, errors and torques per joint.

Figures are plain ``matplotlib.figure.Figure`` objects drawn with the Agg canvas (no pyplot, no GUI backend, no
global figure registry): they render in a notebook, and scripts and the CLI save them as PNG. The backend setting
therefore does not matter to them: an ``MPLBACKEND`` that matplotlib refuses (its import raises) is ignored with one
warning (:func:`import_matplotlib`), and the figures are drawn as usual.

Long runs are drawn decimated (:func:`decimate`): above ``DRAWN_POINTS`` samples a line keeps, per bucket of
consecutive samples, its first, smallest, largest and last sample in time order, so every peak and the envelope of
a fast oscillation stay visible at the figure's resolution. The CSV and the metrics always use every sample.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

import numpy as np

from armgen.runtime.results import write_bytes
from armgen.runtime.trajectory import Trajectory

#: samples per line beyond which a line is drawn decimated (a 6-inch axis at 110 dpi is about 600 pixels wide)
DRAWN_POINTS = 2400
#: tick artists made per axis when a figure's axes are built (:func:`trajectory_axes`)
TICKS = 7


def decimate(t: np.ndarray, y: np.ndarray, points: int = DRAWN_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` with at most about ``points`` samples, keeping each bucket's first, min, max and last sample.

    Buckets hold ⌈4 len(t) / points⌉ consecutive samples; the kept samples stay in time order, so the line is the
    data's envelope at the drawing's resolution. Arrays of at most ``points`` samples are returned unchanged.
    """
    t, y = np.asarray(t), np.asarray(y)
    if len(t) <= points:
        return t, y
    size = int(np.ceil(4 * len(t) / points))
    m = (len(t) // size) * size
    idx = np.arange(m).reshape(-1, size)
    rows = y[:m].reshape(-1, size)
    picks = np.stack([idx[:, 0], idx[np.arange(len(idx)), rows.argmin(axis=1)],
                      idx[np.arange(len(idx)), rows.argmax(axis=1)], idx[:, -1]], axis=1)
    keep = np.unique(np.concatenate([np.sort(picks, axis=1).ravel(), np.arange(m, len(t))]))
    return t[keep], y[keep]


_warned = False   # this process has warned about MPLBACKEND


def import_matplotlib() -> str | None:
    """Import matplotlib whatever the environment's ``MPLBACKEND`` holds, and return why it was ignored, or None.

    matplotlib's import sets its backend from ``MPLBACKEND`` and raises ``ValueError`` for a name it does not know
    (a typo, a backend of another environment). armgen's figures use the Agg canvas directly, so it imports
    matplotlib with the variable hidden, then gives matplotlib the value as its import would have; a value
    matplotlib refuses is left out (matplotlib keeps its default backend) and the returned line says so. Nothing
    happens when matplotlib is imported already."""
    if "matplotlib" in sys.modules:
        return None
    value = os.environ.get("MPLBACKEND")
    if not value:
        import matplotlib  # noqa: F401
        return None
    del os.environ["MPLBACKEND"]
    try:
        import matplotlib
    finally:
        os.environ["MPLBACKEND"] = value
    try:
        matplotlib.rcParams["backend"] = value
    except ValueError:
        from matplotlib.backends import backend_registry
        return (f"MPLBACKEND={value!r} is not a matplotlib backend (one of {', '.join(backend_registry.list_builtin())},"
                f" or module://<module>): ignored, armgen draws its PNGs with Agg; unset it or fix it for other plots")
    return None


def warn_once(message: str | None) -> None:
    """Log ``message`` (from :func:`import_matplotlib`, here or in the figure child) as a warning of the ``armgen``
    logger, the first time this process has one."""
    global _warned
    if message and not _warned:
        _warned = True
        logging.getLogger("armgen").warning("%s", message)


def _matplotlib() -> None:
    """Import matplotlib for a figure drawn in this process (:func:`import_matplotlib`; its warning logged once)."""
    if "matplotlib" not in sys.modules:
        warn_once(import_matplotlib())


def load_matplotlib() -> None:
    """Import matplotlib's Agg canvas and load its fonts (a tiny figure drawn once): the first figure of a process
    then costs only its drawing (the figure child does this while its parent integrates,
    :mod:`armgen.runtime.figure_process`)."""
    fig = _agg_figure(1.0, 1.0)
    ax = fig.subplots()
    ax.plot([0.0, 1.0], [0.0, 1.0], label="desired")
    ax.set_ylabel(f"torque τ{_subscript(1)} (N m)")
    ax.legend()
    fig.canvas.draw()


def _agg_figure(width: float, height: float):
    _matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def new_figure(width: float, height: float):
    """An empty Agg-backed ``matplotlib.figure.Figure`` of ``width`` x ``height`` inches."""
    return _agg_figure(width, height)


def _subscript(k: int) -> str:
    """``k`` in Unicode subscript digits (plain text draws several times faster than mathtext)."""
    return str(k).translate(str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉"))


def trajectory_axes(n: int, sampled: bool = False):
    """The empty figure of a run of ``n`` joints (:func:`trajectory_figure` draws into it): one column per joint,
    rows q (rad), e = q_d − q (rad), τ (N m) against t (s), labelled; ``sampled``: the torque row shows every
    controller sample. Built before the run's data exists (the figure child builds it while its parent
    integrates: most of a figure's cost besides its rendering is its axes' ticks)."""
    _matplotlib()
    from matplotlib.ticker import MaxNLocator
    w = 5.5 * n  # figure width, inches: 0.9 in on the left for tick and axis labels, 0.15 in on the right
    fig = new_figure(w, 8)
    axes = fig.subplots(3, n, sharex=True, squeeze=False)
    for j in range(n):
        axes[0, j].set_ylabel(f"joint {j + 1} position (rad)")
        axes[1, j].set_ylabel(f"error e{_subscript(j + 1)} (rad)")
        axes[2, j].set_ylabel(f"torque τ{_subscript(j + 1)} (N m)" + (", every sample" if sampled else ""))
        axes[2, j].set_xlabel("time (s)")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
            # 4-6 ticks per axis: readable, and tick labels are most of the drawing time
            ax.yaxis.set_major_locator(MaxNLocator(5))
        axes[2, j].xaxis.set_major_locator(MaxNLocator(6))
    for ax in axes.flat:
        # the tick artists a draw would create (MaxNLocator(k) places at most k + 1 ticks), made now: the figure
        # child builds the axes while its parent integrates, and making ticks is a third of a figure's drawing
        ax.xaxis.get_major_ticks(TICKS)
        ax.yaxis.get_major_ticks(TICKS)
    # fixed margins: tight_layout would draw the 3 x n axes once more only to measure them
    fig.subplots_adjust(left=0.9 / w, right=1 - 0.15 / w, bottom=0.07, top=0.93, wspace=0.28, hspace=0.12)
    fig.armgen_layout = (n, bool(sampled))
    return fig


def trajectory_figure(tr: Trajectory, title: str | None = None, samples: Trajectory | None = None, *, axes=None):
    """One column per joint: q_d and q (rad), e = q_d − q (rad), τ (N m) against t (s), decimated for drawing,
    into ``axes`` (a figure of :func:`trajectory_axes` for this run's layout) or a new one.

    For a sampled run, ``samples`` (every controller sample) gives the torque panel: every τ_k is drawn (decimated
    to its envelope), so a torque that flips every sample shows; the output grid would hide it."""
    n = tr.q.shape[1]
    fig = trajectory_axes(n, samples is not None) if axes is None else axes
    if getattr(fig, "armgen_layout", None) != (n, samples is not None):
        raise ValueError(f"the figure is laid out for {getattr(fig, 'armgen_layout', None)}, not this run")
    grid = np.array(fig.axes, dtype=object).reshape(3, n)
    for j in range(n):
        ax = grid[0, j]
        ax.plot(*decimate(tr.t, tr.q_d[:, j]), "k--", lw=1.2, label="desired")
        ax.plot(*decimate(tr.t, tr.q[:, j]), "C0", lw=1.0, label="actual")
        if j == 0:   # one legend: every column draws the same two lines
            ax.legend(loc="upper right", fontsize=8)
        grid[1, j].plot(*decimate(tr.t, tr.q_d[:, j] - tr.q[:, j]), "C3", lw=1.0)
        src = tr if samples is None else samples
        grid[2, j].plot(*decimate(src.t, src.tau[:, j]), "C2", lw=1.0)
    fig.suptitle(title or _title(tr.scheme))
    return fig


def _title(scheme: str) -> str:
    """A scheme's figure title (:mod:`armgen.derive.control.registry`), its name for another run."""
    from armgen.derive.control import registry
    return registry.SCHEMES[scheme].title if scheme in registry.SCHEMES else scheme


def clear_trajectory_figure(fig) -> None:
    """Remove what :func:`trajectory_figure` drew into ``fig`` (its lines and legend), keeping the axes, labels and
    tick artists: drawing the next run into it gives the same PNG as drawing into a new :func:`trajectory_axes`
    figure, without building the axes again (the figure child reuses one figure per layout)."""
    for ax in fig.axes:
        for line in list(ax.lines):
            line.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.relim()
        ax.ignore_existing_data_limits = True


def plot_trajectory(tr: Trajectory, path: Path, title: str | None = None, samples: Trajectory | None = None, *,
                    axes=None) -> Path:
    """Write :func:`trajectory_figure` (into ``axes`` when given) as a PNG (atomically) and return the path."""
    return save_png(trajectory_figure(tr, title, samples, axes=axes), path, tight=False)


def png_bytes(fig, tight: bool = False) -> bytes:
    """``fig`` as a 110 dpi PNG (``tight_layout`` first when ``tight``). zlib level 1: the PNG is about 15 % larger
    than at the default level 6 and encodes about ten times faster (at level 6, encoding would be most of a figure's
    cost after drawing)."""
    import io
    if tight:
        fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png", pil_kwargs={"compress_level": 1})
    return buf.getvalue()


def save_png(fig, path: Path, tight: bool = False) -> Path:
    """Write ``fig`` as :func:`png_bytes` atomically and return the path."""
    write_bytes(path, png_bytes(fig, tight))
    return path

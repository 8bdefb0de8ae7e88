"""Figures of runs, one row per joint whatever the number of joints (at most 1600 px wide at :data:`DPI`):
a run's (:func:`trajectory_figure`: q_d and q over the evaluation window, |e| on a log scale, τ and u over the
whole run, ‖Θ̂‖ for adaptive laws) and a comparison of runs (:func:`compare_figure`: E_p per period and |e| of
each run overlaid, the ``compare.png`` of ``armgen table1``). Each figure's legend sits in its top band, off the
data; axes are labelled by panel (``ax.get_label()``: ``q1``, ``e1``, ``tau1``, ``u1``, ``theta``, ``ep1``).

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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armgen.runtime.results import write_bytes
from armgen.runtime.trajectory import Trajectory

#: samples per line beyond which a line is drawn decimated (a 3-inch panel at 110 dpi is about 330 pixels wide)
DRAWN_POINTS = 2400
#: tick artists made per axis when a figure's axes are built (:func:`trajectory_axes`: 5 or 6 are drawn)
TICKS = 6
#: PNG resolution (dots per inch)
DPI = 110
#: width (in) of a run's figure whatever its joints: 1540 px at DPI; the comparison figure's
WIDTH = 14.0
COMPARE_WIDTH = 11.0
#: margins and bands (in): left of the first column (its tick labels and "joint j"), right, between columns (the
#: next column's tick labels), between joint rows; the top band holds the title, the legend and the column titles,
#: the axis band the joint rows' time axis and the ‖Θ̂‖ row's title, the bottom band the last time axis
MARGIN_LEFT, MARGIN_RIGHT, COLUMN_GAP, ROW_GAP = 0.85, 0.2, 0.7, 0.22
TOP_BAND, AXIS_BAND, BOTTOM_BAND = 0.95, 0.7, 0.55
#: height (in) of the ‖Θ̂‖ row of an adaptive scheme's figure
THETA_ROW = 1.2
#: distance (in) of a y axis label from its axes' left edge and of an x axis label below its bottom edge
Y_LABEL_OFFSET, X_LABEL_OFFSET = 0.62, 0.3
#: buckets of an |e| envelope (:func:`envelope`: about two pixels each in a 3-inch panel)
ENVELOPE_BUCKETS = 150
#: decades a log |e| axis shows at most below its largest value
LOG_DECADES = 6
#: the colour of the evaluation window's shading
WINDOW_SHADE = "0.88"
#: entries per row of the comparison figure's legend, and the height (in) of each further row
LEGEND_COLUMNS, LEGEND_ROW = 5, 0.22
#: the dash patterns of a comparison figure's runs, in turn
DASHES = ("-", "--", "-.", ":")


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
    ax, log = fig.subplots(1, 2)
    ax.plot([0.0, 1.0], [0.0, 1.0], label="desired")
    ax.set_ylabel("τ (N m), |e| = |q_d − q| (rad/s²) ‖Θ‖")
    _log_axis(log)
    log.plot([1.0, 2.0], [1e-3, 1.0])
    fig.legend(handles=ax.lines)
    png_bytes(fig)   # PIL's PNG encoder and quantizer too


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


def _power_label(value: float, pos=None) -> str:
    """A log axis' tick label in plain text: ``10⁻³`` for a power of ten, empty otherwise (mathtext, matplotlib's
    default for log axes, costs several times more to draw)."""
    if not value > 0:
        return ""
    k = np.log10(value)
    if abs(k - round(k)) > 1e-9:
        return ""
    k = int(round(k))
    return "1" if k == 0 else "10" + str(k).translate(str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹"))


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = ENVELOPE_BUCKETS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, |y|)`` reduced to the largest |y| of each of about ``buckets`` runs of consecutive samples, at the
    run's first sample: the upper envelope of |y| that a log axis draws without the downward spikes of every zero
    crossing. Arrays of at most 2 ``buckets`` samples give every |y|."""
    t, a = np.asarray(t), np.abs(np.asarray(y))
    if len(t) <= 2 * buckets:
        return t, a
    size = int(np.ceil(len(t) / buckets))
    starts = np.arange(0, len(t), size)
    return t[starts], np.maximum.reduceat(a, starts)


def _log_limits(ax, values: np.ndarray, decades: int = LOG_DECADES, low_quantile: float = 0.02) -> None:
    """Set the log axis ``ax``'s y limits to whole decades around the positive ``values``: from the decade of
    their ``low_quantile`` (a run that starts exactly on the trajectory has errors of 1e-16 for its first few
    samples only), at most ``decades`` below the largest, at least two decades in all (so that at least three
    tick labels show), widened by a quarter of a decade at each end."""
    pos = values[np.isfinite(values) & (values > 0)] if len(values) else values
    if not len(pos):
        ax.set_ylim(1e-3, 1.0)
        return
    hi = np.ceil(np.log10(pos.max()))
    lo = max(np.floor(np.log10(np.quantile(pos, low_quantile))), hi - decades)
    # a quarter of a decade beyond the end decades: no point on a frame, no tick label at a row's edge
    ax.set_ylim(10.0 ** (min(lo, hi - 2) - 0.25), 10.0 ** (hi + 0.25))


def _log_axis(ax) -> None:
    """``ax``'s y axis logarithmic, ticks at (at most five) decades labelled in plain text, no minor ticks."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator
    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10.0, numticks=5))
    ax.yaxis.set_major_formatter(FuncFormatter(_power_label))
    ax.yaxis.set_minor_locator(NullLocator())


def trajectory_layout(scheme: str, n: int, sampled: bool = False) -> tuple:
    """The layout of a run's figure: ``(n, sampled, compensated, adaptive)``; a scheme of the registry draws u when
    its law has a compensation term and ‖Θ̂‖ when it adapts (:mod:`armgen.derive.control.registry`); a name
    outside it draws both (its trajectory has them)."""
    from armgen.derive.control import registry
    if scheme in registry.SCHEMES:
        law = registry.law_of(scheme)
        return int(n), bool(sampled), law.compensated, law.adaptive
    return int(n), bool(sampled), True, True


def _columns(compensated: bool) -> tuple[str, ...]:
    return ("q", "e", "tau") + (("u",) if compensated else ())


def _rows_height(n: int) -> float:
    """Height (in) of one joint's row: 2.1 in for one or two joints, down to 1.35 in from six joints on."""
    return max(1.35, min(2.1, 8.1 / n))


def _grid(width: float, height: float, n: int, cols: int, extra_row: float, top_band: float = TOP_BAND) -> list:
    """Rectangles (figure fractions) of an n x cols grid of axes under the top band (title, legend, column
    titles), then, when ``extra_row`` (its height, in) is not 0, one full-width axes below it."""
    row = _rows_height(n)
    usable = width - MARGIN_LEFT - MARGIN_RIGHT - (cols - 1) * COLUMN_GAP
    col = usable / cols
    rects = []
    for j in range(n):
        top = height - top_band - j * (row + ROW_GAP)
        rects.append([((MARGIN_LEFT + c * (col + COLUMN_GAP)) / width, (top - row) / height, col / width,
                       row / height) for c in range(cols)])
    if extra_row:
        bottom = BOTTOM_BAND
        rects.append([(MARGIN_LEFT / width, bottom / height, (width - MARGIN_LEFT - MARGIN_RIGHT) / width,
                       extra_row / height)])
    return rects


def _figure_height(n: int, extra_row: float) -> float:
    rows = n * _rows_height(n) + (n - 1) * ROW_GAP
    return TOP_BAND + rows + (AXIS_BAND + extra_row if extra_row else 0.0) + BOTTOM_BAND


def _limits(ax, x: tuple, *ys) -> None:
    """Set ``ax``'s x limits to ``x`` and its linear y limits to the range of ``ys`` (at least 0.2 % of their
    magnitude; ±1e-9 for a line at 0) widened by 5 %: about the limits autoscaling would give, without its passes
    over the artists."""
    lo, hi = float(x[0]), float(x[1])
    ax.set_xlim(lo, hi if hi > lo else lo + 1.0)
    values = [np.asarray(y, dtype=float) for y in ys if len(y)]
    values = [v[np.isfinite(v)] for v in values]
    values = [v for v in values if len(v)]
    if not values:
        ax.set_ylim(-1.0, 1.0)
        return
    ymin, ymax = min(v.min() for v in values), max(v.max() for v in values)
    # a (nearly) constant line, e.g. a joint held still: a span of at least 0.2 % of its value, so the tick labels
    # need no offset ("1e-6 - 1.5708" above the axes)
    least = 2e-3 * max(abs(ymin), abs(ymax))
    if ymax - ymin < least:
        mid = 0.5 * (ymin + ymax)
        ymin, ymax = mid - 0.5 * least, mid + 0.5 * least
    pad = 0.05 * (ymax - ymin) if ymax > ymin else 1e-9
    ax.set_ylim(ymin - pad, ymax + pad)


def _place_labels(ax, width: float, height: float) -> None:
    """Put ``ax``'s axis labels at fixed distances (in) from its edges, as wide tick labels would have them: an
    automatic position costs a measurement of every tick label at each draw."""
    ax.yaxis.set_label_coords(-Y_LABEL_OFFSET / width, 0.5)
    ax.xaxis.set_label_coords(0.5, -X_LABEL_OFFSET / height)


def _window_span(ax) -> None:
    """The evaluation window's shading of ``ax``, hidden until a draw places it (:func:`_shade`)."""
    from matplotlib.patches import Rectangle
    ax.armgen_span = ax.add_patch(Rectangle((0.0, 0.0), 1.0, 1.0, transform=ax.get_xaxis_transform(),
                                            color=WINDOW_SHADE, lw=0, zorder=0, visible=False))


def _shade(ax, window: tuple | None) -> None:
    """Show ``ax``'s window shading over ``window`` (s), or hide it (None)."""
    span = ax.armgen_span
    if window is None:
        span.set_visible(False)
        return
    span.set_x(window[0])
    span.set_width(window[1] - window[0])
    span.set_visible(True)


def _prepare_axis(ax, y_ticks: int = 4, time_axis: bool = True) -> None:
    """Grid, at most ``y_ticks`` + 1 y ticks (tick labels are most of a figure's drawing time), x ticks only on
    a ``time_axis`` (the bottom row of a column: the rows above it have neither ticks nor vertical grid lines,
    a third of the ticks a figure would draw), and the tick artists a draw would create, made now (the figure
    child builds the axes while its parent integrates)."""
    from matplotlib.ticker import MaxNLocator, NullLocator
    ax.set_autoscale_on(False)   # limits set by each draw (_limits): no autoscaling pass over the data
    ax.grid(alpha=0.3)
    if ax.get_yscale() == "linear":
        ax.yaxis.set_major_locator(MaxNLocator(y_ticks))
        ax.ticklabel_format(axis="y", useOffset=False)
    ax.xaxis.set_major_locator(MaxNLocator(5) if time_axis else NullLocator())
    ax.tick_params(labelsize=8, left=False, bottom=False)   # grid lines, no tick marks: fewer artists to draw
    if time_axis:
        ax.xaxis.get_major_ticks(TICKS)
    ax.yaxis.get_major_ticks(TICKS)


#: the lines of each panel of a run's figure (:func:`trajectory_axes`), as (format, line width): q_d dashed and q,
#: |e|, τ, u, ‖Θ̂‖
PANEL_LINES = {"q": (("k--", 1.1), ("C0", 1.0)), "e": (("C3", 1.0),), "tau": (("C2", 1.0),), "u": (("C1", 1.0),),
               "theta": (("C4", 1.0),)}


def _panel_lines(ax, name: str) -> None:
    """The lines of panel ``name`` (:data:`PANEL_LINES`), empty until a draw gives them their samples (one figure
    serves run after run: :func:`clear_trajectory_figure` empties them again, and no draw builds a line)."""
    ax.armgen_lines = [ax.plot([], [], fmt, lw=lw)[0] for fmt, lw in PANEL_LINES[name]]


def trajectory_axes(n: int, sampled: bool = False, compensated: bool = True, adaptive: bool = True):
    """The empty figure of a run of ``n`` joints (:func:`trajectory_figure` draws into it), one row per joint:
    q_d and q over the evaluation window (rad), |e| over the whole run on a log scale (rad), τ (N m) and, when
    ``compensated``, u (rad/s²) over the whole run; when ``adaptive``, a last row of ‖Θ̂‖ over the whole run.
    :data:`WIDTH` inches wide whatever ``n`` (1540 px at :data:`DPI`); ``sampled``: τ and u show every controller
    sample. Built before the run's data exists (the figure child builds it while its parent integrates: most of a
    figure's cost besides its rendering is its axes' ticks). Each axes' label (``ax.get_label()``) names its
    panel: ``q1``, ``e1``, ``tau1``, ``u1``, …, ``theta``."""
    _matplotlib()
    cols = _columns(compensated)
    extra = THETA_ROW if adaptive else 0.0
    height = _figure_height(n, extra)
    fig = new_figure(WIDTH, height)
    rects = _grid(WIDTH, height, n, len(cols), extra)
    row = _rows_height(n)
    col = rects[0][0][2] * WIDTH
    for j in range(n):
        for c, name in enumerate(cols):
            ax = fig.add_axes(rects[j][c], label=f"{name}{j + 1}")
            if name == "e":
                _log_axis(ax)
            _prepare_axis(ax, 3 if n > 4 else 4, time_axis=j == n - 1)
            if name != "q":
                _window_span(ax)
            _panel_lines(ax, name)
            if j == n - 1:
                ax.set_xlabel("time (s)", fontsize=9)
            _place_labels(ax, col, row)
        fig.axes[-len(cols)].set_ylabel(f"joint {j + 1}", fontsize=10)
    if adaptive:
        ax = fig.add_axes(rects[n][0], label="theta")
        _prepare_axis(ax, 4)
        _window_span(ax)
        _panel_lines(ax, "theta")
        ax.set_ylabel("‖Θ‖", fontsize=10)
        ax.set_xlabel("time (s)", fontsize=9)
        _place_labels(ax, rects[n][0][2] * WIDTH, THETA_ROW)
    fig.armgen_layout = (int(n), bool(sampled), bool(compensated), bool(adaptive))
    return fig


def _column_titles(sampled: bool, window: tuple | None, last_period: bool, shaded: bool) -> dict[str, str]:
    every = "every controller sample" if sampled else "whole run"
    where = ("last period" if last_period else "evaluation window") if window is not None else "whole run"
    if window is not None and not shaded:
        where = "whole run (= window)"
    return {"q": f"q_d (dashed) and q (rad), {where}", "e": "|e| = |q_d − q| (rad), envelope, whole run",
            "tau": f"τ (N m), {every}", "u": f"u (rad/s²), {every}"}


def _zoom(t: np.ndarray, window: tuple | None) -> slice:
    """The samples of ``t`` in ``window`` (the last window-length of what exists when the run ended earlier)."""
    if window is None or not len(t):
        return slice(None)
    t0, t1 = window
    end = min(t1, t[-1])
    start = max(t[0], end - (t1 - t0))
    return slice(int(np.searchsorted(t, start, "left")), int(np.searchsorted(t, end, "right")))


def trajectory_figure(tr: Trajectory, title: str | None = None, samples: Trajectory | None = None, *, axes=None,
                      window: tuple[float, float] | None = None, last_period: bool = True):
    """One row per joint (:func:`trajectory_axes`): q_d and q over the evaluation ``window`` (s; the whole run
    when None), |e| = |q_d − q| over the whole run on a log scale (its :func:`envelope`) with the window shaded,
    τ and (compensated schemes) u over the whole run, decimated for drawing; ‖Θ̂‖ below for adaptive schemes;
    into ``axes`` (a figure of :func:`trajectory_axes` for this run's layout) or a new one. ``last_period``: the
    window is the motion's last period (False: another evaluation window), as its title says.

    For a sampled run, ``samples`` (every controller sample) gives τ and u: every τ_k is drawn (decimated
    to its envelope), so a torque that flips every sample shows; the output grid would hide it."""
    _matplotlib()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    n = tr.q.shape[1]
    layout = trajectory_layout(tr.scheme, n, samples is not None)
    fig = trajectory_axes(*layout) if axes is None else axes
    if getattr(fig, "armgen_layout", None) != layout:
        raise ValueError(f"the figure is laid out for {getattr(fig, 'armgen_layout', None)}, not this run's {layout}")
    panels = {ax.get_label(): ax for ax in fig.axes}
    cols = _columns(layout[2])
    src = tr if samples is None else samples
    zoom = _zoom(tr.t, window)
    # the window shaded where it is part of the run (a window of the whole run, e.g. of a motion that does not
    # repeat, would only grey every panel)
    shade = window is not None and len(tr.t) > 0 and (window[0] > tr.t[0] + 1e-9 or window[1] < tr.t[-1] - 1e-9)
    run = (tr.t[0], tr.t[-1]) if len(tr.t) else (0.0, 1.0)
    zt = tr.t[zoom]
    for j in range(n):
        k = j + 1
        ax = panels[f"q{k}"]
        ax.armgen_lines[0].set_data(*decimate(zt, tr.q_d[zoom, j]))
        ax.armgen_lines[1].set_data(*decimate(zt, tr.q[zoom, j]))
        _limits(ax, (zt[0], zt[-1]) if len(zt) else run, tr.q_d[zoom, j], tr.q[zoom, j])
        ax = panels[f"e{k}"]
        te, ee = envelope(tr.t, tr.q_d[:, j] - tr.q[:, j])
        ax.armgen_lines[0].set_data(te, np.where(ee > 0, ee, np.nan))
        ax.set_xlim(run[0], run[1] if run[1] > run[0] else run[0] + 1.0)
        _log_limits(ax, ee)
        if not np.any(ee > 0):
            ax.text(0.5, 0.5, "no samples" if not len(ee) else "e = 0 throughout", transform=ax.transAxes,
                    ha="center", va="center", fontsize=9)
        for name in ("tau", "u"):
            if name in cols:
                y = getattr(src, name)[:, j]
                panels[f"{name}{k}"].armgen_lines[0].set_data(*decimate(src.t, y))
                _limits(panels[f"{name}{k}"], run, y)
        for name in cols[1:]:
            _shade(panels[f"{name}{k}"], window if shade else None)
    if layout[3]:
        ax = panels["theta"]
        ax.armgen_lines[0].set_data(*decimate(tr.t, tr.theta_norm))
        _limits(ax, run, tr.theta_norm)
        _shade(ax, window if shade else None)
    for name, text in _column_titles(samples is not None, window, last_period, shade).items():
        if name in cols:
            panels[f"{name}1"].set_title(text, fontsize=9, loc="left", y=1.0, pad=4)
    if layout[3]:
        panels["theta"].set_title("‖Θ‖, the norm of the fuzzy rule weights (adaptation), whole run", fontsize=9,
                                  loc="left", y=1.0, pad=4)
    handles = [Line2D([], [], color="k", ls="--", lw=1.1, label="q_d desired"),
               Line2D([], [], color="C0", lw=1.0, label="q actual")]
    if shade:
        handles.append(Patch(color=WINDOW_SHADE, label="last period (E_p, E_v)" if last_period
                             else "evaluation window (E_p, E_v)"))
    fig.legend(handles=handles, loc="upper right", ncol=len(handles), fontsize=9, frameon=False,
               bbox_to_anchor=(1 - MARGIN_RIGHT / WIDTH, 1 - 0.06 / fig.get_figheight()))
    fig.suptitle(title or _title(tr.scheme), x=MARGIN_LEFT / WIDTH, y=1 - 0.08 / fig.get_figheight(), ha="left",
                 va="top", fontsize=12)
    return fig


def _title(scheme: str) -> str:
    """A scheme's figure title (:mod:`armgen.derive.control.registry`), its name for another run."""
    from armgen.derive.control import registry
    return registry.SCHEMES[scheme].title if scheme in registry.SCHEMES else scheme


def clear_trajectory_figure(fig) -> None:
    """Remove what :func:`trajectory_figure` (or :func:`compare_figure`) drew into ``fig`` (its lines, shading,
    notes and legend), keeping the axes, labels and tick artists: drawing the next run into it gives the same PNG
    as drawing into a new :func:`trajectory_axes` figure, without building the axes again (the figure child reuses
    one figure per layout)."""
    for ax in fig.axes:
        kept = getattr(ax, "armgen_lines", [])
        for line in kept:
            line.set_data([], [])
        for artist in [*ax.lines, *ax.texts]:
            if not any(artist is line for line in kept):
                artist.remove()
        if hasattr(ax, "armgen_span"):
            ax.armgen_span.set_visible(False)
    for legend in list(fig.legends):
        legend.remove()


def plot_trajectory(tr: Trajectory, path: Path, title: str | None = None, samples: Trajectory | None = None, *,
                    axes=None, window: tuple[float, float] | None = None, last_period: bool = True) -> Path:
    """Write :func:`trajectory_figure` (into ``axes`` when given) as a PNG (atomically) and return the path."""
    return save_png(trajectory_figure(tr, title, samples, axes=axes, window=window, last_period=last_period), path,
                    tight=False)


#: line colours of the registry's schemes in the comparison figure (other runs take the next free colour)
SCHEME_COLOURS = {"uncompensated": "C3", "nominal": "C7", "fuzzy": "C1", "fbc": "C2", "ffc": "C0", "hinf": "C4"}


@dataclass
class CompareRun:
    """One run of a comparison figure (:func:`compare_figure`): its legend label, scheme (its colour), samples
    ``t`` (s) and ``e`` = q_d − q (samples × joints, rad), and E_p per period (periods × joints, rad²)."""

    label: str
    scheme: str
    t: np.ndarray
    e: np.ndarray
    ep_periods: np.ndarray

    @classmethod
    def of(cls, tr: Trajectory, ep_periods, label: str | None = None) -> "CompareRun":
        """The comparison entry of a run's trajectory (labelled by its scheme unless ``label``)."""
        return cls(label or tr.scheme, tr.scheme, np.asarray(tr.t), np.asarray(tr.q_d) - np.asarray(tr.q),
                   np.asarray(ep_periods, dtype=float))


def _colours(runs: list) -> list[str]:
    """A colour per run: its scheme's (:data:`SCHEME_COLOURS`) the first time, else the first colour unused."""
    used, out = set(), []
    spare = [f"C{k}" for k in (5, 6, 8, 9, 0, 1, 2, 3, 4, 7)]
    for r in runs:
        c = SCHEME_COLOURS.get(r.scheme)
        if c is None or c in used:
            c = next((x for x in spare if x not in used), "k")
        used.add(c)
        out.append(c)
    return out


def compare_layout(n: int, runs: int) -> tuple:
    """The layout of a comparison figure of ``runs`` runs of ``n`` joints (:func:`compare_axes`)."""
    return "compare", int(n), -(-int(runs) // LEGEND_COLUMNS)


def compare_axes(kind: str, n: int, legend_rows: int):
    """The empty comparison figure of a :func:`compare_layout`: per joint an E_p axes and an |e| axes, both
    logarithmic, under a top band with room for ``legend_rows`` rows of legend; :data:`COMPARE_WIDTH` inches wide
    whatever the joints. Built before the runs' data exists, as :func:`trajectory_axes`."""
    _matplotlib()
    from matplotlib.ticker import MaxNLocator
    width = COMPARE_WIDTH
    top = TOP_BAND + LEGEND_ROW * (legend_rows - 1)
    height = top - TOP_BAND + _figure_height(n, 0.0)
    fig = new_figure(width, height)
    rects = _grid(width, height, n, 2, 0.0, top)
    row = _rows_height(n)
    for j in range(n):
        for c, name in enumerate(("ep", "e")):
            ax = fig.add_axes(rects[j][c], label=f"{name}{j + 1}")
            _log_axis(ax)
            _prepare_axis(ax, time_axis=j == n - 1)
            if name == "ep" and j == n - 1:
                ax.xaxis.set_major_locator(MaxNLocator(6, integer=True))
            if c == 0:
                ax.set_ylabel(f"joint {j + 1}", fontsize=10)
            _place_labels(ax, rects[j][c][2] * width, row)
    fig.armgen_layout = (kind, int(n), int(legend_rows))
    return fig


def compare_figure(runs: list[CompareRun], title: str | None = None, *, periodic: bool = True,
                   cycle: float | None = None, axes=None):
    """Runs side by side, one row per joint: E_p per period (rad², log scale; per ``cycle`` s of a motion that
    does not repeat) of every run, and every run's |e| envelope (rad, log scale, :func:`envelope`) over its whole
    run, overlaid; one legend above the axes; into ``axes`` (a figure of :func:`compare_axes` for this layout) or a
    new one."""
    _matplotlib()
    from matplotlib.lines import Line2D
    n = runs[0].e.shape[1]
    layout = compare_layout(n, len(runs))
    fig = compare_axes(*layout) if axes is None else axes
    if getattr(fig, "armgen_layout", None) != layout:
        raise ValueError(f"the figure is laid out for {getattr(fig, 'armgen_layout', None)}, not {layout}")
    panels = {ax.get_label(): ax for ax in fig.axes}
    width, height = fig.get_figwidth(), fig.get_figheight()
    colours = _colours(runs)
    per = "period" if periodic else (f"window of {cycle:g} s" if cycle else "window")
    periods = max([len(r.ep_periods) for r in runs] + [1])
    starts = [r.t[0] for r in runs if len(r.t)]
    ends = [r.t[-1] for r in runs if len(r.t)]
    span = (min(starts), max(ends)) if starts and max(ends) > min(starts) else (0.0, 1.0)
    for j in range(n):
        for name in ("ep", "e"):
            ax = panels[f"{name}{j + 1}"]
            values = []
            for k, (r, colour) in enumerate(zip(runs, colours)):
                # runs that coincide stay visible: earlier runs drawn wider, in larger open markers, under later
                # ones with other dashes
                wide = max(1.0, 2.6 - 0.4 * k)
                if name == "ep":
                    ep = np.asarray(r.ep_periods, dtype=float)
                    y = ep[:, j] if ep.ndim == 2 and ep.shape[0] else np.zeros(0)
                    ax.plot(np.arange(1, len(y) + 1), np.where(y > 0, y, np.nan), "o-", color=colour, lw=1.0,
                            ms=2 * wide + 2, mfc="none", mew=1.1)
                else:
                    te, y = envelope(r.t, r.e[:, j])
                    ax.plot(te, np.where(y > 0, y, np.nan), color=colour, lw=wide, ls=DASHES[k % len(DASHES)])
                values.append(y)
            _log_limits(ax, np.concatenate(values), decades=2 * LOG_DECADES if name == "e" else 3 * LOG_DECADES,
                        low_quantile=0.0)
            ax.set_xlim(*((0.5, periods + 0.5) if name == "ep" else span))
            if j == n - 1:
                ax.set_xlabel(per if name == "ep" else "time (s)", fontsize=9)
    panels["ep1"].set_title(f"E_p per {per} (rad²)", fontsize=9, loc="left", y=1.0, pad=4)
    panels["e1"].set_title("|e| = |q_d − q| (rad), envelope, whole run", fontsize=9, loc="left", y=1.0, pad=4)
    handles = [Line2D([], [], color=c, lw=1.5, ls=DASHES[k % len(DASHES)], marker="o", mfc="none", label=r.label)
               for k, (r, c) in enumerate(zip(runs, colours))]
    fig.legend(handles=handles, loc="upper right", ncol=min(len(runs), LEGEND_COLUMNS), fontsize=9, frameon=False,
               bbox_to_anchor=(1 - MARGIN_RIGHT / width, 1 - 0.06 / height))
    fig.suptitle(title or "Runs compared", x=MARGIN_LEFT / width, y=1 - 0.08 / height, ha="left", va="top",
                 fontsize=12)
    return fig


def plot_compare(runs: list[CompareRun], path: Path, title: str | None = None, *, periodic: bool = True,
                 cycle: float | None = None, axes=None) -> Path:
    """Write :func:`compare_figure` (into ``axes`` when given) as a PNG (atomically) and return the path."""
    return save_png(compare_figure(runs, title, periodic=periodic, cycle=cycle, axes=axes), path)


def png_bytes(fig, tight: bool = False) -> bytes:
    """``fig`` as a PNG at :data:`DPI` (``tight_layout`` first when ``tight``): rendered by Agg, reduced to a
    palette of at most 256 colours (PIL's fast octree; a figure of lines on white has a few hundred shades, and
    the palette keeps them apart by eye) and compressed at zlib level 1. About a third of an RGBA PNG's encoding
    time and size; the same figure gives the same bytes."""
    import io

    from PIL import Image
    if tight:
        fig.tight_layout()
    dpi = fig.dpi
    fig.set_dpi(DPI)
    try:
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.get_renderer().buffer_rgba())
    finally:
        fig.set_dpi(dpi)
    image = Image.fromarray(rgba, "RGBA").quantize(colors=256, method=Image.Quantize.FASTOCTREE)
    buf = io.BytesIO()
    image.save(buf, format="png", compress_level=1)
    return buf.getvalue()


def save_png(fig, path: Path, tight: bool = False) -> Path:
    """Write ``fig`` as :func:`png_bytes` atomically and return the path."""
    write_bytes(path, png_bytes(fig, tight))
    return path


def job_layout(job: tuple) -> tuple | None:
    """The layout of a :class:`armgen.runtime.figure_process.Painter` job's figure (:func:`trajectory_layout`,
    :func:`compare_layout`), None for another job."""
    kind, _, payload = job
    if kind == "trajectory":
        tr = payload["tr"]
        return trajectory_layout(tr.scheme, tr.q.shape[1], payload["samples"] is not None)
    if kind == "compare" and payload["runs"]:
        return compare_layout(payload["runs"][0].e.shape[1], len(payload["runs"]))
    return None


def layout_axes(layout: tuple):
    """The empty figure of ``layout`` (:func:`trajectory_axes` or :func:`compare_axes`)."""
    return compare_axes(*layout) if layout[0] == "compare" else trajectory_axes(*layout)


def draw_job(job: tuple, axes=None) -> Path:
    """Draw one job of :class:`armgen.runtime.figure_process.Painter` and return its path: ``("trajectory", path,
    keywords of plot_trajectory)`` (into ``axes`` when given) or ``("compare", path, keywords of plot_compare)``."""
    kind, path, payload = job
    if kind == "trajectory":
        payload = dict(payload)
        return plot_trajectory(payload.pop("tr"), path, axes=axes, **payload)
    if kind == "compare":
        payload = dict(payload)
        return plot_compare(payload.pop("runs"), path, axes=axes, **payload)
    raise ValueError(f"unknown figure job {kind!r}")

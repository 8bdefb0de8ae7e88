"""Figures that read at any number of joints (issue #25, item 2): joints as rows at most 1600 px wide, legends off
the data, |e| on a log scale, u and ‖Θ̂‖ for the laws that have them, the evaluation window zoomed and named,
compare.png of a table's schemes, ``Simulation.plot(ax=...)`` and ``armgen.compare``."""

import io

import numpy as np
import pytest

import armgen
from armgen.runtime import figure_process
from armgen.runtime.figures import (CompareRun, compare_axes, compare_figure, compare_layout, png_bytes,
                                    trajectory_axes, trajectory_figure, trajectory_layout)
from armgen.runtime.trajectory import Trajectory


def trajectory(n=2, samples=1885, scheme="ffc", dt=0.01):
    """A run of ``n`` joints whose error decays from 1e-2 to 1e-4 rad (and τ, u, ‖Θ̂‖ of other magnitudes)."""
    t = np.arange(samples) * dt
    wave = np.stack([0.4 * np.sin((j % 3 + 1) * t) for j in range(n)], axis=1)
    e = (1e-2 * np.exp(-t / 4)[:, None] + 1e-4) * np.cos(t[:, None] + np.arange(n))
    return Trajectory(scheme, t, wave - e, np.cos(t)[:, None] * np.ones(n), wave, np.ones((samples, n)),
                      30 * wave + 5, 3 * e, 1 - np.exp(-t / 5))


def png_size(data: bytes) -> tuple[int, int]:
    from PIL import Image
    return Image.open(io.BytesIO(data)).size


def data_areas(fig):
    fig.canvas.draw()
    return [ax.get_window_extent() for ax in fig.axes]


def overlapping(fig, areas=None) -> list[str]:
    """Every legend of ``fig`` (figure legends and axes legends) that overlaps an axes' data area (``areas``: the
    figure's :func:`data_areas`, drawn here when not given)."""
    areas = data_areas(fig) if areas is None else areas
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert legends, "the figure has a legend"
    bad = []
    for legend in legends:
        box = legend.get_window_extent()
        bad += [f"legend over {ax.get_label()}" for ax, area in zip(fig.axes, areas) if box.overlaps(area)]
    return bad


@pytest.mark.parametrize("n", [2, 6, 7])
@pytest.mark.parametrize("scheme, sampled", [("ffc", False), ("uncompensated", False), ("hinf", True)])
def test_a_runs_figure_is_at_most_1600_px_wide_with_its_legend_off_the_data(n, scheme, sampled):
    """The figure within 1600 px, its legend off every data area, no two axes overlapping; and for every window
    and last_period, no two column titles overlapping (those figures drawn into one figure of the run's layout,
    cleared in between: the same PNG as a new figure, as
    test_figures_are_the_same_bytes_drawn_again_and_into_a_reused_figure asserts)."""
    from armgen.runtime.figures import clear_trajectory_figure
    tr = trajectory(n, scheme=scheme)
    fig = trajectory_figure(tr, samples=trajectory(n, 3 * len(tr.t), scheme, 0.01 / 3) if sampled else None,
                            window=(tr.t[-1] - 2 * np.pi, tr.t[-1]))
    width, height = png_size(png_bytes(fig))
    assert width <= 1600 and height <= 1600, (width, height)
    areas = data_areas(fig)
    assert overlapping(fig, areas) == []
    # no two axes overlap either (rows of 7 joints stay apart), nor two column titles
    assert not [(a, b) for i, a in enumerate(areas) for b in areas[i + 1:] if a.overlaps(b)]
    titled = None
    for window in (None, (tr.t[0], tr.t[-1]), (tr.t[-1] - 2 * np.pi, tr.t[-1])):
        for last in (True, False):
            if titled is not None:
                clear_trajectory_figure(titled)
            titled = trajectory_figure(tr, window=window, last_period=last, axes=titled)
            titled.canvas.draw()
            boxes = [ax._left_title.get_window_extent() for ax in titled.axes if ax.get_title(loc="left")]
            assert not [(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1:] if a.overlaps(b)]


@pytest.mark.parametrize("n", [2, 6, 7])
@pytest.mark.parametrize("runs", [5, 7])
def test_the_comparison_figure_is_at_most_1600_px_wide_with_its_legend_off_the_data(n, runs):
    schemes = ["nominal", "uncompensated", "fuzzy", "fbc", "ffc", "hinf", "ffc"][:runs]
    entries = [CompareRun.of(trajectory(n, scheme=s), np.full((3, n), 10.0 ** -k), label=f"{s} {k}")
               for k, s in enumerate(schemes)]
    fig = compare_figure(entries)
    width, _ = png_size(png_bytes(fig))
    assert width <= 1600
    assert overlapping(fig) == []
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [e.label for e in entries]
    colours = [line.get_color() for line in fig.legends[0].get_lines()]
    assert len(set(colours)) == runs                         # two ffc runs: two colours


def test_rows_are_joints_the_error_is_logarithmic_and_u_and_theta_are_drawn_for_the_laws_that_have_them():
    tr = trajectory(7)
    fig = trajectory_figure(tr, window=(tr.t[-1] - 2 * np.pi, tr.t[-1]))
    panels = {ax.get_label(): ax for ax in fig.axes}
    assert sorted(panels) == sorted([f"{x}{j}" for x in ("q", "e", "tau", "u") for j in range(1, 8)] + ["theta"])
    for j in range(7):
        e = panels[f"e{j + 1}"]
        assert e.get_yscale() == "log"
        lo, hi = e.get_ylim()
        assert lo < 1e-4 < 1e-2 < hi                        # both the first and the converged error show
        row = [panels[f"{x}{j + 1}"].get_position() for x in ("q", "e", "tau", "u")]
        assert len({round(p.y0, 6) for p in row}) == 1       # one joint per row
        assert np.array_equal(panels[f"u{j + 1}"].get_lines()[0].get_ydata(), tr.u[:, j])
    assert np.array_equal(panels["theta"].get_lines()[0].get_ydata(), tr.theta_norm)
    unc = {ax.get_label() for ax in trajectory_figure(trajectory(7, scheme="uncompensated")).axes}
    assert not {"theta", "u1"} & unc and "e7" in unc         # computed torque alone: u = 0, no rule weights
    hinf = {ax.get_label() for ax in trajectory_figure(trajectory(2, scheme="hinf")).axes}
    assert "u1" in hinf and "theta" not in hinf               # the H-infinity term: u, no adaptation
    assert trajectory_layout("hinf", 2) == (2, False, True, False)


def test_the_position_panel_zooms_on_the_window_and_names_it():
    tr = trajectory(2, samples=12567)                          # 20 periods: a band unless zoomed
    window = (tr.t[-1] - 2 * np.pi, tr.t[-1])
    titles = {}
    for last in (True, False):
        fig = trajectory_figure(tr, window=window, last_period=last)
        q = {ax.get_label(): ax for ax in fig.axes}["q1"]
        assert q.get_xlim() == pytest.approx(window, abs=0.011)
        assert min(q.get_lines()[0].get_xdata()) >= window[0] - 0.011
        titles[last] = q.get_title(loc="left")
        legend = [t.get_text() for t in fig.legends[0].get_texts()]
        assert legend[-1] == ("last period (E_p, E_v)" if last else "evaluation window (E_p, E_v)")
    assert "last period" in titles[True] and "evaluation window" in titles[False]
    everything = trajectory_figure(tr, window=(0.0, tr.t[-1]), last_period=False)   # a motion that does not repeat
    assert not [ax for ax in everything.axes if hasattr(ax, "armgen_span") and ax.armgen_span.get_visible()]
    assert "whole run (= window)" in {ax.get_label(): ax for ax in everything.axes}["q1"].get_title(loc="left")
    assert len(everything.legends[0].get_texts()) == 2       # no shading to name
    whole = {ax.get_label(): ax for ax in trajectory_figure(tr).axes}["q1"]
    assert "whole run" in whole.get_title(loc="left") and whole.get_xlim() == pytest.approx((0, tr.t[-1]))


def test_a_run_that_failed_early_zooms_on_its_last_window_length():
    tr = trajectory(2, samples=500)                            # ended at 5 s, the window was 12.6-18.8 s
    q = {ax.get_label(): ax for ax in trajectory_figure(tr, window=(4 * np.pi, 6 * np.pi)).axes}["q1"]
    assert q.get_xlim() == pytest.approx((0.0, tr.t[-1]))
    empty = Trajectory("ffc", np.zeros(0), *[np.zeros((0, 2))] * 6, np.zeros(0))
    fig = trajectory_figure(empty, window=(0.0, 1.0))           # no sample at all: a figure that says so
    assert "no samples" in [t.get_text() for ax in fig.axes for t in ax.texts]
    assert png_bytes(fig)[:4] == b"\x89PNG"


def test_figures_are_the_same_bytes_drawn_again_and_into_a_reused_figure():
    from armgen.runtime.figures import clear_trajectory_figure
    a, b = trajectory(6, scheme="uncompensated"), trajectory(6, samples=900, scheme="uncompensated")
    b.tau[:] *= 1e3
    window = (a.t[-1] - 2 * np.pi, a.t[-1])
    first = png_bytes(trajectory_figure(a, window=window))
    assert png_bytes(trajectory_figure(a, window=window)) == first
    fig = trajectory_figure(b, axes=trajectory_axes(*trajectory_layout("uncompensated", 6)))
    clear_trajectory_figure(fig)
    assert png_bytes(trajectory_figure(a, window=window, axes=fig)) == first
    runs = [CompareRun.of(trajectory(2, scheme=s), np.full((3, 2), 1e-5)) for s in ("fbc", "ffc")]
    fresh = png_bytes(compare_figure(runs))
    assert png_bytes(compare_figure(runs)) == fresh
    other = [CompareRun.of(trajectory(2, 700, s), np.full((5, 2), 1e-9)) for s in ("nominal", "uncompensated")]
    fig = compare_figure(other, "other", periodic=False, cycle=2.0, axes=compare_axes(*compare_layout(2, 2)))
    clear_trajectory_figure(fig)
    assert png_bytes(compare_figure(runs, axes=fig)) == fresh
    with pytest.raises(ValueError):
        compare_figure(runs + runs + runs, axes=fig)          # 6 runs: two legend rows, another layout


def test_a_motion_that_does_not_repeat_is_compared_per_window():
    runs = [CompareRun.of(trajectory(2, scheme=s), np.full((2, 2), 1e-5)) for s in ("uncompensated", "ffc")]
    panels = {ax.get_label(): ax for ax in compare_figure(runs, periodic=False, cycle=5.0).axes}
    assert panels["ep1"].get_title(loc="left") == "E_p per window of 5 s (rad²)"
    assert panels["ep2"].get_xlabel() == "window of 5 s"
    assert {ax.get_label(): ax for ax in compare_figure(runs).axes}["ep2"].get_xlabel() == "period"


def test_the_comparison_is_drawn_by_the_figure_child_of_the_runs_and_is_its_in_process_figure(tmp_path,
                                                                                               monkeypatch):
    """Under the command line (USE, DEFER) the table's comparison goes to the runs' figure child, which is still
    running and has built its axes ahead; without it, it is drawn here; the two PNGs are the same bytes."""
    runs = [CompareRun.of(trajectory(2, scheme=s), np.full((3, 2), 1e-5)) for s in ("uncompensated", "ffc")]
    monkeypatch.setattr(figure_process, "USE", True)
    monkeypatch.setattr(figure_process, "DEFER", True)
    with figure_process.run_figures(tmp_path, 2, False, ["uncompensated", "ffc"], compare=True) as painter:
        painter.draw(trajectory(2), tmp_path / "ffc.png")
    figure_process.draw_compare(runs, tmp_path / "compare.png", "t")
    assert [job[0] for job in painter._jobs] == ["trajectory", "compare"]
    figure_process.finish()
    monkeypatch.setattr(figure_process, "DEFER", False)
    figure_process.draw_compare(runs, tmp_path / "here.png", "t")   # nothing pending: drawn in this process
    assert (tmp_path / "compare.png").read_bytes() == (tmp_path / "here.png").read_bytes()


# ------------------------------------------------------------------------------------------------ API
def simulation(n=2, scheme="ffc", periodic=True):
    from armgen.runtime.api.simulation import Simulation
    from armgen.runtime.loops import SchemeResult
    tr = trajectory(n, scheme=scheme)
    res = SchemeResult(scheme, tr, None, np.full((3, n), 1e-5), None, None, None, None)
    return Simulation(res, (tr.t[-1] - 2 * np.pi, tr.t[-1]), 2 * np.pi, periodic=periodic)


def test_compare_overlays_runs_of_the_api(tmp_path):
    a, b = simulation(scheme="uncompensated"), simulation(scheme="ffc")
    fig = armgen.compare([a, b], tmp_path / "c.png")
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"
    panels = {ax.get_label(): ax for ax in fig.axes}
    assert sorted(panels) == ["e1", "e2", "ep1", "ep2"] and len(panels["e1"].get_lines()) == 2
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["uncompensated", "ffc"]
    twice = armgen.compare([b, b])                             # the same scheme twice: numbered
    assert [t.get_text() for t in twice.legends[0].get_texts()] == ["ffc (1)", "ffc (2)"]
    named = armgen.compare({"L = 1e6": a, "L = 1e7": b})
    assert [t.get_text() for t in named.legends[0].get_texts()] == ["L = 1e6", "L = 1e7"]


@pytest.mark.parametrize("args, kwargs, field", [
    (([],), {}, "simulations"),
    (([1, 2],), {}, "simulations"),
    (("ffc",), {}, "simulations"),
    ((None,), {}, "simulations"),
    (("mixed",), {}, "simulations"),
    (("pair",), {"labels": ["only one"]}, "labels"),
    (("pair",), {"labels": "ab"}, "labels"),
])
def test_compare_refuses_what_is_not_runs_of_one_arm(args, kwargs, field):
    pair = [simulation(), simulation(scheme="fbc")]
    value = {"mixed": [simulation(2), simulation(3)], "pair": pair}.get(args[0], args[0]) \
        if isinstance(args[0], str) else args[0]
    with pytest.raises(armgen.InputError) as info:
        armgen.compare(value, **kwargs)
    assert info.value.field == field


def test_plot_draws_one_quantity_into_the_users_axes():
    from matplotlib.figure import Figure
    ax = Figure().subplots()
    a, b = simulation(), simulation(scheme="uncompensated")
    assert a.plot(ax=ax) is ax and b.plot(ax=ax, joints=[2]) is ax
    assert [line.get_label() for line in ax.get_lines()] == ["ffc joint 1", "ffc joint 2", "uncompensated"]
    assert ax.get_yscale() == "log" and ax.get_ylabel() == "|e| (rad)"
    tau = Figure().subplots()
    a.plot(ax=tau, quantity="tau", joints=1)
    assert np.array_equal(tau.get_lines()[0].get_ydata(), a.tau[:, 0]) and tau.get_yscale() == "linear"
    theta = Figure().subplots()
    a.plot(ax=theta, quantity="theta_norm")
    assert len(theta.get_lines()) == 1


@pytest.mark.parametrize("kwargs, field", [
    ({"ax": "not an axes"}, "ax"),
    ({"quantity": "torque"}, "quantity"),
    ({"joints": [0]}, "joints"),
    ({"joints": [3]}, "joints"),
    ({"joints": [True]}, "joints"),
    ({"joints": [1.5]}, "joints"),
    ({"joints": []}, "joints"),
    ({"joints": "1"}, "joints"),
])
def test_plot_into_axes_refuses_bad_arguments(kwargs, field):
    from matplotlib.figure import Figure
    kwargs = {"ax": Figure().subplots(), **kwargs}
    with pytest.raises(armgen.InputError) as info:
        simulation().plot(**kwargs)
    assert info.value.field == field


def test_table1_writes_compare_png_and_a_failed_table_a_partial_one(tmp_path):
    from armgen.runtime.api.table1 import write_compare
    from armgen.derive.study import load_study
    from armgen.runtime.loops import SchemeResult
    spec = load_study("paper")
    results = {s: SchemeResult(s, trajectory(2, scheme=s), None, np.full((3, 2), 1e-5)) for s in ("fbc", "ffc")}
    assert write_compare(results, tmp_path, spec, failed=False) == tmp_path / "compare.png"
    assert write_compare(results, tmp_path, spec, failed=True) == tmp_path / "compare.partial.png"
    assert (tmp_path / "compare.png").read_bytes()[:4] == (tmp_path / "compare.partial.png").read_bytes()[:4] \
        == b"\x89PNG"

"""The command line's figures are drawn by a child process (runtime/figure_process.py) while it integrates: the
same PNG as drawn in-process, a figure the child cannot draw is drawn in-process, and SIGTERM leaves no file."""

import os
import subprocess
import sys
import time

import numpy as np

from armgen.runtime import figure_process
from armgen.runtime.figures import plot_trajectory, trajectory_layout
from armgen.runtime.trajectory import Trajectory


def trajectory(n=2, samples=3000):
    t = np.arange(samples) * 0.01
    wave = np.stack([np.sin((j + 1) * t) for j in range(n)], axis=1)
    return Trajectory("ffc", t, 0.9 * wave, np.cos(t)[:, None] * np.ones(n), wave, np.ones((samples, n)),
                      50 * np.sign(wave), wave, np.zeros(samples))


def test_the_childs_figure_is_the_in_process_figure(tmp_path):
    tr = trajectory()
    painter = figure_process.Painter()
    assert painter._child is not None
    painter.draw(tr, tmp_path / "child.png", "a title")
    painter.close()
    plot_trajectory(tr, tmp_path / "here.png", "a title")
    assert (tmp_path / "child.png").read_bytes() == (tmp_path / "here.png").read_bytes()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_axes_built_ahead_give_the_same_figure(tmp_path):
    """Announced figures (a plan: the child builds their empty axes during the run) are the in-process figure,
    byte for byte, for a continuous and a sampled run; an announcement that does not match a run's layout is
    ignored (the figure is built then)."""
    tr, samples = trajectory(n=2), trajectory(n=2, samples=6000)
    painter = figure_process.Painter()
    painter.plan([trajectory_layout("ffc", 2), trajectory_layout("ffc", 2, sampled=True),
                  trajectory_layout("ffc", 3)])                   # the 3-joint figure is never drawn: unused
    painter.draw(tr, tmp_path / "child.png")
    painter.draw(tr, tmp_path / "child_sampled.png", samples=samples)
    painter.draw(tr, tmp_path / "child_again.png")                # nothing left ahead for it: built now
    painter.close()
    plot_trajectory(tr, tmp_path / "here.png")
    plot_trajectory(tr, tmp_path / "here_sampled.png", samples=samples)
    here = (tmp_path / "here.png").read_bytes()
    assert (tmp_path / "child.png").read_bytes() == here == (tmp_path / "child_again.png").read_bytes()
    assert (tmp_path / "child_sampled.png").read_bytes() == (tmp_path / "here_sampled.png").read_bytes() != here


def test_a_figure_refuses_axes_of_another_layout():
    import pytest
    from armgen.runtime.figures import trajectory_axes, trajectory_figure
    with pytest.raises(ValueError):
        trajectory_figure(trajectory(n=2), axes=trajectory_axes(3))


def test_without_a_child_the_figure_is_drawn_in_process(tmp_path, monkeypatch):
    def no_process(*a, **k):
        raise OSError("no processes here")

    monkeypatch.setattr(figure_process.subprocess, "Popen", no_process)
    painter = figure_process.Painter()
    painter.draw(trajectory(), tmp_path / "f.png")
    painter.close()
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


def test_a_child_stopped_while_drawing_leaves_no_temporary_file(tmp_path):
    painter = figure_process.Painter()
    for k in range(6):
        painter.draw(trajectory(n=6, samples=20000), tmp_path / f"f{k}.png")
    time.sleep(1.5)  # the child is drawing
    painter._stop()  # what a signal to the parent does (SIGTERM, then SIGKILL after 5 s)
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert leftovers == []


def test_a_prestarted_child_goes_to_the_first_run_and_an_unused_one_is_ended():
    figure_process.prestart()
    spare = figure_process._SPARE
    assert spare is not None and spare._child.poll() is None      # running, importing matplotlib
    figure_process.prestart()                                     # idempotent: still one child
    assert figure_process._SPARE is spare
    assert figure_process.painter() is spare                      # the first run takes it
    assert figure_process.painter() is not spare                  # later runs start their own
    figure_process.prestart()
    child = figure_process._SPARE._child
    figure_process.discard()                                      # no run took it: ended
    assert figure_process._SPARE is None and child.wait(timeout=10) is not None
    spare._stop()
    figure_process.painter()._stop()                              # the one started for a later run, too


def test_the_command_line_ends_its_prestarted_child_when_no_run_draws(monkeypatch, capsys, tmp_path):
    from armgen.runtime import cli
    started = []
    real = figure_process.Painter

    class Recording(real):
        def __init__(self):
            super().__init__()
            started.append(self)

    monkeypatch.setattr(figure_process, "Painter", Recording)
    assert cli.main(["simulate", "--scheme", "ffc", "--horizon", "1e9", "--out", str(tmp_path)]) == 2   # bad input
    assert len(started) == 1 and started[0]._child is None         # started before parsing, then ended
    assert figure_process._SPARE is None
    assert cli.main(["check", "paper"]) == 0                       # a command that draws nothing starts none
    assert len(started) == 1


def test_the_csv_is_written_before_the_figure_is_asked_for(tmp_path):
    """A figure never exists without its data: the child is sent the run only once its CSV is on disk."""
    from armgen.runtime.loops import SchemeResult
    from armgen.runtime.results import write_scheme_files
    seen = []

    class Spy:
        def draw(self, tr, path, title, samples=None, **figure):
            seen.append((path.name, (tmp_path / "ffc.csv").exists()))

    res = SchemeResult("ffc", trajectory(), None, [], None, None, None, None)
    write_scheme_files(res, tmp_path, Spy())
    assert seen == [("ffc.png", True)]


def test_an_interrupt_abandons_the_figures_and_other_failures_still_draw_them(tmp_path, monkeypatch):
    import pytest
    from armgen.derive.study import load_study
    from armgen.runtime.figure_process import run_figures
    monkeypatch.setattr(figure_process, "USE", True)
    study = load_study("paper")
    with pytest.raises(KeyboardInterrupt):    # Ctrl-C: the child ended at once, nothing drawn here
        with run_figures(tmp_path, study.n, False, 1) as painter:
            painter.draw(trajectory(), tmp_path / "interrupted.png")
            child = painter._child
            raise KeyboardInterrupt
    assert child.wait(timeout=10) is not None and not (tmp_path / "interrupted.png").exists()
    with pytest.raises(ValueError):           # the runs that ended keep their figures
        with run_figures(tmp_path, study.n, False, 1) as painter:
            painter.draw(trajectory(), tmp_path / "kept.png")
            raise ValueError("a later scheme failed")
    assert (tmp_path / "kept.png").read_bytes()[:4] == b"\x89PNG"


def test_the_child_does_not_run_the_users_modules(tmp_path, monkeypatch):
    """The child starts with -P: a matplotlib.py in the current folder is not imported (-m alone would put the
    folder first on sys.path)."""
    (tmp_path / "matplotlib.py").write_text("open('ran', 'w').write('user code ran')\nraise ImportError\n")
    monkeypatch.chdir(tmp_path)
    painter = figure_process.Painter()
    painter.draw(trajectory(), tmp_path / "f.png")
    painter.close()
    assert not (tmp_path / "ran").exists() and (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


def test_a_bad_mplbackend_is_ignored_with_one_warning(tmp_path):
    """MPLBACKEND naming no backend (matplotlib's import raises): the command line writes its CSV and figure,
    exit 0, and says once on stderr that MPLBACKEND is ignored, naming the allowed values and the fix."""
    import os
    env = dict(os.environ, MPLBACKEND="nonsense")
    proc = subprocess.run([sys.executable, "-m", "armgen.runtime.cli", "simulate", "--scheme", "uncompensated",
                           "--horizon", "7", "--interpreted", "--quiet", "--out", str(tmp_path)], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "MPLBACKEND" in line]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("armgen: warning: MPLBACKEND='nonsense' is not a matplotlib backend")
    assert "agg, cairo" in lines[0] and "unset it" in lines[0]
    assert (tmp_path / "uncompensated.csv").stat().st_size > 1000
    assert (tmp_path / "uncompensated.png").read_bytes()[:4] == b"\x89PNG"


def test_a_figure_drawn_in_process_ignores_a_bad_mplbackend_and_keeps_a_good_one(tmp_path):
    """In a process of its own (matplotlib not yet imported): with MPLBACKEND=nonsense the figure is the one
    drawn here, byte for byte, and one warning is logged; a valid MPLBACKEND stays matplotlib's backend."""
    import os
    script = ("import sys; from pathlib import Path; from test_figure_process import trajectory; "
              "from armgen.runtime.figures import plot_trajectory; "
              "plot_trajectory(trajectory(), Path(sys.argv[1])); import matplotlib; print(matplotlib.get_backend())")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(os.path.dirname(__file__)),
                                                       os.environ.get("PYTHONPATH", "")]))
    runs = {}
    for value in ("nonsense", "svg"):
        runs[value] = subprocess.run([sys.executable, "-c", script, str(tmp_path / f"{value}.png")],
                                     env=dict(env, MPLBACKEND=value), capture_output=True, text=True, timeout=120)
        assert runs[value].returncode == 0, runs[value].stderr
    plot_trajectory(trajectory(), tmp_path / "here.png")   # this process's matplotlib, as it was imported
    assert (tmp_path / "nonsense.png").read_bytes() == (tmp_path / "here.png").read_bytes()
    assert runs["nonsense"].stderr.count("MPLBACKEND='nonsense' is not a matplotlib backend") == 1
    assert runs["svg"].stdout.strip() == "svg" and runs["svg"].stderr == ""


def forked_drawers(pid: int) -> list[int]:
    """The child processes of process ``pid`` (Linux /proc)."""
    from pathlib import Path
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def test_a_tables_figures_are_shared_among_forked_drawers_and_drawn_as_in_process(tmp_path, monkeypatch):
    """Several figures go to one child that forks a copy of itself per further CPU (at most MAX_CHILDREN) as soon as
    matplotlib is loaded; each figure is the in-process figure byte for byte (trajectories larger than a pipe holds,
    written by the sender thread), and the copies are gone once the painter is closed."""
    monkeypatch.setattr(figure_process.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    pool = figure_process.painters(3)
    assert isinstance(pool, figure_process.Painter)
    trs = [trajectory(n=2, samples=20000 + 1000 * k) for k in range(3)]   # ~1.5 MB pickled each
    pool.plan([trajectory_layout("ffc", 2)] * len(trs))
    for k, tr in enumerate(trs):
        pool.draw(tr, tmp_path / f"child{k}.png", f"run {k}")
    deadline, copies = time.monotonic() + 20, []
    while not copies and time.monotonic() < deadline:
        copies = forked_drawers(pool._child.pid)
        time.sleep(0.05)
    assert len(copies) == 1                        # two CPUs: the child and one copy draw
    pool.close()
    assert not any(os.path.exists(f"/proc/{pid}/status") and "zombie" not in open(f"/proc/{pid}/status").read()
                   for pid in copies)
    for k, tr in enumerate(trs):
        plot_trajectory(tr, tmp_path / f"here{k}.png", f"run {k}")
        assert (tmp_path / f"child{k}.png").read_bytes() == (tmp_path / f"here{k}.png").read_bytes()
    for figures, cpus in ((1, {0, 1}), (5, {0})):   # one figure, or one CPU: one drawer
        monkeypatch.setattr(figure_process.os, "sched_getaffinity", lambda pid, c=cpus: c, raising=False)
        one = figure_process.painters(figures)
        one.plan([trajectory_layout("ffc", 2)])
        one.draw(trs[0], tmp_path / f"one{figures}.png", "run 0")
        time.sleep(1.0)
        assert forked_drawers(one._child.pid) == []
        one.close()
        assert (tmp_path / f"one{figures}.png").read_bytes() == (tmp_path / "here0.png").read_bytes()


def test_a_cleared_figure_draws_the_next_run_as_a_new_figure_would(tmp_path):
    """The child reuses one figure per layout (clear_trajectory_figure): a run drawn into a figure that held
    another run of other magnitudes and length is the PNG of a new figure, byte for byte (limits, ticks, legend)."""
    from armgen.runtime.figures import clear_trajectory_figure, png_bytes, trajectory_axes, trajectory_figure
    first, second = trajectory(n=3, samples=5000), trajectory(n=3, samples=1200)
    second.q[:] *= 40.0
    second.tau[:] *= 1e-3
    fig = trajectory_figure(first, "first", axes=trajectory_axes(3))
    first_png = png_bytes(fig)
    clear_trajectory_figure(fig)
    reused = png_bytes(trajectory_figure(second, "second", axes=fig))
    fresh = png_bytes(trajectory_figure(second, "second", axes=trajectory_axes(3)))
    assert reused == fresh != first_png


def test_a_plan_gives_each_layout_to_one_drawer_balanced():
    """A table's plan (its jobs' layouts in order): each layout is built by one drawer, the largest group first
    to the least loaded; with fewer layouts than drawers the jobs alternate."""
    from armgen.runtime.figure_process import deal_plan
    plain, adaptive, compare = (7, False, False, False), (7, False, True, True), ("compare", 7, 5)
    owners = deal_plan([plain, plain, adaptive, adaptive, adaptive, compare], 2)
    assert owners[adaptive] == [0] and owners[plain] == [1] and owners[compare] == [1]
    assert deal_plan([adaptive, adaptive, adaptive], 2) == {adaptive: [0, 1, 0]}
    assert deal_plan([plain, adaptive], 1) == {plain: [0], adaptive: [0]}


def test_a_planned_table_drawn_out_of_order_gives_the_in_process_figures(tmp_path, monkeypatch):
    """Runs end in any order (--jobs): each job goes to a drawer of its layout, whatever its place, and every
    figure is the in-process one byte for byte, a sampled run's and an unplanned layout's included."""
    monkeypatch.setattr(figure_process.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    pool = figure_process.painters(4)
    runs = [("uncompensated", 2, None), ("ffc", 2, None), ("fbc", 2, trajectory(n=2, samples=6000)),
            ("ffc", 3, None)]
    pool.plan([trajectory_layout("uncompensated", 2), trajectory_layout("ffc", 2),
               trajectory_layout("fbc", 2, sampled=True)])      # the 3-joint run is not in the plan
    trs = {}
    for k in (3, 2, 0, 1):   # not the plan's order
        scheme, n, samples = runs[k]
        tr = trajectory(n=n, samples=3000 + 100 * k)
        tr.scheme = scheme
        trs[k] = tr
        pool.draw(tr, tmp_path / f"child{k}.png", f"run {k}", samples=samples)
    pool.close()
    for k, tr in trs.items():
        plot_trajectory(tr, tmp_path / f"here{k}.png", f"run {k}", samples=runs[k][2])
        assert (tmp_path / f"child{k}.png").read_bytes() == (tmp_path / f"here{k}.png").read_bytes(), k


def printed_by(code: str, *modes: str) -> dict[str, list[str]]:
    """The words ``python -c code MODE`` prints, per mode (each in a fresh process: matplotlib's classes are
    patched once per process)."""
    return {mode: subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, check=True
                                 ).stdout.split() for mode in modes}


def test_the_child_skips_matplotlibs_setter_docs_and_only_there():
    """The child creates matplotlib's artist classes without their generated set() docstrings (a third of their
    import time); a process that did not ask for it keeps them."""
    code = ("import sys; from armgen.runtime import figure_speedups\n"
            "if sys.argv[1] == 'skip': figure_speedups.skip_setter_docs()\n"
            "import matplotlib.lines\nprint(matplotlib.lines.Line2D.set.__doc__ is None)")
    assert printed_by(code, "skip", "keep") == {"skip": ["True"], "keep": ["False"]}


def test_the_childs_text_layouts_are_cached_and_change_no_pixel():
    """The child lays out and rasterises each text once (figure_speedups.cache_text_layouts): installed, it serves
    the later draws of a reused figure, and the PNGs are those of matplotlib's own text layout and glyph rendering
    (rotated labels and mathtext, font features and language ranges included), byte for byte."""
    code = ("import hashlib, sys\nimport numpy as np\nfrom armgen.runtime import figure_speedups\n"
            "from armgen.runtime import figures as F\nfrom armgen.runtime.trajectory import Trajectory\n"
            "if sys.argv[1] == 'cache': figure_speedups.cache_text_layouts()\n"
            "from matplotlib.backends.backend_agg import RendererAgg\n"
            "t = np.arange(900) * 0.01; w = np.stack([np.sin((j + 1) * t) for j in range(3)], axis=1)\n"
            "tr = Trajectory('ffc', t, 0.9 * w, w, w, w, 50 * w, w, 1e3 * t)\n"
            "fig = F.trajectory_axes(*F.trajectory_layout('ffc', 3)); out = []\n"
            "for title in ('first', r'second τ ‖Θ‖ 10⁻³ $x_1^2$ $\\sqrt{y}$', 'first'):\n"
            "    F.trajectory_figure(tr, title, axes=fig, window=(3.0, 9.0))\n"
            "    out.append(hashlib.sha256(F.png_bytes(fig)).hexdigest()); F.clear_trajectory_figure(fig)\n"
            "ranges = F.new_figure(3, 1); note = ranges.text(0.1, 0.5, 'fi ffl 10⁻³', fontsize=12)\n"
            "note.set_fontfeatures(['-liga']); note.set_language([('en', 0, 3), ('fr', 3, 6)])\n"
            "out.append(hashlib.sha256(F.png_bytes(ranges) + F.png_bytes(ranges)).hexdigest())\n"
            "from matplotlib.text import Text\n"
            "print(getattr(RendererAgg.draw_text, 'armgen_cached', False), Text._get_layout.__module__,\n"
            "      RendererAgg._draw_text_glyphs_and_boxes.__module__, *out)")
    out = printed_by(code, "cache", "plain")
    assert out["cache"][:3] == ["True", "armgen.runtime.figure_speedups", "armgen.runtime.figure_speedups"]
    assert out["plain"][:3] == ["False", "matplotlib.text", "matplotlib.backends.backend_agg"]
    assert out["cache"][3:] == out["plain"][3:] and out["cache"][3] == out["cache"][5] != out["cache"][4]


def test_the_childs_text_caches_keep_no_figure_alive_and_wait_for_a_checked_matplotlib():
    """The layout cache holds its renderers weakly (each holds a figure's pixels): figures drawn and dropped leave
    no renderer behind. On a matplotlib release the caches were not checked against, nothing is patched."""
    code = ("import gc, sys\nimport numpy as np\nimport matplotlib\n"
            "if sys.argv[1] == 'other': matplotlib.__version__ = '3.99.0'\n"
            "from armgen.runtime import figure_speedups\nfigure_speedups.cache_text_layouts()\n"
            "from armgen.runtime import figures as F\nfrom armgen.runtime.trajectory import Trajectory\n"
            "from matplotlib.backends.backend_agg import RendererAgg\n"
            "t = np.arange(300) * 0.01; w = np.stack([np.sin(t), np.cos(t)], axis=1)\n"
            "for k in range(3):\n"
            "    F.png_bytes(F.trajectory_figure(Trajectory('ffc', t, w, w, w, w, w, w, t), f'run {k}'))\n"
            "gc.collect()\n"
            "print(getattr(RendererAgg.draw_text, 'armgen_cached', False), "
            "sum(isinstance(o, RendererAgg) for o in gc.get_objects()))")
    assert printed_by(code, "checked", "other") == {"checked": ["True", "0"], "other": ["False", "0"]}


def test_the_child_yields_the_cpu_to_the_runs():
    """The figure child runs at a lower priority than the process that integrates (the table comes first)."""
    painter = figure_process.Painter()
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            if os.getpriority(os.PRIO_PROCESS, painter._child.pid) > os.getpriority(os.PRIO_PROCESS, 0):
                break
            time.sleep(0.05)
        assert os.getpriority(os.PRIO_PROCESS, painter._child.pid) - os.getpriority(os.PRIO_PROCESS, 0) == \
            min(figure_process.NICENESS, 19 - os.getpriority(os.PRIO_PROCESS, 0))
    finally:
        painter.close()

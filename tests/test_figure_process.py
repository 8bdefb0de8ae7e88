"""The command line's figures are drawn by a child process (runtime/figure_process.py) while it integrates: the
same PNG as drawn in-process, a figure the child cannot draw is drawn in-process, and SIGTERM leaves no file."""

import time

import numpy as np

from armgen.runtime import figure_process
from armgen.runtime.figures import plot_trajectory
from armgen.runtime.simulate import Trajectory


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

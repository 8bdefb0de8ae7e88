"""Figures drawn by a child process while this one integrates (the command line's runs).

A fresh process pays matplotlib's imports and font loading (a large part of a second) before its first figure.
Inside the process that integrates, the imports cannot overlap the integration: CasADi takes the GIL back while
CVODES runs (to notice Ctrl-C), so a Python thread importing matplotlib beside it would about double a short run's
integration time. A child process does not share the GIL: :class:`Painter` starts
``python -m armgen.runtime.figure_process`` when a run that will draw begins — the command line starts one before it
even parses its arguments (:func:`prestart`), so that the imports overlap its own as well; the child imports
matplotlib on the other core, builds the empty axes of each figure announced (:meth:`Painter.prepare`, as a run
begins; one figure per layout, cleared and reused for the next run), then draws each trajectory it receives
(pickled over its stdin, as each run ends) into it, writes its PNG atomically, and answers one line per figure on its
stdout. :meth:`Painter.close` waits for it; a figure the child
could not draw (or every figure, when no child could be started) is drawn in this process, so a figure is never
lost to the child. A table's runs share their figures among one child per CPU (:class:`Painters`).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import queue
import subprocess
import sys
import threading
from pathlib import Path

from armgen.runtime.cpus import usable_cpus

#: the child gets this long (s) to finish its figures once the runs are done
WAIT = 120.0
#: whether runs that write figures use a child (the command line turns it on; a library caller draws in-process,
#: where a notebook may want the figures anyway)
USE = False
#: the most figure children one command starts (:func:`painters`)
MAX_CHILDREN = 4
#: a Painter started ahead of the runs (:func:`prestart`), handed to the first run that draws (:func:`painter`)
_SPARE: "Painter | None" = None
#: whether runs that ended normally leave their painters for :func:`finish` instead of waiting for their figures
#: (the command line: it prints its results first, then waits for the figures)
DEFER = False
#: painters whose runs have ended and whose figures are still being drawn (:data:`DEFER`)
_PENDING: list = []


class Painter:
    """Draw trajectory figures in a child process (module docstring); ``draw`` then ``close``."""

    def __init__(self):
        self._jobs: list[tuple] = []
        try:
            # -P: the current folder is not put on sys.path (-m would): a user's matplotlib.py there is never run
            self._child = subprocess.Popen([sys.executable, "-P", "-m", __name__], stdin=subprocess.PIPE,
                                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        except OSError:
            self._child = None
        # the messages go through a thread: a trajectory is larger than a pipe holds, and writing it here would wait
        # for the child to finish the figure it is drawing before this process could integrate the next run
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._sender = threading.Thread(target=self._pump, name="armgen-figures", daemon=True)
        if self._child is not None:
            self._sender.start()

    def _pump(self) -> None:
        """The sender thread: write each pickled message to the child's stdin, until ``None``; a child that went
        away (a broken pipe) ends it: the figures it did not confirm are drawn here at :meth:`close`."""
        while True:
            data = self._outbox.get()
            if data is None:
                return
            try:
                self._child.stdin.write(data)
                self._child.stdin.flush()
            except (OSError, ValueError, AttributeError):   # the child ended, or _stop closed the pipe
                return

    def prepare(self, n: int, sampled: bool = False) -> None:
        """Say that a figure of ``n`` joints (``sampled``: a sampled run's) will follow: the child builds its empty
        axes (:func:`armgen.runtime.figures.trajectory_axes`) while this process integrates."""
        self._send(("prepare", int(n), bool(sampled)))

    def draw(self, tr, path: Path, title: str | None = None, samples=None) -> None:
        """Ask for the figure of ``tr`` (:func:`armgen.runtime.figures.plot_trajectory`) at ``path``."""
        job = (tr, Path(path), title, samples)
        self._jobs.append(job)
        self._send(("draw", *job))

    def _send(self, message: tuple) -> None:
        if self._child is not None:
            try:
                self._outbox.put(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL))
            except (pickle.PicklingError, TypeError, AttributeError):
                self._stop()

    def abandon(self) -> None:
        """End the child now and forget its figures (a run interrupted by Ctrl-C or a signal: exit at once, without
        drawing here what it did not finish; a figure it was writing leaves no file)."""
        self._stop()
        self._jobs = []

    def close(self) -> None:
        """Wait for the child's figures (and log the warning it sent, if any); draw here every one it did not
        confirm."""
        from armgen.runtime.figures import warn_once
        done: set[str] = set()
        if self._child is not None:
            try:
                self._outbox.put(None)
                self._sender.join(WAIT)   # every message written (or the child gone)
                out, _ = self._child.communicate(timeout=WAIT)  # closes its stdin: the child ends after its jobs
                lines = out.decode("utf-8", "replace").splitlines()
                done = {line[3:] for line in lines if line.startswith("ok ")}
                for line in lines:
                    if line.startswith("warning "):
                        warn_once(line[8:])
            except (OSError, subprocess.TimeoutExpired):
                self._stop()
            except BaseException:  # Ctrl-C while waiting: the child is in the same process group; end it
                self._stop()
                raise
        from armgen.runtime.figures import plot_trajectory
        for tr, path, title, samples in self._jobs:
            if str(path) not in done:
                plot_trajectory(tr, path, title, samples=samples)
        self._jobs = []

    def _stop(self) -> None:
        """End the child: SIGTERM first (it removes the temporary file of a figure it is writing), then SIGKILL."""
        self._outbox.put(None)   # the sender thread ends (a write it is blocked in fails with the child)
        if self._child is not None:
            self._child.terminate()
            try:
                self._child.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._child.kill()
                self._child.wait()
            self._child = None


class Painters:
    """Several :class:`Painter` s with one painter's interface: figure k (its ``prepare`` and its ``draw``, both in
    the runs' order) goes to child k mod the count, so the children draw a table's figures side by side on the
    machine's cores once the runs are done (a 7-joint figure takes about a second to draw)."""

    def __init__(self, painters: list[Painter]):
        self._all = painters
        self._prepared = self._drawn = 0

    def prepare(self, n: int, sampled: bool = False) -> None:
        self._all[self._prepared % len(self._all)].prepare(n, sampled)
        self._prepared += 1

    def draw(self, tr, path: Path, title: str | None = None, samples=None) -> None:
        self._all[self._drawn % len(self._all)].draw(tr, path, title, samples)
        self._drawn += 1

    def abandon(self) -> None:
        for p in self._all:
            p.abandon()

    def close(self) -> None:
        for p in self._all:   # each waits for its own child; they draw at the same time
            p.close()


def painters(figures: int) -> "Painter | Painters":
    """A painter for ``figures`` figures: the pre-started one (:func:`painter`), joined by more children when there
    are more figures and more CPUs than one (at most :data:`MAX_CHILDREN` in all)."""
    first = painter()
    count = max(1, min(figures, usable_cpus(), MAX_CHILDREN))
    return first if count == 1 else Painters([first, *(Painter() for _ in range(count - 1))])


def prestart() -> None:
    """Start a painter's child now, for the first run that will draw (:func:`painter`); :func:`discard` ends it
    if none did. The command line calls it first thing for the commands that draw."""
    global _SPARE
    if _SPARE is None:
        _SPARE = Painter()


def painter() -> Painter:
    """The pre-started painter (:func:`prestart`), else a new one."""
    global _SPARE
    spare, _SPARE = _SPARE, None
    return spare if spare is not None else Painter()


def discard() -> None:
    """End a pre-started child that no run took (nothing to draw: bad input, a failure before the runs)."""
    global _SPARE
    spare, _SPARE = _SPARE, None
    if spare is not None:
        spare._stop()


@contextlib.contextmanager
def run_figures(out_dir, n: int, sampled: bool, runs: int):
    """The figure children of ``runs`` runs of ``n`` joints (``sampled``: sampled runs' figures) that write into
    ``out_dir``, when the CLI asked for them (:data:`USE`), else None (figures drawn in the runs' process).
    Started now, so they import matplotlib and build the figures' axes while this process integrates; closed at
    the end (their figures written, here if a child could not; under :data:`DEFER` by :func:`finish`, once the
    results are printed) — or, when the runs were interrupted (Ctrl-C, SIGTERM/SIGHUP: interrupts.Terminated),
    abandoned: exit at once; every CSV written stays, figures not yet drawn are not."""
    painter = painters(runs) if out_dir is not None and USE else None
    if painter is None:
        yield None
        return
    try:
        for _ in range(runs):
            painter.prepare(n, sampled)
        yield painter
    except KeyboardInterrupt:
        painter.abandon()
        raise
    except BaseException:
        painter.close()
        raise
    if DEFER:
        _PENDING.append(painter)
    else:
        painter.close()


def finish() -> None:
    """Wait for the figures of the runs that ended (:data:`DEFER`), drawing here any a child did not."""
    while _PENDING:
        _PENDING[0].close()
        _PENDING.pop(0)


def abandon_pending() -> None:
    """End the children of the runs that ended without waiting for their figures (Ctrl-C, a signal)."""
    while _PENDING:
        _PENDING.pop(0).abandon()


def _serve() -> None:
    """The child: build the axes of every figure announced (``prepare``) and draw every job (``draw``) read from
    stdin, one ``ok PATH`` or ``error PATH`` line each (first a ``warning TEXT`` line when matplotlib ignored
    ``MPLBACKEND``: :func:`armgen.runtime.figures.import_matplotlib`)."""
    from armgen.runtime.figures import (clear_trajectory_figure, import_matplotlib, load_matplotlib, plot_trajectory,
                                        trajectory_axes)
    ignored = import_matplotlib()   # a bad MPLBACKEND: the parent shows the warning
    if ignored:
        print(f"warning {ignored}", flush=True)
    load_matplotlib()  # the imports and the fonts, while the parent integrates
    stdin = sys.stdin.buffer
    ready: dict[tuple, object] = {}   # (n, sampled) -> the empty figure of that layout
    while True:
        try:
            kind, *message = pickle.load(stdin)
        except EOFError:
            return
        if kind == "prepare":
            if tuple(message) not in ready:   # one figure per layout: each draw clears it for the next
                try:
                    ready[tuple(message)] = trajectory_axes(*message)
                except Exception:  # noqa: BLE001 - the draw then builds its own
                    pass
            continue
        tr, path, title, samples = message
        fig = ready.pop((tr.q.shape[1], samples is not None), None)
        try:
            plot_trajectory(tr, path, title, samples=samples, axes=fig)
            print(f"ok {path}", flush=True)
        except Exception:  # noqa: BLE001 - the parent draws it instead
            print(f"error {path}", flush=True)
            continue
        if fig is not None:
            clear_trajectory_figure(fig)
            ready[(tr.q.shape[1], samples is not None)] = fig


if __name__ == "__main__":  # pragma: no cover - run as the child of a Painter
    from armgen.runtime import interrupts
    try:
        with interrupts.converting():  # SIGTERM from the parent: the figure's temporary file is removed
            _serve()
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group: the parent reports it
        pass
    sys.stdout.flush()
    os._exit(0)  # every figure is written and closed: skip the interpreter's teardown (0.1-0.2 s the parent waits)

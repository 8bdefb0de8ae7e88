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
lost to the child. A table's runs share their figures among one drawer per CPU: the child forks copies of itself
when the first figure is asked for, matplotlib loaded and the announced figures' axes built (:func:`painters`, :func:`_serve`).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import queue
import signal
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
#: the most drawing processes one command's figure child runs (itself and its forked copies: :func:`painters`)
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

    def workers(self, count: int) -> None:
        """Ask the child for ``count`` drawers (it forks ``count`` − 1 copies of itself before the first figure)."""
        self._send(("workers", int(count)))

    def prepare(self, n: int, sampled: bool = False, scheme: str | None = None) -> None:
        """Say that a figure of ``n`` joints (``sampled``: a sampled run's; of ``scheme``, whose law decides the
        u and ‖Θ̂‖ panels: :func:`armgen.runtime.figures.trajectory_layout`) will follow: the child builds its
        empty axes (:func:`armgen.runtime.figures.trajectory_axes`) while this process integrates."""
        from armgen.runtime.figures import trajectory_layout
        self._send(("prepare", trajectory_layout(scheme, n, sampled)))

    def draw(self, tr, path: Path, title: str | None = None, samples=None, *, window=None,
             last_period: bool = True) -> None:
        """Ask for the figure of ``tr`` (:func:`armgen.runtime.figures.plot_trajectory`, its evaluation ``window``
        and ``last_period`` as there) at ``path``."""
        self._job(("trajectory", Path(path), {"tr": tr, "title": title, "samples": samples, "window": window,
                                              "last_period": last_period}))

    def prepare_compare(self, n: int, runs: int) -> None:
        """Say that a comparison figure of ``runs`` runs of ``n`` joints will follow (the child builds its axes,
        :func:`armgen.runtime.figures.compare_axes`, while this process integrates)."""
        from armgen.runtime.figures import compare_layout
        self._send(("prepare", compare_layout(n, runs)))

    def compare(self, runs, path: Path, title: str | None = None, *, periodic: bool = True,
                cycle: float | None = None) -> None:
        """Ask for the comparison figure of ``runs`` (:func:`armgen.runtime.figures.plot_compare`) at ``path``."""
        self._job(("compare", Path(path), {"runs": list(runs), "title": title, "periodic": periodic,
                                           "cycle": cycle}))

    def _job(self, job: tuple) -> None:
        self._jobs.append(job)
        self._send(("draw", job))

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
        from armgen.runtime.figures import draw_job
        for job in self._jobs:
            if str(job[1]) not in done:
                draw_job(job)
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


def painters(figures: int) -> "Painter":
    """A painter for ``figures`` figures: the pre-started one (:func:`painter`), asked for one drawer per figure, CPU
    and at most :data:`MAX_CHILDREN` (its child forks the others at the first figure, matplotlib loaded: :func:`_serve`)."""
    first = painter()
    if first is not None:   # None: the figures are drawn in this process
        first.workers(max(1, min(figures, usable_cpus(), MAX_CHILDREN)))
    return first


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
def run_figures(out_dir, n: int, sampled: bool, runs, compare: bool = False):
    """The figure children of ``runs`` (the schemes, or a number of runs of schemes not named) of ``n`` joints
    (``sampled``: sampled runs' figures; ``compare``: and their comparison, :func:`draw_compare`) that write into
    ``out_dir``, when the CLI asked for them (:data:`USE`), else None (figures drawn in the runs' process).
    Started now, so they import matplotlib and build the figures' axes while this process integrates; closed at
    the end (their figures written, here if a child could not; under :data:`DEFER` by :func:`finish`, once the
    results are printed) — or, when the runs were interrupted (Ctrl-C, SIGTERM/SIGHUP: interrupts.Terminated),
    abandoned: exit at once; every CSV written stays, figures not yet drawn are not."""
    schemes = [None] * runs if isinstance(runs, int) else list(runs)
    painter = painters(len(schemes) + bool(compare)) if out_dir is not None and USE else None
    if painter is None:
        yield None
        return
    try:
        from armgen.runtime.figures import trajectory_layout
        layouts = {trajectory_layout(s, n, sampled): s for s in schemes}   # one figure per layout is reused
        for s in layouts.values():
            painter.prepare(n, sampled, s)
        if compare:
            painter.prepare_compare(n, len(schemes))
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


def draw_compare(runs, path: Path, title: str | None = None, *, periodic: bool = True,
                 cycle: float | None = None) -> None:
    """The comparison figure of a table's runs (:func:`armgen.runtime.figures.plot_compare`) at ``path``: drawn
    by the figure child of the runs that have just ended when they left it for :func:`finish` (:data:`DEFER`, the
    command line), else here."""
    if _PENDING:
        _PENDING[-1].compare(runs, path, title, periodic=periodic, cycle=cycle)
        return
    from armgen.runtime.figures import plot_compare
    plot_compare(runs, path, title, periodic=periodic, cycle=cycle)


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
    ``MPLBACKEND``: :func:`armgen.runtime.figures.import_matplotlib`).

    ``("workers", k)`` asks for k drawers: when the first job arrives, this process forks k − 1 copies of itself
    (matplotlib imported, fonts loaded, the empty figures announced so far built: nothing of that is paid again)
    and deals the jobs round-robin to itself and to them; each copy writes its own lines to the same stdout, and this process
    ends after them. This process draws in its main thread (a signal stops a drawing there, its temporary file
    removed) while a thread reads and deals the jobs that follow."""
    from armgen.runtime.figures import import_matplotlib, load_matplotlib
    ignored = import_matplotlib()   # a bad MPLBACKEND: the parent shows the warning
    if ignored:
        print(f"warning {ignored}", flush=True)
    load_matplotlib()  # the imports and the fonts, while the parent integrates
    drawer, stdin = _Drawer(), sys.stdin.buffer
    workers, peers = 1, []            # peers: (pid, pipe) of the forked drawers
    local: queue.SimpleQueue = queue.SimpleQueue()
    try:
        first = None
        while first is None:   # until the first job: no thread yet, so that forking is safe
            try:
                kind, *message = pickle.load(stdin)
            except EOFError:
                return
            if kind == "workers":
                workers = max(1, int(message[0]))
            elif kind == "prepare":
                drawer.prepare(tuple(message[0]))
            else:
                first = message[0]
        while len(peers) + 1 < workers:   # the copies inherit every figure built so far
            sys.stdout.flush()
            peer = _fork_drawer(drawer)
            if peer is None:
                break
            peers.append(peer)
        dealer = threading.Thread(target=_deal, args=(stdin, first, local, peers), daemon=True)
        dealer.start()
        drawer.loop_queue(local)
    finally:
        for pid, _ in peers:
            _reap(pid)


def _deal(stdin, first, local: queue.SimpleQueue, peers: list) -> None:
    """The child's dealer thread: job k to this process (``local``) or to forked drawer k mod (copies + 1), the
    first job and then every one read from ``stdin``; at its end every drawer is told there is no more."""
    jobs = 0
    message = ("draw", first)
    try:
        while True:
            kind, rest = message[0], message[1]
            if kind == "prepare":
                local.put(("prepare", tuple(rest)))
            elif kind == "draw":
                target = jobs % (len(peers) + 1)
                jobs += 1
                if target == 0:
                    local.put(("draw", rest))
                else:
                    pickle.dump(rest, peers[target - 1][1], protocol=pickle.HIGHEST_PROTOCOL)
                    peers[target - 1][1].flush()
            try:
                message = pickle.load(stdin)
            except EOFError:
                return
    except (OSError, ValueError, pickle.UnpicklingError):   # the parent or a copy went away
        return
    finally:
        local.put(None)
        for _, pipe in peers:
            try:
                pipe.close()   # the copy ends after its jobs
            except OSError:
                pass


class _Drawer:
    """The figures of one drawing process: one empty figure per layout, built ahead and reused."""

    def __init__(self):
        self.ready: dict[tuple, object] = {}   # a trajectory_layout -> the empty figure of that layout

    def prepare(self, layout: tuple) -> None:
        from armgen.runtime.figures import layout_axes
        if layout not in self.ready:   # one figure per layout: each draw clears it for the next
            try:
                self.ready[layout] = layout_axes(layout)
            except Exception:  # noqa: BLE001 - the draw then builds its own
                pass

    def draw(self, job) -> None:
        """Draw one job (into its layout's figure, built ahead, when there is one) and answer its line on
        stdout."""
        from armgen.runtime.figures import clear_trajectory_figure, draw_job, job_layout
        path = job[1]
        layout = job_layout(job)
        fig = self.ready.pop(layout, None) if layout is not None else None
        try:
            draw_job(job, axes=fig)
            print(f"ok {path}", flush=True)
        except Exception:  # noqa: BLE001 - the parent draws it instead
            print(f"error {path}", flush=True)
            return
        if fig is not None:
            clear_trajectory_figure(fig)
            self.ready[layout] = fig

    def loop_queue(self, jobs: queue.SimpleQueue) -> None:
        """Handle ("prepare", layout) and ("draw", job) items until None."""
        while (item := jobs.get()) is not None:
            kind, message = item
            if kind == "prepare":
                self.prepare(message)
            else:
                self.draw(message)

    def loop_pipe(self, pipe) -> None:
        while True:
            try:
                message = pickle.load(pipe)
            except EOFError:
                return
            self.draw(message)


def _fork_drawer(drawer: _Drawer):
    """Fork a copy of this drawing process that draws the jobs written to the returned pipe: (pid, pipe), or None
    when the system cannot fork (the jobs are then drawn here)."""
    try:
        r, w = os.pipe()
        pid = os.fork()
    except OSError:
        return None
    if pid == 0:   # the copy: draw what the first process deals it, then leave at once
        os.close(w)
        try:
            drawer.loop_pipe(os.fdopen(r, "rb"))
        except BaseException:  # noqa: BLE001 - SIGTERM/Ctrl-C: the figure's temporary file is already removed
            pass
        sys.stdout.flush()
        os._exit(0)
    os.close(r)
    return pid, os.fdopen(w, "wb")


def _reap(pid: int) -> None:
    """Wait for a forked drawer; end it when this process is being stopped."""
    try:
        os.waitpid(pid, 0)
    except BaseException:  # noqa: BLE001 - interrupted while waiting: take the copy down with this process
        try:
            os.kill(pid, signal.SIGTERM)
            os.waitpid(pid, 0)
        except OSError:
            pass
        raise


if __name__ == "__main__":  # pragma: no cover - run as the child of a Painter
    from armgen.runtime import interrupts
    try:
        with interrupts.converting():  # SIGTERM from the parent: the figure's temporary file is removed
            _serve()
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group: the parent reports it
        pass
    sys.stdout.flush()
    os._exit(0)  # every figure is written and closed: skip the interpreter's teardown (0.1-0.2 s the parent waits)

"""Figures drawn by a child process while this one integrates (the command line's runs).

A fresh process pays matplotlib's imports and font loading (a large part of a second) before its first figure.
Inside the process that integrates, the imports cannot overlap the integration: CasADi takes the GIL back while
CVODES runs (to notice Ctrl-C), so a Python thread importing matplotlib beside it would about double a short run's
integration time. A child process does not share the GIL: :class:`Painter` starts
``python -m armgen.runtime.figure_process`` when a run that will draw begins — the command line starts one before it
even parses its arguments (:func:`prestart`), so that the imports overlap its own as well; the child imports
matplotlib on the other core, draws each trajectory it receives (pickled over its stdin, as each run ends), writes
its PNG atomically, and answers one line per figure on its stdout; while no trajectory waits it builds the empty axes
of each figure announced (:meth:`Painter.plan`, as the runs begin; one figure per layout, cleared and reused for
the next run). :meth:`Painter.close` waits for it; a figure the child could not draw (or every figure, when no child
could be started) is drawn in this process, so a figure is never lost to the child. A table's runs share their
figures among one drawer per CPU: the child forks copies of itself as soon as matplotlib is loaded, and each builds
the axes of the figures dealt to it (:func:`painters`, :func:`_serve`).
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

from armgen.runtime import figure_speedups
from armgen.runtime.cpus import usable_cpus

#: the figure child's scheduling niceness: it yields a CPU to the runs it draws (the table comes first), and takes
#: every idle CPU once they are done
NICENESS = 5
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
        """Ask the child for ``count`` drawers (it forks ``count`` − 1 copies of itself at once); the first message
        to the child, or it is ignored."""
        self._send(("workers", int(count)))

    def draw(self, tr, path: Path, title: str | None = None, samples=None, *, window=None,
             last_period: bool = True) -> None:
        """Ask for the figure of ``tr`` (:func:`armgen.runtime.figures.plot_trajectory`, its evaluation ``window``
        and ``last_period`` as there) at ``path``."""
        self._job(("trajectory", Path(path), {"tr": tr, "title": title, "samples": samples, "window": window,
                                              "last_period": last_period}))

    def plan(self, layouts: list) -> None:
        """Announce the layouts of the jobs to come, in their order (:func:`armgen.runtime.figures.job_layout`,
        :func:`~armgen.runtime.figures.trajectory_layout`, :func:`~armgen.runtime.figures.compare_layout`): the child
        deals the jobs among its drawers so that each builds few layouts (:func:`deal_plan`) and builds their empty
        axes while this process integrates."""
        self._send(("plan", [tuple(layout) for layout in layouts]))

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
    and at most :data:`MAX_CHILDREN` (its child forks the others as soon as matplotlib is loaded: :func:`_serve`)."""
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
        from armgen.runtime.figures import compare_layout, trajectory_layout
        painter.plan([trajectory_layout(s, n, sampled) for s in schemes]
                     + ([compare_layout(n, len(schemes))] if compare else []))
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
    """The child: draw every job (``draw``) read from stdin, building the empty axes of the figures announced
    (``plan``) while it has nothing to draw, one ``ok PATH`` or ``error PATH`` line each (first a ``warning
    TEXT`` line when matplotlib ignored ``MPLBACKEND``: :func:`armgen.runtime.figures.import_matplotlib`).

    A first message ``("workers", k)`` asks for k drawers: this process forks k − 1 copies of itself at once
    (matplotlib imported and its fonts loaded: nothing of that is paid again), so that every drawer builds the
    axes of its own figures at the same time as the others. A table announces its jobs' layouts (``plan``), and
    its jobs are dealt so that each drawer builds few layouts, ahead (:func:`_deal`). Each copy writes its own lines
    to the same stdout, and this process ends after them. This process draws in its main thread (a signal stops a
    drawing there, its temporary file removed) while a thread reads and deals the messages."""
    with contextlib.suppress(OSError):
        os.nice(NICENESS)
    from armgen.runtime.figures import import_matplotlib, load_matplotlib
    ignored = import_matplotlib()   # a bad MPLBACKEND: the parent shows the warning
    if ignored:
        print(f"warning {ignored}", flush=True)
    figure_speedups.skip_setter_docs()
    figure_speedups.cache_text_layouts()
    load_matplotlib()  # the imports and the fonts, while the parent integrates
    drawer, stdin = _Drawer(), sys.stdin.buffer
    peers: list = []            # (pid, pipe) of the forked drawers
    try:
        try:
            first = pickle.load(stdin)
        except EOFError:
            return
        if first[0] == "workers":   # no thread yet, so that forking is safe
            for _ in range(max(1, int(first[1])) - 1):
                sys.stdout.flush()
                peer = _fork_drawer()
                if peer is None:
                    break
                peers.append(peer)
            first = None
        dealer = threading.Thread(target=_deal, args=(stdin, first, drawer.inbox, peers), daemon=True)
        dealer.start()
        drawer.serve()
    finally:
        for pid, _ in peers:
            _reap(pid)


#: the cost of building a figure's axes, in figures drawn (:func:`deal_plan`): about 0.5 s for a 7-joint figure
#: against 0.35 s for its drawing
BUILD_COST = 1.3


def deal_plan(layouts: list, drawers: int) -> dict[tuple, list[int]]:
    """The drawers (0 … ``drawers`` − 1) of each layout of a plan (its jobs' layouts, in order), in the order its
    jobs take them: the jobs of one layout go to one drawer, which builds that layout once, the layouts dealt
    largest first to the least loaded drawer (a layout's load: :data:`BUILD_COST` plus one per job); with fewer
    layouts than drawers, job i goes to drawer i mod ``drawers`` (each drawer builds what its jobs need)."""
    groups: dict[tuple, list[int]] = {}
    for i, layout in enumerate(layouts):
        groups.setdefault(layout, []).append(i)
    if len(groups) < drawers:
        return {layout: [i % drawers for i in jobs] for layout, jobs in groups.items()}
    load = [0.0] * drawers
    owners: dict[tuple, list[int]] = {}
    for layout, jobs in sorted(groups.items(), key=lambda item: (-len(item[1]), item[1][0])):
        d = min(range(drawers), key=lambda k: (load[k], k))
        load[d] += BUILD_COST + len(jobs)
        owners[layout] = [d]
    return owners


def _deal(stdin, first, local: queue.SimpleQueue, peers: list) -> None:
    """The child's dealer thread: ``first`` (a message already read, or None) and then every message read from
    ``stdin`` to this process's drawer (``local``) or a forked copy's pipe. A ``plan`` deals its layouts
    (:func:`deal_plan`) and sends each drawer the layouts it will draw, to build ahead (``prepare``); a job goes to
    a drawer of its layout, the i-th job of a layout not planned to drawer i mod (copies + 1). At its end every
    drawer is told there is no more."""
    from armgen.runtime.figures import job_layout
    drawers = len(peers) + 1
    owners: dict[tuple, list[int]] = {}   # a planned layout -> its drawers, taken in turn by its jobs
    dealt = 0   # jobs dealt
    taken: dict[tuple, int] = {}

    def send(target: int, item: tuple) -> None:
        if target == 0:
            local.put(item)
        else:
            pickle.dump(item, peers[target - 1][1], protocol=pickle.HIGHEST_PROTOCOL)
            peers[target - 1][1].flush()

    message = first
    try:
        while True:
            kind = message[0] if message is not None else None
            if kind == "plan":
                owners = deal_plan([tuple(layout) for layout in message[1]], drawers)
                for layout, ds in owners.items():
                    for d in dict.fromkeys(ds):
                        send(d, ("prepare", layout))
            elif kind == "draw":   # by its layout (runs may end in any order), else in turn
                layout = job_layout(message[1])
                if layout in owners:
                    k = taken.get(layout, 0)
                    taken[layout] = k + 1
                    target = owners[layout][k % len(owners[layout])]
                else:
                    target = dealt % drawers
                dealt += 1
                send(target, ("draw", message[1]))
            message = pickle.load(stdin)
    except (EOFError, OSError, ValueError, pickle.UnpicklingError):   # the end, or the parent or a copy went away
        return
    finally:
        local.put(None)
        for _, pipe in peers:
            try:
                pipe.close()   # the copy ends after its jobs
            except OSError:
                pass


class _Drawer:
    """The figures of one drawing process: one empty figure per layout, built ahead and reused; its messages
    (``("prepare", layout)``, ``("draw", job)``, then None) arrive in :attr:`inbox`."""

    def __init__(self):
        self.ready: dict[tuple, object] = {}   # a trajectory_layout -> the empty figure of that layout
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()

    def prepare(self, layout: tuple) -> None:
        from armgen.runtime.figures import layout_axes
        if layout not in self.ready:   # one figure per layout: each draw clears it for the next
            try:
                self.ready[layout] = layout_axes(layout)
            except Exception:  # noqa: BLE001 - the draw then builds its own
                pass

    def draw(self, job) -> None:
        """Draw one job (into its layout's figure, built now if it was not ahead) and answer its line on stdout."""
        from armgen.runtime.figures import clear_trajectory_figure, draw_job, job_layout
        path = job[1]
        layout = job_layout(job)
        if layout is not None:
            self.prepare(layout)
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

    def serve(self) -> None:
        """Handle the inbox until None: a job waiting is drawn first; an announced figure's axes are built when no
        job waits (they are ready when its job comes, and never delay one that has come); announcements left at
        the end are dropped."""
        import collections
        draws: collections.deque = collections.deque()
        prepares: collections.deque = collections.deque()
        ended = False
        while True:
            if not ended:
                try:
                    item = self.inbox.get(block=not (draws or prepares))
                except queue.Empty:
                    item = ()
                if item is None:
                    ended = True
                elif item:
                    (prepares if item[0] == "prepare" else draws).append(item[1])
                    continue   # take in everything that has come before choosing
            if draws:
                self.draw(draws.popleft())
            elif prepares and not ended:
                self.prepare(prepares.popleft())
            elif ended:
                return

    def read(self, pipe) -> None:
        """A forked copy's reader thread: every message of ``pipe`` into :attr:`inbox`, then None (read as it
        comes, so the dealer never waits for this copy to finish a figure)."""
        try:
            while True:
                self.inbox.put(pickle.load(pipe))
        except (EOFError, OSError, ValueError, pickle.UnpicklingError):
            pass
        finally:
            self.inbox.put(None)


def _fork_drawer():
    """Fork a copy of this drawing process that draws what is dealt to it through the returned pipe: (pid, pipe),
    or None when the system cannot fork (its share is then drawn here)."""
    try:
        r, w = os.pipe()
        pid = os.fork()
    except OSError:
        return None
    if pid == 0:   # the copy: draw what the first process deals it, then leave at once
        os.close(w)
        try:
            drawer = _Drawer()
            threading.Thread(target=drawer.read, args=(os.fdopen(r, "rb"),), daemon=True).start()
            drawer.serve()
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

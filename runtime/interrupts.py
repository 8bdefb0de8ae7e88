"""Signals as exceptions, so that cleanup code runs: SIGTERM and SIGHUP raise :class:`Terminated`.

Python turns SIGINT (Ctrl-C) into ``KeyboardInterrupt``; SIGTERM and SIGHUP kill the process at once by
default, before any ``finally`` runs (a compiler left running, temporary files left behind). The CLI
converts them for its whole run (:func:`converting`); a build converts them while the compiler runs
(:func:`converting` with ``redeliver=True``: once the compiler's process group is killed, the signal is
delivered again with its default action, so a library caller dies as it would have).

Inside a CasADi call (CVODES, a sampled loop's chunk) CasADi runs the Python signal handlers itself and turns
any exception one raises into a failure of the call (CV_RHSFUNC_FAIL, printed as ``rhs failed:
KeyboardInterrupt``): :func:`noticing` keeps the exception so that it surfaces as itself.

Every handler is set and put back by :func:`armgen.derive.signals.handlers` (re-exported here with
:func:`~armgen.derive.signals.held` and :func:`~armgen.derive.signals.ignore`; :func:`ignoring` for a block).
"""

from __future__ import annotations

import contextlib
import signal

from armgen.derive.signals import handlers, held, ignore  # noqa: F401 - held, ignore: re-exported

#: the signals turned into :class:`Terminated` (SIGHUP: the terminal went away)
TERMINATING = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP as an exception (a ``KeyboardInterrupt``, so every interrupt path handles it)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


def _raise_terminated(signum, frame):
    raise Terminated(signum)


@contextlib.contextmanager
def converting(*, redeliver: bool = False):
    """Within the block, SIGTERM and SIGHUP whose action is the default raise :class:`Terminated`
    (main thread only; elsewhere nothing changes). With ``redeliver``, a :class:`Terminated` that leaves the
    block is delivered again as the signal once the default action is back (the process then ends as it
    would have without the block); without it, it propagates as an exception."""
    def choose(sig, current):
        return _raise_terminated if current is signal.SIG_DFL else None

    with handlers(TERMINATING, choose) as installed:
        try:
            yield
        except Terminated as exc:
            if not (redeliver and exc.signum in installed):
                raise
            installed.restore()
            signal.raise_signal(exc.signum)
            raise


@contextlib.contextmanager
def ignoring(sig: int):
    """Within the block, ``sig`` is ignored (main thread only); its handler is back after it."""
    with handlers((sig,), lambda _sig, _current: signal.SIG_IGN):
        yield


class Noticed:
    """What :func:`noticing` recorded: the first exception a signal handler raised during the block."""

    def __init__(self):
        self.raised: BaseException | None = None

    def check(self) -> None:
        """Raise the recorded exception, if any (call it after each CasADi call that a signal may have failed)."""
        if self.raised is not None:
            raise self.raised


@contextlib.contextmanager
def noticing():
    """Within the block, an exception raised by a Python signal handler — ``KeyboardInterrupt`` for Ctrl-C,
    :class:`Terminated` for SIGTERM/SIGHUP under :func:`converting`, a user's SIGALRM handler raising
    ``TimeoutError``, any signal — is recorded even when CasADi swallowed it into a failed call, and raised
    when the block ends (or at :meth:`Noticed.check`). Yields the :class:`Noticed`. Main thread only (only it
    runs Python signal handlers); handlers not set from Python and default actions are left as they are."""
    noticed = Noticed()

    def recording(handler):
        def on_signal(signum, frame):
            try:
                handler(signum, frame)
            except BaseException as exc:
                if noticed.raised is None:
                    noticed.raised = exc
                raise
        return on_signal

    def choose(sig, handler):
        return recording(handler) if callable(handler) else None

    with handlers(signal.valid_signals(), choose, keep_own=True):   # a handler that the block set itself stays
        yield noticed
    noticed.check()

"""Signals as exceptions, so that cleanup code runs: SIGTERM and SIGHUP raise :class:`Terminated`.

Python turns SIGINT (Ctrl-C) into ``KeyboardInterrupt``; SIGTERM and SIGHUP kill the process at once by
default, before any ``finally`` runs (a compiler left running, temporary files left behind). The CLI
converts them for its whole run (:func:`converting`); a build converts them while the compiler runs
(:func:`converting` with ``redeliver=True``: once the compiler's process group is killed, the signal is
delivered again with its default action, so a library caller dies as it would have).
"""

from __future__ import annotations

import contextlib
import signal
import threading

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
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for sig in TERMINATING:
        if signal.getsignal(sig) is signal.SIG_DFL:
            previous[sig] = signal.signal(sig, _raise_terminated)
    try:
        yield
    except Terminated as exc:
        if not (redeliver and exc.signum in previous):
            raise
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        previous = {}
        signal.raise_signal(exc.signum)
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)

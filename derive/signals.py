"""Signal handlers set for a block and put back after it: every handler armgen installs goes through here.

Only the main thread may set Python signal handlers (it alone runs them); elsewhere these change nothing.

- :func:`handlers`: within the block, each listed signal gets the handler a function chooses from the one in
  place (or keeps it), and the previous one is back when the block ends;
- :func:`held`: SIGINT, SIGTERM and SIGHUP held back during the block and delivered after it (a write of
  several files that must not stop halfway: :func:`armgen.derive.codegen.outfolder.write_owned`);
- :func:`ignore`: a signal ignored from now on.

:mod:`armgen.runtime.interrupts` builds on :func:`handlers`: SIGTERM and SIGHUP as exceptions, and the
exceptions that signal handlers raise inside CasADi calls.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Callable, Iterable, Iterator

#: the signals :func:`held` holds back (SIGHUP where the platform has it)
HELD = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None))
             if s is not None)


def in_main_thread() -> bool:
    """Whether this is the main thread (the only one that may set signal handlers)."""
    return threading.current_thread() is threading.main_thread()


class Installed(dict):
    """The handlers :func:`handlers` set: signal → (the handler before, the one set)."""

    def restore(self, *, if_unchanged: bool = False) -> None:
        """Put every previous handler back now (``if_unchanged``: only where the handler set is still in
        place; one that the block set itself stays), and forget them."""
        for sig, (before, installed) in self.items():
            if not if_unchanged or signal.getsignal(sig) is installed:
                signal.signal(sig, before)
        self.clear()


@contextlib.contextmanager
def handlers(signals: Iterable[int], choose: Callable[[int, object], object], *,
             keep_own: bool = False) -> Iterator[Installed]:
    """Within the block (main thread only; elsewhere nothing changes), each signal of ``signals`` whose handler
    can be read gets ``choose(signal, current handler)`` — a handler, ``SIG_IGN``, ``SIG_DFL`` — or keeps its
    own where that is None. When the block ends the previous handlers are back (``keep_own``: except where the
    block set a handler itself meanwhile; that one stays). Yields the :class:`Installed` handlers
    (:meth:`Installed.restore` puts them back early)."""
    installed = Installed()
    if not in_main_thread():
        yield installed
        return
    try:
        for sig in signals:
            try:
                current = signal.getsignal(sig)
            except (OSError, ValueError):  # pragma: no cover - a signal number the platform lists but refuses
                continue
            new = choose(sig, current)
            if new is not None:
                signal.signal(sig, new)
                installed[sig] = (current, new)
        yield installed
    finally:
        installed.restore(if_unchanged=keep_own)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP back (main thread only; an ignored one stays ignored) and deliver them,
    each once, when the block ends."""
    caught: list[int] = []

    def choose(sig, current):
        return None if current in (signal.SIG_IGN, None) else (lambda signum, frame: caught.append(signum))

    try:
        with handlers(HELD, choose):
            yield
    finally:
        for sig in dict.fromkeys(caught):
            signal.raise_signal(sig)


def ignore(sig: int) -> None:
    """Ignore ``sig`` from now on (main thread only)."""
    if in_main_thread():
        signal.signal(sig, signal.SIG_IGN)

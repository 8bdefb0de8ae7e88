"""Hold back what CasADi prints while a call fails (thread-safe).

When a Function called inside an MX Function raises (e.g. CVODES inside a sampled loop's chunk), CasADi prints
every input of the failing call through Python's ``sys.stdout`` / ``sys.stderr`` before raising — thousands of
numbers for a loop holding Θ̂. The caller reports the failure itself, so :func:`held_output` keeps what the
current thread prints during the block, drops it when the block raises and passes it on when it succeeds.
Other threads (``table1`` runs schemes in threads) print as usual meanwhile: the streams are replaced by a
router only while some thread is inside a block (``contextlib.redirect_stdout`` would swap them for every
thread, and two overlapping threads would restore each other's streams).
"""

from __future__ import annotations

import contextlib
import sys
import threading

_local = threading.local()
_lock = threading.Lock()
_state = {"inside": 0, "saved": None}


class _Router:
    """A text stream that keeps the writes of threads inside :func:`held_output` and passes on the others'."""

    def __init__(self, stream, index: int):
        self._stream, self._index = stream, index

    def write(self, text: str) -> int:
        held = getattr(_local, "held", None)
        if held is None:
            return self._stream.write(text)
        held.append((self._index, text))
        return len(text)

    def __getattr__(self, name):
        return getattr(self._stream, name)


@contextlib.contextmanager
def held_output():
    """Keep this thread's prints during the block; drop them if it raises, print them if it succeeds."""
    with _lock:
        if _state["inside"] == 0:
            _state["saved"] = (sys.stdout, sys.stderr)
            sys.stdout, sys.stderr = _Router(sys.stdout, 0), _Router(sys.stderr, 1)
        _state["inside"] += 1
    _local.held = held = []
    ok = False
    try:
        yield
        ok = True
    finally:
        _local.held = None
        with _lock:
            _state["inside"] -= 1
            if _state["inside"] == 0:
                sys.stdout, sys.stderr = _state["saved"]
        if ok:
            for index, text in held:
                (sys.stdout, sys.stderr)[index].write(text)

"""Progress lines on stderr: every run's and every sweep's progress goes through :class:`ProgressLine`.

On a terminal a progress line is rewritten in place (``\\r``, no newline until it ends); in a log (stderr not a
terminal) each update shown is a line of its own, at most one per ``every`` seconds (an update marked
``always`` is shown regardless). :func:`reached_line` is the line of a finished run:
``  <scheme>: t = <reached> / <horizon> s (<wall> s)``.
"""

from __future__ import annotations

import sys
import time


def reached_line(scheme: str, t: float, horizon: float, wall: float) -> str:
    """The progress line of a finished run: time reached and horizon (s), wall time (s; to 10 ms under 10 s)."""
    shown = f"{wall:.2f}" if round(wall, 2) < 10 else f"{wall:.1f}"
    return f"  {scheme}: t = {t:.2f} / {horizon:.2f} s ({shown} s)"


class ProgressLine:
    """One progress line on ``stream`` (default: stderr at construction), shown only when ``enabled``.

    :meth:`show` writes an update: on a terminal it replaces the one before (``\\r``); in a log it is a new line,
    skipped when the last one shown is less than ``every`` seconds old (0: never skipped) unless ``always``.
    ``end`` finishes the line on a terminal (a newline). :meth:`close` ends a terminal's line."""

    def __init__(self, enabled: bool = True, stream=None, every: float = 0.0):
        self.enabled, self.stream, self.every = enabled, stream or sys.stderr, every
        self.tty = bool(enabled) and hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last: float | None = None

    def show(self, text: str, *, always: bool = False, end: bool = False) -> None:
        """Show ``text`` as the current progress (see the class)."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if not (self.tty or always or self._last is None) and now - self._last < self.every:
            return
        self._last = now
        if self.tty:
            print("\r" + text, end="\n" if end else "", file=self.stream, flush=True)
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        """End the line on a terminal (a newline); nothing in a log."""
        if self.enabled and self.tty:
            print(file=self.stream, flush=True)

"""Errors and warnings that armgen reports to users (never a traceback from CasADi or SymPy)."""

from __future__ import annotations

#: how many characters of a value a message echoes (a path keeps its last ones)
SHOWN_CHARS = 100


def shown(value) -> str:
    """``value`` as a message echoes it: its ``repr``, a string's cut to its first 100 characters followed by
    ``… (N characters)``, another value's repr cut likewise (N: the repr's length)."""
    if isinstance(value, str):
        if len(value) <= SHOWN_CHARS:
            return repr(value)
        return f"{value[:SHOWN_CHARS]!r}… ({len(value)} characters)"
    return cut(repr(value))


def cut(text: str, limit: int = SHOWN_CHARS) -> str:
    """Plain ``text`` (names joined, a dotted field) cut to its first ``limit`` (100) characters followed by
    ``… (N characters)``."""
    text = str(text)
    return text if len(text) <= limit else f"{text[:limit]}… ({len(text)} characters)"


#: an InputError's place and field hold a value that :func:`shown` cut and a few words (``joint '…'``)
_PLACE_CHARS = 2 * SHOWN_CHARS


def shown_path(path) -> str:
    """A path as a message echoes it: its last 100 characters, after ``…`` and followed by ``(N characters)``
    when it is longer (the file name, the informative end, is kept)."""
    text = str(path)
    return text if len(text) <= SHOWN_CHARS else f"…{text[-SHOWN_CHARS:]} ({len(text)} characters)"


class ArmgenError(Exception):
    """Base of every error armgen raises on purpose. The CLI prints it and exits 1."""


class InputError(ArmgenError, ValueError):
    """Bad user input: names the file, the place in it (e.g. ``link 2``) and the field.

    The message shows the file as :func:`shown_path` does, the place and field cut to 200 characters (room for a
    name :func:`shown` cut and the words around it); a value echoed in ``message`` is the caller's to pass through
    :func:`shown`. The CLI prints it and exits with code 2.
    """

    def __init__(self, message: str, *, file: str | None = None, where: str | None = None,
                 field: str | None = None):
        self.file, self.where, self.field, self.reason = file, where, field, message
        parts = [p for p in (shown_path(file) if file else None, cut(where, _PLACE_CHARS) if where else None,
                             f"field '{cut(field, _PLACE_CHARS)}'" if field else None) if p]
        super().__init__(": ".join(parts + [message]))


class IntegrationError(ArmgenError):
    """The integrator failed; ``t_fail`` is the last time reached (s), ``partial`` what was computed."""

    def __init__(self, message: str, *, t_fail: float, partial=None):
        self.t_fail, self.partial = t_fail, partial
        super().__init__(f"{message} (integration failed at t = {t_fail:.6g} s)")


class BuildError(ArmgenError):
    """The C compiler is missing or failed; nothing half-built is loaded."""

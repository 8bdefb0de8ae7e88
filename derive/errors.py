"""Errors and warnings that armgen reports to users (never a traceback from CasADi or SymPy)."""

from __future__ import annotations


class ArmgenError(Exception):
    """Base of every error armgen raises on purpose. The CLI prints it and exits 1."""


class InputError(ArmgenError, ValueError):
    """Bad user input: names the file, the place in it (e.g. ``link 2``) and the field.

    The CLI prints it and exits with code 2.
    """

    def __init__(self, message: str, *, file: str | None = None, where: str | None = None,
                 field: str | None = None):
        self.file, self.where, self.field, self.reason = file, where, field, message
        parts = [p for p in (file, where, f"field '{field}'" if field else None) if p]
        super().__init__(": ".join(parts + [message]))


class IntegrationError(ArmgenError):
    """The integrator failed; ``t_fail`` is the last time reached (s), ``partial`` what was computed."""

    def __init__(self, message: str, *, t_fail: float, partial=None):
        self.t_fail, self.partial = t_fail, partial
        super().__init__(f"{message} (integration failed at t = {t_fail:.6g} s)")


class BuildError(ArmgenError):
    """The C compiler is missing or failed; nothing half-built is loaded."""

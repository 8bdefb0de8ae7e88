"""Reading TOML input files (robots, studies, sweeps) with one clear error for every way it can fail, and numbers
written as text (:func:`parse_number`)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from armgen.derive.errors import InputError


def read_toml(path: Path) -> dict:
    """Parse a TOML file; an unreadable, undecodable or invalid file gives :class:`InputError` naming it."""
    try:
        return tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", file=str(path)) from None
    except RecursionError:
        raise InputError("not valid TOML: arrays or tables nested too deeply", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", file=str(path)) from None


def is_study_file(path: Path) -> bool:
    """Whether ``path`` is a study file rather than a robot: a TOML table naming a ``plant``. A URDF, or a file
    that cannot be read or parsed, is not (its loader then says why)."""
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        return False
    try:
        return path.is_file() and "plant" in tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False


#: a number written as text (URDF attributes, environment variables, command-line options): ASCII digits only,
#: no ``_``, no ``inf`` or ``nan``, no other script's digits (Python's float() takes all of these)
NUMBER_RE = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")
INTEGER_RE = re.compile(r"[+-]?[0-9]+")


def parse_number(text: str) -> float:
    """The float that ``text`` spells by :data:`NUMBER_RE` (surrounding ASCII blanks allowed), else ValueError;
    ``1e999`` is inf (the caller checks the range). TOML numbers keep TOML's grammar (tomllib's)."""
    s = text.strip(" \t\r\n") if isinstance(text, str) else None
    if s is None or not s.isascii() or NUMBER_RE.fullmatch(s) is None:
        raise ValueError(f"not a number: {text!r:.60}")
    return float(s)


def parse_integer(text: str) -> int:
    """The int that ``text`` spells by :data:`INTEGER_RE` (ASCII digits, an optional sign); ValueError otherwise."""
    s = text.strip(" \t\r\n") if isinstance(text, str) else None
    if s is None or not s.isascii() or INTEGER_RE.fullmatch(s) is None or len(s) > 30:
        raise ValueError(f"not a whole number: {text!r:.60}")
    return int(s)

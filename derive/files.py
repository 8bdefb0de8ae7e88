"""Reading TOML input files (robots, studies, sweeps) with one clear error for every way it can fail."""

from __future__ import annotations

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

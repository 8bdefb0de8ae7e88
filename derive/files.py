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

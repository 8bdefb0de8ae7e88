"""Reading input files: every file armgen reads is a regular file of bounded size, and TOML files (robots,
studies, sweeps) get one clear error for every way they can fail.

:func:`open_regular` opens without blocking (``O_NONBLOCK``: a FIFO with no writer, a terminal or a device never
hangs the open) and checks with ``fstat`` that what was opened is a regular file (a symbolic link to one is
fine; a folder, a FIFO, a socket, a device such as ``/dev/zero`` or ``/dev/stdin`` is refused by name).
:func:`read_bounded` then reads at most ``limit + 1`` bytes, so a file above its limit is refused without being
read whole: :data:`TEXT_LIMIT` (10 MB) for TOML, URDF, manifests and build records, :data:`DATA_LIMIT` (100 MB)
for CSV and other tabular data, :data:`SOURCE_LIMIT` (1 GB) for generated C read back from a folder.
Numbers written as text (URDF attributes, environment variables, command-line options): :func:`parse_number`.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Iterator

from armgen.derive.errors import InputError

TEXT_LIMIT = 10 * 1024 * 1024   # bytes: TOML, URDF, manifests, build records
DATA_LIMIT = 100 * 1024 * 1024  # bytes: CSV and other tabular data
SOURCE_LIMIT = 1024 * 1024 * 1024  # bytes: generated C read back from a folder (the compiler reads it all anyway)
_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` is, in words ("a regular file", "a FIFO", "a character device", …)."""
    for test, words in ((stat.S_ISREG, "a regular file"), (stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
                        (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                        (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return words
    return "a special file"


def not_regular(path: str | os.PathLike, mode: int, what: str = "file") -> InputError:
    """The error for a ``path`` that armgen would read but that is not a regular file (``mode``: its ``st_mode``)."""
    return InputError(f"is {file_kind(mode)}, not a regular file: armgen reads a {what} only from a regular file",
                      file=str(path))


def check_not_special(path: str | os.PathLike, what: str = "file") -> None:
    """Refuse (:class:`InputError`, :func:`not_regular`) a ``path`` that exists as a FIFO, a socket or a device (a
    link to one too): a file looked up by name that is one of them is named as such, not reported as not found. A
    missing path, a folder or an unusable name pass."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise not_regular(path, mode, what)


def is_file(path: Path) -> bool:
    """``path.is_file()``, False (not an exception) for a name too long or holding a NUL byte."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


@contextlib.contextmanager
def open_regular(path: str | os.PathLike, what: str = "file") -> Iterator[tuple[int, os.stat_result]]:
    """A read-only file descriptor of ``path`` and its ``fstat``, opened without blocking and checked to be a
    regular file (:class:`InputError` naming ``path`` and what it is otherwise; OSError when it cannot be
    opened)."""
    fd = os.open(path, _FLAGS)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise not_regular(path, st.st_mode, what)
        yield fd, st
    finally:
        os.close(fd)


def read_bounded(path: str | os.PathLike, limit: int = TEXT_LIMIT, what: str = "file") -> bytes:
    """The bytes of the regular file ``path`` (:func:`open_regular`), at most ``limit`` of them: a larger file is
    an :class:`InputError` naming it and the limit (refused by its size before reading, and at most ``limit + 1``
    bytes are ever read). OSError when it cannot be opened or read."""
    with open_regular(path, what) as (fd, st):
        if st.st_size > limit:
            raise InputError(f"is {st.st_size} bytes, above the {_megabytes(limit)} a {what} may have (refused "
                             "before reading)", file=str(path))
        chunks, size = [], 0
        while size <= limit:
            block = os.read(fd, min(limit + 1 - size, 1 << 20))
            if not block:
                break
            chunks.append(block)
            size += len(block)
    if size > limit:
        raise InputError(f"is above the {_megabytes(limit)} a {what} may have", file=str(path))
    return b"".join(chunks)


def _megabytes(limit: int) -> str:
    return f"{limit / (1024 * 1024):g} MB"


def read_toml(path: Path) -> dict:
    """Parse a TOML file (a regular file of at most :data:`TEXT_LIMIT` bytes); an unreadable, special, too large,
    undecodable or invalid file gives :class:`InputError` naming it."""
    try:
        return tomllib.loads(read_bounded(path, TEXT_LIMIT, "TOML file").decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", file=str(path)) from None
    except RecursionError:
        raise InputError("not valid TOML: arrays or tables nested too deeply", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", file=str(path)) from None


def is_study_file(path: Path) -> bool:
    """Whether ``path`` is a study file rather than a robot: a TOML table naming a ``plant``. A URDF, or a file
    that cannot be read or parsed (a special file included), is not (its loader then says why)."""
    path = Path(path)
    if path.suffix.lower() == ".urdf":
        return False
    try:
        return path.is_file() and "plant" in tomllib.loads(read_bounded(path, TEXT_LIMIT, "TOML file").decode("utf-8"))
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

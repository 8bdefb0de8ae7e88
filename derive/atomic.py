"""Atomic file writes: every file armgen writes goes through this module.

A file is written under a temporary name in its own folder (:func:`temporary_name`: ``.<name>.<8 hex>.tmp``,
14 bytes more than the name), its data flushed to the disk (``fsync``), then renamed onto its name
(``os.replace``: a reader sees the old file or the new one, never a part) and the folder fsynced. The
temporary file is removed whatever goes wrong before the rename (an exception, Ctrl-C, SIGTERM made an
exception by :mod:`armgen.runtime.interrupts`).

- :func:`write_bytes`, :func:`write_text`: a whole file from memory;
- :func:`atomic_path`: a temporary path for a writer that takes a file name (pyarrow, a C compiler), renamed
  onto its target when the block succeeds;
- :func:`create_synced`, :func:`replace`, :func:`fsync_dir`: the steps, for writers that sequence them
  themselves (:func:`armgen.derive.codegen.outfolder.write_owned`'s journalled update of several files).

Callers add their own rules on top (refusing to replace a symbolic link: :mod:`armgen.runtime.results`; a
cache file's mode: :mod:`armgen.runtime.compiled`).
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import Iterator

#: bytes a temporary name adds to a file's name: ``.<name>.<8 hex>.tmp``
TEMPORARY_OVERHEAD = len(".") + len(".") + 8 + len(".tmp")
_CREATE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)


def temporary_name(path: str | os.PathLike) -> Path:
    """A fresh temporary name beside ``path``: ``.<name>.<8 random hex>.tmp`` in the same folder (a rename
    within one file system is atomic)."""
    path = Path(path)
    return path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def create_synced(path: str | os.PathLike, data: bytes, mode: int = 0o666) -> None:
    """Create ``path`` (it must not exist: ``O_EXCL``; FileExistsError otherwise) with ``data``, permissions
    ``mode`` minus the umask, and fsync it before returning."""
    fd = os.open(path, _CREATE, mode)
    try:
        _write_all(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


def replace(src: str | os.PathLike, dst: str | os.PathLike) -> None:
    """Rename ``src`` onto ``dst`` atomically (``os.replace``: ``dst``, if it exists, is replaced in one step)."""
    os.replace(src, dst)


def fsync_dir(folder: str | os.PathLike) -> None:
    """Flush ``folder``'s entries (a rename into it) to the disk; silently nothing where a folder cannot be
    opened or synced."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, mode: int = 0o666, reserve: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (:func:`temporary_name`); when the block succeeds, fsync the file
    written there, rename it onto ``path`` (:func:`replace`) and fsync the folder. The temporary file is
    removed whatever happens before that (an exception, KeyboardInterrupt, SIGTERM made an exception).

    ``reserve``: create the temporary file first (empty, ``O_EXCL``, permissions ``mode`` minus the umask), for
    a writer that opens an existing name; False leaves the name free for a writer that creates the file itself
    with its own permissions (a C compiler making an executable library). ``path``'s folder is created if
    needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    try:
        if reserve:
            while True:
                try:
                    os.close(os.open(tmp, _CREATE, mode))
                    break
                except FileExistsError:
                    tmp = temporary_name(path)
        yield tmp
        _fsync_file(tmp)
        replace(tmp, path)
        fsync_dir(path.parent)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def write_bytes(path: str | os.PathLike, data: bytes, *, mode: int = 0o666) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_path`; permissions ``mode`` minus the umask);
    returns ``path``."""
    with atomic_path(path, mode=mode) as tmp:
        fd = os.open(tmp, os.O_WRONLY | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0))
        try:
            _write_all(fd, data)
        finally:
            os.close(fd)
    return Path(path)


def write_text(path: str | os.PathLike, text: str, *, mode: int = 0o666) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`write_bytes`); returns ``path``."""
    return write_bytes(path, text.encode("utf-8"), mode=mode)

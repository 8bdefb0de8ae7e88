"""Output paths checked before anything is computed: ``--out`` folders and ``--json``-like files.

:func:`check_out_folder` and :func:`check_out_file` refuse, with one :class:`InputError` naming the option, a
path that is not a path or empty, a name or path longer than the file system takes (the temporary names armgen
writes under included, :data:`NAME_OVERHEAD`), a file where a folder is wanted or the other way round, a symbolic
link or special file to be replaced, and a folder that is read-only or cannot be created. Writing into a checked
folder is :mod:`armgen.derive.codegen.outfolder`'s.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Sequence

from armgen.derive.atomic import TEMPORARY_OVERHEAD
from armgen.derive.errors import InputError, shown, shown_path

#: characters a temporary or backup name adds to a file's name: ``.<name>.armgen-<8 hex>.tmp``
NAME_OVERHEAD = len(".") + len(".armgen-") + 8 + len(".tmp")
_DEFAULT_NAME_MAX, _DEFAULT_PATH_MAX = 255, 4096


def _limits(existing: Path) -> tuple[int, int]:
    try:
        return os.pathconf(existing, "PC_NAME_MAX"), os.pathconf(existing, "PC_PATH_MAX")
    except (OSError, ValueError, AttributeError):
        return _DEFAULT_NAME_MAX, _DEFAULT_PATH_MAX


def _nearest_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def _check_lengths(path: Path, option: str, longest: int) -> tuple[Path, Path]:
    """(absolute path, nearest existing ancestor); InputError when a name or the path is too long."""
    try:
        absolute = Path(os.path.abspath(os.fspath(path)))
        existing = _nearest_existing(absolute)
    except (ValueError, OSError) as exc:  # a NUL byte, an undecodable name
        raise InputError(f"not a usable path ({exc})", field=option) from None
    name_max, path_max = _limits(existing)
    for part in absolute.parts[1:]:
        size = len(os.fsencode(part))
        if size > name_max:
            raise InputError(f"a name in the path is {size} bytes long, above the file system's limit of "
                             f"{name_max} bytes ({part[:24]}…)", field=option)
    total = len(os.fsencode(str(absolute))) + (1 + longest if longest else 0)
    if total > path_max:
        raise InputError(f"the path of the files to write would be {total} bytes long, above the system's "
                         f"limit of {path_max} bytes", field=option)
    if longest > name_max:
        raise InputError(f"a file to write would have a name of {longest} bytes, above the file system's "
                         f"limit of {name_max}", field=option)
    return absolute, existing


def _check_creatable(absolute: Path, existing: Path, option: str, what: str) -> None:
    """The nearest existing ancestor of a path to create must be a folder armgen may write into."""
    if not existing.is_dir():
        raise InputError(f"cannot create {what} {shown_path(absolute)}: {shown_path(existing)} exists and is not a "
                         "folder", field=option)
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f"cannot create {what} {shown_path(absolute)}: {shown_path(existing)} is not writable "
                         "(read-only)", field=option)


def _check_type(path, option: str) -> None:
    """A path must be a non-empty string or an os.PathLike (an API caller may pass anything; an empty path would
    otherwise mean the current folder)."""
    if not isinstance(path, (str, os.PathLike)) or isinstance(path, bytes):
        raise InputError(f"must be a path (a str or a pathlib.Path; got {shown(path)})", field=option)
    if os.fspath(path) == "":
        raise InputError("is empty: give a path (. for the current folder)", field=option)


def check_out_folder(path: str | os.PathLike, *, option: str = "out", names: Sequence[str] = ()) -> Path:
    """Check, before anything is computed, that ``path`` can be the output folder; return it as a Path.

    ``path`` must be an existing folder armgen may write into (a symbolic link to one is fine) or a
    path whose nearest existing ancestor is one; no name in it (nor ``names``, the files to write, with
    their temporary suffix) may exceed the file system's limits. Raises :class:`InputError` naming
    ``option`` otherwise (an existing file, a read-only folder, an uncreatable path, a name too long).
    """
    _check_type(path, option)
    longest = max((len(os.fsencode(n)) + NAME_OVERHEAD for n in names), default=0)
    absolute, existing = _check_lengths(Path(path), option, longest)
    if os.path.lexists(absolute):
        if not absolute.is_dir():
            raise InputError(f"{shown_path(path)} exists and is not a folder", field=option)
        if not os.access(absolute, os.W_OK | os.X_OK):
            raise InputError(f"{shown_path(path)} is not writable (read-only folder)", field=option)
    else:
        _check_creatable(absolute, existing, option, "the folder")
    return Path(path)


def check_out_file(path: str | os.PathLike, *, option: str) -> Path | None:
    """Check, before anything is computed, that ``path`` can receive an output file; None for ``-``
    (standard output). An existing path must be a regular file (a folder, a symbolic link, a device, a
    FIFO or a socket is refused: armgen replaces files atomically, which would replace the link or the
    device itself) and its folder writable; a new one must be creatable. :class:`InputError` naming
    ``option`` otherwise."""
    _check_type(path, option)
    if os.fspath(path) == "-":
        return None
    p = Path(path)
    # armgen.derive.atomic writes ".<name>.<8 hex>.tmp" beside it first
    folder, existing = _check_lengths(p.parent, option, len(os.fsencode(p.name)) + TEMPORARY_OVERHEAD)
    absolute = folder / p.name
    if os.path.lexists(absolute):
        mode = os.lstat(absolute).st_mode
        if stat.S_ISLNK(mode):
            raise InputError(f"{shown_path(path)} is a symbolic link; armgen writes regular files only (give the real "
                             "path, or - for standard output)", field=option)
        if stat.S_ISDIR(mode):
            raise InputError(f"{shown_path(path)} is a folder; give a file name", field=option)
        if not stat.S_ISREG(mode):
            raise InputError(f"{shown_path(path)} is a special file (device, FIFO or socket); armgen writes regular "
                             "files only (use - for standard output)", field=option)
        if not os.access(absolute.parent, os.W_OK | os.X_OK):
            raise InputError(f"cannot replace {shown_path(path)}: its folder {shown_path(absolute.parent)} is not "
                             "writable (read-only)", field=option)
    else:
        _check_creatable(absolute, existing, option, "the file")
    return p

"""Folders that armgen writes into belong to the user: armgen writes only its own files, atomically.

``armgen generate`` and ``armgen export`` write a set of files and a ``manifest.json`` (sha256 of every
file it wrote) into ``--out``, which may also hold the user's own files (``my_app.c``, ``build/``, notes).

Ownership. A file in the folder is armgen's when the folder's manifest (intact: its own checksum matches)
lists it with the file's current sha256, or when the journal of an interrupted update does. Every other
file is the user's. Writing a set of files (:func:`write_owned`):

- a file about to be written that exists and is not armgen's (a symbolic link or a special file is never
  armgen's) is refused by name (:class:`InputError`, nothing written) unless ``force``, which overwrites
  exactly those; a folder in the place of a file to write is always refused;
- every file not in the new set is left alone, except armgen's own files of the old manifest that the
  new set drops and that nobody changed since (they are removed once the new set is in place);
- nothing else is ever deleted.

Atomicity (a journal, ``manifest.pending.json``, describes the transition before anything changes):

1. the journal is written (``O_EXCL``, fsync): for every file its new sha256, its old sha256 (or null),
   the temporary name of its new content and the backup name of its old content;
2. the new contents go to their temporary names (fsync);
3. every file that will be replaced gets a hard link under its backup name (its old content stays);
4. the temporaries are renamed onto their names, ``manifest.json`` last (the commit point);
5. backups, dropped files and the journal are removed.

A Python exception (disk full, permission, Ctrl-C in a thread) at any step before the commit rolls back:
backups renamed back, new files that had no old version removed, temporaries removed, journal removed —
the old set, byte for byte. SIGINT/SIGTERM/SIGHUP in the main thread are held back while the update runs
(it takes milliseconds) and delivered after it. A hard crash (SIGKILL, power loss) leaves the journal:
every reader of the folder (:func:`pending_update`, :func:`armgen.derive.codegen.manifest.verify_generated`,
the generated loader) refuses the folder while it exists, and the next write finishes the interrupted
update first (rolled back before the commit, rolled forward after it). Writers hold an exclusive
``flock`` on the folder, so two armgen commands never update one folder at once.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import secrets
import shutil
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

from armgen.derive import atomic, signals
from armgen.derive.errors import InputError, shown_path
from armgen.derive.codegen.outpaths import check_out_folder
from armgen.derive.files import TEXT_LIMIT, open_regular, read_bounded

MANIFEST = "manifest.json"
JOURNAL = "manifest.pending.json"
JOURNAL_FORMAT = 1


def sha256_bytes(data: bytes) -> str:
    """Hex sha256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | os.PathLike) -> str:
    """Hex sha256 of a regular file's bytes (:func:`armgen.derive.files.open_regular`: a FIFO or a device is an
    :class:`InputError`, never read)."""
    h = hashlib.sha256()
    with open_regular(path) as (fd, _):
        for block in iter(lambda: os.read(fd, 1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ---------------------------------------------------------------------------------------------- manifests
def manifest_checksum(manifest: Mapping) -> str:
    """The checksum a manifest records of itself (``manifest_sha256``): sha256 of its other fields as
    canonical JSON (sorted keys, no spaces). The generated loader computes it the same way."""
    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    return sha256_bytes(json.dumps(body, sort_keys=True, ensure_ascii=False, separators=(",", ":"),
                                   allow_nan=False).encode("utf-8"))


def manifest_intact(manifest) -> bool:
    """Whether a parsed manifest is armgen's and unedited: a ``files`` table of sha256 values and a
    matching ``manifest_sha256`` (also the checksum of armgen ≤ 0.1.0's manifests, over their indented
    JSON)."""
    if not isinstance(manifest, dict) or not isinstance(manifest.get("files"), dict):
        return False
    stored = manifest.get("manifest_sha256")
    if stored == manifest_checksum(manifest):
        return True
    from armgen.derive.codegen.manifest import dump_json  # the formatter of the first manifests
    return stored == sha256_bytes(dump_json({k: v for k, v in manifest.items()
                                              if k != "manifest_sha256"}).encode("utf-8"))


def _read_json(path: Path):
    try:
        return json.loads(read_bounded(path, TEXT_LIMIT, "manifest").decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None


def pending_update(folder: str | os.PathLike) -> str | None:
    """Why ``folder`` must not be read now (an update is running or was interrupted), or None."""
    if os.path.lexists(Path(folder) / JOURNAL):
        return (f"an armgen update of this folder is running or was interrupted ({JOURNAL} is there): "
                "rerun the command that writes it (armgen generate or armgen export) to finish it")
    return None


# ---------------------------------------------------------------------------------------------- writing
# Every change to the folder goes through one of these (seams for the tests that interrupt an update).
def _write_bytes(path: Path, data: bytes) -> None:
    """Create ``path`` (it must not exist) with ``data``, mode 0666 minus the umask, and fsync it."""
    atomic.create_synced(path, data)


def _replace(src: Path, dst: Path) -> None:
    atomic.replace(src, dst)


def _link(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.EXDEV, errno.EOPNOTSUPP, errno.EMLINK):
            raise
        shutil.copy2(src, dst, follow_symlinks=False)  # a file system without hard links


def _unlink(path: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


def _fsync_dir(folder: Path) -> None:
    atomic.fsync_dir(folder)


@dataclass
class WriteReport:
    """What :func:`write_owned` did besides writing its files: the user's files it overwrote (``force``) and
    armgen's own files of the old set that the new one drops, which it removed."""

    overwritten: list[str] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)


@contextlib.contextmanager
def _folder_lock(folder: Path, option: str):
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(f"another armgen command is writing into {shown_path(folder)} now; wait for it to finish",
                             field=option) from None
        except OSError:  # a file system without locks (some network mounts): write unlocked
            pass
        yield
    finally:
        os.close(fd)


def plain_name(rel) -> bool:
    """Whether ``rel`` names a file directly in a folder: a non-empty string with no path separator, not ``.`` or
    ``..``, no NUL. Every name a manifest or journal gives is checked with this before it is joined to the folder
    (a crafted ``"../x"`` or ``"/etc/x"`` would otherwise reach outside it)."""
    return (isinstance(rel, str) and rel not in ("", ".", "..") and "/" not in rel and os.sep not in rel
            and "\0" not in rel and not os.path.isabs(rel))


def _journal_entries(journal) -> dict | None:
    """The journal if it is one armgen wrote (format, plain names, temporaries and backups named as armgen names
    them), else None (the folder is then refused, never acted on)."""
    if not (isinstance(journal, dict) and journal.get("armgen_journal") == JOURNAL_FORMAT
            and isinstance(journal.get("files"), dict) and isinstance(journal.get("stale", {}), dict)
            and isinstance(journal.get("token"), str) and journal["token"].isalnum()):
        return None
    token = journal["token"]
    for rel, entry in journal["files"].items():
        if not (plain_name(rel) and isinstance(entry, dict)):
            return None
        for key, suffix in (("temporary", "tmp"), ("backup", "bak")):
            if entry.get(key) not in (None, f".{rel}.armgen-{token}.{suffix}"):
                return None
    if not all(plain_name(rel) for rel in journal.get("stale", {})):
        return None
    return journal


def _finish(folder: Path, journal: dict) -> list[str]:
    """After the commit: remove backups and temporaries, armgen's dropped files, then the journal (an
    OSError leaves the journal, which the next write finishes)."""
    removed = []
    for entry in journal["files"].values():
        for key in ("temporary", "backup"):
            if entry.get(key):
                _unlink(folder / entry[key])
    for rel, sha in journal.get("stale", {}).items():
        p = folder / rel
        if p.is_file() and not p.is_symlink() and sha256_file(p) == sha:
            _unlink(p)
            removed.append(rel)
    _fsync_dir(folder)
    _unlink(folder / JOURNAL)
    return removed


def _roll_back(folder: Path, journal: dict) -> None:
    """Before the commit: put every old file back, remove the new ones that had none, then the journal."""
    for rel, entry in journal["files"].items():
        p = folder / rel
        if entry.get("temporary"):
            _unlink(folder / entry["temporary"])
        backup = folder / entry["backup"] if entry.get("backup") else None
        if backup is not None and os.path.lexists(backup):
            if _same_file(backup, p):  # not replaced yet (rename(2) between two links of one file does nothing)
                _unlink(backup)
            else:
                _replace(backup, p)
        elif entry.get("old") is None and p.is_file() and not p.is_symlink() and sha256_file(p) == entry["new"]:
            _unlink(p)
    _fsync_dir(folder)
    _unlink(folder / JOURNAL)


def _same_file(a: Path, b: Path) -> bool:
    try:
        sa, sb = os.lstat(a), os.lstat(b)
    except FileNotFoundError:
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def _committed(folder: Path, journal: dict) -> bool:
    m = folder / MANIFEST
    new = journal["files"].get(MANIFEST, {}).get("new")
    return m.is_file() and new is not None and sha256_file(m) == new


def _recover(folder: Path, option: str) -> None:
    """Finish an update that a hard crash interrupted (roll back before its commit, forward after)."""
    path = folder / JOURNAL
    if not os.path.lexists(path):
        return
    journal = _journal_entries(_read_json(path)) if path.is_file() and not path.is_symlink() else None
    if journal is None:
        raise InputError(f"{shown_path(path)} is not a journal armgen can read (an update was interrupted while it was "
                         "being written, or it is not armgen's): if no armgen command is running, remove it and "
                         "rerun", field=option)
    if _committed(folder, journal):
        _finish(folder, journal)
    else:
        _roll_back(folder, journal)


def _owned(folder: Path) -> tuple[dict[str, set[str]], dict[str, str]]:
    """(file → the sha256 values that are armgen's, the intact old manifest's files)."""
    owned: dict[str, set[str]] = {}
    old_files: dict[str, str] = {}
    mpath = folder / MANIFEST
    if mpath.is_file() and not mpath.is_symlink():
        manifest = _read_json(mpath)
        if manifest_intact(manifest) and all(plain_name(k) for k in manifest["files"]):  # else: not armgen's
            old_files = {str(k): str(v) for k, v in manifest["files"].items()}
            for rel, sha in old_files.items():
                owned.setdefault(rel, set()).add(sha)
            owned.setdefault(MANIFEST, set()).add(sha256_file(mpath))
    return owned, old_files


def _conflict_message(folder: Path, conflicts: list[str], option: str) -> InputError:
    names = ", ".join(conflicts[:8]) + (f" and {len(conflicts) - 8} more" if len(conflicts) > 8 else "")
    return InputError(f"{shown_path(folder)} holds files that armgen did not write or that changed since it wrote them "
                      f"(not in its {MANIFEST}, or their sha256 differs): {names}. Nothing was written: move "
                      f"them away, choose another folder, or rerun with force (--force) to overwrite exactly these "
                      "files", field=option)


def conflicts(folder: str | os.PathLike, names: Sequence[str]) -> list[str]:
    """The files among ``names`` (and the manifest) that exist in ``folder`` and are the user's: not listed
    with their current sha256 by the folder's intact manifest (or by the journal of an interrupted update).
    Anything but a regular file counts too (a folder is named with a trailing ``/``)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    owned, _ = _owned(folder)
    journal = _journal_entries(_read_json(folder / JOURNAL)) if (folder / JOURNAL).is_file() else None
    for rel, entry in (journal or {}).get("files", {}).items():  # an interrupted update's files are armgen's
        owned.setdefault(rel, set()).update(h for h in (entry.get("new"), entry.get("old")) if h)
    out = []
    for rel in dict.fromkeys([*names, MANIFEST]):
        p = folder / rel
        if not os.path.lexists(p):
            continue
        mode = os.lstat(p).st_mode
        if not stat.S_ISREG(mode):
            out.append(rel + ("/" if stat.S_ISDIR(mode) else ""))
            continue
        sha = sha256_file(p)
        if sha in owned.get(rel, ()):
            continue
        out.append(rel)
    return out


def check_writable(folder: str | os.PathLike, names: Sequence[str], *, force: bool = False,
                   option: str = "out") -> Path:
    """Before anything is computed: :func:`check_out_folder`, then (unless ``force``) the user's files among
    ``names`` (:func:`conflicts`) refused by name with :class:`InputError`. Returns the folder."""
    folder = check_out_folder(folder, option=option, names=names)
    found = conflicts(folder, names)
    dirs = [c for c in found if c.endswith("/")]
    if dirs:
        raise InputError(f"{shown_path(folder)}: a folder is in the place of a file armgen writes: {', '.join(dirs)}; "
                         f"nothing was written (move it away or choose another folder)", field=option)
    if found and not force:
        raise _conflict_message(folder, found, option)
    return folder


def write_owned(folder: str | os.PathLike, files: Mapping[str, bytes], manifest: bytes, *, force: bool = False,
                option: str = "out", keep: Sequence[str] = ()) -> WriteReport:
    """Write ``files`` (name → bytes; plain names, no sub-folders) and then ``manifest`` (the bytes of
    ``manifest.json``) into ``folder``, creating it if needed, by the rules and the protocol of the module
    docstring. ``keep`` names files of the old manifest that the new manifest lists unchanged (neither written
    nor removed). Returns what was overwritten and removed.

    Raises :class:`InputError` naming the user's files in the way (nothing written) unless ``force``;
    any other failure leaves the folder as it was (its old set of files) and re-raises.
    """
    all_files = {**{str(k): bytes(v) for k, v in files.items()}, MANIFEST: bytes(manifest)}
    for rel in all_files:
        if not rel or "/" in rel or os.sep in rel or rel.startswith(".") or rel == JOURNAL:
            raise ValueError(f"not a plain file name: {rel!r}")
    folder = check_out_folder(folder, option=option, names=list(all_files))
    try:  # the parents of a new folder too (check_out_folder made sure they can be created)
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {shown_path(folder)}: {exc.strerror}", field=option) from None
    new = {rel: sha256_bytes(data) for rel, data in all_files.items()}
    report = WriteReport()
    with signals.held(), _folder_lock(folder, option):
        _recover(folder, option)
        check_writable(folder, list(all_files), force=force, option=option)
        report.overwritten = conflicts(folder, list(all_files))
        _, old_files = _owned(folder)
        token = secrets.token_hex(4)
        journal = {"armgen_journal": JOURNAL_FORMAT, "token": token, "files": {}, "stale": {}}
        for rel in all_files:
            p = folder / rel
            exists = os.path.lexists(p)
            old = sha256_file(p) if exists and p.is_file() and not p.is_symlink() else None
            journal["files"][rel] = {"new": new[rel], "old": old, "temporary": f".{rel}.armgen-{token}.tmp",
                                     "backup": f".{rel}.armgen-{token}.bak" if exists else None}
        for rel, sha in old_files.items():
            p = folder / rel
            if rel not in all_files and rel not in keep and p.is_file() and not p.is_symlink() and sha256_file(p) == sha:
                journal["stale"][rel] = sha
        _write_bytes(folder / JOURNAL, json.dumps(journal, indent=1, sort_keys=True).encode("utf-8"))
        order = [rel for rel in all_files if rel != MANIFEST] + [MANIFEST]  # the manifest last: the commit
        try:
            for rel in order:
                _write_bytes(folder / journal["files"][rel]["temporary"], all_files[rel])
            for rel in order:
                entry = journal["files"][rel]
                if entry["backup"]:
                    _link(folder / rel, folder / entry["backup"])
            _fsync_dir(folder)
            for rel in order:
                _replace(folder / journal["files"][rel]["temporary"], folder / rel)
                journal["files"][rel]["temporary"] = None
        except BaseException:
            _roll_back(folder, journal)
            raise
        _fsync_dir(folder)
        report.removed = _finish(folder, journal)
    return report

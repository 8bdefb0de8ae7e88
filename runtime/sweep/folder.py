"""A sweep's output folder (``--out``) is an owned folder, like ``armgen generate``'s and ``armgen export``'s
(:mod:`armgen.derive.codegen.outfolder`): ``manifest.json`` lists the sha256 of every file the sweep wrote there
(:data:`FILES`), and every other file is the user's.

Before any run starts (:func:`claim`), the folder is checked:

- ``--out`` itself as every command's (an existing file, a read-only folder, a name too long: refused); a symbolic
  link, a folder or a special file (device, FIFO, socket) where one of :data:`FILES` goes, or anything but a real
  folder at ``parts``, is refused even with ``force``;
- the folder's sweep: its intact ``manifest.json`` of a sweep names it (:attr:`Sweep.definition`: the sweep file's
  content, the study's and robots' files; not the code, so a rerun after an upgrade is the same sweep). A folder
  written before sweeps kept a manifest is adopted when its ``sweep.json`` records this sweep's fingerprint (its
  files become the sweep's). A folder of another sweep is refused by name, and so is every user's file among
  :data:`FILES` (not listed with its current sha256) — unless ``force``, which overwrites exactly those files at
  the end and never deletes ``parts/`` (rows of other sweeps there are ignored);
- then ``sweep.json`` and the manifest are written (:func:`armgen.derive.codegen.outfolder.write_owned`), so that
  an interrupted sweep's folder is recognised and resumed.

The runs add part files to ``parts/`` as they finish. The report's files are written together at the end
(:func:`write_report`: atomically, as one set, the user's files refused again if one appeared meanwhile; armgen's
files of the previous report that this one does not write, e.g. an old ``best_study.toml``, are removed).
"""

from __future__ import annotations

import json
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

from armgen.derive.codegen import outfolder
from armgen.derive.codegen.outpaths import check_out_folder
from armgen.derive.errors import InputError, shown_path

from armgen.runtime.sweep.file import Sweep

GENERATOR = "armgen.runtime.sweep"
SWEEP_JSON = "sweep.json"
#: every file a sweep writes into its folder (besides manifest.json and the part files in parts/)
FILES = (SWEEP_JSON, "results.parquet", "results.csv", "points.csv", "tradeoff.png", "best_study.toml",
         "best_study_plant.toml")
PARTS = "parts"


@dataclass
class Claim:
    """A folder checked for a sweep (:func:`claim`): the files the sweep owns there now (name → sha256) and the
    user's files that ``force`` lets it overwrite."""

    folder: Path
    force: bool
    owned: dict[str, str] = field(default_factory=dict)
    overwrite: list[str] = field(default_factory=list)
    adopted: bool = False


def _kind(mode: int) -> str | None:
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a folder"
    if not stat.S_ISREG(mode):
        return "a special file (device, FIFO or socket)"
    return None


def _read_json(path: Path):
    try:
        with open(path, "rb") as fh:
            data = fh.read(10_000_001)
        return json.loads(data.decode("utf-8")) if len(data) <= 10_000_000 else None
    except (OSError, UnicodeDecodeError, ValueError):
        return None


def _manifest_bytes(sw: Sweep, files: dict[str, str]) -> bytes:
    m = {"format": 1, "generator": GENERATOR, "sweep": sw.definition, "fingerprint": sw.fingerprint,
         "source": sw.source, "files": dict(sorted(files.items()))}
    m["manifest_sha256"] = outfolder.manifest_checksum(m)
    return (json.dumps(m, indent=2, sort_keys=True, ensure_ascii=False) + "\n").encode("utf-8")


def _sweep_json_bytes(sw: Sweep) -> bytes:
    from armgen.runtime.sweep.run import manifest
    return (json.dumps(manifest(sw), indent=2, sort_keys=True) + "\n").encode("utf-8")


def _ownership(folder: Path, sw: Sweep) -> tuple[dict[str, set[str]], str | None, bool]:
    """(file → the sha256 values that are the sweep's, the other sweep whose folder this is or None, adopted)."""
    mpath = folder / outfolder.MANIFEST
    if os.path.lexists(mpath):
        m = _read_json(mpath)
        if (outfolder.manifest_intact(m) and m.get("generator") == GENERATOR
                and all(outfolder.plain_name(k) and k in FILES for k in m["files"])):
            owned = {str(k): {str(v)} for k, v in m["files"].items()}
            owned[outfolder.MANIFEST] = {outfolder.sha256_file(mpath)}
            other = None if m.get("sweep") == sw.definition else str(m.get("source", "?"))
            return owned, other, False
        return {}, None, False  # not a sweep's manifest (the user's, or generate's or export's): in the way
    legacy = folder / SWEEP_JSON
    if os.path.lexists(legacy):
        old = _read_json(legacy)
        if isinstance(old, dict) and "fingerprint" in old:  # written before sweeps kept a manifest
            if old["fingerprint"] != sw.fingerprint:
                return {}, str(old.get("source", "?")), False
            return {name: {outfolder.sha256_file(folder / name)} for name in FILES
                    if os.path.isfile(folder / name)}, None, True
    return {}, None, False


def claim(out, sw: Sweep, *, force: bool = False, option: str = "out") -> Claim:
    """Check ``out`` for ``sw`` before any run starts (module docstring) and write its ``sweep.json`` and manifest;
    :class:`InputError` naming ``option`` and the files in the way otherwise (nothing written)."""
    names = [*FILES, outfolder.MANIFEST]
    folder = check_out_folder(out, option=option, names=names)
    result = Claim(folder, force)
    if folder.is_dir():
        for name in names:
            p = folder / name
            kind = _kind(os.lstat(p).st_mode) if os.path.lexists(p) else None
            if kind:
                raise InputError(f"{shown_path(folder)}: {name} is {kind}, where the sweep writes its {name}; nothing "
                                 "was run (move it away or choose another folder)", field=option)
        parts = folder / PARTS
        if os.path.lexists(parts) and _kind(os.lstat(parts).st_mode) != "a folder":
            kind = _kind(os.lstat(parts).st_mode) or "a file"
            raise InputError(f"{shown_path(folder)}: {PARTS} is {kind}, where the sweep keeps its part files (a "
                             "folder); nothing was run (move it away or choose another folder)", field=option)
        owned, other, result.adopted = _ownership(folder, sw)
        if other is not None and not force:
            present = [n for n in names if os.path.lexists(folder / n)] + [PARTS + "/"] * os.path.isdir(parts)
            raise InputError(f"{shown_path(folder)} holds the results of another sweep ({shown_path(other)}): "
                             f"{', '.join(present)}. Nothing was run: choose another folder, or rerun with force "
                             f"(--force) to overwrite its report files (its {PARTS}/ is kept)", field=option)
        mine = [n for n in names if os.path.lexists(folder / n)
                and outfolder.sha256_file(folder / n) not in owned.get(n, ())]
        if os.path.isdir(parts) and not owned and other is None and any(parts.iterdir()):
            mine.append(PARTS + "/")  # a folder of the user's where the sweep would add its part files
        if mine and not force:
            raise outfolder._conflict_message(folder, mine, option)
        result.overwrite = mine
        result.owned = {n: next(iter(owned[n])) for n in FILES
                        if n in owned and n not in mine and os.path.isfile(folder / n)}
    data = _sweep_json_bytes(sw)
    keep = {n: sha for n, sha in result.owned.items() if n != SWEEP_JSON}
    files = {**keep, SWEEP_JSON: outfolder.sha256_bytes(data)}
    outfolder.write_owned(folder, {SWEEP_JSON: data}, _manifest_bytes(sw, files), force=True, option=option,
                          keep=list(keep))
    result.owned = files
    return result


def write_report(c: Claim, sw: Sweep, files: dict[str, bytes], *, option: str = "out") -> outfolder.WriteReport:
    """Write the report's ``files`` (names among :data:`FILES`) with ``sweep.json`` and the manifest into the
    claimed folder, as one set (:func:`armgen.derive.codegen.outfolder.write_owned`); the user's files are
    overwritten only with the claim's ``force``."""
    unknown = set(files) - set(FILES)
    if unknown:
        raise ValueError(f"not a sweep's file: {sorted(unknown)}")
    files = {**files, SWEEP_JSON: _sweep_json_bytes(sw)}
    manifest = _manifest_bytes(sw, {n: outfolder.sha256_bytes(b) for n, b in files.items()})
    return outfolder.write_owned(c.folder, files, manifest, force=c.force, option=option)

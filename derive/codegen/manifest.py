"""The ``manifest.json`` of a generated folder (:mod:`armgen.derive.codegen.folder`) or an export
(:mod:`armgen.derive.codegen.export`, :mod:`armgen.derive.codegen.fmu`): its deterministic bytes
(:func:`manifest_bytes`: sorted keys, its own checksum ``manifest_sha256``; :func:`dump_json`), the versions it
records (:func:`versions`), and the checks of a folder against it: :func:`read_manifest` (a manifest armgen wrote,
naming only files of its folder, no update running or interrupted) and :func:`verify_generated` (every file it
lists unchanged), which ``armgen check``, loading a folder and :mod:`armgen.derive.codegen.drift` rely on.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import casadi as ca

from armgen.derive import __version__ as ARMGEN_VERSION
from armgen.derive.codegen import outfolder
from armgen.derive.codegen import templating
from armgen.derive.errors import InputError, shown
from armgen.derive.files import TEXT_LIMIT, read_bounded
from armgen.derive.codegen.outfolder import MANIFEST, sha256_file

#: the ``format`` of every manifest armgen writes
MANIFEST_FORMAT = 1


def versions() -> dict[str, str]:
    """Versions of the packages whose output ends up in generated files."""
    import jinja2
    import sympy
    return {"armgen": ARMGEN_VERSION, "casadi": ca.__version__, "jinja2": jinja2.__version__,
            "sympy": sympy.__version__}


def dump_json(obj, indent: int = 0, width: int = 100) -> str:
    """Deterministic JSON: sorted keys, 2-space indent, lists of scalars packed into lines of ``width``."""
    pad, inner = " " * indent, " " * (indent + 2)
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [f"{inner}{json.dumps(str(k), ensure_ascii=False)}: {dump_json(v, indent + 2, width)}"
                 for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))]
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    if isinstance(obj, (list, tuple)):
        if not obj:
            return "[]"
        if all(not isinstance(v, (dict, list, tuple)) for v in obj):
            parts = [json.dumps(v, ensure_ascii=False, allow_nan=False) for v in obj]
            one = "[" + ", ".join(parts) + "]"
            if len(one) + indent <= width:
                return one
            lines, cur = [], ""
            for part in parts:
                if cur and len(inner) + len(cur) + len(part) + 2 > width:
                    lines.append(cur + ",")
                    cur = part
                else:
                    cur = f"{cur}, {part}" if cur else part
            lines.append(cur)
            return "[\n" + "\n".join(inner + l for l in lines) + f"\n{pad}]"
        return "[\n" + ",\n".join(inner + dump_json(v, indent + 2, width) for v in obj) + f"\n{pad}]"
    return json.dumps(obj, ensure_ascii=False, allow_nan=False)


def manifest_bytes(manifest: dict) -> bytes:
    """``manifest`` with its own checksum (``manifest_sha256``), as the deterministic bytes of
    ``manifest.json``; ``manifest`` gains the checksum."""
    manifest["manifest_sha256"] = outfolder.manifest_checksum(manifest)
    return templating.render("manifest.json.j2", manifest_json=dump_json(manifest)).encode("utf-8")


def read_manifest(folder: str | os.PathLike) -> dict:
    """The manifest of a generated folder (:class:`InputError` when it is missing, not a regular file, above
    :data:`armgen.derive.files.TEXT_LIMIT`, malformed or names a path outside its folder, or while an update of the
    folder is running or was interrupted)."""
    folder = Path(folder)
    path = folder / MANIFEST
    if not folder.is_dir():
        raise InputError("generated folder not found", file=str(folder))
    pending = outfolder.pending_update(folder)
    if pending:
        raise InputError(pending, file=str(folder))
    try:
        manifest = json.loads(read_bounded(path, TEXT_LIMIT, "manifest").decode("utf-8"))
    except FileNotFoundError:
        raise InputError(f"no {MANIFEST}: not an armgen-generated folder (regenerate it with armgen generate)",
                         file=str(folder)) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise InputError(f"corrupt manifest ({exc}); regenerate the folder", file=str(path)) from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("files"), dict):
        raise InputError("corrupt manifest (no 'files' table); regenerate the folder", file=str(path))
    bad = [rel for rel in [*manifest["files"], *_library_paths(manifest, path)] if not outfolder.plain_name(rel)]
    if bad:
        raise InputError(f"the manifest names files outside its folder ({shown(bad[0])}): not armgen's; regenerate the "
                         "folder", file=str(path))
    unlisted = [rel for rel in _library_paths(manifest, path) if rel not in manifest["files"]]
    if unlisted:
        raise InputError(f"the manifest's library names {unlisted[0]!r}, which its 'files' table does not list (and "
                         "so does not check): not armgen's; regenerate the folder", file=str(path))
    return manifest


def _library_paths(manifest: dict, path: Path) -> list:
    """Every file name the manifest's ``library`` table gives (its sources, headers and loader), unchecked."""
    lib = manifest.get("library", {})
    if not isinstance(lib, dict):
        raise InputError("corrupt manifest ('library' is not a table); regenerate the folder", file=str(path))
    names = []
    for key in ("sources", "headers"):
        value = lib.get(key, [])
        if not isinstance(value, list):
            raise InputError(f"corrupt manifest (library.{key} is not a list); regenerate the folder", file=str(path))
        names += value
    return names + ([lib["loader"]] if "loader" in lib else [])


def verify_generated(folder: str | os.PathLike) -> dict:
    """Check every file of a generated (or exported) folder against its manifest; return the manifest.

    Raises :class:`InputError` naming the first file that is missing, not a regular file, corrupt or hand-edited
    (its sha256 differs from the manifest's), the manifest itself when it was edited or names a path outside the
    folder (:func:`read_manifest`), or the journal of an update that is running or was interrupted. Files not in
    the manifest (the user's, build products such as ``lib<name>.so`` or ``build/``) are ignored.
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    if not outfolder.manifest_intact(manifest):
        raise InputError(f"{MANIFEST} was edited or is corrupt (its own checksum does not match); "
                         "regenerate the folder", file=str(folder / MANIFEST))
    for rel, expected in sorted(manifest["files"].items()):
        path = folder / rel
        try:
            actual = sha256_file(path)
        except FileNotFoundError:
            raise InputError(f"generated file {shown(rel)} is missing; regenerate the folder", file=str(path)) from None
        except OSError as exc:
            raise InputError(f"generated file {shown(rel)} cannot be read ({exc.strerror or exc})", file=str(path)) from None
        if actual != expected:
            raise InputError(f"generated file {shown(rel)} was edited or is corrupt (sha256 {actual[:12]}… differs "
                             f"from the manifest's {expected[:12]}…); regenerate the folder instead of "
                             "editing it", file=str(path))
    return manifest


def c_size(folder: str | os.PathLike) -> int:
    """Total bytes of the C sources and headers of a generated folder."""
    m = read_manifest(folder)
    lib = m.get("library", {})
    return sum((Path(folder) / f).stat().st_size for f in lib.get("sources", []) + lib.get("headers", []))

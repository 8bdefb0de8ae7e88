"""Drift checks: two generated folders compared, files byte for byte and manifests field by field, with a stated
tolerance only for the values floating-point linear algebra computes (P of eq. 21; README "Determinism")."""

from __future__ import annotations

import json
import os
from pathlib import Path

from armgen.derive.codegen import outfolder
from armgen.derive.codegen.manifest import read_manifest
from armgen.derive.codegen.outfolder import MANIFEST
from armgen.derive.errors import InputError
from armgen.derive.files import SOURCE_LIMIT, read_bounded

#: Relative tolerance of :func:`compare_folders` for p-layout values marked ``computed`` (P of eq. 21). armgen
#: rounds them correctly (:func:`armgen.derive.control.hinf.polish`), so they are the same bits on every CPU; the
#: tolerance keeps a drift check meaningful should a solver ever differ in the last bits (LAPACK's kernels depend on
#: the CPU: tens of ulps, about 1e-14 relative, were seen before the polish).
COMPUTED_RTOL = 1e-10


def compare_folders(a: str | os.PathLike, b: str | os.PathLike, *, rtol: float = COMPUTED_RTOL) -> list[str]:
    """Differences between two generated folders, as readable lines; [] if they are equivalent.

    Every file the manifests list (C, headers, loader, build files, README) is compared byte for byte. The
    manifests are parsed and compared field by field (:func:`compare_manifests`): exactly, except the p-layout
    values marked ``computed`` (relative tolerance ``rtol``) and ``manifest_sha256``, which each manifest must
    match for itself (it hashes the computed values too). Build products are ignored.
    """
    a, b = Path(a), Path(b)
    names, manifests = set(), []
    for f in (a, b):
        try:
            manifests.append(read_manifest(f))
        except InputError as exc:
            return [str(exc)]
        names |= set(manifests[-1]["files"])
    diffs = [f"{MANIFEST} of {f}: its own checksum does not match (edited or corrupt)"
             for f, m in zip((a, b), manifests) if not outfolder.manifest_intact(m)]
    diffs += [f"{MANIFEST}: {d}" for d in compare_manifests(*manifests, rtol=rtol)]
    for rel in sorted(names):
        pa, pb = a / rel, b / rel
        if not pa.is_file() or not pb.is_file():
            diffs.append(f"{rel}: only in {pb if pb.is_file() else pa}")
            continue
        da, db = read_bounded(pa, SOURCE_LIMIT, "generated file"), read_bounded(pb, SOURCE_LIMIT, "generated file")
        if da != db:
            diffs.append(f"{rel}: differs ({_first_diff(da, db)})")
    return diffs


def compare_manifests(ma: dict, mb: dict, *, rtol: float = COMPUTED_RTOL) -> list[str]:
    """Field-by-field differences of two manifests (paths like ``p_layouts.paper_ctrl.values[P[3]]``).

    Exact everywhere except: ``manifest_sha256`` is skipped (see :func:`compare_folders`), and a p-layout value
    whose name the layout lists as ``computed`` (in both manifests) may differ by ``rtol`` times the largest
    computed magnitude of that layout (norm-wise relative, the accuracy measure of a matrix solution: an entry
    that is zero on one machine and 1e-17 on another is not a difference).
    """
    diffs: list[str] = []
    la, lb = ma.get("p_layouts"), mb.get("p_layouts")
    rest_a = {k: v for k, v in ma.items() if k not in ("manifest_sha256", "p_layouts")}
    rest_b = {k: v for k, v in mb.items() if k not in ("manifest_sha256", "p_layouts")}
    _compare_json(rest_a, rest_b, "", diffs)
    if not (isinstance(la, dict) and isinstance(lb, dict)):
        _compare_json(la, lb, "p_layouts", diffs)
        return diffs
    for key in sorted(set(la) | set(lb)):
        path = f"p_layouts.{key}"
        ya, yb = la.get(key), lb.get(key)
        if not (isinstance(ya, dict) and isinstance(yb, dict)):
            _compare_json(ya, yb, path, diffs)
            continue
        _compare_json({k: v for k, v in ya.items() if k != "values"}, {k: v for k, v in yb.items() if k != "values"},
                      path, diffs)
        va, vb, names = ya.get("values"), yb.get("values"), ya.get("names")
        if not (isinstance(va, list) and isinstance(vb, list) and isinstance(names, list)
                and len(va) == len(vb) == len(names)):
            _compare_json(va, vb, f"{path}.values", diffs)
            continue
        computed = set(ya.get("computed") or []) & set(yb.get("computed") or [])
        scale = max([abs(float(v)) for v, nm in zip(va + vb, names + names) if nm in computed], default=0.0)
        for nm, x, y in zip(names, va, vb):
            where = f"{path}.values[{nm}]"
            if nm in computed and isinstance(x, (int, float)) and isinstance(y, (int, float)):
                gap = abs(float(x) - float(y))
                if not gap <= rtol * max(abs(float(x)), abs(float(y)), scale):
                    rel = gap / max(abs(float(x)), abs(float(y)), 1e-300)
                    diffs.append(f"{where} (computed by eq. 21): {x!r} vs {y!r}, relative difference {rel:.2g} "
                                 f"> {rtol:g}")
            elif x != y or type(x) is not type(y):
                diffs.append(f"{where}: {x!r} vs {y!r}")
    return diffs


def _compare_json(x, y, path: str, diffs: list[str]) -> None:
    """Exact comparison of two JSON values, one line per differing leaf (``path`` names it)."""
    if isinstance(x, dict) and isinstance(y, dict):
        for k in sorted(set(x) | set(y), key=str):
            sub = f"{path}.{k}" if path else str(k)
            if k not in x or k not in y:
                diffs.append(f"{sub}: only in the {'second' if k not in x else 'first'}")
            else:
                _compare_json(x[k], y[k], sub, diffs)
    elif isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
        for i, (u, v) in enumerate(zip(x, y)):
            _compare_json(u, v, f"{path}[{i}]", diffs)
    elif x != y or type(x) is not type(y):
        diffs.append(f"{path or '(top)'}: {_short(x)} vs {_short(y)}")


def _short(v) -> str:
    text = json.dumps(v, ensure_ascii=False, sort_keys=True)
    return text if len(text) <= 80 else text[:77] + "..."


def _first_diff(da: bytes, db: bytes) -> str:
    la, lb = da.decode("utf-8", "replace").splitlines(), db.decode("utf-8", "replace").splitlines()
    for i, (x, y) in enumerate(zip(la, lb), 1):
        if x != y:
            return f"line {i}: {x.strip()[:80]!r} vs {y.strip()[:80]!r}"
    return f"{len(la)} vs {len(lb)} lines"

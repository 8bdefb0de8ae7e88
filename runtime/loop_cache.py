"""Compiled closed loops found by their inputs: a warm run skips the derivation and the code generation.

Building a scheme's closed loop costs the SymPy derivation of both robots, the CasADi graph, the C generation
that gives the build cache its key, and the imports of SymPy (about 0.3 s), before the integration can start.
The library itself is in the build cache (:mod:`armgen.runtime.compiled`) after the first run, so a record
``<cache>/loops/<study>_<scheme>-<key>.json`` maps the loop's *inputs* to it, with what an integration needs:
the parameter vector ``p`` (P of eq. 21 included) and its layout, the initial state, the state sizes and the function
names (sweep workers set a point's ``p`` through the layout, :mod:`armgen.runtime.sweep.params`).

The key hashes the inputs, never a computed number: a canonical text of the validated study (every field and
every number of both robots as its shortest round-trip repr; not the files' paths or comments), the scheme, the
closed-loop formulation, the versions of armgen, CasADi and SymPy, the source of armgen's generation code
(:func:`code_fingerprint`: a changed derivation or controller never finds an old record), the C compiler's
identity and the flags. A
record is used only when its own checksum matches and its library matches the entry's build record (the same
check as every cached build); otherwise the loop is built as usual and the record written again. A read-only cache
simply gets no new record. A record, or its folder, that another user owns or that group or others may write is
refused (:func:`armgen.runtime.compiled.check_trusted`); the entry and library a record names must be plain names.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import casadi

    from armgen.derive.codegen.layout import Layout
    from armgen.derive.study import Study

RECORD_FORMAT = 1
FORMULATION = "newton"
#: where a study or robot came from (its file, how its name was found), not what it is; and what only checks read (the
#: joints' limits, the verification's floor)
_SKIPPED_FIELDS = {"source", "description", "warnings", "urdf", "limits", "torque_floor", "found"}
_log = logging.getLogger("armgen")


@dataclass
class CachedLoop:
    """What :func:`armgen.runtime.simulate.simulate` needs of a closed loop, from a record (no CasADi graph)."""

    name: str
    scheme: str
    controller: str
    n: int
    n_theta: int
    p_value: np.ndarray
    x0: np.ndarray
    layout: "Layout"

    @property
    def p_names(self) -> list[str]:
        """Name of every entry of ``p``."""
        return self.layout.names()

    @property
    def state(self) -> "Layout":
        """The state's layout, x = [Θ̂; q; dq] (:func:`armgen.derive.control.closed_loop.state_layout`)."""
        from armgen.derive.control.layouts import state_layout
        return state_layout(self.n, self.n_theta)


def canonical(obj) -> object:
    """Plain JSON data that identifies ``obj`` (dataclasses field by field, floats as repr): two validated studies
    with equal canonical forms give the same closed loop. Raises TypeError for a value it cannot represent."""
    fingerprint = getattr(obj, "fingerprint", None)
    if isinstance(fingerprint, str) and hasattr(obj, "expressions"):   # a motion: its data by their sha256
        return {"type": type(obj).__name__, "sha256": fingerprint, "data": int(obj.data.size)}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"type": type(obj).__name__,
                **{f.name: canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                   if f.name not in _SKIPPED_FIELDS}}
    if isinstance(obj, np.ndarray):
        return {"shape": list(obj.shape), "values": [canonical(v) for v in obj.ravel().tolist()]}
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return repr(float(obj))
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    raise TypeError(f"cannot identify a {type(obj).__name__} in a study")


@functools.lru_cache(maxsize=None)
def source_fingerprint(packages: tuple[tuple[str, str], ...]) -> str:
    """sha256 (20 hex digits) of the files ending in each suffix under each package (``(("armgen.derive", ".py"),
    …)``), subpackages included, by their paths inside the package and their bytes (``__pycache__`` skipped)."""
    from importlib import resources
    h = hashlib.sha256()

    def walk(folder, prefix: str):
        for res in sorted(folder.iterdir(), key=lambda r: r.name):
            if res.is_dir() and res.name != "__pycache__":
                yield from walk(res, f"{prefix}{res.name}/")
            elif res.is_file():
                yield f"{prefix}{res.name}", res

    for package, suffix in packages:
        h.update(package.encode() + b"\0")
        for name, res in walk(resources.files(package), ""):
            if name.endswith(suffix):
                h.update(name.encode() + b"\0" + res.read_bytes() + b"\0")
    return h.hexdigest()[:20]


def code_fingerprint() -> str:
    """The fingerprint of armgen's generation code (every module of ``armgen.derive``, its subpackages included, and
    the templates): a record written by other code (another checkout, an edited install) is never found. About 1 ms,
    once."""
    return source_fingerprint((("armgen.derive", ".py"), ("armgen.templates", ".j2")))


def runtime_fingerprint() -> str:
    """The fingerprint of everything that computes a sweep's rows: the generation code (:func:`code_fingerprint`)
    and ``armgen.runtime`` (the sampled loop, the metrics, the sweep's own code): results of other code are never
    resumed."""
    return code_fingerprint() + source_fingerprint((("armgen.runtime", ".py"),))


@functools.lru_cache(maxsize=1)
def sympy_release() -> str:
    """SymPy's ``release.py`` (its ``__version__ = "…"`` line), read without importing SymPy or
    ``importlib.metadata`` (which costs 20–40 ms of imports on a warm run); "?" for an unusual installation."""
    import importlib.util
    try:
        spec = importlib.util.find_spec("sympy")
        folder = Path(next(iter(spec.submodule_search_locations)))
        return (folder / "release.py").read_text(encoding="utf-8").strip()
    except Exception:  # noqa: BLE001 - the key then only misses the version
        return "?"


def input_key(study: "Study", scheme: str, toolchain: str) -> str:
    """sha256 (20 hex digits) of the closed loop's inputs (module docstring); ``toolchain`` names the compiler
    and flags."""
    import casadi
    from armgen.derive import __version__

    text = json.dumps({"study": canonical(study), "scheme": scheme, "formulation": FORMULATION,
                       "armgen": __version__, "code": code_fingerprint(), "casadi": casadi.__version__,
                       "sympy": sympy_release(),
                       "toolchain": toolchain}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


def _record_path(study: "Study", scheme: str) -> Path | None:
    from armgen.runtime.compiled import _compiler_identity, cache_dir, compile_flags, compiler_command
    try:
        toolchain = _compiler_identity(tuple(compiler_command())) + " | " + " ".join(compile_flags())
        key = input_key(study, scheme, toolchain)
    except TypeError:
        return None
    return cache_dir() / "loops" / f"{study.name}_{scheme}-{key}.json"


def _checksum(body: dict) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode("utf-8")).hexdigest()


def lookup(study: "Study", scheme: str, *, verbose: bool = True
           ) -> tuple[CachedLoop, "casadi.Function", "casadi.Function"] | None:
    """(loop, rhs, out) of ``scheme`` from its record and the verified library, or None (build it instead)."""
    from armgen.derive.codegen.outfolder import plain_name
    from armgen.derive.files import TEXT_LIMIT, read_bounded
    from armgen.runtime.compiled import LIB_SUFFIX, check_trusted, load_verified
    path = _record_path(study, scheme)
    if path is None or not os.path.lexists(path):
        return None
    check_trusted(path.parent, "folder")
    check_trusted(path, "file")
    try:
        record = json.loads(read_bounded(path, TEXT_LIMIT, "closed-loop record").decode("utf-8"))
        body = {k: v for k, v in record.items() if k != "checksum"}
        if record.get("format") != RECORD_FORMAT or record.get("checksum") != _checksum(body):
            raise ValueError("checksum")
        lib_name = f"lib{record['tag']}{LIB_SUFFIX}"
        if not (plain_name(record["entry"]) and plain_name(lib_name)):
            raise ValueError("entry")
        lib = path.parent.parent / record["entry"] / lib_name
        fns = record["functions"]
        from armgen.derive.codegen.layout import Layout
        layout = Layout([(str(b), int(k)) for b, k in record["layout"]["blocks"]],
                        {str(b) for b in record["layout"]["computed"]})
        loop = CachedLoop(record["name"], record["scheme"], record["controller"], int(record["n"]),
                          int(record["n_theta"]), _with_motion_data(study, layout, record["p"]),
                          np.array(record["x0"], dtype=float), layout)
        if layout.size != loop.p_value.size:
            raise ValueError("layout")
    except (OSError, ValueError, KeyError, TypeError, RecursionError):  # InputError: a special or huge file
        _log.warning("closed-loop record %s is unreadable or was edited: not used; rebuilding", path)
        return None
    loaded = load_verified(lib, [fns["rhs"], fns["out"]])
    if loaded is None:
        return None  # the entry does not match its build record: the usual path rebuilds it, with its warning
    _log.log(logging.INFO if verbose else logging.DEBUG, "%s: compiled closed loop (cached)", loop.name)
    from armgen.runtime.loops import ContinuousLoop
    return ContinuousLoop(loop, loaded[fns["rhs"]], loaded[fns["out"]])


def _without_motion_data(layout: "Layout", p: np.ndarray) -> np.ndarray:
    """``p`` without the motions' data blocks (:data:`armgen.derive.control.layouts.MOTION_BLOCKS`): the key holds
    their sha256, the study their values; a record stays small whatever the length of a motion's table."""
    from armgen.derive.control.layouts import motion_mask
    return p[~motion_mask(layout)]


def _with_motion_data(study: "Study", layout: "Layout", p_rest) -> np.ndarray:
    """The full ``p`` of a record: its values, and the motions' data blocks from ``study`` (the key matched them)."""
    from armgen.derive.control.layouts import motion_mask, study_motions
    rest = np.asarray(p_rest, dtype=float)
    mask = motion_mask(layout)
    if rest.size != int((~mask).sum()):
        raise ValueError("layout")
    out = np.empty(layout.size)
    out[~mask] = rest
    names = dict(layout.blocks)
    for block, motion in study_motions(study).items():
        if block in names:
            if motion.data.size != names[block]:
                raise ValueError("layout")
            out[layout.slice(block)] = motion.data
    return out


def store(study: "Study", scheme: str, cl, lib: Path) -> None:
    """Write the record of the closed loop ``cl`` (:class:`armgen.derive.control.closed_loop.ClosedLoop`) built into
    ``lib`` (``lib<cl.name>.so``, by :func:`armgen.runtime.compiled.load_closed_loop`); nothing when the cache is
    read-only."""
    path = _record_path(study, scheme)
    if path is None:
        return
    body = {"format": RECORD_FORMAT, "name": cl.name, "scheme": cl.scheme, "controller": cl.controller,
            "n": int(cl.n), "n_theta": int(cl.n_theta), "p": [float(v) for v in _without_motion_data(cl.layout,
                                                                                                   cl.p_value)],
            "x0": [float(v) for v in cl.x0], "entry": lib.parent.name, "tag": cl.name,
            "functions": {"rhs": cl.rhs.name(), "out": cl.out.name()},
            "layout": {"blocks": [[b, int(k)] for b, k in cl.layout.blocks], "computed": sorted(cl.layout.computed)}}
    from armgen.runtime.compiled import make_cache_dirs, write_cache_file
    text = json.dumps({**body, "checksum": _checksum(body)}, indent=1, sort_keys=True) + "\n"
    try:
        make_cache_dirs(path.parent)
        write_cache_file(path, text.encode("utf-8"))
    except OSError:
        pass  # a read-only cache: the next run derives the loop again

"""Compiled CasADi functions: a content-addressed build cache and ``casadi.external``.

:func:`load_compiled` turns in-memory CasADi Functions into compiled ones: it generates their C (one
``casadi.CodeGenerator``, :mod:`armgen.derive.codegen.folder`, in memory), builds a shared library with the system
C compiler in the cache and loads every function with ``casadi.external``. :func:`load_folder` does the
same for an already generated folder (e.g. the committed ``generated/paper/``), after checking it against its
manifest.

The cache lives in ``$ARMGEN_CACHE``, else ``$XDG_CACHE_HOME/armgen``, else ``~/.cache/armgen`` (a relative
path is taken from the current folder and made absolute); nothing is ever written into the current folder,
so this works from a wheel install anywhere. An entry is the folder ``<tag>-<key>`` where ``key`` is a sha256
of the generated C and header, the compiler (its name and the first line of ``--version``) and the flags:
same sources + same compiler → the library is reused ("(cached)").

A cache that cannot lie: each entry holds ``build.json``, the sha256 of the sources it was built from and of
the library. Before a library is loaded, the entry's sources (for :func:`load_compiled`, its copies of the
freshly generated C; for :func:`load_folder`, the folder's verified files) and its library must match the
record; an entry that does not (a truncated, emptied or edited file) is never loaded: it is rebuilt from
freshly generated sources, and the user is told once, by one warning of the ``armgen`` logger (the CLI
shows it on stderr). Libraries and records are written under temporary names and renamed into place, so a failed or
interrupted build is never loaded. A read-only cache that holds a matching build is used as it is; one that
lacks it is a :class:`BuildError` that suggests ``--interpreted`` or a writable ``ARMGEN_CACHE``.

Compiler: ``$CC`` (may hold a command with arguments, e.g. ``ccache gcc``), else ``cc``, else ``gcc``;
flags ``$ARMGEN_CFLAGS`` (default ``-O2``) plus ``-fPIC -shared``; time limit ``$ARMGEN_CC_TIMEOUT`` seconds
(default 900, finite, in (0, 86400]). A missing, failing or timed-out compiler raises :class:`BuildError`
naming the compiler and quoting the first lines of its error output. The compiler runs in its own process
group, killed on a timeout and on any signal (SIGINT, SIGTERM, SIGHUP) during the build.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import math
import os
import secrets
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterable, Sequence

import casadi as ca

from armgen.derive.codegen import folder as codegen
from armgen.derive.errors import BuildError, InputError
from armgen.derive.codegen.outfolder import sha256_bytes, sha256_file

from armgen.runtime import interrupts

DEFAULT_FLAGS = ("-O2",)
DEFAULT_TIMEOUT = 900.0  # s
MAX_TIMEOUT = 86400.0    # s: ARMGEN_CC_TIMEOUT may not exceed a day
LIB_SUFFIX = ".dylib" if sys.platform == "darwin" else ".so"
BUILD_RECORD = "build.json"
_log = logging.getLogger("armgen")


def cache_dir() -> Path:
    """The build cache folder (created on demand), absolute: ``$ARMGEN_CACHE``, ``$XDG_CACHE_HOME/armgen``
    or ``~/.cache/armgen`` (a relative path is taken from the current folder)."""
    if os.environ.get("ARMGEN_CACHE"):
        root = Path(os.environ["ARMGEN_CACHE"]).expanduser()
    elif os.environ.get("XDG_CACHE_HOME"):
        root = Path(os.environ["XDG_CACHE_HOME"]).expanduser() / "armgen"
    else:
        root = Path.home() / ".cache" / "armgen"
    return Path(os.path.abspath(root))


def compiler_command(cc: str | None = None) -> list[str]:
    """The C compiler command: ``cc`` if given, else ``$CC``, else ``cc`` or ``gcc`` found on PATH.

    Raises :class:`InputError` naming ``CC`` (or ``cc``) when it is not a command line (an unbalanced quote),
    :class:`BuildError` when no compiler can be found.
    """
    from armgen.derive.errors import shown
    spec = cc if cc is not None else os.environ.get("CC", "")
    if spec.strip():
        try:
            cmd = shlex.split(spec)
        except ValueError as exc:   # "No closing quotation", "No escaped character"
            raise InputError(f"{'cc' if cc is not None else 'CC'} must be a command line as a shell splits it "
                             f"({exc}; got {shown(spec)})") from None
        if not cmd or shutil.which(cmd[0]) is None:
            origin = "given" if cc is not None else "from $CC"
            raise BuildError(f"C compiler {shown(cmd[0] if cmd else spec)} ({origin}) not found or not executable; "
                             "install a C compiler (gcc) or set CC to one")
        return cmd
    for cand in ("cc", "gcc"):
        if shutil.which(cand):
            return [cand]
    raise BuildError("no C compiler found (tried $CC, cc, gcc on PATH); install gcc or set CC")


@functools.lru_cache(maxsize=16)
def _compiler_identity(cmd: tuple[str, ...]) -> str:
    try:
        r = subprocess.run([*cmd, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BuildError(f"C compiler {' '.join(cmd)!r} cannot be run: {exc}") from None
    first = (r.stdout or r.stderr).strip().splitlines()
    return f"{shutil.which(cmd[0])} {' '.join(cmd[1:])} | {first[0] if first else ''}"


def compile_flags(flags: Sequence[str] | None = None) -> list[str]:
    """Optimisation and other flags: ``flags`` if given, else ``$ARMGEN_CFLAGS`` as a shell splits it (an
    :class:`InputError` naming it for an unbalanced quote), else ``-O2``."""
    from armgen.derive.errors import shown
    if flags is not None:
        return list(flags)
    env = os.environ.get("ARMGEN_CFLAGS")
    if env is None:
        return list(DEFAULT_FLAGS)
    try:
        return shlex.split(env)
    except ValueError as exc:   # "No closing quotation", "No escaped character"
        raise InputError(f"ARMGEN_CFLAGS must be compiler flags as a shell splits them ({exc}; got "
                         f"{shown(env)})") from None


def compile_timeout(timeout: float | None = None) -> float:
    """The compiler's time limit in s: ``timeout`` if given, else ``$ARMGEN_CC_TIMEOUT``, else 900; it must
    be a finite number in (0, 86400] (:class:`InputError` naming where it came from otherwise)."""
    origin = "timeout" if timeout is not None else "ARMGEN_CC_TIMEOUT"
    raw = timeout if timeout is not None else os.environ.get("ARMGEN_CC_TIMEOUT", DEFAULT_TIMEOUT)
    try:
        value = float(raw)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= MAX_TIMEOUT):
        raise InputError(f"{origin} must be a number of seconds in (0, {MAX_TIMEOUT:g}] (got {raw!r})")
    return value


class _Status:
    """One notice per load on the ``armgen`` logger ("generating X… (cached)", or "generating X… building…"
    then "X: done (1.2 s)"), at INFO when ``enabled`` (the CLI shows INFO on stderr), else at DEBUG."""

    def __init__(self, enabled: bool, tag: str):
        self.level = logging.INFO if enabled else logging.DEBUG
        self.tag, self.text, self.said = tag, "", False

    def say(self, text: str) -> None:
        self.text += text
        if text.endswith("building…"):  # a build may take seconds: say so now
            self._flush()

    def end(self, text: str) -> None:
        self.text += text
        self._flush()

    def _flush(self) -> None:
        text, self.text = self.text.strip(), ""
        if text.startswith("armgen: "):
            text = text[len("armgen: "):]
        if text and self.said and not text.startswith(f"{self.tag}:"):
            text = f"{self.tag}: {text}"  # the rest of a line already logged: name what it is about
        if text:
            _log.log(self.level, "%s", text)
            self.said = True


def build_library(sources: Sequence[Path], target: Path, *, cc: str | None = None,
                  flags: Sequence[str] | None = None, include: Iterable[Path] = (),
                  timeout: float | None = None) -> Path:
    """Compile C ``sources`` into the shared library ``target`` (atomic: temp name, then rename).

    Runs ``<cc> <flags> -fPIC -shared <sources> -o <tmp> -lm``; raises :class:`BuildError` with the
    compiler's name and the first lines of its stderr when it is missing, fails or exceeds ``timeout``
    seconds. No file named ``target`` exists unless the build succeeded.
    """
    cmd = compiler_command(cc)
    target = Path(target)
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}")
    argv = [*cmd, *compile_flags(flags), "-fPIC", "-shared", *[f"-I{p}" for p in include],
            *[str(s) for s in sources], "-o", str(tmp), "-lm"]
    limit = compile_timeout(timeout)
    try:
        returncode, stdout, stderr = _run_compiler(argv, limit, target.parent)
    except subprocess.TimeoutExpired:
        tmp.unlink(missing_ok=True)
        raise BuildError(f"C compiler {cmd[0]!r} did not finish within {limit:g} s building {target.name} "
                         "(set ARMGEN_CC_TIMEOUT to allow longer)") from None
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise BuildError(f"C compiler {cmd[0]!r} cannot be run: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if returncode != 0 or not tmp.is_file():
        tmp.unlink(missing_ok=True)
        lines = [l for l in (stderr or stdout).splitlines() if l.strip()][:8]
        detail = "\n  ".join(lines) if lines else "(no output)"
        raise BuildError(f"C compiler {cmd[0]!r} failed (exit {returncode}) building {target.name}:\n  {detail}")
    os.replace(tmp, target)
    return target


def _run_compiler(argv: list[str], limit: float, cwd: Path) -> tuple[int, str, str]:
    """Run the compiler in its own process group; on a timeout or a signal (SIGINT, and SIGTERM or SIGHUP,
    which are made exceptions meanwhile) kill the whole group (the driver and its cc1/as/ld children), so
    no orphaned compiler keeps running."""
    group = hasattr(os, "killpg")
    with interrupts.converting(redeliver=True):
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd,
                                start_new_session=group)
        try:
            out, err = proc.communicate(timeout=limit)
        except BaseException:
            try:
                if group:
                    os.killpg(proc.pid, signal.SIGKILL)
                else:  # pragma: no cover - Windows
                    proc.kill()
            except ProcessLookupError:
                pass
            proc.communicate()
            raise
    return proc.returncode, out, err


def _key(sources: dict[str, bytes], cmd: list[str], flags: list[str]) -> str:
    """The cache key: sha256 of the sources (name → bytes), the compiler's identity and the flags."""
    h = hashlib.sha256()
    for name, data in sources.items():
        h.update(name.encode() + b"\0" + data + b"\0")
    h.update(_compiler_identity(tuple(cmd)).encode() + b"\0")
    h.update(" ".join(flags).encode() + b"\0" + ca.__version__.encode())
    return h.hexdigest()[:20]


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _entry_problem(entry: Path, lib: Path, sources: dict[str, str], copies: bool) -> str | None:
    """Why the cache entry cannot be loaded: "" when it was never (completely) built, a reason when it does
    not match its record (``sources``: name → sha256 it must have been built from; ``copies``: the entry
    holds copies of them), None when it matches."""
    record_path = entry / BUILD_RECORD
    if not record_path.is_file():
        return ""  # never built, or built by an armgen that kept no record: build it (again)
    try:
        record = json.loads(record_path.read_text(encoding="utf-8"))
        recorded_sources, recorded_lib = dict(record["sources"]), str(record["library_sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return f"its {BUILD_RECORD} is unreadable"
    if recorded_sources != sources:
        return f"its {BUILD_RECORD} records other sources"
    if copies:
        for name, sha in sources.items():
            path = entry / name
            if not path.is_file() or sha256_file(path) != sha:
                return f"{name} is missing, was edited or is corrupt"
    if not lib.is_file():
        return f"{lib.name} is missing"
    if sha256_file(lib) != recorded_lib:
        return f"{lib.name} was truncated, emptied or changed (its sha256 differs from {BUILD_RECORD})"
    return None


def _writable(path: Path) -> bool:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p.is_dir() and os.access(p, os.W_OK | os.X_OK)


def _cached_build(entry: Path, tag: str, sources: dict[str, str], copies: dict[str, bytes] | None,
                  compile_sources: list[Path], include: list[Path], status: "_Status", *, cc, flags,
                  timeout: float) -> Path:
    """The entry's library, built (or rebuilt) only when the entry does not match its record."""
    lib = entry / f"lib{tag}{LIB_SUFFIX}"
    problem = _entry_problem(entry, lib, sources, copies is not None)
    if problem is None:
        status.end(" (cached)")
        return lib
    if problem:
        status.end("")
        _log.warning("build cache entry %s does not match its record (%s): not loaded; rebuilding it from "
                     "freshly generated sources", entry, problem)
        status.say(f"{tag}:")
    root = entry.parent
    if not _writable(entry):
        status.end(" failed")
        raise BuildError(f"the build cache {root} is read-only and holds no usable build of {tag}"
                         f"{f' ({problem})' if problem else ''}: run with --interpreted, or set ARMGEN_CACHE to "
                         "a writable folder")
    status.say(" building…")
    t0 = time.perf_counter()
    try:
        entry.mkdir(parents=True, exist_ok=True)
        (entry / BUILD_RECORD).unlink(missing_ok=True)  # meanwhile the entry reads as "not built", not as corrupt
        for name, data in (copies or {}).items():
            if not (entry / name).is_file() or sha256_file(entry / name) != sources[name]:
                _write_atomic(entry / name, data)
        build_library(compile_sources, lib, cc=cc, flags=flags, include=include, timeout=timeout)
        record = {"sources": sources, "library": lib.name, "library_sha256": sha256_file(lib)}
        _write_atomic(entry / BUILD_RECORD, (json.dumps(record, indent=1, sort_keys=True) + "\n").encode())
    except BuildError:
        status.end(" failed")
        raise
    except OSError as exc:
        status.end(" failed")
        raise BuildError(f"cannot write the build cache {root}: {exc.strerror or exc} (run with --interpreted, or "
                         "set ARMGEN_CACHE to a writable folder)") from None
    except BaseException:  # Ctrl-C, SIGTERM: the compiler is killed; end the status line
        status.end(" stopped")
        raise
    status.end(f" done ({time.perf_counter() - t0:.1f} s)")
    return lib


def _external(names: Iterable[str], lib: Path) -> dict[str, ca.Function]:
    out = {}
    for n in names:
        try:
            out[n] = ca.external(n, str(lib))
        except RuntimeError as exc:
            raise BuildError(f"cannot load {n!r} from {lib}: {codegen._first_line(exc)}") from None
    return out


def load_compiled(functions: Sequence[ca.Function], tag: str, *, jacobians: Iterable[str] = (),
                  cc: str | None = None, flags: Sequence[str] | None = None, timeout: float | None = None,
                  verbose: bool = True) -> dict[str, ca.Function]:
    """Compile CasADi Functions (through the build cache) and return them as ``casadi.external`` Functions.

    Arguments:
        functions: the Functions (unique names that are C identifiers); they behave exactly like the
            in-memory ones (same inputs, outputs, units), evaluated by compiled C.
        tag: a C identifier naming the library (``lib<tag>.so``) and the cache entry.
        jacobians: names of functions whose ``jacobian()`` (``jac_<name>``) is added to the library, so that
            ``casadi.external`` and integrators (CVODES) use a compiled exact Jacobian.
        cc, flags, timeout: compiler command, flags and time limit in s (defaults: module docstring).
        verbose: one notice per load on the ``armgen`` logger at INFO ("generating…", "building…", "(cached)");
            at DEBUG when False.

    Returns a dict name → external Function (including the ``jac_<name>`` entries).
    Raises :class:`BuildError` when no compiler is found, it fails or the library cannot be loaded (nothing
    half-built is loaded), :class:`InputError` for bad names.
    """
    lib, names = build_in_cache(functions, tag, jacobians=jacobians, cc=cc, flags=flags, timeout=timeout,
                                verbose=verbose)
    return _external(names, lib)


def build_in_cache(functions: Sequence[ca.Function], tag: str, *, jacobians: Iterable[str] = (),
                   cc: str | None = None, flags: Sequence[str] | None = None, timeout: float | None = None,
                   verbose: bool = True) -> tuple[Path, list[str]]:
    """:func:`load_compiled` without the loading: the path of the verified library in its cache entry and the
    names of the functions it holds."""
    jacobians = set(jacobians)
    fns = []
    for f in functions:
        fns += codegen.with_jacobian(f) if f.name() in jacobians else [f]
    unknown = jacobians - {f.name() for f in functions}
    if unknown:
        raise InputError(f"jacobians requested for unknown functions: {', '.join(sorted(unknown))}")
    limit = compile_timeout(timeout)
    status = _Status(verbose, tag)
    cmd = compiler_command(cc)
    fl = compile_flags(flags)
    status.say(f"generating {tag}…")
    try:
        rendered = codegen.render_folder(fns, name=tag, options={"cache": True})
    except BaseException:
        status.end(" failed")
        raise
    sources = {n: rendered.files[n] for n in (f"{tag}.c", f"{tag}.h")}
    entry = cache_dir() / f"{tag}-{_key(sources, cmd, fl)}"
    lib = _cached_build(entry, tag, {n: sha256_bytes(d) for n, d in sources.items()}, sources,
                        [entry / f"{tag}.c"], [entry], status, cc=cc, flags=fl, timeout=limit)
    return lib, [f["name"] for f in rendered.manifest["functions"]]


def load_verified(lib: Path, names: Iterable[str]) -> dict[str, ca.Function] | None:
    """The functions ``names`` of a library already in the cache, or None (never a library that does not match
    its entry's build record: a truncated, emptied or edited file)."""
    entry = lib.parent
    try:
        record = json.loads((entry / BUILD_RECORD).read_text(encoding="utf-8"))
        sources = {str(k): str(v) for k, v in dict(record["sources"]).items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    if _entry_problem(entry, lib, sources, True) is not None:
        return None
    try:
        return _external(names, lib)
    except BuildError:
        return None


def load_c_sources(files: dict[str, str], tag: str, names: Sequence[str], *, cc: str | None = None,
                   flags: Sequence[str] | None = None, timeout: float | None = None,
                   verbose: bool = True) -> dict[str, ca.Function]:
    """Build hand-written or exported C (``files``: name → text; every ``.c`` is compiled) into a shared
    library through the build cache, and load the functions ``names`` with ``casadi.external``: the C must
    implement CasADi's external-function API for each of them (e.g. ``templates/sampled_adapter.c.j2``).
    Same cache, key, build record and errors as :func:`load_compiled`."""
    limit = compile_timeout(timeout)
    status = _Status(verbose, tag)
    cmd = compiler_command(cc)
    fl = compile_flags(flags)
    status.say(f"armgen: preparing {tag}…")
    sources = {n: files[n].encode("utf-8") for n in sorted(files)}
    entry = cache_dir() / f"{tag}-{_key(sources, cmd, fl)}"
    lib = _cached_build(entry, tag, {n: sha256_bytes(d) for n, d in sources.items()}, sources,
                        [entry / n for n in sources if n.endswith(".c")], [entry], status, cc=cc, flags=fl,
                        timeout=limit)
    return _external(names, lib)


def load_folder(folder: str | os.PathLike, *, cc: str | None = None, flags: Sequence[str] | None = None,
                timeout: float | None = None, verbose: bool = True) -> dict[str, ca.Function]:
    """Build a generated folder's library in the cache (never in the folder) and load all its functions.

    The folder is first checked against its manifest (:func:`armgen.derive.codegen.folder.verify_generated`:
    :class:`InputError` on an edited or corrupt file). Returns a dict name → external Function.
    """
    folder = Path(folder)
    manifest = codegen.verify_generated(folder)
    limit = compile_timeout(timeout)
    lib_info = manifest["library"]
    name = manifest["name"]
    cmd = compiler_command(cc)
    fl = compile_flags(flags)
    files = lib_info["sources"] + lib_info["headers"]
    sources = {f: (folder / f).read_bytes() for f in files}
    entry = cache_dir() / f"{name}-{_key(sources, cmd, fl)}"
    status = _Status(verbose, name)
    status.say(f"loading {folder.name}…")
    lib = _cached_build(entry, name, {f: sha256_bytes(d) for f, d in sources.items()}, None,
                        [(folder / s).resolve() for s in lib_info["sources"]], [folder.resolve()], status,
                        cc=cc, flags=fl, timeout=limit)
    return _external([f["name"] for f in manifest["functions"]], lib)


def load_closed_loop(cl, **kwargs) -> dict[str, ca.Function]:
    """Compile a closed loop (:class:`armgen.derive.control.closed_loop.ClosedLoop`) through the cache.

    Returns ``{"rhs", "jac", "out"}`` → external Functions with the in-memory signatures ``(t, x, p)``; the
    library also holds ``jac_<rhs>`` (``ClosedLoop.cvodes_jacobian``), which ``casadi.external`` hands to CVODES, e.g.
    ``simulate(cl, T, dt, rhs=c["rhs"], out=c["out"])``. ``kwargs`` go to :func:`load_compiled`.
    """
    return compile_closed_loop(cl, **kwargs)[0]


def compile_closed_loop(cl, **kwargs) -> tuple[dict[str, ca.Function], Path]:
    """:func:`load_closed_loop` and the path of the library in the cache."""
    lib, names = build_in_cache(cl.functions(), cl.name, **kwargs)
    fns = _external(names, lib)
    return {"rhs": fns[cl.rhs.name()], "jac": fns[cl.jac.name()], "out": fns[cl.out.name()]}, lib

"""Compiled CasADi functions: a content-addressed build cache and ``casadi.external``.

:func:`load_compiled` turns in-memory CasADi Functions into compiled ones: it generates their C (one
``casadi.CodeGenerator``, :mod:`armgen.derive.codegen`) into the cache, builds a shared library with the
system C compiler and loads every function with ``casadi.external``. :func:`load_folder` does the same for
an already generated folder (e.g. the committed ``generated/paper/``), after checking it against its
manifest.

The cache lives in ``$ARMGEN_CACHE``, else ``$XDG_CACHE_HOME/armgen``, else ``~/.cache/armgen``; nothing is
ever written into the current folder, so this works from a wheel install anywhere. An entry is the folder
``<tag>-<key>`` where ``key`` is a sha256 of the generated C and header, the compiler (its name and the
first line of ``--version``) and the flags: same sources + same compiler → the library is reused
("(cached)"). Libraries are built under a temporary name and renamed into place, so a failed or
interrupted build is never loaded.

Compiler: ``$CC`` (may hold a command with arguments, e.g. ``ccache gcc``), else ``cc``, else ``gcc``;
flags ``$ARMGEN_CFLAGS`` (default ``-O2``) plus ``-fPIC -shared``; time limit ``$ARMGEN_CC_TIMEOUT`` seconds
(default 900). A missing, failing or timed-out compiler raises :class:`BuildError` naming the compiler and
quoting the first lines of its error output.
"""

from __future__ import annotations

import functools
import hashlib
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

from armgen.derive import codegen
from armgen.derive.errors import BuildError, InputError

DEFAULT_FLAGS = ("-O2",)
DEFAULT_TIMEOUT = 900.0  # s
LIB_SUFFIX = ".dylib" if sys.platform == "darwin" else ".so"


def cache_dir() -> Path:
    """The build cache folder (created on demand): ``$ARMGEN_CACHE``, ``$XDG_CACHE_HOME/armgen`` or
    ``~/.cache/armgen``."""
    if os.environ.get("ARMGEN_CACHE"):
        return Path(os.environ["ARMGEN_CACHE"]).expanduser()
    if os.environ.get("XDG_CACHE_HOME"):
        return Path(os.environ["XDG_CACHE_HOME"]).expanduser() / "armgen"
    return Path.home() / ".cache" / "armgen"


def compiler_command(cc: str | None = None) -> list[str]:
    """The C compiler command: ``cc`` if given, else ``$CC``, else ``cc`` or ``gcc`` found on PATH.

    Raises :class:`BuildError` when no compiler can be found.
    """
    spec = cc if cc is not None else os.environ.get("CC", "")
    if spec.strip():
        cmd = shlex.split(spec)
        if shutil.which(cmd[0]) is None:
            origin = "given" if cc is not None else "from $CC"
            raise BuildError(f"C compiler {cmd[0]!r} ({origin}) not found or not executable; install a C "
                             "compiler (gcc) or set CC to one")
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
    """Optimisation and other flags: ``flags`` if given, else ``$ARMGEN_CFLAGS``, else ``-O2``."""
    if flags is not None:
        return list(flags)
    env = os.environ.get("ARMGEN_CFLAGS")
    return shlex.split(env) if env is not None else list(DEFAULT_FLAGS)


def _timeout(timeout: float | None) -> float:
    if timeout is not None:
        return float(timeout)
    try:
        return float(os.environ.get("ARMGEN_CC_TIMEOUT", DEFAULT_TIMEOUT))
    except ValueError:
        raise InputError(f"ARMGEN_CC_TIMEOUT must be a number of seconds (got "
                         f"{os.environ['ARMGEN_CC_TIMEOUT']!r})") from None


class _Status:
    """One status line on stderr: 'armgen: generating X… building… done (1.2 s)'."""

    def __init__(self, enabled: bool):
        self.enabled, self.t0 = enabled, time.perf_counter()

    def say(self, text: str) -> None:
        if self.enabled:
            print(text, end="", file=sys.stderr, flush=True)

    def end(self, text: str) -> None:
        self.say(f"{text}\n")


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
    limit = _timeout(timeout)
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
    """Run the compiler in its own process group; on timeout or interrupt kill the whole group (the
    driver and its cc1/as/ld children), so no orphaned compiler keeps running."""
    group = hasattr(os, "killpg")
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


def _key(c_files: Sequence[Path], cmd: list[str], flags: list[str]) -> str:
    h = hashlib.sha256()
    for f in c_files:
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(_compiler_identity(tuple(cmd)).encode() + b"\0")
    h.update(" ".join(flags).encode() + b"\0" + ca.__version__.encode())
    return h.hexdigest()[:20]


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
        verbose: print one status line on stderr ("generating…", "building…", "(cached)").

    Returns a dict name → external Function (including the ``jac_<name>`` entries).
    Raises :class:`BuildError` when no compiler is found, it fails or the library cannot be loaded (nothing
    half-built is loaded), :class:`InputError` for bad names.
    """
    jacobians = set(jacobians)
    fns = []
    for f in functions:
        fns += codegen.with_jacobian(f) if f.name() in jacobians else [f]
    unknown = jacobians - {f.name() for f in functions}
    if unknown:
        raise InputError(f"jacobians requested for unknown functions: {', '.join(sorted(unknown))}")
    status = _Status(verbose)
    cmd = compiler_command(cc)
    fl = compile_flags(flags)
    root = cache_dir()
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"cannot create the build cache {root}: {exc.strerror} (set ARMGEN_CACHE)") from None
    status.say(f"armgen: generating {tag}…")
    tmp = root / f".{tag}.tmp-{os.getpid()}-{secrets.token_hex(3)}"
    tmp.mkdir()
    try:
        try:
            gen = codegen.render_folder(fns, name=tag, options={"cache": True})
            for rel, data in {**gen.files, codegen.MANIFEST: gen.manifest_bytes}.items():
                (tmp / rel).write_bytes(data)
        except BaseException:
            status.end(" failed")
            raise
        key = _key([tmp / f"{tag}.c", tmp / f"{tag}.h"], cmd, fl)
        entry = root / f"{tag}-{key}"
        if not entry.is_dir():
            try:
                os.rename(tmp, entry)
            except OSError:  # another process made it first
                if not entry.is_dir():
                    raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    lib = entry / f"lib{tag}{LIB_SUFFIX}"
    names = [f["name"] for f in gen.manifest["functions"]]
    if lib.is_file():
        status.end(" (cached)")
    else:
        status.say(" building…")
        t0 = time.perf_counter()
        try:
            build_library([entry / f"{tag}.c"], lib, cc=cc, flags=fl, include=[entry], timeout=timeout)
        except BuildError:
            status.end(" failed")
            raise
        status.end(f" done ({time.perf_counter() - t0:.1f} s)")
    return _external(names, lib)


def load_folder(folder: str | os.PathLike, *, cc: str | None = None, flags: Sequence[str] | None = None,
                timeout: float | None = None, verbose: bool = True) -> dict[str, ca.Function]:
    """Build a generated folder's library in the cache (never in the folder) and load all its functions.

    The folder is first checked against its manifest (:func:`armgen.derive.codegen.verify_generated`:
    :class:`InputError` on an edited or corrupt file). Returns a dict name → external Function.
    """
    folder = Path(folder)
    manifest = codegen.verify_generated(folder)
    lib_info = manifest["library"]
    name = manifest["name"]
    cmd = compiler_command(cc)
    fl = compile_flags(flags)
    key = _key([folder / f for f in lib_info["sources"] + lib_info["headers"]], cmd, fl)
    entry = cache_dir() / f"{name}-{key}"
    status = _Status(verbose)
    status.say(f"armgen: loading {folder.name}…")
    lib = entry / f"lib{name}{LIB_SUFFIX}"
    if lib.is_file():
        status.end(" (cached)")
    else:
        try:
            entry.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BuildError(f"cannot create the build cache {entry}: {exc.strerror} (set ARMGEN_CACHE)") from None
        status.say(" building…")
        t0 = time.perf_counter()
        try:
            build_library([(folder / s).resolve() for s in lib_info["sources"]], lib, cc=cc, flags=fl,
                          include=[folder.resolve()], timeout=timeout)
        except BuildError:
            status.end(" failed")
            raise
        status.end(f" done ({time.perf_counter() - t0:.1f} s)")
    return _external([f["name"] for f in manifest["functions"]], lib)


def load_closed_loop(cl, **kwargs) -> dict[str, ca.Function]:
    """Compile a closed loop (:class:`armgen.derive.closed_loop.ClosedLoop`) through the cache.

    Returns ``{"rhs", "jac", "out"}`` → external Functions with the in-memory signatures ``(t, x, p)``; the
    library also holds ``jac_<rhs>`` (``ClosedLoop.cvodes_jacobian``), which ``casadi.external`` hands to CVODES, e.g.
    ``simulate(cl, T, dt, rhs=c["rhs"], out=c["out"])``. ``kwargs`` go to :func:`load_compiled`.
    """
    fns = load_compiled(cl.functions(), cl.name, **kwargs)
    return {"rhs": fns[cl.rhs.name()], "jac": fns[cl.jac.name()], "out": fns[cl.out.name()]}

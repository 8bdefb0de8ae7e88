"""Compiled CasADi functions: a content-addressed build cache and ``casadi.external``.

:func:`load_compiled` turns in-memory CasADi Functions into compiled ones: it generates their C (the translation
units of a generated folder, :mod:`armgen.derive.codegen.folder`, in memory), builds a shared library with the system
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
lacks it is a :class:`BuildError` that suggests ``--interpreted`` or a writable ``ARMGEN_CACHE``. Records and
sources are read as regular files of bounded size (:mod:`armgen.derive.files`).

A cache that trusts only its owner (:func:`check_trusted`): the cache folder, an entry and every file of it that a
load reads must be owned by the current user or root and not be writable by group or others, else the load is a
:class:`BuildError` naming the path and the fix (as ssh does with keys): someone else could have put a library
and a matching record there. The cache creates its folders 0755 and its files 0644 at most, whatever the umask.
``ARMGEN_CACHE`` naming something that is not a folder (a regular file, ``/dev/null``) is an :class:`InputError`
saying what it is. :func:`load_folder` also calls the built library's ``<name>_build_id()`` and refuses one whose
id is not the manifest's ``library.build_id``.

Compiler: ``$CC`` (may hold a command with arguments, e.g. ``ccache gcc``), else ``cc``, else ``gcc``;
flags ``$ARMGEN_CFLAGS`` (default ``-O2``) plus ``-fPIC -shared``; time limit ``$ARMGEN_CC_TIMEOUT`` seconds
(default 900, finite, in (0, 86400]). A missing, failing or timed-out compiler raises :class:`BuildError`
naming the compiler and quoting the first lines of its error output. The compiler runs in its own process
group, killed on a timeout and on any signal (SIGINT, SIGTERM, SIGHUP) during the build.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import json
import logging
import math
import os
import shlex
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import casadi as ca

from armgen.derive import atomic
from armgen.derive.codegen import folder as codegen
from armgen.derive.codegen.manifest import verify_generated
from armgen.derive.errors import BuildError, InputError
from armgen.derive.files import SOURCE_LIMIT, TEXT_LIMIT, file_kind, parse_number, read_bounded
from armgen.derive.codegen.outfolder import plain_name, sha256_bytes, sha256_file

from armgen.runtime import interrupts
from armgen.runtime.cpus import usable_cpus

DEFAULT_FLAGS = ("-O2",)
DEFAULT_TIMEOUT = 900.0  # s
MAX_TIMEOUT = 86400.0    # s: ARMGEN_CC_TIMEOUT may not exceed a day
LIB_SUFFIX = ".dylib" if sys.platform == "darwin" else ".so"
BUILD_RECORD = "build.json"
_log = logging.getLogger("armgen")


def cache_dir() -> Path:
    """The build cache folder (created on demand), absolute: ``$ARMGEN_CACHE``, ``$XDG_CACHE_HOME/armgen``
    or ``~/.cache/armgen`` (a relative path is taken from the current folder).

    Raises :class:`InputError` naming the variable when the path is not a folder (a regular file, ``/dev/null``)
    or lies under something that is not one, and :class:`BuildError` when the folder is not trusted
    (:func:`check_trusted`)."""
    if os.environ.get("ARMGEN_CACHE"):
        root, origin = Path(os.environ["ARMGEN_CACHE"]).expanduser(), "ARMGEN_CACHE"
    elif os.environ.get("XDG_CACHE_HOME"):
        root, origin = Path(os.environ["XDG_CACHE_HOME"]).expanduser() / "armgen", "XDG_CACHE_HOME"
    else:
        root, origin = Path.home() / ".cache" / "armgen", "HOME"
    root = Path(os.path.abspath(root))
    existing = root
    while not os.path.lexists(existing) and existing != existing.parent:
        existing = existing.parent
    try:
        mode = os.stat(existing).st_mode
    except OSError as exc:  # a dangling link, a loop of links
        raise InputError(f"the build cache {root} cannot be used: {existing}: {exc.strerror or exc}",
                         field=origin) from None
    if not stat.S_ISDIR(mode):
        where = "is" if existing == root else f"cannot be created: {existing} is"
        raise InputError(f"the build cache {root} {where} {file_kind(mode)}, not a folder: set ARMGEN_CACHE to a "
                         "folder", field=origin)
    if existing == root:
        check_trusted(root, "folder")
    return root


def check_trusted(path: Path, what: str) -> None:
    """Refuse (:class:`BuildError`, one line naming ``path`` and the fix) a build cache folder or file that is
    owned by neither the current user nor root, or that group or others may write: its contents could have been
    put there by someone else (a library with a matching record would be loaded). A missing path is fine."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise BuildError(f"the build cache's {what} {path} cannot be checked: {exc.strerror or exc}") from None
    me = os.geteuid() if hasattr(os, "geteuid") else st.st_uid
    if st.st_uid not in (me, 0):
        raise BuildError(f"the build cache's {what} {path} is owned by uid {st.st_uid}, neither you (uid {me}) nor "
                         f"root: not trusted, not loaded; remove it (rm -r {path}) or set ARMGEN_CACHE to a folder "
                         "of your own")
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        who = "group and others" if st.st_mode & stat.S_IWGRP and st.st_mode & stat.S_IWOTH else (
            "its group" if st.st_mode & stat.S_IWGRP else "others")
        raise BuildError(f"the build cache's {what} {path} is writable by {who} (mode "
                         f"{stat.S_IMODE(st.st_mode):04o}): not trusted, not loaded; run chmod go-w {path}")


def _check_entry_trusted(entry: Path, names: Iterable[str]) -> None:
    """:func:`check_trusted` for a cache entry and the files of it that a load reads (``names``)."""
    check_trusted(entry, "entry")
    for name in names:
        check_trusted(entry / name, "file")


def make_cache_dirs(path: Path) -> None:
    """Create ``path`` and its missing parents with mode 0755 minus the umask (never writable by group or others,
    whatever the umask: the cache would refuse them, :func:`check_trusted`)."""
    missing = []
    p = path
    while not os.path.lexists(p) and p != p.parent:
        missing.append(p)
        p = p.parent
    for p in reversed(missing):
        try:
            os.mkdir(p, 0o755)
        except FileExistsError:
            pass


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
    try:   # text (the variable) is a plain decimal number (derive/files.py), not whatever float() takes
        value = parse_number(raw) if isinstance(raw, str) else float(raw)
    except (TypeError, ValueError, OverflowError):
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
    """Compile C ``sources`` (and objects) into the shared library ``target`` (atomic: temp name, then rename).

    Runs ``<cc> <flags> -fPIC -shared <sources> -o <tmp> -lm``; raises :class:`BuildError` with the
    compiler's name and the first lines of its stderr when it is missing, fails or exceeds ``timeout``
    seconds. No file named ``target`` exists unless the build succeeded.
    """
    args = [*compile_flags(flags), "-fPIC", "-shared", *[f"-I{p}" for p in include], *[str(s) for s in sources]]
    return _compile([(args, Path(target), ["-lm"])], cc, timeout)[0]


def compile_objects(sources: Sequence[Path], *, cc: str | None = None, flags: Sequence[str] | None = None,
                    timeout: float | None = None) -> list[Path]:
    """Compile each C source into a position-independent object beside it (``x.c`` → ``x.o``, atomic), several at
    once (:func:`_run_compilers`); errors as :func:`build_library`. Returns the objects' paths."""
    fl = compile_flags(flags)
    return _compile([([*fl, "-fPIC", "-c", str(src)], Path(src).with_suffix(".o"), []) for src in sources], cc, timeout)


def _compile(jobs: list[tuple[list[str], Path, list[str]]], cc: str | None, timeout: float | None) -> list[Path]:
    """Run ``<cc> <before> -o <tmp> <after>`` for each job (``before``, its target, ``after``), at once
    (:func:`_run_compilers`), then move every output into place, not writable by group or others (the cache trusts
    no other writer). A compiler that is missing, fails or exceeds the time limit is a :class:`BuildError` naming
    it, quoting the first lines of its output; no target exists unless its build succeeded."""
    cmd = compiler_command(cc)
    limit = compile_timeout(timeout)
    targets = [target for _, target, _ in jobs]
    with contextlib.ExitStack() as stack:
        # each output under a free temporary name (the compiler creates it), renamed into place at the end
        tmps = [stack.enter_context(atomic.atomic_path(t, reserve=False)) for t in targets]
        argvs = [[*cmd, *before, "-o", str(tmp), *after] for (before, _, after), tmp in zip(jobs, tmps)]
        try:
            results = _run_compilers(argvs, limit, targets[0].parent if targets else Path.cwd())
        except subprocess.TimeoutExpired:
            raise BuildError(f"C compiler {cmd[0]!r} did not finish within {limit:g} s building "
                             f"{', '.join(t.name for t in targets)} (set ARMGEN_CC_TIMEOUT to allow longer)") from None
        except OSError as exc:
            raise BuildError(f"C compiler {cmd[0]!r} cannot be run: {exc.strerror or exc}") from None
        for (returncode, stdout, stderr), tmp, target in zip(results, tmps, targets):
            if returncode != 0 or not tmp.is_file():
                lines = [l for l in (stderr or stdout).splitlines() if l.strip()][:8]
                detail = "\n  ".join(lines) if lines else "(no output)"
                raise BuildError(f"C compiler {cmd[0]!r} failed (exit {returncode}) building {target.name}:\n  "
                                 f"{detail}")
        for tmp in tmps:
            os.chmod(tmp, stat.S_IMODE(os.stat(tmp).st_mode) & ~(stat.S_IWGRP | stat.S_IWOTH))
    return targets


def _run_compiler(argv: list[str], limit: float, cwd: Path) -> tuple[int, str, str]:
    """Run the compiler in its own process group; on a timeout or a signal (SIGINT, and SIGTERM or SIGHUP,
    which are made exceptions meanwhile) kill the whole group (the driver and its cc1/as/ld children), so
    no orphaned compiler keeps running."""
    return _run_compilers([argv], limit, cwd)[0]


def _run_compilers(argvs: list[list[str]], limit: float, cwd: Path, jobs: int | None = None
                   ) -> list[tuple[int, str, str]]:
    """:func:`_run_compiler` for several commands, at most ``jobs`` at once (default: the CPUs this process may
    use), each within ``limit`` s of its start; on any failure to finish every running group is killed."""
    group = hasattr(os, "killpg")
    if jobs is None:
        jobs = usable_cpus()
    jobs = max(1, jobs)
    results: list[tuple[int, str, str] | None] = [None] * len(argvs)
    running: dict[int, tuple[subprocess.Popen, float]] = {}

    def kill(proc: subprocess.Popen) -> None:
        try:
            if group:
                os.killpg(proc.pid, signal.SIGKILL)
            else:  # pragma: no cover - Windows
                proc.kill()
        except ProcessLookupError:
            pass
        proc.communicate()

    with interrupts.converting(redeliver=True):
        try:
            pending = list(range(len(argvs)))
            while pending or running:
                while pending and len(running) < jobs:
                    k = pending.pop(0)
                    running[k] = (subprocess.Popen(argvs[k], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                                   text=True, cwd=cwd, start_new_session=group),
                                  time.monotonic())
                k = next(iter(running))   # the oldest: wait for it (the others run meanwhile)
                proc, started = running[k]
                out, err = proc.communicate(timeout=max(0.0, limit - (time.monotonic() - started)))
                results[k] = (proc.returncode, out, err)
                del running[k]
        except BaseException:
            for proc, _ in running.values():
                kill(proc)
            raise
    return results  # type: ignore[return-value]


def _key(sources: dict[str, bytes], cmd: list[str], flags: list[str]) -> str:
    """The cache key: sha256 of the sources (name → bytes), the compiler's identity and the flags."""
    h = hashlib.sha256()
    for name, data in sources.items():
        h.update(name.encode() + b"\0" + data + b"\0")
    h.update(_compiler_identity(tuple(cmd)).encode() + b"\0")
    h.update(" ".join(flags).encode() + b"\0" + ca.__version__.encode())
    return h.hexdigest()[:20]


def write_cache_file(path: Path, data: bytes) -> None:
    """Write a file of the build cache atomically (a temporary name, then a rename), mode 0644 at most."""
    atomic.write_bytes(path, data, mode=0o644)


def _entry_problem(entry: Path, lib: Path, sources: dict[str, str], copies: bool) -> str | None:
    """Why the cache entry cannot be loaded: "" when it was never (completely) built, a reason when it does
    not match its record (``sources``: name → sha256 it must have been built from; ``copies``: the entry
    holds copies of them), None when it matches."""
    record_path = entry / BUILD_RECORD
    if not os.path.lexists(record_path):
        return ""  # never built, or built by an armgen that kept no record: build it (again)
    try:
        record = json.loads(read_bounded(record_path, TEXT_LIMIT, "build record").decode("utf-8"))
        recorded_sources, recorded_lib = dict(record["sources"]), str(record["library_sha256"])
    except (OSError, ValueError, KeyError, TypeError, RecursionError):  # InputError: a special or huge file
        return f"its {BUILD_RECORD} is unreadable"
    if recorded_sources != sources:
        return f"its {BUILD_RECORD} records other sources"
    if copies:
        for name, sha in sources.items():
            if _sha256_or_none(entry / name) != sha:
                return f"{name} is missing, was edited or is corrupt"
    for name, sha in dict(record.get("objects", {})).items():
        if _sha256_or_none(entry / name) != sha:
            return f"{name} is missing, was edited or is corrupt"
    actual = _sha256_or_none(lib)
    if actual is None:
        return f"{lib.name} is missing or not a regular file"
    if actual != recorded_lib:
        return f"{lib.name} was truncated, emptied or changed (its sha256 differs from {BUILD_RECORD})"
    return None


def _sha256_or_none(path: Path) -> str | None:
    """The sha256 of a regular file, None when it is missing, not a regular file or unreadable."""
    try:
        return sha256_file(path)
    except (OSError, InputError):
        return None


def _writable(path: Path) -> bool:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p.is_dir() and os.access(p, os.W_OK | os.X_OK)


#: a build of more C than this (bytes) is announced before it starts (it may take seconds of the compiler)
ANNOUNCE_BYTES = 100_000


def announce_build(tag: str, c_bytes: int) -> None:
    """One INFO record of the ``armgen`` logger before a build of more than :data:`ANNOUNCE_BYTES` of C, whether
    or not progress is shown otherwise (``logging.basicConfig(level=logging.INFO)`` shows it in a notebook; the CLI
    unless ``--quiet``): what is built and how much C."""
    if c_bytes > ANNOUNCE_BYTES:
        _log.info("compiling %s: %d KB of C (ARMGEN_CFLAGS=-O0 builds faster, runs slower)", tag,
                  round(c_bytes / 1000))


def _cached_build(entry: Path, tag: str, sources: dict[str, str], copies: dict[str, bytes] | None,
                  compile_sources: list[Path], include: list[Path], status: "_Status", *, cc, flags,
                  timeout: float, objects: bool = False) -> Path:
    """The entry's library, built (or rebuilt) only when the entry does not match its record. With ``objects``
    each source is compiled to an object of its own (kept in the entry and in its record, for other libraries to
    link), several at once, and the library linked from them."""
    lib = entry / f"lib{tag}{LIB_SUFFIX}"
    _check_entry_trusted(entry, [BUILD_RECORD, lib.name, *(copies or {}),
                                 *(Path(c).with_suffix(".o").name for c in compile_sources if objects)])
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
    announce_build(tag, sum(len(d) for n, d in copies.items() if n.endswith(".c")) if copies is not None
                   else sum(Path(c).stat().st_size for c in compile_sources if str(c).endswith(".c")))
    status.say(" building…")
    t0 = time.perf_counter()
    try:
        make_cache_dirs(entry)
        (entry / BUILD_RECORD).unlink(missing_ok=True)  # meanwhile the entry reads as "not built", not as corrupt
        for name, data in (copies or {}).items():
            if not (entry / name).is_file() or sha256_file(entry / name) != sources[name]:
                write_cache_file(entry / name, data)
        record: dict = {"sources": sources, "library": lib.name}
        if objects:
            built = compile_objects(compile_sources, cc=cc, flags=flags, timeout=timeout)
            build_library(built, lib, cc=cc, flags=flags, include=include, timeout=timeout)
            record["objects"] = {o.name: sha256_file(o) for o in built}
        else:
            build_library(compile_sources, lib, cc=cc, flags=flags, include=include, timeout=timeout)
        record["library_sha256"] = sha256_file(lib)
        write_cache_file(entry / BUILD_RECORD, (json.dumps(record, indent=1, sort_keys=True) + "\n").encode())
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


def load_functions(names: Iterable[str], lib: Path) -> dict[str, ca.Function]:
    """The functions ``names`` of the library ``lib`` as ``casadi.external`` Functions (:class:`BuildError` when one
    cannot be loaded)."""
    out = {}
    for n in names:
        try:
            out[n] = ca.external(n, str(lib))
        except RuntimeError as exc:
            raise BuildError(f"cannot load {n!r} from {lib}: {codegen._first_line(exc)}") from None
    return out


def load_compiled(functions: Sequence[ca.Function], tag: str, *, jacobians: Iterable[str] = (),
                  cc: str | None = None, flags: Sequence[str] | None = None, timeout: float | None = None,
                  verbose: bool = True, link: Sequence[Path] = ()) -> dict[str, ca.Function]:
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
        link: objects to link in (:func:`build_in_cache`).

    Returns a dict name → external Function (including the ``jac_<name>`` entries).
    Raises :class:`BuildError` when no compiler is found, it fails or the library cannot be loaded (nothing
    half-built is loaded), :class:`InputError` for bad names.
    """
    lib, names = build_in_cache(functions, tag, jacobians=jacobians, cc=cc, flags=flags, timeout=timeout,
                                verbose=verbose, link=link)
    return load_functions(names, lib)


def build_in_cache(functions: Sequence[ca.Function], tag: str, *, jacobians: Iterable[str] = (),
                   cc: str | None = None, flags: Sequence[str] | None = None, timeout: float | None = None,
                   verbose: bool = True, link: Sequence[Path] = ()) -> tuple[Path, list[str]]:
    """:func:`load_compiled` without the loading: the path of the verified library in its cache entry and the
    names of the functions it holds. ``link``: verified objects (:func:`armgen.runtime.kernel_library.compiled_kernels`)
    that define the ``casadi.external`` functions the ``functions`` call; they are linked in (the library is
    self-contained) and their sha256 is part of the entry's key."""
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
    library = rendered.manifest["library"]
    sources = {n: rendered.files[n] for n in library["sources"] + library["headers"]}
    linked = {f"link:{Path(o).name}": sha256_file(o).encode() for o in link}
    entry = cache_dir() / f"{tag}-{_key({**sources, **linked}, cmd, fl)}"
    lib = _cached_build(entry, tag, {n: sha256_bytes(d) for n, d in sources.items()}, sources,
                        [*(entry / n for n in library["sources"]), *map(Path, link)], [entry], status, cc=cc,
                        flags=fl, timeout=limit)
    return lib, [f["name"] for f in rendered.manifest["functions"]]


def load_verified(lib: Path, names: Iterable[str]) -> dict[str, ca.Function] | None:
    """The functions ``names`` of a library already in the cache, or None (never a library that does not match
    its entry's build record: a truncated, emptied or edited file). :class:`BuildError` for an entry that is not
    trusted (:func:`check_trusted`)."""
    entry = lib.parent
    _check_entry_trusted(entry, [BUILD_RECORD, lib.name])
    try:
        record = json.loads(read_bounded(entry / BUILD_RECORD, TEXT_LIMIT, "build record").decode("utf-8"))
        sources = {str(k): str(v) for k, v in dict(record["sources"]).items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
        return None
    if not all(plain_name(name) for name in sources):
        return None
    _check_entry_trusted(entry, sources)
    if _entry_problem(entry, lib, sources, True) is not None:
        return None
    try:
        return load_functions(names, lib)
    except BuildError:
        return None


def build_c_sources(sources: Mapping[str, bytes], tag: str, *, objects: bool = False, doing: str = "preparing",
                    cc: str | None = None, flags: Sequence[str] | None = None, timeout: float | None = None,
                    verbose: bool = True, said: set | None = None) -> Path:
    """Build C ``sources`` (name → bytes, in the order given: the key hashes them so; every ``.c`` is compiled) into
    the library ``lib<tag>.so`` of their cache entry, and return its path; with ``objects`` each ``.c`` is compiled
    to an object kept in the entry (:func:`_cached_build`). ``said``: the entries this process has named already —
    one found there is checked and used silently (its "(cached)" notice at DEBUG); the entry is added to it. Same
    cache, key, build record and errors as :func:`load_compiled`."""
    limit = compile_timeout(timeout)
    cmd = compiler_command(cc)
    fl = compile_flags(flags)
    entry = cache_dir() / f"{tag}-{_key(dict(sources), cmd, fl)}"
    status = _Status(verbose and (said is None or entry not in said), tag)
    status.say(f"armgen: {doing} {tag}…")
    lib = _cached_build(entry, tag, {n: sha256_bytes(d) for n, d in sources.items()}, dict(sources),
                        [entry / n for n in sources if n.endswith(".c")], [entry], status, cc=cc, flags=fl,
                        timeout=limit, objects=objects)
    if said is not None:
        said.add(entry)
    return lib


def load_c_sources(files: dict[str, str], tag: str, names: Sequence[str], *, cc: str | None = None,
                   flags: Sequence[str] | None = None, timeout: float | None = None,
                   verbose: bool = True) -> dict[str, ca.Function]:
    """Build hand-written or exported C (``files``: name → text; every ``.c`` is compiled) into a shared
    library through the build cache (:func:`build_c_sources`), and load the functions ``names`` with
    ``casadi.external``: the C must implement CasADi's external-function API for each of them (e.g.
    ``templates/sampled_adapter.c.j2``). Same cache, key, build record and errors as :func:`load_compiled`."""
    lib = build_c_sources({n: files[n].encode("utf-8") for n in sorted(files)}, tag, cc=cc, flags=flags,
                          timeout=timeout, verbose=verbose)
    return load_functions(names, lib)


def load_folder(folder: str | os.PathLike, *, cc: str | None = None, flags: Sequence[str] | None = None,
                timeout: float | None = None, verbose: bool = True) -> dict[str, ca.Function]:
    """Build a generated folder's library in the cache (never in the folder) and load all its functions.

    The folder is first checked against its manifest (:func:`armgen.derive.codegen.manifest.verify_generated`:
    :class:`InputError` on an edited or corrupt file, or a manifest naming a path outside the folder). The built
    library's ``<name>_build_id()`` must return the manifest's ``library.build_id`` (:class:`BuildError`
    otherwise: the cache entry holds a library of other sources). Returns a dict name → external Function.
    """
    folder = Path(folder)
    manifest = verify_generated(folder)
    limit = compile_timeout(timeout)
    lib_info = manifest["library"]
    name = manifest["name"]
    cmd = compiler_command(cc)
    fl = compile_flags(flags)
    files = lib_info["sources"] + lib_info["headers"]
    sources = {f: read_bounded(folder / f, SOURCE_LIMIT, "generated source") for f in files}
    entry = cache_dir() / f"{name}-{_key(sources, cmd, fl)}"
    status = _Status(verbose, name)
    status.say(f"loading {folder.name}…")
    lib = _cached_build(entry, name, {f: sha256_bytes(d) for f, d in sources.items()}, None,
                        [(folder / s).resolve() for s in lib_info["sources"]], [folder.resolve()], status,
                        cc=cc, flags=fl, timeout=limit)
    expected = lib_info.get("build_id")
    if expected is not None and library_build_id(lib, name) != expected:
        raise BuildError(f"{lib} was built from other sources than {folder}'s (its build id is not the manifest's "
                         f"library.build_id): not loaded; remove the cache entry {entry}")
    return load_functions([f["name"] for f in manifest["functions"]], lib)


def library_build_id(lib: Path, name: str) -> str | None:
    """What the library's ``<name>_build_id()`` returns (the build id of the sources it was built from; see
    :mod:`armgen.derive.codegen.folder`), or None when it has no such function or cannot be loaded."""
    try:
        fn = getattr(ctypes.CDLL(str(lib)), codegen.build_id_symbol(name))
    except (OSError, AttributeError):
        return None
    fn.argtypes, fn.restype = [], ctypes.c_char_p
    return (fn() or b"").decode("ascii", "replace")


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
    fns = load_functions(names, lib)
    return {"rhs": fns[cl.rhs.name()], "jac": fns[cl.jac.name()], "out": fns[cl.out.name()]}, lib

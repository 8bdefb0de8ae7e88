"""A robot's kernels compiled once, shared by every loop that calls them (:mod:`armgen.derive.mechanics.kernels`).

The build cache entry ``<robot>_<digest>_kernels-<key>`` (digest: of the robot's canonical data) holds one C file
per kernel function (each its own translation unit, so the compiler runs on them in parallel and no unit holds more
than one function), their objects, the shared library ``lib<robot>_<digest>_kernels.so`` linked from them and the
build record with the sha256 of all three. The key hashes the generated C, the compiler and the flags
(:mod:`armgen.runtime.compiled`): the same robot gives the same entry for every scheme and every study, continuous or
sampled, and a robot whose dynamics changed gets a new one.

A loop built on :func:`compiled_kernels` calls the kernels as ``casadi.external`` functions: its own C declares them
``extern`` and its library links the verified objects (``link=`` of
:func:`armgen.runtime.compiled.build_in_cache`), so the loop's library is self-contained and its C holds no robot
dynamics.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca

from armgen.derive.codegen import folder as codegen
from armgen.derive.errors import ArmgenError
from armgen.derive.mechanics.dynamics import robot_functions
from armgen.derive.mechanics.kernels import Kernels, kernel_functions
from armgen.derive.mechanics.robot import Robot


@dataclass(frozen=True)
class KernelLibrary:
    """A robot's compiled kernels: the ``casadi.external`` functions, the in-memory ones they were compiled from
    (``definitions``: the same names and numbers) and the objects a loop links."""

    kernels: Kernels
    objects: tuple[Path, ...]
    library: Path
    definitions: Kernels


def kernel_sources(kernels: Kernels) -> dict[str, bytes]:
    """One C file per kernel function (name ``<function>.c`` → bytes), by CasADi's code generator with the options
    of every generated folder (:data:`armgen.derive.codegen.folder.CODEGEN_OPTIONS`, so that the loops that call
    them agree on ``casadi_real`` and ``casadi_int``)."""
    opts = {**codegen.CODEGEN_OPTIONS, "with_header": False}
    out = {}
    with tempfile.TemporaryDirectory(prefix="armgen-kernels-") as scratch:
        for f in kernels.functions():
            cg = ca.CodeGenerator(f"{f.name()}.c", opts)
            try:
                cg.add(f)
                cg.generate(scratch + os.sep)
            except RuntimeError as exc:
                raise ArmgenError(f"CasADi cannot generate C for {f.name()}: {codegen._first_line(exc)}") from None
            out[f"{f.name()}.c"] = (Path(scratch) / f"{f.name()}.c").read_bytes()
    return out


@lru_cache(maxsize=32)
def _generated(robot: Robot) -> tuple[Kernels, dict[str, bytes]]:
    """The kernels of ``robot`` under their library's name, and their C (once per robot and process)."""
    from armgen.runtime.loop_cache import canonical
    digest = hashlib.sha256(json.dumps(canonical(robot), sort_keys=True).encode()).hexdigest()[:8]
    kernels = kernel_functions(robot_functions(robot), f"{robot.name}_{digest}")
    return kernels, kernel_sources(kernels)


#: libraries loaded in this process, by cache entry: loaded again only when the entry no longer matches its record
_loaded: dict[Path, KernelLibrary] = {}


def _compiled(robot: Robot, cc, flags, verbose: bool) -> KernelLibrary:
    from armgen.runtime import compiled
    kernels, sources = _generated(robot)
    # every use checks the entry against its record (the objects a loop links included), as every cached build does;
    # "(cached)" is said once per process
    lib = compiled.build_c_sources(sources, f"{kernels.robot_name}_kernels", objects=True, doing="generating", cc=cc,
                                   flags=None if flags is None else list(flags), verbose=verbose, said=set(_loaded))
    entry = lib.parent
    if entry not in _loaded:
        fns = compiled.load_functions([f.name() for f in kernels.functions()], lib)
        ext = Kernels(kernels.robot_name,
                      *(fns[f.name()] for f in (kernels.mass, kernels.idyn, kernels.friction, kernels.friction_ddq)),
                      tuple(fns[f.name()] for f in kernels.idyn_blocks))
        _loaded[entry] = KernelLibrary(ext, tuple(entry / (Path(n).stem + ".o") for n in sources), lib, kernels)
    return _loaded[entry]


def compiled_kernels(robot: Robot, *, cc: str | None = None, flags=None, verbose: bool = True) -> KernelLibrary:
    """``robot``'s kernels built in the build cache (module docstring): generated once per robot and process, the
    cache entry (in the cache, compiler and flags of the moment) checked against its record at every call, built
    when it does not match. Raises :class:`armgen.derive.errors.BuildError` as every build does."""
    return _compiled(robot, cc, None if flags is None else tuple(flags), verbose)


class KernelProvider:
    """A ``kernels=`` argument for the loop builders (:func:`armgen.derive.control.closed_loop.build_closed_loop`,
    the sampled plant steps and law, :func:`armgen.derive.codegen.function_sets.study_function_set`) that compiles
    each robot's kernels through the cache and remembers which objects the loop must link (:attr:`objects`) and
    which functions a generated folder must define (:meth:`definitions`)."""

    def __init__(self, *, verbose: bool = True):
        self.verbose = verbose
        self.libraries: dict[str, KernelLibrary] = {}

    def __call__(self, robot: Robot) -> Kernels:
        lib = compiled_kernels(robot, verbose=self.verbose)
        self.libraries[lib.library.parent.name] = lib
        return lib.kernels

    @property
    def objects(self) -> list[Path]:
        """The objects of every library handed out so far (each once, in the order first used)."""
        return [o for lib in self.libraries.values() for o in lib.objects]

    def definitions(self) -> list:
        """The in-memory kernel functions of every library handed out so far (in the order first used): compiled
        into a folder of their own, they define the symbols that the loops built on this provider call."""
        return [f for lib in self.libraries.values() for f in lib.definitions.functions()]

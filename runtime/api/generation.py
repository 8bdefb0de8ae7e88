"""Generating a folder of C for a robot's dynamics or a study's closed loops (``armgen.generate`` and
``armgen generate``).

For a robot: the CasADi C of its twelve functions (``<name>_mass``, ``_coriolis``, ``_gravity``, ``_friction``,
``_idyn``, ``_fdyn`` and the ``_p`` variants taking the parameter vector), default folder ``generated/<robot>/``.
For a study (default ``generated/<study>/``): both robots' dynamics, each scheme's closed loop
``<study>_<scheme>_rhs(t, x, p)`` with its CVODES Jacobian ``jac_<study>_<scheme>_rhs``, the Newton matrix
``_jac``, the outputs ``_out`` and the controllers ``<study>_<controller>_ctrl``, built on the robots' kernels compiled
in the build cache (:mod:`armgen.runtime.kernel_library`), which the folder also defines: the loops' C calls them
instead of holding the robots' dynamics again, so a study folder needs a C compiler at generate time (the kernels
are built once per robot and cached). The C is split into translation units of at most about 250 KB
(:func:`armgen.derive.codegen.folder.pack_units`). Each folder also holds a
Makefile, a CMakeLists.txt, a Python loader, a README and ``manifest.json`` (:mod:`armgen.derive.codegen.folder`). Only
these files are written, atomically; the user's other files in the folder stay, and a user's file in the way is
refused by name unless ``force`` (:mod:`armgen.derive.codegen.outfolder`). The folder is checked before anything is
derived.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from armgen.derive.errors import InputError, shown

if TYPE_CHECKING:  # pragma: no cover
    from armgen.derive.codegen.folder import GeneratedFolder

    from armgen.runtime.api.robot_model import Robot
    from armgen.runtime.api.study_model import Study


def _out_folder(out: str | Path | None, name: str, force: bool) -> Path:
    """The output folder, checked before anything is derived (outfolder.check_writable)."""
    from armgen.derive.codegen import folder as codegen
    from armgen.derive.codegen import outfolder
    out = out if out is not None else Path("generated") / name  # not Path(out) first: Path("") would be "."
    return outfolder.check_writable(out, codegen.folder_file_names(name), force=force)


def _compiled_kernels():
    """The provider of compiled kernels for a study folder's loops, once the C compiler is known to exist (a
    :class:`armgen.derive.errors.BuildError` of one line saying why a compiler is needed, before anything is
    derived)."""
    from armgen.derive.errors import BuildError
    from armgen.runtime.compiled import compiler_command
    from armgen.runtime.kernel_library import KernelProvider
    try:
        compiler_command()
    except BuildError as exc:
        raise BuildError(f"generating a study folder compiles the robots' kernels into the build cache: "
                         f"{exc}") from None
    return KernelProvider()


def robot_folder(robot_ref: "str | Path | Robot", out: str | Path | None = None, *, strict: bool = False,
                 force: bool = False) -> "GeneratedFolder":
    """Generate the dynamics folder of a robot (a file, a shipped robot's name or an :class:`armgen.Robot`)."""
    from armgen.derive.codegen import function_sets
    from armgen.derive.mechanics.dynamics import build_functions
    from armgen.derive.mechanics.robot import load_robot

    from armgen.runtime.api.robot_model import Robot
    robot = robot_ref.spec if isinstance(robot_ref, Robot) else load_robot(robot_ref, strict=strict)
    out = _out_folder(out, robot.name, force)
    fs = function_sets.robot_function_set(build_functions(robot))
    return function_sets.generate_set(out, fs, command=f"armgen generate {Path(robot.source).name} --out <this folder>",
                                      options={"kind": "robot", "strict": bool(strict)}, force=force)


def study_folder(study_ref: "str | Path | Study", out: str | Path | None = None, *, strict: bool = False,
                 force: bool = False) -> "GeneratedFolder":
    """Generate the folder of a study (a file, a shipped study's name or an :class:`armgen.Study`; a study made
    by ``Study.replace`` records its changes in the manifest's options)."""
    from armgen.derive.codegen import function_sets

    from armgen.runtime.api.study_model import Study, load_study
    study = study_ref if isinstance(study_ref, Study) else load_study(study_ref, strict=strict)
    out = _out_folder(out, study.name, force)
    fs = function_sets.study_function_set(study.spec, kernels=_compiled_kernels())
    options = {"kind": "study", "strict": bool(strict)}
    if study.changes:
        options["replaced"] = study.changes
    return function_sets.generate_set(out, fs, command=f"armgen generate --study {Path(study.source).name} --out "
                                                       "<this folder>", options=options, force=force)


def generate(robot: "str | Path | Robot | None" = None, *, study: "str | Path | Study | None" = None,
             out: str | Path | None = None, strict: bool = False, force: bool = False) -> "GeneratedFolder":
    """Generate C, build files, a loader and a manifest for a robot's dynamics or a study's closed loops.

    Parameters
    ----------
    robot : str, Path or Robot, optional
        A robot file (TOML or URDF), a shipped robot's name, or a loaded :class:`armgen.Robot`.
    study : str, Path or Study, optional
        Instead of ``robot``: a study file, a shipped study's name, or a loaded :class:`armgen.Study`.
    out : str or Path, optional
        The folder (default ``generated/<name>/`` under the current folder); armgen writes only its own files.
    strict : bool
        Doubts about physical plausibility in the robot files are errors.
    force : bool
        Overwrite files of yours that have the names of generated files (refused and named otherwise).

    Returns the :class:`armgen.derive.codegen.folder.GeneratedFolder` (path, files, manifest; ``.summary()``).
    Raises :class:`InputError` for bad arguments or files, before anything is derived when the folder is unusable;
    for a study, :class:`armgen.derive.errors.BuildError` when no C compiler is found (before anything is derived)
    or the robots' kernels fail to compile.
    """
    from armgen.runtime.api.robot_model import Robot
    from armgen.runtime.api.study_model import Study
    if (robot is None) == (study is None):
        raise InputError("give either a robot or a study, not both and not neither", field="robot")
    for name, value, kind in (("robot", robot, Robot), ("study", study, Study)):
        if value is not None and not isinstance(value, (str, Path, kind)):
            raise InputError(f"must be a file, a shipped {name}'s name or an armgen.{kind.__name__} (got "
                             f"{shown(value)})",
                             field=name)
    return study_folder(study, out, strict=strict, force=force) if study is not None \
        else robot_folder(robot, out, strict=strict, force=force)

"""``armgen generate ROBOT.toml [--out DIR] [--strict]`` and ``armgen generate --study STUDY.toml [--out DIR]``.

For a robot: writes the folder ``DIR`` (default ``generated/<robot name>/`` under the current folder)
with the CasADi C of the robot's twelve functions (``<name>_mass``, ``_coriolis``, ``_gravity``,
``_friction``, ``_idyn``, ``_fdyn`` and their ``_p`` variants taking the parameter vector).

For a study (default ``generated/<study name>/``): the plant's and the model's dynamics, each scheme's
closed loop ``<study>_<scheme>_rhs(t, x, p)`` with its Jacobian ``jac_<study>_<scheme>_rhs`` (for CVODES
through ``casadi.external``), the Newton matrix ``<study>_<scheme>_jac``, the outputs
``<study>_<scheme>_out`` and the controllers ``<study>_<controller>_ctrl``.

Each folder also holds a Makefile, a CMakeLists.txt, a Python loader, a README and ``manifest.json``
(:mod:`armgen.derive.codegen`). Only these files are written, atomically; the user's other files in the
folder stay, and a user's file in the way is refused by name unless ``--force`` (:mod:`armgen.derive.outfolder`).
The output folder is checked before anything is derived.
"""

from __future__ import annotations

from pathlib import Path

from armgen.derive import codegen, function_sets, outfolder
from armgen.derive.errors import InputError


def add_parser(sub):
    """Register ``generate``."""
    p = sub.add_parser(
        "generate", help="generate C (CasADi), build files and a loader for a robot's dynamics or a study",
        description="Generate the CasADi C of a robot's dynamics functions (D, C, G, F, inverse and forward "
                    "dynamics, each also with the parameter vector p as last input), or with --study of a "
                    "study's closed loops (right-hand side, its Jacobian, Newton matrix, outputs), controllers "
                    "and both robots' dynamics, into one folder with a Makefile, a CMakeLists.txt, a Python "
                    "loader and manifest.json (sha256 of inputs and outputs, versions). Deterministic and "
                    "atomic; armgen writes only its own files into the folder and leaves every other file there.",
        epilog="Examples: armgen generate two_link_paper && make -C generated/two_link_paper;  "
               "armgen generate --study paper --out generated/paper")
    p.add_argument("robot", nargs="?", help="robot TOML file, URDF file (.urdf), or the name of a shipped robot "
                                            "(e.g. two_link_paper)")
    p.add_argument("--study", metavar="STUDY", default=None,
                   help="generate a study's closed loops instead (a study TOML file or a shipped study's name, "
                        "e.g. paper)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: generated/<robot or study name>/ under the current folder; "
                        "'.' works); your own files there are left alone")
    p.add_argument("--force", action="store_true",
                   help="overwrite your files that have the names of generated files (or generated files you "
                        "edited); without it armgen refuses and names them. Nothing is ever deleted")
    p.add_argument("--strict", action="store_true",
                   help="treat doubts about physical plausibility (warnings) as errors")
    return p


def _out_folder(out: str | Path | None, name: str, force: bool) -> Path:
    """The output folder, checked before anything is derived (outfolder.check_writable)."""
    out = Path(out) if out is not None else Path("generated") / name
    return outfolder.check_writable(out, codegen.folder_file_names(name), force=force)


def robot_folder(robot_ref: str, out: str | Path | None = None, *, strict: bool = False,
                 force: bool = False) -> codegen.GeneratedFolder:
    """Generate the dynamics folder of a robot (see the module docstring); returns the folder."""
    from armgen.derive.dynamics import build_functions
    from armgen.derive.robot import load_robot

    robot = load_robot(robot_ref, strict=strict)
    out = _out_folder(out, robot.name, force)
    fs = function_sets.robot_function_set(build_functions(robot))
    return function_sets.generate_set(out, fs, command=f"armgen generate {Path(robot.source).name} --out <this folder>",
                                      options={"kind": "robot", "strict": bool(strict)}, force=force)


def study_folder(study_ref: str, out: str | Path | None = None, *, strict: bool = False,
                 force: bool = False) -> codegen.GeneratedFolder:
    """Generate the folder of a study (see the module docstring); returns the folder."""
    from armgen.derive.study import load_study

    study = load_study(study_ref, strict=strict)
    out = _out_folder(out, study.name, force)
    fs = function_sets.study_function_set(study)
    return function_sets.generate_set(out, fs, command=f"armgen generate --study {Path(study.source).name} --out "
                                                       "<this folder>",
                                      options={"kind": "study", "strict": bool(strict)}, force=force)


def run(args) -> int:
    """Generate the folder and list what was written."""
    if args.study and args.robot:
        raise InputError("give either a robot file or --study STUDY, not both")
    if args.study:
        gen = study_folder(args.study, args.out, strict=args.strict, force=args.force)
    elif args.robot:
        gen = robot_folder(args.robot, args.out, strict=args.strict, force=args.force)
    else:
        raise InputError("nothing to generate: give a robot file (armgen generate ROBOT.toml) or --study STUDY")
    print(f"generated {gen.path}/ ({len(gen.files) + 1} files, {codegen.c_size(gen.path)} bytes of C, "
          f"{len(gen.manifest['functions'])} functions):")
    for rel in sorted(list(gen.files) + [codegen.MANIFEST]):
        print(f"  {rel}")
    if gen.overwritten:
        print(f"overwrote your files (--force): {', '.join(gen.overwritten)}")
    if gen.removed:
        print(f"removed armgen's files of the previous set (unchanged since): {', '.join(gen.removed)}")
    return 0

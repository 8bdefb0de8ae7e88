"""``armgen generate ROBOT [--out DIR]`` and ``armgen generate --study STUDY [--out DIR]``: C of a robot's
dynamics or of a study's closed loops, with build files, a loader and a manifest (:func:`armgen.generate`)."""

from __future__ import annotations

import armgen


def add_parser(sub):
    """Register ``generate``."""
    p = sub.add_parser(
        "generate", help="generate C (CasADi), build files and a loader for a robot's dynamics or a study",
        description="Generate the CasADi C of a robot's dynamics functions (D, C, G, F, inverse and forward "
                    "dynamics, each also with the parameter vector p as last input), or with --study of a "
                    "study's closed loops (right-hand side, its Jacobian, Newton matrix, outputs), controllers "
                    "and both robots' dynamics, into one folder with a Makefile, a CMakeLists.txt, a Python "
                    "loader and manifest.json (sha256 of inputs and outputs, versions). The C is split into files "
                    "of at most about 250 KB (<name>.c, <name>_2.c, ...; one header <name>.h; make -j2 compiles "
                    "two at once). A study's loops call the robots' kernels (D, ID, F and their derivatives) "
                    "instead of repeating their dynamics, so --study needs a C compiler ($CC, else cc or gcc): "
                    "the kernels are compiled once into the build cache ($ARMGEN_CACHE) and defined once in the "
                    "folder. Deterministic and atomic; armgen writes only its own files into the folder and leaves "
                    "every other file there.",
        epilog="Examples: armgen generate two_link_paper && make -C generated/two_link_paper;  "
               "armgen generate --study paper --out generated/paper")
    p.add_argument("robot", nargs="?", help="robot TOML file, URDF file (.urdf), or the name of a shipped robot "
                                            "(e.g. two_link_paper)")
    p.add_argument("--study", metavar="STUDY", default=None,
                   help="generate a study's closed loops instead (a study TOML file or a shipped study's name, "
                        "e.g. paper; needs a C compiler for the robots' kernels)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: generated/<robot or study name>/ under the current folder; "
                        "'.' works); your own files there are left alone")
    p.add_argument("--force", action="store_true",
                   help="overwrite your files that have the names of generated files (or generated files you "
                        "edited); without it armgen refuses and names them. Nothing is ever deleted")
    p.add_argument("--strict", action="store_true",
                   help="treat doubts about physical plausibility (warnings) as errors")
    return p


def run(args) -> int:
    """Generate the folder and list what was written."""
    if args.study and args.robot:
        raise armgen.InputError("give either a robot file or --study STUDY, not both")
    if not (args.study or args.robot):
        raise armgen.InputError("nothing to generate: give a robot file (armgen generate ROBOT.toml) or --study STUDY")
    gen = armgen.generate(args.robot, study=args.study, out=args.out, strict=args.strict, force=args.force)
    print(gen.summary())
    return 0

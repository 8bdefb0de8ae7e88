"""``armgen generate ROBOT.toml [--out DIR] [--strict]``: write C for a robot's dynamics functions.

Writes the folder ``DIR`` (default ``generated/<robot name>/`` under the current folder) with the CasADi C
of the robot's twelve functions (``<name>_mass``, ``_coriolis``, ``_gravity``, ``_friction``, ``_idyn``,
``_fdyn`` and their ``_p`` variants taking the parameter vector), a Makefile, a CMakeLists.txt, a Python
loader and ``manifest.json`` (:mod:`armgen.derive.codegen`). The folder is replaced atomically.
"""

from __future__ import annotations

from pathlib import Path

from armgen.derive import codegen
from armgen.derive.errors import InputError


def add_parser(sub):
    """Register ``generate``."""
    p = sub.add_parser(
        "generate", help="generate C (CasADi), build files and a loader for a robot's dynamics",
        description="Generate the CasADi C of a robot's dynamics functions (D, C, G, F, inverse and forward "
                    "dynamics, each also with the parameter vector p as last input) into a folder with a "
                    "Makefile, a CMakeLists.txt, a Python loader and manifest.json (sha256 of inputs and "
                    "outputs, versions). Deterministic and atomic: an existing generated folder is replaced "
                    "only once the new one is complete.",
        epilog="Example: armgen generate two_link_paper --out generated/two_link_paper && "
               "make -C generated/two_link_paper")
    p.add_argument("robot", help="robot TOML file (or the name of a shipped robot, e.g. two_link_paper)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: generated/<robot name>/ under the current folder); an "
                        "existing folder must be an armgen-generated one or empty")
    p.add_argument("--strict", action="store_true",
                   help="treat doubts about the robot's physical plausibility (warnings) as errors")
    return p


def robot_folder(robot_ref: str, out: str | Path | None = None, *, strict: bool = False,
                 command: str | None = None) -> codegen.GeneratedFolder:
    """Generate the dynamics folder of a robot (see the module docstring); returns the folder."""
    from armgen.derive.dynamics import build_functions
    from armgen.derive.robot import load_robot

    robot = load_robot(robot_ref, strict=strict)
    rf = build_functions(robot)
    out = Path(out) if out is not None else Path("generated") / robot.name
    src = Path(robot.source)
    return codegen.generate(
        out, list(rf.functions.values()), name=robot.name,
        inputs={f"robot:{src.name}": src},
        p_layouts={robot.name: {"names": rf.params.names, "values": rf.params.values}},
        description=f"Dynamics of the robot `{robot.name}` ({robot.n} joints, {robot.convention} DH): "
                    "D(q), C(q, dq), G(q), F(dq), inverse dynamics tau = D ddq + C dq + G + F and forward "
                    "dynamics ddq = D^-1 (tau - C dq - G - F); the `_p` variants take the parameter vector "
                    "p as last input. Units: rad, rad/s, rad/s^2, N m (m, m/s, N for prismatic joints).",
        command=command or f"armgen generate {src.name} --out <this folder>",
        options={"kind": "robot", "strict": bool(strict)})


def run(args) -> int:
    """Generate the folder and list what was written."""
    if getattr(args, "study", None):
        raise InputError("--study is not available yet (closed-loop generation lands with derive/closed_loop.py)")
    gen = robot_folder(args.robot, args.out, strict=args.strict)
    print(f"generated {gen.path}/ ({len(gen.files) + 1} files, {codegen.c_size(gen.path)} bytes of C):")
    for rel in sorted(list(gen.files) + [codegen.MANIFEST]):
        print(f"  {rel}")
    return 0

"""``armgen check FILE [--strict]``: validate a robot (or study) file and print what it holds;
``armgen check FOLDER``: check a generated or exported folder against its manifest."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from armgen.derive.errors import InputError
from armgen.derive.robot import is_urdf_path, load_robot


def add_parser(sub):
    """Register ``check``."""
    p = sub.add_parser("check", help="validate a robot or study file (or a generated folder) and print what it found",
                       description="Validate a robot or study TOML file: print its joints, masses and "
                                   "warnings, or one clear error naming the file, link and field. Given a folder "
                                   "written by armgen generate or armgen export, check every file against its "
                                   "manifest.json (exit 2 naming the first file that differs).")
    p.add_argument("file", help="robot or study TOML file, a URDF file (.urdf), or the name of a shipped robot/study, "
                                "or a generated or exported folder")
    p.add_argument("--strict", action="store_true",
                   help="treat doubts about physical plausibility (warnings) as errors")
    return p


def _is_study(path: str) -> bool:
    p = Path(path)
    if is_urdf_path(p):
        return False
    try:
        return p.is_file() and "plant" in tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False  # load_robot then reports the problem


def describe_robot(robot) -> str:
    """A human-readable summary of a robot: joints, masses, friction, warnings."""
    kind = f"URDF {robot.urdf}" if robot.is_urdf else f"{robot.convention} DH"
    lines = [f"robot {robot.name} ({robot.source}): {robot.n} joints, {kind}, gravity {list(robot.gravity)} m/s^2"]
    for i, l in enumerate(robot.links, 1):
        fr = f", friction {l.viscous:g} dq + {l.coulomb:g} tanh(dq/{l.smoothing:g})" if l.viscous or l.coulomb else ""
        if l.frame is not None:
            f = l.frame
            lumped = f" (+ {', '.join(f.links[1:])} lumped)" if len(f.links) > 1 else ""
            lines.append(f"  link {i}: joint {f.name}, {l.joint} about {list(f.axis)}, moves {f.links[0]}{lumped}, "
                         f"mass={l.mass:g} kg{fr}")
            continue
        lines.append(f"  link {i}: {l.joint}, a={l.a:g} m, alpha={l.alpha:g} rad, d={l.d:g} m, "
                     f"theta={l.theta:g} rad, mass={l.mass:g} kg{fr}")
    lines += [f"  warning: {w}" for w in robot.warnings]
    return "\n".join(lines)


def run(args) -> int:
    """Validate and describe the file (or verify the folder); exit 0 when it is valid."""
    if os.path.isdir(args.file):  # False, not an OSError, for a name too long
        from armgen.derive.codegen import MANIFEST, verify_generated
        m = verify_generated(args.file)
        print(f"{args.file}: {len(m['files'])} files match {MANIFEST} ({m.get('generator', 'armgen')}, "
              f"{m.get('name', '?')}); other files in the folder are not armgen's and were not checked")
        return 0
    if _is_study(args.file):
        from armgen.derive.study import describe_study, load_study  # study support lives in derive/study.py
        print(describe_study(load_study(args.file, strict=args.strict)))
        return 0
    print(describe_robot(load_robot(args.file, strict=args.strict)))
    return 0

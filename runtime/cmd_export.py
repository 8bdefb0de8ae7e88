"""``armgen export``: write a self-contained C99 folder with one controller of a study (embedded targets).

See :mod:`armgen.derive.export` for the law, its discretisation and the generated API.
"""

from __future__ import annotations

import math

from armgen.derive.controllers import CONTROLLERS
from armgen.derive.errors import InputError
from armgen.derive.export import DEFAULT_SAMPLE_TIME, export_controller, export_file_names
from armgen.derive.outfolder import check_writable
from armgen.derive.study import load_study


def _seconds(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InputError(f"--sample-time must be a number of seconds (got {text!r})") from None


def add_parser(sub):
    """Register ``export``."""
    p = sub.add_parser("export", help="export one controller as a self-contained C99 folder",
                       description="Write a folder that builds on its own (C99 library with one header, "
                                   "closed-loop example main.c, Makefile, CMakeLists.txt, README.md): the "
                                   "controller's step function with the study's numbers compiled in.")
    p.add_argument("--controller", required=True, choices=CONTROLLERS,
                   help="ctc (computed torque), fuzzy (CTC + adaptive fuzzy), fbc or ffc (CTC + fuzzy + H-infinity; "
                        "fuzzy inputs from the state or from the desired trajectory)")
    p.add_argument("--study", default="paper",
                   help="study TOML file, or the name of a shipped study (default: paper)")
    p.add_argument("--precision", choices=("double", "float"), default="double",
                   help="scalar type of the generated code (float: single-precision literals and math functions)")
    p.add_argument("--sample-time", default=str(DEFAULT_SAMPLE_TIME), metavar="SECONDS",
                   help=f"controller sample time h in s, compiled in (default {DEFAULT_SAMPLE_TIME:g})")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder to write ('.' works): armgen writes only its own files there (atomically, "
                        "manifest.json last) and leaves yours alone")
    p.add_argument("--force", action="store_true",
                   help="overwrite your files that have the names of exported files (or exported files you "
                        "edited); without it armgen refuses and names them. Nothing is ever deleted")
    p.add_argument("--strict", action="store_true", help="treat robot-file warnings as errors")
    return p


def run(args) -> int:
    """Export; print the folder, the files and the library size."""
    h = _seconds(args.sample_time)
    if not (math.isfinite(h) and h > 0):
        raise InputError(f"--sample-time must be > 0 and finite (got {args.sample_time})")
    study = load_study(args.study, strict=args.strict)
    out = check_writable(args.out, export_file_names(f"{study.name}_{args.controller}"), force=args.force)
    res = export_controller(study, args.controller, out, args.precision, h, force=args.force)
    print(f"wrote {res.out}/: {', '.join(res.files)}")
    if res.overwritten:
        print(f"overwrote your files (--force): {', '.join(res.overwritten)}")
    if res.removed:
        print(f"removed armgen's files of the previous set (unchanged since): {', '.join(res.removed)}")
    print(f"library {res.prefix}.c + {res.prefix}.h: {res.library_bytes / 1024:.1f} KB of C, "
          f"{res.flops['total']} floating-point operations per step ({args.precision}, h = {h:g} s)")
    return 0

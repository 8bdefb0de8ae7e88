"""``armgen export``: write a self-contained C99 folder with one controller of a study (embedded targets),
after running that C as a sampled loop on the study's plant (:mod:`armgen.runtime.verify_export`).

See :mod:`armgen.derive.export` for the law, its discretisation and the generated API.
"""

from __future__ import annotations

from armgen.derive.controllers import CONTROLLERS
from armgen.derive.errors import InputError
from armgen.derive.export import DEFAULT_SAMPLE_TIME, README_VERIFIED
from armgen.derive.study import PRECISIONS, load_study

from .study_run import log
from .verify_export import export_sampling, export_verified


def _seconds(text: str, option: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{option} must be a number of seconds (got {text!r})") from None


def add_parser(sub):
    """Register ``export``."""
    p = sub.add_parser("export", help="export one controller as a self-contained C99 folder",
                       description="Write a folder that builds on its own (C99 library with one header, "
                                   "closed-loop example main.c, Makefile, CMakeLists.txt, README.md): the "
                                   "controller's step function with the study's numbers compiled in. Before "
                                   "writing, the C is run as a sampled loop on the study's plant beside the "
                                   "uncompensated loop; README.md and manifest.json record whether it verified. "
                                   "Exit 1 when the loop diverges or breaks the torque bounds (the folder is still "
                                   "written).")
    p.add_argument("--controller", required=True, choices=CONTROLLERS,
                   help="ctc (computed torque), fuzzy (CTC + adaptive fuzzy), fbc or ffc (CTC + fuzzy + H-infinity; "
                        "fuzzy inputs from the state or from the desired trajectory)")
    p.add_argument("--study", default="paper",
                   help="study TOML file, or the name of a shipped study (default: paper)")
    p.add_argument("--precision", choices=PRECISIONS,
                   help="scalar type of the generated code (float: single-precision literals and math functions; "
                        "default: the study's [sampling] precision, else double)")
    p.add_argument("--sample-time", metavar="SECONDS",
                   help=f"controller sample time h in s, compiled in (default: the study's [sampling] sample_time, "
                        f"else {DEFAULT_SAMPLE_TIME:g})")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder to write ('.' works): armgen writes only its own files there (atomically, "
                        "manifest.json last) and leaves yours alone")
    p.add_argument("--verify-horizon", metavar="SECONDS",
                   help="simulated time of the verification (default: the study's horizon); its last period is the "
                        "window of the metrics and of the folder's './example SECONDS'")
    p.add_argument("--no-verify", action="store_true", help="skip the verification (README: verified: unknown)")
    p.add_argument("--force", action="store_true",
                   help="overwrite your files that have the names of exported files (or exported files you "
                        "edited), and replace a verified export by one that is not verified; without it armgen "
                        "refuses and says so. Nothing is ever deleted")
    p.add_argument("--strict", action="store_true", help="treat robot-file warnings as errors")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return p


def run(args) -> int:
    """Export and verify; print the verification table, the folder, the files and the library size.
    Exit 1 when the verification failed, 0 otherwise."""
    h = None if args.sample_time is None else _seconds(args.sample_time, "--sample-time")
    horizon = None if args.verify_horizon is None else _seconds(args.verify_horizon, "--verify-horizon")
    study = load_study(args.study, strict=args.strict)
    h, precision = export_sampling(study, h, args.precision)   # render_export checks h
    outcome = export_verified(study, args.controller, args.out, precision=precision, sample_time=h,
                              verify=not args.no_verify, horizon=horizon, force=args.force, progress=not args.quiet)
    v = outcome.verification
    if v.lines:
        print("\n".join(v.lines))
    if outcome.refused:
        log(f"armgen: failed: {outcome.refused}")
        if v.status == "failed":
            log(f"armgen: failed: not verified: {v.reason}")
        return 1 if v.status == "failed" else 2
    res = outcome.result
    print(f"wrote {res.out}/: {', '.join(res.files)}")
    if res.overwritten:
        print(f"overwrote your files (--force): {', '.join(res.overwritten)}")
    if res.removed:
        print(f"removed armgen's files of the previous set (unchanged since): {', '.join(res.removed)}")
    print(f"library {res.prefix}.c + {res.prefix}.h: {res.library_bytes / 1024:.1f} KB of C, "
          f"{res.flops['total']} floating-point operations per step ({precision}, h = {h:g} s)")
    print(f"verified: {README_VERIFIED[v.status]}" + (f" ({v.reason})" if v.reason else ""))
    if v.status == "failed":
        log(f"armgen: failed: not verified: {v.reason}; the folder is written with 'verified: false' in its README.md")
        return 1
    return 0

"""``armgen export``: write a self-contained C99 folder with one controller of a study (embedded targets),
after running that C as a sampled loop on the study's plant (:func:`armgen.export`).

See :mod:`armgen.derive.codegen.export` for the law, its discretisation and the generated API.
"""

from __future__ import annotations

import sys

import armgen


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
    p.add_argument("--controller", required=True, choices=armgen.CONTROLLERS,
                   help="; ".join(f"{c.name}: {c.summary}" for c in armgen.CONTROLLERS.values()))
    p.add_argument("--study", default="paper",
                   help="study TOML file, or the name of a shipped study (default: paper)")
    p.add_argument("--precision", choices=armgen.PRECISIONS,
                   help="scalar type of the generated code (float: single-precision literals and math functions; "
                        "default: the study's [sampling] precision, else double)")
    p.add_argument("--sample-time", type=float, metavar="SECONDS",
                   help=f"controller sample time h in s, compiled in (default: the study's [sampling] sample_time, "
                        f"else {armgen.DEFAULT_SAMPLE_TIME:g})")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder to write ('.' works): armgen writes only its own files there (atomically, "
                        "manifest.json last) and leaves yours alone")
    p.add_argument("--target", default="c", metavar="{c,fmu}",
                   help="c: the C99 folder (default); fmu: <study>_<controller>.fmu, an FMI co-simulation FMU of the "
                        "same C step (inputs q, dq, q_d, dq_d, ddq_d, outputs tau, stepped at the sample time) with "
                        "a binary for this host, README.md and manifest.json")
    p.add_argument("--fmi", metavar="{2,3}", help="with --target fmu: the FMI version (default 3)")
    p.add_argument("--verify-horizon", type=float, metavar="SECONDS",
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
    Exit 1 when the verification failed, 2 when a verified folder was not replaced, 0 otherwise."""
    outcome = armgen.export(args.controller, args.out, study=args.study, precision=args.precision,
                            sample_time=args.sample_time, verify=not args.no_verify,
                            verify_horizon=args.verify_horizon, force=args.force,
                            strict=args.strict, progress=not args.quiet, target=args.target, fmi=args.fmi)
    text = outcome.summary()
    if text:
        print(text)
    v = outcome.verification
    if outcome.refused:
        print(f"armgen: failed: {outcome.refused}", file=sys.stderr)
        if v.status == "failed":
            print(f"armgen: failed: not verified: {v.reason}", file=sys.stderr)
        return 1 if v.status == "failed" else 2
    if v.status == "failed":
        print(f"armgen: failed: not verified: {v.reason}; the folder is written with 'verified: false' in its "
              "README.md", file=sys.stderr)
        return 1
    return 0

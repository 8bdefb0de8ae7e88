"""``armgen check FILE [--strict]``: validate a robot (TOML or URDF) or study file and print what it holds;
``armgen check FOLDER``: check a generated or exported folder against its manifest (:func:`armgen.check`)."""

from __future__ import annotations

import armgen


def add_parser(sub):
    """Register ``check``."""
    p = sub.add_parser("check", help="validate a robot or study file (or a generated folder) and print what it found",
                       description="Validate a robot or study TOML file: print its joints, masses, joint limits "
                                   "and warnings (for a study: how close its desired motion comes to the plant's "
                                   "limits), or one clear error naming the file, link and field. Given a folder "
                                   "written by armgen generate or armgen export, check every file against its "
                                   "manifest.json (exit 2 naming the first file that differs).")
    p.add_argument("file", help="robot or study TOML file, a URDF file (.urdf), or the name of a shipped robot/study, "
                                "or a generated or exported folder")
    p.add_argument("--strict", action="store_true",
                   help="treat warnings as errors (exit 2): doubts about physical plausibility, a desired motion "
                        "past a joint limit, frequencies above the output grid's or the sample time's")
    return p


def run(args) -> int:
    """Validate and describe the file (or verify the folder); exit 0 when it is valid."""
    print(armgen.check(args.file, strict=args.strict).describe())
    return 0

"""``armgen table1``: run every scheme of a study and print Table 1 beside the paper's."""

from __future__ import annotations

import os
import sys

from armgen.derive.errors import InputError
from armgen.derive.outfolder import check_out_file
from armgen.derive.study import load_study

from .cmd_simulate import add_common, check_horizon, check_results_folder, sampling_of
from .results import write_json
from .study_run import (format_ep_periods, format_table1, horizon_window, log, result_files, run_schemes,
                        settings_of)


def add_parser(sub):
    """Register ``table1``."""
    p = sub.add_parser("table1", help="run every scheme and print Table 1 beside the paper's",
                       description="Run every scheme of the study (nominal, uncompensated, fuzzy, fbc, ffc), print "
                                   "E_p (rad^2) and E_v ((rad/s)^2) per joint over the evaluation window beside the "
                                   "paper's Table 1, E_p reduction ratios against uncompensated, torque peak/RMS/"
                                   "total variation (N m), and E_p per period; write every scheme's CSV and figure.")
    add_common(p, out_default="armgen-out")
    p.add_argument("--json", metavar="PATH",
                   help="also write the results as JSON (settings and per-scheme metrics); - writes them to "
                        "standard output (the tables then go to stderr)")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="schemes integrated at a time, in threads (default: the number of CPUs, at most the number "
                        "of schemes); 1 runs them one after the other")
    return p


def run(args) -> int:
    """Run all schemes; exit 1 if any failed (the others' results are still written)."""
    study = load_study(args.study, strict=args.strict)
    sampling = sampling_of(args, study)
    check_horizon(study, args.horizon)
    jobs = min(os.cpu_count() or 1, len(study.schemes)) if args.jobs is None else args.jobs
    if jobs < 1:
        raise InputError(f"must be at least 1 (got {jobs})", field="--jobs")
    out = check_results_folder(args.out, study.schemes)
    json_path = check_out_file(args.json, option="--json") if args.json else None
    results = run_schemes(study, list(study.schemes), horizon=args.horizon, compiled=not args.interpreted,
                          out_dir=out, quiet=args.quiet, jobs=jobs, sampling=sampling)
    horizon, window = horizon_window(study, args.horizon)
    text = sys.stderr if args.json == "-" else sys.stdout  # standard output holds only the JSON then
    print(format_table1(results), file=text)
    print(file=text)
    print(format_ep_periods(results, study.period), file=text)
    summary = {"settings": settings_of(study, horizon, window, sampling),
               "schemes": {s: (r.metrics.as_dict() if r.metrics else {"error": r.error, "t_fail": r.t_fail})
                           for s, r in results.items()}}
    failed = [s for s, r in results.items() if r.error]
    if args.json:
        write_json(json_path, summary)
    write_json(out / ("table1.partial.json" if failed else "table1.json"), summary)  # never over a good one
    print(f"\nwrote {len(results)} CSV files and figures into {out}/"
          + (f", JSON to {args.json}" if json_path else ""), file=text)
    if failed:
        partial = ", ".join(str(result_files(s, out, True)[0]) for s in failed)
        log(f"armgen: failed: {', '.join(failed)} (partial trajectories in {partial})")
        return 1
    return 0

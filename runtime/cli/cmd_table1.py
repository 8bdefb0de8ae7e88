"""``armgen table1``: run every scheme of a study and print Table 1 beside the paper's (:func:`armgen.table1`)."""

from __future__ import annotations

import sys

import armgen

#: shared options the CLI adds (armgen.runtime.cli.SHARED_OPTIONS): study, horizon, out, ...; sampled-data runs
OPTIONS = ("run", "sampling")


def add_parser(sub):
    """Register ``table1``."""
    p = sub.add_parser("table1", help="run every scheme and print Table 1 beside the paper's",
                       description="Run every scheme of the study (nominal, uncompensated, fuzzy, fbc, ffc), print "
                                   "E_p (rad^2) and E_v ((rad/s)^2) per joint over the evaluation window beside the "
                                   "paper's Table 1, E_p reduction ratios against uncompensated, torque peak/RMS/"
                                   "total variation (N m), and E_p per period; write every scheme's CSV and figure.")
    p.add_argument("--json", metavar="PATH",
                   help="also write the results as JSON (settings and per-scheme metrics); - writes them to "
                        "standard output (the tables then go to stderr)")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="schemes integrated at a time, in threads (default: the number of CPUs, at most the number "
                        "of schemes); 1 runs them one after the other")
    return p


def run(args) -> int:
    """Run all schemes; exit 1 if any failed (the others' results are still written)."""
    table = armgen.table1(args.study, horizon=args.horizon, compiled=not args.interpreted, jobs=args.jobs,
                          out=args.out, json=args.json, progress=not args.quiet, strict=args.strict,
                          sample_time=args.sample_time, continuous=args.continuous, precision=args.precision,
                          plant_integrator=args.plant_integrator)
    text = sys.stderr if args.json == "-" else sys.stdout  # standard output holds only the JSON then
    print(table.format(), file=text)
    print(f"\nwrote {len(table.simulations)} CSV files and figures and {table.compare_file.name} into {args.out}/"
          + (f", JSON to {table.json_file}" if table.json_file else ""), file=text, flush=True)
    if table.failed:
        partial = ", ".join(str(table.simulations[s].files[0]) for s in table.failed)
        print(f"armgen: failed: {', '.join(table.failed)} (partial trajectories in {partial})", file=sys.stderr)
        return 1
    return 0

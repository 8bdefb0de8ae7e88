"""``armgen sweep SWEEP.toml [--scheduler ADDRESS] [--out DIR] [--workers N]``: a parameter sweep on Dask.

See :mod:`armgen.runtime.sweep_file` for the sweep file schema and :mod:`armgen.runtime.sweep` for the
output folder.
"""

from __future__ import annotations

import math
import os
import re
import sys
from pathlib import Path

from armgen.derive.errors import ArmgenError, InputError
from armgen.derive.outfolder import check_out_folder

#: the embedded LocalCluster starts at most this many worker processes per CPU (each runs one
#: single-threaded simulation: more than one per core only adds memory and start-up time)
MAX_WORKERS_PER_CPU = 4
MAX_TIMEOUT = 3600.0  # s
#: a Dask scheduler address armgen can reach: tcp:// or tls:// HOST:PORT (or HOST:PORT, meaning tcp)
_ADDRESS = re.compile(r"^(?:(tcp|tls)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")


def max_workers() -> int:
    """The largest --workers the embedded LocalCluster accepts: 4 per CPU of this machine."""
    return MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)


def check_options(args) -> None:
    """--workers, --scheduler and --timeout, before anything starts (:class:`InputError` naming the option)."""
    if not (math.isfinite(args.timeout) and 0 < args.timeout <= MAX_TIMEOUT):
        raise InputError(f"must be a number of seconds in (0, {MAX_TIMEOUT:g}] (got {args.timeout})", field="--timeout")
    if args.workers is not None and args.scheduler:
        raise InputError("--workers applies to the embedded cluster only; omit it with --scheduler",
                         field="--workers")
    if args.workers is not None and not 1 <= args.workers <= max_workers():
        raise InputError(f"must be an integer from 1 to {max_workers()} ({MAX_WORKERS_PER_CPU} per CPU of this "
                         f"machine; got {args.workers})", field="--workers")
    if args.scheduler is not None:
        m = _ADDRESS.match(args.scheduler)
        if not m or not 0 < int(m.group(3)) < 65536:
            raise InputError(f"must be a Dask scheduler address tcp://HOST:PORT or tls://HOST:PORT (got "
                             f"{args.scheduler!r})", field="--scheduler")


def add_parser(sub):
    """Register ``sweep``."""
    p = sub.add_parser(
        "sweep", help="run a design or Monte Carlo sweep on Dask; table, trade-off figure, best study file",
        description="Run a sweep (grid and/or Latin-hypercube samples over design constants and plant "
                    "uncertainty) of a study's schemes on Dask distributed. Results are appended to OUT/parts/ "
                    "as each batch finishes, so an interrupted sweep resumes where it stopped. Writes "
                    "results.parquet/.csv, points.csv, tradeoff.png and best_study.toml (the best point meeting "
                    "the constraints) into OUT and prints the best point.")
    p.add_argument("sweep", help="sweep TOML file, or the name of a shipped sweep (paper_design, paper_montecarlo)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of a running Dask scheduler (e.g. tcp://127.0.0.1:8786); default: an embedded "
                        "LocalCluster")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the embedded LocalCluster (default: one per core; 1 thread each; "
                        f"at most {MAX_WORKERS_PER_CPU} per core)")
    p.add_argument("--out", default="armgen-sweep", metavar="DIR", help="output folder (default: armgen-sweep)")
    p.add_argument("--timeout", type=float, default=10.0, metavar="SECONDS",
                   help="how long to wait for --scheduler to answer, and then for its first worker (default 10 s, "
                        f"at most {MAX_TIMEOUT:g})")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    return p


def run(args) -> int:
    """Run the sweep, then report; exit 1 when batches were lost (rerun to retry them)."""
    from .study_writer import write_best_study
    from .sweep import rows_by_id, run_sweep
    from .sweep_file import load_sweep
    from .sweep_report import best_point, evaluate, format_point, plot_tradeoff, summary, write_tables
    check_options(args)
    out = check_out_folder(args.out, names=["results.parquet", "results.csv", "points.csv", "tradeoff.png",
                                            "best_study.toml", "sweep.json", "parts"])
    sw = load_sweep(args.sweep)
    res = run_sweep(sw, out, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet,
                    timeout=args.timeout)
    rows = rows_by_id(sw, res.table)
    evals = evaluate(sw, rows)
    write_tables(sw, rows, evals, out)
    plot_tradeoff(sw, rows, evals, out / "tradeoff.png")
    print(f"{res.total} runs: {res.skipped} already done, {res.computed} computed now"
          + (f", {res.lost} batches lost" if res.lost else ""))
    print(summary(sw, rows, evals))
    best = best_point(evals)
    if best is None:
        print("no point meets the constraints; see points.csv for what each violates")
        near = [e for e in evals if e["complete"] and e["violations"] and not e["violations"].startswith("not ok")]
        if near:
            e = min(near, key=lambda e: (e["violations"].count(";"), e["objective"]))
            print("closest (fewest violations):")
            print(format_point(sw, rows, evals, e["point"]))
            print(f"  violates: {e['violations']}")
    else:
        print("best point meeting the constraints:")
        print(format_point(sw, rows, evals, best["point"]))
        try:
            path = write_best_study(sw, best, out / "best_study.toml")
            print(f"wrote {path} (armgen table1 --study {path})")
        except (InputError, ArmgenError) as exc:
            print(f"armgen: warning: could not write the best study: {exc}", file=sys.stderr)
    print(f"wrote {out}/results.parquet, results.csv, points.csv, tradeoff.png")
    return 1 if res.lost else 0

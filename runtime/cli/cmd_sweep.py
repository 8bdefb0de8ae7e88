"""``armgen sweep SWEEP.toml [--scheduler ADDRESS] [--out DIR] [--workers N]``: a parameter sweep on Dask
(:func:`armgen.sweep`; the sweep file's schema is documented in :mod:`armgen.runtime.sweep.file`)."""

from __future__ import annotations

import armgen


def add_parser(sub):
    """Register ``sweep``."""
    p = sub.add_parser(
        "sweep", help="run a design or Monte Carlo sweep on Dask; table, trade-off figure, best study file",
        description="Run a sweep (grid and/or Latin-hypercube samples over design constants and plant "
                    "uncertainty) of a study's schemes on Dask distributed. Results are appended to OUT/parts/ "
                    "as each batch finishes, so an interrupted sweep resumes where it stopped. Writes "
                    "results.parquet/.csv, points.csv, tradeoff.png and best_study.toml (the best point meeting "
                    "the constraints) into OUT and prints the best point. OUT is the sweep's own folder: its "
                    "manifest.json lists the files it wrote; your files there and another sweep's folder are "
                    "refused by name before any run starts, unless --force.")
    p.add_argument("sweep", help="sweep TOML file, or the name of a shipped sweep (e.g. paper_design, paper_montecarlo, "
                                 "paper_sampled_design, paper_sampling_price, ur5_sampled_design; all in the README)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of a running Dask scheduler (e.g. tcp://127.0.0.1:8786); default: an embedded "
                        "LocalCluster")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the embedded LocalCluster (default: one per core; 1 thread each; "
                        "at most 4 per core)")
    p.add_argument("--out", default="armgen-sweep", metavar="DIR", help="output folder (default: armgen-sweep)")
    p.add_argument("--timeout", type=float, default=10.0, metavar="SECONDS",
                   help="how long to wait for --scheduler to answer, and then for its first worker (default 10 s, "
                        "at most 3600)")
    p.add_argument("--force", action="store_true",
                   help="overwrite your files (or another sweep's report) among the sweep's files in OUT; "
                        "never deletes OUT/parts/")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    return p


def run(args) -> int:
    """Run the sweep, then report; exit 1 when batches were lost (rerun to retry them)."""
    report = armgen.sweep(args.sweep, args.out, scheduler=args.scheduler, workers=args.workers,
                          timeout=args.timeout, progress=not args.quiet, force=args.force)
    print(report.summary())
    return 1 if report.lost else 0

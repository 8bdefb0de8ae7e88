"""Benchmark: start-up and output cost (issue 16): ``import armgen``, and ``armgen simulate --scheme ffc --horizon
40`` end to end on a warm cache against the integration's own wall time, measured in the same run.

Rows (each the median of ``--repeats`` fresh processes; the cache is warmed first):

- ``python -c pass``: the interpreter alone (the floor of every command).
- ``import armgen``: the package (goal < 0.3 s); ``import numpy, casadi``: what every simulation needs anyway.
- ``armgen simulate --scheme ffc --horizon 40``: the CLI end to end (parse, load and validate the study, find the
  compiled loop by its inputs, integrate, outputs per sample, CSV, figure), against
- the integration alone: ``Simulation.wall_time`` of the same run through the API in a fresh process (CVODES over
  40 s, 4,000 output samples).
- In-process breakdown of one API run: load, loop lookup + integration, CSV, figure.

Goal: the CLI within 2.5x the integration's wall time. On 2 cores the figure's imports overlap the integration
(a background thread, :func:`armgen.runtime.figures.prepare`): a busy machine shows it in the integration's time.
Usage: python benchmarks/bench_startup.py [--repeats 5]   (writes benchmarks/results/startup.json)
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _results import RESULTS, write_json

API_RUN = """
import sys, time
t0 = time.perf_counter()
import armgen
study = armgen.load_study("paper")
t1 = time.perf_counter()
sim = study.simulate("ffc", horizon=40.0)
t2 = time.perf_counter()
sim.to_csv(sys.argv[1] + "/ffc.csv")
t3 = time.perf_counter()
sim.plot(sys.argv[1] + "/ffc.png")
t4 = time.perf_counter()
print(sim.wall_time, t1 - t0, t2 - t1, t3 - t2, t4 - t3)
"""


def timed(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp(prefix="armgen-bench-startup-"))
    env = dict(os.environ, ARMGEN_CACHE=str(out / "cache"), MPLBACKEND="Agg")
    exe = [sys.executable]
    cli = [*exe, "-m", "armgen.runtime.cli", "simulate", "--scheme", "ffc", "--horizon", "40", "--out",
           str(out / "cli"), "--quiet"]
    subprocess.run(cli, env=env, check=True, capture_output=True)  # warm: build the loop, write its record
    rows = {}
    for name, cmd in (("python -c pass", [*exe, "-c", "pass"]), ("import armgen", [*exe, "-c", "import armgen"]),
                      ("import numpy, casadi", [*exe, "-c", "import numpy, casadi"]), ("armgen simulate (CLI)", cli)):
        rows[name] = statistics.median(timed(cmd, env) for _ in range(args.repeats))
    api = []
    for _ in range(args.repeats):
        r = subprocess.run([*exe, "-c", API_RUN, str(out)], env=env, check=True, capture_output=True, text=True)
        api.append([float(x) for x in r.stdout.split()])
    integ, load, run, csv, fig = (statistics.median(col) for col in zip(*api))
    ratio = rows["armgen simulate (CLI)"] / integ
    print(f"{'row':<34}{'seconds':>9}")
    for name, t in rows.items():
        print(f"{name:<34}{t:>9.3f}")
    print(f"{'integration (Simulation.wall_time)':<34}{integ:>9.3f}")
    print(f"\nCLI / integration = {ratio:.2f} (goal <= 2.5)   import armgen = {rows['import armgen']:.3f} s "
          f"(goal < 0.3; {rows['import armgen'] - rows['python -c pass']:.3f} s above the bare interpreter)")
    print(f"API in one process: import + load study {load:.3f} s, loop lookup + integration {run:.3f} s, "
          f"CSV {csv:.3f} s, figure {fig:.3f} s")
    write_json(RESULTS / "startup.json", {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "load_average": os.getloadavg()},
        "repeats": args.repeats, "seconds": rows, "integration": integ, "cli_over_integration": ratio,
        "api_breakdown": {"import_and_load": load, "lookup_and_integration": run, "csv": csv, "figure": fig},
        "goals": {"import_armgen_below_s": 0.3, "cli_over_integration_at_most": 2.5}})


if __name__ == "__main__":
    main()

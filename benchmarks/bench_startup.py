"""Benchmark: start-up and output cost (issue 16): ``import armgen``, and ``armgen simulate --scheme ffc --horizon
40`` end to end on a warm cache against the integration's own wall time, measured in the same run.

Rows (each the median of ``--repeats`` fresh processes, the CLI and API runs interleaved; the cache is warmed
first), in two set-ups: Python's default (bytecode cached) and this machine's environment as it is:

- ``python -c pass``: the interpreter alone (the floor of every command).
- ``import armgen``: the package (goal < 0.3 s); ``import numpy, casadi``: what every simulation needs anyway.
- ``armgen simulate --scheme ffc --horizon 40``: the CLI end to end (parse, load and validate the study, find the
  compiled loop by its inputs, integrate, outputs per sample, CSV, figure), against
- the integration alone: ``Simulation.wall_time`` of the same run through the API in a fresh process (CVODES over
  40 s, 4,000 output samples).
- In-process breakdown of one API run: load, loop lookup + integration, CSV, figure.

Goal: the CLI within 2.5x the integration's wall time. The CLI draws its figure in a child process started before
it parses its arguments (:mod:`armgen.runtime.figure_process`): on 2 cores matplotlib's imports overlap this
process's imports, loading and integration; a busy machine shows it in both times.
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


def api_run(exe, env, out) -> list[float]:
    """One API run in a fresh process: [integration wall time, import + load, lookup + integration, CSV, figure]."""
    r = subprocess.run([*exe, "-c", API_RUN, str(out)], env=env, check=True, capture_output=True, text=True)
    return [float(x) for x in r.stdout.split()]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp(prefix="armgen-bench-startup-"))
    base = dict(os.environ, ARMGEN_CACHE=str(out / "cache"), MPLBACKEND="Agg")
    # two set-ups of the same interpreter: Python's default (bytecode cached, here under a prefix of our own so that
    # the checkout stays clean: every module, armgen's included, loads from its .pyc), and this machine's environment
    # as it is (PYTHONDONTWRITEBYTECODE=1 here: site-packages keep the .pyc pip wrote, armgen's editable sources are
    # compiled at every start)
    cached = {k: v for k, v in base.items() if k != "PYTHONDONTWRITEBYTECODE"}
    cached["PYTHONPYCACHEPREFIX"] = str(out / "pycache")
    setups = {"bytecode cached (Python's default)": cached,
              f"as this machine is set up (PYTHONDONTWRITEBYTECODE={os.environ.get('PYTHONDONTWRITEBYTECODE', '')})":
              base}
    exe = [sys.executable]
    cli = [*exe, "-m", "armgen.runtime.cli", "simulate", "--scheme", "ffc", "--horizon", "40", "--out",
           str(out / "cli"), "--quiet"]
    for env in setups.values():  # warm: build the loop, write its record (and the cached set-up's .pyc)
        subprocess.run(cli, env=env, check=True, capture_output=True)
        api_run(exe, env, out)
    plain = {"python -c pass": [*exe, "-c", "pass"], "import armgen": [*exe, "-c", "import armgen"],
             "import numpy, casadi": [*exe, "-c", "import numpy, casadi"]}
    results = {}
    for label, env in setups.items():
        times: dict[str, list[float]] = {name: [] for name in [*plain, "armgen simulate (CLI)"]}
        api = []
        for _ in range(args.repeats):  # interleaved, so that the machine's noise reaches both sides alike
            for name, cmd in plain.items():
                times[name].append(timed(cmd, env))
            times["armgen simulate (CLI)"].append(timed(cli, env))
            api.append(api_run(exe, env, out))
        rows = {name: statistics.median(v) for name, v in times.items()}
        integ, load, run, csv, fig = (statistics.median(col) for col in zip(*api))
        results[label] = {"seconds": rows, "integration": integ,
                          "cli_over_integration": rows["armgen simulate (CLI)"] / integ,
                          "api_breakdown": {"import_and_load": load, "lookup_and_integration": run, "csv": csv,
                                            "figure": fig}}
    for label, r in results.items():
        print(f"\n{label}")
        print(f"{'row':<34}{'seconds':>9}")
        for name, t in r["seconds"].items():
            print(f"{name:<34}{t:>9.3f}")
        print(f"{'integration (Simulation.wall_time)':<34}{r['integration']:>9.3f}")
        b = r["api_breakdown"]
        print(f"CLI / integration = {r['cli_over_integration']:.2f} (goal <= 2.5)   import armgen = "
              f"{r['seconds']['import armgen']:.3f} s (goal < 0.3)")
        print(f"API in one process: import + load study {b['import_and_load']:.3f} s, loop lookup + integration "
              f"{b['lookup_and_integration']:.3f} s, CSV {b['csv']:.3f} s, figure {b['figure']:.3f} s")
    write_json(RESULTS / "startup.json", {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "load_average": os.getloadavg()},
        "repeats": args.repeats, "setups": results,
        "goals": {"import_armgen_below_s": 0.3, "cli_over_integration_at_most": 2.5}})


if __name__ == "__main__":
    main()

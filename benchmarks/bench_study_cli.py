"""A study's command-line runs from an empty and a warm cache: what a user waits for (issue #22's targets).

Run:  python benchmarks/bench_study_cli.py [--study panda] [--sample-time 0.001]
Prints a table and writes benchmarks/results/study_cli_<study>.json.

In a fresh ``ARMGEN_CACHE`` (a temporary folder), one after the other:

1. ``armgen table1 --study S`` cold: the robots' kernels, every loop and the integrations;
2. the same again, warm, :data:`WARM_RUNS` times (the row is the run of median wall time): the loops found by their
   inputs (``runtime/loop_cache.py``), so integrations and figures;
3. ``armgen table1 --study S --sample-time H``: the first sampled run (the kernels cached by 1.);
4. ``armgen simulate --study S --scheme ffc --sample-time H --horizon <period>`` in another empty cache.

Each is timed end to end (the process, from start to exit) and to its first line on standard output (the table,
printed before the command waits for its figures). The integrations' own times are the ``(x s)`` of the
progress lines; the warm row's goal is end to end ≤ 2× their sum + 1 s (the median of the warm runs' sums). And the
library's warm ``armgen.table1`` (no figures), timed in this process. The other rows are single runs: read them as the
machine of the moment allows.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _results import RESULTS, write_json  # noqa: E402

#: warm runs of the table (a 2-core machine shared with others varies by ±30 % from run to run)
WARM_RUNS = 5


def run(argv: list[str], cache: Path, out: Path) -> tuple[float, float, float, int]:
    """(wall s, results printed at s, integrations s, exit code) of ``armgen <argv> --out out`` in the cache
    ``cache``: "results printed" is when the first line reached standard output (the command prints its table or
    summary, then waits for its figures)."""
    env = {**os.environ, "ARMGEN_CACHE": str(cache)}
    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen([sys.executable, "-m", "armgen.runtime.cli", *argv, "--out", str(out)], env=env,
                                stdout=subprocess.PIPE, stderr=err, text=True)
        first = proc.stdout.readline()
        printed = time.perf_counter() - t0
        rest = first + proc.stdout.read()
        proc.wait()
        wall = time.perf_counter() - t0
        err.seek(0)
        text = err.read() + rest
    integrations = sum(float(x) for x in re.findall(r"t = [0-9.]+ / [0-9.]+ s \(([0-9.]+) s\)", text))
    return wall, printed, integrations, proc.returncode


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default="panda", help="a shipped study or a study file (default panda)")
    ap.add_argument("--sample-time", default="0.001", help="H of the sampled rows, s (default 0.001)")
    args = ap.parse_args(argv)
    import armgen
    period = armgen.load_study(args.study).period
    rows = []
    with tempfile.TemporaryDirectory(prefix="armgen-bench-") as d:
        cache, other = Path(d) / "cache", Path(d) / "cache2"
        warm_runs = []
        for label, cmd, c in (
                ("table1, cold", ["table1", "--study", args.study], cache),
                (f"table1, warm (median of {WARM_RUNS})", ["table1", "--study", args.study], cache),
                (f"table1 --sample-time {args.sample_time}, first", ["table1", "--study", args.study,
                                                                     "--sample-time", args.sample_time], cache),
                (f"simulate ffc --sample-time {args.sample_time}, empty cache",
                 ["simulate", "--study", args.study, "--scheme", "ffc", "--sample-time", args.sample_time,
                  "--horizon", repr(period)], other)):
            warm = "warm" in label
            outcomes = [run(cmd, c, Path(d) / f"out{len(rows)}") for _ in range(WARM_RUNS if warm else 1)]
            wall, printed, integ, rc = sorted(outcomes)[len(outcomes) // 2]
            row = {"run": label, "wall_s": wall, "printed_s": printed, "integrations_s": integ, "exit": rc}
            if warm:
                warm_runs = outcomes
                row["integrations_median_s"] = sorted(o[2] for o in outcomes)[len(outcomes) // 2]
                row["walls_s"] = [o[0] for o in outcomes]
            rows.append(row)
            print(f"  {label}: {wall:.1f} s", flush=True)
        os.environ["ARMGEN_CACHE"] = str(cache)
        t0 = time.perf_counter()
        armgen.table1(armgen.load_study(args.study))
        api = time.perf_counter() - t0
    warm = rows[1]
    print(f"\n{'run':48} {'wall s':>7} {'printed s':>9} {'integr. s':>9} {'exit':>4}")
    for r in rows:
        print(f"{r['run']:48} {r['wall_s']:7.2f} {r['printed_s']:9.2f} {r['integrations_s']:9.2f} {r['exit']:4d}")
    print(f"{'armgen.table1 (API, warm, no figures)':48} {api:7.2f}")
    goal = 2 * warm["integrations_median_s"] + 1.0
    met = sum(o[0] <= goal for o in warm_runs)
    print(f"\nwarm CLI {warm['wall_s']:.2f} s (median of {len(warm_runs)}: "
          f"{', '.join(f'{o[0]:.2f}' for o in sorted(warm_runs))}; table printed at {warm['printed_s']:.2f} s) against "
          f"2 x integrations + 1 s = {goal:.2f} s: {'met' if warm['wall_s'] <= goal else 'not met'} end to end "
          f"({met} of {len(warm_runs)} runs), {'met' if warm['printed_s'] <= goal else 'not met'} for the table")
    write_json(RESULTS / f"study_cli_{Path(args.study).stem}.json",
               {"study": args.study, "rows": rows, "api_warm_s": api, "warm_goal_s": goal,
                "load_average": os.getloadavg()[0]})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

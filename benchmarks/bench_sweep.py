"""Benchmark of ``armgen sweep``: points per second on Dask with 1 and 2 workers against a plain serial
loop over the same points, in the same run.

    python benchmarks/bench_sweep.py [--points 12] [--horizon 6.283185307179586] [--scheme fbc] [--batch 1]

The points are a grid over epsilon of the paper's study (625 rules, compiled closed loop from the build cache, one
period by default). Each measurement builds the closed loop once per process (the serial loop in its own
process, every Dask worker in its own), so the build is part of every figure. The Dask figures go
through the real sweep path (``run_sweep``: task submission, result transfer, one Parquet part file
per run) on a LocalCluster started beforehand (cluster start-up is reported apart). The serial loop runs in
a fresh process too, timed from its start, so that it pays the same imports as a worker's first task
(SymPy, CasADi, SciPy: ~1 s). Prints a table and writes ``benchmarks/results/sweep.json``.

- points/s = points / wall time of the loop or of ``run_sweep``
- scaling efficiency (w workers) = (points/s with w workers) / (w × serial points/s); goal ≥ 80 % at 2
- per-point overhead = (wall with 1 worker − serial wall) / points, as a fraction of the serial time
  per point; goal < 20 %
- dispatch overhead = (wall with 1 worker − Σ per-run simulation wall inside the worker) / points: the
  time a point spends outside its simulation (submission, transfer, part file, worker start-up and
  loop build), insensitive to other load on the machine

- machine efficiency (2 processes) = half the points run by one plain process alone, against two such
  processes at once, each timed like the serial loop (imports and loop build included): what this
  machine gives two CPU-bound processes, the ceiling of any 2-worker efficiency here; the sweep's
  efficiency is also printed relative to it

The machine's load average is recorded: on a shared machine (load above the core count) wall-time
scaling says more about the neighbours than about the sweep; compare ``cpu_s`` (CPU time of the runs).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from armgen.runtime.sweep import run as S
from armgen.runtime.sweep.file import load_sweep
from _results import RESULTS, write_json



def sweep_file(tmp: Path, points: int, horizon: float, scheme: str, batch: int = 1) -> Path:
    path = tmp / "bench.toml"
    path.write_text(f'study = "paper"\nschemes = ["{scheme}"]\nreference = ""\nhorizon = {horizon!r}\nbatch = {batch}\n'
                    f'grid = [ {{ name = "epsilon", grid = "log", from = 5, to = 50, count = {points} }} ]\n',
                    encoding="utf-8")
    return path


def _timed_loop(path: str, start: int, step: int, barrier, queue) -> None:
    """A plain loop in a fresh process over runs start, start + step, ..., timed from its start like a Dask
    worker's first task: the heavy imports (SymPy, CasADi, SciPy) and the loop build are inside the timed
    region for both (processes started together begin at the barrier)."""
    barrier.wait()
    t = time.perf_counter()
    sw = load_sweep(Path(path))
    settings = S.settings_of(sw)
    rows = [S.run_one(sw.study, settings, r) for r in sw.runs[start::step]]
    queue.put((time.perf_counter() - t, rows))


def plain_processes(path: Path, slices: list[tuple[int, int]]) -> list[tuple[float, list[dict]]]:
    """Run one plain process per (start, step) slice of the runs at once, spawned with single-threaded
    BLAS as Dask's workers are; (wall, rows) of each."""
    import multiprocessing as mp
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    ctx = mp.get_context("spawn")
    barrier, queue = ctx.Barrier(len(slices)), ctx.Queue()
    ps = [ctx.Process(target=_timed_loop, args=(str(path), a, b, barrier, queue)) for a, b in slices]
    for pr in ps:
        pr.start()
    results = [queue.get() for _ in ps]
    for pr in ps:
        pr.join()
    return results


def serial(path: Path) -> tuple[float, list[dict]]:
    """Wall of the serial loop over every run (a fresh process) and its rows."""
    return plain_processes(path, [(0, 1)])[0]


def machine(path: Path) -> dict:
    """Wall of one process running half the points alone, and of two processes running a half each at once."""
    one = plain_processes(path, [(0, 2)])[0][0]
    two = max(wall for wall, _ in plain_processes(path, [(0, 2), (1, 2)]))
    return {"one_process_s": one, "two_processes_s": two, "efficiency": one / two}


def dask(sw, workers: int, out: Path) -> tuple[float, float, list[dict]]:
    t = time.perf_counter()
    cluster = S.local_cluster(workers)  # the embedded cluster `armgen sweep` starts
    startup = time.perf_counter() - t
    try:
        t = time.perf_counter()
        res = S.run_sweep(sw, out, scheduler=cluster.scheduler_address, progress=False)
        wall = time.perf_counter() - t
    finally:
        cluster.close()
    assert res.computed == len(sw.runs) and res.lost == 0, res
    return wall, startup, S.rows_by_id(sw, res.table).values()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=12)
    ap.add_argument("--horizon", type=float, default=2 * math.pi)
    ap.add_argument("--scheme", default="fbc")
    ap.add_argument("--batch", type=int, default=1, help="runs per Dask task and part file (the sweep file's batch)")
    ap.add_argument("--out", type=Path, default=RESULTS / "sweep.json")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = sweep_file(tmp, a.points, a.horizon, a.scheme, a.batch)
        sw = load_sweep(path)
        n = len(sw.runs)
        t_serial, rows = serial(path)
        sim = sum(r["wall_time"] for r in rows)
        load0 = os.getloadavg()
        res = {"serial": {"wall_s": t_serial, "points_per_s": n / t_serial, "sim_s": sim,
                          "cpu_s": sum(r["cpu_time"] for r in rows)}}
        for w in (1, 2):
            wall, startup, drows = dask(sw, w, tmp / f"out{w}")
            res[f"dask_{w}"] = {"wall_s": wall, "cluster_startup_s": startup, "points_per_s": n / wall,
                                "efficiency": (n / wall) / (w * n / t_serial),
                                "sim_s": sum(r["wall_time"] for r in drows),
                                "cpu_s": sum(r["cpu_time"] for r in drows),
                                "workers_used": len({r["worker"] for r in drows})}
        mach = machine(path)
    per_point = t_serial / n
    overhead = (res["dask_1"]["wall_s"] - t_serial) / n
    dispatch = (res["dask_1"]["wall_s"] - res["dask_1"]["sim_s"]) / n
    load = {"before": load0, "after": os.getloadavg()}
    summary = {"points": n, "scheme": a.scheme, "horizon_s": a.horizon, "batch": a.batch, "serial_s_per_point": per_point,
               "per_point_overhead_s": overhead, "per_point_overhead_fraction": overhead / per_point,
               "dispatch_overhead_s": dispatch, "dispatch_overhead_fraction": dispatch / per_point,
               "load_average": load,
               "efficiency_2_workers": res["dask_2"]["efficiency"], "machine_2_process_efficiency": mach,
               "efficiency_2_workers_of_machine": res["dask_2"]["efficiency"] / mach["efficiency"], "results": res,
               "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0], "platform": platform.platform()},
               "goals": {"efficiency_2_workers": ">= 0.80", "per_point_overhead_fraction": "< 0.20"}}
    print(f"{n} points of {a.scheme}, horizon {a.horizon:.4g} s, batch {a.batch}, paper study (625 rules, compiled closed loop)")
    print(f"{'mode':<10}{'wall (s)':>10}{'points/s':>10}{'efficiency':>12}{'startup (s)':>13}{'sim (s)':>9}")
    print(f"{'serial':<10}{t_serial:10.2f}{n / t_serial:10.3f}{'1.00':>12}{'-':>13}{sim:9.2f}{res['serial']['cpu_s']:9.2f}")
    for w in (1, 2):
        r = res[f"dask_{w}"]
        print(f"{f'dask {w}w':<10}{r['wall_s']:10.2f}{r['points_per_s']:10.3f}{r['efficiency']:12.2f}"
              f"{r['cluster_startup_s']:13.2f}{r['sim_s']:9.2f}{r['cpu_s']:9.2f}")
    print(f"per-point overhead (1 worker vs serial): {overhead * 1e3:.0f} ms = {100 * overhead / per_point:.1f} % "
          f"of {per_point:.2f} s per point (goal < 20 %)")
    print(f"dispatch overhead (1 worker, outside the simulation): {dispatch * 1e3:.0f} ms = "
          f"{100 * dispatch / per_point:.1f} % per point")
    print(f"load average (1 min) before/after: {load['before'][0]:.2f} / {load['after'][0]:.2f} on {os.cpu_count()} cores"
          + ("  -- SHARED MACHINE: wall-time scaling is not meaningful" if max(load['before'][0], load['after'][0])
             > (os.cpu_count() or 1) else ""))
    print(f"scaling efficiency at 2 workers: {100 * res['dask_2']['efficiency']:.0f} % (goal >= 80 %)")
    print(f"machine: half the points in one plain process {mach['one_process_s']:.2f} s, in each of two at once "
          f"{mach['two_processes_s']:.2f} s -> {100 * mach['efficiency']:.0f} % two-process efficiency; the sweep reaches "
          f"{100 * res['dask_2']['efficiency'] / mach['efficiency']:.0f} % of it")
    write_json(a.out, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())

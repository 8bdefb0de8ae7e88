"""Sweeps on Dask: an embedded LocalCluster, a separately started scheduler with two workers, a
failing point, and resuming after the sweep process is killed (SIGKILL) midway."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from collections import Counter

import pyarrow.parquet as pq
import pytest
from sweep_helpers import write_small

from armgen.runtime.sweep import run as S
from armgen.runtime.sweep.study_writer import write_best_study
from armgen.runtime.sweep.file import load_sweep
from armgen.runtime.sweep.report import best_point, evaluate, plot_tradeoff, write_tables

PERIOD = 2 * math.pi

# 3 epsilons (0.01: eq. 21 has no admissible solution) x 2 step limits (20: CVODES gives up)
FAILING = """
schemes = ["fbc"]
grid = [ { name = "epsilon", values = [0.01, 5.0, 20.0] }, { name = "max_steps", values = [20, 100000] } ]
[constraints]
peak_tau = { ratio = 3.0 }
order = ["fbc", "uncompensated"]
"""


def _check_finished(sw, table):
    rows = S.rows_by_id(sw, table)
    assert set(rows) == {r.run_id for r in sw.runs}          # every run has a row ...
    assert table.num_rows == len(rows)                        # ... exactly one
    return rows


def _check_failing_sweep(sw, table):
    rows = _check_finished(sw, table)
    by = {(r["scheme"], r.get("epsilon"), r["max_steps"]): r for r in rows.values()}
    for (scheme, eps, steps), r in by.items():
        if eps == 0.01:     # rejected before integrating
            assert r["status"] == "rejected" and "epsilon = 0.01" in r["error"] and math.isnan(r["t_fail"])
        elif steps == 20:
            assert r["status"] == "failed", r
            assert "CV_TOO_MUCH_WORK" in r["error"]
            assert 0.0 <= r["t_fail"] < PERIOD
        else:
            assert r["status"] == "ok" and r["error"] is None
            assert all(math.isfinite(r[f"{m}{j}"]) and r[f"{m}{j}"] >= 0
                       for m in ("Ep", "Ev", "peak_tau", "rms_tau", "tv_tau") for j in (1, 2))
            # CVODES' step count is recorded (this stiff loop takes more steps than output samples)
            assert r["wall_time"] > 0 and r["steps"] >= PERIOD / 0.01
    ok = [r for r in rows.values() if r["status"] == "ok"]
    assert {(r["scheme"], r.get("epsilon")) for r in ok} == {("fbc", 5.0), ("fbc", 20.0), ("uncompensated", None)}
    # fbc beats computed torque alone on both joints
    unc = next(r for r in ok if r["scheme"] == "uncompensated")
    for r in ok:
        if r["scheme"] == "fbc":
            assert r["Ep1"] < unc["Ep1"] and r["Ep2"] < unc["Ep2"]
    # each worker process builds a scheme's closed loop once, however many runs it does
    built = Counter((r["worker"], r["scheme"]) for r in rows.values() if r["loop_built"])
    used = {(r["worker"], r["scheme"]) for r in rows.values()}
    assert set(built) == used and set(built.values()) == {1}
    return rows


def test_local_cluster_two_workers_failures_recorded(tmp_path):
    sw = load_sweep(write_small(tmp_path, "batch = 1\n" + FAILING))
    assert len(sw.runs) == 8            # 6 fbc + 2 references (max_steps changes the reference too)
    res = S.run_sweep(sw, tmp_path / "out", workers=2, progress=False)
    assert (res.total, res.skipped, res.computed, res.lost) == (8, 0, 8, 0)
    rows = _check_failing_sweep(sw, res.table)
    assert len({r["worker"] for r in rows.values()}) == 2
    assert len(list((tmp_path / "out" / "parts").glob("part-*.parquet"))) == 8
    evals = evaluate(sw, rows)
    feasible = [e for e in evals if e["feasible"]]
    assert {(e["epsilon"], e["max_steps"]) for e in feasible} <= {(5.0, 100000.0), (20.0, 100000.0)}
    assert all("not ok" in e["violations"] for e in evals if e["max_steps"] == 20 or e["epsilon"] == 0.01)
    # the report files
    write_tables(sw, rows, evals, tmp_path / "out")
    plot_tradeoff(sw, rows, evals, tmp_path / "out" / "tradeoff.png")
    assert pq.read_table(tmp_path / "out" / "results.parquet").num_rows == 8
    assert (tmp_path / "out" / "tradeoff.png").read_bytes()[:4] == b"\x89PNG"
    best = best_point(evals)
    if feasible:
        from armgen.derive.study import load_study
        path = write_best_study(sw, best, tmp_path / "elsewhere" / "best.toml")
        st = load_study(path)
        assert st.epsilon == best["epsilon"] and st.plant.name == "two_link_paper"


@pytest.fixture
def dask_cluster(tmp_path):
    """A ``dask scheduler`` and two ``dask worker`` processes (``python -m distributed.cli.dask_*``) on 127.0.0.1
    (random ports), stopped afterwards."""
    sched_file = tmp_path / "scheduler.json"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    logs = open(tmp_path / "cluster.log", "w")
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sched_file)],
                              stdout=logs, stderr=subprocess.STDOUT, env=env)]
    try:
        for _ in range(600):
            if sched_file.exists() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "1",
                                           "--host", "127.0.0.1", "--no-dashboard"],
                                          stdout=logs, stderr=subprocess.STDOUT, env=env))
        from distributed import Client
        with Client(address, timeout=30) as c:
            c.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        logs.close()


def test_separate_scheduler_and_workers(tmp_path, dask_cluster):
    assert dask_cluster.startswith("tcp://127.0.0.1:")
    sw = load_sweep(write_small(tmp_path, FAILING))
    res = S.run_sweep(sw, tmp_path / "out", scheduler=dask_cluster, progress=False)
    assert (res.computed, res.lost) == (8, 0)
    rows = _check_failing_sweep(sw, res.table)
    assert len({r["worker"] for r in rows.values()}) == 2
    assert all(r["worker"].split(":")[1] != str(os.getpid()) for r in rows.values())


RESUME = """
schemes = ["fbc"]
batch = 1
grid = [ { name = "epsilon", grid = "log", from = 5, to = 50, count = 6 }, { name = "L", values = [1e4, 1e5, 1e6] } ]
"""


def test_resume_after_kill_loses_and_recomputes_nothing(tmp_path):
    path = write_small(tmp_path, RESUME)
    sw = load_sweep(path)
    total = len(sw.runs)
    assert total == 19
    out = tmp_path / "out"
    parts = out / "parts"
    cmd = [sys.executable, "-m", "armgen.runtime.cli", "sweep", str(path), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        for _ in range(1800):
            if list(parts.glob("part-*.parquet")) or proc.poll() is not None:
                break
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)     # the CLI and its LocalCluster's processes
        proc.wait(timeout=30)
    first = {f.name: f.read_bytes() for f in parts.glob("part-*.parquet")}
    assert 0 < len(first) < total, "the sweep must be killed midway"
    assert not list(out.glob("results.*"))        # it never got to the report
    done_before = S.rows_by_id(sw, S.read_parts(out))
    assert len(done_before) == len(first)

    rerun = subprocess.run(cmd + ["--quiet"], capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{total} runs: {len(first)} already done, {total - len(first)} computed now" in rerun.stdout
    for name, data in first.items():               # finished parts are kept untouched
        assert (parts / name).read_bytes() == data
    table = S.read_parts(out)
    ids = table.column("run_id").to_pylist()
    assert len(ids) == len(set(ids)) == total       # none lost, none computed twice
    rows = S.rows_by_id(sw, table)
    for rid, r in done_before.items():
        assert rows[rid]["finished_at"] == r["finished_at"]
    assert all(r["status"] == "ok" for r in rows.values())
    assert pq.read_table(out / "results.parquet").num_rows == total
    assert "best point meeting the constraints" in rerun.stdout

"""Parameter sweeps on Dask distributed: ``armgen sweep SWEEP.toml`` (docs/conventions.md §6: "explore it with a sweep").

What runs a sweep: the worker side (:func:`run_one`, :func:`run_batch`), the result part files and the
driver (:func:`run_sweep`). The sweep file schema and the enumeration of points and runs are in
:mod:`armgen.runtime.sweep.file`; a point's parameter vector in :mod:`armgen.runtime.sweep.params`;
evaluation and reports in :mod:`armgen.runtime.sweep.report`; the best point as a study file in
:mod:`armgen.runtime.sweep.study_writer`.

One closed loop serves a whole sweep: each worker process builds a scheme's closed loop once
(:func:`loop_functions`, cached per process) and then only changes ``p``.

Output folder (``--out``): ``parts/part-*.parquet`` (one per finished batch, written atomically;
a rerun skips every run id found there), ``sweep.json`` (the resolved sweep, seed included),
``results.parquet`` and ``results.csv`` (one row per run: axis values, status, error and t_fail
(s) of failed runs, E_p (rad²), E_v ((rad/s)²), peak/RMS/total variation of τ (N m) per joint, wall
time and CPU time (s) of the simulation), ``points.csv`` (per point: feasible, violated constraints, objective),
``tradeoff.png`` (worst-joint E_p against worst-joint peak |τ|, Pareto front marked) and ``best_study.toml`` (the best
feasible point as a study file for ``armgen table1 --study``), ``manifest.json`` (the sha256 of each of these files:
the folder is the sweep's own, :mod:`armgen.runtime.sweep.folder`).
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import os
import signal
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from armgen.derive.errors import ArmgenError, InputError, IntegrationError, shown
from armgen.derive.files import DATA_LIMIT, read_bounded
from armgen.derive.study import Study

from armgen.runtime.interrupts import ignoring
from armgen.runtime.progress import ProgressLine
from armgen.runtime.sweep.file import Run, Sweep
from armgen.runtime.sweep.params import point_initial_state, point_parameters, point_study, sensing_key

# ----------------------------------------------------------------------------------------------
# worker side

_LOOPS: dict[tuple, object] = {}   # (fingerprint, scheme[, H, max_steps]) -> closed loop (cl, rhs, out) or sampled loop



def loop_functions(study: Study, fingerprint: str, scheme: str) -> tuple:
    """The closed loop of ``scheme`` and the rhs/out Functions to integrate, built once per worker process.

    Returns ``(cl, rhs, out, built)`` with ``built`` true when this call built it. This is the one place
    that chooses between in-memory MX Functions and compiled ones (``runtime/compiled.py``).
    """
    key = (fingerprint, scheme)
    if key in _LOOPS:
        return (*_LOOPS[key], False)
    from armgen.runtime.study_run import loop_functions as compiled_loop  # generated C, cached build (runtime/compiled.py)
    cl, rhs, out = compiled_loop(study, scheme, compiled=True, quiet=True)
    _LOOPS[key] = (cl, rhs, out)
    return cl, rhs, out, True


def sampled_loop(study: Study, fingerprint: str, scheme: str, sample_time: float, max_steps: int,
                 sensing: tuple = ()) -> tuple:
    """The sampled loop (:class:`armgen.runtime.sampled.loop.SampledLoop`, the CasADi law) of ``scheme`` at
    ``sample_time`` s with the study's plant integrator, built once per worker process; returns ``(loop, built)``.
    ``study`` is the point's (:func:`armgen.runtime.sweep.params.point_study`) and ``sensing`` its measurement axes
    (:func:`armgen.runtime.sweep.params.sensing_key`): one loop per measurement model."""
    key = (fingerprint, scheme, float(sample_time), max_steps, sensing)
    if key in _LOOPS:
        return _LOOPS[key], False
    from armgen.runtime.sampled.loop import SampledLoop
    from armgen.runtime.sampled.sampling import SamplingChoice
    _LOOPS[key] = SampledLoop(study, scheme, SamplingChoice(float(sample_time), integrator=study.sampling.integrator),
                              max_steps=max_steps, quiet=True)
    return _LOOPS[key], True


def _sampled_metrics(study: Study, settings: dict, loop, values: dict, p) -> tuple[dict, int]:
    """A sampled run's metrics (every controller sample over the sweep's window) and its sample count; raises
    IntegrationError when the loop diverges. The point's safeguards go to the CasADi law's coefficients; with the
    study's precision float the point runs its own exported C (its design and safeguards compiled in; built
    through the cache)."""
    from armgen.derive.study import SAFEGUARDS

    from armgen.runtime.sampled.loop import SampledLoop, integrate_sampled
    from armgen.runtime.sweep.params import design_of
    d = design_of(study, values)
    safeguards = {k: d[k] for k in SAFEGUARDS}
    if study.sampling.precision == "float":
        from armgen.runtime.sampled.law import exported_law
        point = study.with_design(Q=d["Q"], R=d["R"], epsilon=d["epsilon"], epsilon_tanh=d["epsilon_tanh"],
                                  lam=d["lam"], L=d["L"], Kp=d["Kp"], Kv=d["Kv"],
                                  **safeguards)
        loop = SampledLoop(study, loop.scheme, loop.sampling, max_steps=loop.max_steps,
                           law=exported_law(point, loop.scheme, "float", loop.sample_time))
    res = integrate_sampled(study, loop, horizon=settings["horizon"], p=p, window=tuple(settings["window"]),
                            safeguards=safeguards, x0=point_initial_state(study, loop, values))
    if res.error is not None:
        raise IntegrationError(res.error, t_fail=res.t_fail)
    return res.metrics.as_dict(), len(res.samples.t)


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_one(study: Study, settings: dict, run: Run) -> dict:
    """Simulate one run, continuous or sampled (a ``sample_time`` axis, or the study's ``[sampling]``), and return
    its result row (never raises for a failing run)."""
    n = study.n
    values = dict(run.values)
    H = values.get("sample_time", settings.get("sample_time"))
    max_steps = int(values.get("max_steps", settings["max_steps"]))
    study = point_study(study, values)   # the point's measurement model (sampled sweeps only)
    t0 = time.perf_counter()
    if H is None:
        loop, rhs, out, built = loop_functions(study, settings["fingerprint"], run.scheme)
    else:
        loop, built = sampled_loop(study, settings["fingerprint"], run.scheme, H, max_steps, sensing_key(values))
    t_build = time.perf_counter() - t0
    row = {"run_id": run.run_id, "point": run.point, "scheme": run.scheme, "role": run.role,
           "reference_id": run.reference_id, "status": "ok", "error": None, "t_fail": math.nan,
           "worker": _worker_name(), "loop_built": built, "build_time": t_build, "steps": 0}
    for k, v in values.items():
        row[k] = v
    nan = [math.nan] * n
    metrics = {"Ep": nan, "Ev": nan, "peak_tau": nan, "rms_tau": nan, "tv_tau": nan}
    t1, c1 = time.perf_counter(), time.process_time()
    try:
        p = point_parameters(study, loop, values)   # a closed loop and a sampled loop share the layout of p
        if H is not None:
            metrics, row["steps"] = _sampled_metrics(study, settings, loop, values, p)
        else:
            from armgen.runtime.metrics import compute_metrics
            from armgen.runtime.simulate import simulate
            tr = simulate(loop, settings["horizon"], study.dt, rhs=rhs, out=out, p=p, rtol=study.rtol,
                          atol=study.atol, max_steps=max_steps, x0=point_initial_state(study, loop, values))
            metrics = compute_metrics(tr, tuple(settings["window"]), study.dt).as_dict()
            row["steps"] = int(tr.stats.get("steps", 0))
    except InputError as exc:
        row.update(status="rejected", error=str(exc))
    except IntegrationError as exc:
        row.update(status="failed", error=str(exc), t_fail=float(exc.t_fail))
    except Exception as exc:  # noqa: BLE001 - a point's failure must not stop the sweep
        row.update(status="error", error=f"{type(exc).__name__}: {exc}")
    row["wall_time"] = time.perf_counter() - t1
    row["cpu_time"] = time.process_time() - c1
    row["finished_at"] = time.time()
    for key, vals in metrics.items():
        for j in range(n):
            row[f"{key}{j + 1}"] = float(vals[j])
    return row


def run_batch(study: Study, settings: dict, runs: list[Run]) -> list[dict]:
    """Run a batch on a worker (Dask task): one row per run."""
    return [run_one(study, settings, r) for r in runs]



# ----------------------------------------------------------------------------------------------
# result parts


def row_schema(sw: Sweep):
    """The Arrow schema of the results table."""
    import pyarrow as pa
    n = sw.study.n
    fields = [("run_id", pa.string()), ("point", pa.int64()), ("scheme", pa.string()), ("role", pa.string()),
              ("reference_id", pa.string()), ("status", pa.string()), ("error", pa.string()),
              ("t_fail", pa.float64())]
    fields += [(c, pa.float64()) for c in sw.columns]
    fields += [(f"{m}{j + 1}", pa.float64()) for m in ("Ep", "Ev", "peak_tau", "rms_tau", "tv_tau") for j in range(n)]
    fields += [("wall_time", pa.float64()), ("cpu_time", pa.float64()), ("build_time", pa.float64()), ("steps", pa.int64()),
               ("worker", pa.string()), ("loop_built", pa.bool_()), ("finished_at", pa.float64())]
    return pa.schema(fields)


def write_parquet(path: Path, rows: list[dict], schema):
    """Write ``rows`` (the schema's columns, missing ones null) as a parquet file atomically (temp file +
    os.replace); returns the pyarrow Table."""
    import pyarrow.parquet as pq

    from armgen.runtime.results import atomic_path
    table = rows_table(rows, schema)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return table


def rows_table(rows: list[dict], schema):
    """``rows`` as a pyarrow Table of ``schema`` (missing columns null)."""
    import pyarrow as pa
    return pa.Table.from_pylist([{f.name: r.get(f.name) for f in schema} for r in rows], schema=schema)


def write_part(out_dir: Path, rows: list[dict], schema) -> Path:
    """Write one part file atomically: ``parts/part-<hash of the run ids>.parquet``."""
    h = hashlib.sha256("".join(sorted(r["run_id"] for r in rows)).encode()).hexdigest()[:16]
    path = Path(out_dir) / "parts" / f"part-{h}.parquet"
    write_parquet(path, rows, schema)
    return path


def read_parts(out_dir: Path, schema=None):
    """Every row of the finished part files (a pyarrow Table, or None when there are none)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    files = sorted((Path(out_dir) / "parts").glob("part-*.parquet"))
    tables = []
    for f in files:
        try:
            t = pq.read_table(pa.BufferReader(read_bounded(f, DATA_LIMIT, "sweep part file")))
        except (OSError, InputError, pa.ArrowInvalid) as exc:  # written atomically: only foreign files land here
            logging.getLogger("armgen").warning("ignoring unreadable part file %s: %s", f, exc)
            continue
        if schema is not None:
            t = t.select([c for c in schema.names if c in t.column_names])
        tables.append(t)
    if not tables:
        return None
    return pa.concat_tables(tables, promote_options="permissive")


def rows_by_id(sw: Sweep, table) -> dict[str, dict]:
    """The finished rows of this sweep's runs, by run id (rows of other sweeps' parts are ignored)."""
    ids = {r.run_id for r in sw.runs}
    out = {}
    if table is None:
        return out
    for row in table.to_pylist():
        if row["run_id"] in ids:
            out[row["run_id"]] = row
    return out



# ----------------------------------------------------------------------------------------------
# driver


class Progress:
    """A one-line progress bar on stderr: runs done, failures, elapsed and estimated remaining time."""

    def __init__(self, total: int, done: int = 0, enabled: bool = True, stream=None):
        self.total, self.done, self.failed, self.new = total, done, 0, 0
        self.enabled = enabled
        self.start = time.perf_counter()
        self.line = ProgressLine(enabled, stream, every=2.0)   # in a log: a line every 2 s at most, and the last

    def update(self, finished: int, failed: int) -> None:
        self.done += finished
        self.new += finished
        self.failed += failed
        if not self.enabled:
            return
        el = time.perf_counter() - self.start
        frac = self.done / self.total if self.total else 1.0
        width = 30
        bar = "#" * int(round(frac * width)) + "-" * (width - int(round(frac * width)))
        left = self.total - self.done
        eta = f", ~{el / self.new * left:.0f} s left" if self.new and left else ""
        line = f"sweep [{bar}] {self.done}/{self.total} runs, {self.failed} failed, {el:.0f} s{eta}"
        self.line.show(line, always=self.done >= self.total)

    def close(self) -> None:
        self.line.close()


def _client(scheduler: str | None, workers: int | None, timeout: float):
    """(client, cluster): a Client on ``scheduler``, or on an embedded LocalCluster of ``workers``
    single-threaded worker processes (default: one per core)."""
    from distributed import Client
    if scheduler:
        try:
            client = Client(scheduler, timeout=timeout)
        except (OSError, TimeoutError, ValueError, TypeError, ImportError) as exc:
            raise InputError(f"cannot reach the Dask scheduler at {shown(scheduler)} within {timeout:g} s ({exc})",
                             field="scheduler") from None
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError) as exc:
            client.close()
            raise ArmgenError(f"the Dask scheduler at {scheduler} has no workers (waited {timeout:g} s, --timeout): "
                              f"start some with 'python -m distributed.cli.dask_worker {scheduler}' ({exc or 'timeout'})"
                              ) from None
        return client, None
    cluster = local_cluster(workers or os.cpu_count() or 1)
    return Client(cluster), cluster


def _quiet_dask() -> None:
    """Silence Dask's own loggers (its scheduler logs closed connections as CRITICAL with tracebacks while an
    interrupted sweep closes its cluster: the user already knows, from one line)."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def local_cluster(workers: int):
    """An embedded Dask LocalCluster of ``workers`` single-threaded worker processes.

    The workers start without the ``MALLOC_TRIM_THRESHOLD_=65536`` that Dask's nanny puts in their
    environment (with it glibc gives up its dynamic mmap threshold, and the long fbc runs slow down by about a
    tenth) and without Dask's statistical profiler (a few per cent of a worker's time).
    Workers you start yourself keep Dask's settings."""
    import logging

    import dask
    from distributed import LocalCluster
    env = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ", {}).items()
           if k != "MALLOC_TRIM_THRESHOLD_"}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": env, "distributed.worker.profile.enabled": False}), \
            _workers_ignore_ctrl_c():
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                            silence_logs=logging.ERROR)


@contextlib.contextmanager
def _workers_ignore_ctrl_c():
    """Start worker processes with SIGINT ignored (an ignored signal stays ignored across exec, and Python
    keeps it so; a blocked one does not stay blocked): Ctrl-C in a terminal reaches the whole process
    group, and every worker would print a KeyboardInterrupt traceback; this process alone handles it and
    closes the cluster. The price: a Ctrl-C during the cluster's start (a second or two) is ignored."""
    with ignoring(signal.SIGINT):
        yield


@dataclass
class SweepOutcome:
    """What a sweep run did: runs in the definition, already done, computed now, lost (worker died)."""

    total: int
    skipped: int
    computed: int
    lost: int
    table: object   # pyarrow Table of every finished run of this sweep


def settings_of(sw: Sweep) -> dict:
    """What a worker needs beside the study."""
    return {"fingerprint": sw.fingerprint, "horizon": sw.horizon, "window": list(sw.window),
            "max_steps": sw.max_steps, "sample_time": sw.study.sampling.sample_time}


def pending_runs(sw: Sweep, out_dir: Path) -> tuple[list[Run], set[str]]:
    """Runs without a row in the part files, and the ids of those done."""
    t = read_parts(out_dir)
    done = set(t.column("run_id").to_pylist()) if t is not None else set()
    return [r for r in sw.runs if r.run_id not in done], done


def run_sweep(sw: Sweep, out_dir: Path, *, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True, timeout: float = 10.0) -> SweepOutcome:
    """Run every pending run of the sweep on Dask, writing one part file per finished batch into
    ``out_dir/parts/`` (``armgen.sweep`` claims the folder first: :mod:`armgen.runtime.sweep.folder`)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    todo, done = pending_runs(sw, out_dir)
    schema = row_schema(sw)
    bar = Progress(len(sw.runs), len(sw.runs) - len(todo), enabled=progress)
    if progress and done:
        print(f"armgen sweep: resuming, {len(sw.runs) - len(todo)} of {len(sw.runs)} runs already done",
              file=sys.stderr, flush=True)
    computed = lost = 0
    if todo:
        from distributed import as_completed
        client, cluster = _client(scheduler, workers, timeout)
        try:
            settings = settings_of(sw)
            # reference (ctc) runs first; then in definition order
            todo.sort(key=lambda r: (r.role != "reference",))
            batches = [todo[i:i + sw.batch] for i in range(0, len(todo), sw.batch)]
            study_f = client.scatter(sw.study, broadcast=True)
            futs = [client.submit(run_batch, study_f, settings, b, pure=False) for b in batches]
            for fut in as_completed(futs):
                try:
                    rows = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. a worker died: report, rerun retries
                    lost += 1
                    logging.getLogger("armgen").warning("sweep: a batch was lost (%s: %s); rerun to retry it",
                                                        type(exc).__name__, exc)
                    continue
                write_part(out_dir, rows, schema)
                computed += len(rows)
                bar.update(len(rows), sum(r["status"] != "ok" for r in rows))
                fut.release()
        except BaseException:  # Ctrl-C: the cluster shuts down under running tasks; its complaints are noise
            _quiet_dask()
            raise
        finally:
            bar.close()
            client.close()
            if cluster is not None:
                cluster.close()
    table = read_parts(out_dir, schema)
    return SweepOutcome(len(sw.runs), len(sw.runs) - len(todo), computed, lost, table)


def manifest(sw: Sweep) -> dict:
    """The resolved sweep (for ``sweep.json``): enough to see what was run, seed included."""
    return {"source": sw.source, "study": sw.study.source, "fingerprint": sw.fingerprint,
            "schemes": list(sw.schemes), "reference": sw.reference, "horizon": sw.horizon,
            "window": list(sw.window), "max_steps": sw.max_steps, "batch": sw.batch,
            "sample_time": sw.study.sampling.sample_time, "precision": sw.study.sampling.precision,
            "grid": [{"name": a.name, "values": list(a.values)} for a in sw.grid],
            "random": ({"method": sw.random_method, "count": sw.random_count, "seed": sw.seed,
                        "axes": [{"name": a.name, "from": a.low, "to": a.high, "log": a.log} for a in sw.random_axes]}
                       if sw.random_axes else None),
            "constraints": sw.constraints, "objective": sw.objective,
            "points": len(sw.points), "runs": len(sw.runs)}

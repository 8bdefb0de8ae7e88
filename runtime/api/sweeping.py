"""Running a sweep and reporting it (``armgen.sweep`` and ``armgen sweep``): the runs on Dask
(:mod:`armgen.runtime.sweep.run`), then per point the constraints met and the objective, the tables, the trade-off
figure and the best point as a study file (:mod:`armgen.runtime.sweep.report`, :mod:`armgen.runtime.sweep.study_writer`).

The sweep file's schema is documented in :mod:`armgen.runtime.sweep.file`. An interrupted sweep resumes where it
stopped: results are appended to ``OUT/parts/`` as each batch finishes.
"""

from __future__ import annotations

import logging
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from armgen.derive.errors import ArmgenError, InputError, shown

#: the embedded LocalCluster starts at most this many worker processes per CPU (each runs one
#: single-threaded simulation: more than one per core only adds memory and start-up time)
MAX_WORKERS_PER_CPU = 4
MAX_TIMEOUT = 3600.0  # s
#: a Dask scheduler address armgen can reach: tcp:// or tls:// HOST:PORT (or HOST:PORT, meaning tcp)
_ADDRESS = re.compile(r"^(?:(tcp|tls)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$")
_log = logging.getLogger("armgen")


def max_workers() -> int:
    """The largest ``workers`` the embedded LocalCluster accepts: 4 per CPU of this machine."""
    return MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)


def check_options(scheduler: str | None, workers: int | None, timeout: float) -> None:
    """``workers``, ``scheduler`` and ``timeout`` (s), before anything starts (:class:`InputError` naming them)."""
    try:
        finite = (isinstance(timeout, (int, float)) and not isinstance(timeout, bool)
                  and math.isfinite(float(timeout)))   # a string is no number of seconds (float() reads "1_0")
    except (TypeError, ValueError, OverflowError):
        finite = False
    if not (finite and 0 < float(timeout) <= MAX_TIMEOUT):
        raise InputError(f"must be a number of seconds in (0, {MAX_TIMEOUT:g}] (got {shown(timeout)})",
                         field="timeout")
    if workers is not None and scheduler:
        raise InputError("workers applies to the embedded cluster only; omit it with a scheduler", field="workers")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= max_workers()):
        raise InputError(f"must be an integer from 1 to {max_workers()} ({MAX_WORKERS_PER_CPU} per CPU of this "
                         f"machine; got {workers})", field="workers")
    if scheduler is not None:
        m = _ADDRESS.match(str(scheduler))
        if not m or not 0 < int(m.group(3)) < 65536:
            raise InputError(f"must be a Dask scheduler address tcp://HOST:PORT or tls://HOST:PORT (got "
                             f"{shown(scheduler)})", field="scheduler")


@dataclass
class SweepReport:
    """What a sweep computed and concluded.

    Attributes:
        out: the output folder (results.parquet/.csv, points.csv, tradeoff.png, best_study.toml).
        total, skipped, computed, lost: runs in the sweep, already done before, computed now, batches lost (a
            rerun retries them).
        best: the best point meeting the constraints (its evaluation: point index, objective, metrics), or None.
        best_study: the study file of the best point, when it could be written.
        evaluations: every point's evaluation (constraints met or violated, objective).
    """

    out: Path
    total: int
    skipped: int
    computed: int
    lost: int
    best: dict | None
    best_study: Path | None
    evaluations: list[dict] = field(repr=False)
    text: str = field(repr=False, default="")

    def summary(self) -> str:
        """What ``armgen sweep`` prints: counts, per-scheme summary, the best (or closest) point, files."""
        return self.text


def sweep(sweep: str | Path, out: str | Path = "armgen-sweep", *, scheduler: str | None = None,
          workers: int | None = None, timeout: float = 10.0, progress: bool = False, force: bool = False) -> SweepReport:
    """Run a sweep file (a path or a shipped sweep's name, e.g. ``"paper_design"``) on Dask and report it.

    Parameters
    ----------
    sweep : str or Path
        The sweep file (schema: :mod:`armgen.runtime.sweep.file`) or a shipped sweep's name.
    out : str or Path
        Output folder, the sweep's own (:mod:`armgen.runtime.sweep.folder`: a manifest of its files; the user's
        files in the way and another sweep's folder are refused by name before any run starts); rerun with the
        same folder, an interrupted sweep resumes where it stopped.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``); default an embedded LocalCluster.
    workers : int, optional
        Worker processes of the embedded LocalCluster (default one per core; at most 4 per core).
    timeout : float
        Seconds to wait for the scheduler, then for its first worker (in (0, 3600]).
    progress : bool
        A progress bar on stderr.
    force : bool
        Overwrite the user's files (or another sweep's report) among the sweep's files; never deletes ``parts/``.

    Raises :class:`InputError` for bad arguments, a bad sweep file or a folder that is not this sweep's (before
    anything starts).
    """
    from armgen.derive.codegen.outpaths import check_out_folder

    from armgen.runtime.sweep import folder as sweep_folder
    from armgen.runtime.sweep.study_writer import best_study_texts
    from armgen.runtime.sweep.run import rows_by_id, run_sweep
    from armgen.runtime.sweep.file import load_sweep
    from armgen.runtime.sweep.report import best_point, evaluate, format_point, summary, table_files, tradeoff_png
    if not isinstance(sweep, (str, Path)):
        raise InputError(f"must be a sweep file or a shipped sweep's name (got {shown(sweep)})", field="sweep")
    check_options(scheduler, workers, timeout)
    check_out_folder(out, option="out", names=[*sweep_folder.FILES, "manifest.json"])  # before loading the sweep
    sw = load_sweep(sweep)
    claim = sweep_folder.claim(out, sw, force=bool(force))
    out = claim.folder
    res = run_sweep(sw, out, scheduler=scheduler, workers=workers, progress=progress, timeout=float(timeout))
    rows = rows_by_id(sw, res.table)
    evals = evaluate(sw, rows)
    files = table_files(sw, rows, evals)
    files["tradeoff.png"] = tradeoff_png(sw, rows, evals)
    lines = [f"{res.total} runs: {res.skipped} already done, {res.computed} computed now"
             + (f", {res.lost} batches lost" if res.lost else ""), summary(sw, rows, evals)]
    best, path = best_point(evals), None
    if best is None:
        lines.append("no point meets the constraints; see points.csv for what each violates")
        near = [e for e in evals if e["complete"] and e["violations"] and not e["violations"].startswith("not ok")]
        if near:
            e = min(near, key=lambda e: (e["violations"].count(";"), e["objective"]))
            lines += ["closest (fewest violations):", format_point(sw, rows, evals, e["point"]),
                      f"  violates: {e['violations']}"]
    else:
        lines += ["best point meeting the constraints:", format_point(sw, rows, evals, best["point"])]
        try:
            texts = best_study_texts(sw, best, out / "best_study.toml")
            files.update({name: text.encode("utf-8") for name, text in texts.items()})
            path = out / "best_study.toml"
        except (InputError, ArmgenError) as exc:
            _log.warning("could not write the best study: %s", exc)
    written = sweep_folder.write_report(claim, sw, files)
    if path is not None:
        lines.append(f"wrote {path} (armgen table1 --study {path})")
    lines.append(f"wrote {out}/results.parquet, results.csv, points.csv, tradeoff.png")
    if written.overwritten:
        lines.append(f"overwrote your files (--force): {', '.join(written.overwritten)}")
    if written.removed:
        lines.append(f"removed armgen's files of the previous report (unchanged since): {', '.join(written.removed)}")
    return SweepReport(out, res.total, res.skipped, res.computed, res.lost, best, path, evals, "\n".join(lines))

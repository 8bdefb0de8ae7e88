"""Running a study's schemes: the run driver (the loop of each scheme, compiled or interpreted, continuous or
sampled; the runs, one after the other or in threads; each scheme's files written as soon as it finishes).

What a run writes into its output folder (:func:`armgen.runtime.results.write_scheme_files`), each file atomically:
``<scheme>.csv`` (trajectory) and ``<scheme>.png`` (figure); a scheme whose integration fails keeps its partial CSV
and figure under their own names (``<scheme>.partial.csv``, ``.partial.png``: a good earlier result is never
replaced) and the others still run. Table 1 (its text, its settings, the paper's values) is
:mod:`armgen.runtime.api.table1`'s.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import numpy as np

from armgen.derive.study import ADAPTIVE, Study

from armgen.runtime.figure_process import run_figures
from armgen.runtime.loops import ContinuousLoop, SchemeResult, horizon_window, last_period  # noqa: F401
from armgen.runtime.results import write_scheme_files
from armgen.runtime.sampled.sampling import SamplingChoice
from armgen.runtime.simulate import reached_line


def loop_functions(study: Study, scheme: str, *, compiled: bool = True, quiet: bool = False,
                   sampling: SamplingChoice | None = None):
    """The loop of ``scheme`` to run. Continuous (``sampling`` None or continuous): the closed loop with the
    right-hand side and output Functions to integrate, compiled from generated C (cached build; on a warm cache
    found by the loop's inputs without deriving it, :mod:`armgen.runtime.loop_cache`) when ``compiled``, else
    the in-memory MX Functions. Sampled: a :class:`armgen.runtime.sampled.loop.SampledLoop`."""
    if sampling is not None and not sampling.continuous:
        from armgen.runtime.sampled.loop import SampledLoop
        # every build in this thread, before any run starts
        return SampledLoop(study, scheme, sampling, compiled=compiled, quiet=quiet).prepare()
    guards = [k for k, v in study.safeguards.items() if v is not None]
    if guards and scheme in ADAPTIVE:
        logging.getLogger("armgen").warning("%s: the study's safeguards (%s) act on the sampled law only; this "
                                            "continuous run is the plain law", scheme, ", ".join(guards))
    if compiled:
        from armgen.runtime import loop_cache
        hit = loop_cache.lookup(study, scheme, verbose=not quiet)
        if hit is not None:
            return hit
    from armgen.derive.control.closed_loop import build_closed_loop  # SymPy and CasADi graphs: only when needed
    if not compiled:
        cl = build_closed_loop(study, scheme)
        return ContinuousLoop(cl, cl.cvodes_rhs, cl.out)
    from armgen.runtime import loop_cache
    from armgen.runtime.compiled import compile_closed_loop  # generated C, built once per content hash
    from armgen.runtime.kernel_library import KernelProvider
    kernels = KernelProvider(verbose=not quiet)   # the robots' dynamics: compiled once per robot, linked in
    cl = build_closed_loop(study, scheme, kernels=kernels)
    fns, lib = compile_closed_loop(cl, verbose=not quiet, link=kernels.objects)
    loop_cache.store(study, scheme, cl, lib)
    return ContinuousLoop(cl, fns["rhs"], fns["out"])


def integrate_scheme(study: Study, scheme: str, loop, *, horizon: float | None = None,
                     progress: bool = False, p: np.ndarray | None = None) -> SchemeResult:
    """Run ``loop`` (from :func:`loop_functions`, any :class:`armgen.runtime.loops.Loop`) of ``scheme`` over the
    study's horizon (or ``horizon`` s) and compute its metrics; writes no file."""
    return loop.run(study, horizon=horizon, progress=progress, p=p)


def run_scheme(study: Study, scheme: str, *, horizon: float | None = None, compiled: bool = True,
               progress: bool = False, out_dir: Path | None = None, p: np.ndarray | None = None,
               quiet: bool = False, sampling: SamplingChoice | None = None) -> SchemeResult:
    """Simulate one scheme over the study's horizon (or ``horizon`` s), continuous or sampled (``sampling``,
    from :func:`armgen.runtime.sampled.sampling.sampling_choice`), compute metrics over the window (the last period of
    the horizon when ``horizon`` is given), and write its CSV and figure."""
    with run_figures(out_dir, study.n, sampling is not None and not sampling.continuous, [scheme]) as painter:
        loop = loop_functions(study, scheme, compiled=compiled, quiet=quiet, sampling=sampling)
        res = integrate_scheme(study, scheme, loop, horizon=horizon, progress=progress, p=p)
        if out_dir is not None:
            write_scheme_files(res, out_dir, painter, **figure_window(study, horizon))
    return res


def run_schemes(study: Study, schemes: list[str], *, horizon: float | None = None, compiled: bool = True,
                out_dir: Path | None = None, quiet: bool = False, jobs: int = 1,
                sampling: SamplingChoice | None = None, compare: bool = False) -> dict[str, SchemeResult]:
    """Run ``schemes`` like :func:`run_scheme`, ``jobs`` integrations at a time.

    The closed loops are built (and compiled) one after the other in this thread; with ``jobs`` > 1 the
    CVODES runs go to a pool of ``jobs`` threads (CasADi releases the GIL while it integrates; each run
    has its own integrator and memory, the schemes share only read-only Functions such as the robots'
    dynamics, which CasADi evaluates thread-safely); each scheme's CSV and figure are written here, in
    this thread (matplotlib is not thread-safe), as soon as its run ends; ``compare``: the caller draws their
    comparison next (the figure child builds its axes ahead, :func:`armgen.runtime.figure_process.draw_compare`).
    Returns the results in ``schemes`` order."""
    with run_figures(out_dir, study.n, sampling is not None and not sampling.continuous, schemes,
                     compare) as painter:
        return _run_schemes(study, schemes, horizon, compiled, out_dir, quiet, jobs, sampling, painter)


def _run_schemes(study, schemes, horizon, compiled, out_dir, quiet, jobs, sampling, painter):
    from concurrent.futures import ThreadPoolExecutor, as_completed
    loops = {}
    for i, scheme in enumerate(schemes, 1):
        if not quiet:
            log(f"[{i}/{len(schemes)}] {scheme}: closed loop")
        loops[scheme] = loop_functions(study, scheme, compiled=compiled, quiet=quiet, sampling=sampling)
    done: dict[str, SchemeResult] = {}

    def finished(res: SchemeResult) -> None:
        done[res.scheme] = res
        if not quiet:
            tr = res.samples if res.samples is not None else res.trajectory
            log(reached_line(res.scheme, tr.t[-1] if len(tr.t) else 0.0, horizon_window(study, horizon)[0],
                             tr.wall_time) + (f"  FAILED: {res.error}" if res.error else ""))
        if out_dir is not None:
            write_scheme_files(res, out_dir, painter, **figure_window(study, horizon))

    if jobs <= 1:  # in this thread: Ctrl-C stops CVODES at once
        for s in schemes:
            finished(integrate_scheme(study, s, loops[s], horizon=horizon))
        return {s: done[s] for s in schemes}
    pool = ThreadPoolExecutor(max_workers=jobs)
    errors = []
    try:
        futs = [pool.submit(integrate_scheme, study, s, loops[s], horizon=horizon) for s in schemes]
        for fut in as_completed(futs):
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - the other schemes' runs still finish and are written
                errors.append(exc)
                continue
            finished(res)
    except BaseException:  # Ctrl-C: drop the runs not started (a running one finishes in its thread)
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    if errors:
        raise errors[0]
    return {s: done[s] for s in schemes}


def figure_window(study: Study, horizon: float | None) -> dict:
    """The evaluation window a run's figure zooms on and whether it is the last period (keywords of
    :func:`armgen.runtime.results.write_scheme_files`)."""
    T, window = horizon_window(study, horizon)
    return {"window": window, "last_period": last_period(study, window, T)}


def log(msg: str) -> None:
    """Progress line on stderr."""
    print(msg, file=sys.stderr, flush=True)

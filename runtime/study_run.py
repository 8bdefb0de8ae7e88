"""Running a study's schemes: closed loops (compiled or interpreted), metrics, files, Table 1.

What a run writes into its output folder, each file atomically as soon as its scheme finishes:
``<scheme>.csv`` (trajectory), ``<scheme>.png`` (figure), and for Table 1 the JSON summary.
A scheme whose integration fails keeps its partial CSV and figure under their own names
(``<scheme>.partial.csv``, ``.partial.png``: a good earlier result is never replaced); the others still run.
"""

from __future__ import annotations

import contextlib
import logging
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from armgen.derive.control import registry
from armgen.derive.errors import IntegrationError
from armgen.derive.study import ADAPTIVE, Study

from armgen.runtime.metrics import Metrics, compute_metrics, ep_per_period
from armgen.runtime.results import write_trajectory_csv
from armgen.runtime.sampled.sampling import SamplingChoice
from armgen.runtime.simulate import Trajectory, reached_line, simulate

if TYPE_CHECKING:  # pragma: no cover
    from armgen.derive.control.closed_loop import ClosedLoop

    from armgen.runtime.loop_cache import CachedLoop
    from armgen.runtime.sampled.loop import SampledLoop

# The paper's Table 1: (E_p joint 1, E_v joint 1, E_p joint 2, E_v joint 2)
PAPER_TABLE1 = {
    "ffc": (0.00099324, 0.00034113, 0.0029166, 0.0008082),
    "fbc": (0.0029552, 0.0015551, 0.025762, 0.007903),
    "uncompensated": (0.024389, 0.009591, 0.30657, 0.11172),
}


@dataclass
class SchemeResult:
    """One scheme's run: trajectory on the output grid (possibly partial), metrics (None when it failed),
    error; for a sampled run also every controller sample (``samples``) and the sample time H (s)."""

    scheme: str
    trajectory: Trajectory
    metrics: Metrics | None
    ep_periods: np.ndarray
    error: str | None = None
    t_fail: float | None = None
    samples: Trajectory | None = None
    sample_time: float | None = None


def loop_functions(study: Study, scheme: str, *, compiled: bool = True, quiet: bool = False,
                   sampling: SamplingChoice | None = None):
    """The loop of ``scheme`` to run. Continuous (``sampling`` None or continuous): the closed loop with the
    right-hand side and output Functions to integrate, compiled from generated C (cached build; on a warm cache
    found by the loop's inputs without deriving it, :mod:`armgen.runtime.loop_cache`) when ``compiled``, else
    the in-memory MX Functions. Sampled: a :class:`armgen.runtime.sampled.loop.SampledLoop`."""
    if sampling is not None and not sampling.continuous:
        from armgen.runtime.sampled.loop import SampledLoop
        return SampledLoop(study, scheme, sampling.sample_time, precision=sampling.precision,
                           integrator=sampling.integrator, exported=sampling.exported, compiled=compiled,
                           quiet=quiet).prepare()  # every build in this thread, before any run starts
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
        return cl, cl.cvodes_rhs, cl.out
    from armgen.runtime import loop_cache
    from armgen.runtime.compiled import compile_closed_loop  # generated C, built once per content hash
    from armgen.runtime.kernel_library import KernelProvider
    kernels = KernelProvider(verbose=not quiet)   # the robots' dynamics: compiled once per robot, linked in
    cl = build_closed_loop(study, scheme, kernels=kernels)
    fns, lib = compile_closed_loop(cl, verbose=not quiet, link=kernels.objects)
    loop_cache.store(study, scheme, cl, lib)
    return cl, fns["rhs"], fns["out"]


def horizon_window(study: Study, horizon: float | None) -> tuple[float, tuple[float, float]]:
    """The horizon (s) and evaluation window (s): the study's, or ``horizon`` with its last period."""
    T = study.horizon if horizon is None else float(horizon)
    return T, (study.window if horizon is None else (max(0.0, T - study.period), T))


def integrate_scheme(study: Study, scheme: str, loop, *, horizon: float | None = None,
                     progress: bool = False, p: np.ndarray | None = None) -> SchemeResult:
    """Simulate ``loop`` (from :func:`loop_functions`) of ``scheme`` and compute its metrics; writes no file."""
    if not isinstance(loop, tuple):   # a SampledLoop (continuous loops are (closed loop, rhs, out))
        return integrate_sampled(study, loop, horizon=horizon, progress=progress, p=p)
    cl, rhs, out = loop
    T, window = horizon_window(study, horizon)
    try:
        tr = simulate(cl, T, study.dt, rhs=rhs, out=out, p=p, rtol=study.rtol, atol=study.atol,
                      progress=progress)
        return SchemeResult(scheme, tr, compute_metrics(tr, window, study.dt), ep_per_period(tr, study.period))
    except IntegrationError as exc:
        tr = exc.partial
        return SchemeResult(scheme, tr, None, ep_per_period(tr, study.period), f"CVODES failed: {tr.error}",
                            exc.t_fail)


def integrate_sampled(study: Study, loop: "SampledLoop", *, horizon: float | None = None, progress: bool = False,
                      p: np.ndarray | None = None, window: tuple[float, float] | None = None,
                      safeguards: dict | None = None, x0: np.ndarray | None = None) -> SchemeResult:
    """Run a sampled loop and compute its metrics over every controller sample (:mod:`armgen.runtime.sampled.loop`),
    over ``window`` (s; default the last period of the horizon). ``p``, ``safeguards`` and ``x0`` replace the
    study's (a sweep point; :func:`armgen.runtime.sampled.loop.run_sampled`)."""
    from armgen.runtime.sampled.loop import run_sampled, sampled_trajectories
    T, last_period = horizon_window(study, horizon)
    window = last_period if window is None else window
    run = run_sampled(loop, T, p=p, progress=progress, safeguards=safeguards, x0=x0)
    samples, grid = sampled_trajectories(loop, run, p)
    H = loop.sample_time
    metrics = None
    if run.error is None:
        metrics = compute_metrics(samples, window, H)
    return SchemeResult(loop.scheme, grid, metrics, ep_per_period(samples, study.period), run.error, run.t_fail,
                        samples, H)


def result_files(scheme: str, out_dir: Path, failed: bool) -> tuple[Path, Path]:
    """The CSV and figure of a run: ``<scheme>.csv``/``.png``, or for a failed run ``<scheme>.partial.csv``/
    ``.partial.png``, so that a failure never replaces a good earlier result."""
    stem = f"{scheme}.partial" if failed else scheme
    return Path(out_dir) / f"{stem}.csv", Path(out_dir) / f"{stem}.png"


def results_folder(out: str | Path, schemes) -> Path:
    """The results folder of ``schemes``, checked before anything is computed (an existing file, a read-only
    folder, an uncreatable path or a name too long: :class:`InputError` naming ``out``)."""
    from armgen.derive.codegen.outpaths import check_out_file, check_out_folder
    names = [p.name for s in schemes for failed in (False, True) for p in result_files(s, Path("."), failed)]
    names += ["table1.json", "table1.partial.json"]
    folder = check_out_folder(out, option="out", names=names)
    if folder.is_dir():  # a symbolic link, a device or a folder in a result's place: refused now, not after the run
        for name in names:
            check_out_file(folder / name, option="out")
    return folder


def write_scheme_files(res: SchemeResult, out_dir: Path, painter=None) -> tuple[Path, Path]:
    """Write the run's CSV and figure atomically (:func:`result_files`: a failed run's partial trajectory
    goes to ``<scheme>.partial.csv``/``.png``); returns their paths. A sampled run's figure draws every τ_k.
    With a ``painter`` (:class:`armgen.runtime.figure_process.Painter`) the figure is drawn by its child process
    and is written once the painter is closed."""
    csv, png = result_files(res.scheme, out_dir, res.error is not None)
    title = None if res.error is None else f"{res.scheme}: FAILED at t = {res.t_fail:.3f} s"
    write_trajectory_csv(res.trajectory, csv)  # first: a figure never exists without its data
    if painter is not None:
        painter.draw(res.trajectory, png, title, samples=res.samples)
    else:
        from armgen.runtime.figures import plot_trajectory  # matplotlib: ~0.5 s to import; not for sweep workers
        plot_trajectory(res.trajectory, png, title, samples=res.samples)
    return csv, png


@contextlib.contextmanager
def _figures(out_dir, study: Study, sampling: SamplingChoice | None, runs: int):
    """The figure child of ``runs`` runs that write figures, when the CLI asked for one (figure_process.USE), else
    None (figures drawn in this process). Started now, so it imports matplotlib and builds the figures' axes while
    this process integrates; closed at the end (its figures written, here if the child could not) — or, when the
    runs were interrupted (Ctrl-C, SIGTERM/SIGHUP: interrupts.Terminated), abandoned: exit at once; every CSV
    written stays, figures not yet drawn are not."""
    from armgen.runtime import figure_process
    painter = figure_process.painters(runs) if out_dir is not None and figure_process.USE else None
    if painter is None:
        yield None
        return
    try:
        for _ in range(runs):
            painter.prepare(study.n, sampling is not None and not sampling.continuous)
        yield painter
    except KeyboardInterrupt:
        painter.abandon()
        raise
    except BaseException:
        painter.close()
        raise
    painter.close()


def run_scheme(study: Study, scheme: str, *, horizon: float | None = None, compiled: bool = True,
               progress: bool = False, out_dir: Path | None = None, p: np.ndarray | None = None,
               quiet: bool = False, sampling: SamplingChoice | None = None) -> SchemeResult:
    """Simulate one scheme over the study's horizon (or ``horizon`` s), continuous or sampled (``sampling``,
    from :func:`armgen.runtime.sampled.sampling.sampling_choice`), compute metrics over the window (the last period of
    the horizon when ``horizon`` is given), and write its CSV and figure."""
    with _figures(out_dir, study, sampling, 1) as painter:
        loop = loop_functions(study, scheme, compiled=compiled, quiet=quiet, sampling=sampling)
        res = integrate_scheme(study, scheme, loop, horizon=horizon, progress=progress, p=p)
        if out_dir is not None:
            write_scheme_files(res, out_dir, painter)
    return res


def run_schemes(study: Study, schemes: list[str], *, horizon: float | None = None, compiled: bool = True,
                out_dir: Path | None = None, quiet: bool = False, jobs: int = 1,
                sampling: SamplingChoice | None = None) -> dict[str, SchemeResult]:
    """Run ``schemes`` like :func:`run_scheme`, ``jobs`` integrations at a time.

    The closed loops are built (and compiled) one after the other in this thread; with ``jobs`` > 1 the
    CVODES runs go to a pool of ``jobs`` threads (CasADi releases the GIL while it integrates; each run
    has its own integrator and memory, the schemes share only read-only Functions such as the robots'
    dynamics, which CasADi evaluates thread-safely); each scheme's CSV and figure are written here, in
    this thread (matplotlib is not thread-safe), as soon as its run ends. Returns the results in
    ``schemes`` order."""
    with _figures(out_dir, study, sampling, len(schemes)) as painter:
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
            write_scheme_files(res, out_dir, painter)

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


def settings_of(study: Study, horizon: float, window: tuple[float, float],
                sampling: SamplingChoice | None = None) -> dict:
    """Every value a run used, for the JSON summary (``sample_time`` null and precision double when continuous)."""
    sampling = sampling or SamplingChoice(None)
    return {**sampling.as_settings(),
        "study": study.name, "plant": study.plant.name, "model": study.model.name,
        "q0": list(map(float, study.q0)), "dq0": list(map(float, study.dq0)),
        "horizon": horizon, "dt": study.dt, "window": list(window), "period": study.period,
        "Kp": list(map(float, study.Kp)), "Kv": list(map(float, study.Kv)),
        "Q": list(map(float, np.diag(study.Q))), "R": list(map(float, np.diag(study.R))),
        "epsilon": study.epsilon, "epsilon_tanh": study.epsilon_tanh, "lambda": study.lam,
        "L": float(study.L[0]) if np.all(study.L == study.L[0]) else list(map(float, study.L)),
        "theta0": float(study.theta0[0]) if np.all(study.theta0 == study.theta0[0]) else list(map(float, study.theta0)),
        "fuzzy": {"inputs": list(study.fuzzy.inputs), "centres": list(study.fuzzy.centres),
                  "sigma": study.fuzzy.sigma, "rules": study.fuzzy.rules},
        "smoothing": [l.smoothing for l in study.plant.links],
        "rtol": study.rtol, "atol": study.atol,
        **study.safeguards,
        "measurement": measurement_settings(study) if not sampling.continuous else None,
    }


def measurement_settings(study: Study) -> dict | None:
    """The study's measurement model as the ``settings`` of table1.json (None when off)."""
    sm = study.sampling
    if not sm.measurement:
        return None
    return {"encoder_counts": sm.encoder_counts, "velocity": sm.velocity, "velocity_noise": sm.velocity_noise,
            "noise_seed": sm.noise_seed, "computation_delay": sm.computation_delay}


def format_table1(results: dict[str, SchemeResult]) -> str:
    """Table 1 of this run beside the paper's, with E_p reduction ratios against uncompensated and
    the torque metrics (peak over the run, RMS and total variation over the window)."""
    lines = []
    first = next(iter(results.values()))
    n = first.trajectory.q.shape[1]
    head = "scheme         " + "".join(f"  Ep{j + 1}(rad^2)   Ev{j + 1}(rad/s)^2" for j in range(n))
    how = "" if first.sample_time is None else \
        f": sampled at H = {first.sample_time:g} s, {first.samples.stats.get('law', '')}, plant " \
        f"{first.samples.stats.get('integrator', '')}; metrics over every controller sample"
    lines += [f"Table 1 (this run{how})", head]
    unc = results.get(registry.REFERENCE_SCHEME)
    for s, r in results.items():
        if r.metrics is None:
            lines.append(f"{s:<15} FAILED at t = {r.t_fail:.3f} s")
            continue
        lines.append(f"{s:<15}" + "".join(f"  {r.metrics.Ep[j]:12.5g}  {r.metrics.Ev[j]:12.5g}   " for j in range(n)))
    if n == 2:
        lines += ["", "Table 1 (paper)", head]
        for s, v in PAPER_TABLE1.items():
            lines.append(f"{s:<15}  {v[0]:12.5g}  {v[1]:12.5g}     {v[2]:12.5g}  {v[3]:12.5g}")
    if unc is not None and unc.metrics is not None:
        lines += ["", "E_p reduction against uncompensated (this run | paper)"]
        for s, r in results.items():
            if s == registry.REFERENCE_SCHEME or r.metrics is None:
                continue
            ratios = [unc.metrics.Ep[j] / max(r.metrics.Ep[j], 1e-300) for j in range(n)]
            paper = ""
            if n == 2 and s in PAPER_TABLE1:
                pu, ps = PAPER_TABLE1["uncompensated"], PAPER_TABLE1[s]
                paper = f"   | paper {pu[0] / ps[0]:.3g}x, {pu[2] / ps[2]:.3g}x"
            lines.append(f"{s:<15}" + ", ".join(f"joint {j + 1}: {x:.4g}x" for j, x in enumerate(ratios)) + paper)
    lines += ["", "Torque (N m): peak |tau| over the run; RMS and total variation over the window"]
    for s, r in results.items():
        if r.metrics is None:
            continue
        m = r.metrics
        lines.append(f"{s:<15}" + "  ".join(f"joint {j + 1}: peak {m.peak_tau[j]:8.4g} rms {m.rms_tau[j]:8.4g} "
                                            f"tv {m.tv_tau[j]:9.4g}" for j in range(n)))
    return "\n".join(lines)


def format_ep_periods(results: dict[str, SchemeResult], period: float) -> str:
    """E_p per period for every scheme, so that convergence is visible."""
    lines = ["E_p per period (rad^2), joints separated by '/'"]
    for s, r in results.items():
        cells = " ".join("/".join(f"{v:.2g}" for v in row) for row in r.ep_periods)
        lines.append(f"{s:<15}{cells}")
    return "\n".join(lines)


def log(msg: str) -> None:
    """Progress line on stderr."""
    print(msg, file=sys.stderr, flush=True)

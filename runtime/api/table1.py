"""The paper's Table 1 for a study: every scheme run, E_p and E_v per joint, reductions against uncompensated,
torque metrics, beside the paper's values (``armgen.table1`` and ``armgen table1``).

Units: E_p in rad², E_v in (rad/s)², torques in N m, times in s. Reductions are E_p(uncompensated) / E_p(scheme)
in the same run; the paper's are computed from its printed Table 1 (docs/conventions.md §5).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from armgen.derive.control import registry
from armgen.derive.errors import InputError, shown
from armgen.runtime.sampled.sampling import SamplingChoice

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from armgen.derive.study import Study as StudySpec
    from armgen.runtime.api.simulation import Simulation
    from armgen.runtime.api.study_model import Study
    from armgen.runtime.loops import SchemeResult

#: The paper's Table 1: (E_p joint 1, E_v joint 1, E_p joint 2, E_v joint 2)
PAPER_TABLE1 = {
    "ffc": (0.00099324, 0.00034113, 0.0029166, 0.0008082),
    "fbc": (0.0029552, 0.0015551, 0.025762, 0.007903),
    "uncompensated": (0.024389, 0.009591, 0.30657, 0.11172),
}


def settings_of(study: "StudySpec", horizon: float, window: tuple[float, float],
                sampling: SamplingChoice | None = None, changes: dict | None = None) -> dict:
    """Every value a run used, for the JSON summary (``sample_time`` null and precision double when continuous).
    For a study :meth:`armgen.Study.replace` changed (``changes``), ``study`` is its label (``paper + design.L =
    1e6``) and ``replaced`` the dotted keys set, with their values."""
    from armgen.derive.study import study_label
    sampling = sampling or SamplingChoice(None)
    return {**sampling.as_settings(),
        **({"replaced": dict(changes)} if changes else {}),
        "study": study_label(study.name, changes), "plant": study.plant.name, "model": study.model.name,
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


def measurement_settings(study: "StudySpec") -> dict | None:
    """The study's measurement model as the ``settings`` of table1.json (None when off): the encoder, the velocity
    and the delay, and the law's velocity estimator with its own settings (:data:`ESTIMATOR_FIELDS`) and whether
    the law reads its position estimate."""
    from armgen.derive.study import ESTIMATOR_FIELDS
    sm = study.sampling
    if not sm.measurement:
        return None
    return {"encoder_counts": sm.encoder_counts, "velocity": sm.velocity, "velocity_noise": sm.velocity_noise,
            "noise_seed": sm.noise_seed, "computation_delay": sm.computation_delay,
            "velocity_estimator": sm.velocity_estimator,
            **{key: getattr(sm, key) for key in ESTIMATOR_FIELDS[sm.velocity_estimator]},
            "position_estimate": sm.position_estimate}


def effort_shares(peak_tau, efforts) -> list[float | None]:
    """Each joint's peak |τ| as a fraction of its effort limit (None where the limit is unknown)."""
    return [None if e is None else float(p) / e for p, e in zip(peak_tau, efforts)]


def effort_problems(results: dict[str, "SchemeResult"], efforts) -> list[str]:
    """One line per scheme and joint whose peak |τ| exceeds the joint's effort limit."""
    out = []
    for s, r in results.items():
        if r.metrics is None:
            continue
        for j, share in enumerate(effort_shares(r.metrics.peak_tau, efforts)):
            if share is not None and share > 1.0:
                out.append(f"{s}: peak |tau{j + 1}| = {r.metrics.peak_tau[j]:.4g} N m exceeds joint {j + 1}'s effort "
                           f"limit {efforts[j]:g} N m ({100 * share:.0f} %)")
    return out


#: the most joints a table shows side by side (a scheme's row holding every joint); more: one block per metric, a
#: row per scheme and a column per joint, and E_p per period one line per joint, wrapped
WIDE_JOINTS = 4
#: the width wrapped lines of E_p per period keep to, characters
LINE_WIDTH = 100
#: the shipped robots of the paper's study: its printed values are shown only for a study of these plant and model
PAPER_ROBOTS = ("two_link_paper", "two_link_paper_nominal")


def is_paper_study(study: "StudySpec") -> bool:
    """Whether the study runs the paper's two-link arm (plant and model the shipped :data:`PAPER_ROBOTS` files), so
    that the paper's printed Table 1 and reductions are comparable with its numbers."""
    from armgen.derive.mechanics.locate import shipped_robot_path

    def same(robot, name):
        try:
            return Path(robot.source).samefile(shipped_robot_path(name))
        except (OSError, ValueError):
            return False
    return same(study.plant, PAPER_ROBOTS[0]) and same(study.model, PAPER_ROBOTS[1])


def _blocks(title: str, rows: dict[str, list[str]], n: int) -> list[str]:
    """A block of cells: ``title`` over a header of joints, then one row per scheme (cells right-aligned); as many
    joints side by side as fit in :data:`LINE_WIDTH` characters, the rest in further blocks below."""
    width = max([11] + [len(c) for cells in rows.values() for c in cells])
    per = max(1, (LINE_WIDTH - 15) // (width + 1))
    lines = []
    for lo in range(0, n, per):
        js = range(lo, min(n, lo + per))
        lines.append(f"{title if lo == 0 else '':<15}" + "".join(f" {f'joint {j + 1}':>{width}}" for j in js))
        lines += [f"{s:<15}" + "".join(f" {cells[j]:>{width}}" for j in js) for s, cells in rows.items()]
    return lines


def format_table1(results: dict[str, "SchemeResult"], efforts=None, paper: bool = False) -> str:
    """Table 1 of this run, with E_p reduction ratios against uncompensated and the torque metrics (peak over the
    run, RMS and total variation over the window); with ``paper`` (the paper's study: :func:`is_paper_study`) beside
    the paper's printed values. With the plant's ``efforts`` (:attr:`armgen.derive.mechanics.robot.Robot.efforts`)
    each known one's share of the peak, and a line for each peak above its limit. Up to :data:`WIDE_JOINTS` joints a
    scheme's row holds every joint; past them each metric is a block of a row per scheme and a column per joint."""
    first = next(iter(results.values()))
    n = first.trajectory.q.shape[1]
    paper = paper and n == 2
    how = "" if first.sample_time is None else \
        f": sampled at H = {first.sample_time:g} s, {first.samples.stats.get('law', '')}, plant " \
        f"{first.samples.stats.get('integrator', '')}; metrics over every controller sample"
    done = {s: r.metrics for s, r in results.items() if r.metrics is not None}
    failed = [f"{s:<15} FAILED at t = {r.t_fail:.3f} s" for s, r in results.items() if r.metrics is None]
    unc = done.get(registry.REFERENCE_SCHEME)
    reduced = {} if unc is None else {s: [unc.Ep[j] / max(m.Ep[j], 1e-300) for j in range(n)]
                                      for s, m in done.items() if s != registry.REFERENCE_SCHEME}
    efforts = list(efforts) if efforts is not None else [None] * n
    shares = {s: effort_shares(m.peak_tau, efforts) for s, m in done.items()}
    reduction_title = "E_p reduction against uncompensated" + (" (this run | paper)" if paper else "")
    torque_title = "Torque (N m): peak |tau| over the run; RMS and total variation over the window"
    lines = [f"Table 1 (this run{how})"]
    if n > WIDE_JOINTS:
        if done:
            lines += _blocks("E_p (rad^2)", {s: [f"{m.Ep[j]:.5g}" for j in range(n)] for s, m in done.items()}, n)
            lines += [""] + _blocks("E_v (rad/s)^2", {s: [f"{m.Ev[j]:.5g}" for j in range(n)] for s, m in done.items()}, n)
        lines += failed
        if reduced:
            lines += ["", reduction_title]
            lines += _blocks("", {s: [f"{x:.4g}x" for x in r] for s, r in reduced.items()}, n)
        if done:
            lines += ["", torque_title]
            lines += _blocks("peak", {s: [f"{m.peak_tau[j]:.4g}" for j in range(n)] for s, m in done.items()}, n)
            if any(e is not None for e in efforts):
                lines += _blocks("% of effort", {s: ["-" if x is None else f"{100 * x:.3g} %" for x in sh]
                                                 for s, sh in shares.items()}, n)
            lines += _blocks("rms", {s: [f"{m.rms_tau[j]:.4g}" for j in range(n)] for s, m in done.items()}, n)
            lines += _blocks("tv", {s: [f"{m.tv_tau[j]:.4g}" for j in range(n)] for s, m in done.items()}, n)
        lines += [f"warning: {line}" for line in effort_problems(results, efforts)]
        return "\n".join(lines)
    head = "scheme         " + "".join(f"  Ep{j + 1}(rad^2)   Ev{j + 1}(rad/s)^2" for j in range(n))
    lines.append(head)
    for s, r in results.items():
        if r.metrics is None:
            lines.append(f"{s:<15} FAILED at t = {r.t_fail:.3f} s")
            continue
        lines.append(f"{s:<15}" + "".join(f"  {r.metrics.Ep[j]:12.5g}  {r.metrics.Ev[j]:12.5g}   " for j in range(n)))
    if paper:
        lines += ["", "Table 1 (paper)", head]
        for s, v in PAPER_TABLE1.items():
            lines.append(f"{s:<15}  {v[0]:12.5g}  {v[1]:12.5g}     {v[2]:12.5g}  {v[3]:12.5g}")
    if unc is not None:
        lines += ["", reduction_title]
        for s, ratios in reduced.items():
            mark = ""
            if paper and s in PAPER_TABLE1:
                pu, ps = PAPER_TABLE1["uncompensated"], PAPER_TABLE1[s]
                mark = f"   | paper {pu[0] / ps[0]:.3g}x, {pu[2] / ps[2]:.3g}x"
            lines.append(f"{s:<15}" + ", ".join(f"joint {j + 1}: {x:.4g}x" for j, x in enumerate(ratios)) + mark)
    lines += ["", torque_title]
    for s, m in done.items():
        lines.append(f"{s:<15}" + "  ".join(f"joint {j + 1}: peak {m.peak_tau[j]:8.4g}"
                                            + ("" if shares[s][j] is None else f" ({100 * shares[s][j]:.3g} % of effort)")
                                            + f" rms {m.rms_tau[j]:8.4g} tv {m.tv_tau[j]:9.4g}" for j in range(n)))
    lines += [f"warning: {line}" for line in effort_problems(results, efforts)]
    return "\n".join(lines)


def format_ep_periods(results: dict[str, "SchemeResult"], period: float, periodic: bool = True) -> str:
    """E_p per period (per ``period`` s for a motion that does not repeat: the window's length) for every scheme,
    so that convergence is visible. Up to :data:`WIDE_JOINTS` joints a period's joints are one cell separated by
    '/'; past them each joint has its own line of periods, wrapped at :data:`LINE_WIDTH` characters."""
    import textwrap
    what = "per period" if periodic else f"per {period:g} s (the window's length)"
    first = next(iter(results.values()))
    n = first.trajectory.q.shape[1]
    if n <= WIDE_JOINTS:
        lines = [f"E_p {what} (rad^2), joints separated by '/'"]
        for s, r in results.items():
            cells = " ".join("/".join(f"{v:.2g}" for v in row) for row in r.ep_periods)
            lines.append(f"{s:<15}{cells}")
        return "\n".join(lines)
    lines = [f"E_p {what} (rad^2), one line per joint"]
    for s, r in results.items():
        rows = np.asarray(r.ep_periods).reshape(-1, n)
        for j in range(n):
            label = f"{s if j == 0 else '':<15}joint {j + 1}: "
            text = " ".join(f"{v:.2g}" for v in rows[:, j]) or "-"
            lines += textwrap.wrap(text, LINE_WIDTH, initial_indent=label, subsequent_indent=" " * len(label),
                                   break_on_hyphens=False)
    return "\n".join(lines)


#: The paper's Table 1 per scheme: E_p and E_v of joints 1 and 2.
PAPER = {s: {"Ep": np.array([v[0], v[2]]), "Ev": np.array([v[1], v[3]])} for s, v in PAPER_TABLE1.items()}
#: The paper's E_p reductions against its uncompensated run, per joint.
PAPER_REDUCTIONS = {s: PAPER[registry.REFERENCE_SCHEME]["Ep"] / v["Ep"] for s, v in PAPER.items()
                    if s != registry.REFERENCE_SCHEME}
_METRICS = ("Ep", "Ev", "peak_tau", "rms_tau", "tv_tau")


class Table1:
    """Table 1 of one run of a study's schemes.

    Attributes:
        study: the :class:`armgen.Study` that was run.
        simulations: scheme → :class:`armgen.Simulation` (failed schemes too, with their partial samples).
        failed: scheme → why its integration failed (empty when every scheme finished).
        settings: every value the run used (horizon, window, tolerances, design constants), as in ``table1.json``.
        Ep, Ev, peak_tau, rms_tau, tv_tau: scheme → array of one value per joint (finished schemes only).
        reductions: scheme → E_p(uncompensated) / E_p(scheme) per joint (when uncompensated finished).
        paper, paper_reductions: the paper's values for the paper's study (:func:`is_paper_study`; else empty;
            :data:`PAPER`, :data:`PAPER_REDUCTIONS`).
        files: the CSVs, figures and JSON files written (``out``, ``json``).
        compare_file: the comparison figure written into ``out`` (``compare.png``; None without ``out``).
    """

    def __init__(self, study: "Study", simulations: dict[str, "Simulation"], settings: dict):
        self.study, self.simulations, self.settings = study, dict(simulations), settings
        self.failed = {s: r.error for s, r in self.simulations.items() if not r.complete}
        done = {s: r.metrics for s, r in self.simulations.items() if r.complete}
        for m in _METRICS:
            setattr(self, m, {s: np.array(getattr(x, m)) for s, x in done.items()})
        unc = self.Ep.get(registry.REFERENCE_SCHEME)
        self.reductions = {} if unc is None else {s: unc / np.maximum(ep, 1e-300) for s, ep in self.Ep.items()
                                                  if s != registry.REFERENCE_SCHEME}
        ours = is_paper_study(study.spec)
        self.paper = dict(PAPER) if ours else {}
        self.paper_reductions = dict(PAPER_REDUCTIONS) if ours else {}
        self.files: list[Path] = []  # what table1(out=..., json=...) wrote
        self.json_file: Path | None = None  # the json= file written (a .partial one when a scheme failed)
        self.compare_file: Path | None = None  # compare.png (or compare.partial.png) written into out=

    def __repr__(self) -> str:
        bad = f", failed: {', '.join(self.failed)}" if self.failed else ""
        return f"<armgen.Table1 {self.study.label}: {', '.join(self.simulations)}{bad}>"

    def as_dict(self) -> dict:
        """``table1.json``'s content: the settings and, per scheme, its metrics or its error and failure time."""
        efforts = self.study.spec.plant.efforts
        return {"settings": self.settings,
                "schemes": {s: ({**r.metrics.as_dict(), "effort_share": effort_shares(r.metrics.peak_tau, efforts)}
                                if r.complete else {"error": r.error, "t_fail": r.t_fail})
                            for s, r in self.simulations.items()}}

    def to_json(self, path: str | Path | None = None) -> str:
        """The JSON text of :meth:`as_dict` (sorted keys, indented); written atomically to ``path`` when given."""
        text = json.dumps(self.as_dict(), indent=2, sort_keys=True) + "\n"
        if path is not None:
            from armgen.runtime.results import write_text
            write_text(Path(path), text)
        return text

    def to_pandas(self) -> "pandas.DataFrame":
        """One row per finished scheme: Ep<j>, Ev<j>, peak_tau<j>, rms_tau<j>, tv_tau<j> and reduction<j> per
        joint j (reduction: E_p against uncompensated). Needs pandas."""
        try:
            import pandas as pd
        except ImportError:
            from armgen.derive.errors import ArmgenError
            raise ArmgenError("to_pandas() needs pandas: pip install pandas") from None
        rows = {}
        for s in self.Ep:
            row = {f"{m}{j + 1}": float(getattr(self, m)[s][j]) for m in _METRICS for j in range(self.study.n)}
            red = self.reductions.get(s)
            row.update({f"reduction{j + 1}": (float(red[j]) if red is not None else np.nan)
                        for j in range(self.study.n)})
            rows[s] = row
        return pd.DataFrame.from_dict(rows, orient="index")

    def format(self) -> str:
        """The text ``armgen table1`` prints: Table 1 beside the paper's, reductions, torques, E_p per period."""
        results = {s: r._result for s, r in self.simulations.items()}
        efforts = self.study.spec.plant.efforts
        spec = self.study.spec
        return f"{format_table1(results, efforts, bool(self.paper))}\n\n" \
               f"{format_ep_periods(results, spec.cycle, spec.periodic)}"


def table1(study: "Study | str | Path" = "paper", *, horizon: float | None = None, compiled: bool = True,
           jobs: int | None = None, out: str | Path | None = None, progress: bool = False,
           strict: bool = False, sample_time: float | None = None, continuous: bool = False,
           precision: str | None = None, plant_integrator: str | None = None,
           json: str | Path | None = None) -> Table1:
    """Run every scheme of ``study`` and return its :class:`Table1`.

    Parameters
    ----------
    study : Study, str or Path
        A loaded study, a study file or a shipped study's name (default: the paper's).
    horizon : float, optional
        Simulated time in s (default the study's; the window is then the last period).
    compiled : bool
        Integrate compiled generated C (default) or CasADi's interpreter.
    jobs : int, optional
        Schemes integrated at a time, in threads (default: the CPU count, at most the number of schemes).
    out : str or Path, optional
        Folder for every scheme's CSV and PNG, ``table1.json`` and ``compare.png`` (the schemes' E_p per period
        and errors overlaid), each written as soon as it is known (checked before anything is computed). When a
        scheme fails, its files are ``<scheme>.partial.csv``/``.png``, the summary ``table1.partial.json`` and
        ``compare.partial.png``: a failed run never replaces a good result.
    json : str or Path, optional
        Also write ``table1.json``'s content to this file (when a scheme failed, to ``<stem>.partial<suffix>``
        beside it, so that a good earlier file stays); ``"-"`` writes it to standard output.
    progress : bool
        Progress lines on stderr.
    strict : bool
        With a file or name: robot warnings are errors.
    sample_time, continuous, precision, plant_integrator
        Sampled runs, as :meth:`Study.simulate` (default: the study's ``[sampling]``, else continuous).

    A scheme whose integration fails does not stop the others: it is listed in ``Table1.failed`` with the time it
    reached, and its partial samples are kept (and written). Raises :class:`InputError` for bad arguments.
    """
    import os

    from armgen.runtime.sampled.sampling import sampling_choice
    from armgen.runtime.api.simulation import Simulation
    from armgen.runtime.api.study_model import Study, load_study
    from armgen.derive.codegen.outpaths import check_out_file

    from armgen.runtime.results import write_json
    from armgen.runtime.loops import horizon_window
    from armgen.runtime.results import result_files, results_folder
    from armgen.runtime.study_run import run_schemes
    if isinstance(study, (str, Path)):
        study = load_study(study, strict=strict)
    elif not isinstance(study, Study):
        raise InputError(f"must be an armgen.Study, a study file or a shipped study's name (got {shown(study)})",
                         field="study")
    sampling = sampling_choice(study.spec, sample_time=sample_time, continuous=continuous, precision=precision,
                               integrator=plant_integrator, strict=strict or study._strict)
    horizon = study.check_horizon(horizon)
    if jobs is None:
        jobs = min(os.cpu_count() or 1, len(study.schemes))
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise InputError(f"must be at least 1, a whole number of threads (got {shown(jobs)})", field="jobs")
    out_dir = None if out is None else results_folder(out, study.schemes)
    json_path = None if json is None else check_out_file(json, option="json")
    results = run_schemes(study.spec, list(study.schemes), horizon=horizon, compiled=compiled, out_dir=out_dir,
                          quiet=not progress, jobs=int(jobs), sampling=sampling, compare=out_dir is not None)
    T, window = horizon_window(study.spec, horizon)
    paper = is_paper_study(study.spec)
    sims = {s: Simulation(r, window, study.spec.cycle, study.spec.plant.efforts, periodic=study.spec.periodic,
                          paper=paper) for s, r in results.items()}
    table = Table1(study, sims, settings_of(study.spec, T, window, sampling, study.changes))
    if json is not None:
        if json_path is None:  # "-": standard output
            write_json(None, table.as_dict())
        else:  # a failed run never replaces a good result: <stem>.partial<suffix> beside it
            target = json_path.with_name(f"{json_path.stem}.partial{json_path.suffix}") if table.failed else json_path
            table.to_json(target)
            table.files.append(target)
            table.json_file = target
    if out_dir is not None:
        for s, r in results.items():
            sims[s].files = list(result_files(s, out_dir, r.error is not None))
            table.files += sims[s].files
        summary = out_dir / ("table1.partial.json" if table.failed else "table1.json")  # never over a good one
        table.to_json(summary)
        table.files.append(summary)
        table.compare_file = write_compare(results, out_dir, study.spec, failed=bool(table.failed))
        table.files.append(table.compare_file)
    return table


def write_compare(results: dict[str, "SchemeResult"], out_dir: Path, spec: "StudySpec", *, failed: bool) -> Path:
    """The comparison figure of a table's schemes, ``compare.png`` in ``out_dir`` (``compare.partial.png`` when
    a scheme failed: a good one is never replaced): E_p per period (or per window of a motion that does not
    repeat) and |e| of every scheme overlaid, per joint (:func:`armgen.runtime.figures.compare_figure`); drawn
    by the runs' figure child when the command line left it running, else here. Returns its path."""
    from armgen.runtime import figure_process
    from armgen.runtime.figures import CompareRun
    path = out_dir / ("compare.partial.png" if failed else "compare.png")
    runs = [CompareRun.of(r.trajectory, r.ep_periods) for r in results.values()]
    figure_process.draw_compare(runs, path, f"{spec.name}: schemes compared", periodic=spec.periodic,
                                cycle=spec.cycle)
    return path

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

from armgen.runtime.study_run import PAPER_TABLE1

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from armgen.runtime.api.simulation import Simulation
    from armgen.runtime.api.study_model import Study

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
        paper, paper_reductions: the paper's values (two-joint studies; :data:`PAPER`, :data:`PAPER_REDUCTIONS`).
        files: the CSVs, figures and JSON files written (``out``, ``json``).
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
        two = study.n == 2
        self.paper = dict(PAPER) if two else {}
        self.paper_reductions = dict(PAPER_REDUCTIONS) if two else {}
        self.files: list[Path] = []  # what table1(out=..., json=...) wrote
        self.json_file: Path | None = None  # the json= file written (a .partial one when a scheme failed)

    def __repr__(self) -> str:
        bad = f", failed: {', '.join(self.failed)}" if self.failed else ""
        return f"<armgen.Table1 {self.study.name}: {', '.join(self.simulations)}{bad}>"

    def as_dict(self) -> dict:
        """``table1.json``'s content: the settings and, per scheme, its metrics or its error and failure time."""
        return {"settings": self.settings,
                "schemes": {s: (r.metrics.as_dict() if r.complete else {"error": r.error, "t_fail": r.t_fail})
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
        from armgen.runtime.study_run import format_ep_periods, format_table1
        results = {s: r._result for s, r in self.simulations.items()}
        return f"{format_table1(results)}\n\n{format_ep_periods(results, self.study.period)}"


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
        Folder for every scheme's CSV and PNG and ``table1.json``, each written as soon as it is known (checked
        before anything is computed). When a scheme fails, its files are ``<scheme>.partial.csv``/``.png`` and the
        summary ``table1.partial.json``: a failed run never replaces a good result.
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
    from armgen.runtime.study_run import horizon_window, result_files, results_folder, run_schemes, settings_of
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
                          quiet=not progress, jobs=int(jobs), sampling=sampling)
    T, window = horizon_window(study.spec, horizon)
    sims = {s: Simulation(r, window, study.period) for s, r in results.items()}
    table = Table1(study, sims, settings_of(study.spec, T, window, sampling))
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
    return table

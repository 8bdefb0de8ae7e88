"""One scheme's run of a study as NumPy arrays: the object ``armgen.Study.simulate`` returns.

Units: t in s, q and e = q_d − q in rad, dq in rad/s, τ in N m, u (the compensation, acceleration units) in
rad/s², ‖Θ̂‖ dimensionless. Arrays are (samples, joints) on the output grid t_k = k·dt of the study.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import matplotlib.axes
    import matplotlib.figure
    import pandas

    from armgen.runtime.metrics import Metrics
    from armgen.runtime.loops import SchemeResult


class Simulation:
    """The samples, metrics and CVODES statistics of one closed-loop run.

    Attributes:
        scheme: nominal, uncompensated, fuzzy, fbc or ffc.
        t, q, dq, q_d, dq_d, e, tau, u, theta_norm: the samples (see the module docstring for units).
        q_meas, dq_meas: what a sampled controller read through the study's measurement model (rad, rad/s;
            None without one); e is q_d − q of the plant all the same.
        metrics: E_p, E_v (over the evaluation window), peak |τ| (whole run), RMS and total variation of τ (window);
            None when the run failed.
        ep_per_period: E_p per full period of the trajectory, array (periods, joints), so convergence is visible.
        window: the evaluation window (t0, t1) in s.
        complete: False when the integration failed; then ``error`` says why and ``t_fail`` when (s).
        stats: CVODES counters (steps, rhs_evals, newton_matrix_setups, error_test_failures, newton_failures).
        wall_time: wall-clock time of the integration, s.
        files: the CSV and figure written when the run was given an output folder.
        efforts: the plant's effort limit per joint (N m; None where unknown); the summary states each peak |τ|'s
            share of it.
    """

    def __init__(self, result: "SchemeResult", window: tuple[float, float], period: float,
                 efforts: tuple[float | None, ...] | None = None, *, periodic: bool = True, paper: bool = False):
        tr = result.trajectory
        self._result = result
        self.scheme = result.scheme
        self.t, self.q, self.dq, self.q_d, self.dq_d = tr.t, tr.q, tr.dq, tr.q_d, tr.dq_d
        self.e = tr.q_d - tr.q
        self.tau, self.u, self.theta_norm = tr.tau, tr.u, tr.theta_norm
        self.q_meas, self.dq_meas = tr.q_meas, tr.dq_meas
        self.metrics: Metrics | None = result.metrics
        self.ep_per_period = result.ep_periods
        self.window = tuple(window)
        self.period = period
        self.periodic = periodic
        self.complete = result.error is None
        self.error, self.t_fail = result.error, result.t_fail
        self.stats, self.wall_time = dict(tr.stats), tr.wall_time
        self.files: list[Path] = []  # the CSV and PNG written (``out`` of simulate/table1), partial names if failed
        self.efforts = tuple(efforts) if efforts is not None else (None,) * tr.q.shape[1]
        self._paper = paper   # the paper's study: its summary shows the paper's printed values

    def __repr__(self) -> str:
        state = "complete" if self.complete else f"FAILED at t = {self.t_fail:.3f} s"
        reached = f" to t = {self.t[-1]:.2f} s" if len(self.t) else ""
        return f"<armgen.Simulation {self.scheme}: {len(self.t)} samples{reached}, {state}>"

    def summary(self) -> str:
        """The run's line of Table 1, its torque metrics and E_p per period (what ``armgen simulate`` prints)."""
        from armgen.runtime.api.table1 import format_ep_periods, format_table1
        return f"{format_table1({self.scheme: self._result}, self.efforts, self._paper)}\n" \
               f"{format_ep_periods({self.scheme: self._result}, self.period, self.periodic)}"

    def csv_text(self) -> str:
        """The trajectory as CSV (the columns of :meth:`to_pandas` with ``flat=True``, 10 significant digits)."""
        from armgen.runtime.results import trajectory_csv
        return trajectory_csv(self._result.trajectory)

    def to_csv(self, path: str | Path) -> Path:
        """Write the trajectory as CSV (atomically) and return the path."""
        from armgen.runtime.results import write_trajectory_csv
        return write_trajectory_csv(self._result.trajectory, Path(path))

    #: the unit of each quantity of :meth:`to_pandas` (rad and rad/s read m and m/s on a prismatic joint)
    UNITS = {"t": "s", "q_d": "rad", "q": "rad", "dq_d": "rad/s", "dq": "rad/s", "e": "rad", "tau": "N m",
             "u": "rad/s^2", "theta_norm": "1", "q_meas": "rad", "dq_meas": "rad/s"}

    def to_pandas(self, *, flat: bool = False) -> "pandas.DataFrame":
        """The samples as a DataFrame indexed by time ``t`` (s), its columns a MultiIndex (quantity, joint):
        quantities q_d, q, dq_d, dq, e, tau, u for joints 1…n, then theta_norm (one for the run: joint ``""``), and
        q_meas, dq_meas with a measurement model; ``df["q"][2]`` is joint 2's position. ``df.attrs["units"]`` maps
        each quantity (and ``t``) to its unit (:data:`UNITS`), ``df.attrs["scheme"]`` names the scheme.

        ``flat=True``: the CSV's columns instead, on a RangeIndex: t, then per joint j q_d<j>, q<j>, dq_d<j>,
        dq<j>, e<j>, tau<j>, u<j>, then theta_norm (and q_meas<j>, dq_meas<j> with a measurement model).
        Needs pandas (``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError:
            from armgen.derive.errors import ArmgenError
            raise ArmgenError("to_pandas() needs pandas: pip install pandas") from None
        n = self.q.shape[1]
        if flat:
            cols = {"t": self.t}
            for j in range(n):
                k = j + 1
                cols.update({f"q_d{k}": self.q_d[:, j], f"q{k}": self.q[:, j], f"dq_d{k}": self.dq_d[:, j],
                             f"dq{k}": self.dq[:, j], f"e{k}": self.e[:, j], f"tau{k}": self.tau[:, j],
                             f"u{k}": self.u[:, j]})
            cols["theta_norm"] = self.theta_norm
            if self.q_meas is not None:
                for j in range(n):
                    cols.update({f"q_meas{j + 1}": self.q_meas[:, j], f"dq_meas{j + 1}": self.dq_meas[:, j]})
            return pd.DataFrame(cols)
        per_joint = [("q_d", self.q_d), ("q", self.q), ("dq_d", self.dq_d), ("dq", self.dq), ("e", self.e),
                     ("tau", self.tau), ("u", self.u)]
        after = [] if self.q_meas is None else [("q_meas", self.q_meas), ("dq_meas", self.dq_meas)]
        cols = {(name, j + 1): arr[:, j] for name, arr in per_joint for j in range(n)}
        cols[("theta_norm", "")] = np.asarray(self.theta_norm)
        cols.update({(name, j + 1): arr[:, j] for name, arr in after for j in range(n)})
        df = pd.DataFrame(cols, index=pd.Index(self.t, name="t"))
        df.columns = pd.MultiIndex.from_tuples(list(cols), names=["quantity", "joint"])
        quantities = ["t"] + [name for name, _ in per_joint] + ["theta_norm"] + [name for name, _ in after]
        df.attrs = {"units": {q: self.UNITS[q] for q in quantities}, "scheme": self.scheme}
        return df

    def plot(self, path: str | Path | None = None, *, title: str | None = None, ax=None, quantity: str = "|e|",
             joints=None) -> "matplotlib.figure.Figure | matplotlib.axes.Axes":
        """The figure of ``armgen simulate`` as a matplotlib Figure, one row per joint: q_d and q over the
        evaluation window, |e| over the whole run on a log scale, τ and (compensated schemes) u over the whole
        run, and ‖Θ̂‖ for adaptive schemes; written as a PNG to ``path`` too when given. A sampled run's τ and u
        show every controller sample, as the command line's do. Long runs are drawn decimated (every sample's
        extremes kept, :func:`armgen.runtime.figures.decimate`); the data are not changed.

        With ``ax`` (a matplotlib Axes of yours) one ``quantity`` of the run is drawn into it instead, one line per
        joint of ``joints`` (1-based; default all), labelled ``"<scheme> joint j"`` (``"<scheme>"`` for one
        joint): ``"q"`` (rad), ``"e"`` (q_d − q, rad), ``"|e|"`` (its envelope on a log scale, rad), ``"tau"``
        (N m), ``"u"`` (rad/s²) or ``"theta_norm"`` (‖Θ̂‖, one line); runs drawn into the same Axes overlay.
        Returns that Axes (its figure written to ``path`` when given)."""
        from armgen.runtime.figures import save_png, trajectory_figure
        if ax is not None:
            ax = self._plot_into(ax, quantity, joints)
            if path is not None:
                save_png(ax.figure, Path(path))
            return ax
        if title is None and not self.complete:
            title = f"{self.scheme}: FAILED at t = {self.t_fail:.3f} s"
        fig = trajectory_figure(self._result.trajectory, title, samples=self._result.samples, window=self.window,
                                last_period=self.periodic and abs((self.window[1] - self.window[0]) - self.period)
                                <= 1e-9 * max(1.0, self.period))
        if path is not None:
            save_png(fig, Path(path))
        return fig

    def _plot_into(self, ax, quantity: str, joints):
        """Draw ``quantity`` of ``joints`` into the user's ``ax`` (:meth:`plot`)."""
        from armgen.derive.errors import InputError, shown
        from armgen.runtime.figures import decimate, envelope
        if not (hasattr(ax, "plot") and hasattr(ax, "set_yscale") and hasattr(ax, "figure")):
            raise InputError(f"must be a matplotlib Axes (got {shown(ax)})", field="ax")
        if quantity not in PLOT_QUANTITIES:
            raise InputError(f"must be one of {', '.join(PLOT_QUANTITIES)} (got {shown(quantity)})", field="quantity")
        n = self.q.shape[1]
        if joints is None:
            joints = list(range(1, n + 1))
        elif isinstance(joints, (int, np.integer)) and not isinstance(joints, bool):
            joints = [int(joints)]
        try:
            given = list(joints)
            ok = bool(given) and all(not isinstance(j, bool) and int(j) == j and 1 <= int(j) <= n for j in given)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InputError(f"must be joint numbers from 1 to {n} (got {shown(joints)})", field="joints")
        joints = [int(j) for j in given]
        unit = {"q": "rad", "e": "rad", "|e|": "rad", "tau": "N m", "u": "rad/s²", "theta_norm": ""}[quantity]
        src = self._result.samples if quantity in ("tau", "u") and self._result.samples is not None else None
        t = self.t if src is None else src.t
        if quantity == "theta_norm":
            ax.plot(*decimate(self.t, self.theta_norm), label=self.scheme)
        for j in joints if quantity != "theta_norm" else ():
            label = self.scheme if len(joints) == 1 else f"{self.scheme} joint {j}"
            if quantity == "|e|":
                te, ee = envelope(self.t, self.e[:, j - 1])
                ax.plot(te, np.where(ee > 0, ee, np.nan), label=label)
            else:
                y = {"q": self.q, "e": self.e, "tau": self.tau if src is None else src.tau,
                     "u": self.u if src is None else src.u}[quantity][:, j - 1]
                ax.plot(*decimate(t, y), label=label)
        if quantity == "|e|":
            ax.set_yscale("log")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{'‖Θ‖' if quantity == 'theta_norm' else quantity}" + (f" ({unit})" if unit else ""))
        return ax


#: what :meth:`Simulation.plot` draws into a given Axes
PLOT_QUANTITIES = ("q", "e", "|e|", "tau", "u", "theta_norm")


def compare(simulations, path: str | Path | None = None, *, labels=None,
            title: str | None = None) -> "matplotlib.figure.Figure":
    """The comparison figure of several runs (``armgen table1`` writes its schemes' as ``compare.png``): one row
    per joint, E_p per period (rad², log scale; per window of a motion that does not repeat) and the |e|
    envelope over the whole run (rad, log scale) of every run overlaid, one legend above the axes.

    ``simulations``: a list of :class:`Simulation` (of the same number of joints), a dict label → Simulation,
    or a :class:`armgen.Table1` (its schemes). ``labels``: the legend's names, one per run (default: each run's
    scheme, numbered when a scheme appears twice). Returns the matplotlib Figure (written as a PNG to ``path``
    too when given). Raises :class:`armgen.InputError` for anything else."""
    from armgen.derive.errors import InputError, shown
    from armgen.runtime.figures import CompareRun, compare_figure, save_png
    if hasattr(simulations, "simulations") and isinstance(getattr(simulations, "simulations"), dict):
        simulations = simulations.simulations
    if isinstance(simulations, dict):
        if labels is None:
            labels = [str(k) for k in simulations]
        simulations = list(simulations.values())
    if isinstance(simulations, (str, bytes)) or not hasattr(simulations, "__iter__"):
        raise InputError(f"must be a list of armgen.Simulation, a dict of them or an armgen.Table1 "
                         f"(got {shown(simulations)})", field="simulations")
    sims = list(simulations)
    if not sims or not all(isinstance(s, Simulation) for s in sims):
        bad = next((s for s in sims if not isinstance(s, Simulation)), sims)
        raise InputError(f"must be one or more armgen.Simulation (got {shown(bad)})", field="simulations")
    joints = {s.q.shape[1] for s in sims}
    if len(joints) > 1:
        raise InputError(f"every run must have the same number of joints (got {', '.join(map(str, sorted(joints)))})",
                         field="simulations")
    if labels is None:
        names = [s.scheme for s in sims]
        labels = [f"{x} ({names[:k + 1].count(x)})" if names.count(x) > 1 else x for k, x in enumerate(names)]
    else:
        labels = [str(x) for x in labels] if not isinstance(labels, (str, bytes)) and hasattr(labels, "__iter__") \
            else None
        if labels is None or len(labels) != len(sims):
            raise InputError(f"must be one label per run ({len(sims)})", field="labels")
    runs = [CompareRun(label, s.scheme, s.t, s.e, s.ep_per_period) for label, s in zip(labels, sims)]
    periodic = all(s.periodic for s in sims)
    cycles = {float(s.period) for s in sims}
    fig = compare_figure(runs, title, periodic=periodic, cycle=cycles.pop() if len(cycles) == 1 else None)
    if path is not None:
        save_png(fig, Path(path))
    return fig

"""A study as an object to simulate and vary: what ``armgen.load_study`` returns.

A study names the plant (the actual robot) and the controller's model, the desired trajectory, the disturbance,
gains, design constants, fuzzy rule base, initial state, horizon and tolerances (schema: ``studies/paper.toml``,
:mod:`armgen.derive.study`). Units: s, rad, rad/s, N m.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from armgen.derive.errors import InputError, shown

if TYPE_CHECKING:  # pragma: no cover
    from armgen.derive.study import Study as StudySpec

    from armgen.runtime.api.robot_model import Robot
    from armgen.runtime.api.simulation import Simulation

_ROBOT_PARAM = re.compile(r"(plant|model)\.(link\d+\..+)")


def _plain(value: Any) -> Any:
    """TOML-like plain data from NumPy scalars and arrays (the study validator takes int, float, str, list);
    a mapping's values likewise."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


class Study:
    """A validated study (``armgen.load_study``): simulate its schemes, or make a changed copy with :meth:`replace`.

    Attributes:
        name, schemes, n (joints), horizon (s), dt (output step, s), period (of the trajectory, s),
        window ((t0, t1), s): as the study file gives them (defaults filled in).
        spec: the validated study (:class:`armgen.derive.study.Study`): matrices, trajectory, fuzzy rule base.
    """

    def __init__(self, spec: "StudySpec", data: dict, base: Path | None, strict: bool,
                 robots: Mapping[str, Any] | None = None, changes: Mapping[str, Any] | None = None):
        self.spec = spec
        self._data, self._base, self._strict = data, base, strict
        self._robots = dict(robots or {})
        #: every dotted key that replace() set, relative to the file, with its value (``{"design.L": 1e6}``)
        self.changes: dict[str, Any] = dict(changes or {})

    # ------------------------------------------------------------------------------------------ describing
    name = property(lambda self: self.spec.name, doc="The study's name.")
    schemes = property(lambda self: tuple(self.spec.schemes), doc="The study's schemes, in order.")
    n = property(lambda self: self.spec.n, doc="Number of joints.")
    horizon = property(lambda self: self.spec.horizon, doc="Simulated time, s.")
    dt = property(lambda self: self.spec.dt, doc="Output step, s.")
    period = property(lambda self: self.spec.period, doc="Period of the desired trajectory, s.")
    window = property(lambda self: tuple(self.spec.window), doc="Evaluation window (t0, t1) of E_p and E_v, s.")
    source = property(lambda self: self.spec.source, doc="The study file (or a note of what replaced it).")

    @property
    def plant(self) -> "Robot":
        """The actual robot (with friction) as an :class:`armgen.Robot`."""
        from armgen.runtime.api.robot_model import Robot
        return Robot(self.spec.plant)

    @property
    def model(self) -> "Robot":
        """The controller's model robot as an :class:`armgen.Robot`."""
        from armgen.runtime.api.robot_model import Robot
        return Robot(self.spec.model)

    def describe(self) -> str:
        """A readable summary (what ``armgen check STUDY`` prints)."""
        from armgen.derive.study import describe_study
        return describe_study(self.spec, self.changes)

    @property
    def label(self) -> str:
        """The name and what :meth:`replace` changed: ``paper + design.L = 1e6`` (the name alone when nothing did)."""
        from armgen.derive.study import study_label
        return study_label(self.name, self.changes)

    def __repr__(self) -> str:
        return (f"<armgen.Study {self.label}: plant {self.spec.plant.name}, model {self.spec.model.name}, "
                f"{self.n} joints, schemes {', '.join(self.schemes)}>")

    # ------------------------------------------------------------------------------------------ what-ifs
    def replace(self, changes: Mapping[str, Any]) -> "Study":
        """A copy of the study with ``changes`` applied, validated like a study file; this study is unchanged.

        Keys are the study file's dotted paths with absolute values (``"design.L": 1e6``, ``"gains.Kp": [90, 80]``,
        ``"simulation.horizon": 40.0``, ``"plant": "three_link_planar"``) or the parameter names of the plant's and
        the model's ``_p`` functions, which sweeps use too (``"plant.link2.mass": 2.0`` in kg, ``"model.link1.a"``
        in m). The rule of :func:`armgen.derive.study.merge_changes`: a table value merges key by key
        (``{"design": {"L": 1e6}}`` changes L only; Q, R and ε stay), a list replaces the list, a key that selects
        a kind of table replaces its table, and nothing not given changes — except that setting
        ``simulation.horizon`` drops a ``simulation.periods`` of the file and the other way round. A new
        ``plant`` or ``model`` drops the earlier parameter changes of that robot. :attr:`changes` lists every dotted
        key set (this call's and the earlier ones' still in effect).

        Raises :class:`InputError` naming the key for an unknown key or a bad value (the same error a file with
        that value would give).
        """
        from armgen.derive.study import dotted_changes, merge_changes
        if not isinstance(changes, Mapping):
            raise InputError(f"must be a mapping of dotted keys to values (got {type(changes).__name__})",
                             field="changes")
        if not all(isinstance(k, str) and k for k in changes):
            bad = next(k for k in changes if not (isinstance(k, str) and k))
            raise InputError(f"keys must be non-empty strings (got {shown(bad)})", field="changes")
        leaves = dotted_changes(_plain(changes))
        file_keys = {k: v for k, v in leaves.items() if not _ROBOT_PARAM.fullmatch(k)}
        merged = merge_changes(self._data, file_keys)
        robots = dict(self._robots)
        for which in ("plant", "model"):
            if which in file_keys:
                robots.pop(which, None)  # a different robot file: earlier parameter changes do not carry over
        params: dict[str, dict[str, Any]] = {"plant": {}, "model": {}}
        for key, value in leaves.items():
            m = _ROBOT_PARAM.fullmatch(key)
            if m:
                params[m.group(1)][m.group(2)] = value
        spec = _validate(merged.data, self.spec.source, self._strict, self._base, robots)
        if params["plant"] or params["model"]:
            from armgen.derive.mechanics.robot_edit import robot_with_values
            for which, values in params.items():
                if values:
                    robots[which] = robot_with_values(getattr(spec, which), values, prefix=f"{which}.")
            spec = _validate(merged.data, self.spec.source, self._strict, self._base, robots)
        gone = (*merged.dropped, *leaves)
        kept = {k: v for k, v in self.changes.items()
                if not any(k == g or k.startswith(g + ".") for g in gone) and not _under_new_robot(k, file_keys)}
        return Study(spec, merged.data, self._base, self._strict, robots, {**kept, **leaves})

    # ------------------------------------------------------------------------------------------ running
    def simulate(self, scheme: str, horizon: float | None = None, *, compiled: bool = True,
                 progress: bool = False, sample_time: float | None = None, continuous: bool = False,
                 precision: str | None = None, plant_integrator: str | None = None,
                 out: str | Path | None = None) -> "Simulation":
        """Simulate one scheme with CVODES and compute its metrics — continuous, or sampled: the exported
        discrete law every ``sample_time`` s on the continuous plant (each sampling setting from the argument,
        else the study's ``[sampling]`` table, else continuous; :mod:`armgen.runtime.sampled.loop`).

        Parameters
        ----------
        scheme : str
            One of the study's schemes: nominal, uncompensated, fuzzy, fbc or ffc.
        horizon : float, optional
            Simulated time in s (default: the study's); the evaluation window is then the last period.
        compiled : bool
            Integrate the compiled generated C (built once in armgen's cache; needs a C compiler), else CasADi's
            interpreter (same numbers to the integrator's tolerance, about 3x slower).
        progress : bool
            Print a progress line on stderr.
        sample_time, continuous, precision, plant_integrator
            The sampling, as the command line's ``--sample-time`` (s), ``--continuous``, ``--precision``
            ("double" or "float": the exported C's float build) and ``--plant-integrator`` ("radau" or "cvodes").
            A sampled run's metrics are over every controller sample; its arrays keep the output step dt.
        out : str or Path, optional
            Also write ``<scheme>.csv`` and ``<scheme>.png`` into this folder (checked before anything is
            computed; a failed run writes ``<scheme>.partial.csv``/``.png`` and never replaces a good result).
            ``Simulation.files`` lists what was written.

        Returns
        -------
        Simulation
            Samples, metrics and CVODES statistics.

        Raises
        ------
        InputError
            Unknown scheme or bad horizon.
        IntegrationError
            CVODES failed; ``exc.t_fail`` is the time reached (s) and ``exc.partial`` the :class:`Simulation` so far.
        """
        from armgen.derive.errors import IntegrationError

        from armgen.runtime.sampled.sampling import sampling_choice
        from armgen.runtime.api.simulation import Simulation
        from armgen.runtime.loops import horizon_window
        from armgen.runtime.results import result_files, results_folder
        from armgen.runtime.study_run import run_scheme
        self._check_scheme(scheme)
        sampling = sampling_choice(self.spec, sample_time=sample_time, continuous=continuous, precision=precision,
                                   integrator=plant_integrator, strict=self._strict)
        horizon = self.check_horizon(horizon)
        window = horizon_window(self.spec, horizon)[1]
        out_dir = None if out is None else results_folder(out, [scheme])
        res = run_scheme(self.spec, scheme, horizon=horizon, compiled=compiled, progress=progress,
                         quiet=not progress, sampling=sampling, out_dir=out_dir)
        from armgen.runtime.api.table1 import is_paper_study
        sim = Simulation(res, window, self.spec.cycle, self.spec.plant.efforts, periodic=self.spec.periodic,
                         paper=is_paper_study(self.spec))
        if out_dir is not None:
            sim.files = list(result_files(scheme, out_dir, res.error is not None))
        if res.error is not None:
            raise IntegrationError(f"scheme {scheme}: {res.error}", t_fail=res.t_fail or 0.0, partial=sim)
        return sim

    def _check_scheme(self, scheme) -> None:
        from armgen.derive.study import SCHEMES
        if scheme not in SCHEMES:
            raise InputError(f"must be one of {', '.join(SCHEMES)} (got {shown(scheme)})", field="scheme")
        if scheme not in self.spec.schemes:
            raise InputError(f"{shown(scheme)} is not one of the study's schemes ({', '.join(self.schemes)})",
                             field="scheme")

    def check_horizon(self, horizon: float | None, *, field: str = "horizon",
                      sample_time: float | None = None) -> float | None:
        """``horizon`` (s) if it is usable, else an InputError naming ``field``: finite, at least one period,
        within the memory limit of a continuous run and (given ``sample_time``, s) of a run sampled that often."""
        from armgen.derive.study import memory_problem
        if horizon is None:
            return None
        if isinstance(horizon, bool) or not isinstance(horizon, (int, float, np.integer, np.floating)):
            raise InputError(f"must be a number of seconds (got {shown(horizon)})", field=field)
        horizon = float(horizon)
        if self.spec.periodic and not self.period <= horizon < float("inf"):
            raise InputError(f"must be a finite number of seconds, at least one period of the trajectory "
                             f"({self.period:g} s; got {horizon:g})", field=field)
        if not 0 < horizon < float("inf"):
            raise InputError(f"must be a finite number of seconds > 0 (got {horizon:g})", field=field)
        from armgen.derive.motion_fields import horizon_problem
        for what, motion in (("desired motion's data", self.spec.trajectory),
                             ("disturbance's torque table", self.spec.disturbance)):
            past = horizon_problem(motion, horizon, what)
            if past:
                raise InputError(past, field=field)
        problem = memory_problem(self.spec, horizon)
        if not problem and sample_time is not None:
            from armgen.runtime.sampled.loop import memory_problem as sampled_memory_problem
            sampling = self.spec.sampling
            problem = sampled_memory_problem(self.n, horizon, sample_time,
                                             sensor=sampling is not None and sampling.measurement)
        if problem:
            raise InputError(f"{problem}: choose a shorter horizon", field=field)
        return horizon


def _under_new_robot(key: str, file_keys: Mapping[str, Any]) -> bool:
    """Whether an earlier change ``key`` (``plant.link2.mass``) is dropped because ``file_keys`` name a new robot
    file for it."""
    m = _ROBOT_PARAM.fullmatch(key)
    return bool(m) and m.group(1) in file_keys


def _validate(data, source, strict, base, robots) -> "StudySpec":
    from armgen.derive.study import study_from_dict
    return study_from_dict(data, source=source, strict=strict, base=base, robots=robots)


def load_study(name_or_path: str | Path = "paper", *, strict: bool = False) -> Study:
    """Load and validate a study file (a path, or a shipped study's name; default the paper's study).

    Robot files are resolved relative to the study file, then as shipped robots. ``strict`` treats doubts about
    physical plausibility in its robots as errors. Raises :class:`InputError` naming the file and the field.
    """
    from armgen.derive.files import read_toml
    from armgen.derive.study import resolve_study, study_from_dict
    if not isinstance(name_or_path, (str, Path)):
        raise InputError(f"must be a study file path or a shipped study's name (got {shown(name_or_path)})",
                         field="name_or_path")
    path = resolve_study(name_or_path)
    data = read_toml(path)
    spec = study_from_dict(data, source=str(path), strict=strict, base=path.parent)
    return Study(spec, data, path.parent, strict)

"""Parameter sweeps on Dask distributed: ``armgen sweep SWEEP.toml`` (SPEC §7: "explore it with a sweep").

One closed loop serves a whole sweep: every varied quantity is an entry of the closed loop's
parameter vector ``p`` (:mod:`armgen.derive.closed_loop`). Design constants are applied by solving
eq. 21 again (:func:`armgen.derive.hinf.solve_riccati`) and writing the ``Kp``, ``Kv``, ``Rinv``, ``P``,
``epsilon_tanh``, ``lambda`` and ``L`` blocks; plant uncertainty scales the ``plant.link<i>.<field>``
entries and ``disturbance_scale``. Each worker process builds a scheme's closed loop once
(:func:`loop_functions`, cached per process) and then only changes ``p``.

Sweep file schema (TOML; see ``sweeps/paper_design.toml`` for a commented example)::

    study = "paper"                     # study file (relative to this file) or a shipped study's name
    schemes = ["fbc", "ffc"]            # schemes to run at every point (default: the study's adaptive schemes)
    reference = "uncompensated"         # baseline for ratio constraints and normalisation ("" for none);
                                        # run once per distinct value of the axes that change it
    horizon = 40.0                      # optional, s (default: the study's); window = the last period
    max_steps = 100000                  # optional CVODES step limit (default 100000)
    batch = 1                           # runs per task and per result part file (default 1)

    grid = [                            # Cartesian axes (the sweep is their product)
      { name = "epsilon", grid = "log", from = 1, to = 100, count = 5 },   # geometric spacing
      { name = "R", grid = "linear", from = 0.01, to = 0.1, count = 3 },   # even spacing
      { name = "lambda", values = [0.1, 1.0] },                            # explicit list
    ]

    [random]                            # random samples (combined with every grid point)
    method = "lhs"                      # Latin hypercube ("lhs") or plain "uniform"
    count = 64
    seed = 1                            # recorded in sweep.json; the same seed gives the same points
    axes = [
      { name = "plant.mass", spread = 0.2 },       # every link's mass × U(0.8, 1.2), links independent
      { name = "disturbance", from = 0.5, to = 2.0 },
      { name = "L", from = 1e4, to = 1e6, scale = "log" },
    ]

    [constraints]                       # what the best point must meet (all optional)
    peak_tau = { ratio = 3.0 }          # peak |tau_j| <= 3 x the reference's, every joint and scheme;
    tv_tau = { ratio = 3.0, max = 5000.0 }   # and/or absolute (N m)
    order = ["ffc", "fbc", "uncompensated"]  # E_p and E_v strictly increasing along the list, every joint
    min_reduction = { ffc = [246, 1050] }    # E_p(reference) / E_p(scheme) >= value, per joint
    schemes = ["fbc", "ffc"]            # schemes the torque constraints apply to (default: all swept)

    [objective]                         # the best feasible point minimises
    scheme = "ffc"                      # max over joints of metric_j (/ reference's metric_j if normalise)
    metric = "Ep"                       # Ep or Ev
    normalise = true                    # default true when there is a reference

Axes (``name``). Design constants, absolute values: ``Q`` (Q = value·I), ``Q_scale`` (the study's Q
× value), ``R`` (value·I), ``epsilon`` (eq. 21 ε; also the tanh's ε unless ``epsilon_tanh`` is an axis
or the study sets them apart), ``epsilon_tanh``, ``lambda`` (1/s), ``L`` (value·I), ``Kp``, ``Kv``
(value on every joint), ``smoothing`` (the plant's Coulomb smoothing, rad/s, every link), ``max_steps``
(CVODES step limit, integer). Plant uncertainty, factors on the study's plant: ``plant.mass``,
``plant.length`` (DH ``a``), ``plant.viscous``, ``plant.coulomb``, ``plant.friction`` (viscous and
coulomb together), or one link's ``plant.link<i>.<field>``; ``disturbance`` (factor on d(t)). A grid
axis ``plant.<field>`` scales every link by the same factor; a random one samples each link
independently (columns ``plant.link<i>.<field>``). Random axes take ``spread = s`` (factor in
[1 − s, 1 + s]) or ``from``/``to`` (with ``scale = "log"`` for log-uniform).

Output folder (``--out``): ``parts/part-*.parquet`` (one per finished batch, written atomically;
a rerun skips every run id found there), ``sweep.json`` (the resolved sweep, seed included),
``results.parquet`` and ``results.csv`` (one row per run: axis values, status, error and t_fail
(s) of failed runs, E_p (rad²), E_v ((rad/s)²), peak/RMS/total variation of τ (N m) per joint, wall
time and CPU time (s) of the simulation), ``points.csv`` (per point: feasible, violated constraints, objective), ``tradeoff.png``
(worst-joint E_p against worst-joint peak |τ|, Pareto front marked) and ``best_study.toml`` (the best
feasible point as a study file for ``armgen table1 --study``).

Run ids are stable: a hash of the study's content, horizon, scheme and the run's axis values.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import socket
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armgen.derive.errors import ArmgenError, InputError, IntegrationError
from armgen.derive.study import ADAPTIVE, SCHEMES, Study, load_study, resolve_study

TOP = {"study", "schemes", "reference", "horizon", "max_steps", "batch", "grid", "random", "constraints",
       "objective", "description", "name"}
DESIGN_AXES = ("Q", "Q_scale", "R", "epsilon", "epsilon_tanh", "lambda", "L", "Kp", "Kv", "smoothing", "max_steps")
PLANT_FIELDS = {"mass": ("mass",), "length": ("a",), "a": ("a",), "viscous": ("viscous",),
                "coulomb": ("coulomb",), "friction": ("viscous", "coulomb")}
# axes that change a ctc closed loop (nominal, uncompensated): everything but the compensator's constants
CTC_AXES_EXCLUDED = {"Q", "Q_scale", "R", "epsilon", "epsilon_tanh", "lambda", "L"}
DEFAULT_MAX_STEPS = 100000
STATUSES = ("ok", "failed", "rejected", "error")


# ----------------------------------------------------------------------------------------------
# sweep definition


@dataclass(frozen=True)
class Axis:
    """One swept quantity: its column name and its values (grid) or sampling range (random)."""

    name: str
    values: tuple[float, ...] = ()
    low: float = math.nan
    high: float = math.nan
    log: bool = False


@dataclass(frozen=True)
class Run:
    """One simulation: a scheme at the axis values that matter to it; ``run_id`` is stable."""

    run_id: str
    scheme: str
    role: str               # "run" or "reference"
    values: tuple[tuple[str, float], ...]
    point: int              # the first point that needs it
    reference_id: str = ""


@dataclass
class Sweep:
    """A validated sweep: the study, what to run, the points and the goal."""

    source: str
    study: Study
    schemes: tuple[str, ...]
    reference: str
    horizon: float
    window: tuple[float, float]
    max_steps: int
    batch: int
    grid: tuple[Axis, ...]
    random_axes: tuple[Axis, ...]
    random_method: str
    random_count: int
    seed: int
    constraints: dict
    objective: dict
    fingerprint: str
    points: list[dict] = field(default_factory=list)
    runs: list[Run] = field(default_factory=list)
    point_runs: list[dict] = field(default_factory=list)   # per point: scheme -> run_id, plus "reference"

    @property
    def columns(self) -> list[str]:
        """The axis columns of the results table, in order."""
        return list(self.points[0].keys()) if self.points else []


def _err(msg, file, fld):
    return InputError(msg, file=file, field=fld)


def _number(v, file, fld, *, positive=False, nonneg=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise _err(f"must be a finite number (got {v!r})", file, fld)
    v = float(v)
    if positive and v <= 0:
        raise _err(f"must be > 0 (got {v:g})", file, fld)
    if nonneg and v < 0:
        raise _err(f"must be >= 0 (got {v:g})", file, fld)
    return v


def _count(v, file, fld):
    if isinstance(v, bool) or not isinstance(v, int):
        raise _err(f"must be a positive integer (got {v!r})", file, fld)
    if v < 1:
        raise _err(f"must be a positive integer (got {v})", file, fld)
    return v


def _check_table(d, fld, allowed, file, required=()):
    if not isinstance(d, dict):
        raise _err(f"must be a table (got {d!r})", file, fld)
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        raise _err(f"unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}", file,
                   f"{fld}.{unknown[0]}" if fld else unknown[0])
    for r in required:
        if r not in d:
            raise _err("missing (required)", file, f"{fld}.{r}" if fld else r)
    return d


def _axis_kind(name: str, n: int, file: str, fld: str) -> str:
    """'design', 'plant' (all links), 'link' (one link) or 'disturbance'; InputError for unknown names."""
    if not isinstance(name, str):
        raise _err(f"must be a string (got {name!r})", file, fld)
    if name in DESIGN_AXES:
        return "design"
    if name == "disturbance":
        return "disturbance"
    parts = name.split(".")
    if len(parts) == 2 and parts[0] == "plant" and parts[1] in PLANT_FIELDS:
        return "plant"
    if len(parts) == 3 and parts[0] == "plant" and parts[1].startswith("link") and parts[2] in PLANT_FIELDS:
        idx = parts[1][4:]
        if not idx.isdigit() or not 1 <= int(idx) <= n:
            raise _err(f"unknown axis {name!r}: links are numbered 1..{n}", file, fld)
        return "link"
    allowed = list(DESIGN_AXES) + ["disturbance"] + [f"plant.{f}" for f in PLANT_FIELDS] + ["plant.link<i>.<field>"]
    raise _err(f"unknown axis {name!r}; allowed: {', '.join(allowed)}", file, fld)


def _check_value(name: str, v: float, file: str, fld: str) -> float:
    """Domain of an axis value."""
    if name in ("lambda", "L"):
        return _number(v, file, fld, nonneg=True)
    if name == "max_steps":
        if float(v) != int(v) or v < 1:
            raise _err(f"max_steps values must be positive integers (got {v!r})", file, fld)
        return float(int(v))
    return _number(v, file, fld, positive=True)


def _grid_axis(d, i, n, file) -> Axis:
    fld = f"grid[{i}]"
    d = _check_table(d, fld, {"name", "grid", "from", "to", "count", "values"}, file, required=("name",))
    name = d["name"]
    _axis_kind(name, n, file, f"{fld}.name")
    if "values" in d:
        if any(k in d for k in ("grid", "from", "to", "count")):
            raise _err("give either values or grid/from/to/count, not both", file, f"{fld}.values")
        vals = d["values"]
        if not isinstance(vals, list) or not vals:
            raise _err("empty range: must be a non-empty list of numbers", file, f"{fld}.values")
        vals = [_number(v, file, f"{fld}.values[{k}]") for k, v in enumerate(vals)]
    else:
        for r in ("from", "to", "count"):
            if r not in d:
                raise _err("missing (required unless values is given)", file, f"{fld}.{r}")
        kind = d.get("grid", "linear")
        if kind not in ("linear", "log"):
            raise _err(f"must be 'linear' or 'log' (got {kind!r})", file, f"{fld}.grid")
        lo, hi = _number(d["from"], file, f"{fld}.from"), _number(d["to"], file, f"{fld}.to")
        count = _count(d["count"], file, f"{fld}.count")
        if count > 1 and lo == hi:
            raise _err(f"empty range: from = to = {lo:g} with count = {count}", file, f"{fld}.to")
        if count == 1 and lo != hi:
            raise _err("count = 1 needs from = to (or use values = [x])", file, f"{fld}.count")
        if kind == "log":
            if lo <= 0 or hi <= 0:
                raise _err(f"a log grid needs from > 0 and to > 0 (got {lo:g}, {hi:g})", file, f"{fld}.from")
            vals = list(np.geomspace(lo, hi, count))
        else:
            vals = list(np.linspace(lo, hi, count))
    vals = [_check_value(name, float(v), file, f"{fld}.values") for v in vals]
    if len(set(vals)) != len(vals):
        raise _err("lists a value twice", file, f"{fld}.values")
    return Axis(name, tuple(float(v) for v in vals))


def _random_axes(d, i, n, file) -> list[Axis]:
    fld = f"random.axes[{i}]"
    d = _check_table(d, fld, {"name", "spread", "from", "to", "scale"}, file, required=("name",))
    name = d["name"]
    kind = _axis_kind(name, n, file, f"{fld}.name")
    if name == "max_steps":
        raise _err("max_steps can only be a grid axis", file, f"{fld}.name")
    scale = d.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise _err(f"must be 'linear' or 'log' (got {scale!r})", file, f"{fld}.scale")
    if "spread" in d:
        if "from" in d or "to" in d:
            raise _err("give either spread or from/to, not both", file, f"{fld}.spread")
        s = _number(d["spread"], file, f"{fld}.spread", positive=True)
        if s >= 1:
            raise _err(f"must be < 1 (a factor 1 ± spread must stay positive; got {s:g})", file, f"{fld}.spread")
        if kind == "design":
            raise _err("spread (a relative factor) applies to plant.* and disturbance axes; give from/to for "
                       "design constants", file, f"{fld}.spread")
        lo, hi = 1.0 - s, 1.0 + s
    else:
        for r in ("from", "to"):
            if r not in d:
                raise _err("missing (give spread, or from and to)", file, f"{fld}.{r}")
        lo, hi = _number(d["from"], file, f"{fld}.from"), _number(d["to"], file, f"{fld}.to")
        if not lo < hi:
            raise _err(f"empty range: from = {lo:g} must be < to = {hi:g}", file, f"{fld}.to")
        _check_value(name, lo, file, f"{fld}.from")
        _check_value(name, hi, file, f"{fld}.to")
    names = [f"plant.link{j}.{name.split('.')[1]}" for j in range(1, n + 1)] if kind == "plant" else [name]
    return [Axis(nm, (), lo, hi, scale == "log") for nm in names]


def _samples(axes: tuple[Axis, ...], method: str, count: int, seed: int) -> list[dict]:
    """``count`` random points over ``axes``: Latin hypercube (each axis cut in ``count`` equal strata,
    one sample per stratum, strata paired at random) or independent uniform."""
    rng = np.random.default_rng(seed)
    d = len(axes)
    if method == "lhs":
        u = np.empty((count, d))
        for k in range(d):
            u[:, k] = (rng.permutation(count) + rng.random(count)) / count
    else:
        u = rng.random((count, d))
    out = []
    for row in u:
        pt = {}
        for a, x in zip(axes, row):
            pt[a.name] = float(math.exp(math.log(a.low) + x * (math.log(a.high) - math.log(a.low)))) if a.log \
                else float(a.low + x * (a.high - a.low))
        out.append(pt)
    return out


def _fingerprint(study: Study, horizon: float, window, extra: dict) -> str:
    h = hashlib.sha256()
    for src in (study.source, study.plant.source, study.model.source):
        try:
            h.update(Path(src).read_bytes())
        except OSError:
            h.update(src.encode())
    h.update(json.dumps({"horizon": horizon, "window": list(window), "dt": study.dt, **extra},
                        sort_keys=True).encode())
    return h.hexdigest()[:16]


def run_id(fingerprint: str, scheme: str, values: dict) -> str:
    """Stable id of a run: hash of the sweep's fingerprint, the scheme and the run's axis values."""
    key = json.dumps({"fp": fingerprint, "scheme": scheme, "values": sorted((k, repr(float(v))) for k, v in values.items())})
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def affects(scheme: str, axis: str) -> bool:
    """Whether ``axis`` changes the closed loop of ``scheme`` (ctc schemes ignore compensator constants)."""
    return scheme in ADAPTIVE or axis not in CTC_AXES_EXCLUDED


def load_sweep(path: str | Path) -> Sweep:
    """Load and validate a sweep file; raises :class:`InputError` naming the file and the field."""
    path = Path(path)
    file = str(path)
    if not path.is_file():
        shipped = sweep_path(str(path)) if path.suffix != ".toml" and "/" not in str(path) else None
        if shipped is None or not shipped.is_file():
            raise InputError("sweep file not found (give a path or a shipped sweep's name, e.g. paper_design)",
                             file=file)
        path, file = shipped, str(shipped)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", file=file) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", file=file) from None
    _check_table(data, "", TOP, file, required=("study",))
    ref = data["study"]
    if not isinstance(ref, str):
        raise _err("must be a study file path or a shipped study's name", file, "study")
    local = (path.parent / ref)
    try:
        study = load_study(local if local.is_file() else ref)
    except InputError as exc:
        raise _err(f"cannot load the study: {exc}", file, "study") from None
    n = study.n

    schemes = data.get("schemes", [s for s in study.schemes if s in ADAPTIVE] or list(study.schemes))
    if not isinstance(schemes, list) or not schemes:
        raise _err(f"must be a non-empty list of schemes from {', '.join(SCHEMES)}", file, "schemes")
    for s in schemes:
        if s not in SCHEMES:
            raise _err(f"unknown scheme {s!r}; allowed: {', '.join(SCHEMES)}", file, "schemes")
    if len(set(schemes)) != len(schemes):
        raise _err("lists a scheme twice", file, "schemes")
    reference = data.get("reference", "uncompensated")
    if not isinstance(reference, str) or (reference and reference not in SCHEMES):
        raise _err(f"must be a scheme ({', '.join(SCHEMES)}) or \"\" for none (got {reference!r})", file, "reference")
    if reference in schemes:
        raise _err(f"{reference!r} is already among the schemes", file, "reference")

    horizon = study.horizon
    window = study.window
    if "horizon" in data:
        horizon = _number(data["horizon"], file, "horizon", positive=True)
        if horizon < study.period - 1e-12:
            raise _err(f"must be at least one period of the trajectory ({study.period:g} s; got {horizon:g})",
                       file, "horizon")
        window = (max(0.0, horizon - study.period), horizon)
    max_steps = data.get("max_steps", DEFAULT_MAX_STEPS)
    max_steps = _count(max_steps, file, "max_steps")
    batch = _count(data.get("batch", 1), file, "batch")

    grid_raw = data.get("grid", [])
    if not isinstance(grid_raw, list):
        raise _err("must be a list of axes { name, grid, from, to, count } or { name, values }", file, "grid")
    grid = tuple(_grid_axis(d, i, n, file) for i, d in enumerate(grid_raw))

    rnd = data.get("random")
    random_axes: list[Axis] = []
    method, count, seed = "lhs", 0, 0
    if rnd is not None:
        _check_table(rnd, "random", {"method", "count", "seed", "axes"}, file, required=("count", "axes"))
        method = rnd.get("method", "lhs")
        if method not in ("lhs", "uniform"):
            raise _err(f"must be 'lhs' or 'uniform' (got {method!r})", file, "random.method")
        count = _count(rnd["count"], file, "random.count")
        seed = rnd.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise _err(f"must be a non-negative integer (got {seed!r})", file, "random.seed")
        if not isinstance(rnd["axes"], list) or not rnd["axes"]:
            raise _err("must be a non-empty list of axes { name, spread } or { name, from, to }", file, "random.axes")
        for i, d in enumerate(rnd["axes"]):
            random_axes += _random_axes(d, i, n, file)
    if not grid and not random_axes:
        raise _err("the sweep has no axes: give grid = [...] and/or [random]", file, "grid")
    names = [a.name for a in grid] + [a.name for a in random_axes]
    for nm in names:
        if names.count(nm) > 1:
            raise _err(f"axis {nm!r} is given twice", file, "grid")

    constraints = _constraints(data.get("constraints", {}), schemes, reference, n, file)
    objective = _objective(data.get("objective", {}), schemes, reference, file)
    fp = _fingerprint(study, horizon, window, {"max_steps": max_steps})
    sw = Sweep(file, study, tuple(schemes), reference, horizon, window, max_steps, batch, grid,
               tuple(random_axes), method, count, int(seed), constraints, objective, fp)
    _validate_plant_axes(sw, file)
    _enumerate(sw)
    return sw


def _constraints(c, schemes, reference, n, file) -> dict:
    _check_table(c, "constraints", {"peak_tau", "tv_tau", "order", "min_reduction", "schemes"}, file)
    out: dict = {}
    for key in ("peak_tau", "tv_tau"):
        if key in c:
            d = _check_table(c[key], f"constraints.{key}", {"ratio", "max"}, file)
            if not d:
                raise _err("give ratio (× the reference's) and/or max (N m)", file, f"constraints.{key}")
            if "ratio" in d and not reference:
                raise _err("a ratio needs a reference scheme", file, f"constraints.{key}.ratio")
            out[key] = {k: _number(v, file, f"constraints.{key}.{k}", positive=True) for k, v in d.items()}
    allowed = set(schemes) | ({reference} if reference else set())
    if "order" in c:
        order = c["order"]
        if not isinstance(order, list) or len(order) < 2 or any(s not in allowed for s in order):
            raise _err(f"must be a list of at least two of {', '.join(sorted(allowed))}", file, "constraints.order")
        out["order"] = list(order)
    if "min_reduction" in c:
        if not reference:
            raise _err("needs a reference scheme", file, "constraints.min_reduction")
        d = _check_table(c["min_reduction"], "constraints.min_reduction", set(schemes), file)
        mr = {}
        for s, v in d.items():
            vals = [v] * n if isinstance(v, (int, float)) and not isinstance(v, bool) else v
            if not isinstance(vals, list) or len(vals) != n:
                raise _err(f"must be a number or a list of {n} numbers", file, f"constraints.min_reduction.{s}")
            mr[s] = [_number(x, file, f"constraints.min_reduction.{s}", positive=True) for x in vals]
        out["min_reduction"] = mr
    cs = c.get("schemes", list(schemes))
    if not isinstance(cs, list) or any(s not in schemes for s in cs):
        raise _err(f"must be a list of the swept schemes ({', '.join(schemes)})", file, "constraints.schemes")
    out["schemes"] = list(cs)
    return out


def _objective(o, schemes, reference, file) -> dict:
    _check_table(o, "objective", {"scheme", "metric", "normalise"}, file)
    s = o.get("scheme", schemes[-1])
    if s not in schemes:
        raise _err(f"must be one of the swept schemes ({', '.join(schemes)}; got {s!r})", file, "objective.scheme")
    m = o.get("metric", "Ep")
    if m not in ("Ep", "Ev"):
        raise _err(f"must be 'Ep' or 'Ev' (got {m!r})", file, "objective.metric")
    norm = o.get("normalise", bool(reference))
    if not isinstance(norm, bool):
        raise _err("must be true or false", file, "objective.normalise")
    if norm and not reference:
        raise _err("normalise needs a reference scheme", file, "objective.normalise")
    return {"scheme": s, "metric": m, "normalise": norm}


def _validate_plant_axes(sw: Sweep, file: str) -> None:
    """Plant axes must name parameters the plant's closed loop has (e.g. no friction axis on a frictionless plant)."""
    from armgen.derive.closed_loop import plant_robot, robot_functions
    for s in set(sw.schemes) | ({sw.reference} if sw.reference else set()):
        names = set(robot_functions(plant_robot(sw.study, s)).params.names)
        for a in sw.grid + sw.random_axes:
            for blk in _plant_blocks(a.name, sw.study.n):
                if blk[len("plant."):] not in names and s != "nominal":
                    raise _err(f"axis {a.name!r}: the plant of scheme {s} has no parameter {blk!r}", file, "grid")


def _enumerate(sw: Sweep) -> None:
    """Points (grid product × random samples, in a fixed order) and the runs they need."""
    grid_pts = [dict(zip([a.name for a in sw.grid], combo)) for combo in itertools.product(*[a.values for a in sw.grid])]
    rnd = _samples(sw.random_axes, sw.random_method, sw.random_count, sw.seed) if sw.random_axes else [{}]
    sw.points = [{**g, **r} for g in grid_pts for r in rnd]
    runs: dict[str, Run] = {}
    for i, pt in enumerate(sw.points):
        mapping = {}
        ref_id = ""
        if sw.reference:
            rv = {k: v for k, v in pt.items() if affects(sw.reference, k)}
            ref_id = run_id(sw.fingerprint, sw.reference, rv)
            runs.setdefault(ref_id, Run(ref_id, sw.reference, "reference", tuple(sorted(rv.items())), i))
            mapping["reference"] = ref_id
        for s in sw.schemes:
            v = {k: val for k, val in pt.items() if affects(s, k)}
            rid = run_id(sw.fingerprint, s, v)
            runs.setdefault(rid, Run(rid, s, "run", tuple(sorted(v.items())), i, ref_id))
            mapping[s] = rid
        sw.point_runs.append(mapping)
    sw.runs = list(runs.values())


def sweep_path(name: str) -> Path:
    """Path of a sweep file shipped with armgen (``sweeps/<name>.toml``)."""
    from importlib import resources
    return Path(str(resources.files("armgen.sweeps") / f"{name}.toml"))


# ----------------------------------------------------------------------------------------------
# parameters of one run


def _plant_blocks(name: str, n: int) -> list[str]:
    """The ``p`` blocks a plant axis scales."""
    parts = name.split(".")
    if parts[0] != "plant":
        return []
    links = range(1, n + 1) if len(parts) == 2 else [int(parts[1][4:])]
    return [f"plant.link{i}.{f}" for i in links for f in PLANT_FIELDS[parts[-1]]]


def design_of(study: Study, values: dict) -> dict:
    """The design constants at a point: Q (2n x 2n), R (n x n), epsilon, epsilon_tanh, lam, L (per rule),
    Kp, Kv (per joint); unswept ones are the study's."""
    n = study.n
    Q = study.Q.copy()
    if "Q" in values:
        Q = np.eye(2 * n) * values["Q"]
    if "Q_scale" in values:
        Q = Q * values["Q_scale"]
    R = np.eye(n) * values["R"] if "R" in values else study.R.copy()
    eps = values.get("epsilon", study.epsilon)
    if "epsilon_tanh" in values:
        eps_t = values["epsilon_tanh"]
    elif study.epsilon_tanh == study.epsilon:
        eps_t = eps
    else:
        eps_t = study.epsilon_tanh
    return {"Q": Q, "R": R, "epsilon": float(eps), "epsilon_tanh": float(eps_t),
            "lam": float(values.get("lambda", study.lam)),
            "L": np.full(study.fuzzy.rules, values["L"]) if "L" in values else study.L.copy(),
            "Kp": np.full(n, values["Kp"]) if "Kp" in values else study.Kp.copy(),
            "Kv": np.full(n, values["Kv"]) if "Kv" in values else study.Kv.copy()}


def point_parameters(study: Study, cl, values: dict) -> np.ndarray:
    """The closed loop's ``p`` at a point: the study's values with the point's axes applied.

    Raises :class:`InputError` when eq. 21 has no admissible solution for the point's design.
    """
    from armgen.derive.hinf import solve_riccati
    lay, p, n = cl.layout, cl.p_value.copy(), study.n
    blocks = {b for b, _ in lay.blocks}
    for k, v in values.items():
        if k.startswith("plant."):
            for b in _plant_blocks(k, n):
                if b in blocks:
                    p[lay.slice(b)] *= v
        elif k == "smoothing":
            for i in range(1, n + 1):
                if f"plant.link{i}.smoothing" in blocks:
                    p[lay.slice(f"plant.link{i}.smoothing")] = v
        elif k == "disturbance":
            p[lay.slice("disturbance_scale")] *= v
    d = design_of(study, values)
    p[lay.slice("Kp")], p[lay.slice("Kv")] = d["Kp"], d["Kv"]
    if cl.controller != "ctc":
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(d["Kp"]), -np.diag(d["Kv"])]])
        B = np.vstack([np.zeros((n, n)), np.eye(n)])
        P = solve_riccati(A, B, d["Q"], d["R"], d["epsilon"])
        p[lay.slice("Rinv")] = 1.0 / np.diag(d["R"])
        p[lay.slice("P")] = P.ravel()
        p[lay.slice("epsilon_tanh")] = d["epsilon_tanh"]
        p[lay.slice("lambda")] = d["lam"]
        p[lay.slice("L")] = d["L"]
    return p


# ----------------------------------------------------------------------------------------------
# worker side

_LOOPS: dict[tuple[str, str], tuple] = {}   # (fingerprint, scheme) -> (closed loop, rhs, out): one build per process


def loop_functions(study: Study, fingerprint: str, scheme: str) -> tuple:
    """The closed loop of ``scheme`` and the rhs/out Functions to integrate, built once per worker process.

    Returns ``(cl, rhs, out, built)`` with ``built`` true when this call built it. This is the one place
    that chooses between in-memory MX Functions and compiled ones (``runtime/compiled.py``).
    """
    key = (fingerprint, scheme)
    if key in _LOOPS:
        return (*_LOOPS[key], False)
    from .study_run import loop_functions as compiled_loop  # generated C, cached build (runtime/compiled.py)
    cl, rhs, out = compiled_loop(study, scheme, compiled=True, quiet=True)
    _LOOPS[key] = (cl, rhs, out)
    return cl, rhs, out, True


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_one(study: Study, settings: dict, run: Run) -> dict:
    """Simulate one run and return its result row (never raises for a failing run)."""
    n = study.n
    values = dict(run.values)
    t0 = time.perf_counter()
    cl, rhs, out, built = loop_functions(study, settings["fingerprint"], run.scheme)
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
        p = point_parameters(study, cl, values)
        max_steps = int(values.get("max_steps", settings["max_steps"]))
        from .metrics import compute_metrics
        from .simulate import simulate
        tr = simulate(cl, settings["horizon"], study.dt, rhs=rhs, out=out, p=p, rtol=study.rtol, atol=study.atol,
                      max_steps=max_steps)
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


def write_part(out_dir: Path, rows: list[dict], schema) -> Path:
    """Write one part file atomically (temp file + os.replace): ``parts/part-<hash of the run ids>.parquet``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .results import atomic_path
    full = [{f.name: r.get(f.name) for f in schema} for r in rows]
    table = pa.Table.from_pylist(full, schema=schema)
    h = hashlib.sha256("".join(sorted(r["run_id"] for r in rows)).encode()).hexdigest()[:16]
    path = Path(out_dir) / "parts" / f"part-{h}.parquet"
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


def read_parts(out_dir: Path, schema=None):
    """Every row of the finished part files (a pyarrow Table, or None when there are none)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    files = sorted((Path(out_dir) / "parts").glob("part-*.parquet"))
    tables = []
    for f in files:
        try:
            t = pq.read_table(f)
        except (OSError, pa.ArrowInvalid) as exc:  # written atomically, so only foreign files land here
            print(f"armgen: warning: ignoring unreadable part file {f}: {exc}", file=sys.stderr)
            continue
        if schema is not None:
            t = t.select([c for c in schema.names if c in t.column_names])
        tables.append(t)
    if not tables:
        return None
    return pa.concat_tables(tables, promote_options="permissive")


# ----------------------------------------------------------------------------------------------
# driver


class Progress:
    """A one-line progress bar on stderr: runs done, failures, elapsed and estimated remaining time."""

    def __init__(self, total: int, done: int = 0, enabled: bool = True, stream=None):
        self.total, self.done, self.failed, self.new = total, done, 0, 0
        self.enabled, self.stream = enabled, stream or sys.stderr
        self.start = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = -1.0

    def update(self, finished: int, failed: int) -> None:
        self.done += finished
        self.new += finished
        self.failed += failed
        if not self.enabled:
            return
        el = time.perf_counter() - self.start
        now = time.perf_counter()
        if not self.tty and self.done < self.total and now - self._last < 2.0:
            return
        self._last = now
        frac = self.done / self.total if self.total else 1.0
        width = 30
        bar = "#" * int(round(frac * width)) + "-" * (width - int(round(frac * width)))
        left = self.total - self.done
        eta = f", ~{el / self.new * left:.0f} s left" if self.new and left else ""
        line = f"sweep [{bar}] {self.done}/{self.total} runs, {self.failed} failed, {el:.0f} s{eta}"
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=self.stream, flush=True)

    def close(self) -> None:
        if self.enabled and self.tty:
            print(file=self.stream, flush=True)


def _client(scheduler: str | None, workers: int | None, timeout: float):
    """(client, cluster): a Client on ``scheduler``, or on an embedded LocalCluster of ``workers``
    single-threaded worker processes (default: one per core)."""
    import logging

    from distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout=timeout), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} s ({exc})",
                             field="--scheduler") from None
    nw = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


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
            "max_steps": sw.max_steps}


def pending_runs(sw: Sweep, out_dir: Path) -> tuple[list[Run], set[str]]:
    """Runs without a row in the part files, and the ids of those done."""
    t = read_parts(out_dir)
    done = set(t.column("run_id").to_pylist()) if t is not None else set()
    return [r for r in sw.runs if r.run_id not in done], done


def run_sweep(sw: Sweep, out_dir: Path, *, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True, timeout: float = 10.0) -> SweepOutcome:
    """Run every pending run of the sweep on Dask, writing one part file per finished batch."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    from .results import write_json
    write_json(out_dir / "sweep.json", manifest(sw))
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
                    print(f"\narmgen sweep: a batch was lost ({type(exc).__name__}: {exc}); rerun to retry it",
                          file=sys.stderr)
                    continue
                write_part(out_dir, rows, schema)
                computed += len(rows)
                bar.update(len(rows), sum(r["status"] != "ok" for r in rows))
                fut.release()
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
            "grid": [{"name": a.name, "values": list(a.values)} for a in sw.grid],
            "random": ({"method": sw.random_method, "count": sw.random_count, "seed": sw.seed,
                        "axes": [{"name": a.name, "from": a.low, "to": a.high, "log": a.log} for a in sw.random_axes]}
                       if sw.random_axes else None),
            "constraints": sw.constraints, "objective": sw.objective,
            "points": len(sw.points), "runs": len(sw.runs)}


# ----------------------------------------------------------------------------------------------
# analysis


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


def _vec(row, key, n):
    return np.array([row[f"{key}{j + 1}"] for j in range(n)], dtype=float)


def evaluate(sw: Sweep, rows: dict[str, dict]) -> list[dict]:
    """Per point: its axis values, whether every run finished and succeeded, the violated constraints,
    the objective (max over joints of the objective scheme's metric, over the reference's when normalised)."""
    n = sw.study.n
    c, o = sw.constraints, sw.objective
    out = []
    for i, (pt, mp) in enumerate(zip(sw.points, sw.point_runs)):
        res = {"point": i, **pt, "complete": all(rid in rows for rid in mp.values())}
        runs = {s: rows.get(rid) for s, rid in mp.items()}
        ref_row = runs.get("reference")
        by_scheme = {s: r for s, r in runs.items() if s != "reference"}
        if sw.reference:
            by_scheme_all = {**by_scheme, sw.reference: ref_row}
        else:
            by_scheme_all = dict(by_scheme)
        bad = [s for s, r in by_scheme_all.items() if r is None or r["status"] != "ok"]
        viol = []
        if bad:
            viol.append("not ok: " + ", ".join(f"{s} ({'missing' if by_scheme_all[s] is None else by_scheme_all[s]['status']})"
                                               for s in bad))
        else:
            for key in ("peak_tau", "tv_tau"):
                lim = c.get(key)
                if not lim:
                    continue
                for s in c["schemes"]:
                    v = _vec(by_scheme[s], key, n)
                    if "ratio" in lim:
                        r = v / _vec(ref_row, key, n)
                        for j in np.nonzero(r > lim["ratio"])[0]:
                            viol.append(f"{s} {key}{j + 1} = {r[j]:.3g}x reference > {lim['ratio']:g}x")
                    if "max" in lim:
                        for j in np.nonzero(v > lim["max"])[0]:
                            viol.append(f"{s} {key}{j + 1} = {v[j]:.4g} N m > {lim['max']:g}")
            if "order" in c:
                for key in ("Ep", "Ev"):
                    for a, b in zip(c["order"], c["order"][1:]):
                        va, vb = _vec(by_scheme_all[a], key, n), _vec(by_scheme_all[b], key, n)
                        for j in np.nonzero(~(va < vb))[0]:
                            viol.append(f"order: {key}{j + 1} of {a} ({va[j]:.3g}) not below {b} ({vb[j]:.3g})")
            for s, need in c.get("min_reduction", {}).items():
                red = _vec(ref_row, "Ep", n) / np.maximum(_vec(by_scheme[s], "Ep", n), 1e-300)
                for j in range(n):
                    if not red[j] >= need[j]:
                        viol.append(f"{s} E_p reduction joint {j + 1} = {red[j]:.3g}x < {need[j]:g}x")
        obj = math.nan
        orow = by_scheme.get(o["scheme"])
        if orow is not None and orow["status"] == "ok":
            v = _vec(orow, o["metric"], n)
            if o["normalise"]:
                v = v / _vec(ref_row, o["metric"], n) if ref_row is not None and ref_row["status"] == "ok" else v * math.nan
            obj = float(np.max(v))
        res.update(feasible=not viol and res["complete"], violations="; ".join(viol), objective=obj)
        out.append(res)
    return out


def best_point(evals: list[dict]) -> dict | None:
    """The feasible point with the smallest objective (None when no point is feasible)."""
    ok = [e for e in evals if e["feasible"] and math.isfinite(e["objective"])]
    return min(ok, key=lambda e: e["objective"]) if ok else None


def pareto_mask(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Points not dominated (no other point at least as good in both x and y and better in one); minimise both."""
    keep = np.ones(len(x), dtype=bool)
    for i in range(len(x)):
        dom = (x <= x[i]) & (y <= y[i]) & ((x < x[i]) | (y < y[i]))
        keep[i] = not dom.any()
    return keep


def plot_tradeoff(sw: Sweep, rows: dict[str, dict], evals: list[dict], path: Path) -> Path:
    """PNG: worst-joint E_p (rad²) against worst-joint peak |τ| (N m) of every successful run, per scheme;
    Pareto front per scheme as a line, feasible points filled, the best point starred, the reference as x."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .results import atomic_path
    n = sw.study.n
    feas = {e["point"]: e["feasible"] for e in evals}
    best = best_point(evals)
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    nfail = 0
    for k, s in enumerate(sw.schemes):
        pts = [(i, rows.get(mp[s])) for i, mp in enumerate(sw.point_runs)]
        nfail += sum(1 for _, r in pts if r is not None and r["status"] != "ok")
        pts = [(i, r) for i, r in pts if r is not None and r["status"] == "ok"]
        if not pts:
            continue
        x = np.array([np.max(_vec(r, "peak_tau", n)) for _, r in pts])
        y = np.array([np.max(_vec(r, "Ep", n)) for _, r in pts])
        f = np.array([feas[i] for i, _ in pts])
        col = f"C{k}"
        if f.any():
            ax.scatter(x[f], y[f], color=col, s=22, label=f"{s} (feasible)")
        if (~f).any():
            ax.scatter(x[~f], y[~f], facecolors="none", edgecolors=col, s=22, label=f"{s} (infeasible)")
        pm = pareto_mask(x, y)
        order = np.argsort(x[pm])
        ax.plot(x[pm][order], y[pm][order], color=col, lw=1.2, drawstyle="steps-post", label=f"{s} Pareto front")
        if best is not None:
            for i, r in pts:
                if i == best["point"] and s == sw.objective["scheme"]:
                    ax.scatter([np.max(_vec(r, "peak_tau", n))], [np.max(_vec(r, "Ep", n))], marker="*", s=250,
                               color="gold", edgecolors="k", zorder=5, label=f"best ({s}, point {i})")
    if sw.reference:
        refs = [r for r in (rows.get(mp["reference"]) for mp in sw.point_runs) if r is not None and r["status"] == "ok"]
        if refs:
            ax.scatter([np.max(_vec(r, "peak_tau", n)) for r in refs], [np.max(_vec(r, "Ep", n)) for r in refs],
                       marker="x", color="k", s=40, label=sw.reference)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("peak |tau| over the run, worst joint (N m)")
    ax.set_ylabel("E_p over the window, worst joint (rad^2)")
    ax.set_title(f"sweep of {sw.study.name}: accuracy vs torque ({len(sw.points)} points, {nfail} failed runs)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------------------------
# best point as a study file


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v} to TOML")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def to_toml(data: dict, header: str = "") -> str:
    """A small TOML writer for study and robot files: top-level keys, then one ``[table]`` per dict
    and ``[[table]]`` per list of dicts (nested values inline)."""
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    arrays = {k: v for k, v in data.items() if isinstance(v, list) and v and all(isinstance(x, dict) for x in v)}
    for k, v in data.items():
        if k not in tables and k not in arrays:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in tables.items():
        lines += ["", f"[{_toml_key(k)}]"] + [f"{_toml_key(a)} = {_toml_value(b)}" for a, b in v.items()]
    for k, v in arrays.items():
        for item in v:
            lines += ["", f"[[{_toml_key(k)}]]"] + [f"{_toml_key(a)} = {_toml_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"


def _scaled_plant(sw: Sweep, values: dict) -> dict | None:
    """The plant robot file's data with the point's plant axes applied (None when the point leaves it alone)."""
    keys = [k for k in values if k.startswith("plant.") or k == "smoothing"]
    if not keys:
        return None
    data = tomllib.loads(Path(sw.study.plant.source).read_text(encoding="utf-8"))
    links = data["links"]
    for k in keys:
        if k == "smoothing":
            for ln in links:
                ln.setdefault("friction", {})["smoothing"] = float(values[k])
            continue
        for b in _plant_blocks(k, sw.study.n):
            _, lk, fld = b.split(".")
            ln = links[int(lk[4:]) - 1]
            if fld == "mass":
                ln["mass"] = float(ln["mass"]) * values[k]
            elif fld == "a":
                ln["dh"]["a"] = float(ln["dh"]["a"]) * values[k]
            else:
                ln.setdefault("friction", {})[fld] = float(ln.get("friction", {}).get(fld, 0.0)) * values[k]
    data["name"] = f"{data['name']}_sweep"
    return data


def write_best_study(sw: Sweep, best: dict, path: Path) -> Path:
    """Write the best point as a study file (robot references as absolute paths) and check that it loads."""
    from .results import write_text
    path = Path(path).resolve()
    src = Path(sw.study.source)
    data = tomllib.loads(src.read_text(encoding="utf-8"))
    values = {k: best[k] for k in sw.columns}
    d = design_of(sw.study, values)
    data["name"] = f"{sw.study.name}_sweep_best"
    data["description"] = (f"{sw.study.name} with the best point of sweep {sw.source} "
                           f"(point {best['point']}, objective {best['objective']:.4g})")
    data["plant"] = str(Path(sw.study.plant.source).resolve())
    data["model"] = str(Path(sw.study.model.source).resolve())
    plant = _scaled_plant(sw, values)
    if plant is not None:
        ppath = path.with_name(path.stem + "_plant.toml")
        write_text(ppath, to_toml(plant, f"plant of {path.name}: {sw.study.plant.source} with the sweep's factors"))
        data["plant"] = str(ppath)
    L = d["L"]
    data.setdefault("gains", {}).update(Kp=[float(x) for x in d["Kp"]], Kv=[float(x) for x in d["Kv"]])
    design = data.setdefault("design", {})
    design.update(Q=[float(x) for x in np.diag(d["Q"])], R=[float(x) for x in np.diag(d["R"])],
                  epsilon=d["epsilon"], epsilon_tanh=d["epsilon_tanh"], **{"lambda": d["lam"]},
                  L=float(L[0]) if np.all(L == L[0]) else [float(x) for x in L])
    if "disturbance" in values and "disturbance" in data:
        for terms in data["disturbance"]["joints"]:
            for t in terms:
                t["amplitude"] = float(t["amplitude"]) * values["disturbance"]
    head = (f"Written by armgen sweep {sw.source}: the best point meeting the constraints.\n"
            f"Axis values: {json.dumps(values)}\n"
            f"The sweep ran a horizon of {sw.horizon:g} s (window {sw.window[0]:g}-{sw.window[1]:g} s); "
            "[simulation] below is the study's own.")
    write_text(path, to_toml(data, head))
    load_study(path)   # it must load (InputError otherwise)
    return path


# ----------------------------------------------------------------------------------------------
# reports


def write_tables(sw: Sweep, rows: dict[str, dict], evals: list[dict], out_dir: Path) -> None:
    """results.parquet / results.csv (one row per run) and points.csv (one row per point)."""
    import csv
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    from .results import atomic_path, write_text
    schema = row_schema(sw)
    ordered = [rows[r.run_id] for r in sw.runs if r.run_id in rows]
    table = pa.Table.from_pylist([{f.name: r.get(f.name) for f in schema} for r in ordered], schema=schema)
    with atomic_path(out_dir / "results.parquet") as tmp:
        pq.write_table(table, tmp)
    for name, recs in (("results.csv", table.to_pylist()), ("points.csv", evals)):
        buf = io.StringIO()
        if recs:
            w = csv.DictWriter(buf, fieldnames=list(recs[0].keys()))
            w.writeheader()
            w.writerows(recs)
        write_text(out_dir / name, buf.getvalue())


def format_point(sw: Sweep, rows: dict[str, dict], evals: list[dict], i: int) -> str:
    """One point: its axis values, then per scheme E_p, E_v, peak/RMS/TV of τ per joint and the ratios."""
    n = sw.study.n
    e = evals[i]
    mp = sw.point_runs[i]
    vals = ", ".join(f"{k} = {e[k]:.6g}" for k in sw.columns)
    lines = [f"point {i}: {vals}", f"  objective ({sw.objective['scheme']} max_j {sw.objective['metric']}_j"
             + (f"/{sw.reference}" if sw.objective["normalise"] else "") + f"): {e['objective']:.4g}"]
    ref = rows.get(mp.get("reference", ""))
    for s in list(sw.schemes) + ([sw.reference] if sw.reference else []):
        r = rows.get(mp["reference" if s == sw.reference else s])
        if r is None:
            lines.append(f"  {s:<14} not run")
            continue
        if r["status"] != "ok":
            lines.append(f"  {s:<14} {r['status'].upper()}: {r['error']}")
            continue
        cells = []
        for j in range(n):
            k = j + 1
            red = ""
            if ref is not None and ref["status"] == "ok" and s != sw.reference:
                red = f" ({ref[f'Ep{k}'] / max(r[f'Ep{k}'], 1e-300):.3g}x)"
            cells.append(f"j{k}: Ep {r[f'Ep{k}']:.3g}{red} Ev {r[f'Ev{k}']:.3g} peak {r[f'peak_tau{k}']:.4g} "
                         f"rms {r[f'rms_tau{k}']:.4g} tv {r[f'tv_tau{k}']:.4g}")
        lines.append(f"  {s:<14} " + " | ".join(cells) + f"  [{r['wall_time']:.2f} s]")
    return "\n".join(lines)


def summary(sw: Sweep, rows: dict[str, dict], evals: list[dict]) -> str:
    """Per scheme: runs ok/failed, worst-joint E_p median and max, wall time per run; feasible points."""
    n = sw.study.n
    lines = [f"sweep {sw.source}: {len(sw.points)} points, {len(sw.runs)} runs, horizon {sw.horizon:g} s, "
             f"window [{sw.window[0]:g}, {sw.window[1]:g}] s"]
    for s in list(sw.schemes) + ([sw.reference] if sw.reference else []):
        rs = [r for r in rows.values() if r["scheme"] == s]
        ok = [r for r in rs if r["status"] == "ok"]
        bad = len(rs) - len(ok)
        if ok:
            ep = np.array([np.max(_vec(r, "Ep", n)) for r in ok])
            pk = np.array([np.max(_vec(r, "peak_tau", n)) for r in ok])
            wt = np.array([r["wall_time"] for r in ok])
            lines.append(f"  {s:<14} {len(ok)} ok, {bad} failed; worst-joint E_p median {np.median(ep):.3g}, "
                         f"max {ep.max():.3g} rad^2; peak |tau| median {np.median(pk):.4g} N m; "
                         f"{wt.mean():.2f} s per run")
        else:
            lines.append(f"  {s:<14} {len(rs)} runs, none ok")
    nf = sum(e["feasible"] for e in evals)
    lines.append(f"  feasible points: {nf} of {len(evals)}")
    return "\n".join(lines)

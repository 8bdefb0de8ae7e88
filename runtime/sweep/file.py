"""Sweep files: schema, validation and enumeration of the points and runs (``armgen sweep SWEEP.toml``).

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
    order_margin = 0.001                # optional: each at least this fraction below the next (default 0)
    min_reduction = { ffc = [246, 1050] }    # E_p(reference) / E_p(scheme) >= value, per joint
    schemes = ["fbc", "ffc"]            # schemes the torque constraints apply to (default: all swept)

    [objective]                         # the best feasible point minimises
    scheme = "ffc"                      # max over joints of metric_j (/ reference's metric_j if normalise)
    metric = "Ep"                       # Ep or Ev
    normalise = true                    # default true when there is a reference

Axes (``name``). Design constants, absolute values: ``Q`` (Q = value·I), ``Q_e`` and ``Q_de`` (the diagonal
entries of Q weighting e and de, every joint), ``Q_scale`` (the study's Q × value), ``R`` (value·I), ``epsilon`` (eq. 21
ε; also the tanh's ε unless ``epsilon_tanh`` is an axis or the study sets them apart), ``epsilon_tanh``, ``lambda``
(1/s), ``L`` (value·I), ``Kp``, ``Kv`` (value on every joint), ``smoothing`` (the plant's Coulomb smoothing, rad/s,
every link), ``max_steps`` (CVODES step limit, integer), ``sample_time`` (s: sampled-data runs at each value, grid only;
without it a sweep runs sampled when its study's ``[sampling]`` sets a sample time, :mod:`armgen.runtime.sampled.loop`),
``theta0`` (Θ̂(0), every rule), ``theta_max`` and ``rate_limit`` (the sampled law's safeguards,
:data:`armgen.derive.study.SAFEGUARDS`; sampled sweeps only; a value ``inf`` is the safeguard off, the plain law).
The measurement model (:data:`armgen.runtime.sweep.schema.MEASUREMENT_AXES`; grid only, sampled sweeps only; every
scheme, the reference too, is measured the same way at a point): ``encoder_counts`` (an integer ≥ 2, or 0 for exact
q), ``computation_delay`` (``values = [true, false]``; column 1.0 / 0.0), ``velocity_cutoff`` (Hz, a study with the
Butterworth estimator; below the Nyquist frequency at every sample time).
Plant uncertainty, factors on the study's plant: ``plant.mass``, ``plant.length`` (DH ``a``; refused on a URDF
plant, whose origins are numbers), ``plant.viscous``, ``plant.coulomb``, ``plant.friction`` (viscous and
coulomb together), or one link's ``plant.link<i>.<field>``; ``disturbance`` (factor on d(t)). A grid
axis ``plant.<field>`` scales every link by the same factor; a random one samples each link
independently (columns ``plant.link<i>.<field>``). Random axes take ``spread = s`` (factor in
[1 − s, 1 + s]) or ``from``/``to`` (with ``scale = "log"`` for log-uniform).

Run ids are stable: a hash of the study's content, horizon, scheme and the run's axis values.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from armgen.derive.control import registry
from armgen.derive.errors import InputError, shown
from armgen.derive.files import TEXT_LIMIT, check_not_special, read_bounded, read_toml
from armgen.derive.study import (ADAPTIVE, SAFEGUARDS, SCHEMES, Study, check_sample_time, field_error, load_study,
                                 schemes_field)

from armgen.runtime.sweep.schema import SWEEP_FIELDS
from armgen.runtime.sweep.axes import (LENGTH_FIELDS, MAX_POINTS, SENSING_AXES, Axis, _check_table, count_field,
                                       number_field, parse_grid_axis, parse_random_axis, plant_blocks, sample_points,
                                       schema_number)

TOP = SWEEP_FIELDS.keys("")
#: the axes of each group of study settings a controller may read (registry.Controller.uses); every other axis
#: (gains, plant, disturbance, trajectory) changes every closed loop
AXES_OF_GROUP = {"design": {"Q", "Q_scale", "Q_e", "Q_de", "R", "epsilon"},
                 "adaptation": {"epsilon_tanh", "lambda", "L", "theta0", *SAFEGUARDS}}
DEFAULT_MAX_STEPS = SWEEP_FIELDS["max_steps"].default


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
    #: the sweep's identity without the code's fingerprint: the same sweep file, study and robots give the same
    #: one on every armgen version (its folder is this sweep's; its parts' run ids hold the code's)
    definition: str = ""

    @property
    def columns(self) -> list[str]:
        """The axis columns of the results table, in order."""
        return list(self.points[0].keys()) if self.points else []


def _fingerprint(study: Study, horizon: float, window, extra: dict, *, code: bool = True) -> str:
    """sha256 (16 hex digits) of the study's and its robots' files and the run settings, and (``code``) of the code
    that computes the rows: with it, the ids of the runs; without it, the identity of the sweep (its folder)."""
    h = hashlib.sha256()
    urdfs = tuple(f for f in (study.plant.urdf, study.model.urdf) if f)
    for src in (study.source, study.plant.source, study.model.source) + urdfs:
        try:
            h.update(read_bounded(src, TEXT_LIMIT, "robot or study file"))
        except (OSError, InputError):
            h.update(src.encode())
    from armgen.runtime.loop_cache import runtime_fingerprint  # results of other code are not resumed
    # the motions' data (a table beside the study, a DataFrame through the API) by their own sha256
    settings = {"horizon": horizon, "window": list(window), "dt": study.dt,
                "motions": [study.trajectory.fingerprint, study.disturbance.fingerprint], **extra}
    if code:
        settings["code"] = runtime_fingerprint()
    h.update(json.dumps(settings, sort_keys=True).encode())
    return h.hexdigest()[:16]


def run_id(fingerprint: str, scheme: str, values: dict) -> str:
    """Stable id of a run: hash of the sweep's fingerprint, the scheme and the run's axis values."""
    key = json.dumps({"fp": fingerprint, "scheme": scheme, "values": sorted((k, repr(float(v))) for k, v in values.items())})
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def affects(scheme: str, axis: str) -> bool:
    """Whether ``axis`` changes the closed loop of ``scheme``: not when it sets a group of settings the scheme's
    controller does not read (computed torque ignores the design and the adaptation; the H∞ term the adaptation)."""
    uses = registry.law_of(scheme).uses
    return all(axis not in axes or group in uses for group, axes in AXES_OF_GROUP.items())


def load_sweep(path: str | Path) -> Sweep:
    """Load and validate a sweep file; raises :class:`InputError` naming the file and the field."""
    path = Path(path)
    file = str(path)
    check_not_special(path, "sweep file")
    if not path.is_file():
        shipped = sweep_path(str(path)) if path.suffix != ".toml" and "/" not in str(path) else None
        if shipped is None or not shipped.is_file():
            raise InputError("sweep file not found (give a path or a shipped sweep's name, e.g. paper_design)",
                             file=file)
        path, file = shipped, str(shipped)
    data = read_toml(path)
    _check_table(data, "", TOP, file, required=SWEEP_FIELDS.required(""))
    ref = data["study"]
    if not isinstance(ref, str):
        raise field_error("must be a study file path or a shipped study's name", file, "study")
    local = (path.parent / ref)
    try:
        study = load_study(local if local.is_file() else ref)
    except InputError as exc:
        raise field_error(f"cannot load the study: {exc}", file, "study") from None
    n = study.n

    default_schemes = [s for s in study.schemes if s in ADAPTIVE] or list(study.schemes)
    schemes = schemes_field(data.get("schemes", default_schemes), file)
    reference = SWEEP_FIELDS.value("reference", data)
    if not isinstance(reference, str) or (reference and reference not in SCHEMES):
        raise field_error(f"must be a scheme ({', '.join(SCHEMES)}) or \"\" for none (got {shown(reference)})", file,
                          "reference")
    if reference in schemes:
        raise field_error(f"{shown(reference)} is already among the schemes", file, "reference")

    horizon = study.horizon
    window = study.window
    if "horizon" in data:
        horizon = schema_number("horizon", data["horizon"], file, "horizon")
        if horizon < study.period - 1e-12:
            raise field_error(f"must be at least one period of the trajectory ({study.period:g} s; got {horizon:g})",
                              file, "horizon")
        window = (max(0.0, horizon - study.period), horizon)
    max_steps = SWEEP_FIELDS.value("max_steps", data)
    max_steps = count_field(max_steps, file, "max_steps")
    batch = count_field(SWEEP_FIELDS.value("batch", data), file, "batch")

    grid_raw = data.get("grid", [])
    if not isinstance(grid_raw, list):
        raise field_error("must be a list of axes { name, grid, from, to, count } or { name, values }", file, "grid")
    grid = tuple(parse_grid_axis(d, i, n, file) for i, d in enumerate(grid_raw))
    for i, a in enumerate(grid):
        if a.name == "sample_time":   # sampled runs at each value (s): checked against the study's timing
            for v in a.values:
                check_sample_time(study, v, f"grid[{i}].values", file)
    sampled = study.sampling.sample_time is not None or any(a.name == "sample_time" for a in grid)
    names_given = [a.name for a in grid]
    for i, a in enumerate(grid):
        if a.name in SENSING_AXES and not sampled:
            raise field_error(f"axis {shown(a.name)} sets the measurement model of a sampled controller, and this "
                              "sweep runs continuous loops: add a sample_time axis, or sweep a study with a "
                              "[sampling] sample_time", file, f"grid[{i}].name")
        if a.name == "velocity_cutoff":
            _check_cutoffs(study, a, grid, file, i)
        if a.name in SAFEGUARDS and not sampled:
            raise field_error(f"axis {shown(a.name)} is a safeguard of the sampled law, and this sweep runs continuous "
                              "loops: add a sample_time axis, or sweep a study with a [sampling] sample_time",
                              file, f"grid[{i}].name")
        if a.name in ("Q_e", "Q_de") and "Q" in names_given:
            raise field_error(f"axis {shown(a.name)} sets entries of Q, and axis 'Q' sets all of them: give one or the "
                              "other", file, f"grid[{i}].name")

    rnd = data.get("random")
    random_axes: list[Axis] = []
    method, count, seed = "lhs", 0, 0
    if rnd is not None:
        _check_table(rnd, "random", SWEEP_FIELDS.keys("random"), file, required=SWEEP_FIELDS.required("random"))
        method = rnd.get("method", "lhs")
        if method not in ("lhs", "uniform"):
            raise field_error(f"must be 'lhs' or 'uniform' (got {shown(method)})", file, "random.method")
        count = count_field(rnd["count"], file, "random.count", limit=MAX_POINTS)
        seed = rnd.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise field_error(f"must be a non-negative integer (got {shown(seed)})", file, "random.seed")
        if not isinstance(rnd["axes"], list) or not rnd["axes"]:
            raise field_error("must be a non-empty list of axes { name, spread } or { name, from, to }", file,
                              "random.axes")
        for i, d in enumerate(rnd["axes"]):
            random_axes += parse_random_axis(d, i, n, file)
    if not grid and not random_axes:
        raise field_error("the sweep has no axes: give grid = [...] and/or [random]", file, "grid")
    points = math.prod(len(a.values) for a in grid) * (count if random_axes else 1)
    if points > MAX_POINTS:
        raise field_error(f"the sweep has {points:g} points (grid product x random count), above the limit of "
                          f"{MAX_POINTS}: use fewer values or samples", file, "grid" if grid else "random.count")
    names = [a.name for a in grid] + [a.name for a in random_axes]
    for nm in names:
        if names.count(nm) > 1:
            raise field_error(f"axis {shown(nm)} is given twice", file, "grid")

    constraints = _constraints(data.get("constraints", {}), schemes, reference, n, file)
    objective = _objective(data.get("objective", {}), schemes, reference, file)
    fp = _fingerprint(study, horizon, window, {"max_steps": max_steps})
    sw = Sweep(file, study, tuple(schemes), reference, horizon, window, max_steps, batch, grid,
               tuple(random_axes), method, count, int(seed), constraints, objective, fp)
    # the sweep file's content (comments and layout aside), the study's and robots' files and the run settings
    sw.definition = _fingerprint(study, horizon, window, {"max_steps": max_steps,
                                                          "sweep": json.dumps(data, sort_keys=True, default=str)},
                                 code=False)
    _validate_plant_axes(sw, file)
    _enumerate(sw)
    return sw


def _check_cutoffs(study: Study, axis: Axis, grid, file: str, i: int) -> None:
    """A ``velocity_cutoff`` axis needs the study's Butterworth low-pass, and every value below the Nyquist frequency
    at every sample time the sweep runs (InputError naming ``grid[i].name`` / ``grid[i].values``)."""
    from dataclasses import replace

    from armgen.derive.control.estimators import estimator_problem
    if study.sampling.velocity_estimator != "butterworth":
        raise field_error(f"axis 'velocity_cutoff' sets the cut-off of the Butterworth velocity estimator, and the "
                          f"study's velocity_estimator is \"{study.sampling.velocity_estimator}\": sweep a study with "
                          "velocity_estimator = \"butterworth\"", file, f"grid[{i}].name")
    times = next((a.values for a in grid if a.name == "sample_time"), (study.sampling.sample_time,))
    for h in times:
        for v in axis.values:
            problem = estimator_problem(replace(study.sampling, velocity_cutoff=v), h)
            if problem is not None:
                raise field_error(f"velocity_cutoff values {problem[1]}", file, f"grid[{i}].values")


def _constraints(c, schemes, reference, n, file) -> dict:
    _check_table(c, "constraints", SWEEP_FIELDS.keys("constraints"), file)
    out: dict = {}
    for key in ("peak_tau", "tv_tau"):
        if key in c:
            d = _check_table(c[key], f"constraints.{key}", SWEEP_FIELDS.keys(f"constraints.{key}"), file)
            if not d:
                raise field_error("give ratio (× the reference's) and/or max (N m)", file, f"constraints.{key}")
            if "ratio" in d and not reference:
                raise field_error("a ratio needs a reference scheme", file, f"constraints.{key}.ratio")
            out[key] = {k: schema_number(f"constraints.{key}.{k}", v, file, f"constraints.{key}.{k}")
                        for k, v in d.items()}
    allowed = set(schemes) | ({reference} if reference else set())
    if "order" in c:
        order = c["order"]
        if not isinstance(order, list) or len(order) < 2 or any(s not in allowed for s in order):
            raise field_error(f"must be a list of at least two of {', '.join(sorted(allowed))}", file,
                              "constraints.order")
        out["order"] = list(order)
        out["order_margin"] = schema_number("constraints.order_margin",
                                            SWEEP_FIELDS.value("constraints.order_margin", c), file,
                                            "constraints.order_margin")
    elif "order_margin" in c:
        raise field_error("needs constraints.order", file, "constraints.order_margin")
    if "min_reduction" in c:
        if not reference:
            raise field_error("needs a reference scheme", file, "constraints.min_reduction")
        d = _check_table(c["min_reduction"], "constraints.min_reduction", set(schemes), file)
        mr = {}
        for s, v in d.items():
            vals = [v] * n if isinstance(v, (int, float)) and not isinstance(v, bool) else v
            if not isinstance(vals, list) or len(vals) != n:
                raise field_error(f"must be a number or a list of {n} numbers", file, f"constraints.min_reduction.{s}")
            mr[s] = [number_field(x, file, f"constraints.min_reduction.{s}", positive=True) for x in vals]
        out["min_reduction"] = mr
    cs = c.get("schemes", list(schemes))
    if not isinstance(cs, list) or any(s not in schemes for s in cs):
        raise field_error(f"must be a list of the swept schemes ({', '.join(schemes)})", file, "constraints.schemes")
    out["schemes"] = list(cs)
    return out


def _objective(o, schemes, reference, file) -> dict:
    _check_table(o, "objective", SWEEP_FIELDS.keys("objective"), file)
    s = o.get("scheme", schemes[-1])
    if s not in schemes:
        raise field_error(f"must be one of the swept schemes ({', '.join(schemes)}; got {shown(s)})", file,
                          "objective.scheme")
    m = o.get("metric", "Ep")
    if m not in ("Ep", "Ev"):
        raise field_error(f"must be 'Ep' or 'Ev' (got {shown(m)})", file, "objective.metric")
    norm = o.get("normalise", bool(reference))
    if not isinstance(norm, bool):
        raise field_error("must be true or false", file, "objective.normalise")
    if norm and not reference:
        raise field_error("normalise needs a reference scheme", file, "objective.normalise")
    return {"scheme": s, "metric": m, "normalise": norm}


def _validate_plant_axes(sw: Sweep, file: str) -> None:
    """Every axis must change a parameter of a swept closed loop: a plant axis (``plant.*``, ``smoothing``)
    needs its parameters in the plant of every swept scheme but nominal (no friction axis on a
    frictionless plant, no smoothing axis without Coulomb friction; a URDF plant has no DH lengths to scale); a
    compensator constant needs an adaptive scheme among the swept ones; ``disturbance`` needs a non-zero
    disturbance and a scheme that feels it (not nominal)."""
    from armgen.derive.control.closed_loop import plant_robot, robot_functions
    schemes = sorted(set(sw.schemes) | ({sw.reference} if sw.reference else set()))
    fields = {a.name: f"grid[{i}].name" for i, a in enumerate(sw.grid)}
    fields.update({a.name: "random.axes" for a in sw.random_axes})
    if sw.study.plant.is_urdf:
        for a in sw.grid + sw.random_axes:
            if a.name.split(".")[-1] in LENGTH_FIELDS:
                raise field_error(f"axis {shown(a.name)} scales DH lengths, but the plant {sw.study.plant.name} is a "
                                  "URDF robot: its joint origins are numbers, not parameters (vary mass or friction)",
                                  file, fields[a.name])
    params = {s: set(robot_functions(plant_robot(sw.study, s)).params.names) for s in schemes
              if registry.scheme(s).plant == "plant"}
    for a in sw.grid + sw.random_axes:
        fld = fields[a.name]
        for s, names in params.items():
            for blk in plant_blocks(a.name, sw.study.n):
                if blk[len("plant."):] not in names:
                    raise field_error(f"axis {shown(a.name)}: the plant of scheme {s} has no parameter {shown(blk)}",
                                      file, fld)
            if a.name == "smoothing" and not any(n.endswith(".smoothing") for n in names):
                raise field_error(f"axis 'smoothing': the plant of scheme {s} ({sw.study.plant.name}) has no Coulomb "
                                  "friction, so no friction smoothing to vary", file, fld)
        if not any(affects(s, a.name) for s in schemes):
            raise field_error(f"axis {shown(a.name)} changes no swept closed loop: none of {', '.join(schemes)} has "
                              "a controller that reads it (the design's Q, R, epsilon: a compensated law; the "
                              "adaptation's: an adaptive one)", file, fld)
        dist = sw.study.disturbance
        if a.name == "disturbance" and (not params or not (any(dist.joints) or any(dist.offsets))):
            raise field_error("axis 'disturbance' changes no swept closed loop: the study has no disturbance, or "
                              "only the nominal scheme (which has none) is swept", file, fld)


def _enumerate(sw: Sweep) -> None:
    """Points (grid product × random samples, in a fixed order) and the runs they need."""
    grid_pts = [dict(zip([a.name for a in sw.grid], combo)) for combo in itertools.product(*[a.values for a in sw.grid])]
    rnd = sample_points(sw.random_axes, sw.random_method, sw.random_count, sw.seed) if sw.random_axes else [{}]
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

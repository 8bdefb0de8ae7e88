"""Study files: TOML schema, loading and validation.

A study names the plant (actual robot) and the controller's model, the desired trajectory, the
disturbance d(t), gains, design constants, fuzzy rule base, initial state, horizon and integrator
tolerances. Units: s, rad, rad/s, N m. See ``studies/paper.toml`` for a commented example.

Sinusoid sums (trajectory and disturbance): per joint, ``offset + Σ amplitude·f(omega·t + phase)``
with ``f`` = sin or cos (``kind``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Mapping

import numpy as np

from armgen.derive.control import registry
from armgen.derive.errors import InputError, shown
from armgen.derive.files import check_not_special, read_toml
from armgen.derive.mechanics.robot import (MAX_MAGNITUDE, NAME_RULE, Robot, is_file, load_robot, resolve_robot,
                                           valid_name)

SCHEMES = tuple(registry.SCHEMES)           # every scheme a study may list (derive/control/registry.py)
CONTROLLERS = tuple(registry.CONTROLLERS)   # the laws the schemes use and export writes
DEFAULT_SAMPLE_TIME = 1e-3                         # s: export's sample time unless a flag or [sampling] gives one
#: the discrete-time safeguards of the sampled law ([design], off when absent; :mod:`armgen.derive.codegen.export`):
#: theta_max (projection bound on every Θ̂ entry, hence |ρ| ≤ theta_max, rad/s²) and rate_limit (the adaptation's
#: forcing L_i ξ_i ‖s‖ limited to ξ_i·rate_limit, rad/s³)
SAFEGUARDS = ("theta_max", "rate_limit")
ADAPTIVE = registry.adaptive_schemes()
TOP = {"name", "description", "plant", "model", "schemes", "trajectory", "disturbance", "gains", "design",
       "fuzzy", "initial", "simulation", "sampling"}
PRECISIONS = ("double", "float")             # scalar type of the sampled controller (the exported C's)
PLANT_INTEGRATORS = ("radau", "cvodes")      # how a sampled run crosses a sample (runtime/sampled/plant_step.py)
VELOCITY_SOURCES = ("measured", "difference")  # what the sampled controller reads as dq (measurement model)
DEFAULT_TORQUE_BOUND_RATIO = 3.0
DEFAULT_MAX_RULES = 1000
# fuzzy.max_rules may not exceed this: Θ̂ and L hold one number per rule, and an adaptive closed loop has 2n + rules
# states (at most 2·12 + 20,000 = 20,024). It admits 5 labels over 6 inputs (15,625 rules); the UR5 study has 729.
MAX_RULES_LIMIT = 20_000
MAX_VALUES = 200_000_000      # output samples × closed-loop states kept in memory (1.6 GB of float64)
# CVODES tolerances: below 1e-14 (a hundred ulps of 1) its error test cannot pass in double; above 1e-2 the
# results are not worth the name
MIN_TOL, MAX_TOL = 1e-14, 1e-2
# fuzzy.sigma: below this the law's exponents (z − c)²/(2σ²) and derivatives (z − c)/σ² overflow to ±inf for an
# input within MAX_MAGNITUDE = 1e12 of a centre (below ~1e-154, 1/σ² itself), and the memberships become NaN
MIN_SIGMA = 1e-140


@dataclass(frozen=True)
class Sinusoid:
    """amplitude·f(omega·t + phase), f = sin or cos; omega in rad/s."""

    amplitude: float
    omega: float
    phase: float = 0.0
    kind: str = "sin"


@dataclass(frozen=True)
class SinusoidSum:
    """Per joint: offset + Σ terms; ``joints[j]`` is the tuple of terms of joint j."""

    offsets: tuple[float, ...]
    joints: tuple[tuple[Sinusoid, ...], ...]

    def series(self, t, sin, cos, constant) -> tuple[list, list, list]:
        """The one formula of a sinusoid sum: per joint, its value, first and second time derivative at ``t``, with
        the ``sin`` and ``cos`` given (NumPy's on arrays, CasADi's on symbols) and ``constant`` making a number of
        ``t``'s kind. :meth:`values` and :meth:`expressions` are its NumPy and CasADi forms; the export's example
        writes the same sums term by term in C (``templates/export_main.c.j2``)."""
        vals, d1, d2 = [], [], []
        for j, terms in enumerate(self.joints):
            v, a, b = constant(self.offsets[j]), constant(0), constant(0)
            for s in terms:
                arg = s.omega * t + s.phase
                f, df = (sin(arg), cos(arg)) if s.kind == "sin" else (cos(arg), -sin(arg))
                v, a, b = v + s.amplitude * f, a + s.amplitude * s.omega * df, b - s.amplitude * s.omega**2 * f
            vals.append(v)
            d1.append(a)
            d2.append(b)
        return vals, d1, d2

    def values(self, t) -> np.ndarray:
        """Value, first and second time derivative at time(s) t (s): array (3, n, len(t))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.array(self.series(t, np.sin, np.cos, lambda c: np.full(t.shape, float(c))))

    def expressions(self, t) -> tuple:
        """Value, first and second time derivative at symbolic time ``t`` (CasADi MX or SX), each an n-vector."""
        import casadi as ca
        return tuple(ca.vertcat(*part) for part in self.series(t, ca.sin, ca.cos, type(t)))


@dataclass(frozen=True)
class FuzzySpec:
    """Fuzzy rule base: inputs (names like q1, dq1), Gaussian label centres and width σ."""

    inputs: tuple[str, ...]
    centres: tuple[float, ...]
    sigma: float
    max_rules: int = DEFAULT_MAX_RULES

    @property
    def rules(self) -> int:
        """Number of rules of the full grid: labels ** inputs."""
        return len(self.centres) ** len(self.inputs)


@dataclass(frozen=True)
class Sampling:
    """The study's ``[sampling]`` table: how a sampled-data run (and the export's verification) runs.

    ``sample_time`` (s): the controller's sample time H, or None for continuous runs (``armgen export``
    then uses 0.001 s); ``precision``: the controller's scalar type (``float`` runs the exported float
    build); ``torque_bound_ratio``: the export's verification fails when peak |τ| or the total variation of
    τ exceed this multiple of the uncompensated loop's at the same sample time; ``integrator``: how the
    continuous plant is integrated from sample to sample (``radau``: compiled fixed-step Radau IIA;
    ``cvodes``: CVODES at the study's tolerances restarted every sample, the reference).

    The measurement model (off by default; :mod:`armgen.runtime.sampled.measurement`): ``encoder_counts`` per
    revolution quantise q (to the nearest count, 2π/counts rad); ``velocity`` = "measured" (dq itself, plus
    Gaussian noise of standard deviation ``velocity_noise`` rad/s drawn from ``noise_seed``) or "difference"
    (the backward difference of the measured q over one sample); ``computation_delay``: τ_k is applied from
    t_{k+1} (one sample late; zero torque over the first sample).
    """

    sample_time: float | None = None
    precision: str = "double"
    torque_bound_ratio: float = DEFAULT_TORQUE_BOUND_RATIO
    integrator: str = "radau"
    encoder_counts: float | None = None
    velocity: str = "measured"
    velocity_noise: float | None = None
    noise_seed: int = 0
    computation_delay: bool = False

    @property
    def measurement(self) -> bool:
        """Whether the measurement model is on (any of its fields given): the controller then reads q_meas,
        dq_meas, and the CSV gains their columns."""
        return (self.encoder_counts is not None or self.velocity != "measured" or self.velocity_noise is not None
                or self.computation_delay)


@dataclass(frozen=True)
class Study:
    """A validated study. Matrices are numpy arrays; ``Q`` is 2n x 2n, ``R`` n x n (diagonal)."""

    name: str
    plant: Robot
    model: Robot
    schemes: tuple[str, ...]
    trajectory: SinusoidSum
    period: float
    disturbance: SinusoidSum
    Kp: np.ndarray
    Kv: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    epsilon: float
    epsilon_tanh: float
    lam: float
    L: np.ndarray            # per-rule adaptation gains, length = fuzzy.rules
    theta0: np.ndarray       # Θ̂(0), length = fuzzy.rules
    fuzzy: FuzzySpec
    q0: np.ndarray
    dq0: np.ndarray
    horizon: float
    dt: float
    window: tuple[float, float]
    rtol: float
    atol: float
    source: str = "<memory>"
    sampling: Sampling = Sampling()
    theta_max: float | None = None     # projection bound of the sampled law: every Θ̂ entry in [−theta_max, theta_max]
    rate_limit: float | None = None    # rate limit of the sampled law's adaptation: ξ_i·min(L_i‖s‖, rate_limit)
    description: str = ""
    warnings: tuple[str, ...] = field(default=(), compare=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.plant.n

    def with_design(self, **changes) -> "Study":
        """A copy with some fields replaced (re-validated where it matters: P of eq. 21)."""
        s = replace(self, **changes)
        from armgen.derive.control.hinf import solve_riccati
        solve_riccati(s.A, s.B, s.Q, s.R, s.epsilon)
        return s

    @property
    def A(self) -> np.ndarray:
        """A = [[0, I], [−Kp, −Kv]] of the error dynamics (docs/conventions.md §4)."""
        return error_dynamics(self.Kp, self.Kv)[0]

    @property
    def B(self) -> np.ndarray:
        """B = [0; I]."""
        return error_dynamics(self.Kp, self.Kv)[1]

    @property
    def safeguards(self) -> dict:
        """The sampled law's discrete-time safeguards, {name: value} for each of :data:`SAFEGUARDS` (None: off)."""
        return {k: getattr(self, k) for k in SAFEGUARDS}


# ---------------------------------------------------------------------------------------------- changes
#: Keys that select what kind of table they are in (a table whose other keys then mean something else, or
#: nothing): a change that sets one replaces its whole table instead of merging into it. Table (dotted path) →
#: its kind keys; a new kind of table (e.g. a trajectory given by a file instead of sinusoids) declares its key
#: here. No table of today's schema has one.
KIND_KEYS: dict[str, frozenset[str]] = {}
#: Keys that state one quantity two ways: a change that sets one drops the other from its table.
EXCLUSIVE_KEYS = {"simulation.horizon": "simulation.periods", "simulation.periods": "simulation.horizon"}


@dataclass(frozen=True)
class Merged:
    """What :func:`merge_changes` made: the new study data, the dotted keys it set (in order) with their values,
    and the dotted keys whose old values it dropped (a table replaced by a kind key, an exclusive partner)."""

    data: dict
    set: dict
    dropped: tuple[str, ...]


def _leaves(changes: Mapping, prefix: str = "") -> list[tuple[str, object]]:
    """(dotted key, value) of every leaf of ``changes``: a table value (a Mapping) is a set of changes to the
    keys under it; anything else, a list included, is a value."""
    out = []
    for key, value in changes.items():
        if not isinstance(key, str) or not key:
            raise InputError(f"keys must be non-empty strings (got {key!r})", field=prefix.rstrip(".") or "changes")
        dotted = prefix + key
        if isinstance(value, Mapping):
            out += _leaves(value, dotted + ".")
        else:
            out.append((dotted, value))
    return out


def dotted_changes(changes: Mapping) -> dict:
    """``changes`` as {dotted key: value}, tables flattened (:func:`merge_changes`); InputError for a key given
    twice or a key that is not a non-empty string."""
    given: dict[str, object] = {}
    for key, value in _leaves(changes):
        if key in given:
            raise InputError("is given twice (as a dotted key and inside a table)", field=key)
        given[key] = value
    return given


def merge_changes(data: Mapping, changes: Mapping) -> Merged:
    """Apply ``changes`` to parsed study ``data`` (left unchanged) by the one rule of every change to a study
    (:meth:`armgen.Study.replace`, a sweep's best point):

    - a key is a dotted path of the file (``"design.L"``); a table value merges key by key into the table it
      names, nested tables likewise (``{"design": {"L": 1.0}}`` is ``{"design.L": 1.0}``: Q, R, ε stay);
    - any other value, a list included, replaces the value at its path (tables on the way are created);
    - a key of :data:`KIND_KEYS` replaces its whole table (its other old keys dropped), and a key of
      :data:`EXCLUSIVE_KEYS` drops its partner (``simulation.horizon`` drops ``simulation.periods``);
    - nothing else changes. A key given twice (``"design.L"`` and ``{"design": {"L": …}}``) is refused.

    Raises :class:`InputError` naming the key for a key through a value that is not a table."""
    import copy
    given = dotted_changes(changes)
    new = copy.deepcopy(dict(data))
    dropped: list[str] = []
    for key in given:
        table, _, leaf = key.rpartition(".")
        if leaf in KIND_KEYS.get(table, ()):
            node = _table_at(new, table, key)
            dropped += [f"{table}.{k}" for k in node]
            node.clear()
    for key, value in given.items():
        table, _, leaf = key.rpartition(".")
        node = _table_at(new, table, key) if table else new
        node[leaf] = value
        partner = EXCLUSIVE_KEYS.get(key)
        if partner is not None and partner not in given:
            if node.pop(partner.rpartition(".")[2], None) is not None:
                dropped.append(partner)
    return Merged(new, given, tuple(dict.fromkeys(dropped)))


def _table_at(data: dict, table: str, key: str) -> dict:
    """The table at dotted path ``table`` of ``data`` (created as needed); InputError naming ``key`` when a value
    that is not a table is in the way."""
    node = data
    parts = table.split(".")
    for i, part in enumerate(parts):
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise InputError(f"{'.'.join(parts[:i + 1])!r} is not a table of the study, so {key!r} cannot be set",
                             field=key)
        node = nxt
    return node


def error_dynamics(Kp, Kv) -> tuple[np.ndarray, np.ndarray]:
    """A = [[0, I], [−diag(Kp), −diag(Kv)]] and B = [0; I] of the error dynamics (docs/conventions.md §4), per-joint
    gains."""
    n = len(Kp)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(Kp), -np.diag(Kv)]])
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    return A, B


def shipped_study_path(name: str) -> Path:
    """Path of a study file shipped with armgen (``studies/<name>.toml``)."""
    return Path(str(resources.files("armgen.studies") / f"{name}.toml"))


def field_error(msg, file, field_, where=None):
    """The :class:`InputError` of a bad field ``field_`` of ``file`` (shared by the study and sweep parsers)."""
    return InputError(msg, file=file, where=where, field=field_)


def _num(v, file, name, low=-math.inf, strict_low=False, high=math.inf):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise field_error(f"must be a number (got {shown(v)})", file, name)
    try:
        v = float(v)
    except OverflowError:  # an int beyond the float range
        v = math.inf if v > 0 else -math.inf
    if not math.isfinite(v):
        raise field_error(f"must be finite (got {shown(v)})", file, name)
    if abs(v) > MAX_MAGNITUDE:
        raise field_error(f"must be at most {MAX_MAGNITUDE:g} in magnitude (got {v:g})", file, name)
    if v < low or (strict_low and v == low) or v > high:
        lo = f"> {low:g}" if strict_low else f"≥ {low:g}"
        rng = lo if high == math.inf else f"in {'(' if strict_low else '['}{low:g}, {high:g}]"
        raise field_error(f"must be {rng} (got {v:g})", file, name)
    return v


def table_field(d, name, allowed, file, required=(), *, unknown_msg="unknown field"):
    """``d`` if it is a table of keys from ``allowed`` holding every key of ``required``, else InputError.

    The first unknown key (sorted) is named as the field; ``unknown_msg`` begins the message and may
    name it too as ``{key}`` (the sweep file's wording; the key as :func:`shown` echoes it)."""
    if not isinstance(d, dict):
        raise field_error(f"must be a table (got {shown(d)})", file, name)
    unknown = sorted(str(k) for k in d if k not in allowed)
    if unknown:
        raise field_error(f"{unknown_msg.format(key=shown(unknown[0]))}; allowed: {', '.join(sorted(allowed))}", file,
                          f"{name}.{unknown[0]}" if name else unknown[0])
    for r in required:
        if r not in d:
            raise field_error("missing (required)", file, f"{name}.{r}" if name else r)
    return d


def schemes_field(schemes, file, name="schemes") -> list:
    """A non-empty list of distinct schemes from :data:`SCHEMES`, else InputError."""
    if not isinstance(schemes, list) or not schemes:
        raise field_error(f"must be a non-empty list of schemes from {', '.join(SCHEMES)}", file, name)
    for s in schemes:
        if s not in SCHEMES:
            raise field_error(f"unknown scheme {shown(s)}; allowed: {', '.join(SCHEMES)}", file, name)
    if len(set(schemes)) != len(schemes):
        raise field_error("lists a scheme twice", file, name)
    return schemes


def _vec(v, n, file, name, low=-math.inf, strict_low=False, scalar_ok=True):
    """A scalar (broadcast, if allowed) or a list of n numbers."""
    if scalar_ok and isinstance(v, (int, float)) and not isinstance(v, bool):
        return np.full(n, _num(v, file, name, low, strict_low))
    if not isinstance(v, list) or len(v) != n:
        got = f"{len(v)} entries" if isinstance(v, list) else repr(v)
        what = f"a number or a list of {n} numbers" if scalar_ok else f"a list of {n} numbers"
        raise field_error(f"must be {what} (got {got})", file, name)
    return np.array([_num(x, file, f"{name}[{i}]", low, strict_low) for i, x in enumerate(v)])


def _sinusoids(d, n, file, name) -> SinusoidSum:
    d = table_field(d, name, {"offset", "joints"}, file, required=("joints",))
    joints = d["joints"]
    if not isinstance(joints, list) or len(joints) != n:
        raise field_error(f"must be a list of {n} lists of terms, one per joint", file, f"{name}.joints")
    out = []
    for j, terms in enumerate(joints):
        if not isinstance(terms, list):
            raise field_error("must be a list of terms {amplitude, omega, phase, kind}", file, f"{name}.joints[{j}]")
        ts = []
        for k, t in enumerate(terms):
            tn = f"{name}.joints[{j}][{k}]"
            t = table_field(t, tn, {"amplitude", "omega", "phase", "kind"}, file, required=("amplitude", "omega"))
            kind = t.get("kind", "sin")
            if kind not in ("sin", "cos"):
                raise field_error(f"must be sin or cos (got {shown(kind)})", file, f"{tn}.kind")
            ts.append(Sinusoid(_num(t["amplitude"], file, f"{tn}.amplitude"),
                               _num(t["omega"], file, f"{tn}.omega", 0.0),
                               _num(t.get("phase", 0.0), file, f"{tn}.phase"), kind))
        out.append(tuple(ts))
    offsets = _vec(d.get("offset", 0.0), n, file, f"{name}.offset")
    return SinusoidSum(tuple(float(o) for o in offsets), tuple(out))


def resolve_study(ref: str | Path) -> Path:
    """Find a study file: a path, or the name of a shipped study."""
    p = Path(ref)
    check_not_special(p, "study file")
    if is_file(p):
        return p
    if p.suffix != ".toml" and "/" not in str(ref):
        s = shipped_study_path(str(ref))
        if is_file(s):
            return s
    raise InputError("study file not found (give a path or the name of a shipped study, e.g. 'paper')",
                     file=str(ref))


def load_study(ref: str | Path = "paper", *, strict: bool = False) -> Study:
    """Load and validate a study file (a path or a shipped study's name; default: the paper's study).

    Robot files are resolved relative to the study file, then as shipped robot names.
    Raises :class:`InputError` naming the file and the field.
    """
    path = resolve_study(ref)
    data = read_toml(path)
    return study_from_dict(data, source=str(path), strict=strict, base=path.parent)


def study_from_dict(data: dict, *, source: str = "<memory>", strict: bool = False,
                    base: Path | None = None, robots: Mapping[str, Robot] | None = None) -> Study:
    """Validate a parsed study file (see ``studies/paper.toml`` for the schema).

    ``robots`` may give the validated ``plant`` and/or ``model`` robot instead of loading the file the study
    names (a what-if on a changed robot, :meth:`armgen.Study.replace`)."""
    f = source
    table_field(data, "", TOP, f, required=("name", "plant", "model", "trajectory", "gains"))
    name = data["name"]
    if not valid_name(name):
        raise field_error(f"must be a name of {NAME_RULE} (got {shown(name)})", f, "name")
    given = dict(robots or {})
    robots = {}
    for key in ("plant", "model"):
        if key in given:
            robots[key] = given[key]
            continue
        if not isinstance(data[key], str) or not data[key]:
            raise field_error(f"must be a robot file path or a shipped robot's name (got {shown(data[key])})", f, key)
        try:  # a robot that is not there is the study's error; a bad robot file is the robot file's
            path = resolve_robot(data[key], base, exclude=Path(source))
        except InputError as exc:
            raise field_error(f"{shown(data[key])}: {exc.reason}", f, key) from None
        robots[key] = load_robot(path, strict=strict)
    plant, model = robots["plant"], robots["model"]
    if plant.name == model.name and replace(model, source=plant.source) != plant:
        raise field_error(f"{shown(data['model'])} and the plant {shown(data['plant'])} are different robots with "
                          f"the same name {shown(plant.name)} (robot names prefix the generated functions): rename one",
                          f, "model")
    n = plant.n
    if model.n != n:
        raise field_error(f"has {model.n} joints but the plant has {n}", f, "model")
    schemes = schemes_field(data.get("schemes", list(registry.DEFAULT_SCHEMES)), f)

    tr = table_field(data["trajectory"], "trajectory", {"period", "offset", "joints"}, f, required=("period", "joints"))
    period = _num(tr["period"], f, "trajectory.period", 0.0, strict_low=True)
    trajectory = _sinusoids({k: v for k, v in tr.items() if k != "period"}, n, f, "trajectory")
    dist = data.get("disturbance", {"joints": [[] for _ in range(n)]})
    disturbance = _sinusoids(dist, n, f, "disturbance")

    g = table_field(data["gains"], "gains", {"Kp", "Kv"}, f, required=("Kp", "Kv"))
    Kp = _vec(g["Kp"], n, f, "gains.Kp", 0.0, strict_low=True)
    Kv = _vec(g["Kv"], n, f, "gains.Kv", 0.0, strict_low=True)

    d = table_field(data.get("design", {}), "design", {"Q", "R", "epsilon", "epsilon_tanh", "lambda", "L", "theta0",
                                                       *SAFEGUARDS}, f)
    Q = np.diag(_vec(d.get("Q", 1000.0), 2 * n, f, "design.Q", 0.0, strict_low=True))
    R = np.diag(_vec(d.get("R", 0.05), n, f, "design.R", 0.0, strict_low=True))
    epsilon = _num(d.get("epsilon", 20.0), f, "design.epsilon", 0.0, strict_low=True)
    epsilon_tanh = _num(d.get("epsilon_tanh", epsilon), f, "design.epsilon_tanh", 0.0, strict_low=True)
    lam = _num(d.get("lambda", 1.0), f, "design.lambda", 0.0)
    safeguards = {k: _num(d[k], f, f"design.{k}", 0.0, strict_low=True) for k in SAFEGUARDS if k in d}

    fz = table_field(data.get("fuzzy", {}), "fuzzy", {"inputs", "centres", "sigma", "max_rules"}, f)
    default_inputs = [v for j in range(1, n + 1) for v in (f"q{j}", f"dq{j}")]
    inputs = fz.get("inputs", default_inputs)
    allowed_inputs = set(default_inputs)
    if not isinstance(inputs, list) or not inputs:
        raise field_error(f"must be a non-empty list of names from {', '.join(default_inputs)}", f, "fuzzy.inputs")
    for x in inputs:
        if not isinstance(x, str) or x not in allowed_inputs:
            raise field_error(f"unknown input {shown(x)}; allowed: {', '.join(default_inputs)}", f, "fuzzy.inputs")
    if len(set(inputs)) != len(inputs):
        raise field_error("lists an input twice", f, "fuzzy.inputs")
    centres = fz.get("centres", [-1.0, -0.5, 0.0, 0.5, 1.0])
    if not isinstance(centres, list) or not centres:
        raise field_error("must be a non-empty list of numbers", f, "fuzzy.centres")
    centres = tuple(_num(c, f, f"fuzzy.centres[{i}]") for i, c in enumerate(centres))
    sigma = _num(fz.get("sigma", 0.2124), f, "fuzzy.sigma", 0.0, strict_low=True)
    if sigma < MIN_SIGMA:
        raise field_error(f"must be in [{MIN_SIGMA:g}, {MAX_MAGNITUDE:g}] (got {sigma:g}): a smaller σ makes the "
                          "memberships' exponents (z − c)²/(2σ²) overflow, and the fuzzy law NaN", f, "fuzzy.sigma")
    max_rules = fz.get("max_rules", DEFAULT_MAX_RULES)
    if isinstance(max_rules, bool) or not isinstance(max_rules, int) or not 1 <= max_rules <= MAX_RULES_LIMIT:
        raise field_error(f"must be an integer in [1, {MAX_RULES_LIMIT}] (got {shown(max_rules)}; Θ̂ and L hold one "
                          "number per rule, each a state of the closed loop)", f, "fuzzy.max_rules")
    fuzzy = FuzzySpec(tuple(inputs), centres, sigma, max_rules)
    M = fuzzy.rules
    # checked for every study, adaptive schemes or not: design.L and design.theta0 hold one number per rule
    if M > max_rules:
        raise field_error(f"the full grid of {len(centres)} labels over {len(inputs)} inputs has {M} rules, above "
                          f"fuzzy.max_rules = {max_rules}: use fewer fuzzy.inputs (e.g. only the dq's) or fewer "
                          f"fuzzy.centres, or raise fuzzy.max_rules (at most {MAX_RULES_LIMIT})", f, "fuzzy.inputs")
    L = _vec(d.get("L", 1e6), M, f, "design.L", 0.0)
    theta0 = _vec(d.get("theta0", 0.0), M, f, "design.theta0")

    ini = table_field(data.get("initial", {}), "initial", {"q0", "dq0"}, f)
    q0 = _vec(ini.get("q0", 0.0), n, f, "initial.q0")
    dq0 = _vec(ini.get("dq0", 0.0), n, f, "initial.dq0")

    sim = table_field(data.get("simulation", {}), "simulation", {"horizon", "periods", "dt", "window", "rtol", "atol"},
                      f)
    if "horizon" in sim and "periods" in sim:
        raise field_error("give either simulation.horizon (s) or simulation.periods, not both", f, "simulation.horizon")
    if "periods" in sim:
        horizon = _num(sim["periods"], f, "simulation.periods", 1.0) * period
        if horizon > MAX_MAGNITUDE:
            raise field_error(f"gives a horizon of {horizon:g} s, beyond {MAX_MAGNITUDE:g} s", f, "simulation.periods")
    else:
        horizon = _num(sim.get("horizon", 20 * period), f, "simulation.horizon", 0.0, strict_low=True)
    dt = _num(sim.get("dt", 0.01), f, "simulation.dt", 0.0, strict_low=True)
    window = sim.get("window", [horizon - period, horizon])
    rtol = _num(sim.get("rtol", 1e-8), f, "simulation.rtol", MIN_TOL, high=MAX_TOL)
    atol = _num(sim.get("atol", 1e-8), f, "simulation.atol", MIN_TOL, high=MAX_TOL)
    sampling = _sampling(data.get("sampling", {}), f)
    study = Study(name, plant, model, tuple(schemes), trajectory, period, disturbance, Kp, Kv, Q, R, epsilon,
                  epsilon_tanh, lam, L, theta0, fuzzy, q0, dq0, horizon, dt, (0.0, 0.0), rtol, atol,
                  source=f, description=str(data.get("description", "")),
                  warnings=plant.warnings + model.warnings, sampling=sampling, **safeguards)
    study = check_timing(study, window)
    if sampling.sample_time is not None:
        check_sample_time(study, sampling.sample_time, "sampling.sample_time", file=f)
    problems = frequency_problems(study, sampling.sample_time)
    if strict and problems:
        fld, msg = problems[0]
        raise field_error(f"{msg} (a warning, an error under strict checking)", f, fld)
    return replace(study, warnings=study.warnings + tuple(f"field '{fld}': {msg}" for fld, msg in problems))


def frequency_problems(study: Study, sample_time: float | None = None, *, grid: bool = True) -> list[tuple[str, str]]:
    """(field, message) for the highest-frequency term of the trajectory and of the disturbance when its frequency
    ω/2π is above 1/(2 dt), the highest the output grid shows (the CSV and metrics alias it), or, for a run sampled
    every ``sample_time`` = H s, above 1/(10 H) (fewer than 10 samples per cycle: the zero-order hold distorts it).
    ``grid=False`` leaves out the output grid's. Warnings, errors under strict checking."""
    out = []
    for name, sums in (("trajectory", study.trajectory), ("disturbance", study.disturbance)):
        terms = [(t.omega, f"{name}.joints[{j}][{k}].omega") for j, ts in enumerate(sums.joints)
                 for k, t in enumerate(ts) if t.amplitude != 0.0]
        if not terms:
            continue
        omega, fld = max(terms)
        hz = omega / (2 * math.pi)
        if grid and hz > 1 / (2 * study.dt):
            out.append((fld, f"{hz:.4g} Hz (omega {omega:g} rad/s) is above 1/(2 dt) = {1 / (2 * study.dt):.4g} Hz, "
                             f"the highest frequency the output grid of simulation.dt = {study.dt:g} s shows (the CSV "
                             "and the metrics alias it): choose a smaller simulation.dt"))
        if sample_time is not None and hz > 1 / (10 * sample_time):
            out.append((fld, f"{hz:.4g} Hz (omega {omega:g} rad/s) is above 1/(10 H) = {1 / (10 * sample_time):.4g} "
                             f"Hz for the sample time H = {sample_time:g} s (fewer than 10 samples per cycle: the "
                             "zero-order hold distorts it): choose a smaller sample time"))
    return out


def _sampling(d, f) -> Sampling:
    """The ``[sampling]`` table (see :class:`Sampling`); H is checked against the timing later."""
    d = table_field(d, "sampling", {"sample_time", "precision", "torque_bound_ratio", "integrator", "encoder_counts",
                                    "velocity", "velocity_noise", "noise_seed", "computation_delay"}, f)
    precision = d.get("precision", "double")
    if precision not in PRECISIONS:
        raise field_error(f"must be one of {', '.join(PRECISIONS)} (got {shown(precision)})", f, "sampling.precision")
    integrator = d.get("integrator", "radau")
    if integrator not in PLANT_INTEGRATORS:
        raise field_error(f"must be one of {', '.join(PLANT_INTEGRATORS)} (got {shown(integrator)})", f,
                          "sampling.integrator")
    velocity = d.get("velocity", "measured")
    if velocity not in VELOCITY_SOURCES:
        raise field_error(f"must be one of {', '.join(VELOCITY_SOURCES)} (got {shown(velocity)})", f,
                          "sampling.velocity")
    counts = d.get("encoder_counts")
    if counts is not None:
        counts = _num(counts, f, "sampling.encoder_counts", 0.0, strict_low=True)
    noise = d.get("velocity_noise")
    if noise is not None:
        noise = _num(noise, f, "sampling.velocity_noise", 0.0)
        if velocity == "difference":
            raise field_error("applies to a measured velocity (velocity = \"measured\"); a differenced velocity "
                              "carries the encoder's quantisation instead", f, "sampling.velocity_noise")
    seed = d.get("noise_seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise field_error(f"must be a non-negative integer (got {shown(seed)})", f, "sampling.noise_seed")
    delay = d.get("computation_delay", False)
    if not isinstance(delay, bool):
        raise field_error(f"must be true or false (got {shown(delay)})", f, "sampling.computation_delay")
    h = d.get("sample_time")
    return Sampling(None if h is None else _num(h, f, "sampling.sample_time", 0.0, strict_low=True), precision,
                    _num(d.get("torque_bound_ratio", DEFAULT_TORQUE_BOUND_RATIO), f, "sampling.torque_bound_ratio",
                         0.0, strict_low=True), integrator, counts, velocity, noise, seed, delay)


def check_sample_time(study: Study, h, field_: str, file: str | None = None) -> float:
    """The controller sample time H (s) if it is usable with ``study``, else an InputError naming ``field_``:
    H must be a finite number > 0, at most a tenth of the trajectory period, and divide the output step dt
    (the CSV keeps dt; every dt/H-th sample is written)."""
    if isinstance(h, bool) or not isinstance(h, (int, float)) or not math.isfinite(h) or not h > 0:
        raise field_error(f"must be a finite number of seconds > 0 (got {shown(h)})", file, field_)
    h = float(h)
    if h > study.period / 10:
        raise field_error(f"must be at most a tenth of the trajectory period ({study.period / 10:g} s; got {h:g})",
                          file, field_)
    ratio = study.dt / h
    if abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise field_error(f"must divide the output step simulation.dt = {study.dt:g} s (got {h:g}: dt/H = "
                          f"{ratio:.6g}); the CSV keeps dt and writes every (dt/H)-th sample", file, field_)
    return h


def check_timing(study: Study, window=None) -> Study:
    """Validate horizon, output step and evaluation window against the trajectory period, and P of eq. 21."""
    f = study.source
    horizon, period, dt = study.horizon, study.period, study.dt
    if not math.isfinite(horizon) or horizon > MAX_MAGNITUDE:
        raise field_error(f"must be at most {MAX_MAGNITUDE:g} s (got {horizon:g})", f, "simulation.horizon")
    if horizon < period - 1e-12:
        raise field_error(f"horizon {horizon:g} s is shorter than one period of the trajectory ({period:g} s)", f,
                          "simulation.horizon")
    if dt > period / 10:
        raise field_error(f"must be at most a tenth of the period ({period / 10:g} s; got {dt:g})", f, "simulation.dt")
    too_many = memory_problem(study, horizon)
    if too_many:
        raise field_error(f"{too_many}: choose a larger dt or a shorter horizon", f, "simulation.dt")
    window = study.window if window is None else window
    if not isinstance(window, (list, tuple)) or len(window) != 2:
        raise field_error("must be [t0, t1] in seconds", f, "simulation.window")
    t0, t1 = (_num(w, f, "simulation.window") for w in window)
    if not (0.0 <= t0 < t1 <= horizon + 1e-9):
        raise field_error(f"[{t0:g}, {t1:g}] must satisfy 0 ≤ t0 < t1 ≤ horizon = {horizon:g} s", f,
                          "simulation.window")
    if t1 - t0 < 2 * dt:
        raise field_error(f"must span at least two output steps ({2 * dt:g} s)", f, "simulation.window")
    study = replace(study, window=(t0, min(t1, horizon)))
    if any(registry.controller_of(s).compensated for s in study.schemes):
        from armgen.derive.control.hinf import solve_riccati  # raises InputError naming ε, R and Q
        try:  # solvable? (double precision suffices to tell; generation solves it correctly rounded)
            solve_riccati(study.A, study.B, study.Q, study.R, study.epsilon, exact=False)
        except InputError as exc:
            raise InputError(exc.reason, file=f, field="design") from None
    return study


def memory_problem(study: Study, horizon: float) -> str | None:
    """Why ``horizon`` s at the study's output step would keep too many numbers in memory (None: fine)."""
    states = 2 * study.n + (study.fuzzy.rules if any(s in ADAPTIVE for s in study.schemes) else 0)
    samples = horizon / study.dt + 1
    if samples * states <= MAX_VALUES:
        return None
    return (f"{samples:.3g} output samples of {states} states over {horizon:g} s at dt = {study.dt:g} s are "
            f"{samples * states:.3g} numbers, above {MAX_VALUES:g}")


def _fmt(v) -> str:
    return "[" + ", ".join(f"{float(x):g}" for x in v) + "]"


def measurement_text(sm: Sampling) -> str:
    """The measurement model of ``sm`` in words (for summaries and table headings)."""
    parts = [f"encoder {sm.encoder_counts:g} counts/rev" if sm.encoder_counts is not None else "q exact"]
    if sm.velocity == "difference":
        parts.append("dq by backward difference")
    else:
        parts.append(f"dq measured with noise {sm.velocity_noise or 0.0:g} rad/s (seed {sm.noise_seed})")
    if sm.computation_delay:
        parts.append("one-sample computation delay")
    return ", ".join(parts)


def describe_study(study: Study) -> str:
    """A human-readable summary of a study."""
    lines = [
        f"study {study.name} ({study.source}): plant {study.plant.name}, model {study.model.name}, "
        f"{study.n} joints",
        f"  schemes: {', '.join(study.schemes)}",
        f"  horizon {study.horizon:g} s ({study.horizon / study.period:g} periods of {study.period:g} s), "
        f"output step {study.dt:g} s, window [{study.window[0]:g}, {study.window[1]:g}] s",
        f"  Kp {_fmt(study.Kp)}, Kv {_fmt(study.Kv)}; Q diag {_fmt(np.diag(study.Q))}, R diag "
        f"{_fmt(np.diag(study.R))}, epsilon {study.epsilon:g} (tanh {study.epsilon_tanh:g}), lambda {study.lam:g}, "
        f"L {_fmt(np.unique(study.L))}",
        f"  fuzzy: inputs {', '.join(study.fuzzy.inputs)}, {len(study.fuzzy.centres)} labels, sigma "
        f"{study.fuzzy.sigma:g}, {study.fuzzy.rules} rules",
    ]
    sm = study.sampling
    lines.append(f"  sampling: {'continuous' if sm.sample_time is None else f'H = {sm.sample_time:g} s'}, "
                 f"precision {sm.precision}, plant integrator {sm.integrator}, torque bound ratio "
                 f"{sm.torque_bound_ratio:g}")
    if sm.measurement:
        lines.append(f"  measurement model: {measurement_text(sm)}")
    guards = [f"{k} {v:g}" for k, v in study.safeguards.items() if v is not None]
    if guards:
        lines.append(f"  safeguards of the sampled law: {', '.join(guards)}")
    lines += [f"  warning: {w}" for w in study.warnings]
    return "\n".join(lines)

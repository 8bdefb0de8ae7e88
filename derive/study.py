"""Study files: TOML schema, loading and validation.

A study names the plant (actual robot) and the controller's model, the desired trajectory, the
disturbance d(t), gains, design constants, fuzzy rule base, initial state, horizon and integrator
tolerances. Units: s, rad, rad/s, N m. See ``studies/paper.toml`` for a commented example.

The trajectory and the disturbance are motions (:mod:`armgen.derive.motions`): sums of sinusoids, tables of
samples, waypoints, torque steps and noise; how each table of the file becomes one is in
:mod:`armgen.derive.motion_fields` and docs/motions.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Mapping

import numpy as np

from armgen.derive.control import registry
from armgen.derive.control.estimators import ESTIMATORS, POSITION_ESTIMATORS, estimator_problem
from armgen.derive.errors import InputError, cut, shown
from armgen.derive.fields import Field, FieldTable, check_number, check_table, field_error
from armgen.derive.files import check_not_special, is_file, read_toml
from armgen.derive.mechanics.locate import locate_robot
from armgen.derive.mechanics.robot import MAX_MAGNITUDE, NAME_RULE, Robot, load_located, valid_name
from armgen.derive.motions import Motion, Sinusoid, SinusoidSum  # noqa: F401 - re-exported: a study's motion kinds

SCHEMES = tuple(registry.SCHEMES)           # every scheme a study may list (derive/control/registry.py)
CONTROLLERS = tuple(registry.CONTROLLERS)   # the laws the schemes use and export writes
DEFAULT_SAMPLE_TIME = 1e-3                         # s: export's sample time unless a flag or [sampling] gives one
#: the discrete-time safeguards of the sampled law ([design], off when absent; :mod:`armgen.derive.codegen.export`):
#: theta_max (projection bound on every Θ̂ entry, hence |ρ| ≤ theta_max, rad/s²) and rate_limit (the adaptation's
#: forcing L_i ξ_i ‖s‖ limited to ξ_i·rate_limit, rad/s³)
SAFEGUARDS = ("theta_max", "rate_limit")
ADAPTIVE = registry.adaptive_schemes()
PRECISIONS = ("double", "float")             # scalar type of the sampled controller (the exported C's)
PLANT_INTEGRATORS = ("radau", "cvodes")      # how a sampled run crosses a sample (runtime/sampled/plant_step.py)
VELOCITY_SOURCES = ("measured", "difference")  # what the sampled controller reads as dq (measurement model)
DEFAULT_TORQUE_BOUND_RATIO = 3.0
DEFAULT_TORQUE_FLOOR = 0.01
DEFAULT_MAX_RULES = 1000
# fuzzy.max_rules may not exceed this: Θ̂ and L hold one number per rule, and an adaptive closed loop has 2n + rules
# states (at most 2·12 + 20,000 = 20,024). It admits 5 labels over 6 inputs (15,625 rules); the UR5 study has 729.
MAX_RULES_LIMIT = 20_000
MAX_VALUES = 200_000_000      # output samples × closed-loop states kept in memory (1.6 GB of float64)
# CVODES tolerances: below 1e-14 (a hundred ulps of 1) its error test cannot pass in double; above 1e-2 the
# results are not worth the name
MIN_TOL, MAX_TOL = 1e-14, 1e-2

#: every field of a study file (:mod:`armgen.derive.fields`): the validator below reads its keys, ranges and
#: defaults from here, and documents list it
STUDY_FIELDS = FieldTable("study", (
    Field("name", "text", f"the study's name, a C identifier prefix ({NAME_RULE})"),
    Field("description", "text", "free text", default=""),
    Field("plant", "file", "the actual robot: a robot file beside the study, or a shipped or zoo robot's name "
          "(armgen robots)"),
    Field("model", "file", "the controller's model of the robot (same joints as the plant)"),
    Field("schemes", "list", "the schemes to run (derive/control/registry.py)", default=list(registry.DEFAULT_SCHEMES)),
    Field("trajectory", "table", "the desired trajectory q_d(t): sinusoids (joints), a table of samples (file) or "
          "waypoints; docs/motions.md"),
    Field("trajectory.period", "number", "the motion's period (required with joints; with a file: the data are "
          "periodic with it); the default window is the last period", "s", low=0.0, strict_low=True, default=None),
    Field("trajectory.offset", "numbers", "sinusoids: constant part per joint", "rad", size="n", default=0.0),
    Field("trajectory.joints", "list", "sinusoids: per joint, a list of terms {amplitude, omega, phase, kind}",
          default=None),
    Field("trajectory.file", "file", "samples: a CSV (beside the study) with columns t, q_d<j> and optional dq_d<j>, "
          "ddq_d<j> (t from 0, increasing); through the API also an array or a DataFrame", default=None),
    Field("trajectory.cutoff", "number", "samples without dq_d, ddq_d: the smoothing spline's cut-off", "Hz",
          low=0.0, strict_low=True, default=10.0),
    Field("trajectory.waypoints", "list", "point to point: the waypoints, one list of n positions each", "rad",
          default=None),
    Field("trajectory.times", "list", "point to point: the time of each waypoint, from 0 (else from velocity and "
          "acceleration)", "s", default=None),
    Field("trajectory.velocity", "numbers", "point to point without times: the velocity limit per joint (default the "
          "plant's)", "rad/s", low=0.0, strict_low=True, size="n", default=None),
    Field("trajectory.acceleration", "numbers", "point to point without times: the acceleration limit per joint "
          "(default the plant's)", "rad/s²", low=0.0, strict_low=True, size="n", default=None),
    Field("trajectory.profile", "choice", "point to point: quintic segments (zero velocity and acceleration at each "
          "waypoint) or trapezoidal velocity", choices=("quintic", "trapezoidal"), default="quintic"),
    Field("disturbance", "table", "external torque d(t) on the plant: sinusoids, steps, noise and a torque table, "
          "summed (none by default)", default=None),
    Field("disturbance.offset", "numbers", "constant part per joint", "N m", size="n", default=0.0),
    Field("disturbance.joints", "list", "per joint, a list of sinusoid terms {amplitude, omega, phase, kind}",
          default=None),
    Field("disturbance.steps", "list", "torque steps: a list of {time (s), size (N m per joint)}", default=None),
    Field("disturbance.noise", "table", "seeded band-limited noise: {std (N m per joint), cutoff (Hz), seed, "
          "components}", default=None),
    Field("disturbance.noise.std", "numbers", "the noise's standard deviation per joint", "N m", low=0.0, size="n"),
    Field("disturbance.noise.cutoff", "number", "the highest frequency of the noise", "Hz", low=0.0,
          strict_low=True),
    Field("disturbance.noise.seed", "integer", "the noise's seed (NumPy PCG64)", low=0, default=0),
    Field("disturbance.noise.components", "integer", "sinusoids making the noise (equally spaced up to the cut-off)",
          low=1, high=10000, default=64),
    Field("disturbance.file", "file", "a torque table: CSV with columns t, d<j> (N m; linear between samples)",
          default=None),
    Field("gains", "table", "the computed-torque gains"),
    Field("gains.Kp", "numbers", "position gain per joint", "1/s²", low=0.0, strict_low=True, size="n"),
    Field("gains.Kv", "numbers", "velocity gain per joint", "1/s", low=0.0, strict_low=True, size="n"),
    Field("design", "table", "the compensators' design constants", default={}),
    Field("design.Q", "numbers", "the diagonal of Q in eq. 21 (4 x 4 for two joints)", low=0.0, strict_low=True,
          size="2n", default=1000.0),
    Field("design.R", "numbers", "the diagonal of R in eq. 21 and of the H∞ term R⁻¹s", low=0.0, strict_low=True,
          size="n", default=0.05),
    Field("design.epsilon", "number", "ε of eq. 21", low=0.0, strict_low=True, default=20.0),
    Field("design.epsilon_tanh", "number", "ε of the fuzzy term's tanh (default: design.epsilon)", low=0.0,
          strict_low=True, default=None),
    Field("design.lambda", "number", "the adaptation's leakage λ", "1/s", low=0.0, default=1.0),
    Field("design.L", "numbers", "the adaptation gain, one per rule", low=0.0, size="rules", default=1e6),
    Field("design.theta0", "numbers", "Θ̂(0), one per rule", size="rules", default=0.0),
    Field("design.theta_max", "number", "sampled law: every Θ̂ entry projected onto [−theta_max, theta_max] (off "
          "when absent)", "rad/s²", low=0.0, strict_low=True, default=None),
    Field("design.rate_limit", "number", "sampled law: each rule's adaptation forcing limited to rate_limit (off when "
          "absent)", "rad/s³", low=0.0, strict_low=True, default=None),
    Field("fuzzy", "table", "the fuzzy system: Gaussian labels on a full rule grid", default={}),
    Field("fuzzy.inputs", "list", "the fuzzy inputs, names q<j> and dq<j> (default: every q and dq)", default=None),
    Field("fuzzy.centres", "list", "the labels' centres, the same for every input", "rad or rad/s",
          default=[-1.0, -0.5, 0.0, 0.5, 1.0]),
    Field("fuzzy.sigma", "number", "the labels' width σ", "rad or rad/s", low=0.0, strict_low=True, default=0.2124),
    Field("fuzzy.max_rules", "integer", "the most rules the grid may have", low=1, high=MAX_RULES_LIMIT,
          default=DEFAULT_MAX_RULES),
    Field("initial", "table", "the initial state", default={}),
    Field("initial.q0", "numbers", "q(0) per joint (default 0; q_d(0) for a file or waypoints)", "rad", size="n",
          default=0.0),
    Field("initial.dq0", "numbers", "dq(0) per joint (default 0; dq_d(0) for a file or waypoints)", "rad/s",
          size="n", default=0.0),
    Field("simulation", "table", "the horizon, output step and integrator tolerances", default={}),
    Field("simulation.horizon", "number", "simulated time (default 20 periods, or the whole motion of a file or "
          "waypoints; not with periods)", "s", low=0.0,
          strict_low=True, default=None),
    Field("simulation.periods", "number", "simulated time in trajectory periods (not with horizon)", low=1.0,
          default=None),
    Field("simulation.dt", "number", "the output step of CSVs and figures", "s", low=0.0, strict_low=True,
          default=0.01),
    Field("simulation.window", "list", "[t0, t1], the window of the metrics (default: the last period of a periodic "
          "motion, else the whole run)", "s",
          default=None),
    Field("simulation.rtol", "number", "CVODES's relative tolerance", low=MIN_TOL, high=MAX_TOL, default=1e-8),
    Field("simulation.atol", "number", "CVODES's absolute tolerance", low=MIN_TOL, high=MAX_TOL, default=1e-8),
    Field("sampling", "table", "sampled-data runs and the export's verification (continuous when absent)",
          default={}),
    Field("sampling.sample_time", "number", "the controller's sample time H (continuous when absent)", "s", low=0.0,
          strict_low=True, default=None),
    Field("sampling.precision", "choice", "the controller's scalar type", choices=PRECISIONS, default="double"),
    Field("sampling.torque_bound_ratio", "number", "the export's verification fails when peak |τ| or its total "
          "variation exceed this many times the uncompensated loop's", low=0.0, strict_low=True,
          default=DEFAULT_TORQUE_BOUND_RATIO),
    Field("sampling.torque_floor", "number", "the ratio bounds apply to a joint with an effort limit only when the "
          "uncompensated loop's peak |τ| is at least this fraction of it", low=0.0, high=1.0,
          default=DEFAULT_TORQUE_FLOOR),
    Field("sampling.integrator", "choice", "how the plant crosses a sample", choices=PLANT_INTEGRATORS,
          default="radau"),
    Field("sampling.encoder_counts", "number", "encoder counts per revolution quantising q (off when absent)",
          low=0.0, strict_low=True, default=None),
    Field("sampling.velocity", "choice", "what the controller reads as dq", choices=VELOCITY_SOURCES,
          default="measured"),
    Field("sampling.velocity_noise", "number", "standard deviation of the measured velocity's noise", "rad/s",
          low=0.0, default=None),
    Field("sampling.noise_seed", "integer", "the noise's seed", low=0, default=0),
    Field("sampling.computation_delay", "flag", "τ_k applied one sample late", default=False),
    Field("sampling.velocity_estimator", "choice", "the controller's velocity estimated from the encoder's q "
          "(none: the law uses the measured dq; needs velocity = \"difference\")", choices=ESTIMATORS,
          default="none"),
    Field("sampling.velocity_cutoff", "number", "butterworth: the low-pass's cut-off, below the Nyquist frequency "
          "1/(2H)", "Hz", low=0.0, strict_low=True, default=None),
    Field("sampling.estimator_alpha", "number", "alpha_beta: the position gain α (0 < α < 2)", low=0.0,
          strict_low=True, default=None),
    Field("sampling.estimator_beta", "number", "alpha_beta: the velocity gain β (0 < β < 4 − 2α)", low=0.0,
          strict_low=True, default=None),
    Field("sampling.observer_bandwidth", "number", "observer: the bandwidth of the model-based observer's error "
          "(its three poles at exp(−2π f H)), below the Nyquist frequency 1/(2H)", "Hz", low=0.0, strict_low=True,
          default=None),
    Field("sampling.position_estimate", "flag", "the law reads the estimator's position q̂ instead of the encoder's "
          "q (an estimator with a position state: observer or alpha_beta)", default=False),
))
#: the fields of one sinusoid term of trajectory.joints and disturbance.joints
TERM_FIELDS = FieldTable("sinusoid term", (
    Field("amplitude", "number", "the term's amplitude (rad for the trajectory, N m for the disturbance)"),
    Field("omega", "number", "its angular frequency", "rad/s", low=0.0),
    Field("phase", "number", "its phase", "rad", default=0.0),
    Field("kind", "choice", "sin or cos", choices=("sin", "cos"), default="sin"),
))
TOP = STUDY_FIELDS.keys("")
# fuzzy.sigma: below this the law's exponents (z − c)²/(2σ²) and derivatives (z − c)/σ² overflow to ±inf for an
# input within MAX_MAGNITUDE = 1e12 of a centre (below ~1e-154, 1/σ² itself), and the memberships become NaN
MIN_SIGMA = 1e-140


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
    t_{k+1} (one sample late; zero torque over the first sample). ``velocity_estimator`` ("butterworth" with
    ``velocity_cutoff`` Hz, "alpha_beta" with ``estimator_alpha``, ``estimator_beta``, "observer" with
    ``observer_bandwidth`` Hz: the nominal model driven by the law's torque; "none": off) makes the
    controller estimate its dq from the encoder's q (:mod:`armgen.derive.control.estimators`; needs
    velocity = "difference"); ``position_estimate`` makes it read the estimator's q̂ in place of the encoder's q
    wherever the law reads q (an estimator with a position state: "observer" or "alpha_beta").

    ``torque_floor``: for a joint with an effort limit, the verification bounds its peak |τ| by the limit and
    applies the ratio bounds only when the uncompensated loop's peak |τ_j| is at least this fraction of the limit
    (a wrist torque of a fraction of a per cent of its limit is no sign of chattering, whatever its ratio).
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
    torque_floor: float = DEFAULT_TORQUE_FLOOR
    velocity_estimator: str = "none"
    velocity_cutoff: float | None = None
    estimator_alpha: float | None = None
    estimator_beta: float | None = None
    observer_bandwidth: float | None = None
    position_estimate: bool = False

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
    trajectory: Motion
    period: float            # s: the motion's period; for a motion that does not repeat, its duration
    disturbance: Motion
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
    periodic: bool = True    # whether the desired motion repeats with ``period``
    shortest_segment: float | None = None   # s: a waypoint motion's shortest segment (the sample time's bound)

    @property
    def cycle(self) -> float:
        """The length (s) over which E_p is reported in turn: the period of a periodic motion, else the window's
        length."""
        return self.period if self.periodic else self.window[1] - self.window[0]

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
#: here: the trajectory's ``file`` and ``waypoints``.
KIND_KEYS: dict[str, frozenset[str]] = {"trajectory": frozenset({"file", "waypoints"})}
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


def value_text(value) -> str:
    """A changed value as a study label shows it: numbers in at most 6 significant digits, exponents without ``+``
    or leading zeros (``1e6``, ``2.5e-3``), lists and tables element by element, strings quoted."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        text = f"{value:.6g}"
        if "e" in text:
            mantissa, exp = text.split("e")
            text = f"{mantissa}e{int(exp)}"
        return text
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(value_text(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {value_text(v)}" for k, v in value.items()) + "}"
    return shown(value)


def study_label(name: str, changes: Mapping | None = None) -> str:
    """The study's name and what :meth:`armgen.Study.replace` changed, one ``key = value`` per dotted key
    (``paper + design.L = 1e6, gains.Kp = [90, 80]``; each value cut to 100 characters); ``name`` alone when
    nothing changed."""
    if not changes:
        return name
    return f"{name} + " + ", ".join(f"{k} = {cut(value_text(v))}" for k, v in changes.items())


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


#: the checks of :mod:`armgen.derive.fields`, under the names the study's and the sweep's parsers use
_num = check_number
table_field = check_table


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

    Robot names are resolved beside the study file, then in the current folder, then as shipped robots, then in
    the model zoo (:func:`armgen.derive.mechanics.locate.locate_robot`).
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
    S = STUDY_FIELDS
    S.table("", data, f)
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
            raise field_error(f"must be a robot file path or a shipped robot's name, or a zoo robot's (got "
                              f"{shown(data[key])})", f, key)
        try:  # a robot that is not there is the study's error; a bad robot file is the robot file's
            found = locate_robot(data[key], base, exclude=Path(source))
        except InputError as exc:
            raise field_error(f"{shown(data[key])}: {exc.reason}", f, key) from None
        robots[key] = replace(load_located(found, strict=strict), found=found.text(data[key]))
    plant, model = robots["plant"], robots["model"]
    if plant.name == model.name and replace(model, source=plant.source) != plant:
        raise field_error(f"{shown(data['model'])} and the plant {shown(data['plant'])} are different robots with "
                          f"the same name {shown(plant.name)} (robot names prefix the generated functions): rename one",
                          f, "model")
    n = plant.n
    if model.n != n:
        raise field_error(f"has {model.n} joints but the plant has {n}", f, "model")
    schemes = schemes_field(S.value("schemes", data), f)

    from armgen.derive import motion_fields
    tr = S.table("trajectory", data["trajectory"], f)
    motion = motion_fields.trajectory(tr, n, f, base, plant, S, TERM_FIELDS)
    period, trajectory = motion.period, motion.motion
    dist = S.table("disturbance", S.value("disturbance", data, default={}), f)
    disturbance = motion_fields.disturbance(dist, n, f, base, S, TERM_FIELDS)

    g = S.table("gains", data["gains"], f)
    Kp, Kv = (S.numbers(name, g, n, f) for name in ("gains.Kp", "gains.Kv"))

    d = S.table("design", S.value("design", data), f)
    Q = np.diag(S.numbers("design.Q", d, 2 * n, f))
    R = np.diag(S.numbers("design.R", d, n, f))
    epsilon = S.number("design.epsilon", d, f)
    epsilon_tanh = S.number("design.epsilon_tanh", d, f, default=epsilon)
    lam = S.number("design.lambda", d, f)
    safeguards = {k: S.number(f"design.{k}", d, f) for k in SAFEGUARDS if k in d}

    fz = S.table("fuzzy", S.value("fuzzy", data), f)
    default_inputs = [v for j in range(1, n + 1) for v in (f"q{j}", f"dq{j}")]
    inputs = S.value("fuzzy.inputs", fz, default=default_inputs)
    allowed_inputs = set(default_inputs)
    if not isinstance(inputs, list) or not inputs:
        raise field_error(f"must be a non-empty list of names from {', '.join(default_inputs)}", f, "fuzzy.inputs")
    for x in inputs:
        if not isinstance(x, str) or x not in allowed_inputs:
            raise field_error(f"unknown input {shown(x)}; allowed: {', '.join(default_inputs)}", f, "fuzzy.inputs")
    if len(set(inputs)) != len(inputs):
        raise field_error("lists an input twice", f, "fuzzy.inputs")
    centres = S.value("fuzzy.centres", fz)
    if not isinstance(centres, list) or not centres:
        raise field_error("must be a non-empty list of numbers", f, "fuzzy.centres")
    centres = tuple(_num(c, f, f"fuzzy.centres[{i}]") for i, c in enumerate(centres))
    sigma = S.number("fuzzy.sigma", fz, f)
    if sigma < MIN_SIGMA:
        raise field_error(f"must be in [{MIN_SIGMA:g}, {MAX_MAGNITUDE:g}] (got {sigma:g}): a smaller σ makes the "
                          "memberships' exponents (z − c)²/(2σ²) overflow, and the fuzzy law NaN", f, "fuzzy.sigma")
    max_rules = S.value("fuzzy.max_rules", fz)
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
    L = S.numbers("design.L", d, M, f)
    theta0 = S.numbers("design.theta0", d, M, f)

    ini = S.table("initial", S.value("initial", data), f)
    start = [0.0, 0.0] if isinstance(trajectory, SinusoidSum) else \
        [[float(v) for v in row] for row in trajectory.values(0.0)[:2, :, 0]]   # q_d(0), dq_d(0) of data, waypoints
    q0, dq0 = (S.numbers(name, ini, n, f, default=d) for name, d in zip(("initial.q0", "initial.dq0"), start))

    sim = S.table("simulation", S.value("simulation", data), f)
    if "horizon" in sim and "periods" in sim:
        raise field_error("give either simulation.horizon (s) or simulation.periods, not both", f, "simulation.horizon")
    end = trajectory.end
    if "periods" in sim:
        horizon = S.number("simulation.periods", sim, f) * period
        if horizon > MAX_MAGNITUDE:
            raise field_error(f"gives a horizon of {horizon:g} s, beyond {MAX_MAGNITUDE:g} s", f, "simulation.periods")
    else:
        horizon = S.number("simulation.horizon", sim, f, default=20 * period if end is None else end)
    for what, m, fld in (("desired motion's data", trajectory, "simulation.periods" if "periods" in sim else
                          "simulation.horizon"), ("disturbance's torque table", disturbance, "simulation.horizon")):
        problem = motion_fields.horizon_problem(m, horizon, what)
        if problem:
            raise field_error(f"{problem}: choose a shorter horizon or longer data", f, fld)
    dt = S.number("simulation.dt", sim, f)
    window = S.value("simulation.window", sim,
                     default=[horizon - period, horizon] if motion.periodic else [0.0, horizon])
    rtol, atol = (S.number(name, sim, f) for name in ("simulation.rtol", "simulation.atol"))
    sampling = _sampling(S.value("sampling", data), f)
    study = Study(name, plant, model, tuple(schemes), trajectory, period, disturbance, Kp, Kv, Q, R, epsilon,
                  epsilon_tanh, lam, L, theta0, fuzzy, q0, dq0, horizon, dt, (0.0, 0.0), rtol, atol,
                  source=f, description=str(S.value("description", data)),
                  warnings=plant.warnings + model.warnings, sampling=sampling, periodic=motion.periodic,
                  shortest_segment=motion.shortest_segment, **safeguards)
    study = check_timing(study, window)
    if sampling.sample_time is not None:
        check_sample_time(study, sampling.sample_time, "sampling.sample_time", file=f)
    problems = (list(motion.warnings) + frequency_problems(study, sampling.sample_time) + limit_problems(study))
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
    for name, motion in (("trajectory", study.trajectory), ("disturbance", study.disturbance)):
        terms = [(t.omega, sums.field or f"{name}.joints[{j}][{k}].omega")
                 for sums in motion.sinusoid_sums for j, ts in enumerate(sums.joints)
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


@dataclass(frozen=True)
class LimitApproach:
    """How close joint ``joint`` (1-based) of the desired motion comes to its plant's limits over one period:
    ``lowest`` and ``highest`` q_d (rad or m) and when (s), the largest |dq_d| and |ddq_d| and when, and the
    limits."""

    joint: int
    lowest: float
    t_lowest: float
    highest: float
    t_highest: float
    fastest: float
    t_fastest: float
    quickest: float
    t_quickest: float
    limits: object   # armgen.derive.mechanics.robot.JointLimits

    def problems(self) -> list[str]:
        """What crosses a limit (one line each; empty when nothing does)."""
        lim, out = self.limits, []
        if lim.lower is not None and self.lowest < lim.lower:
            out.append(f"joint {self.joint}: q_d reaches {self.lowest:.6g} at t = {self.t_lowest:.4g} s, below its "
                       f"lower limit {lim.lower:g}")
        if lim.upper is not None and self.highest > lim.upper:
            out.append(f"joint {self.joint}: q_d reaches {self.highest:.6g} at t = {self.t_highest:.4g} s, above its "
                       f"upper limit {lim.upper:g}")
        if lim.velocity is not None and self.fastest > lim.velocity:
            out.append(f"joint {self.joint}: |dq_d| reaches {self.fastest:.6g} at t = {self.t_fastest:.4g} s, above "
                       f"its velocity limit {lim.velocity:g}")
        if lim.acceleration is not None and self.quickest > lim.acceleration:
            out.append(f"joint {self.joint}: |ddq_d| reaches {self.quickest:.6g} at t = {self.t_quickest:.4g} s, "
                       f"above its acceleration limit {lim.acceleration:g}")
        return out

    def text(self) -> str:
        """The closest approach to each limit given, for descriptions."""
        lim, parts = self.limits, []
        if lim.lower is not None:
            parts.append(f"{self.lowest - lim.lower:+.4g} above the lower limit")
        if lim.upper is not None:
            parts.append(f"{lim.upper - self.highest:+.4g} below the upper limit")
        if lim.velocity is not None:
            parts.append(f"peak |dq_d| {100 * self.fastest / lim.velocity:.3g} % of the velocity limit")
        if lim.acceleration is not None:
            parts.append(f"peak |ddq_d| {100 * self.quickest / lim.acceleration:.3g} % of the acceleration limit")
        return f"joint {self.joint}: " + ("; ".join(parts) if parts else "no limits given")


def limit_approaches(study: Study, samples_per_cycle: int = 200) -> list[LimitApproach]:
    """Per joint, the desired motion's closest approach to the plant's position and velocity limits over one period
    (sampled at least ``samples_per_cycle`` times per cycle of its fastest term, and 4001 times per period)."""
    fastest = max([t.omega for ss in study.trajectory.sinusoid_sums for ts in ss.joints for t in ts] + [0.0])
    count = max(4001, int(math.ceil(study.period * fastest / (2 * math.pi) * samples_per_cycle)) + 1)
    t = np.linspace(0.0, study.period, count)
    breaks = getattr(study.trajectory, "breaks", None)
    if breaks is not None:   # a table's samples and a profile's phases: the extremes of a spline are near them
        mids = (breaks[:-1] + breaks[1:]) / 2
        t = np.unique(np.concatenate([t, breaks, mids, breaks[:-1] + np.diff(breaks) / 4,
                                      breaks[:-1] + 3 * np.diff(breaks) / 4]))
        t = t[(t >= 0.0) & (t <= study.period)]
    q_d, dq_d, ddq_d = study.trajectory.values(t)
    out = []
    for j, link in enumerate(study.plant.links):
        lo, hi, fast = int(np.argmin(q_d[j])), int(np.argmax(q_d[j])), int(np.argmax(np.abs(dq_d[j])))
        quick = int(np.argmax(np.abs(ddq_d[j])))
        out.append(LimitApproach(j + 1, float(q_d[j, lo]), float(t[lo]), float(q_d[j, hi]), float(t[hi]),
                                 float(abs(dq_d[j, fast])), float(t[fast]), float(abs(ddq_d[j, quick])),
                                 float(t[quick]), link.limits))
    return out


def limit_problems(study: Study) -> list[tuple[str, str]]:
    """(field, message) for every position, velocity or acceleration limit of the plant the desired motion crosses
    (:func:`limit_approaches`). Warnings, errors under strict checking."""
    return [("trajectory", line) for a in limit_approaches(study) for line in a.problems()]


def _sampling(d, f) -> Sampling:
    """The ``[sampling]`` table (see :class:`Sampling`; its fields: :data:`STUDY_FIELDS`); H is checked against the
    timing later."""
    S = STUDY_FIELDS
    d = S.table("sampling", d, f)
    precision, integrator, velocity = (S.choice(f"sampling.{key}", d, f) for key in ("precision", "integrator",
                                                                                       "velocity"))
    counts = d.get("encoder_counts")
    if counts is not None:
        counts = S.number("sampling.encoder_counts", d, f)
    noise = d.get("velocity_noise")
    if noise is not None:
        noise = S.number("sampling.velocity_noise", d, f)
        if velocity == "difference":
            raise field_error("applies to a measured velocity (velocity = \"measured\"); a differenced velocity "
                              "carries the encoder's quantisation instead", f, "sampling.velocity_noise")
    seed = S.value("sampling.noise_seed", d)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise field_error(f"must be a non-negative integer (got {shown(seed)})", f, "sampling.noise_seed")
    delay = S.value("sampling.computation_delay", d)
    if not isinstance(delay, bool):
        raise field_error(f"must be true or false (got {shown(delay)})", f, "sampling.computation_delay")
    h = d.get("sample_time")
    estimator = S.choice("sampling.velocity_estimator", d, f)
    gains = {key: (S.number(f"sampling.{key}", d, f) if d.get(key) is not None else None)
             for key in ("velocity_cutoff", "estimator_alpha", "estimator_beta", "observer_bandwidth")}
    _check_estimator(estimator, velocity, gains, f)
    position = S.value("sampling.position_estimate", d)
    if not isinstance(position, bool):
        raise field_error(f"must be true or false (got {shown(position)})", f, "sampling.position_estimate")
    if position and estimator not in POSITION_ESTIMATORS:
        allowed = " or ".join(f'"{e}"' for e in POSITION_ESTIMATORS)
        raise field_error(f"needs an estimator with a position state (velocity_estimator = {allowed}; got "
                          f'"{estimator}")', f, "sampling.position_estimate")
    sampling = Sampling(None if h is None else S.number("sampling.sample_time", d, f), precision,
                        S.number("sampling.torque_bound_ratio", d, f), integrator, counts, velocity, noise, seed,
                        delay, S.number("sampling.torque_floor", d, f), estimator, **gains,
                        position_estimate=position)
    if sampling.sample_time is not None:
        problem = estimator_problem(sampling, sampling.sample_time)
        if problem is not None:
            raise field_error(problem[1], f, problem[0])
    return sampling


#: the fields each velocity estimator needs
ESTIMATOR_FIELDS = {"none": (), "butterworth": ("velocity_cutoff",), "alpha_beta": ("estimator_alpha",
                                                                                   "estimator_beta"),
                    "observer": ("observer_bandwidth",)}


def _check_estimator(estimator: str, velocity: str, gains: dict, f) -> None:
    """The velocity estimator's fields: it reads a differenced encoder (velocity = "difference"), has the fields
    it needs and no other's, and α–β gains in the filter's stable range."""
    if estimator == "none":
        for key, value in gains.items():
            if value is not None:
                raise field_error("applies to a velocity estimator (velocity_estimator = \"butterworth\", "
                                  "\"alpha_beta\" or \"observer\")", f, f"sampling.{key}")
        return
    if velocity != "difference":
        raise field_error(f"{estimator} estimates the velocity from the encoder's q: it needs velocity = "
                          f"\"difference\" (got \"{velocity}\")", f, "sampling.velocity_estimator")
    for key, value in gains.items():
        needed = key in ESTIMATOR_FIELDS[estimator]
        if needed and value is None:
            raise field_error(f"is required by velocity_estimator = \"{estimator}\"", f, f"sampling.{key}")
        if not needed and value is not None:
            raise field_error(f"does not apply to velocity_estimator = \"{estimator}\"", f, f"sampling.{key}")
    if estimator == "alpha_beta":
        alpha, beta = gains["estimator_alpha"], gains["estimator_beta"]
        if not alpha < 2.0:
            raise field_error(f"must be in (0, 2), the α–β filter's stable range (got {alpha:g})", f,
                              "sampling.estimator_alpha")
        if not beta < 4.0 - 2.0 * alpha:
            raise field_error(f"must be in (0, 4 − 2α) = (0, {4.0 - 2.0 * alpha:g}), the α–β filter's stable range "
                              f"(got {beta:g})", f, "sampling.estimator_beta")


def check_sample_time(study: Study, h, field_: str, file: str | None = None) -> float:
    """The controller sample time H (s) if it is usable with ``study``, else an InputError naming ``field_``:
    H must be a finite number > 0, at most a tenth of the trajectory period, and divide the output step dt
    (the CSV keeps dt; every dt/H-th sample is written)."""
    if isinstance(h, bool) or not isinstance(h, (int, float)) or not math.isfinite(h) or not h > 0:
        raise field_error(f"must be a finite number of seconds > 0 (got {shown(h)})", file, field_)
    h = float(h)
    if study.shortest_segment is not None and h > study.shortest_segment / 10:
        raise field_error(f"must be at most a tenth of the shortest waypoint segment ({study.shortest_segment / 10:g} "
                          f"s; got {h:g})", file, field_)
    if h > study.period / 10:
        what = "trajectory period" if study.periodic else "desired motion's duration"
        raise field_error(f"must be at most a tenth of the {what} ({study.period / 10:g} s; got {h:g})", file, field_)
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
    if study.periodic and horizon < period - 1e-12:
        raise field_error(f"horizon {horizon:g} s is shorter than one period of the trajectory ({period:g} s)", f,
                          "simulation.horizon")
    if dt > period / 10:
        what = "period" if study.periodic else "desired motion's duration"
        raise field_error(f"must be at most a tenth of the {what} ({period / 10:g} s; got {dt:g})", f,
                          "simulation.dt")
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
    if any(registry.law_of(s).compensated for s in study.schemes):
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
        if sm.velocity_estimator == "butterworth":
            parts.append(f"then the law's Butterworth low-pass at {sm.velocity_cutoff:g} Hz")
        elif sm.velocity_estimator == "alpha_beta":
            parts.append(f"dq estimated by the law's alpha-beta filter (alpha {sm.estimator_alpha:g}, "
                         f"beta {sm.estimator_beta:g})")
        elif sm.velocity_estimator == "observer":
            parts.append(f"dq estimated by the law's model-based observer ({sm.observer_bandwidth:g} Hz)")
        if sm.position_estimate:
            parts.append("the law reads the estimated q")
    else:
        parts.append(f"dq measured with noise {sm.velocity_noise or 0.0:g} rad/s (seed {sm.noise_seed})")
    if sm.computation_delay:
        parts.append("one-sample computation delay")
    return ", ".join(parts)


def motion_text(motion: Motion, period: float | None = None, periodic: bool = True) -> str:
    """What a motion is, in words (for descriptions)."""
    from armgen.derive.motions import MotionSum, Piecewise
    if isinstance(motion, MotionSum):
        return " + ".join(motion_text(p) for p in motion.parts)
    if isinstance(motion, Piecewise):
        text = f"{motion.source} ({motion.segments} segments"
        if motion.end is not None:
            text += f" to {motion.end:g} s"
        text += f"{f', periodic with {period:g} s' if periodic and period else ''}; data sha256 {motion.fingerprint[:12]})"
        return text
    terms = sum(len(ts) for ts in motion.joints)
    what = "seeded band-limited noise" if motion.field == "disturbance.noise.cutoff" else "sinusoids"
    return f"{what} ({terms} terms{f', period {period:g} s' if period else ''})"


def describe_study(study: Study, changes: Mapping | None = None) -> str:
    """A human-readable summary of a study (``changes``: what :meth:`armgen.Study.replace` set, named in the first
    line as :func:`study_label` shows them)."""
    lines = [
        f"study {study_label(study.name, changes)} ({study.source}): plant {study.plant.name}, model {study.model.name}, "
        f"{study.n} joints",
        *(f"  {key} {robot.name}: {robot.found}" for key, robot in (("plant", study.plant), ("model", study.model))
          if robot.found),
        f"  schemes: {', '.join(study.schemes)}",
        f"  desired motion: {motion_text(study.trajectory, study.period, study.periodic)}",
        f"  horizon {study.horizon:g} s" + (f" ({study.horizon / study.period:g} periods of {study.period:g} s)"
                                            if study.periodic else "") +
        f", output step {study.dt:g} s, window [{study.window[0]:g}, {study.window[1]:g}] s",
        f"  Kp {_fmt(study.Kp)}, Kv {_fmt(study.Kv)}; Q diag {_fmt(np.diag(study.Q))}, R diag "
        f"{_fmt(np.diag(study.R))}, epsilon {study.epsilon:g} (tanh {study.epsilon_tanh:g}), lambda {study.lam:g}, "
        f"L {_fmt(np.unique(study.L))}",
        f"  fuzzy: inputs {', '.join(study.fuzzy.inputs)}, {len(study.fuzzy.centres)} labels, sigma "
        f"{study.fuzzy.sigma:g}, {study.fuzzy.rules} rules",
    ]
    if not (isinstance(study.disturbance, SinusoidSum) and not study.disturbance.field):
        lines.append(f"  disturbance: {motion_text(study.disturbance)}")
    sm = study.sampling
    lines.append(f"  sampling: {'continuous' if sm.sample_time is None else f'H = {sm.sample_time:g} s'}, "
                 f"precision {sm.precision}, plant integrator {sm.integrator}, torque bound ratio "
                 f"{sm.torque_bound_ratio:g}")
    if sm.measurement:
        lines.append(f"  measurement model: {measurement_text(sm)}")
    guards = [f"{k} {v:g}" for k, v in study.safeguards.items() if v is not None]
    if guards:
        lines.append(f"  safeguards of the sampled law: {', '.join(guards)}")
    approaches = limit_approaches(study)
    if any(a.limits.lower is not None or a.limits.upper is not None or a.limits.velocity is not None
           or a.limits.acceleration is not None for a in approaches):
        lines.append(f"  the desired motion against the plant's limits (closest approach over {'a period' if study.periodic else 'the motion'}):")
        lines += [f"    {a.text()}" for a in approaches]
    lines += [f"  warning: {w}" for w in study.warnings]
    return "\n".join(lines)

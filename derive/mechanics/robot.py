"""Robot files: TOML schema, loading and validation.

A robot file describes a serial chain by Denavit–Hartenberg parameters::

    name = "two_link_paper"
    convention = "standard"          # or "modified" (Craig: row i holds a_{i-1}, alpha_{i-1}, d_i, theta_i)
    gravity = [0.0, -9.81, 0.0]      # base frame, m/s^2

    [[links]]                        # one table per joint, base to tip
    joint = "revolute"               # or "prismatic"
    dh = { a = 1.0, alpha = 0.0, d = 0.0, theta = 0.0 }   # m, rad; theta/d: offsets of the joint variable
    mass = 1.0                       # kg
    com = [0.0, 0.0, 0.0]            # centre of mass in the link frame, m
    inertia = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # ixx, iyy, izz, ixy, ixz, iyz about the COM (tensor entries), kg m^2
    friction = { viscous = 10.0, coulomb = 80.0, smoothing = 0.01 }   # N m s/rad, N m, rad/s (optional)
    motor_inertia = 0.0              # reflected motor inertia, kg m^2 (optional, added to D's diagonal)

Friction is F = viscous·dq + coulomb·tanh(dq/smoothing) (docs/conventions.md §3). Link indices in messages count from 1.

A robot may also be a URDF file (``.urdf``), or a robot TOML holding ``urdf = ...`` that wraps one (gravity, base and
tip, locked joints, friction, motor inertia, overrides, payload): :mod:`armgen.derive.mechanics.urdf`. Both become the
same :class:`Robot`, convention ``"urdf"``, whose links carry their joint's :class:`JointFrame` instead of a DH row.
Which file (or arm of the model zoo) a name or path means: :mod:`armgen.derive.mechanics.locate`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from armgen.derive.errors import InputError, shown
from armgen.derive.fields import MAX_MAGNITUDE, Field, FieldTable
from armgen.derive.files import is_file, read_toml
from armgen.derive.mechanics.locate import Located, locate_robot

CONVENTIONS = ("standard", "modified")
JOINTS = ("revolute", "prismatic")
DEFAULT_SMOOTHING = 0.01  # rad/s
#: every field of a DH robot file (:mod:`armgen.derive.fields`; a link's fields under ``links[]``): the validator
#: below reads its keys, ranges and defaults from here (a URDF wrapper's are :data:`armgen.derive.mechanics.urdf.
#: WRAPPER_FIELDS`)
ROBOT_FIELDS = FieldTable("robot", (
    Field("name", "text", "the robot's name, a C identifier prefix of its generated functions"),
    Field("convention", "choice", "the DH convention of the links' rows", choices=CONVENTIONS),
    Field("gravity", "numbers", "the gravity vector in the base frame", "m/s²", size="3", default=[0.0, -9.81, 0.0]),
    Field("links", "list", "the links, base to tip, one [[links]] table each"),
    Field("description", "text", "free text", default=""),
    Field("links[].joint", "choice", "the joint that moves the link", choices=JOINTS),
    Field("links[].dh", "table", "the link's DH row"),
    Field("links[].dh.a", "number", "link length a", "m"),
    Field("links[].dh.alpha", "number", "link twist α", "rad"),
    Field("links[].dh.d", "number", "link offset d (the joint variable's offset for a prismatic joint)", "m"),
    Field("links[].dh.theta", "number", "joint angle offset θ", "rad"),
    Field("links[].mass", "number", "the link's mass", "kg", low=0.0),
    Field("links[].com", "numbers", "its centre of mass in the link frame", "m", size="3"),
    Field("links[].inertia", "numbers", "its inertia about the centre of mass [ixx, iyy, izz, ixy, ixz, iyz]",
          "kg m²", size="6"),
    Field("links[].friction", "table", "the joint's friction F = viscous·dq + coulomb·tanh(dq/smoothing)", default={}),
    Field("links[].friction.viscous", "number", "viscous coefficient", "N m s/rad", low=0.0, default=0.0),
    Field("links[].friction.coulomb", "number", "Coulomb level", "N m", low=0.0, default=0.0),
    Field("links[].friction.smoothing", "number", "the tanh's velocity scale", "rad/s", low=0.0, strict_low=True,
          default=DEFAULT_SMOOTHING),
    Field("links[].motor_inertia", "number", "reflected motor inertia added to the joint's diagonal", "kg m²",
          low=0.0, default=0.0),
    Field("links[].note", "text", "free text", default=""),
    Field("links[].limits", "table", "the joint's limits (each absent: none)", default={}),
    Field("links[].limits.lower", "number", "the lowest position", "rad or m", default=None),
    Field("links[].limits.upper", "number", "the highest position", "rad or m", default=None),
    Field("links[].limits.velocity", "number", "the highest |dq|", "rad/s or m/s", low=0.0, strict_low=True,
          default=None),
    Field("links[].limits.effort", "number", "the highest |τ|", "N m or N", low=0.0, strict_low=True, default=None),
    Field("links[].limits.acceleration", "number", "the highest |ddq|", "rad/s² or m/s²", low=0.0, strict_low=True,
          default=None),
))
LIMIT_FIELDS = ("lower", "upper", "velocity", "effort", "acceleration")
TOP_FIELDS = ROBOT_FIELDS.keys("")
LINK_FIELDS = ROBOT_FIELDS.keys("links[]")
LINK_REQUIRED = ROBOT_FIELDS.required("links[]")
DH_FIELDS = ("a", "alpha", "d", "theta")
FRICTION_FIELDS = ("viscous", "coulomb", "smoothing")
# Robot and study names prefix CasADi Function and C symbol names (``<name>_mass``): CasADi wants a letter
# first, then letters, digits and single underscores (no "__", and none at the end, where "_mass" follows).
# At most MAX_NAME characters, so that the longest file name derived from one (a cache entry
# "<study>_uncompensated-<20 hex>", a temporary ".lib<study>_uncompensated.so.<8 hex>.tmp") stays far
# below the 255 bytes a file name may have.
NAME_RE = re.compile(r"[A-Za-z][A-Za-z0-9]*(_[A-Za-z0-9]+)*")
MAX_NAME = 64
NAME_RULE = (f"at most {MAX_NAME} letters, digits and single underscores, starting with a letter, not ending "
             "with _")
# The most joints a robot may have: the symbolic derivation's time grows steeply with the joints (a 7-joint arm
# takes seconds; 50 joints would run for hours without a word).
MAX_JOINTS = 12


@dataclass(frozen=True)
class JointLimits:
    """A joint's limits: position ``lower`` and ``upper`` (rad, or m for a prismatic joint), ``velocity`` (rad/s or
    m/s), ``effort`` (N m or N) and ``acceleration`` (rad/s² or m/s²). None: the file gives none (never 0; a URDF
    effort ≤ 0 means unknown, a continuous joint has no position limit). They change no dynamics: checks read them
    (the desired motion against them, the torques of a run)."""

    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None
    acceleration: float | None = None

    def text(self, unit: str = "rad") -> str:
        """The limits given, for descriptions ("" when none)."""
        rate = "m" if unit == "m" else "rad"
        force = "N" if unit == "m" else "N m"
        parts = []
        if self.lower is not None or self.upper is not None:
            lo = "-inf" if self.lower is None else f"{self.lower:g}"
            hi = "inf" if self.upper is None else f"{self.upper:g}"
            parts.append(f"q in [{lo}, {hi}] {unit}")
        for value, what in ((self.velocity, f"|dq| <= {{:g}} {rate}/s"), (self.effort, f"|tau| <= {{:g}} {force}"),
                            (self.acceleration, f"|ddq| <= {{:g}} {rate}/s^2")):
            if value is not None:
                parts.append(what.format(value))
        return ", ".join(parts)


@dataclass(frozen=True)
class JointFrame:
    """Where a URDF joint sits (:mod:`armgen.derive.mechanics.urdf`): the fixed transform from the parent body's frame
    to the joint frame (``translation`` in m, ``rotation`` 3x3), the unit ``axis`` in the joint frame, and what it came
    from: the URDF joint's ``name`` and the URDF ``links`` lumped into the body it moves (its child first), with their
    ``placements`` in the body's frame."""

    translation: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], ...]
    axis: tuple[float, float, float]
    name: str = ""
    links: tuple[str, ...] = ()
    #: where each of ``links`` sits in the body's frame, (rotation 3x3, translation) — how its inertia was lumped
    placements: tuple = field(default=(), compare=False, repr=False)


@dataclass(frozen=True)
class Link:
    """One link of a serial chain (units: m, rad, kg, kg m^2, N m s/rad, N m, rad/s). A DH link holds its row
    (``a``, ``alpha``, ``d``, ``theta``); a URDF body holds its joint's ``frame`` instead (DH fields zero)."""

    joint: str
    a: float
    alpha: float
    d: float
    theta: float
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]  # ixx, iyy, izz, ixy, ixz, iyz
    viscous: float = 0.0
    coulomb: float = 0.0
    smoothing: float = DEFAULT_SMOOTHING
    motor_inertia: float = 0.0
    frame: JointFrame | None = None
    limits: JointLimits = JointLimits()

    def inertia_tensor(self) -> np.ndarray:
        """The 3x3 inertia tensor about the COM in the link frame (kg m^2)."""
        return inertia_tensor(self.inertia)


@dataclass(frozen=True)
class Robot:
    """A validated robot: name, DH convention, gravity (base frame, m/s^2) and links base to tip."""

    name: str
    convention: str
    gravity: tuple[float, float, float]
    links: tuple[Link, ...]
    source: str = "<memory>"
    warnings: tuple[str, ...] = field(default=(), compare=False)
    urdf: str = ""   # the URDF file read (convention "urdf"), else ""
    found: str = field(default="", compare=False)   # how a name was resolved (load_robot), for descriptions

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.links)

    @property
    def efforts(self) -> tuple[float | None, ...]:
        """Each joint's effort limit (N m or N; None where unknown)."""
        return tuple(link.limits.effort for link in self.links)

    @property
    def is_urdf(self) -> bool:
        """Whether the robot was read from a URDF (its joints sit at numeric origins: no DH lengths)."""
        return self.convention == "urdf"

    def label(self, i: int) -> str:
        """How messages name joint/link ``i`` (0-based): ``link 2`` for DH robots, ``joint 'elbow' (link
        'forearm')`` for URDF robots."""
        f = self.links[i].frame
        if f is None:
            return f"link {i + 1}"
        return f"joint '{f.name}' (link '{f.links[0]}')" if f.links else f"joint '{f.name}'"

    @property
    def files(self) -> tuple[str, ...]:
        """The files the robot was read from (robot TOML and/or URDF) that exist."""
        return tuple(dict.fromkeys(f for f in (self.source, self.urdf) if f and is_file(Path(f))))

    def without_friction(self) -> "Robot":
        """The same robot with viscous and Coulomb friction set to zero."""
        links = tuple(replace(l, viscous=0.0, coulomb=0.0) for l in self.links)
        return replace(self, links=links, name=self.name)


def robot_reference(robot: Robot) -> str:
    """What a study file written elsewhere names ``robot`` by: its file's absolute path, or ``zoo:<name>`` for a zoo
    robot (which has no file)."""
    from armgen.derive.mechanics.zoo import PREFIX
    return robot.source if robot.source.startswith(PREFIX) else str(Path(robot.source).resolve())


def valid_name(name) -> bool:
    """Whether ``name`` can prefix CasADi Function and C symbol names (see ``NAME_RE``)."""
    return isinstance(name, str) and len(name) <= MAX_NAME and NAME_RE.fullmatch(name) is not None


def load_robot(ref: str | Path, *, strict: bool = False, base: Path | None = None) -> Robot:
    """Load and validate a robot: a file's path, or a name (beside ``base``, in the current folder, shipped, or in the
    zoo: :func:`armgen.derive.mechanics.locate.locate_robot`); ``Robot.found`` says which it took.

    Raises :class:`InputError` naming the file, the link (1-based) and the field. Doubts that
    published models raise (triangle inequality, massless link with rotational inertia) are
    warnings in ``Robot.warnings``; with ``strict=True`` they are errors.
    """
    found = locate_robot(ref, base)
    return replace(load_located(found, strict=strict), found=found.text(ref))


def load_located(found: Located, *, strict: bool = False) -> Robot:
    """The robot at a :func:`armgen.derive.mechanics.locate.locate_robot` answer: its file read, or its zoo entry's wrapper table."""
    if found.how == "zoo":
        from armgen.derive.mechanics.urdf import wrapper_robot  # local: urdf builds on this module
        return wrapper_robot(found.entry.wrapper(), source=found.entry.source, strict=strict)
    path = found.path
    if is_urdf_path(path):
        from armgen.derive.mechanics.urdf import load_urdf  # local: urdf builds on this module
        return load_urdf(path, strict=strict)
    data = read_toml(path)
    return robot_from_dict(data, source=str(path), strict=strict)


def is_urdf_path(path: str | Path) -> bool:
    """Whether ``path`` names a URDF file (by its suffix ``.urdf``)."""
    return Path(path).suffix.lower() == ".urdf"


def _number(value, *, file, where, name, low=-math.inf, low_inclusive=True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"must be a number (got {shown(value)})", file=file, where=where, field=name)
    try:
        v = float(value)
    except OverflowError:  # an int beyond the float range
        v = math.inf if value > 0 else -math.inf
    if not math.isfinite(v):
        raise InputError(f"must be finite (got {shown(v)})", file=file, where=where, field=name)
    if abs(v) > MAX_MAGNITUDE:
        raise InputError(f"must be at most {MAX_MAGNITUDE:g} in magnitude (got {v:g})", file=file, where=where,
                         field=name)
    if (v < low) if low_inclusive else (v <= low):
        rel = "≥" if low_inclusive else ">"
        raise InputError(f"must be {rel} {low:g} (got {v:g})", file=file, where=where, field=name)
    return v


def _vector(value, length, *, file, where, name) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != length:
        got = f"{len(value)} entries" if isinstance(value, list) else repr(value)
        raise InputError(f"must be a list of {length} numbers (got {got})", file=file, where=where,
                         field=name)
    return tuple(_number(v, file=file, where=where, name=f"{name}[{i}]") for i, v in enumerate(value))


def _table(value, allowed, *, file, where, name, required=()) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"must be a table with fields {', '.join(allowed)} (got {shown(value)})",
                         file=file, where=where, field=name or None)
    unknown = sorted((str(k) for k in value if k not in allowed))
    if unknown:
        raise InputError(f"unknown field(s) {', '.join(unknown)}; allowed: {', '.join(allowed)}",
                         file=file, where=where, field=f"{name}.{unknown[0]}" if name else unknown[0])
    for r in required:
        if r not in value:
            raise InputError("missing (required)", file=file, where=where,
                             field=f"{name}.{r}" if name else r)
    return value


def _link_from_dict(raw, i: int, *, file: str) -> Link:
    where = f"link {i}"
    R = ROBOT_FIELDS
    raw = _table(raw, sorted(LINK_FIELDS), file=file, where=where, name="", required=LINK_REQUIRED)
    joint = raw["joint"]
    if joint not in JOINTS:
        raise InputError(f"must be one of {', '.join(JOINTS)} (got {shown(joint)})", file=file, where=where,
                         field="joint")
    dh = _table(raw["dh"], DH_FIELDS, file=file, where=where, name="dh", required=DH_FIELDS)

    def number(table: dict, key: str) -> float:   # a link's field, its range and default from ROBOT_FIELDS
        return field_number(f"links[].{key}", R.value(f"links[].{key}", table), file=file, where=where, name=key)

    a, alpha, d, theta = (number(dh, f"dh.{k}") for k in DH_FIELDS)
    mass = number(raw, "mass")
    com = _vector(raw["com"], 3, file=file, where=where, name="com")
    inertia = _vector(raw["inertia"], 6, file=file, where=where, name="inertia")
    fr = _table(R.value("links[].friction", raw), FRICTION_FIELDS, file=file, where=where, name="friction")
    viscous, coulomb, smoothing = (number(fr, f"friction.{k}") for k in FRICTION_FIELDS)
    motor = number(raw, "motor_inertia")
    limits = limits_table(R.value("links[].limits", raw), file=file, where=where, name="limits")
    link = Link(joint, a, alpha, d, theta, mass, com, inertia, viscous, coulomb, smoothing, motor, limits=limits)
    check_inertia(link.inertia, file=file, where=where, name="inertia")
    return link


def field_number(field: str, value, *, file, where, name) -> float:
    """``value`` checked as the number field ``field`` of :data:`ROBOT_FIELDS` (its range), errors naming ``name``."""
    fld = ROBOT_FIELDS[field]
    return _number(value, file=file, where=where, name=name, low=fld.low, low_inclusive=not fld.strict_low)


def limits_table(value, *, file, where, name) -> JointLimits:
    """A table of joint limits (``links[].limits`` of :data:`ROBOT_FIELDS`, also a URDF wrapper's ``limits.<joint>``)
    as :class:`JointLimits`, each number in its field's range and upper above lower."""
    lim = _table(value, LIMIT_FIELDS, file=file, where=where, name=name)
    limits = JointLimits(*(None if lim.get(key) is None else
                           field_number(f"links[].limits.{key}", lim[key], file=file, where=where,
                                        name=f"{name}.{key}") for key in LIMIT_FIELDS))
    if limits.lower is not None and limits.upper is not None and not limits.lower < limits.upper:
        raise InputError(f"must be above {name}.lower = {limits.lower:g} (got {limits.upper:g})", file=file,
                         where=where, field=f"{name}.upper")
    return limits


def inertia_tensor(inertia) -> np.ndarray:
    """The symmetric 3x3 tensor of the six entries [ixx, iyy, izz, ixy, ixz, iyz] (kg m^2)."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def check_inertia(inertia, *, file, where, name) -> None:
    """InputError unless the tensor [ixx, iyy, izz, ixy, ixz, iyz] is positive semidefinite."""
    eig = np.linalg.eigvalsh(inertia_tensor(inertia))
    scale = max(1.0, float(np.max(np.abs(eig))))
    if eig[0] < -1e-12 * scale:
        raise InputError(
            f"inertia tensor [ixx, iyy, izz, ixy, ixz, iyz] = {list(inertia)} is not positive semidefinite "
            f"(smallest eigenvalue {eig[0]:.3g} kg m^2)", file=file, where=where, field=name)


def _doubts(link: Link, where: str) -> list[tuple[str, str, str]]:
    """Physically doubtful but published-model-compatible facts about a link: (where, field, message)."""
    out = []
    eig = np.linalg.eigvalsh(link.inertia_tensor())
    tol = 1e-9 * max(1.0, float(eig[-1]))
    if eig[0] + eig[1] < eig[2] - tol:
        out.append((where, "inertia", f"principal moments {', '.join(f'{e:.4g}' for e in eig)} "
                    "violate the triangle inequality (no rigid body has them)"))
    if link.mass == 0.0 and eig[-1] > 0.0:
        out.append((where, "mass", "massless link with rotational inertia"))
    return out


def robot_from_dict(data: dict, *, source: str = "<memory>", strict: bool = False) -> Robot:
    """Validate a parsed robot file (see the module docstring for the schema; a table with ``urdf`` wraps a URDF,
    :mod:`armgen.derive.mechanics.urdf`)."""
    file = source
    if isinstance(data, dict) and "urdf" in data:
        from armgen.derive.mechanics.urdf import wrapper_robot
        return wrapper_robot(data, source=source, strict=strict)
    data = _table(data, sorted(TOP_FIELDS), file=file, where=None, name="")
    for r in ROBOT_FIELDS.required(""):
        if r not in data:
            raise InputError("missing (required)", file=file, field=r)
    name = data["name"]
    if not valid_name(name):
        raise InputError(f"must be a name of {NAME_RULE} (got {shown(name)})", file=file, field="name")
    conv = data["convention"]
    if conv not in CONVENTIONS:
        raise InputError(f"must be one of {', '.join(CONVENTIONS)} (got {shown(conv)})", file=file,
                         field="convention")
    gravity = _vector(ROBOT_FIELDS.value("gravity", data), 3, file=file, where=None, name="gravity")
    links_raw = data["links"]
    if not isinstance(links_raw, list) or not links_raw:
        raise InputError("must hold at least one [[links]] table", file=file, field="links")
    links = tuple(_link_from_dict(raw, i + 1, file=file) for i, raw in enumerate(links_raw))
    return assemble_robot(Robot(name, conv, gravity, links, source=file), strict=strict)


def assemble_robot(robot: Robot, *, strict: bool = False, warnings: tuple[str, ...] = ()) -> Robot:
    """``robot`` with the doubts about its links (and ``warnings``) as warnings — errors under ``strict`` — after
    checking that it has at most :data:`MAX_JOINTS` joints and that its mass matrix is regular. Shared by DH robot
    files and URDF robots."""
    if robot.n > MAX_JOINTS:
        hint = ("; a wrapper's tip = \"<link>\" or lock = { joint = value } keeps fewer" if robot.is_urdf
                else "")
        raise InputError(f"has {robot.n} movable joints, above the {MAX_JOINTS} armgen derives (the symbolic "
                         f"derivation's time grows steeply with the joints){hint}", file=robot.source,
                         field="tip" if robot.is_urdf else "links")
    doubts = [w for i, l in enumerate(robot.links) for w in _doubts(l, robot.label(i))]
    if strict and doubts:
        where, fld, msg = doubts[0]
        raise InputError(f"{msg} (a warning, an error under strict checking)", file=robot.source, where=where,
                         field=fld)
    robot = replace(robot, warnings=tuple(warnings) + tuple(f"{where}: field '{fld}': {msg}"
                                                            for where, fld, msg in doubts))
    _check_nonsingular(robot)
    return robot


def _check_nonsingular(robot: Robot, samples: int = 8) -> None:
    """Reject a chain whose mass matrix is singular at random configurations, naming the link."""
    from armgen.derive.mechanics.kinematics import numeric_mass_matrix  # local: kinematics imports this module's types

    rng = np.random.default_rng(0)
    for _ in range(samples):
        q = rng.uniform(-np.pi, np.pi, robot.n)
        D = numeric_mass_matrix(robot, q)
        eig = np.linalg.eigvalsh(0.5 * (D + D.T))
        scale = max(1.0, float(np.max(np.abs(eig))))
        if eig[0] <= 1e-12 * scale:
            diag = np.diag(D)
            if np.min(diag) <= 1e-12 * scale:
                j = int(np.argmin(diag))
                raise InputError(
                    f"the chain's mass matrix is singular (smallest eigenvalue {eig[0]:.3g}); joint {j + 1} moves "
                    "no mass or inertia: give the links from it on mass, inertia or motor_inertia",
                    file=robot.source, where=robot.label(j), field="mass")
            # every joint moves something, but some combination of joint motions moves nothing
            v = np.linalg.eigh(0.5 * (D + D.T))[1][:, 0]
            joints = [k + 1 for k in np.flatnonzero(np.abs(v) > 1e-6)]
            raise InputError(
                f"the chain's mass matrix is singular (smallest eigenvalue {eig[0]:.3g}); joints "
                f"{', '.join(map(str, joints))} move the chain the same way (redundant axes)",
                file=robot.source, where=robot.label(joints[-1] - 1), field="axis" if robot.is_urdf else "dh")


def describe_robot(robot) -> str:
    """A human-readable summary of a robot: joints, masses, friction, warnings."""
    kind = f"URDF {robot.urdf}" if robot.is_urdf else f"{robot.convention} DH"
    lines = [f"robot {robot.name} ({robot.source}): {robot.n} joints, {kind}, gravity {list(robot.gravity)} m/s^2"]
    for i, l in enumerate(robot.links, 1):
        fr = f", friction {l.viscous:g} dq + {l.coulomb:g} tanh(dq/{l.smoothing:g})" if l.viscous or l.coulomb else ""
        if l.frame is not None:
            f = l.frame
            lumped = f" (+ {', '.join(f.links[1:])} lumped)" if len(f.links) > 1 else ""
            lines.append(f"  link {i}: joint {f.name}, {l.joint} about {list(f.axis)}, moves {f.links[0]}{lumped}, "
                         f"mass={l.mass:g} kg{fr}")
        else:
            lines.append(f"  link {i}: {l.joint}, a={l.a:g} m, alpha={l.alpha:g} rad, d={l.d:g} m, "
                         f"theta={l.theta:g} rad, mass={l.mass:g} kg{fr}")
        limits = l.limits.text("m" if l.joint == "prismatic" else "rad")
        lines.append(f"    limits: {limits or 'none given'}")
    lines += [f"  warning: {w}" for w in robot.warnings]
    if robot.found:
        lines.append(f"  found: {robot.found}")
    return "\n".join(lines)

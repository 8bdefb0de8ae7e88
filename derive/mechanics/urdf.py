"""URDF robots: reading a URDF file, and robot TOML files that wrap one.

A URDF (ROS' Unified Robot Description Format) is a tree of ``<link>`` elements (mass data in ``<inertial>``)
joined by ``<joint>`` elements (``<origin xyz rpy>``, ``<axis xyz>``, ``<limit>``, ``<dynamics damping friction>``).
armgen models the serial chain from a ``base`` link to a ``tip`` link in its one joint model
(:mod:`armgen.derive.mechanics.kinematics`): each movable joint of the chain is a fixed transform (its origin, composed
with the fixed joints before it) followed by a rotation about (revolute, continuous) or a translation along (prismatic)
its unit axis; the body it moves is its child link with everything rigidly attached to it lumped in.

Handled exactly (numbers in plain float arithmetic, cos/sin correctly rounded, rotation entries within 1e-9 of 0 or ±1
snapped to them — URDF files print π/2 with about 11 digits, e.g. 1.57079632679):

- revolute, continuous (as revolute), prismatic and fixed joints; joint origins with rpy, R = Rz(yaw) Ry(pitch)
  Rx(roll); axes in any direction, including negative ones (normalised); the axis of a fixed joint is ignored;
- fixed (and locked) joints composed, their child's inertia lumped into the parent body (as Pinocchio does);
- ``<inertial>`` with an origin and rpy: the tensor rotated into the link frame;
- links off the base–tip chain: lumped where rigidly attached to a moving body; where they hang from a movable joint
  off the chain, dropped with a warning naming them and their mass; those fixed to the base are part of the world.

Refused with an :class:`InputError` naming the element: floating and planar joints on the chain, ``<mimic>`` joints
on it that are not locked, several roots or a closed chain, a moving body without any ``<inertial>``, a zero or
non-finite axis of a movable joint, a number not in plain ASCII decimal (``1_0``, other scripts' digits, ``inf``,
``nan``: :func:`armgen.derive.files.parse_number`), a file without links, a base or tip that is not a link, a DOCTYPE
or ENTITY declaration (refused before parsing: nothing is expanded), a file over 10 MB (refused by its size, before
reading), more than 12 movable joints on the chain. Chains of thousands of fixed joints load (no recursion).

Gravity is not part of URDF: the default is (0, 0, −9.81) m/s² in the base link's frame, as in Pinocchio. A bare URDF
has no joint friction (as in Pinocchio); its robot name is ``<robot name>``.

A robot TOML wraps a URDF to add what URDF lacks or to override it::

    urdf = "arm.urdf"                 # relative to this file; or, inside an installed distribution:
    # urdf = { package = "example-robot-data", path = "panda_description/urdf/panda.urdf" }
    name = "panda"                    # default: <robot name>
    gravity = [0.0, 0.0, -9.81]       # base frame, m/s^2 (the default)
    base = "panda_link0"              # default: the root link
    tip = "panda_hand"                # default: where the movable joints end (they must not branch)
    lock = { panda_finger_joint1 = 0.0, panda_finger_joint2 = 0.0 }   # joints fixed at a value (rad or m), lumped
    friction = "urdf"                 # <dynamics damping friction> as viscous and Coulomb (smoothing 0.01 rad/s), or
    # [friction] panda_joint1 = { viscous = 0.5, coulomb = 1.0, smoothing = 0.01 }   (per joint; others none)
    motor_inertia = { panda_joint1 = 0.1 }               # reflected motor inertia per joint, kg m^2
    # [limits] panda_joint4 = { upper = -0.2, velocity = 1.5 }   # tighter limits than the URDF's (never looser)
    [links.panda_link7]               # per-link override of the file's <inertial> (link frame; fields omitted: the
    file's) mass = 0.8 com = [0.0, 0.0, 0.06] inertia = [0.01, 0.01, 0.005, 0.0, 0.0, 0.0]         # ixx, iyy, izz, ixy,
    ixz, iyz about the COM, link axes [payload]                         # a rigid payload (mass kg, com m and inertia kg
    m^2 in the link's frame) link = "panda_hand" mass = 1.0 com = [0.0, 0.0, 0.1] inertia = [0.0, 0.0, 0.0, 0.0, 0.0,
    0.0]             # optional (a point mass)

The ``_p`` parameters of a URDF robot are, per body (joint) i, ``link<i>.mass``, ``link<i>.com.*``,
``link<i>.inertia.*`` of the lumped body and ``link<i>.motor_inertia``/``viscous``/``coulomb``/``smoothing``;
origins and axes stay numbers.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from armgen.derive.errors import InputError, cut, shown, shown_path
from armgen.derive.files import TEXT_LIMIT, check_not_special, parse_number, read_bounded
from armgen.derive.mechanics.kinematics import (IDENTITY, matmul, matvec, numeric_axis_motion, rpy_matrix, snap,
                                                transpose)
from armgen.derive.mechanics.robot import (DEFAULT_SMOOTHING, FRICTION_FIELDS, MAX_MAGNITUDE, NAME_RULE, ROBOT_FIELDS,
                                           JointFrame, JointLimits, Link, Robot, _number, _table, _vector,
                                           assemble_robot, check_inertia, field_number, limits_table, valid_name)

MAX_BYTES = TEXT_LIMIT             # largest URDF read (the largest in example-robot-data is 211 KB)
SNAP_TOL = 1e-9                  # rotation entries this close to 0, ±1 are those values
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
MOVABLE = ("revolute", "continuous", "prismatic")
REFUSED = ("floating", "planar")
WRAPPER_FIELDS = ("urdf", "name", "description", "gravity", "base", "tip", "lock", "friction", "motor_inertia",
                  "links", "payload", "limits")
BODY_FIELDS = ("mass", "com", "inertia")
EXTRAS = {"example-robot-data": "robots"}   # distributions of URDFs that armgen's shipped wrappers read: its extra


# --- the file -------------------------------------------------------------------------------------------------------

@dataclass
class Inertial:
    """A link's mass (kg), COM (m) and inertia about the COM (kg m^2, [ixx, iyy, izz, ixy, ixz, iyz]), in the
    link frame's axes."""

    mass: float
    com: list
    inertia: list


@dataclass
class UrdfJoint:
    """One ``<joint>`` as read."""

    name: str
    type: str
    parent: str
    child: str
    translation: list
    rotation: list
    axis: tuple | None        # as written (normalised later for movable joints), None: URDF's default (1, 0, 0)
    mimic: str | None = None
    damping: float = 0.0
    friction: float = 0.0
    limit: dict = field(default_factory=dict)


@dataclass
class UrdfFile:
    """The robot of a URDF file: its name, links (name → :class:`Inertial` or None) and joints, in file order."""

    name: str
    links: dict
    joints: list
    source: str


def _read_bytes(path: Path) -> bytes:
    try:
        return read_bounded(path, MAX_BYTES, "URDF")
    except OSError as exc:
        raise InputError(f"cannot read: {exc}", file=str(path)) from None


def parse_urdf(raw: bytes, source: str) -> UrdfFile:
    """Parse URDF text (bytes). A DOCTYPE or ENTITY declaration is refused before the XML parser sees the text."""
    plain = raw.replace(b"\x00", b"").upper()   # also catches UTF-16/32 encodings of the ASCII markup
    for decl in (b"<!DOCTYPE", b"<!ENTITY"):
        if decl in plain:
            raise InputError(f"holds a {decl[2:].decode()} declaration: refused (URDF needs none, and entities "
                             "could expand without bound); nothing was parsed", file=source)
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise InputError(f"not well-formed XML: {exc}", file=source) from None
    if root.tag != "robot":
        raise InputError(f"the root element is <{root.tag}>, not <robot>: not a URDF", file=source)
    name = root.get("name", "")
    links: dict = {}
    for el in root.findall("link"):
        lname = _name(el, "link", source)
        if lname in links:
            raise InputError("is defined twice", file=source, where=f"link {shown(lname)}")
        links[lname] = _inertial(el, lname, source)
    joints, seen = [], set()
    for el in root.findall("joint"):
        joints.append(_joint(el, source))
        if joints[-1].name in seen:
            raise InputError("is defined twice", file=source, where=f"joint {shown(joints[-1].name)}")
        seen.add(joints[-1].name)
    return UrdfFile(name, links, joints, source)


def read_urdf(path: str | Path) -> UrdfFile:
    """Read a URDF file (at most 10 MB, checked by size before reading)."""
    path = Path(path)
    return parse_urdf(_read_bytes(path), str(path))


def _name(el, kind, source) -> str:
    n = el.get("name")
    if not n:
        raise InputError(f"a <{kind}> has no name attribute", file=source)
    return n


def _floats(text, count, *, source, where, fld) -> list:
    """``count`` numbers separated by ASCII blanks, each spelt as :func:`armgen.derive.files.parse_number` reads
    (ASCII digits; no ``_``, ``inf`` or ``nan``), finite and at most MAX_MAGNITUDE in magnitude."""
    parts = [p for p in re.split(r"[ \t\r\n]+", text or "") if p]
    rule = (f"plain decimal number{'s' if count > 1 else ''} (ASCII digits, e.g. 0.25 or -1.5e-3; no _, inf or "
            "nan)")
    if len(parts) != count:
        raise InputError(f"must hold {count} {rule} (got {shown(text)})", file=source, where=where, field=fld)
    try:
        vals = [parse_number(x) for x in parts]
    except ValueError:
        raise InputError(f"must hold {count} {rule} (got {shown(text)})", file=source, where=where,
                         field=fld) from None
    for v in vals:
        if not math.isfinite(v) or abs(v) > MAX_MAGNITUDE:
            raise InputError(f"must hold finite numbers of at most {MAX_MAGNITUDE:g} in magnitude (got "
                             f"{shown(text)})", file=source, where=where, field=fld)
    return vals


def _origin(el, *, source, where, fld="origin"):
    """(translation, rotation) of an ``<origin xyz rpy>`` child of ``el`` (identity when absent)."""
    o = el.find("origin")
    if o is None:
        return [0.0, 0.0, 0.0], [list(r) for r in IDENTITY]
    xyz = _floats(o.get("xyz", "0 0 0"), 3, source=source, where=where, fld=f"{fld} xyz")
    rpy = _floats(o.get("rpy", "0 0 0"), 3, source=source, where=where, fld=f"{fld} rpy")
    return xyz, rpy_matrix(*rpy, tol=SNAP_TOL)


def _inertial(el, lname, source) -> Inertial | None:
    iel = el.find("inertial")
    if iel is None:
        return None
    where = f"link {shown(lname)}"
    m = iel.find("mass")
    if m is None:
        raise InputError("has no <mass value>", file=source, where=where, field="inertial")
    mass = _floats(m.get("value"), 1, source=source, where=where, fld="inertial mass value")[0]
    if mass < 0:
        raise InputError(f"must be ≥ 0 (got {mass:g})", file=source, where=where, field="inertial mass value")
    xyz, R = _origin(iel, source=source, where=where, fld="inertial origin")
    i = iel.find("inertia")
    if i is None:
        raise InputError("has no <inertia>", file=source, where=where, field="inertial")
    vals = {}
    for a in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
        if i.get(a) is None:
            raise InputError(f"has no {a} attribute", file=source, where=where, field="inertial inertia")
        vals[a] = _floats(i.get(a), 1, source=source, where=where, fld=f"inertial inertia {a}")[0]
    six = [vals[a] for a in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]
    check_inertia(six, file=source, where=where, name="inertial inertia")
    return Inertial(mass, xyz, rotate_inertia(R, six))


def _joint(el, source) -> UrdfJoint:
    name = _name(el, "joint", source)
    where = f"joint {shown(name)}"
    jtype = el.get("type", "")
    if jtype not in MOVABLE + REFUSED + ("fixed",):
        raise InputError(f"has type {shown(jtype)}; URDF joint types are revolute, continuous, prismatic, fixed, "
                         "floating, planar", file=source, where=where, field="type")
    ends = {}
    for end in ("parent", "child"):
        e = el.find(end)
        if e is None or not e.get("link"):
            raise InputError(f"has no <{end} link>", file=source, where=where, field=end)
        ends[end] = e.get("link")
    xyz, R = _origin(el, source=source, where=where)
    a = el.find("axis")
    axis = tuple(_floats(a.get("xyz", "1 0 0"), 3, source=source, where=where, fld="axis xyz")) if a is not None \
        else None
    mimic = el.find("mimic")
    dyn = el.find("dynamics")
    damping = friction = 0.0
    if dyn is not None:
        damping = _floats(dyn.get("damping", "0"), 1, source=source, where=where, fld="dynamics damping")[0]
        friction = _floats(dyn.get("friction", "0"), 1, source=source, where=where, fld="dynamics friction")[0]
    limit = {}
    lim = el.find("limit")
    if lim is not None:
        for k in ("lower", "upper", "effort", "velocity"):
            if lim.get(k) is not None:
                limit[k] = _floats(lim.get(k), 1, source=source, where=where, fld=f"limit {k}")[0]
    return UrdfJoint(name, jtype, ends["parent"], ends["child"], xyz, R, axis,
                     None if mimic is None else mimic.get("joint", "?"), damping, friction, limit)


# --- rigid-body arithmetic (plain floats, fixed order: deterministic) ----------------------------------------------

def compose(a, b):
    """(R, p) of transform a followed by b: (Ra Rb, pa + Ra pb)."""
    Ra, pa = a
    Rb, pb = b
    return ([[float(x) for x in row] for row in matmul(Ra, Rb)], [float(pa[k] + matvec(Ra, pb)[k]) for k in range(3)])


def rotate_inertia(R, six) -> list:
    """[ixx, iyy, izz, ixy, ixz, iyz] of R I Rᵀ."""
    ixx, iyy, izz, ixy, ixz, iyz = six
    I = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
    M = matmul(matmul(R, I), transpose(R))
    return [float(M[0][0]), float(M[1][1]), float(M[2][2]), float(M[0][1]), float(M[0][2]), float(M[1][2])]


def lump(parts) -> Inertial:
    """One body of the rigid ``parts`` (Inertials in a common frame): total mass, mass centre, inertia about it
    (parallel-axis theorem). One part is returned as it is (m·x/m may differ from x in the last bit)."""
    if len(parts) == 1:
        return parts[0]
    mass = 0.0
    for p in parts:
        mass += p.mass
    if mass == 0.0:
        six = [0.0] * 6
        for p in parts:
            six = [s + x for s, x in zip(six, p.inertia)]
        return Inertial(0.0, [0.0, 0.0, 0.0], six)
    com = [0.0, 0.0, 0.0]
    for p in parts:
        com = [c + p.mass * x for c, x in zip(com, p.com)]
    com = [c / mass for c in com]
    six = [0.0] * 6
    for p in parts:
        dx, dy, dz = (x - c for x, c in zip(p.com, com))
        m = p.mass
        shift = [m * (dy * dy + dz * dz), m * (dx * dx + dz * dz), m * (dx * dx + dy * dy),
                 -m * dx * dy, -m * dx * dz, -m * dy * dz]
        six = [s + x + y for s, x, y in zip(six, p.inertia, shift)]
    return Inertial(mass, com, six)


def moved(inertial: Inertial, T) -> Inertial:
    """``inertial`` (in frame F) expressed in the frame where F sits at T = (R, p)."""
    R, p = T
    com = [float(p[k] + matvec(R, inertial.com)[k]) for k in range(3)]
    return Inertial(inertial.mass, com, rotate_inertia(R, inertial.inertia))


def _unit_axis(axis, *, source, where) -> tuple:
    """The normalised axis of a movable joint (URDF's default (1, 0, 0) when absent), entries snapped."""
    if axis is None:
        return (1.0, 0.0, 0.0)
    norm = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    if not math.isfinite(norm) or norm == 0.0:
        raise InputError(f"must be a non-zero finite direction (got {list(axis)})", file=source, where=where,
                         field="axis xyz")
    u = [snap(x / norm, SNAP_TOL) for x in axis]
    norm = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    return tuple(snap(x / norm, SNAP_TOL) for x in u)


# --- the chain ------------------------------------------------------------------------------------------------------

@dataclass
class Options:
    """What a wrapper adds to or overrides in a URDF (see the module docstring); ``file`` is named in errors."""

    file: str
    name: str | None = None
    gravity: tuple = DEFAULT_GRAVITY
    base: str | None = None
    tip: str | None = None
    lock: dict = field(default_factory=dict)
    friction: object = None          # None, "urdf" or {joint: (viscous, coulomb, smoothing)}
    motor_inertia: dict = field(default_factory=dict)
    overrides: dict = field(default_factory=dict)   # link → {mass, com, inertia}
    payload: tuple | None = None     # (link, Inertial)
    limits: dict = field(default_factory=dict)      # joint → JointLimits the wrapper tightens the URDF's to


def _tree(uf: UrdfFile):
    """Parent joint of each link, children joints of each link (file order), the root; refuses forests and loops."""
    src = uf.source
    if not uf.links:
        raise InputError("has no <link> elements: a URDF robot is a tree of links (at least a base and the links its "
                         "movable joints move)", file=src)
    parent: dict = {}
    children: dict = {l: [] for l in uf.links}
    for j in uf.joints:
        for end in ("parent", "child"):
            ln = getattr(j, end)
            if ln not in uf.links:
                raise InputError(f"names {end} link {shown(ln)}, which is not a <link> of the file", file=src,
                                 where=f"joint {shown(j.name)}", field=end)
        if j.child in parent:
            raise InputError(f"link {shown(j.child)} is the child of joints {shown(parent[j.child].name)} and "
                             f"{shown(j.name)}: a closed chain (armgen models trees of serial chains)", file=src,
                             where=f"joint {shown(j.name)}", field="child")
        parent[j.child] = j
        children[j.parent].append(j)
    roots = [l for l in uf.links if l not in parent]
    if not roots:
        raise InputError("every link is some joint's child: a closed chain (armgen models trees of serial chains)",
                         file=src)
    if len(roots) > 1:
        raise InputError(f"has several roots (links that are no joint's child): {cut(', '.join(roots))}; a URDF robot "
                         "is one tree", file=src)
    reached, stack = {roots[0]}, [roots[0]]
    while stack:
        for j in children[stack.pop()]:
            if j.child in reached:
                raise InputError(f"link {shown(j.child)} is reached twice: a closed chain", file=src,
                                 where=f"joint {shown(j.name)}")
            reached.add(j.child)
            stack.append(j.child)
    loose = [l for l in uf.links if l not in reached]
    if loose:
        raise InputError(f"links {cut(', '.join(loose))} form a closed chain (no path from the root {shown(roots[0])} "
                         "reaches them)", file=src)
    return parent, children, roots[0]


def _is_movable(j: UrdfJoint, opts: Options) -> bool:
    return j.type != "fixed" and j.name not in opts.lock


def _find_tip(children: dict, base: str, opts: Options) -> str:
    """Follow the only branch that holds movable joints from ``base``; the tip is where none is left.

    Whether each link's subtree holds a movable joint is found by one walk without recursion (a chain of thousands
    of fixed joints is no deeper for it than one joint)."""
    order, stack = [], [base]
    while stack:                       # links below base, each before its children
        order.append(stack.pop())
        stack += [j.child for j in children[order[-1]]]
    below: dict = {}
    for link in reversed(order):       # children before their parent
        below[link] = any(_is_movable(j, opts) or below[j.child] for j in children[link])
    cur = base
    while True:
        ways = [j for j in children[cur] if _is_movable(j, opts) or below[j.child]]
        if not ways:
            return cur
        if len(ways) > 1:
            names = cut(", ".join(shown(j.name) for j in ways))
            raise InputError(f"the movable joints branch at link {shown(cur)} (joints {names}): armgen models one "
                             "serial chain; wrap the URDF in a robot TOML with tip = \"<link>\" (and lock = { joint = "
                             "value } for joints to hold fixed)", file=opts.file)
        cur = ways[0].child


def _fixed_transform(j: UrdfJoint, opts: Options):
    """(R, p) from parent to child of a fixed or locked joint."""
    T = (j.rotation, j.translation)
    if j.name in opts.lock:
        u = _unit_axis(j.axis, source=opts.file, where=f"joint {shown(j.name)}")
        R, p = numeric_axis_motion("prismatic" if j.type == "prismatic" else "revolute", u, opts.lock[j.name])
        T = compose(T, (R, p))
    return T


def _check_chain_joint(j: UrdfJoint, opts: Options, src: str) -> None:
    where = f"joint {shown(j.name)}"
    if j.type in REFUSED:
        raise InputError(f"is a {j.type} joint on the base–tip chain: armgen models revolute, continuous, prismatic "
                         "and fixed joints (for a robot on a floating base, wrap the URDF with base = \"<the arm's "
                         "first link>\")", file=src, where=where, field="type")
    if j.mimic is not None and j.name not in opts.lock:
        raise InputError(f"is a <mimic> of joint {shown(j.mimic)}: armgen models independent joints; lock it in a "
                         f"wrapper (lock = {{ {cut(j.name)} = 0.0 }})", file=src, where=where, field="mimic")


def _chain(uf: UrdfFile, parent: dict, children: dict, root: str, opts: Options) -> list:
    """The joints from the base link to the tip link (fixed ones included), checked."""
    src = uf.source
    for jn in opts.lock:
        js = [j for j in uf.joints if j.name == jn]
        if not js:
            raise InputError(f"names joint {shown(jn)}, which is not a <joint> of {shown_path(src)}", file=opts.file,
                             field="lock")
        if js[0].type not in MOVABLE:
            raise InputError(f"joint {shown(jn)} is {js[0].type}: only revolute, continuous and prismatic joints lock",
                             file=opts.file, field=f"lock.{jn}")
    for key, ln in (("base", opts.base), ("tip", opts.tip)):
        if ln is not None and ln not in uf.links:
            raise InputError(f"names link {shown(ln)}, which is not a <link> of {shown_path(src)} (links: "
                             f"{cut(', '.join(list(uf.links)[:12]))}{', …' if len(uf.links) > 12 else ''})",
                             file=opts.file, field=key)
    base = opts.base if opts.base is not None else root
    tip = opts.tip if opts.tip is not None else _find_tip(children, base, opts)
    path, cur = [], tip
    while cur != base:
        if cur not in parent:
            raise InputError(f"link {shown(tip)} is not below the base link {shown(base)}", file=opts.file, field="tip")
        path.append(parent[cur])
        cur = parent[cur].parent
    path.reverse()
    for j in path:
        _check_chain_joint(j, opts, src)
    if not any(_is_movable(j, opts) for j in path):
        raise InputError(f"no movable joint between the base {shown(base)} and the tip {shown(tip)}", file=opts.file,
                         field="tip")
    return path


@dataclass
class _Bodies:
    """Which body each URDF link belongs to (0: the base, the world; k: the body moved by the k-th movable joint),
    where it sits in that body's frame (the child link of the movable joint), the movable joints and their fixed
    transforms from the previous body's frame, and the links dropped: (link, mass, the movable joint they hang
    from)."""

    body_of: dict
    frame_in_body: dict
    joints: list
    befores: list
    dropped: list


def _bodies(uf: UrdfFile, children: dict, path: list, base: str, opts: Options) -> _Bodies:
    identity = ([list(r) for r in IDENTITY], [0.0, 0.0, 0.0])
    out = _Bodies({base: 0}, {base: identity}, [], [], [])
    for j in path:
        T_parent = out.frame_in_body[j.parent]
        if _is_movable(j, opts):
            out.joints.append(j)
            out.befores.append(compose(T_parent, (j.rotation, j.translation)))
            out.body_of[j.child], out.frame_in_body[j.child] = len(out.joints), identity
        else:
            out.body_of[j.child] = len(out.joints)
            out.frame_in_body[j.child] = compose(T_parent, _fixed_transform(j, opts))
    on_path = {j.name for j in path}
    for ln in list(out.body_of):     # off-chain subtrees: rigid parts lumped, the rest below a movable joint dropped
        stack = [j for j in reversed(children[ln]) if j.name not in on_path]   # the next joint last
        while stack:
            j = stack.pop()
            if _is_movable(j, opts):
                sub = [j.child]
                for link in sub:          # grows while read: breadth-first over the subtree
                    sub += [c.child for c in children[link]]
                if out.body_of[j.parent] > 0:
                    out.dropped += [(l, uf.links[l].mass if uf.links[l] else 0.0, j.name) for l in sub]
                continue
            out.body_of[j.child] = out.body_of[j.parent]
            out.frame_in_body[j.child] = compose(out.frame_in_body[j.parent], _fixed_transform(j, opts))
            stack += reversed(children[j.child])
    return out


def _check_targets(uf: UrdfFile, bodies: _Bodies, opts: Options) -> None:
    """Overrides and the payload must name links the chain carries."""
    targets = [("links", l) for l in opts.overrides] + ([("payload.link", opts.payload[0])] if opts.payload else [])
    for what, ln in targets:
        if ln not in uf.links:
            raise InputError(f"names link {shown(ln)}, which is not a <link> of {shown_path(uf.source)}",
                             file=opts.file, field=what)
        if bodies.body_of.get(ln, 0) == 0:
            why = "fixed to the base (part of the world)" if ln in bodies.body_of else "not carried by the chain"
            raise InputError(f"link {shown(ln)} is {why}: its mass changes nothing", file=opts.file,
                             field=f"links.{ln}" if what == "links" else what)
    movable = [j.name for j in bodies.joints]
    for fld, table in (("motor_inertia", opts.motor_inertia), ("limits", opts.limits),
                       ("friction", opts.friction if isinstance(opts.friction, dict) else {})):
        for jn in table:
            if jn not in movable:
                raise InputError(f"names joint {shown(jn)}, which is not a movable joint of the chain (movable "
                                 f"joints: {cut(', '.join(movable))})", file=opts.file, field=f"{fld}.{jn}")


def _body_link(uf: UrdfFile, bodies: _Bodies, i: int, opts: Options) -> Link:
    """Link i (0-based) of the robot: joint i's frame and the lumped body it moves."""
    src, j, b = uf.source, bodies.joints[i], i + 1
    members = [ln for ln, body in bodies.body_of.items() if body == b]
    parts = []
    for ln in members:
        ine = _overridden(uf.links[ln], opts.overrides.get(ln))
        if ine is not None:
            parts.append(moved(ine, bodies.frame_in_body[ln]))
        if opts.payload and opts.payload[0] == ln:
            parts.append(moved(opts.payload[1], bodies.frame_in_body[ln]))
    if not parts:
        raise InputError(f"link {shown(j.child)} (moved by joint {shown(j.name)}) has no <inertial>, nor any link "
                         "fixed to it: the URDF looks kinematics-only (visual and collision shapes only); give the "
                         f"mass data in a wrapper ([links.{cut(j.child)}] mass, com, inertia)", file=src,
                         where=f"link {shown(j.child)}", field="inertial")
    body = lump(parts)
    check_inertia(body.inertia, file=src, where=f"link {shown(j.child)}", name="inertial inertia (lumped)")
    R, p = bodies.befores[i]
    frame = JointFrame(tuple(float(x) for x in p), tuple(tuple(snap(float(x), SNAP_TOL) for x in row) for row in R),
                       _unit_axis(j.axis, source=src, where=f"joint {shown(j.name)}"), j.name, tuple(members),
                       tuple((tuple(tuple(float(x) for x in row) for row in bodies.frame_in_body[ln][0]),
                              tuple(float(x) for x in bodies.frame_in_body[ln][1])) for ln in members))
    viscous, coulomb, smoothing = _friction_of(j, opts, src)
    return Link("prismatic" if j.type == "prismatic" else "revolute", 0.0, 0.0, 0.0, 0.0, body.mass,
                tuple(body.com), tuple(body.inertia), viscous, coulomb, smoothing,
                opts.motor_inertia.get(j.name, 0.0), frame,
                tightened(urdf_limits(j), opts.limits.get(j.name), file=opts.file, name=f"limits.{j.name}"))


def urdf_limits(j) -> JointLimits:
    """The :class:`JointLimits` of a URDF joint's ``<limit>``: a continuous joint has no position limit, an effort or
    velocity ≤ 0 is unknown (None), and so is every attribute the file leaves out."""
    lim = j.limit
    positive = {k: (lim[k] if lim.get(k) is not None and lim[k] > 0 else None) for k in ("velocity", "effort")}
    if j.type == "continuous":
        return JointLimits(None, None, **positive)
    return JointLimits(lim.get("lower"), lim.get("upper"), **positive)


def tightened(urdf: JointLimits, wrapper: JointLimits | None, *, file: str, name: str) -> JointLimits:
    """``urdf``'s limits with the wrapper's where it gives one: a wrapper tightens a limit (a higher lower, a lower
    upper or bound), or sets one the URDF lacks; a looser value is an :class:`InputError` naming the field."""
    if wrapper is None:
        return urdf
    out = {}
    for key in ("lower", "upper", "velocity", "effort", "acceleration"):
        mine, theirs = getattr(wrapper, key), getattr(urdf, key)
        if mine is not None and theirs is not None and (mine < theirs if key == "lower" else mine > theirs):
            raise InputError(f"must be {'at least' if key == 'lower' else 'at most'} the URDF's {key} limit "
                             f"{theirs:g} (got {mine:g}): a wrapper tightens limits, never loosens them", file=file,
                             field=f"{name}.{key}")
        out[key] = theirs if mine is None else mine
    if out["lower"] is not None and out["upper"] is not None and not out["lower"] < out["upper"]:
        raise InputError(f"leaves no range: lower {out['lower']:g} is not below upper {out['upper']:g}", file=file,
                         field=name)
    return JointLimits(**out)


def _dropped_warnings(dropped) -> list[str]:
    by_joint: dict = {}
    for link, mass, jn in dropped:
        by_joint.setdefault(jn, []).append(f"{cut(link)} ({mass:g} kg)")
    return [f"joint {shown(jn)} is movable and off the base–tip chain: links {cut(', '.join(ls))} hanging from it "
            "are dropped (lock it to keep their mass)" for jn, ls in by_joint.items()]


def urdf_robot(uf: UrdfFile, opts: Options, *, source: str, strict: bool = False) -> Robot:
    """The serial chain of ``uf`` from base to tip as a validated :class:`Robot` (convention ``urdf``)."""
    parent, children, root = _tree(uf)
    path = _chain(uf, parent, children, root, opts)
    bodies = _bodies(uf, children, path, opts.base if opts.base is not None else root, opts)
    _check_targets(uf, bodies, opts)
    links = tuple(_body_link(uf, bodies, i, opts) for i in range(len(bodies.joints)))
    name = opts.name if opts.name is not None else uf.name
    if not valid_name(name):
        raise InputError(f"the robot name {shown(name)} (<robot name>) is not a name of {NAME_RULE}: wrap the URDF "
                         "in a robot TOML (urdf = \"...\") with name = \"...\"", file=uf.source, field="robot name")
    robot = Robot(name, "urdf", tuple(opts.gravity), links, source=source, urdf=uf.source)
    return assemble_robot(robot, strict=strict, warnings=tuple(_dropped_warnings(bodies.dropped)))


def _overridden(ine: Inertial | None, ov: dict | None) -> Inertial | None:
    if not ov:
        return ine
    base = ine if ine is not None else Inertial(0.0, [0.0, 0.0, 0.0], [0.0] * 6)
    return Inertial(ov.get("mass", base.mass), list(ov.get("com", base.com)), list(ov.get("inertia", base.inertia)))


def _friction_of(j: UrdfJoint, opts: Options, src: str):
    if opts.friction == "urdf":
        for v, fld in ((j.damping, "dynamics damping"), (j.friction, "dynamics friction")):
            if v < 0:
                raise InputError(f"must be ≥ 0 to serve as friction (got {v:g})", file=src,
                                 where=f"joint {shown(j.name)}", field=fld)
        return j.damping, j.friction, DEFAULT_SMOOTHING
    if isinstance(opts.friction, dict) and j.name in opts.friction:
        return opts.friction[j.name]
    return 0.0, 0.0, DEFAULT_SMOOTHING


# --- entry points ---------------------------------------------------------------------------------------------------

def load_urdf(path: str | Path, *, strict: bool = False) -> Robot:
    """A bare URDF file as a robot: every default (root to the end of the movable joints, no friction, gravity
    (0, 0, −9.81) in the base frame)."""
    uf = read_urdf(path)
    return urdf_robot(uf, Options(file=str(path)), source=str(path), strict=strict)


def urdf_location(spec, *, file: str, base: Path) -> Path:
    """The URDF a wrapper names: a path relative to the wrapper's folder, or ``{ package, path }`` inside an
    installed distribution (``path`` matched against the end of the distribution's file list)."""
    if isinstance(spec, str) and spec:
        p = Path(spec)
        return p if p.is_absolute() else base / p
    if not isinstance(spec, dict):
        raise InputError(f"must be a path (string) or a table {{ package, path }} (got {shown(spec)})", file=file,
                         field="urdf")
    spec = _table(spec, ("package", "path"), file=file, where=None, name="urdf", required=("package", "path"))
    pkg, rel = spec["package"], spec["path"]
    if not isinstance(pkg, str) or not isinstance(rel, str) or not pkg or not rel:
        raise InputError("package and path must be non-empty strings", file=file, field="urdf")
    try:
        dist = metadata.distribution(pkg)
    except metadata.PackageNotFoundError:
        extra = (f" (armgen's [{EXTRAS[pkg]}] extra: pip install '.[{EXTRAS[pkg]}]' in armgen's checkout)"
                 if pkg in EXTRAS else "")
        raise InputError(f"the URDF is read from the distribution {shown(pkg)}, which is not installed: pip install "
                         f"{pkg}{extra}", file=file, field="urdf.package") from None
    rel = rel.strip("/")
    hits = [f for f in (dist.files or []) if str(f) == rel or str(f).endswith("/" + rel)]
    if not hits:
        raise InputError(f"no file of the installed {shown(pkg)} {dist.version} ends with {shown(rel)}", file=file,
                         field="urdf.path")
    if len(hits) > 1:
        raise InputError(f"{len(hits)} files of {shown(pkg)} end with {shown(rel)} "
                         f"({cut(', '.join(str(h) for h in hits[:4]))}): give more of the path", file=file,
                         field="urdf.path")
    return Path(str(dist.locate_file(hits[0])))


def _joint_table(value, *, file, name, convert) -> dict:
    if not isinstance(value, dict):
        raise InputError(f"must be a table keyed by joint name (got {shown(value)})", file=file, field=name)
    return {str(k): convert(v, f"{name}.{k}") for k, v in value.items()}


def _inertial_override(raw, *, file, fld) -> dict:
    raw = _table(raw, BODY_FIELDS, file=file, where=None, name=fld)
    out = {}
    if "mass" in raw:
        out["mass"] = _number(raw["mass"], file=file, where=None, name=f"{fld}.mass", low=0.0)
    if "com" in raw:
        out["com"] = list(_vector(raw["com"], 3, file=file, where=None, name=f"{fld}.com"))
    if "inertia" in raw:
        out["inertia"] = list(_vector(raw["inertia"], 6, file=file, where=None, name=f"{fld}.inertia"))
        check_inertia(out["inertia"], file=file, where=None, name=f"{fld}.inertia")
    return out


def wrapper_robot(data: dict, *, source: str, strict: bool = False) -> Robot:
    """A robot TOML that wraps a URDF (see the module docstring for the schema)."""
    file = source
    data = _table(data, WRAPPER_FIELDS, file=file, where=None, name="")
    path = urdf_location(data["urdf"], file=file, base=Path(source).parent)
    check_not_special(path, "URDF")
    if not path.is_file():
        raise InputError(f"URDF file not found: {shown_path(path)}", file=file, field="urdf")
    opts = Options(file=file)
    if "name" in data:
        if not valid_name(data["name"]):
            raise InputError(f"must be a name of {NAME_RULE} (got {shown(data['name'])})", file=file, field="name")
        opts.name = data["name"]
    opts.gravity = _vector(data.get("gravity", list(DEFAULT_GRAVITY)), 3, file=file, where=None, name="gravity")
    for key in ("base", "tip"):
        if key in data:
            if not isinstance(data[key], str) or not data[key]:
                raise InputError(f"must be a link name (got {shown(data[key])})", file=file, field=key)
            setattr(opts, key, data[key])
    opts.lock = _joint_table(data.get("lock", {}), file=file, name="lock",
                             convert=lambda v, f: _number(v, file=file, where=None, name=f))
    fr = data.get("friction")
    if fr == "urdf" or fr is None:
        opts.friction = fr
    elif isinstance(fr, dict):
        def one(v, f):   # a joint's friction: the fields, ranges and defaults of a DH link's (ROBOT_FIELDS)
            v = _table(v, FRICTION_FIELDS, file=file, where=None, name=f)
            return tuple(field_number(f"links[].friction.{k}", ROBOT_FIELDS.value(f"links[].friction.{k}", v),
                                      file=file, where=None, name=f"{f}.{k}") for k in FRICTION_FIELDS)
        opts.friction = _joint_table(fr, file=file, name="friction", convert=one)
    else:
        raise InputError(f"must be \"urdf\" (import <dynamics damping friction>) or a table of joints "
                         f"{{ viscous, coulomb, smoothing }} (got {shown(fr)})", file=file, field="friction")
    opts.motor_inertia = _joint_table(data.get("motor_inertia", {}), file=file, name="motor_inertia",
                                      convert=lambda v, f: _number(v, file=file, where=None, name=f, low=0.0))
    opts.limits = _joint_table(data.get("limits", {}), file=file, name="limits",
                               convert=lambda v, f: limits_table(v, file=file, where=None, name=f))
    links = data.get("links", {})
    if not isinstance(links, dict):
        raise InputError("must be a table of links ([links.<URDF link name>] mass, com, inertia)", file=file,
                         field="links")
    opts.overrides = {str(k): _inertial_override(v, file=file, fld=f"links.{k}") for k, v in links.items()}
    if "payload" in data:
        pl = _table(data["payload"], ("link",) + BODY_FIELDS, file=file, where=None, name="payload",
                    required=("link", "mass"))
        if not isinstance(pl["link"], str):
            raise InputError(f"must be a link name (got {shown(pl['link'])})", file=file, field="payload.link")
        ov = _inertial_override({k: v for k, v in pl.items() if k != "link"}, file=file, fld="payload")
        opts.payload = (pl["link"], Inertial(ov["mass"], ov.get("com", [0.0, 0.0, 0.0]), ov.get("inertia", [0.0] * 6)))
    uf = read_urdf(path)
    return urdf_robot(uf, opts, source=source, strict=strict)

"""Symbolic Euler–Lagrange dynamics (SymPy): D(q), C(q, dq), G(q), F(dq) with symbolic link parameters.

The plant is D(q) ddq + C(q, dq) dq + G(q) + F(dq) = τ (docs/conventions.md §3) with

- D = Σ_i (m_i Jv_iᵀ Jv_i + Jω_iᵀ R_i I_i R_iᵀ Jω_i) + diag(motor inertia), the rotational term as Jl_iᵀ I_i Jl_i
  with Jl_i = R_iᵀ Jω_i the angular velocity Jacobian in link i's frame, carried link to link (column j of Jl_i is
  link i−1's column turned by link i's local rotation, a function of q_i alone; column i is the joint's constant
  axis): cheaper than R_iᵀ z_j from base-frame quantities (Panda D 1,939 → 1,624, C 13,486 → 9,421 instructions),
- C from the Christoffel symbols of D, C_kj = Σ_i ½(∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k) dq_i,
  so that Ḋ − 2C is skew-symmetric,
- G = ∂V/∂q = −Σ_i m_i Jv_iᵀ g, V the potential energy, g the base-frame gravity vector,
- F = viscous·dq + coulomb·tanh(dq/smoothing).

How (speed): ``sympy.diff`` of the assembled D blows up with the chain's length (PUMA 560: 11 s of 12 s
were spent in ``diff``). Instead the kinematic recursion itself is run on dual numbers — each quantity
carries its partial derivatives with respect to q — and every frame's rotation and origin, each COM,
each Jacobian entry and each D entry and derivative is given a name (an intermediate symbol whose
definition is a small expression in q, p and earlier names). ∂D/∂q_k then comes out of the product
rule on small expressions, exactly; nothing is simplified or approximated. The intermediate names are
kept in ``SymbolicDynamics.definitions``; ``D``, ``C``, ``G`` are the same matrices written in q, dq
and p only (expanded on first access), while the CasADi translation works on the compact form.

Parameter vector ``p``: every link parameter that is non-zero in the robot file is a symbol, in this
order per link (link 1 first): ``a, d, mass, com.x, com.y, com.z, inertia.ixx, inertia.iyy,
inertia.izz, inertia.ixy, inertia.ixz, inertia.iyz, motor_inertia, viscous, coulomb, smoothing``,
named ``link<i>.<field>``. A zero in the file is a structural zero (it keeps expressions small and
cannot be varied); α, the θ offsets (and d offsets of prismatic joints only through ``d``) and
gravity are fixed. ``smoothing`` is a parameter only where ``coulomb`` is non-zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from armgen.derive.mechanics.kinematics import chain_kinematics, joint_models, link_jacobians, matvec, transpose
from armgen.derive.mechanics.robot import Robot

INERTIA_FIELDS = ("inertia.ixx", "inertia.iyy", "inertia.izz", "inertia.ixy", "inertia.ixz", "inertia.iyz")
PARAM_FIELDS = ("a", "d", "mass", "com.x", "com.y", "com.z", "inertia.ixx", "inertia.iyy", "inertia.izz",
                "inertia.ixy", "inertia.ixz", "inertia.iyz", "motor_inertia", "viscous", "coulomb", "smoothing")


def link_values(robot: Robot, i: int) -> dict[str, float]:
    """The numeric values of link ``i``'s (0-based) parameters, keyed by ``PARAM_FIELDS``."""
    l = robot.links[i]
    vals = [l.a, l.d, l.mass, *l.com, *l.inertia, l.motor_inertia, l.viscous, l.coulomb, l.smoothing]
    return dict(zip(PARAM_FIELDS, vals))


@dataclass
class Parameters:
    """The layout of ``p``: names, SymPy symbols and the robot file's values, in order."""

    names: list[str]
    symbols: list[sp.Symbol]
    values: list[float]

    def index(self, name: str) -> int:
        """Position of parameter ``name`` in ``p``."""
        return self.names.index(name)


def robot_parameters(robot: Robot) -> tuple[Parameters, list[dict[str, sp.Expr]]]:
    """Build the parameter vector of ``robot`` and, per link, the expression of each field (a symbol, or 0)."""
    names, syms, vals, per_link = [], [], [], []
    for i in range(robot.n):
        v = link_values(robot, i)
        fields = {}
        for f in PARAM_FIELDS:
            free = v[f] != 0.0 and not (f == "smoothing" and v["coulomb"] == 0.0)
            if free:
                name = f"link{i + 1}.{f}"
                s = sp.Symbol(name.replace(".", "_"), real=True)
                names.append(name), syms.append(s), vals.append(float(v[f]))
                fields[f] = s
            else:
                fields[f] = sp.Float(v[f]) if f == "smoothing" else sp.Integer(0)
        per_link.append(fields)
    return Parameters(names, syms, vals), per_link


class _Tape:
    """Intermediate symbols ``_w<k>`` and their definitions, in the order they were made."""

    def __init__(self):
        self.definitions: list[tuple[sp.Symbol, sp.Expr]] = []

    def name(self, e):
        """A symbol standing for ``e`` (or ``e`` itself when it is already an atom or ±atom)."""
        if not isinstance(e, sp.Basic) or e.is_Atom:
            return e
        if e.is_Mul and len(e.args) == 2 and e.args[0].is_Number and e.args[1].is_Atom:
            return e
        s = sp.Symbol(f"_w{len(self.definitions)}", real=True)
        self.definitions.append((s, e))
        return s


def _is_zero(x) -> bool:
    return not isinstance(x, _Dual) and (x == 0)


class _Dual:
    """A scalar with its partial derivatives with respect to q: value ``v`` and sparse ``d = {k: ∂v/∂q_k}``."""

    __slots__ = ("v", "d")

    def __init__(self, v, d=None):
        self.v, self.d = v, d if d is not None else {}

    def __add__(self, other):
        if _is_zero(other):
            return self
        if not isinstance(other, _Dual):
            return _Dual(self.v + other, self.d)
        d = dict(self.d)
        for k, x in other.d.items():
            d[k] = d[k] + x if k in d else x
        return _Dual(self.v + other.v, d)

    __radd__ = __add__

    def __neg__(self):
        return _Dual(-self.v, {k: -x for k, x in self.d.items()})

    def __sub__(self, other):
        return self + (-other)

    def __rsub__(self, other):
        return (-self) + other

    def __mul__(self, other):
        if _is_zero(other):
            return 0
        if not isinstance(other, _Dual):
            if other == 1:
                return self
            if other == -1:
                return -self
            return _Dual(self.v * other, {k: x * other for k, x in self.d.items()})
        d = {k: x * other.v for k, x in self.d.items()}
        for k, x in other.d.items():
            d[k] = d[k] + self.v * x if k in d else self.v * x
        return _Dual(self.v * other.v, d)

    __rmul__ = __mul__


def _dsin(x):
    return _Dual(sp.sin(x.v), {k: sp.cos(x.v) * dx for k, dx in x.d.items()})


def _dcos(x):
    return _Dual(sp.cos(x.v), {k: -sp.sin(x.v) * dx for k, dx in x.d.items()})


def _value(x):
    return x.v if isinstance(x, _Dual) else x


def _partial(x, k):
    return x.d.get(k, 0) if isinstance(x, _Dual) else 0


def _dsum(xs):
    """Sum of duals and scalars with one ``sympy.Add`` per component (no quadratic re-flattening)."""
    vals, parts = [], {}
    for x in xs:
        if isinstance(x, _Dual):
            vals.append(x.v)
            for k, dx in x.d.items():
                parts.setdefault(k, []).append(dx)
        elif not _is_zero(x):
            vals.append(x)
    return _Dual(sp.Add(*vals), {k: sp.Add(*v) for k, v in parts.items()})


def _named(tape: _Tape, x):
    if not isinstance(x, _Dual):
        return tape.name(x)
    d = {k: tape.name(dx) for k, dx in x.d.items() if dx != 0}
    return _Dual(tape.name(x.v), d)


class SymbolicDynamics:
    """D, C, G, F of a robot as SymPy matrices in q, dq and the parameter symbols (units of docs/conventions.md §3:
    D in kg m^2, C dq, G and F in N m; q in rad or m).

    ``D``, ``C``, ``G`` are written in q, dq, p only (built on first access from the compact form).
    The compact form — ``compact()`` — holds the same matrices in terms of intermediate symbols whose
    ``definitions`` (symbol, expression) come in dependency order.
    """

    def __init__(self, robot: Robot, q, dq, params: Parameters, D, C, G, F, definitions=()):
        self.robot, self.q, self.dq, self.params = robot, q, dq, params
        self.F = F
        self.definitions = list(definitions)
        self._compact = (D, C, G)
        self._expanded = None if self.definitions else (D, C, G)

    def compact(self) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
        """(D, C, G) in terms of q, dq, p and the intermediate symbols of ``definitions``."""
        return self._compact

    def _expand(self):
        if self._expanded is None:
            resolved = {}
            for s, e in self.definitions:
                resolved[s] = e.xreplace(resolved)
            self._expanded = tuple(M.xreplace(resolved) for M in self._compact)
        return self._expanded

    @property
    def D(self) -> sp.Matrix:
        """Mass matrix D(q) (kg m^2, kg m, kg by joint types)."""
        return self._expand()[0]

    @property
    def C(self) -> sp.Matrix:
        """Coriolis/centrifugal matrix C(q, dq) from the Christoffel symbols of D."""
        return self._expand()[1]

    @property
    def G(self) -> sp.Matrix:
        """Gravity vector G(q) = ∂V/∂q (N m or N)."""
        return self._expand()[2]


def derive(robot: Robot) -> SymbolicDynamics:
    """Derive the Euler–Lagrange matrices of ``robot`` symbolically: D(q) (kg m^2), C(q, dq) (Christoffel
    form, N m s/rad), G(q) and F(dq) (N m), exactly (no ``simplify``, no numeric approximation)."""
    n = robot.n
    q = [sp.Symbol(f"q{i + 1}", real=True) for i in range(n)]
    dq = [sp.Symbol(f"dq{i + 1}", real=True) for i in range(n)]
    params, fields = robot_parameters(robot)
    tape = _Tape()
    # D does not depend on q1: moving joint 1 turns (revolute) or shifts (prismatic) the whole chain about
    # or along a fixed axis, which leaves the kinetic energy unchanged. Setting q1 = 0 in the kinematics of
    # D says so structurally (SymPy cannot find the cancellation itself) and makes ∂D/∂q1 = 0 exactly.
    qd = [_Dual(sp.Integer(0))] + [_Dual(q[i], {i: sp.Integer(1)}) for i in range(1, n)]
    lengths = [(f["a"], f["d"]) for f in fields]
    coms = [(f["com.x"], f["com.y"], f["com.z"]) for f in fields]
    kin = chain_kinematics(robot, qd, _dsin, _dcos, lengths=lengths, coms=coms,
                           intern=lambda x: _named(tape, x))
    terms = [[[] for _ in range(n)] for _ in range(n)]  # terms[a][b], a <= b, of D_ab
    rotating = [any(f[k] != 0 for k in INERTIA_FIELDS) for f in fields]
    joints = joint_models(robot)
    Jl_cols = []  # link i's angular velocity Jacobian in its own frame, by columns, carried link to link
    for i in range(n):
        f = fields[i]
        Jv, _ = link_jacobians(robot, kin, i)
        if any(rotating[i:]):
            # column j < i is link i−1's turned into frame i (the local rotation depends on q_i alone); column i is
            # the joint's axis in the link frame, a constant (zero for a prismatic joint)
            Rt = transpose(kin.local_R[i])
            own = joints[i].link_axis() if robot.links[i].joint == "revolute" else [0, 0, 0]
            Jl_cols = [[_named(tape, x) for x in matvec(Rt, col)] for col in Jl_cols] + [own]
        cols = i + 1  # columns beyond link i are zero
        if f["mass"] != 0:
            Jv = [[_named(tape, Jv[r][j]) for j in range(cols)] for r in range(3)]
            for a in range(cols):
                for b in range(a, cols):
                    terms[a][b].append(f["mass"] * _dsum(Jv[r][a] * Jv[r][b] for r in range(3)))
        I = [[f["inertia.ixx"], f["inertia.ixy"], f["inertia.ixz"]],
             [f["inertia.ixy"], f["inertia.iyy"], f["inertia.iyz"]],
             [f["inertia.ixz"], f["inertia.iyz"], f["inertia.izz"]]]
        if any(x != 0 for row in I for x in row):
            Jl = [[Jl_cols[j][r] for j in range(cols)] for r in range(3)]
            IJ = [[_named(tape, _dsum(I[r][s] * Jl[s][j] for s in range(3))) for j in range(cols)]
                  for r in range(3)]
            for a in range(cols):
                for b in range(a, cols):
                    terms[a][b].append(_dsum(Jl[r][a] * IJ[r][b] for r in range(3)))
    # G = ∂V/∂q = −Σ m_i Jv_iᵀ g needs the true q1 (gravity is fixed in the base frame): plain kinematics
    kin_g = chain_kinematics(robot, q, sp.sin, sp.cos, lengths=lengths, coms=coms, intern=tape.name)
    g = [sp.Float(x) if x != 0 else 0 for x in robot.gravity]
    G_terms = [[] for _ in range(n)]
    for i in range(n):
        m = fields[i]["mass"]
        if m != 0:
            Jv, _ = link_jacobians(robot, kin_g, i)
            for a in range(i + 1):
                G_terms[a].append(-m * sp.Add(*[Jv[r][a] * g[r] for r in range(3)]))
    D = sp.zeros(n, n)
    dD = [[None] * n for _ in range(n)]
    for a in range(n):
        for b in range(a, n):
            entry = _dsum(terms[a][b] + ([fields[a]["motor_inertia"]] if a == b else []))
            entry = _named(tape, entry)
            D[a, b] = D[b, a] = entry.v
            dD[a][b] = [_partial(entry, k) for k in range(n)]

    def dDdq(a, b, k):
        return dD[a][b][k] if b >= a else dD[b][a][k]

    C = sp.zeros(n, n)
    half = sp.Rational(1, 2)
    for k in range(n):
        for j in range(n):
            C[k, j] = sp.Add(*[half * (dDdq(k, j, i) + dDdq(k, i, j) - dDdq(i, j, k)) * dq[i]
                               for i in range(n)])
    G = sp.Matrix([sp.Add(*G_terms[a]) for a in range(n)])
    F = sp.Matrix([f["viscous"] * dq[i] + f["coulomb"] * sp.tanh(dq[i] / f["smoothing"])
                   for i, f in enumerate(fields)])
    return SymbolicDynamics(robot, q, dq, params, D, C, G, F, tape.definitions)

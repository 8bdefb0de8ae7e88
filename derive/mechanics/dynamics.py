"""CasADi Functions of a robot's dynamics, built from the SymPy derivation.

For a robot named ``<name>`` (units: rad or m, rad/s or m/s, N m or N):

- ``<name>_mass(q)`` → D (n x n), ``<name>_coriolis(q, dq)`` → the matrix C (n x n),
  ``<name>_gravity(q)`` → G, ``<name>_friction(dq)`` → F,
- ``<name>_idyn(q, dq, ddq)`` → τ = D ddq + C dq + G + F,
- ``<name>_fdyn(q, dq, tau)`` → ddq = D⁻¹(τ − C dq − G − F) (a linear solve with D, no explicit inverse),

with the robot file's parameters substituted, and the same six with the parameter vector ``p`` as a
last input, named with a ``_p`` suffix (layout: :mod:`armgen.derive.mechanics.lagrange`).

D and C are the Euler–Lagrange matrices (:mod:`armgen.derive.mechanics.lagrange`). ``idyn`` and the C dq + G in ``fdyn``
come from the recursive Newton–Euler pass (:mod:`armgen.derive.mechanics.rnea`, the same joint model) for URDF robots,
where it is 3–10× smaller than forming C(q, dq) dq (C dq + G + F: UR5 440 instead of 1,416 instructions, Panda 943
instead of 9,773), and so does their C(q, dq): the same Christoffel matrix as ½ ∂(C dq)/∂dq of the pass
(:func:`armgen.derive.mechanics.rnea.coriolis_matrix`; Panda 4,273 instead of 9,436 instructions). DH robots keep C dq +
G and C from the Lagrangian derivation, so that their generated code (``generated/paper``) stays as it is — the pass
would be smaller there too (paper arm 59 instead of 80, PUMA 560 541 instead of 2,987; PUMA's C 1,668 instead of 2,688):
:func:`uses_rnea` is the one switch.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from armgen.derive.mechanics.lagrange import Parameters, SymbolicDynamics, derive, robot_parameters
from armgen.derive.mechanics.rnea import coriolis_matrix, rnea
from armgen.derive.mechanics.robot import Robot
from armgen.derive.mechanics.to_casadi import SympyToCasadi

KINDS = ("mass", "coriolis", "gravity", "friction", "idyn", "fdyn")


@dataclass
class DynamicsExpressions:
    """SX expressions of D, C, G, F in the SX symbols q, dq, p."""

    q: ca.SX
    dq: ca.SX
    p: ca.SX
    D: ca.SX
    C: ca.SX | None    # None when not translated (see to_sx)
    G: ca.SX
    F: ca.SX
    fields: list | None = None   # per link, parameter name → SX entry of p or number (for the RNEA)


def uses_rnea(robot: Robot) -> bool:
    """Whether ``idyn`` and fdyn's C dq + G come from the Newton–Euler pass (URDF robots) or from the Lagrangian
    matrices (DH robots; see the module docstring)."""
    return robot.is_urdf


def to_sx(sym: SymbolicDynamics, coriolis: bool = True) -> DynamicsExpressions:
    """Translate a symbolic derivation into SX over fresh symbols ``q``, ``dq``, ``p``; with ``coriolis=False`` the
    Christoffel C is not translated (``C`` is then None: URDF robots take it from the Newton–Euler pass)."""
    n = sym.robot.n
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    p = ca.SX.sym("p", len(sym.params.symbols))
    mapping = {s: q[i] for i, s in enumerate(sym.q)}
    mapping.update({s: dq[i] for i, s in enumerate(sym.dq)})
    mapping.update({s: p[i] for i, s in enumerate(sym.params.symbols)})
    tr = SympyToCasadi(mapping)
    definitions = getattr(sym, "definitions", ())
    if definitions:  # the compact form: intermediate symbols first, in dependency order
        for s, e in definitions:
            tr.memo[s] = tr(e)
        D, C, G = sym.compact()
    else:
        D, C, G = sym.D, sym.C, sym.G
    # CasADi's common subexpression elimination finds repeats the SymPy names do not (~25% fewer operations)
    if coriolis:
        D, C, G, F = ca.cse([tr.matrix(D), tr.matrix(C), tr.matrix(G), tr.matrix(sym.F)])
    else:
        (D, G, F), C = ca.cse([tr.matrix(D), tr.matrix(G), tr.matrix(sym.F)]), None
    _, per_link = robot_parameters(sym.robot)
    index = {s: k for k, s in enumerate(sym.params.symbols)}
    fields = [{f: (p[index[v]] if v in index else float(v)) for f, v in fl.items()} for fl in per_link]
    return DynamicsExpressions(q, dq, p, D, C, G, F, fields)


@dataclass
class RobotFunctions:
    """The twelve CasADi Functions of a robot and its parameter layout."""

    robot: Robot
    params: Parameters
    functions: dict[str, ca.Function]  # keyed by the Function's name

    def __getitem__(self, kind: str) -> ca.Function:
        """``rf["mass"]`` → ``<name>_mass``; ``rf["mass_p"]`` → ``<name>_mass_p``."""
        return self.functions[f"{self.robot.name}_{kind}"]

    @property
    def p_value(self) -> np.ndarray:
        """The robot file's values of ``p``."""
        return np.array(self.params.values, dtype=float)


def _p_functions(name: str, ex: DynamicsExpressions, robot: Robot) -> list[ca.Function]:
    q, dq, p = ex.q, ex.dq, ex.p
    n = q.numel()
    ddq, tau = ca.SX.sym("ddq", n), ca.SX.sym("tau", n)
    if uses_rnea(robot):
        qs, dqs, ddqs = ([v[i] for i in range(n)] for v in (q, dq, ddq))
        idyn = ca.vertcat(*rnea(robot, qs, dqs, ddqs, ex.fields)) + ex.F
        h = ca.substitute(idyn, ddq, ca.SX.zeros(n))   # the same pass at ddq = 0 (CasADi drops the zero terms)
        C = coriolis_matrix(robot, q, dq, ex.fields)
    else:
        h = ca.mtimes(ex.C, dq) + ex.G + ex.F
        idyn = ca.mtimes(ex.D, ddq) + h
        C = ex.C
    fs = [
        ca.Function(f"{name}_mass_p", [q, p], [ex.D], ["q", "p"], ["D"]),
        ca.Function(f"{name}_coriolis_p", [q, dq, p], [C], ["q", "dq", "p"], ["C"]),
        ca.Function(f"{name}_gravity_p", [q, p], [ex.G], ["q", "p"], ["G"]),
        ca.Function(f"{name}_friction_p", [dq, p], [ex.F], ["dq", "p"], ["F"]),
        ca.Function(f"{name}_idyn_p", [q, dq, ddq, p], [idyn], ["q", "dq", "ddq", "p"], ["tau"]),
    ]
    # forward dynamics: a linear solve with D (SX: CasADi's symbolic QR factorisation of D, expanded;
    # no explicit inverse; code-generable and usable inside SX and MX graphs)
    fs.append(ca.Function(f"{name}_fdyn_p", [q, dq, tau, p], [ca.solve(ex.D, tau - h)],
                          ["q", "dq", "tau", "p"], ["ddq"]))
    return fs


def build_functions(robot: Robot, sym: SymbolicDynamics | None = None) -> RobotFunctions:
    """Derive (unless ``sym`` is given) and build the robot's twelve CasADi Functions."""
    sym = sym if sym is not None else derive(robot)
    ex = to_sx(sym, coriolis=not uses_rnea(robot))
    pval = ca.DM(sym.params.values) if sym.params.values else ca.DM(0, 1)
    functions = {}
    for fp in _p_functions(robot.name, ex, robot):
        functions[fp.name()] = fp
        base = fp.name()[:-2]
        ins = [ca.SX.sym(nm, fp.size1_in(k)) for k, nm in enumerate(fp.name_in()[:-1])]
        functions[base] = ca.Function(base, ins, [fp(*ins, pval)], fp.name_in()[:-1], fp.name_out())
    order = [f"{robot.name}_{k}" for k in KINDS] + [f"{robot.name}_{k}_p" for k in KINDS]
    return RobotFunctions(robot, sym.params, {k: functions[k] for k in order})


@lru_cache(maxsize=32)
def robot_functions(robot: Robot) -> RobotFunctions:
    """The robot's CasADi functions, derived once per robot per process."""
    return build_functions(robot)


def plant_acceleration(robot: Robot) -> ca.Function:
    """``<robot>_fdyn_sx(q, dq, tau, p)`` → ddq = D⁻¹(τ − C dq − G − F(dq)) as one SX Function (friction
    included, no disturbance; ``p``: the robot's parameter vector, :mod:`armgen.derive.mechanics.lagrange`).

    ``robot_functions(robot)["fdyn_p"]`` is an MX linear solve (CasADi's QR linsol) that does not expand
    to SX; this writes the same solve on the SX mass, Coriolis, gravity and friction functions (symbolic
    QR of the small D), for code that needs the plant as scalar operations (the export's example plant); tests
    check it against ``fdyn``."""
    rf = robot_functions(robot)
    n = robot.n
    q, dq, tau = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("tau", n)
    p = ca.SX.sym("p", len(rf.params.names))
    h = ca.mtimes(rf["coriolis_p"](q, dq, p), dq) + rf["gravity_p"](q, p) + rf["friction_p"](dq, p)
    ddq = ca.solve(rf["mass_p"](q, p), tau - h)
    return ca.Function(f"{robot.name}_fdyn_sx", [q, dq, tau, p], [ca.densify(ddq)], ["q", "dq", "tau", "p"],
                       ["ddq"])

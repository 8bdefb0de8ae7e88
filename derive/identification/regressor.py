"""The regressor form of a robot's inverse dynamics, τ = Y(q, dq, ddq) π.

π holds, per body i (base to tip), the ten barycentric parameters in Pinocchio's order (``toDynamicParameters``):
m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz — the mass (kg), the first moment of mass (kg m) and the inertia
about the origin of the body's frame (kg m², I_o = I_c + m (|c|² 1 − c cᵀ)), in that frame: the DH link frame of a DH
robot, the joint frame of a URDF robot (a lumped body's parameters are named after its first URDF link). Then, unless
``friction=False``, per joint: ``fv`` viscous (N m s/rad), ``fc`` Coulomb (N m; column tanh(dq / smoothing), the
robot's smoothing) and ``Ia`` reflected motor inertia (kg m²; column ddq). The Newton–Euler pass of
:mod:`armgen.derive.mechanics.rnea` in its barycentric form (:func:`~armgen.derive.mechanics.rnea.barycentric_wrench`)
is linear in π, so Y is its exact Jacobian; ``<robot>_regressor(q, dq, ddq)`` → Y (n x P) is a CasADi SX Function,
built on demand (not one of generate's twelve).

Names: ``<body>.<parameter>`` with ``<body>`` ``link<i>`` (DH) or the body's first URDF link, and
``<joint>.fv|fc|Ia`` with ``<joint>`` ``joint<i>`` (DH) or the URDF joint's name.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from armgen.derive.mechanics.rnea import barycentric_wrench, rnea
from armgen.derive.mechanics.robot import Robot

#: a body's ten barycentric parameters, in Pinocchio's order
BODY_PARAMETERS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
#: a joint's friction and motor parameters
JOINT_PARAMETERS = ("fv", "fc", "Ia")


def body_name(robot: Robot, i: int) -> str:
    """How parameter names call body ``i`` (0-based): ``link<i+1>``, or a URDF body's first link."""
    f = robot.links[i].frame
    return f.links[0] if f is not None and f.links else f"link{i + 1}"


def joint_name(robot: Robot, i: int) -> str:
    """How parameter names call joint ``i`` (0-based): ``joint<i+1>``, or the URDF joint's name."""
    f = robot.links[i].frame
    return f.name if f is not None and f.name else f"joint{i + 1}"


def parameter_names(robot: Robot, friction: bool = True) -> list[str]:
    """The names of π, in order (see the module docstring)."""
    names = [f"{body_name(robot, i)}.{p}" for i in range(robot.n) for p in BODY_PARAMETERS]
    if friction:
        names += [f"{joint_name(robot, i)}.{p}" for i in range(robot.n) for p in JOINT_PARAMETERS]
    return names


def body_barycentric(mass: float, com, inertia) -> np.ndarray:
    """The ten barycentric parameters of a body of ``mass`` (kg), COM ``com`` (m) and inertia about the COM
    ``inertia`` = (ixx, iyy, izz, ixy, ixz, iyz) (kg m²), all in the body's frame."""
    c = np.asarray(com, float)
    ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in inertia)
    Ic = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    Io = Ic + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([mass, *(mass * c), Io[0, 0], Io[0, 1], Io[1, 1], Io[0, 2], Io[1, 2], Io[2, 2]])


def body_physical(pi10) -> tuple[float, tuple, tuple]:
    """(mass, COM, inertia about the COM (ixx, iyy, izz, ixy, ixz, iyz)) of ten barycentric parameters (mass > 0)."""
    m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz = (float(x) for x in pi10)
    c = np.array([hx, hy, hz]) / m
    Io = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    Ic = Io - m * (c @ c * np.eye(3) - np.outer(c, c))
    return m, tuple(c), (Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2])


def robot_pi(robot: Robot, friction: bool = True) -> np.ndarray:
    """The robot's own value of π."""
    out = [body_barycentric(l.mass, l.com, l.inertia) for l in robot.links]
    if friction:
        out += [np.array([l.viscous, l.coulomb, l.motor_inertia]) for l in robot.links]
    return np.concatenate(out)


@dataclass(frozen=True)
class Regressor:
    """A robot's regressor: ``function(q, dq, ddq)`` → Y (n x P), the parameter ``names`` and whether friction and
    motor-inertia columns are included."""

    robot: Robot
    function: ca.Function
    names: tuple[str, ...]
    friction: bool

    @property
    def n_params(self) -> int:
        return len(self.names)

    def stacked(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Y of N samples (``q``, ``dq``, ``ddq``: N x n) stacked sample by sample: (N·n) x P, rows of sample k at
        k·n … k·n + n − 1. Evaluated CHUNK samples at a time by a mapped Function writing straight into NumPy
        memory (CasADi's column-major buffers; no DM conversion)."""
        q, dq, ddq = (np.atleast_2d(np.asarray(v, float)) for v in (q, dq, ddq))
        N, n = q.shape
        P = self.n_params
        out = np.empty((N * P, n))        # column-major n x (N·P): sample k's Y at rows k·P … k·P + P − 1
        for k in range(0, N, CHUNK):
            m = min(CHUNK, N - k)
            buf, run = _mapped(self.function, m).buffer()
            args = [np.ascontiguousarray(x[k:k + m]) for x in (q, dq, ddq)]
            for i, a in enumerate(args):
                buf.set_arg(i, memoryview(a))
            buf.set_res(0, memoryview(out[k * P:(k + m) * P]))
            run()
        return out.reshape(N, P, n).transpose(0, 2, 1).reshape(N * n, P)


CHUNK = 1000


@lru_cache(maxsize=64)
def _mapped(f: ca.Function, m: int) -> ca.Function:
    return f.map(m)


def build_regressor(robot: Robot, friction: bool = True) -> Regressor:
    """The regressor of ``robot`` (see the module docstring)."""
    n = robot.n
    q, dq, ddq = (ca.SX.sym(nm, n) for nm in ("q", "dq", "ddq"))
    P = 10 * n + (3 * n if friction else 0)
    pi = ca.SX.sym("pi", P)
    fields = []
    for i, l in enumerate(robot.links):
        b = pi[10 * i:10 * i + 10]
        fields.append({"mass": b[0], "first": [b[1], b[2], b[3]],
                       "inertia": [b[4], b[6], b[9], b[5], b[7], b[8]],   # ixx, iyy, izz, ixy, ixz, iyz
                       "a": l.a, "d": l.d, "motor_inertia": pi[10 * n + 3 * i + 2] if friction else 0})
    tau = ca.vertcat(*rnea(robot, [q[i] for i in range(n)], [dq[i] for i in range(n)], [ddq[i] for i in range(n)],
                           fields, wrench=barycentric_wrench))
    if friction:
        for i, l in enumerate(robot.links):
            base = 10 * n + 3 * i
            tau[i] += pi[base] * dq[i] + pi[base + 1] * ca.tanh(dq[i] / l.smoothing)
    Y = ca.densify(ca.cse(ca.jacobian(tau, pi)))
    if ca.depends_on(Y, pi):   # cannot happen: the pass is linear in π
        raise AssertionError("the regressor depends on π")
    f = ca.Function(f"{robot.name}_regressor", [q, dq, ddq], [Y], ["q", "dq", "ddq"], ["Y"])
    return Regressor(robot, f, tuple(parameter_names(robot, friction)), friction)


@lru_cache(maxsize=16)
def regressor(robot: Robot, friction: bool = True) -> Regressor:
    """:func:`build_regressor`, once per robot per process."""
    return build_regressor(robot, friction)


def _moved(R: np.ndarray, p: np.ndarray, pi10: np.ndarray) -> np.ndarray:
    m, h = pi10[0], pi10[1:4]
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = pi10[4:]
    I = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    S = 0.5 * np.trace(I) * np.eye(3) - I                  # ∫ x xᵀ dm in the link's frame
    Rh = R @ h
    S2 = R @ S @ R.T + np.outer(Rh, p) + np.outer(p, Rh) + m * np.outer(p, p)
    I2 = np.trace(S2) * np.eye(3) - S2
    return np.array([m, *(Rh + m * p), I2[0, 0], I2[0, 1], I2[1, 1], I2[0, 2], I2[1, 2], I2[2, 2]])


def moved_matrix(R, p) -> np.ndarray:
    """The 10x10 matrix M with π_body = M π_link: ten barycentric parameters in a link's frame expressed in a frame
    where the link's frame sits at rotation ``R``, translation ``p`` (x_body = R x_link + p; the map is linear)."""
    R, p = np.asarray(R, float), np.asarray(p, float)
    return np.column_stack([_moved(R, p, e) for e in np.eye(10)])


def link_placement(robot: Robot, link: str) -> tuple[int, np.ndarray, np.ndarray]:
    """(body index, R, p) of the URDF link ``link`` (or ``link<i>`` of a DH robot: its own frame) in its body's frame.
    Raises :class:`~armgen.derive.errors.InputError` naming the links a payload may sit on."""
    from armgen.derive.errors import InputError, shown
    for i, l in enumerate(robot.links):
        f = l.frame
        if f is not None and link in f.links:
            R, p = f.placements[f.links.index(link)]
            return i, np.array(R, float), np.array(p, float)
        if f is None and link == f"link{i + 1}":
            return i, np.eye(3), np.zeros(3)
    names = [x for l in robot.links for x in l.frame.links] if robot.is_urdf else [f"link{i + 1}"
                                                                                  for i in range(robot.n)]
    raise InputError(f"names {shown(link)}, not a link the chain moves (one of {', '.join(names)})", field="payload")

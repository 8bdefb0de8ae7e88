"""Inverse dynamics by the recursive Newton–Euler algorithm, in CasADi SX, over the joint model of
:mod:`armgen.derive.mechanics.kinematics`.

τ = D(q) ddq + C(q, dq) dq + G(q) without forming D or C: a forward pass carries each link frame's angular velocity
and acceleration and the linear acceleration of its origin (gravity enters as the base's acceleration −g), a backward
pass the force and moment each joint transmits; τ_i is that moment (revolute) or force (prismatic) along joint i's
axis, plus the reflected motor inertia times ddq_i. Every quantity is expressed in its link's frame. Link i's frame
is T_i(q_i) = B_i · M_i(q_i + offset_i) · E_i of its parent's; the axis through the joint frame's origin is u_i there,
E_iᵀ u_i in the link frame, and the link frame's origin sits at r_i = E_iᵀ E_i's translation from the axis point.

It costs O(n) operations where C(q, dq) dq costs O(n³): :mod:`armgen.derive.mechanics.dynamics` takes it for ``idyn``
and for the C dq + G of ``fdyn`` when it is the smaller (tests check that both agree).

:func:`coriolis_matrix` gives the Christoffel matrix C(q, dq) itself from the same pass: the velocity terms of the
pass are c(v) = C(q, v) v = Σ_ij Γ_kij v_i v_j with Christoffel symbols Γ_kij = Γ_kji (symmetric in i, j), so
∂c_k/∂v_j = 2 Σ_i Γ_kij v_i = 2 C_kj, i.e. C(q, dq) = ½ ∂c/∂v at v = dq. It is the matrix of the Euler–Lagrange
derivation (:mod:`armgen.derive.mechanics.lagrange`, C_kj = Σ_i ½(∂D_kj/∂q_i + ∂D_ki/∂q_j − ∂D_ij/∂q_k) dq_i, Ḋ − 2C
skew-symmetric), computed without the n³ partial derivatives of D: CasADi's forward AD of the O(n) pass costs
O(n²) operations (Panda 9,436 → 4,273 instructions, equal to 5e-16).
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca

from armgen.derive.mechanics.kinematics import add, cross, joint_models, local_transform, matvec, mul, transpose
from armgen.derive.mechanics.robot import Robot


def _axpy(*vs):
    """Sum of 3-vectors."""
    return [add([v[k] for v in vs]) for k in range(3)]


def _scale(s, v):
    return [mul(s, x) for x in v]


def _inertia_times(I, w):
    ixx, iyy, izz, ixy, ixz, iyz = I
    M = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
    return matvec(M, w)


def com_wrench(f: dict, w, dw, a) -> tuple[list, list]:
    """The force a link needs and its moment about the link frame's origin (link frame), from its mass, COM c and
    inertia I_c about the COM (``f``: :data:`armgen.derive.mechanics.lagrange.PARAM_FIELDS` names), at angular
    velocity ``w``, angular acceleration ``dw`` and origin acceleration ``a``: f = m (a + dw × c + w × (w × c)),
    n = I_c dw + w × I_c w + c × f."""
    c = [f["com.x"], f["com.y"], f["com.z"]]
    I = [f["inertia.ixx"], f["inertia.iyy"], f["inertia.izz"], f["inertia.ixy"], f["inertia.ixz"], f["inertia.iyz"]]
    a_c = _axpy(a, cross(dw, c), cross(w, cross(w, c)))
    force = _scale(f["mass"], a_c)
    return force, _axpy(_inertia_times(I, dw), cross(w, _inertia_times(I, w)), cross(c, force))


def barycentric_wrench(f: dict, w, dw, a) -> tuple[list, list]:
    """:func:`com_wrench` in the barycentric parameters, linear in them: ``f["mass"]`` m, ``f["first"]`` the first
    moment h = m c, ``f["inertia"]`` the inertia about the link frame's origin (ixx, iyy, izz, ixy, ixz, iyz):
    f = m a + dw × h + w × (w × h), n = I_o dw + w × I_o w + h × a."""
    h, I = f["first"], f["inertia"]
    force = _axpy(_scale(f["mass"], a), cross(dw, h), cross(w, cross(w, h)))
    return force, _axpy(_inertia_times(I, dw), cross(w, _inertia_times(I, w)), cross(h, a))


def rnea(robot: Robot, q: Sequence, dq: Sequence, ddq: Sequence, fields: Sequence[dict],
         gravity: Sequence[float] | None = None, wrench=com_wrench) -> list:
    """Joint forces τ (N m or N, one SX scalar per joint) at (q, dq, ddq), friction excluded.

    ``fields[i]`` maps link i's parameter names (:data:`armgen.derive.mechanics.lagrange.PARAM_FIELDS`) to SX
    expressions or numbers (0 for structural zeros); ``gravity`` defaults to the robot's (base frame, m/s^2).
    ``wrench`` computes a link's force and moment from its fields (:func:`com_wrench`, or
    :func:`barycentric_wrench` with fields ``mass``, ``first``, ``inertia``, ``a``, ``d``, ``motor_inertia``).
    """
    n = robot.n
    g = robot.gravity if gravity is None else gravity
    lengths = [(f["a"], f["d"]) for f in fields]
    joints = joint_models(robot, lengths)
    w = [0, 0, 0]                       # angular velocity of the parent frame (in it)
    dw = [0, 0, 0]                      # its angular acceleration
    a = [mul(-1, x) for x in g]         # linear acceleration of its origin, gravity included
    frames, forces, moments = [], [], []
    for i, jm in enumerate(joints):
        f = fields[i]
        Rl, pl = local_transform(jm, q[i], ca.sin, ca.cos)
        Rt = transpose(Rl)
        z = jm.link_axis()                                         # joint axis in the link frame (numbers)
        r = matvec(transpose(jm.after_rotation), jm.after_translation)   # link origin from the axis point
        wp, dwp = matvec(Rt, w), matvec(Rt, dw)
        if jm.kind == "revolute":
            axis_point = jm.translation                           # the joint frame's origin in the parent frame
            a_j = _axpy(a, cross(dw, axis_point), cross(w, cross(w, axis_point)))
            w_new = _axpy(wp, _scale(dq[i], z))
            dw_new = _axpy(dwp, cross(wp, _scale(dq[i], z)), _scale(ddq[i], z))
            a_new = _axpy(matvec(Rt, a_j), cross(dw_new, r), cross(w_new, cross(w_new, r)))
        else:
            w_new, dw_new = wp, dwp
            rel = _axpy(a, cross(dw, pl), cross(w, cross(w, pl)))
            a_new = _axpy(matvec(Rt, rel), _scale(mul(2, dq[i]), cross(wp, z)), _scale(ddq[i], z))
        force, moment = wrench(f, w_new, dw_new, a_new)
        forces.append(force)
        moments.append(moment)
        frames.append((Rl, pl, z, r))
        w, dw, a = w_new, dw_new, a_new
    tau = [0] * n
    f_next, n_next = [0, 0, 0], [0, 0, 0]
    for i in reversed(range(n)):
        jm = joints[i]
        fi, ni = forces[i], moments[i]
        if i + 1 < n:
            R1, p1 = frames[i + 1][:2]
            f_c = matvec(R1, f_next)
            fi = _axpy(fi, f_c)
            ni = _axpy(ni, matvec(R1, n_next), cross(p1, f_c))
        z, r = frames[i][2:]
        if jm.kind == "revolute":
            about_axis = _axpy(ni, cross(r, fi))
            t = add(mul(z[k], about_axis[k]) for k in range(3))
        else:
            t = add(mul(z[k], fi[k]) for k in range(3))
        tau[i] = add([t, mul(fields[i]["motor_inertia"], ddq[i])])
        f_next, n_next = fi, ni
    return tau


def coriolis_matrix(robot: Robot, q: ca.SX, dq: ca.SX, fields: Sequence[dict]) -> ca.SX:
    """The Christoffel matrix C(q, dq) (n x n SX, N m s/rad) as ½ ∂(C(q, v) v)/∂v at v = dq, C(q, v) v the velocity
    terms of the Newton–Euler pass (no gravity, ddq = 0; see the module docstring). ``q``, ``dq``: SX columns."""
    n = robot.n
    velocity_terms = rnea(robot, [q[i] for i in range(n)], [dq[i] for i in range(n)], [0] * n, fields,
                          gravity=(0.0, 0.0, 0.0))
    return ca.cse(0.5 * ca.jacobian(ca.vertcat(*velocity_terms), dq))

"""Independent reference dynamics: a Pinocchio model built from a robot's DH parameters.

Nothing here uses armgen's kinematics or derivation: the DH transforms are written out below with NumPy
and Pinocchio's rigid-body algorithms (CRBA, RNEA, ABA) do the rest.

Placement of the joints (joint frame J_i = the moving frame right after joint i's motion):
- standard DH, A_i = Rz(θ_i + q_i) Tz(d_i) Tx(a_i) Rx(α_i): J_i = F_{i-1} Rz(q_i), so joint i+1 sits at
  B_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i) in joint i's frame, and link i (which lives in F_i = J_i B_i) has
  its inertia moved by B_i into J_i;
- modified DH, A_i = Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i + q_i) Tz(d_i): J_i = F_i, placed at
  Rx(α_{i-1}) Tx(a_{i-1}) Rz(θ_i) Tz(d_i) in joint i−1's frame; link i's inertia is in J_i as given.
Prismatic joints translate along local z instead (Tz commutes with Rz, so the same placements hold).
Reflected motor inertia is Pinocchio's ``armature``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return pin.SE3(np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]), np.zeros(3))


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return pin.SE3(np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]]), np.zeros(3))


def _tx(a):
    return pin.SE3(np.eye(3), np.array([a, 0.0, 0.0]))


def _tz(d):
    return pin.SE3(np.eye(3), np.array([0.0, 0.0, d]))


def _tensor(inertia):
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def pinocchio_model(robot) -> pin.Model:
    """A Pinocchio model of ``robot`` (an ``armgen.derive.mechanics.robot.Robot``)."""
    model = pin.Model()
    parent = 0
    placement = pin.SE3.Identity()
    for i, l in enumerate(robot.links):
        jm = pin.JointModelRZ() if l.joint == "revolute" else pin.JointModelPZ()
        if robot.convention == "standard":
            jid = model.addJoint(parent, jm, placement, f"j{i + 1}")
            B = _rz(l.theta) * _tz(l.d) * _tx(l.a) * _rx(l.alpha)
            inertia = B.act(pin.Inertia(l.mass, np.array(l.com, float), _tensor(l.inertia)))
            placement = B
        else:
            M = _rx(l.alpha) * _tx(l.a) * _rz(l.theta) * _tz(l.d)
            jid = model.addJoint(parent, jm, placement * M, f"j{i + 1}")
            inertia = pin.Inertia(l.mass, np.array(l.com, float), _tensor(l.inertia))
            placement = pin.SE3.Identity()
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent = jid
    model.armature = np.array([l.motor_inertia for l in robot.links], dtype=float)
    model.gravity = pin.Motion(np.array(robot.gravity, dtype=float), np.zeros(3))
    return model


def friction(robot, dq):
    """F(dq) = viscous dq + coulomb tanh(dq / smoothing), written out (N m or N)."""
    return np.array([l.viscous * v + l.coulomb * np.tanh(v / l.smoothing) for l, v in zip(robot.links, dq)])


class Reference:
    """D, C dq, G and forward dynamics of a robot by Pinocchio."""

    def __init__(self, robot):
        self.robot = robot
        self.model = pinocchio_model(robot)
        self.data = self.model.createData()

    def D(self, q):
        M = pin.crba(self.model, self.data, np.asarray(q, float)).copy()
        return np.triu(M) + np.triu(M, 1).T

    def G(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float)).copy()

    def Cdq(self, q, dq):
        n = self.model.nv
        return pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(dq, float), np.zeros(n)) - self.G(q)

    def C(self, q, dq):
        return pin.computeCoriolisMatrix(self.model, self.data, np.asarray(q, float), np.asarray(dq, float)).copy()

    def fdyn(self, q, dq, tau):
        tau = np.asarray(tau, float) - friction(self.robot, dq)
        return pin.aba(self.model, self.data, np.asarray(q, float), np.asarray(dq, float), tau).copy()


class UrdfReference:
    """D, C dq, G and forward dynamics of a URDF by Pinocchio's own parser (``buildModelFromUrdf``), joints in
    ``locked`` fixed at their values (``buildReducedModel``); with ``friction``, F(dq) = damping dq + friction
    tanh(dq / smoothing) from the ``<dynamics>`` Pinocchio read. Continuous joints take (cos q, sin q) in
    Pinocchio's configuration; this class takes the angle."""

    def __init__(self, path, locked: dict | None = None, friction: bool = False, smoothing: float = 0.01):
        model = pin.buildModelFromUrdf(str(path))
        if locked:
            q_lock = pin.neutral(model)
            for name, value in locked.items():
                self._set(model, q_lock, model.getJointId(name), value)
            model = pin.buildReducedModel(model, [model.getJointId(nm) for nm in locked], q_lock)
        self.model, self.data = model, model.createData()
        self.friction, self.smoothing = friction, smoothing

    @staticmethod
    def _set(model, qp, jid, value):
        j = model.joints[jid]
        if j.nq == 2:
            qp[j.idx_q:j.idx_q + 2] = np.cos(value), np.sin(value)
        else:
            qp[j.idx_q] = value

    def config(self, q):
        """Pinocchio's configuration vector of joint angles/positions ``q``."""
        qp = pin.neutral(self.model)
        for k, jid in enumerate(range(1, self.model.njoints)):
            self._set(self.model, qp, jid, q[k])
        return qp

    def D(self, q):
        M = pin.crba(self.model, self.data, self.config(q)).copy()
        return np.triu(M) + np.triu(M, 1).T

    def G(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, self.config(q)).copy()

    def Cdq(self, q, dq):
        return pin.rnea(self.model, self.data, self.config(q), np.asarray(dq, float), np.zeros(self.model.nv)) \
            - self.G(q)

    def C(self, q, dq):
        """Pinocchio's Coriolis matrix (``computeCoriolisMatrix``: the Christoffel one, Ḋ − 2C skew-symmetric)."""
        return pin.computeCoriolisMatrix(self.model, self.data, self.config(q), np.asarray(dq, float)).copy()

    def F(self, dq):
        dq = np.asarray(dq, float)
        if not self.friction:
            return np.zeros_like(dq)
        return self.model.damping * dq + self.model.friction * np.tanh(dq / self.smoothing)

    def fdyn(self, q, dq, tau):
        return pin.aba(self.model, self.data, self.config(q), np.asarray(dq, float),
                       np.asarray(tau, float) - self.F(dq)).copy()

    def dF(self, dq):
        """∂F/∂dq (diagonal) of :meth:`F`."""
        dq = np.asarray(dq, float)
        if not self.friction:
            return np.zeros((dq.size, dq.size))
        return np.diag(self.model.damping + self.model.friction / self.smoothing / np.cosh(dq / self.smoothing) ** 2)

    def idyn_derivatives(self, q, dq, ddq):
        """(∂τ/∂q, ∂τ/∂dq) of τ = RNEA(q, dq, ddq) + F(dq) (``computeRNEADerivatives``; tangent space = joint angles)."""
        dq_, dv, _ = pin.computeRNEADerivatives(self.model, self.data, self.config(q), np.asarray(dq, float),
                                                np.asarray(ddq, float))
        return dq_.copy(), dv.copy() + self.dF(dq)

    def fdyn_derivatives(self, q, dq, tau):
        """(∂ddq/∂q, ∂ddq/∂dq) of :meth:`fdyn` at a held τ (``computeABADerivatives``, F's share by the chain rule)."""
        v = np.asarray(dq, float)
        da_dq, da_dv, Minv = pin.computeABADerivatives(self.model, self.data, self.config(q), v,
                                                       np.asarray(tau, float) - self.F(v))
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        return da_dq.copy(), da_dv.copy() - Minv @ self.dF(v)

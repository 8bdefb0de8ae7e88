"""Structural properties of the derived dynamics at random states: D symmetric positive definite,
Ḋ − 2C skew-symmetric, and energy conserved in an unforced frictionless simulation (energy measured
by Pinocchio, the motion integrated by CVODES on armgen's forward dynamics)."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from armgen.derive.mechanics.dynamics import build_functions
from armgen.derive.mechanics.robot import load_robot

from chains import random_chain
from pin_reference import Reference

ROBOTS = ["two_link_paper", "three_link_planar", "puma560"]
RANDOM = [(11, 4, "standard"), (12, 5, "modified"), (13, 6, "standard")]


def _robots():
    return [load_robot(n) for n in ROBOTS] + [random_chain(*c) for c in RANDOM]


@pytest.fixture(scope="module", params=range(len(ROBOTS) + len(RANDOM)),
                ids=ROBOTS + [f"random{c[0]}_{c[1]}{c[2][0]}" for c in RANDOM])
def robot_and_functions(request, functions_of):
    robot = _robots()[request.param]
    return robot, functions_of(robot)


def test_mass_matrix_symmetric_positive_definite(robot_and_functions, rng):
    robot, f = robot_and_functions
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, robot.n)
        D = np.array(f["mass"](q))
        assert np.max(np.abs(D - D.T)) <= 1e-14 * np.max(np.abs(D))
        assert np.linalg.eigvalsh(D)[0] > 0.0


def test_Ddot_minus_2C_is_skew_symmetric(robot_and_functions, rng):
    robot, f = robot_and_functions
    n = robot.n
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    D = f["mass"](q)
    Ddot = ca.reshape(ca.mtimes(ca.jacobian(ca.vec(D), q), dq), n, n)  # dD/dt = Σ_k ∂D/∂q_k dq_k
    N = ca.Function("N", [q, dq], [Ddot - 2 * f["coriolis"](q, dq)])
    for _ in range(30):
        qv, dqv, v = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.normal(size=n)
        Nv = np.array(N(qv, dqv))
        scale = max(np.max(np.abs(Nv)), 1e-12)
        assert np.max(np.abs(Nv + Nv.T)) <= 1e-12 * scale
        assert abs(v @ Nv @ v) <= 1e-12 * scale * (v @ v)
        # and the check has teeth: Ḋ − C (a wrong factor) is not skew at a generic state
        bad = Nv + np.array(f["coriolis"](qv, dqv))
        assert np.max(np.abs(bad + bad.T)) > 1e-6 * scale


def _energy(ref, robot, q, dq):
    """Kinetic + potential energy by Pinocchio (J)."""
    T = 0.5 * dq @ ref.D(q) @ dq
    V = pin.computePotentialEnergy(ref.model, ref.data, q)
    return T, V


@pytest.mark.parametrize("name,seconds", [("three_link_planar", 3.0), ("puma560", 2.0), ("random", 2.0)])
def test_energy_conserved_without_friction_and_torque(name, seconds, rng):
    robot = random_chain(21, 5, "modified") if name == "random" else load_robot(name)
    robot = robot.without_friction()
    f = build_functions(robot)
    ref = Reference(robot)
    n = robot.n
    x = ca.MX.sym("x", 2 * n)
    ode = ca.vertcat(x[n:], f["fdyn"](x[:n], x[n:], ca.DM.zeros(n)))
    ts = np.linspace(0, seconds, 41)
    sim = ca.integrator("sim", "cvodes", {"x": x, "ode": ode}, 0.0, ts[1:],
                        {"abstol": 1e-12, "reltol": 1e-12, "max_num_steps": 200000})
    x0 = np.concatenate([rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n)])
    X = np.hstack([x0[:, None], np.array(sim(x0=x0)["xf"])])
    TV = np.array([_energy(ref, robot, X[:n, k], X[n:, k]) for k in range(X.shape[1])])
    E = TV.sum(axis=1)
    scale = max(TV[:, 0].max(), np.ptp(TV[:, 1]))  # the energy that actually moves around
    assert np.ptp(TV[:, 0]) > 0.05 * scale  # the arm really swings: kinetic energy changes
    assert np.max(np.abs(E - E[0])) <= 1e-7 * scale

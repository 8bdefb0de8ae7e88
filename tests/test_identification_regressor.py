"""The regressor τ = Y(q, dq, ddq) π (derive/identification/regressor.py): Y π at the robot's own π equals ``idyn``
(friction and motor inertia included) on DH and URDF robots to 1e-12, and Y's inertial columns equal Pinocchio's
``computeJointTorqueRegressor`` on the UR5, the Panda and random URDF chains to 1e-9."""

import numpy as np
import pinocchio as pin
import pytest

from armgen.derive.identification.regressor import (body_barycentric, body_physical, parameter_names, regressor,
                                                    robot_pi)
from armgen.derive.mechanics.dynamics import robot_functions
from armgen.derive.mechanics.robot import load_robot

from pin_reference import UrdfReference
from test_pinocchio import TOL, rel
from test_urdf_pinocchio import reference
from urdf_chains import random_urdf, write


@pytest.mark.parametrize("name", ["two_link_paper", "puma560", "ur5_payload", "panda_payload"])
def test_regressor_times_own_parameters_is_idyn(name, rng):
    robot = load_robot(name)
    R = regressor(robot)
    assert R.function.name() == f"{robot.name}_regressor" and R.n_params == 13 * robot.n
    rf = robot_functions(robot)
    n, N = robot.n, 8
    q, dq, ddq = rng.uniform(-np.pi, np.pi, (N, n)), rng.uniform(-2, 2, (N, n)), rng.uniform(-5, 5, (N, n))
    tau = np.concatenate([rf["idyn"](q[k], dq[k], ddq[k]).full().ravel() for k in range(N)])
    assert rel(R.stacked(q, dq, ddq) @ robot_pi(robot), tau) <= 1e-12


def test_friction_columns_are_part_of_the_model(rng):
    """ur5_payload has friction: without its columns, Y π no longer gives idyn (the test above could not pass with
    friction ignored), and ``friction=False`` drops exactly the 3n joint columns."""
    robot = load_robot("ur5_payload")
    full, bare = regressor(robot), regressor(robot, friction=False)
    assert bare.names == full.names[:10 * robot.n]
    q, dq, ddq = (rng.uniform(-1, 1, (1, robot.n)) for _ in range(3))
    tau = robot_functions(robot)["idyn"](q[0], dq[0], ddq[0]).full().ravel()
    assert rel(bare.stacked(q, dq, ddq) @ robot_pi(robot, friction=False), tau) > 1e-3


def check_against_pinocchio(robot, ref, rng, states=10):
    R, n = regressor(robot), robot.n
    worst = 0.0
    for _ in range(states):
        q, dq, ddq = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        Yp = pin.computeJointTorqueRegressor(ref.model, ref.data, ref.config(q), dq, ddq)
        worst = max(worst, rel(np.array(R.function(q, dq, ddq))[:, :10 * n], Yp))
    return worst


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_regressor_matches_pinocchio_on_the_arms(name, rng):
    assert check_against_pinocchio(load_robot(name), reference(name), rng) <= TOL


@pytest.mark.parametrize("seed,n", [(31, 4), (32, 6)])
def test_regressor_matches_pinocchio_on_random_urdf_chains(seed, n, tmp_path, rng):
    path = write(tmp_path, f"chain{seed}.urdf", random_urdf(seed, n))
    assert check_against_pinocchio(load_robot(path), UrdfReference(path), rng) <= TOL


def test_parameters_are_pinocchios_and_named_after_urdf_links():
    robot = load_robot("panda")
    ref = reference("panda")
    pi = robot_pi(robot, friction=False)
    for i in range(robot.n):
        assert rel(pi[10 * i:10 * i + 10], ref.model.inertias[i + 1].toDynamicParameters()) <= 1e-12
    names = parameter_names(robot)
    assert names[0] == "panda_link1.m" and names[69] == "panda_link7.Izz" and names[70] == "panda_joint1.fv"
    assert parameter_names(load_robot("two_link_paper"))[:2] == ["link1.m", "link1.mx"]


def test_barycentric_round_trip(rng):
    m, c, I = 2.5, rng.uniform(-0.2, 0.2, 3), (0.3, 0.2, 0.25, 0.01, -0.02, 0.015)
    m2, c2, I2 = body_physical(body_barycentric(m, c, I))
    assert m2 == m and np.allclose(c2, c, atol=1e-15) and np.allclose(I2, I, atol=1e-14)

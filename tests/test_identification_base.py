"""Base parameters (derive/identification/base.py): their number (the UR5's inertial part: 36 of 60, as the
literature on 6R arms with this geometry gives; a planar 2R arm with in-plane gravity: 3 per link), Y π = Y_b β at
states the factorisation never saw, the map back to a full parameter set, and the printed combinations."""

import numpy as np
import pytest

from armgen.derive.identification.base import base_parameters, random_states
from armgen.derive.identification.regressor import regressor, robot_pi
from armgen.derive.mechanics.robot import load_robot

from test_pinocchio import rel


@pytest.mark.parametrize("name,friction,rank,total", [("ur5", False, 36, 60), ("ur5", True, 52, 78),
                                                      ("two_link_paper", False, 6, 20)])
def test_number_of_base_parameters(name, friction, rank, total):
    b = base_parameters(regressor(load_robot(name), friction))
    assert (b.rank, len(b.names)) == (rank, total)


@pytest.mark.parametrize("name", ["ur5_payload", "panda", "puma560"])
def test_base_regressor_gives_the_torques_on_unseen_states(name):
    robot = load_robot(name)
    reg = regressor(robot)
    b = base_parameters(reg)
    q, dq, ddq = random_states(robot, 20, seed=99)
    Y = reg.stacked(q, dq, ddq)
    pi = robot_pi(robot)
    tau = Y @ pi
    assert rel(b.columns(Y) @ b.beta(pi), tau) <= 1e-10
    assert rel(Y @ b.full(b.beta(pi)), tau) <= 1e-10
    # the base columns are independent: Y_b has full column rank on these states too
    Yb = b.columns(Y)
    assert np.linalg.matrix_rank(Yb / np.linalg.norm(Yb, axis=0)) == b.rank


def test_combinations_are_named_sums():
    """The UR5's upper arm (a = 0.425 m in its URDF) carries every later body's mass in its first moment along
    the arm; the base body's mass and first moments are never identifiable."""
    b = base_parameters(regressor(load_robot("ur5"), friction=False))
    text = b.combinations()
    assert "upper_arm_link.mz + 0.425*forearm_link.m + 0.425*wrist_1_link.m + 0.425*wrist_2_link.m " \
           "+ 0.425*wrist_3_link.m" in text
    flat = " ".join(text)
    for p in ("m", "mx", "my", "mz"):
        assert f"shoulder_link.{p} " not in flat + " "

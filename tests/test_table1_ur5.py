"""The UR5 study (studies/ur5.toml, issue #15) with its shipped design: what the README claims for its Table 1, at the
study's own horizon (3 periods, window the last one).

Claims (README, "A study on a real arm"): fbc and ffc reduce E_p against uncompensated at least 5,000× on every joint
(the issue's goal: 10×); their peak |τ| over the whole run stays within the URDF's <limit effort> (150, 150, 150, 28,
28, 28 N m) and within 2× uncompensated's (the goal: 3×); the trajectory keeps a margin of at least 0.5 rad to every
joint limit and stays below half of each velocity limit. The nominal and fuzzy schemes are shown in the README's
table only (not claimed): this test runs uncompensated, fbc and ffc, to keep its build time down.
"""

import numpy as np
import pytest

from armgen.derive.study import load_study

from arm_study_checks import assert_trajectory_margins, cold_table1

EFFORT = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    return cold_table1(tmp_path_factory, "ur5", ["uncompensated", "fbc", "ffc"])


def test_the_urdf_limits_are_the_ones_claimed():
    plant = load_study("ur5").plant
    assert [l.limits.effort for l in plant.links] == list(EFFORT)


def test_trajectory_keeps_a_margin_to_the_joint_and_velocity_limits():
    assert_trajectory_margins("ur5", 0.5, 0.5)


def test_fbc_and_ffc_reduce_ep_5000_times_on_every_joint(table):
    assert not table.failed
    for s in ("fbc", "ffc"):
        ratio = table.Ep["uncompensated"] / table.Ep[s]
        assert np.all(ratio >= 5000.0), (s, ratio)


def test_torque_peaks_within_the_effort_limits_and_twice_uncompensated(table):
    for s in ("uncompensated", "fbc", "ffc"):
        assert np.all(table.peak_tau[s] <= EFFORT), (s, table.peak_tau[s])
    for s in ("fbc", "ffc"):
        assert np.all(table.peak_tau[s] <= 2.0 * table.peak_tau["uncompensated"]), s

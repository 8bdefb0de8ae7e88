"""The Panda study (studies/panda.toml: the 7-joint arm of example-robot-data with an unmodelled 1 kg payload and joint
friction) with its shipped design, at the study's own horizon (3 periods, window the last one).

Claims (README, "A study on a 7-joint arm"): fbc and ffc reduce E_p against uncompensated at least 10,000× on every
joint (the goal: 10×); their peak |τ| over the whole run stays within the URDF's <limit effort> (87 N m on joints 1-4,
12 N m on 5-7) and within 2× uncompensated's (the goal: 3×); the trajectory keeps a margin of at least 0.3 rad to
every joint limit. The nominal and fuzzy schemes are left out to keep the build time down.
"""

import numpy as np
import pytest

from armgen.derive.study import load_study

from arm_study_checks import assert_trajectory_margins, cold_table1

EFFORT = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    return cold_table1(tmp_path_factory, "panda", ["uncompensated", "fbc", "ffc"])


def test_the_urdf_limits_are_the_ones_claimed():
    plant = load_study("panda").plant
    assert [l.limits.effort for l in plant.links] == list(EFFORT)


def test_trajectory_keeps_a_margin_of_0_3_rad_to_the_joint_limits():
    assert_trajectory_margins("panda", 0.3, 1.0)


def test_fbc_and_ffc_reduce_ep_10000_times_on_every_joint(table):
    assert not table.failed
    for s in ("fbc", "ffc"):
        ratio = table.Ep["uncompensated"] / table.Ep[s]
        assert np.all(ratio >= 10000.0), (s, ratio)


def test_torque_peaks_within_the_effort_limits_and_twice_uncompensated(table):
    for s in ("uncompensated", "fbc", "ffc"):
        assert np.all(table.peak_tau[s] <= EFFORT), (s, table.peak_tau[s])
    for s in ("fbc", "ffc"):
        assert np.all(table.peak_tau[s] <= 2.0 * table.peak_tau["uncompensated"]), s

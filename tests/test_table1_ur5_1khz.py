"""The UR5 study sampled at 1 kHz (studies/ur5_1khz.toml, issue 15 on top of issue 13's safeguards): what the
README claims for its sampled Table 1 and its export ("A study on a real arm").

Claims, at the study's horizon (3 periods, window the last one), every controller sample, double precision, no
measurement noise: fbc and ffc reduce E_p against the uncompensated loop at the same sample time at least 5,000x on
every joint (the issue's goal: 10x; measured at least 6,267x); their peak |tau| over the run stays within the URDF's
<limit effort> (150, 150, 150, 28, 28, 28 N m) and within 3x the uncompensated loop's, and the total variation of
tau over the window within 3x too. `armgen export --controller ffc --study ur5_1khz` exits 0 with "verified: true"
over the whole horizon, in double and in float. The nominal and fuzzy rows are shown in the README only.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from armgen.derive.study import load_study
from armgen.runtime.cli import main
from armgen.runtime.sampled.verify_export import export_status

from test_table1_1khz import sampled_metrics
from test_table1_ur5 import EFFORT


@pytest.fixture(scope="module")
def study():
    return load_study("ur5_1khz")


@pytest.fixture(scope="module")
def sampled(study):
    return sampled_metrics(study)


def test_same_arm_trajectory_and_gains_as_the_continuous_study_and_the_bound_is_on(study):
    ur5 = load_study("ur5")
    assert study.plant.name == "ur5_payload" and study.model.name == "ur5" == ur5.model.name
    assert study.horizon == ur5.horizon and np.array_equal(study.q0, ur5.q0) and np.array_equal(study.dq0, ur5.dq0)
    assert np.array_equal(study.Kp, ur5.Kp) and np.array_equal(study.Kv, ur5.Kv)
    assert study.fuzzy.rules == ur5.fuzzy.rules == 729
    t = np.linspace(0.0, study.period, 101)
    assert all(np.array_equal(a, b) for a, b in zip(study.trajectory.values(t), ur5.trajectory.values(t)))
    assert study.theta_max == 200.0 and ur5.theta_max is None


def test_fbc_and_ffc_reduce_ep_5000_times_on_every_joint(sampled):
    for s in ("fbc", "ffc"):
        ratio = np.asarray(sampled["uncompensated"].Ep) / np.asarray(sampled[s].Ep)
        assert np.all(ratio >= 5000.0), (s, ratio)


def test_torque_within_the_effort_limits_and_three_times_uncompensated(sampled):
    unc = sampled["uncompensated"]
    for s in ("uncompensated", "fbc", "ffc"):
        assert np.all(np.asarray(sampled[s].peak_tau) <= EFFORT), (s, sampled[s].peak_tau)
    for s in ("fbc", "ffc"):
        assert np.all(np.asarray(sampled[s].peak_tau) <= 3.0 * np.asarray(unc.peak_tau)), s
        assert np.all(np.asarray(sampled[s].tv_tau) <= 3.0 * np.asarray(unc.tv_tau)), s


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["double", "float"])
def test_exported_ffc_verifies_exit_0(study, tmp_path, capsys, precision):
    out = tmp_path / precision
    code = main(["export", "--controller", "ffc", "--study", "ur5_1khz", "--precision", precision,
                 "--out", str(out), "--quiet"])
    outerr = capsys.readouterr()
    assert code == 0, outerr.err
    assert export_status(out) == "verified"
    assert re.search(r"^verified: true$", (out / "README.md").read_text(), re.M)
    v = json.loads((out / "manifest.json").read_text())["verification"]
    assert v["precision"] == precision and v["sample_time"] == 1e-3     # the study's [sampling]
    assert v["horizon"] == pytest.approx(study.horizon)                  # the whole horizon, not a shortened check

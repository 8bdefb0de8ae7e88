"""The UR5 1 kHz study through a real sensor (studies/ur5_1khz_encoder.toml, issue 28 item 2 for the UR5): a 16-bit
encoder, the velocity estimated by the law's model-based observer (velocity_estimator = "observer"), one sample of
computation delay, the uncompensated loop read the same way.

Issue 28 asks of it: every joint's E_p at least 10x below the uncompensated loop's for fbc and ffc, the peak |tau|
within the URDF's <limit effort> (150, 150, 150, 28, 28, 28 N m), and `armgen export --controller ffc` verified in
double and float (its own bounds: the effort limits, and peak |tau| and total variation within 3x uncompensated).
Measured: 11.3x on joint 6 (the wrist, the weakest) and 35-54x on the others, TV at most 2.84x.
"""

from __future__ import annotations

import numpy as np
import pytest

from armgen.derive.study import load_study
from armgen.runtime.sampled.verify_export import export_verified

from test_table1_1khz import sampled_metrics
from test_table1_ur5 import EFFORT


@pytest.fixture(scope="module")
def study():
    return load_study("ur5_1khz_encoder")


@pytest.fixture(scope="module")
def sampled(study):
    return sampled_metrics(study)


def test_the_ur5_1khz_study_read_through_the_encoder_and_the_observer(study):
    base = load_study("ur5_1khz")
    sm = study.sampling
    assert (sm.encoder_counts, sm.velocity, sm.computation_delay, sm.velocity_estimator) == \
        (65536, "difference", True, "observer")
    assert study.plant.name == base.plant.name and study.model.name == base.model.name
    assert study.horizon == base.horizon and np.array_equal(study.Kp, base.Kp) and np.array_equal(study.Kv, base.Kv)
    t = np.linspace(0.0, study.period, 101)
    assert all(np.array_equal(a, b) for a, b in zip(study.trajectory.values(t), base.trajectory.values(t)))


def test_fbc_and_ffc_reduce_ep_10_times_on_every_joint(sampled):
    for s in ("fbc", "ffc"):
        ratio = np.asarray(sampled["uncompensated"].Ep) / np.asarray(sampled[s].Ep)
        assert np.all(ratio >= 10.0), (s, ratio)


def test_torque_within_the_effort_limits_and_three_times_uncompensated(sampled):
    unc = sampled["uncompensated"]
    for s in ("uncompensated", "fbc", "ffc"):
        assert np.all(np.asarray(sampled[s].peak_tau) <= EFFORT), (s, sampled[s].peak_tau)
    for s in ("fbc", "ffc"):
        assert np.all(np.asarray(sampled[s].peak_tau) <= 3.0 * np.asarray(unc.peak_tau)), s
        assert np.all(np.asarray(sampled[s].tv_tau) <= 3.0 * np.asarray(unc.tv_tau)), s


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["double", "float"])
def test_exported_ffc_verifies_through_the_encoder(study, tmp_path, precision):
    """The export's own verification: its C (step_q, the observer inside) runs the sampled loop through the encoder
    and the delay over the whole horizon."""
    done = export_verified(study, "ffc", tmp_path / precision, precision=precision, sample_time=1e-3)
    assert done.verification.status == "verified", done.verification.reason

"""paper_1khz through a real sensor (studies/paper_1khz_encoder.toml, issue 28): a 16-bit encoder, the velocity
differenced and low-passed inside the law (velocity_estimator = "butterworth"), one sample of computation delay,
the uncompensated loop measured the same way.

Issue 28 asks of this study what tests/test_table1_1khz.py asserts of paper_1khz: FFC < FBC < uncompensated in E_p
and E_v on both joints by 0.1 %, the paper's E_p reductions (FFC 24.6x / 105x, FBC 8.3x / 11.9x), peak |tau| and
the total variation within 3x uncompensated, and the export verified in double and float. The shipped design meets
the torque bounds and the export verifies; the accuracy criteria are NOT met (measured: FFC 6.1x / 1.6x, FBC 6.2x /
1.6x, FFC a little behind FBC): those tests are strict xfails that state the gap and fail the day a design meets
them. The model-based observer (velocity_estimator = "observer") removes the filter's lag but not the gap: the
encoder's count reaches the torque through the error e itself (docs/paper_reproduction.md, "With the model-based
observer instead"); with the law reading the observer's q̂ too (position_estimate) FFC's reductions are met from 15 Hz
but at 20x the uncompensated loop's total variation, and the in-bounds designs make FBC chatter ("With the law
reading the observer's position too").
"""

from __future__ import annotations

import pytest

from armgen.derive.study import load_study
from armgen.runtime.sampled.verify_export import export_verified

from test_table1_1khz import MARGIN, sampled_metrics
from test_table1_paper import PAPER_RATIO

NOT_MET = ("issue 28's accuracy criteria are not met under the encoder, the estimate's lag and the delay: the tanh's "
           "slope that keeps the torque's total variation within 3x uncompensated leaves FFC's E_p reduction at "
           "6.1x / 1.6x (needed 24.6x / 105x); reading the observer's q-hat meets it only at 20x the TV")


@pytest.fixture(scope="module")
def study():
    s = load_study("paper_1khz_encoder")
    sm = s.sampling
    assert (sm.encoder_counts, sm.velocity, sm.computation_delay, sm.velocity_estimator) == \
        (65536, "difference", True, "butterworth")
    return s


@pytest.fixture(scope="module")
def sampled(study):
    return sampled_metrics(study)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=NOT_MET)
def test_ffc_beats_fbc_beats_uncompensated_by_the_margin(sampled):
    for j in range(2):
        for m in ("Ep", "Ev"):
            ffc, fbc, unc = (getattr(sampled[s], m)[j] for s in ("ffc", "fbc", "uncompensated"))
            assert ffc < fbc * (1 - MARGIN) and fbc < unc * (1 - MARGIN), (m, j, ffc, fbc, unc)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=NOT_MET)
def test_at_least_the_papers_reductions(sampled):
    for s in ("ffc", "fbc"):
        for j in range(2):
            assert sampled["uncompensated"].Ep[j] / sampled[s].Ep[j] >= PAPER_RATIO[s][j], (s, j)


@pytest.mark.slow
def test_torque_within_three_times_uncompensated(sampled):
    unc = sampled["uncompensated"]
    for s in ("ffc", "fbc"):
        for j in range(2):
            assert sampled[s].peak_tau[j] <= 3 * unc.peak_tau[j], (s, j)
            assert sampled[s].tv_tau[j] <= 3 * unc.tv_tau[j], (s, j)


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["double", "float"])
def test_exported_ffc_verifies_through_the_encoder(study, tmp_path, precision):
    """The export's own verification: its C (step_q, the estimate inside) runs the sampled loop through the encoder
    and the delay, within the torque bounds of the uncompensated loop read the same way."""
    done = export_verified(study, "ffc", tmp_path / precision, precision=precision, sample_time=1e-3)
    assert done.verification.status == "verified", done.verification.reason

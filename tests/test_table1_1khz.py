"""The paper's study sampled at 1 kHz (studies/paper_1khz.toml, issue 13): what the exported discrete law reaches
on the continuous plant, as tests/test_table1_paper.py asserts it for the continuous law.

Over the study's whole horizon (20 periods), every controller sample, double precision, no measurement noise:
FFC < FBC < uncompensated in E_p and E_v on both joints by the 0.1 % margin, E_p reductions at least the paper's
(FFC 24.6x / 105x, FBC 8.3x / 11.9x), peak |tau| and the total variation of tau within 3x the uncompensated loop's
at the same sample time; and the exported ffc controller passes export's verification in double and in float,
the float build's E_p within 1 % of double's.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from armgen.derive.study import load_study
from armgen.runtime.sampled.sampling import sampling_choice
from armgen.runtime.study_run import run_schemes
from armgen.runtime.sampled.verify_export import export_status, export_verified

from test_table1_paper import PAPER_RATIO

MARGIN = 0.001


@pytest.fixture(scope="module")
def study():
    return load_study("paper_1khz")


def sampled_metrics(study) -> dict:
    """Metrics of uncompensated, fbc and ffc run as the study's [sampling] says (1 kHz, double, the CasADi law), over
    the whole horizon and every controller sample: scheme -> Metrics."""
    sampling = sampling_choice(study)
    assert sampling.sample_time == 1e-3 and sampling.precision == "double" and not sampling.exported
    res = run_schemes(study, ["uncompensated", "fbc", "ffc"], quiet=True, sampling=sampling)
    for r in res.values():
        assert r.error is None and r.sample_time == 1e-3
        assert len(r.samples.t) == int(round(study.horizon / 1e-3)) + 1   # metrics over every controller sample
    return {s: r.metrics for s, r in res.items()}


@pytest.fixture(scope="module")
def sampled(study):
    return sampled_metrics(study)


@pytest.mark.slow
def test_ffc_beats_fbc_beats_uncompensated_by_the_margin(sampled):
    for j in range(2):
        for m in ("Ep", "Ev"):
            ffc, fbc, unc = (getattr(sampled[s], m)[j] for s in ("ffc", "fbc", "uncompensated"))
            assert ffc < fbc * (1 - MARGIN) and fbc < unc * (1 - MARGIN), (m, j, ffc, fbc, unc)


@pytest.mark.slow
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
def test_exported_ffc_verifies_in_double_and_float_and_float_is_within_one_percent(study, tmp_path):
    Ep = {}
    for precision in ("double", "float"):
        out = tmp_path / precision
        done = export_verified(study, "ffc", out, precision=precision, sample_time=1e-3)
        v = done.verification
        assert v.status == "verified", v.reason
        assert export_status(out) == "verified"
        assert re.search(r"^verified: true$", (out / "README.md").read_text(), re.M)
        assert v.horizon == pytest.approx(study.horizon)   # the whole horizon, not a shortened check
        Ep[precision] = np.array(v.result.metrics.Ep)
    assert np.all(np.abs(Ep["float"] / Ep["double"] - 1) < 0.01), Ep
    assert np.any(Ep["float"] != Ep["double"])

"""The paper's study with the shipped design constants (studies/paper.toml): what Table 1 reaches.

The thresholds are what the shipped defaults achieve (README, "Table 1, reproduced"), so a regression
fails: the paper's ordering, E_p reductions of at least ten times the paper's against uncompensated,
and no torque blow-up or chattering (peak |τ| and total variation within 3× uncompensated's).
"""

import numpy as np
import pytest

from armgen.derive.study import load_study
from armgen.runtime.api.table1 import PAPER_TABLE1
from armgen.runtime.study_run import run_scheme

PAPER_RATIO = {s: (PAPER_TABLE1["uncompensated"][0] / v[0], PAPER_TABLE1["uncompensated"][2] / v[2])
               for s, v in PAPER_TABLE1.items() if s != "uncompensated"}


@pytest.fixture(scope="module")
def cache(paper_cache):
    return paper_cache


@pytest.fixture(scope="module")
def table1(paper_table1):
    """``armgen table1`` of the paper's study, its CSVs, figures and JSON (tests/conftest.py: one run a session)."""
    return paper_table1


@pytest.mark.slow
def test_every_scheme_writes_csv_and_figure(table1):
    out, res = table1
    for s in ("nominal", "uncompensated", "fuzzy", "fbc", "ffc"):
        assert (out / f"{s}.png").stat().st_size > 10_000
        rows = (out / f"{s}.csv").read_text().splitlines()
        assert len(rows) == 1 + int(round(40 * np.pi / 0.01)) + 1
    assert res["settings"]["window"] == pytest.approx([38 * np.pi, 40 * np.pi])


@pytest.mark.slow
def test_nominal_tracks_exactly(table1):
    _, res = table1
    assert max(res["schemes"]["nominal"]["Ep"]) < 1e-8


@pytest.mark.slow
def test_paper_ordering_and_ten_times_the_papers_reductions(table1):
    _, res = table1
    S = res["schemes"]
    for j in range(2):
        for m in ("Ep", "Ev"):
            assert S["ffc"][m][j] < S["fbc"][m][j] < S["uncompensated"][m][j], (m, j)
        for s in ("ffc", "fbc"):
            assert S["uncompensated"]["Ep"][j] / S[s]["Ep"][j] >= 10 * PAPER_RATIO[s][j], (s, j)


@pytest.mark.slow
def test_no_torque_blow_up_or_chattering(table1):
    _, res = table1
    S = res["schemes"]
    for s in ("fuzzy", "fbc", "ffc"):
        for j in range(2):
            assert S[s]["peak_tau"][j] <= 3 * S["uncompensated"]["peak_tau"][j], (s, j)
            assert S[s]["tv_tau"][j] <= 3 * S["uncompensated"]["tv_tau"][j], (s, j)


def test_compiled_table1_equals_interpreted(cache, monkeypatch):
    """Same formulation, same tolerances: E_p of the compiled run within 1e-4 (relative) of the interpreted."""
    monkeypatch.setenv("ARMGEN_CACHE", str(cache))
    study = load_study("paper")
    T = study.period
    for scheme in ("uncompensated", "ffc"):
        a = run_scheme(study, scheme, horizon=T, compiled=False, quiet=True).metrics
        b = run_scheme(study, scheme, horizon=T, compiled=True, quiet=True).metrics
        for j in range(2):
            assert abs(a.Ep[j] - b.Ep[j]) <= 1e-4 * a.Ep[j], (scheme, j)
            assert abs(a.peak_tau[j] - b.peak_tau[j]) <= 1e-4 * a.peak_tau[j]

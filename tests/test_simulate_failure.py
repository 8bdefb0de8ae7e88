"""An integrator failure midway keeps every sample reached, names the time, and writes the files."""

import numpy as np
import pytest
from poison import T_POISON, poisoned

from armgen.derive.closed_loop import build_closed_loop
from armgen.derive.errors import IntegrationError
from armgen.derive.study import load_study
from armgen.runtime import study_run
from armgen.runtime.simulate import simulate

@pytest.fixture(scope="module")
def study():
    return load_study("paper")


def test_failure_keeps_samples_and_names_the_time(study):
    cl = build_closed_loop(study, "uncompensated")
    with pytest.raises(IntegrationError) as err:
        simulate(cl, 6.0, 0.01, rhs=poisoned(cl))
    exc = err.value
    assert abs(exc.t_fail - T_POISON) <= 0.011
    assert f"t = {exc.t_fail:.6g} s" in str(exc)
    assert "right-hand side returned NaN" in str(exc)  # CVODES stops at once, not after max_steps retries
    part = exc.partial
    assert not part.complete and part.t[-1] == pytest.approx(exc.t_fail)
    # the samples kept are the real trajectory
    ref = simulate(cl, 1.0, 0.01)
    assert np.max(np.abs(part.q[:101] - ref.q)) <= 1e-6


def test_run_scheme_writes_partial_results(study, tmp_path, monkeypatch):
    real = study_run.loop_functions

    def fake(study_, scheme, **kw):
        cl, rhs, out = real(study_, scheme, compiled=False)
        return cl, poisoned(cl), out

    monkeypatch.setattr(study_run, "loop_functions", fake)
    res = study_run.run_scheme(study, "uncompensated", horizon=7.0, out_dir=tmp_path)
    assert res.metrics is None and abs(res.t_fail - T_POISON) <= 0.011
    rows = (tmp_path / "uncompensated.csv").read_text().strip().splitlines()
    assert len(rows) - 1 == len(res.trajectory.t) and len(rows) > 150
    assert (tmp_path / "uncompensated.png").stat().st_size > 1000


def test_simulate_reports_the_cvodes_counters(study):
    cl = build_closed_loop(study, "uncompensated")
    loose = simulate(cl, 2.0, 0.01, rtol=1e-6, atol=1e-6).stats
    tight = simulate(cl, 2.0, 0.01, rtol=1e-10, atol=1e-10).stats
    assert loose["rhs_evals"] >= loose["steps"] > 0
    assert tight["steps"] > 2 * loose["steps"]

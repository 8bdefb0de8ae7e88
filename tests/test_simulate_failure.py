"""An integrator failure midway keeps every sample reached, names the time, and writes the files."""

import numpy as np
import pytest
from poison import T_POISON, poisoned

from armgen.derive.control.closed_loop import build_closed_loop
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
    assert "CV_RHSFUNC_FAIL" in str(exc) and "NaN or inf" in str(exc)  # at once, not after max_steps retries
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
    rows = (tmp_path / "uncompensated.partial.csv").read_text().strip().splitlines()
    assert len(rows) - 1 == len(res.trajectory.t) and len(rows) > 150
    assert (tmp_path / "uncompensated.partial.png").stat().st_size > 1000
    assert not (tmp_path / "uncompensated.csv").exists()  # the name of a good result


def test_simulate_reports_the_cvodes_counters(study):
    cl = build_closed_loop(study, "uncompensated")
    loose = simulate(cl, 2.0, 0.01, rtol=1e-6, atol=1e-6).stats
    tight = simulate(cl, 2.0, 0.01, rtol=1e-10, atol=1e-10).stats
    assert loose["rhs_evals"] >= loose["steps"] > 0
    assert tight["steps"] > 2 * loose["steps"]


def test_ctrl_c_during_integration_reads_as_an_interrupt(tmp_path):
    """SIGINT while CVODES runs: 'interrupted', not a right-hand-side failure (CasADi's signal check
    makes CVODES fail with CV_RHSFUNC_FAIL)."""
    import signal
    import subprocess
    import sys
    import time
    proc = subprocess.Popen([sys.executable, "-m", "armgen.runtime.cli", "simulate", "--scheme", "fbc", "--horizon",
                             "2000", "--interpreted", "--out", str(tmp_path)], stderr=subprocess.PIPE, text=True)
    # wait until it integrates: the progress line appears once the loop is built
    deadline = time.monotonic() + 120
    seen = ""
    while "integrating" not in seen and time.monotonic() < deadline:
        seen += proc.stderr.read(1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    err = seen + err
    assert proc.returncode == 1, err
    assert "armgen: interrupted" in err and "CV_RHSFUNC" not in err and "NaN" not in err


@pytest.mark.parametrize("kw, field", [({"horizon": 0.001}, "horizon"), ({"horizon": float("nan")}, "horizon"),
                                       ({"dt": 0.0}, "dt"), ({"x0": np.array([np.nan, 0, 0, 0])}, "x0"),
                                       ({"p": "nan"}, "p")])
def test_simulate_rejects_bad_arguments_by_name(study, kw, field):
    from armgen.derive.errors import InputError
    cl = build_closed_loop(study, "uncompensated")
    args = {"horizon": 1.0, "dt": 0.01}
    args.update(kw)
    if kw.get("p") == "nan":
        args["p"] = cl.p_value.copy()
        args["p"][3] = np.inf
    horizon, dt = args.pop("horizon"), args.pop("dt")
    with pytest.raises(InputError) as err:
        simulate(cl, horizon, dt, **args)
    assert f"field '{field}'" in str(err.value)

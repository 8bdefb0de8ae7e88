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
        loop = real(study_, scheme, compiled=False)
        return loop._replace(rhs=poisoned(loop.closed_loop))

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


@pytest.mark.parametrize("sig, word", [("SIGINT", "interrupted"), ("SIGTERM", "terminated")])
def test_a_signal_during_integration_prints_one_line(tmp_path, sig, word):
    """SIGINT or SIGTERM while CVODES runs: the progress line, then 'armgen: interrupted' (or 'terminated') and
    nothing else — not a right-hand-side failure (CasADi's signal check makes CVODES fail with CV_RHSFUNC_FAIL)
    nor CasADi's own 'rhs failed: KeyboardInterrupt'."""
    import signal
    import subprocess
    import sys
    import time
    proc = subprocess.Popen([sys.executable, "-m", "armgen.runtime.cli", "simulate", "--scheme", "uncompensated",
                             "--horizon", "2000", "--interpreted", "--out", str(tmp_path)], stderr=subprocess.PIPE,
                            bufsize=0)
    # wait until CVODES runs: the progress line is printed once the integrator is built
    deadline = time.monotonic() + 120
    seen = b""
    while b"integrating" not in seen and time.monotonic() < deadline and proc.poll() is None:
        seen += proc.stderr.read(1)
    time.sleep(1.0)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=120)
    lines = (seen + err).decode().splitlines()
    assert proc.returncode == 1, lines
    assert lines == ["  uncompensated: integrating 2000.00 s ...", f"armgen: {word}"]


@pytest.fixture
def alarm_raising():
    """A SIGALRM handler raising TimeoutError (a user's time limit); ``arm(s)`` starts the timer."""
    import signal

    def on_alarm(signum, frame):
        raise TimeoutError("the time limit")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    yield lambda seconds: signal.setitimer(signal.ITIMER_REAL, seconds)
    signal.setitimer(signal.ITIMER_REAL, 0)
    signal.signal(signal.SIGALRM, previous)


def test_an_exception_from_a_signal_handler_surfaces_from_cvodes(study, alarm_raising, monkeypatch, capsys):
    """A SIGALRM handler's TimeoutError during CVODES is raised as itself, once, at once: not an
    IntegrationError naming CV_RHSFUNC_FAIL, and CasADi's 'rhs failed' is not printed."""
    import time

    from armgen.runtime import simulate as sim_module
    cl = build_closed_loop(study, "uncompensated")
    real = sim_module.integrate_into

    def armed(*args):
        alarm_raising(0.3)   # fires while CVODES integrates (2000 s: about 10 s)
        return real(*args)

    monkeypatch.setattr(sim_module, "integrate_into", armed)
    start = time.perf_counter()
    with pytest.raises(TimeoutError, match="the time limit"):
        simulate(cl, 2000.0, 0.01)
    assert time.perf_counter() - start < 5.0
    assert "rhs failed" not in capsys.readouterr().err


def test_an_exception_from_a_signal_handler_ends_a_sampled_run(alarm_raising):
    """The same in a sampled run with the CVODES plant step: the TimeoutError ends the run at once (the chunk
    it failed is not recomputed sample by sample, the run does not go on to the horizon)."""
    import time

    from armgen.runtime.sampled.loop import SampledLoop, run_sampled
    from armgen.runtime.sampled.sampling import SamplingChoice
    loop = SampledLoop(load_study("paper_1khz"), "uncompensated", SamplingChoice(1e-3, integrator="cvodes"),
                       compiled=False).prepare()
    start = time.perf_counter()
    alarm_raising(0.5)
    with pytest.raises(TimeoutError, match="the time limit"):
        run_sampled(loop, 40.0)   # about 10 s
    assert time.perf_counter() - start < 3.0


def test_a_failure_names_the_scheme_and_time_once(study, tmp_path, monkeypatch):
    """Study.simulate's IntegrationError: 'scheme <s>: CVODES failed: <reason> (integration failed at t = …)',
    each part once."""
    import armgen
    real = study_run.loop_functions

    def fake(study_, scheme, **kw):
        loop = real(study_, scheme, compiled=False)
        return loop._replace(rhs=poisoned(loop.closed_loop))

    monkeypatch.setattr(study_run, "loop_functions", fake)
    with pytest.raises(IntegrationError) as err:
        armgen.load_study("paper").simulate("uncompensated", 7.0, compiled=False)
    text = str(err.value)
    assert text.startswith("scheme uncompensated: CVODES failed: CV_RHSFUNC_FAIL: ")
    assert text.count("CVODES failed") == 1 and text.count("integration failed at t =") == 1
    assert text.count("uncompensated") == 1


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


def test_a_sampled_run_that_keeps_no_sample_writes_its_partial_csv(tmp_path):
    """A sampled run whose first torque is NaN (σ = 1e-160, below what validation admits, set directly): no
    IndexError from the per-period metrics; the (empty) partial CSV and figure are written, the failure named."""
    import dataclasses

    from armgen.runtime.api.simulation import Simulation
    from armgen.runtime.metrics import ep_per_period
    from armgen.runtime.sampled.sampling import sampling_choice
    st = load_study("paper_1khz")
    st = dataclasses.replace(st, fuzzy=dataclasses.replace(st.fuzzy, sigma=1e-160), horizon=st.period,
                             window=(0.0, st.period))
    res = study_run.run_scheme(st, "ffc", compiled=False, out_dir=tmp_path, sampling=sampling_choice(st), quiet=True)
    assert res.t_fail == 0.0 and "torque is not finite at t = 0 s" in res.error
    assert res.ep_periods.shape == (0, 2) and len(res.trajectory.t) == 0
    rows = (tmp_path / "ffc.partial.csv").read_text().splitlines()
    assert rows[0].startswith("t,q_d1,q1") and len(rows) == 1
    assert (tmp_path / "ffc.partial.png").stat().st_size > 1000
    assert "0 samples" in repr(Simulation(res, st.window, st.period))
    assert ep_per_period(res.trajectory, st.period).shape == (0, 2)


def test_noticing_restores_the_handlers_and_keeps_one_the_block_set():
    import signal

    from armgen.runtime.interrupts import noticing

    def mine(signum, frame):
        raise TimeoutError("mine")

    def later(signum, frame):
        pass

    before_alarm = signal.signal(signal.SIGALRM, mine)
    before_usr1 = signal.signal(signal.SIGUSR1, mine)
    try:
        with noticing():
            assert signal.getsignal(signal.SIGALRM) is not mine     # wrapped, to record what it raises
            signal.signal(signal.SIGUSR1, later)
        assert signal.getsignal(signal.SIGALRM) is mine and signal.getsignal(signal.SIGUSR1) is later
        with pytest.raises(TimeoutError, match="mine"):
            with noticing() as noticed:
                with pytest.raises(TimeoutError):
                    signal.raise_signal(signal.SIGALRM)              # raised here, and recorded
                assert isinstance(noticed.raised, TimeoutError)
    finally:
        signal.signal(signal.SIGALRM, before_alarm)
        signal.signal(signal.SIGUSR1, before_usr1)

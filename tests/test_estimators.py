"""Velocity estimators of the sampled law (derive/control/estimators.py, [sampling] velocity_estimator): the exported
q-only step and today's (q, dq) step against the CasADi law per step (double 1e-12, float to its tolerance), the
filters' defining properties, the exported C in the closed loop, the example, and bad settings."""

from __future__ import annotations

import math
import subprocess

import casadi as ca
import numpy as np
import pytest

from armgen.derive.codegen.export import render_export, render_sampled_adapter
from armgen.derive.control import estimators
from armgen.derive.study import load_study
from armgen.runtime.cli import main
from armgen.runtime.compiled import load_c_sources
from armgen.runtime.sampled.law import casadi_law, exported_law, law_coefficients
from armgen.runtime.sampled.loop import SampledLoop, run_sampled
from armgen.runtime.sampled.sampling import SamplingChoice

from export_support import random_states, rel_err
from test_sampled import controller_parameters
from test_sampled_cli import DATA, with_sampling

H = 1e-3
ENCODER = {"sample_time": H, "encoder_counts": 65536, "velocity": "difference"}
SETTINGS = {"butterworth": {"velocity_estimator": "butterworth", "velocity_cutoff": 100.0},
            "alpha_beta": {"velocity_estimator": "alpha_beta", "estimator_alpha": 0.6, "estimator_beta": 0.25},
            "observer": {"velocity_estimator": "observer", "observer_bandwidth": 40.0},
            "observer_delay": {"velocity_estimator": "observer", "observer_bandwidth": 40.0,
                               "computation_delay": True},
            "observer_qhat": {"velocity_estimator": "observer", "observer_bandwidth": 40.0,
                              "computation_delay": True, "position_estimate": True},
            "alpha_beta_qhat": {"velocity_estimator": "alpha_beta", "estimator_alpha": 0.6, "estimator_beta": 0.25,
                                "position_estimate": True}}


@pytest.fixture(scope="module", params=sorted(SETTINGS))
def study(request, tmp_path_factory):
    """The 1 kHz test design the sampled loop tracks (the nominal model as plant) behind an encoder."""
    path = with_sampling(tmp_path_factory.mktemp(request.param), {**ENCODER, **SETTINGS[request.param]},
                         base=DATA / "export_nominal_plant.toml")
    return load_study(path)


def random_inputs(study, count, seed=5):
    """Columns (t, q, dq, q_d, dq_d, ddq_d), Θ̂ and estimator memories z near q (a previous reading within 0.01
    rad, filter states / velocities of a few rad/s)."""
    rows = random_states(study, count, seed=seed)
    n = study.n
    cols = [rows[:, :1].T] + [rows[:, 1 + k * n:1 + (k + 1) * n].T for k in range(5)]
    theta = rows[:, 1 + 5 * n:].T
    rng = np.random.default_rng(seed + 1)
    Z = estimators.state_size(study.sampling)
    z = rng.uniform(-3, 3, (n * Z, count))
    z[0::Z] = cols[1] + rng.uniform(-0.01, 0.01, (n, count))   # q_{k-1} or q̂ near q
    return cols, theta, z


def casadi_reference(study, scheme, cols, theta, z):
    """τ, Θ̂⁺, z⁺, dq̂ and the position the law read (q, or q̂ with position_estimate) of the CasADi law with the
    study's estimator in front (the sampled loop's law; the observer's prediction from τ after it)."""
    law = casadi_law(study, scheme, sample_time=H)
    count = theta.shape[1]
    dq_hat, z_next, q_law = law.est.map(count)(cols[1], z)
    coef = law_coefficients(study.lam, H, study.theta_max, study.rate_limit)
    tau, th = law.fn.map(count)(q_law, dq_hat, *cols[3:], theta, controller_parameters(study, scheme), coef)
    if law.record is not None:
        z_next = law.record.map(count)(z_next, tau)
    return [np.asarray(v) for v in (tau, th, z_next, dq_hat, q_law)]


@pytest.mark.parametrize("precision, tol", [("double", 1e-12), ("float", 2e-5)])
def test_q_only_step_equals_the_casadi_law_per_step(study, precision, tol):
    """The exported <prefix>_step_q (the estimate inside, its memory in the state) against the CasADi law on random
    readings, Θ̂ and memories: τ, Θ̂⁺, the estimator's memory and its estimate (double to 1e-12; float to its
    precision, relative to the largest |τ|)."""
    cols, theta, z = random_inputs(study, 300)
    tau_a, th_a, z_a, dq_a, _ = casadi_reference(study, "ffc", cols, theta, z)
    law = exported_law(study, "ffc", precision, H)
    assert law.n_est == z.shape[0]
    tau_b, th_b, rc, z_b, dq_b = (np.asarray(v) for v in law.fn.map(300)(*cols, theta, z))
    assert np.all(rc == 0)
    assert np.max(np.abs(dq_a)) > 1.0             # the estimate is exercised, not zero
    if precision == "double":
        assert rel_err(tau_b, tau_a) <= tol
        assert rel_err(th_b, th_a, np.abs(th_a) + 1.0) <= tol
        assert rel_err(z_b, z_a, np.abs(z_a) + 1.0) <= tol
        assert rel_err(dq_b, dq_a, np.abs(dq_a) + 1.0) <= tol
    else:
        assert np.max(np.abs(tau_b - tau_a)) <= tol * np.max(np.abs(tau_a))
        assert np.max(np.abs(dq_b - dq_a)) <= 1e-3 * np.max(np.abs(dq_a))   # q differences of 0.01 rad in float


def test_todays_q_and_dq_step_stays_beside_the_q_only_step(study):
    """The export with an estimator still has <prefix>_step(q, dq): the header declares both, and step(q, dq̂)
    built behind a (q, dq) adapter equals the CasADi law given the same dq̂ to 1e-12."""
    files, _ = render_export(study, "ffc", "double", H)
    prefix = f"{study.name}_ffc"
    header = files[f"{prefix}.h"]
    assert f"int {prefix}_step({prefix}_state" in header and f"int {prefix}_step_q({prefix}_state" in header
    name = f"{prefix}_qdq_adapter"
    fns = load_c_sources({f"{prefix}.h": header, f"{prefix}.c": files[f"{prefix}.c"],
                          f"{name}.c": render_sampled_adapter(prefix, study.n, study.fuzzy.rules, "double", name)},
                         name, [name])
    cols, theta, z = random_inputs(study, 200)
    tau_a, th_a, _, dq_a, q_law = casadi_reference(study, "ffc", cols, theta, z)
    tau_b, th_b, rc = (np.asarray(v) for v in fns[name].map(200)(cols[0], q_law, dq_a, *cols[3:], theta))
    assert np.all(rc == 0)
    assert rel_err(tau_b, tau_a) <= 1e-12 and rel_err(th_b, th_a, np.abs(th_a) + 1.0) <= 1e-12


def test_the_law_reads_the_estimated_position_only_with_position_estimate(study):
    """The estimator's position output: the corrected q̂ of its memory (the observer's q⁻ + l1 r, the α–β filter's
    q⁻ + α r) with position_estimate, the reading itself without; and the law's τ then differs from τ(q_meas)."""
    cols, theta, z = random_inputs(study, 50)
    init, est = estimators.estimator_functions(study.sampling, H, study.n)
    _, z_next, q_law = (np.asarray(v) for v in est.map(50)(cols[1], z))
    Z = estimators.state_size(study.sampling)
    if not study.sampling.position_estimate:
        assert np.array_equal(q_law, cols[1])
        return
    assert np.array_equal(q_law, z_next[0::Z])     # before the observer's torque step: q̂_k itself
    assert np.min(np.abs(q_law - cols[1])) > 0.0   # not the reading
    tau_hat = casadi_reference(study, "ffc", cols, theta, z)[0]
    law = casadi_law(study, "ffc", sample_time=H)
    coef = law_coefficients(study.lam, H, study.theta_max, study.rate_limit)
    dq_hat = np.asarray(est.map(50)(cols[1], z)[0])
    tau_meas = np.asarray(law.fn.map(50)(cols[1], dq_hat, *cols[3:], theta, controller_parameters(study, "ffc"),
                                         coef)[0])
    assert np.max(np.abs(tau_hat - tau_meas)) > 1e-6 * np.max(np.abs(tau_meas))   # beyond rounding


def estimate(study, q: np.ndarray) -> np.ndarray:
    """The estimator's dq̂ over a sequence of readings q (n × K) from its initial memory: ``est`` applied sample
    by sample, its memory z carried from one to the next (CasADi's mapaccum: one call, the same operations)."""
    init, est = estimators.estimator_functions(study.sampling, H, study.n)
    run = est.mapaccum("est_run", q.shape[1], [1], [1])      # input z accumulated by output z_next
    return np.asarray(run(q, init(q[:, 0]))[0])


def test_a_constant_velocity_is_estimated_exactly_after_the_transient(study):
    """q = q0 + v t (no quantisation): both estimators' steady-state estimate is v (unit DC gain, a tracking filter
    of a constant-velocity model); the first estimate is 0 (the memory starts at the first reading)."""
    if estimators.uses_torque(study.sampling):
        pytest.skip("the observer predicts from the torque: test_the_observer_* below")
    v = np.array([0.7, -1.3])
    t = np.arange(3000) * H
    q = np.array([0.2, -0.1])[:, None] + v[:, None] * t
    dq = estimate(study, q)
    assert np.all(dq[:, 0] == 0.0)
    assert np.allclose(dq[:, -1], v, rtol=1e-9, atol=0)


def test_butterworth_passes_its_cut_off_at_minus_3_db_and_attenuates_an_octave_above(tmp_path):
    """A sinusoid's velocity at the cut-off f_c comes out with gain 1/√2 (the pre-warped bilinear Butterworth), at
    4 f_c with about 1/16 (second order: −12 dB per octave)."""
    fc = 40.0
    study = load_study(with_sampling(tmp_path, {"sample_time": H, "velocity": "difference",
                                                "velocity_estimator": "butterworth", "velocity_cutoff": fc}))
    t = np.arange(20000) * H
    for f, gain, tol in ((fc, 1 / math.sqrt(2), 0.01), (4 * fc, 1 / 17.0, 0.15)):
        w = 2 * math.pi * f
        q = np.vstack([np.sin(w * t), np.zeros_like(t)]) / w
        dq = estimate(study, q)[0, 10000:]
        backward = np.abs(np.diff(np.sin(w * t)) / (w * H)).max()   # the differenced input's own amplitude
        assert abs(np.abs(dq).max() / backward - gain) <= tol * gain, f


@pytest.mark.slow
def test_the_exported_estimator_runs_the_closed_loop_as_the_casadi_law(study):
    """One second of the sampled loop (encoder, estimator) with the exported C (step_q) and with the CasADi law:
    the same torques to 1e-9 of their peak, the same estimates (bit for bit from the filters, to 1e-9 from the
    observer, which reads the torque), and the velocity the law used is the estimate, not the difference."""
    runs = []
    for law in (None, exported_law(study, "ffc", "double", H)):
        loop = SampledLoop(study, "ffc", SamplingChoice(H), law=law)
        runs.append(run_sampled(loop, 1.0))
    a, b = runs
    assert a.complete and b.complete
    assert np.max(np.abs(a.tau - b.tau)) <= 1e-9 * np.max(np.abs(a.tau))
    if estimators.uses_torque(study.sampling):   # the observer reads τ, equal to rounding: its estimate too
        assert np.max(np.abs(a.dq_meas - b.dq_meas)) <= 1e-9 * np.max(np.abs(a.dq_meas))
    else:                                        # the filters read the (bit-equal) encoder counts alone
        assert np.array_equal(a.dq_meas, b.dq_meas)
    differenced = np.diff(a.q_meas, axis=0) / H
    assert not np.allclose(a.dq_meas[1:], differenced)


def test_the_example_reads_q_alone_and_runs(study, tmp_path):
    """The export's example calls step_q with the encoder's q (no velocity) and completes a period."""
    files, _ = render_export(study, "ffc", "double", H)
    main_c = files["main.c"]
    assert f"{study.name}_ffc_step_q(&st" in main_c and "floor(x[i] /" in main_c
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    exe = tmp_path / "example"
    subprocess.run(["gcc", "-O2", "-std=c99", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "main.c"),
                    str(tmp_path / f"{study.name}_ffc.c"), "-lm"], check=True, capture_output=True, text=True)
    r = subprocess.run([str(exe), "1.0"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "rms e" in r.stdout


@pytest.mark.parametrize("sampling, field, words", [
    ({**ENCODER, "velocity_estimator": "butterworth", "velocity_cutoff": 500.0}, "sampling.velocity_cutoff",
     "Nyquist frequency 1/(2H) = 500 Hz"),
    ({**ENCODER, "velocity_estimator": "butterworth", "velocity_cutoff": 900.0}, "sampling.velocity_cutoff",
     "Nyquist"),
    ({**ENCODER, "velocity_estimator": "butterworth", "velocity_cutoff": -5.0}, "sampling.velocity_cutoff", "> 0"),
    ({**ENCODER, "velocity_estimator": "butterworth"}, "sampling.velocity_cutoff", "required"),
    ({**ENCODER, "velocity_estimator": "alpha_beta", "estimator_alpha": -0.2, "estimator_beta": 0.1},
     "sampling.estimator_alpha", "> 0"),
    ({**ENCODER, "velocity_estimator": "alpha_beta", "estimator_alpha": 0.5, "estimator_beta": -0.1},
     "sampling.estimator_beta", "> 0"),
    ({**ENCODER, "velocity_estimator": "alpha_beta", "estimator_alpha": 2.0, "estimator_beta": 0.1},
     "sampling.estimator_alpha", "(0, 2)"),
    ({**ENCODER, "velocity_estimator": "alpha_beta", "estimator_alpha": 1.5, "estimator_beta": 1.2},
     "sampling.estimator_beta", "(0, 1)"),
    ({"sample_time": H, "encoder_counts": 65536, "velocity_estimator": "butterworth", "velocity_cutoff": 40.0},
     "sampling.velocity_estimator", "velocity = \"difference\""),
    ({**ENCODER, "velocity_estimator": "observer", "observer_bandwidth": 500.0}, "sampling.observer_bandwidth",
     "Nyquist frequency 1/(2H) = 500 Hz"),
    ({**ENCODER, "velocity_estimator": "observer", "observer_bandwidth": -3.0}, "sampling.observer_bandwidth", "> 0"),
    ({**ENCODER, "velocity_estimator": "observer"}, "sampling.observer_bandwidth", "required"),
    ({"sample_time": H, "velocity": "measured", "velocity_estimator": "observer", "observer_bandwidth": 40.0},
     "sampling.velocity_estimator", "velocity = \"difference\""),
    ({**ENCODER, "velocity_estimator": "observer", "observer_bandwidth": 40.0, "velocity_cutoff": 40.0},
     "sampling.velocity_cutoff", "does not apply"),
    ({**ENCODER, "velocity_estimator": "kalman"}, "sampling.velocity_estimator", "none, butterworth, alpha_beta"),
    ({**ENCODER, "velocity_cutoff": 40.0}, "sampling.velocity_cutoff", "applies to a velocity estimator"),
    ({**ENCODER, "velocity_estimator": "butterworth", "velocity_cutoff": 40.0, "estimator_alpha": 0.5},
     "sampling.estimator_alpha", "does not apply"),
    ({**ENCODER, "velocity_estimator": "butterworth", "velocity_cutoff": 40.0, "position_estimate": True},
     "sampling.position_estimate", "needs an estimator with a position state"),
    ({**ENCODER, "position_estimate": True}, "sampling.position_estimate", "\"observer\" or \"alpha_beta\""),
    ({**ENCODER, "velocity_estimator": "observer", "observer_bandwidth": 40.0, "position_estimate": 1},
     "sampling.position_estimate", "true or false"),
])
def test_bad_estimator_settings_exit_2_naming_the_field(tmp_path, capsys, sampling, field, words):
    path = with_sampling(tmp_path, sampling)
    code = main(["table1", "--study", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"field '{field}'" in err and words in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_a_cut_off_above_the_exports_nyquist_frequency_exits_2(tmp_path, capsys):
    """Valid at the study's H = 1 ms, the 300 Hz cut-off is above the Nyquist frequency of --sample-time 0.002."""
    path = with_sampling(tmp_path, {**ENCODER, "velocity_estimator": "butterworth", "velocity_cutoff": 300.0})
    code = main(["export", "--controller", "ffc", "--study", str(path), "--out", str(tmp_path / "out"),
                 "--sample-time", "0.002", "--no-verify"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "sampling.velocity_cutoff" in err and "250 Hz" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


OBSERVER = {**ENCODER, "velocity_estimator": "observer", "observer_bandwidth": 25.0}


def test_the_observer_gains_put_all_three_poles_at_the_bandwidth():
    """(M − pI)³ = 0 for M = F(I − l c), p = exp(−2π f H): (z − p)³ is M's characteristic polynomial (Cayley–
    Hamilton), for several bandwidths and sample times; M scaled to the states (q, H v, H² d) to be of order 1."""
    for f, h in ((25.0, 1e-3), (120.0, 1e-3), (5.0, 2e-4), (300.0, 1e-3)):
        g = estimators.observer_gains(f, h)
        F = np.array([[1.0, h, 0.5 * h * h], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
        M = F @ (np.eye(3) - np.outer([g["l1"], g["l2"], g["l3"]], [1.0, 0.0, 0.0]))
        T = np.diag([1.0, h, h * h])
        A = T @ M @ np.linalg.inv(T) - math.exp(-2 * math.pi * f * h) * np.eye(3)
        assert np.max(np.abs(A @ A @ A)) <= 1e-12, (f, h)
        assert np.max(np.abs(A)) > 1e-3   # M itself is not p I


def observer_run(study, q, dq, model):
    """dq̂ and d̂ of the observer over exact readings q (n × K), fed the model's torque of the true motion at zero
    acceleration, τ_k = Ĉ(q_k, dq_k) dq_k + Ĝ(q_k): the whole true acceleration is unmodelled."""
    from armgen.derive.mechanics.dynamics import robot_functions
    rf = robot_functions(model)
    pm = rf.p_value
    init, est = estimators.estimator_functions(study.sampling, H, study.n)
    record = estimators.record_function(study.sampling, H, model)
    Z = estimators.state_size(study.sampling)
    z = init(q[:, 0])
    v_out, d_out = [], []
    for k in range(q.shape[1]):
        v, z, _ = est(q[:, k], z)
        tau = rf["coriolis_p"](q[:, k], dq[:, k], pm) @ dq[:, k] + rf["gravity_p"](q[:, k], pm)
        v_out.append(np.asarray(v).ravel())
        d_out.append(np.asarray(z).ravel()[2::Z])
        z = record(z, tau)
    return np.array(v_out).T, np.array(d_out).T


def test_the_observer_tracks_an_accelerating_joint_without_the_filters_lag(tmp_path):
    """q = q0 + v t + b t²/2 read exactly, the torque the model's of zero acceleration: the observer's d̂ settles at
    b and its dq̂ at the true velocity (no lag: the prediction carries the acceleration), where the Butterworth
    low-pass of the same readings lags by its group delay (an error of about b × 1/(√2 π f_c) per joint)."""
    study = load_study(with_sampling(tmp_path, {k: v for k, v in OBSERVER.items() if k != "encoder_counts"}))
    t = np.arange(2000) * H
    v, b = np.array([0.4, -0.3]), np.array([2.0, -1.5])
    q = np.array([0.1, -0.2])[:, None] + v[:, None] * t + 0.5 * b[:, None] * t * t
    dq = v[:, None] + b[:, None] * t
    dq_hat, d_hat = observer_run(study, q, dq, study.model)
    assert np.allclose(d_hat[:, -1], b, rtol=1e-6, atol=0)
    observer_error = np.abs(dq_hat[:, -1] - dq[:, -1])
    assert np.all(observer_error <= 1e-6 * np.abs(dq[:, -1]))
    (tmp_path / "bw").mkdir()
    bw = load_study(with_sampling(tmp_path / "bw", {"sample_time": H, "velocity": "difference",
                                                    "velocity_estimator": "butterworth", "velocity_cutoff": 25.0}))
    filter_error = np.abs(estimate(bw, q)[:, -1] - dq[:, -1])
    assert np.all(filter_error >= 0.5 * np.abs(b) / (math.sqrt(2) * math.pi * 25.0))
    assert np.all(observer_error <= 1e-4 * filter_error)


def test_the_observer_predicts_with_the_torque_the_board_applies(tmp_path):
    """With the computation delay the prediction over [t_k, t_{k+1}) uses τ_{k−1} (kept in the memory), and τ_k is
    kept for the next sample; without it, τ_k at once."""
    delayed = load_study(with_sampling(tmp_path, {**OBSERVER, "computation_delay": True}))
    (tmp_path / "now").mkdir()
    now = load_study(with_sampling(tmp_path / "now", OBSERVER))
    assert estimators.state_size(delayed.sampling) == 4 and estimators.state_size(now.sampling) == 3
    rec_d = estimators.record_function(delayed.sampling, H, delayed.model)
    rec_n = estimators.record_function(now.sampling, H, now.model)
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, (2, 3))
    tau_prev, tau_k = rng.uniform(-50, 50, 2), rng.uniform(-50, 50, 2)
    z_d = np.asarray(rec_d(np.hstack([x, tau_prev[:, None]]).ravel(), tau_k)).reshape(2, 4)
    z_n = np.asarray(rec_n(x.ravel(), tau_prev)).reshape(2, 3)
    assert np.array_equal(z_d[:, :3], z_n) and np.array_equal(z_d[:, 3], tau_k)
    assert not np.allclose(np.asarray(rec_n(x.ravel(), tau_k)).reshape(2, 3), z_n)

"""Identification (derive/identification/estimate.py, runtime/api/identifying.py, ``armgen identify``): noiseless
torques of ur5_payload (computed by its own ``idyn``, not the regressor) along a Fourier motion give the base
parameters back to 1e-8 of ‖β‖ from the nominal UR5's structure; the physically consistent set has positive
semidefinite pseudo-inertias, keeps the base parameters and is written as a URDF wrapper (or a DH robot file) that
loads to the same parameters; noisy torques through the filter predict held-out torque within the noise; bad data
is one line naming the problem."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import armgen
from armgen.derive.identification.consistent import pseudo_inertia
from armgen.derive.identification.regressor import robot_pi
from armgen.derive.mechanics.dynamics import robot_functions
from armgen.derive.mechanics.robot import load_robot


def fourier_motion(n, seed, horizon=10.0, dt=0.005, harmonics=5, f0=0.1, amp=0.3):
    """q, dq, ddq of a random Fourier series per joint (velocity amplitudes in ±amp rad/s)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, horizon, dt)
    w = 2 * np.pi * f0 * np.arange(1, harmonics + 1)
    A, B = rng.uniform(-amp, amp, (n, harmonics)), rng.uniform(-amp, amp, (n, harmonics))
    S, C = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
    q = np.stack([S @ (A[j] / w) - C @ (B[j] / w) for j in range(n)], 1)
    dq = np.stack([C @ A[j] + S @ B[j] for j in range(n)], 1)
    ddq = np.stack([-S @ (A[j] * w) + C @ (B[j] * w) for j in range(n)], 1)
    return t, q, dq, ddq


def torques(robot, q, dq, ddq):
    f = robot_functions(robot)["idyn"].map(len(q))
    return np.array(f(q.T, dq.T, ddq.T)).T


def table(t, q, tau, dq=None, ddq=None):
    cols = {"t": t}
    for j in range(q.shape[1]):
        cols[f"q{j + 1}"], cols[f"tau{j + 1}"] = q[:, j], tau[:, j]
        if dq is not None:
            cols[f"dq{j + 1}"], cols[f"ddq{j + 1}"] = dq[:, j], ddq[:, j]
    return pd.DataFrame(cols)


@pytest.fixture(scope="module")
def ur5_noiseless(tmp_path_factory):
    plant = load_robot("ur5_payload")
    t, q, dq, ddq = fourier_motion(6, seed=3)
    out = tmp_path_factory.mktemp("ident") / "ur5_identified.toml"
    res = armgen.identify("ur5", table(t, q, torques(plant, q, dq, ddq), dq, ddq), out=out)
    return plant, res, out


def test_noiseless_base_parameters_come_back_to_1e_8(ur5_noiseless):
    plant, res, _ = ur5_noiseless
    truth = res.base.beta(robot_pi(plant))
    assert res.base.rank == 52
    assert np.linalg.norm(res.beta - truth) <= 1e-8 * np.linalg.norm(truth)
    # the nominal robot is not the plant: the fit moved (payload 3 kg on the last body, friction)
    assert np.linalg.norm(res.beta_prior - truth) > 0.1 * np.linalg.norm(truth)
    assert np.max(res.validation["rms"] / res.validation["rms_tau"]) < 1e-9


def test_consistent_set_is_physical_and_keeps_the_base_parameters(ur5_noiseless):
    plant, res, _ = ur5_noiseless
    for i in range(6):
        body = res.pi[10 * i:10 * i + 10]
        assert body[0] > 0 and np.linalg.eigvalsh(pseudo_inertia(body))[0] >= 0
    assert np.all(res.pi[60:] >= 0)
    truth = res.base.beta(robot_pi(plant))
    assert np.linalg.norm(res.base.beta(res.pi) - truth) <= 1e-4 * np.linalg.norm(truth)
    # the payload shows up in the last body's mass (the 0.19 kg wrist 3 link carries 3 kg): well identified
    # combinations carry it, the mass itself is only seen through them; the friction is found
    names = list(res.names)
    assert abs(res.pi[names.index("shoulder_pan_joint.fv")] - 2.0) < 1e-3
    assert abs(res.pi[names.index("wrist_3_joint.fc")] - 1.0) < 1e-3


def test_written_wrapper_loads_to_the_identified_parameters(ur5_noiseless):
    _, res, out = ur5_noiseless
    assert out.read_text().startswith("# Written by armgen identify")
    robot = load_robot(out)
    assert robot.is_urdf and robot.name == "ur5_identified"
    assert np.allclose(robot_pi(robot), res.pi, rtol=1e-9, atol=1e-12)
    assert "held-out torque" in out.with_suffix(".report.txt").read_text()
    assert out.with_suffix(".validation.png").read_bytes()[:4] == b"\x89PNG"
    # written again over its own file: fine; over a file armgen did not write: refused
    foreign = out.with_name("mine.toml")
    foreign.write_text("name = 'mine'\n")
    with pytest.raises(armgen.InputError, match="not written by armgen identify"):
        armgen.identify("ur5", "unused.csv", out=foreign)
    assert foreign.read_text() == "name = 'mine'\n"
    with pytest.raises(armgen.InputError, match="needs the physically consistent fit"):
        armgen.identify("ur5", "unused.csv", out=out.with_name("new.toml"), consistent=False)


def test_dh_robot_is_written_as_a_dh_file(tmp_path):
    plant = load_robot("two_link_paper")
    t, q, dq, ddq = fourier_motion(2, seed=5, amp=1.0)
    out = tmp_path / "two.toml"
    res = armgen.identify("two_link_paper_nominal", table(t, q, torques(plant, q, dq, ddq), dq, ddq), out=out)
    truth = res.base.beta(robot_pi(plant))
    assert np.linalg.norm(res.beta - truth) <= 1e-8 * np.linalg.norm(truth)
    robot = load_robot(out)
    assert robot.convention == load_robot("two_link_paper_nominal").convention
    assert np.allclose(robot_pi(robot), res.pi, rtol=1e-9, atol=1e-12)


def test_noisy_torques_through_the_filter_predict_held_out_torque_within_the_noise():
    """q only (velocities and accelerations estimated by the zero-phase filter), torque noise 1 % of each joint's
    RMS: the held-out RMS error stays below 1.5x the noise, and the estimates fall within 3 standard errors of the
    plant's values for at least 90 % of the base parameters."""
    plant = load_robot("ur5_payload")
    t, q, dq, ddq = fourier_motion(6, seed=4, horizon=30.0, dt=0.002)
    tau = torques(plant, q, dq, ddq)
    noise = 0.01 * np.sqrt(np.mean(tau ** 2, axis=0))
    measured = tau + np.random.default_rng(0).normal(size=tau.shape) * noise
    res = armgen.identify("ur5", table(t, q, measured), consistent=False)
    assert "Butterworth" in res.how and "15 Hz" in res.how
    assert np.all(res.validation["rms"] < 1.5 * noise)
    truth = res.base.beta(robot_pi(plant))
    assert np.mean(np.abs(res.beta - truth) <= 3 * res.se) >= 0.9
    assert res.pi is None


def test_payload_on_the_known_arm(tmp_path):
    """ur5 + 3 kg on tool0 + friction is ur5_payload: with the arm known, the payload's ten parameters (in tool0's
    frame) and the friction come back from noiseless data, and the written wrapper is ur5_payload's parameters."""
    plant = load_robot("ur5_payload")
    t, q, dq, ddq = fourier_motion(6, seed=8)
    out = tmp_path / "payload.toml"
    res = armgen.identify("ur5", table(t, q, torques(plant, q, dq, ddq), dq, ddq), payload="tool0", out=out)
    assert res.names[:2] == ("payload.m", "payload.mx") and len(res.names) == 22
    assert abs(res.beta[0] - 3.0) < 1e-8 and abs(res.beta[3] - 3.0 * 0.05) < 1e-8
    robot = load_robot(out)
    assert np.allclose(robot_pi(robot), robot_pi(plant), rtol=1e-8, atol=1e-10)
    with pytest.raises(armgen.InputError, match="not a link the chain moves"):
        armgen.identify("ur5", "x.csv", payload="base_link")


def base_table(n=6, **change):
    t, q, dq, ddq = fourier_motion(n, seed=6, horizon=5.0, dt=0.01)
    df = table(t, q, torques(load_robot("ur5"), q, dq, ddq), dq, ddq)
    for k, v in change.items():
        df[k] = v
    return df


@pytest.mark.parametrize("make,words", [
    (lambda: base_table().drop(columns="tau3"), "'tau3': is missing"),
    (lambda: base_table().assign(q2=lambda d: d.q2.where(d.index != 7, np.nan)), "'q2': is not finite"),
    (lambda: base_table().assign(t=lambda d: d.t.where(d.index != 9, 0.0)), "must increase strictly"),
    (lambda: base_table(q4=0.25), "joint 4 does not move"),
    (lambda: base_table().iloc[:3], "at least 4 are needed"),
    (lambda: base_table().assign(**{f"{c}{j}": 0.0 for c in ("dq", "ddq") for j in range(1, 7)}),
     "does not excite"),
])
def test_bad_data_is_one_line_naming_the_problem(make, words):
    with pytest.raises(armgen.InputError) as e:
        armgen.identify("ur5", make(), consistent=False)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_filtering_needs_enough_uniform_samples():
    t, q, dq, ddq = fourier_motion(6, seed=6, horizon=0.5, dt=0.001)
    with pytest.raises(armgen.InputError, match="too short: 500 samples"):
        armgen.identify("ur5", table(t, q, torques(load_robot("ur5"), q, dq, ddq)), consistent=False)
    t2 = t.copy()
    t2[100:] += 0.01
    with pytest.raises(armgen.InputError, match="uniform in time"):
        armgen.identify("ur5", table(t2, q, torques(load_robot("ur5"), q, dq, ddq)), consistent=False)


def test_cli_identify_exits_2_with_one_line(tmp_path):
    path = tmp_path / "log.csv"
    base_table(q4=0.25).to_csv(path, index=False)
    r = subprocess.run([sys.executable, "-m", "armgen.runtime.cli", "identify", "ur5", "--data", str(path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "joint 4 does not move" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = subprocess.run([sys.executable, "-m", "armgen.runtime.cli", "identify", "ur5", "--data", str(path),
                        "--torque", "zoh"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "'--torque': must be one of auto, held, sampled" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_q_meas_columns_replace_q_and_validate_holds_out_another_log(tmp_path):
    """Where q_meas<j> is present it is what the fit reads (q<j> here is off by 0.3 rad: fitting it would fail the
    noiseless accuracy by orders of magnitude); ``validate`` gives the held-out samples from another file."""
    plant = load_robot("ur5_payload")
    t, q, dq, ddq = fourier_motion(6, seed=9, horizon=20.0, dt=0.002)
    tau = torques(plant, q, dq, ddq)
    df = table(t, q + 0.3, tau)
    for j in range(6):
        df[f"q_meas{j + 1}"] = q[:, j]
    other = tmp_path / "other.csv"
    t2, q2, dq2, ddq2 = fourier_motion(6, seed=10, horizon=6.0, dt=0.002)
    table(t2, q2, torques(plant, q2, dq2, ddq2)).to_csv(other, index=False)
    res = armgen.identify("ur5", df, validate=other, consistent=False)
    assert res.how.startswith("q_meas and tau through")
    assert res.validation["source"] == f"validate {other}"
    assert np.all(res.validation["rms"] < 1e-2 * res.validation["rms_tau"])


def jittered_motion(t, seed=12):
    """q, dq, ddq at times ``t`` of a slow Fourier motion (0.1–0.5 Hz) plus a small 6 Hz component per joint (as a
    controller's torque jitter moves an arm)."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.array([0.1, 0.2, 0.3, 0.4, 0.5, 6.0])
    A = rng.uniform(-0.3, 0.3, (6, 6))
    A[:, -1] *= 0.05
    ph = rng.uniform(0, 2 * np.pi, (6, 6))
    S = [np.sin(np.outer(w, t) + ph[j][:, None]) for j in range(6)]
    C = [np.cos(np.outer(w, t) + ph[j][:, None]) for j in range(6)]
    return (np.stack([(A[j] / w) @ S[j] for j in range(6)], 1), np.stack([A[j] @ C[j] for j in range(6)], 1),
            np.stack([-(A[j] * w) @ S[j] for j in range(6)], 1))


def test_held_torque_is_taken_half_a_sample_later():
    """A torque held over [t_k, t_k+1) (armgen's sampled CSV: the commanded τ_k) acts, on average, at t_k + dt/2:
    taken as held, the filtered fit is 30x closer to the plant than taken as measured at t_k (the 6 Hz jitter makes
    the half-sample matter); a log with q_meas columns (the sampled CSV's) is taken as held by default."""
    plant = load_robot("ur5_payload")
    dt = 0.001
    t = np.arange(0.0, 10.0, dt)
    q = jittered_motion(t)[0]
    tau = torques(plant, *jittered_motion(t + dt / 2))        # the hold's mean, to second order
    err = {}
    for mode in ("held", "sampled"):
        res = armgen.identify("ur5", table(t, q, tau), consistent=False, torque=mode)
        truth = res.base.beta(robot_pi(plant))
        err[mode] = np.linalg.norm(res.beta - truth) / np.linalg.norm(truth)
    assert err["held"] < 2e-3 and err["sampled"] > 10 * err["held"]
    df = table(t, q + 0.3, tau)
    for j in range(6):
        df[f"q_meas{j + 1}"] = q[:, j]
    res = armgen.identify("ur5", df, consistent=False)
    assert "tau held over each sample" in res.how
    assert np.linalg.norm(res.beta - truth) / np.linalg.norm(truth) == pytest.approx(err["held"], rel=1e-9)
    with pytest.raises(armgen.InputError, match="'torque': must be one of auto, held, sampled"):
        armgen.identify("ur5", df, torque="zoh")


def test_standard_errors_hold_for_correlated_residuals():
    """Residuals correlated over samples (AR(1), ρ = 0.8, as filtered noise is) make the white-noise formula's
    standard errors 3x too small; the per-sample Newey–West sandwich (``sample`` given) is within 25 % of the
    spread of the estimates over 400 draws."""
    from armgen.derive.identification import estimate as est
    rng = np.random.default_rng(0)
    N = 1000
    t = np.arange(N) * 0.02
    W = np.column_stack([np.ones(N), np.sin(2 * np.pi * 0.3 * t), np.cos(2 * np.pi * 0.7 * t)])
    joint, sample = np.zeros(N, int), np.arange(N)
    beta, se_hac, se_white = [], [], []
    for _ in range(400):
        u = rng.normal(size=N)
        e = np.zeros(N)
        for k in range(N):
            e[k] = 0.8 * e[k - 1] + u[k] if k else u[k]
        y = W @ np.array([1.0, 2.0, 3.0]) + e
        ls = est.least_squares(W, y, joint, 1, sample=sample)
        beta.append(ls.beta)
        se_hac.append(ls.se)
        se_white.append(est.least_squares(W, y, joint, 1).se)
    spread = np.std(beta, axis=0)
    assert np.all(np.abs(np.mean(se_hac, axis=0) / spread - 1) < 0.25)
    assert np.all(np.mean(se_white, axis=0) / spread < 0.5)


def test_payload_fit_is_physically_consistent_where_least_squares_is_not(tmp_path):
    """The arm carries no payload and the data are short and noisy (5 s, 5 % torque noise): the payload's
    least-squares estimate is not physical (its pseudo-inertia has a negative eigenvalue); the consistent estimate
    (the full fit's IPOPT problem) has a positive semidefinite pseudo-inertia and a positive mass, friction ≥ 0, and
    the robot file written from it loads to those parameters. Least squares alone writes no robot file."""
    from armgen.derive.identification.regressor import link_placement, moved_matrix
    plant = load_robot("ur5")
    t, q, dq, ddq = fourier_motion(6, seed=11, horizon=5.0, dt=0.002)
    tau = torques(plant, q, dq, ddq)
    noisy = tau + np.random.default_rng(1).normal(size=tau.shape) * 0.05 * np.sqrt(np.mean(tau ** 2, axis=0))
    out = tmp_path / "payload.toml"
    res = armgen.identify("ur5", table(t, q, noisy), payload="tool0", out=out)
    assert np.linalg.eigvalsh(pseudo_inertia(res.beta[:10]))[0] < -1e-4          # least squares: not physical
    assert np.linalg.eigvalsh(pseudo_inertia(res.pi[:10]))[0] >= 0 and res.pi[0] > 0
    assert np.all(res.pi[10:] >= 0) and res.status == "Solve_Succeeded"
    assert "beside the least squares" in out.with_suffix(".report.txt").read_text()
    robot = load_robot(out)
    b, R, p = link_placement(plant, "tool0")
    expect = robot_pi(plant)
    expect[10 * b:10 * b + 10] += moved_matrix(R, p) @ res.pi[:10]
    expect[60:].reshape(6, 3)[:, :2] = res.pi[10:].reshape(6, 2)
    assert np.allclose(robot_pi(robot), expect, rtol=1e-9, atol=1e-12)
    with pytest.raises(armgen.InputError, match="is not physical"):
        armgen.identify("ur5", table(t, q, noisy), payload="tool0", consistent=False, out=tmp_path / "ls.toml")
    assert not (tmp_path / "ls.toml").exists()


def test_payload_fit_on_good_data_keeps_the_mass_within_2_percent():
    """30 s of q only (filtered) with 1 % torque noise from ur5_payload: the consistent payload mass is within
    2 % of 3 kg, as the least-squares one."""
    plant = load_robot("ur5_payload")
    t, q, dq, ddq = fourier_motion(6, seed=4, horizon=30.0, dt=0.002)
    tau = torques(plant, q, dq, ddq)
    noisy = tau + np.random.default_rng(2).normal(size=tau.shape) * 0.01 * np.sqrt(np.mean(tau ** 2, axis=0))
    res = armgen.identify("ur5", table(t, q, noisy), payload="tool0")
    assert abs(res.pi[0] - 3.0) <= 0.06 and abs(res.beta[0] - 3.0) <= 0.06
    assert np.linalg.eigvalsh(pseudo_inertia(res.pi[:10]))[0] >= 0

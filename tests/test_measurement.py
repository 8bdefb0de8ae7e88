"""The sampled loop's measurement model (runtime/sampled/measurement.py, [sampling] fields): seeded noise, the encoder
grid, the differenced velocity, the computation delay, the model at zero noise and infinite resolution, bad fields."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armgen.derive.study import load_study
from armgen.runtime.cli import main
from armgen.runtime.sampled.sampling import SamplingChoice
from armgen.runtime.sampled.loop import HK_TOL, SampledLoop, run_sampled

from test_sampled_cli import with_sampling

H = 1e-3
T = 1.0   # s: a thousand samples


def run(tmp_path, sampling: dict, scheme="ffc", horizon=T):
    study = load_study(with_sampling(tmp_path, {"sample_time": H, **sampling}))
    loop = SampledLoop(study, scheme, SamplingChoice(H))
    return loop, run_sampled(loop, horizon)


def simulate_csv(tmp_path, sampling: dict, name: str) -> str:
    """``armgen simulate`` of the uncompensated loop (computed torque reads the noisy dq too) for one period with
    the [sampling] table ``sampling``: the CSV's text. (The test study's ffc design sits at the edge of the 1 kHz
    loop's stability: 1e-3 rad/s of velocity noise makes it diverge.)"""
    (tmp_path / name).mkdir()
    path = with_sampling(tmp_path / name, {"sample_time": H, **sampling})
    out = tmp_path / name / "out"
    assert main(["simulate", "--study", str(path), "--scheme", "uncompensated", "--out", str(out), "--quiet",
                 "--horizon", "6.283185307179586"]) == 0
    return (out / "uncompensated.csv").read_text()


def test_same_seed_gives_identical_csvs_and_another_seed_does_not(tmp_path):
    noisy = {"velocity_noise": 0.05, "noise_seed": 7}
    a = simulate_csv(tmp_path, noisy, "a")
    b = simulate_csv(tmp_path, noisy, "b")
    c = simulate_csv(tmp_path, {**noisy, "noise_seed": 8}, "c")
    assert a == b
    assert a != c
    head = a.splitlines()[0].split(",")
    assert head[-4:] == ["q_meas1", "dq_meas1", "q_meas2", "dq_meas2"]
    rows = np.array([[float(v) for v in ln.split(",")] for ln in a.splitlines()[1:]])
    col = {nm: rows[:, i] for i, nm in enumerate(head)}
    assert np.array_equal(col["q_meas1"], col["q1"])                # no encoder: q read exactly
    noise = col["dq_meas1"] - col["dq1"]
    assert 0.04 < np.std(noise) < 0.06                                # the noise the study asked for
    assert np.allclose(col["e1"], col["q_d1"] - col["q1"], atol=1e-9)  # e is the plant's, not the reading's


def test_quantised_q_lies_on_the_encoder_grid_and_dq_is_its_backward_difference(tmp_path):
    counts = 2.0**12
    delta = 2 * math.pi / counts
    _, r = run(tmp_path, {"encoder_counts": counts, "velocity": "difference"}, scheme="uncompensated")
    assert r.complete
    k = r.q_meas / delta
    assert np.max(np.abs(k - np.round(k))) < 1e-9                      # on the grid
    assert np.max(np.abs(r.q_meas - r.q)) <= delta / 2 * (1 + 1e-9)   # the nearest count
    assert np.any(r.q_meas != r.q)
    assert np.array_equal(r.dq_meas[1:], (r.q_meas[1:] - r.q_meas[:-1]) / H)
    assert np.all(r.dq_meas[0] == 0)                                   # no earlier reading at t = 0
    steps = np.unique(np.round(np.abs(r.dq_meas[1:]) / (delta / H), 6))
    assert np.all(steps == np.round(steps))                            # whole counts per sample


def test_zero_noise_and_infinite_resolution_equal_the_run_without_a_model(tmp_path):
    """velocity = "measured" with velocity_noise = 0 and no encoder turns the model on (the noise path runs, the
    state carries its memory, the CSV gains its columns) and must change nothing."""
    _, plain = run(tmp_path, {})
    loop, model = run(tmp_path, {"velocity_noise": 0.0, "noise_seed": 3})
    assert loop.sensor is not None and plain.q_meas is None
    assert np.array_equal(model.q, plain.q) and np.array_equal(model.tau, plain.tau)
    assert np.array_equal(model.q_meas, model.q) and np.array_equal(model.dq_meas, model.dq)


def test_computation_delay_applies_the_previous_torque(tmp_path):
    """With the delay, the plant crosses sample k under τ_{k−1} (zero over the first): each sample's state is the
    plant step from the previous one under the previous sample's torque (the loop's own Radau step, called here)."""
    loop, r = run(tmp_path, {"computation_delay": True}, horizon=0.05)
    _, now = run(tmp_path, {}, horizon=0.05)
    assert r.complete and not np.array_equal(r.q, now.q)
    step, n, p = loop.step("radau"), loop.n, loop.p_value
    hk = loop.hk(p)
    applied = np.vstack([np.zeros(n), r.tau[:-1]])
    for k in (0, 1, 17, 40):
        x, _ = step(r.q[k], r.dq[k], applied[k], k * H, H, p[loop.parts["plant"]], p[loop.parts["disturbance_scale"]],
                    hk[HK_TOL])
        assert np.max(np.abs(np.asarray(x).ravel() - np.r_[r.q[k + 1], r.dq[k + 1]])) < 1e-12


@pytest.mark.parametrize("sampling, field, words", [
    ({"encoder_counts": 0}, "sampling.encoder_counts", "> 0"),
    ({"encoder_counts": -4096}, "sampling.encoder_counts", "> 0"),
    ({"velocity_noise": -0.1}, "sampling.velocity_noise", "≥ 0"),
    ({"velocity_noise": float("nan")}, "sampling.velocity_noise", "finite"),
    ({"velocity": "kalman"}, "sampling.velocity", "measured, difference"),
    ({"velocity": "difference", "velocity_noise": 0.1}, "sampling.velocity_noise", "measured velocity"),
    ({"noise_seed": -1}, "sampling.noise_seed", "non-negative integer"),
    ({"noise_seed": 1.5}, "sampling.noise_seed", "non-negative integer"),
    ({"computation_delay": 1}, "sampling.computation_delay", "true or false"),
])
def test_bad_measurement_fields_exit_2_naming_the_field(tmp_path, capsys, sampling, field, words):
    path = with_sampling(tmp_path, {"sample_time": H, **sampling})
    code = main(["simulate", "--study", str(path), "--scheme", "ffc", "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"field '{field}'" in err and words in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()

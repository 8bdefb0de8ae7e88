"""The loop closed: identify the UR5 study's plant from a simulated log, then control it with what was identified.

Run it from any folder: ``python examples/identify_ur5.py [--seeds 10]`` (several minutes: an excitation, one
sampled run and two continuous ones compile). Steps:

1. ``armgen.excite("ur5")``: a Fourier excitation inside the UR5's limits (5 rad/s² on every joint).
2. The study it writes, with the plant ``ur5_payload`` (3 kg on tool0, friction) and the nominal ``ur5`` as model,
   sampled at 1 ms through a 2^16-count encoder with a differenced velocity (the measurement model), run once
   (``uncompensated``: computed torque on the nominal model); its CSV has q_meas<j> and tau<j>.
3. Per seed, noise of 1 % of each joint's RMS torque added to tau, ``armgen.identify("ur5", log)`` (tau taken as
   held over each sample, as the sampled CSV's commanded torque is): the share of (base parameter, seed) pairs
   within 3 standard errors of the plant's value, how many of the base parameters with a relative standard error
   below 5 % are within 5 % of the plant's (and which are not), the held-out RMS error against the noise, and with
   ``payload="tool0"`` the physically consistent payload's mass.
4. The identified robot as the model of the UR5 study (``studies/ur5.toml``): E_p of the uncompensated loop against
   that with the nominal model, per joint.
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

import armgen
from armgen.derive.identification.regressor import robot_pi
from armgen.derive.mechanics.robot import load_robot

parser = argparse.ArgumentParser()
parser.add_argument("--seeds", type=int, default=10)
args = parser.parse_args()
work = Path(tempfile.mkdtemp(prefix="identify_ur5_"))

ex = armgen.excite("ur5", max_acceleration=5.0, out=work / "excitation.toml")
print(ex.summary())
study = armgen.load_study(work / "excitation.toml").replace({
    "plant": "ur5_payload", "model": "ur5", "schemes": ["uncompensated"],
    "sampling": {"sample_time": 0.001, "encoder_counts": 65536, "velocity": "difference"}})
run = study.simulate("uncompensated", sample_time=0.001)
log = run.to_pandas(flat=True)
print(f"logged {len(log)} samples ({log['t'].iloc[-1]:.1f} s) with q_meas from the 16-bit encoder")

plant = load_robot("ur5_payload")
tau = log[[f"tau{j}" for j in range(1, 7)]].to_numpy()
noise = 0.01 * np.sqrt(np.mean(tau ** 2, axis=0))
inside, rms_ratio, masses = [], [], []
precise_total = precise_within = 0
for seed in range(args.seeds):
    noisy = log.copy()
    noisy[[f"tau{j}" for j in range(1, 7)]] = tau + np.random.default_rng(seed).normal(size=tau.shape) * noise
    res = armgen.identify("ur5", noisy, consistent=(seed == 0),
                          out=work / "ur5_identified.toml" if seed == 0 else None)
    truth = res.base.beta(robot_pi(plant))
    inside.append(np.abs(res.beta - truth) <= 3 * res.se)
    precise = res.se < 0.05 * np.abs(res.beta)             # a relative standard error below 5 %
    precise_total += int(precise.sum())
    close = np.abs(res.beta - truth) <= 0.05 * np.abs(truth)
    precise_within += int(close[precise].sum())
    for k in np.flatnonzero(precise & ~close):
        print(f"seed {seed}: base parameter {k + 1} ({res.base.combination(k)}) is off by "
              f"{(res.beta[k] - truth[k]) / truth[k]:.2%} at a relative standard error of {res.relative_se[k]:.2%} "
              f"({(res.beta[k] - truth[k]) / res.se[k]:.2f} standard errors)")
    rms_ratio.append(res.validation["rms"] / noise)
    masses.append(armgen.identify("ur5", noisy, payload="tool0").pi[0])
inside = np.array(inside)
print(f"(base parameter, seed) pairs within 3 standard errors of the plant's: {inside.mean():.1%} of {inside.size}")
print(f"base parameters with a relative standard error below 5 %: {precise_total}, within 5 % of the plant's: "
      f"{precise_within}")
print(f"held-out RMS torque error / noise, worst joint and seed: {np.max(rms_ratio):.2f}")
print(f"payload mass on tool0: {np.min(masses):.3f} .. {np.max(masses):.3f} kg (plant: 3 kg)")

ur5 = armgen.load_study("ur5")
nominal = ur5.simulate("uncompensated")
identified = ur5.replace({"model": str(work / "ur5_identified.toml")}).simulate("uncompensated")
ratio = np.array(nominal.metrics.Ep) / np.array(identified.metrics.Ep)
print("uncompensated E_p, nominal model / identified model, per joint: " + ", ".join(f"{r:.1f}x" for r in ratio))
print(f"files in {work}")

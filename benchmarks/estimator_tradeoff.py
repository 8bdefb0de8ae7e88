"""Why a linear estimator cannot give the paper's arm both a quiet and a prompt ŝ through a 16-bit encoder at 1 kHz
(issue 28; docs/paper_reproduction.md, "With the law reading the observer's position too").

The law drives ŝ = P21 (q_d − q̂) + P22 (dq_d − dq̂) to zero with a slope K, so the torque carries K times the
sample-to-sample noise of ŝ that the encoder's count puts in it, and the plant's error carries ŝ's lag behind a step
of the acceleration the model misses (joint 2 of two_link_paper: 80 N m Coulomb friction reversing, about 960
rad/s²). Per joint, on the estimator's error dynamics alone (its constant-acceleration model F over H, reading
c = [1, 0, 0]):

- noise: the count's error, uniform in ±Δ/2 (Δ = 2π/65536 rad, variance Δ²/12), as the reading; the standard
  deviation of ŝ's sample-to-sample change;
- lag: d̂ 960 rad/s² off at t = 0, no noise; the largest |ŝ error| after it;

for the observer's triple pole (armgen.derive.control.estimators.observer_gains) at several bandwidths, the
steady-state Kalman gain from R = Δ²/12 and a random-walk d of intensity q_d, and poles split per state. The
product of the two is the figure of merit: a bandwidth moves along it, a gain that lowers it would help.

Usage: python benchmarks/estimator_tradeoff.py
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import scipy.linalg as sl

from armgen.derive.control.estimators import observer_gains

H = 1e-3                      # s
DELTA = 2 * math.pi / 65536   # rad, one count
P21, P22 = 17.5, 0.367        # row 2 of paper_1khz's P (s = B^T P x)
STEP = 960.0                  # rad/s², twice 80 N m times (D^-1)_22 ≈ 6
F = np.array([[1.0, H, 0.5 * H * H], [0.0, 1.0, H], [0.0, 0.0, 1.0]])
C = np.array([1.0, 0.0, 0.0])


def noise_and_lag(gain, samples: int = 100_000, seed: int = 1) -> tuple[float, float]:
    """(std of ŝ's change per sample from the count, peak |ŝ error| after the acceleration step) of the corrected
    estimate x̂ = x⁻ + l (y − c x⁻)."""
    gain = np.asarray(gain, dtype=float)
    n = np.random.default_rng(seed).uniform(-DELTA / 2, DELTA / 2, samples)
    e, s = np.zeros(3), np.empty(samples)
    for k in range(samples):
        post = e + gain * (n[k] - C @ e)
        s[k] = P21 * post[0] + P22 * post[1]
        e = F @ post
    e, peak = np.array([0.0, 0.0, -STEP]), 0.0
    for _ in range(3000):
        post = e - gain * (C @ e)
        peak = max(peak, abs(P21 * post[0] + P22 * post[1]))
        e = F @ post
    return float(np.diff(s).std()), peak


def placed(frequencies) -> np.ndarray:
    """The gain that puts F(I − l c)'s eigenvalues at exp(−2π f H) for the three ``frequencies`` (Hz)."""
    def charpoly(gain):
        return np.poly(F @ (np.eye(3) - np.outer(gain, C)))[1:]
    base = charpoly(np.zeros(3))
    A = np.column_stack([charpoly(np.eye(3)[i]) - base for i in range(3)])
    return np.linalg.solve(A, np.real(np.poly([math.exp(-2 * math.pi * f * H) for f in frequencies]))[1:] - base)


def kalman(q_d: float) -> np.ndarray:
    """The steady-state Kalman gain of the constant-acceleration model, d a random walk of intensity ``q_d``."""
    R = DELTA**2 / 12
    P = sl.solve_discrete_are(F.T, C[:, None], np.diag([0.0, 0.0, q_d * H]), np.array([[R]]))
    return P @ C / (C @ P @ C + R)


def main() -> None:
    rows = []
    for f in (5, 10, 15, 20, 30, 50):
        g = observer_gains(f, H)
        rows.append((f"triple pole {f} Hz", [g["l1"], g["l2"], g["l3"]]))
    for q_d in (1e2, 1e4, 1e6):
        rows.append((f"Kalman q_d {q_d:g}", kalman(q_d)))
    for fs in ((15, 15, 45), (10, 20, 40), (5, 15, 60), (30, 30, 10), (8, 8, 100), (20, 20, 5)):
        rows.append((f"poles {fs} Hz", placed(fs)))
    print(f"{'estimator':26s} {'l1':>7s} {'std dŝ':>9s} {'peak ŝ err':>10s} {'product':>9s}")
    for name, gain in rows:
        ds, peak = noise_and_lag(gain)
        print(f"{name:26s} {gain[0]:7.3f} {ds:9.2e} {peak:10.3f} {ds * peak:9.2e}")


if __name__ == "__main__":
    argparse.ArgumentParser(description="The noise and lag of the velocity estimators' s-hat through a 16-bit "
                            "encoder at 1 kHz (issue 28): prints one row per estimator gain").parse_args()
    main()

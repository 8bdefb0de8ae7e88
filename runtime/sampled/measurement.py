"""What a sampled controller measures: the study's measurement model (``[sampling]``, off by default).

A board does not read the plant's q and dq. At every sample t_k the model gives the controller

- q_meas = Δ·⌊q/Δ + ½⌋, Δ = 2π/``encoder_counts`` rad (the nearest encoder count; q itself without an encoder),
- dq_meas = (q_meas,k − q_meas,k−1)/H with ``velocity = "difference"`` (the backward difference of the measured
  q; at k = 0 the previous reading is q_meas,0, so dq_meas,0 = 0), or dq + w_k with ``velocity = "measured"``, w_k
  Gaussian of standard deviation ``velocity_noise`` rad/s (0 without it), drawn for the whole run from NumPy's
  ``default_rng(noise_seed)``: the same seed gives the same run, bit for bit,
- and with ``computation_delay`` the torque τ_k computed at t_k is applied from t_{k+1}, one sample late
  (over the first sample, [t_0, t_1), nothing has been computed yet: zero torque).

The loop (:mod:`armgen.runtime.sampled.loop`) keeps the model's memory [q_meas,k−1; τ_{k−1}] after Θ̂ in its state;
the metrics read the plant's true state (e = q_d − q).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from armgen.derive.study import Sampling


def step_size(sensor: Sampling) -> float | None:
    """The encoder's quantisation step Δ = 2π/counts (rad), None without an encoder."""
    return None if sensor.encoder_counts is None else 2.0 * math.pi / sensor.encoder_counts


def quantise(sensor: Sampling | None, q):
    """q as the encoder reads it: Δ·⌊q/Δ + ½⌋ (MX, or NumPy arrays: the same IEEE operations), q itself without
    an encoder or model."""
    delta = None if sensor is None else step_size(sensor)
    if delta is None:
        return q
    floor = ca.floor if isinstance(q, (ca.MX, ca.SX)) else np.floor
    return floor(q / delta + 0.5) * delta


def initial_memory(sensor: Sampling | None, q0: np.ndarray) -> np.ndarray:
    """The model's memory at t_0: [the 'previous' reading q_meas,0 (so that dq_meas,0 = 0); τ_{−1} = 0]; empty
    without a model."""
    if sensor is None:
        return np.zeros(0)
    q0 = np.asarray(q0, dtype=float)
    return np.concatenate([quantise(sensor, q0), np.zeros(q0.size)])


def read(sensor: Sampling | None, q, dq, memory, w, h):
    """(q_meas, dq_meas) at a sample (MX): from the plant's q, dq, the memory, the sample's noise w (rad/s) and
    the sample time h (s). Without a model: (q, dq)."""
    if sensor is None:
        return q, dq
    n = q.numel()
    q_meas = quantise(sensor, q)
    if sensor.velocity == "difference":
        return q_meas, (q_meas - memory[:n]) / h
    return q_meas, (dq + w if sensor.velocity_noise is not None else dq)


def applied_torque(sensor: Sampling | None, tau, memory):
    """The torque held over [t_k, t_{k+1}): τ_k, or τ_{k−1} (from the memory) with the computation delay."""
    if sensor is None or not sensor.computation_delay:
        return tau
    n = tau.numel()
    return memory[n:2 * n]


def next_memory(sensor: Sampling, q_meas, tau):
    """The memory after a sample: [q_meas,k; τ_k]."""
    return ca.vertcat(q_meas, tau)


def velocity_noise(sensor: Sampling | None, samples: int, n: int) -> np.ndarray:
    """Every sample's velocity noise w_k (n × samples, rad/s): seeded Gaussian, zeros without noise."""
    if sensor is None or sensor.velocity_noise is None:
        return np.zeros((n, samples))
    rng = np.random.default_rng(sensor.noise_seed)
    return np.ascontiguousarray(sensor.velocity_noise * rng.standard_normal((samples, n)).T)

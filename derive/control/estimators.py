"""Velocity estimators of a sampled controller: the joint velocity the law uses, estimated from the encoder's q.

A board reads q_meas,k (the encoder) every H seconds and no velocity. With ``[sampling] velocity_estimator`` the
controller's dq is an estimate dq̂_k computed, inside the controller, from q_meas alone; its memory z (per joint,
joint-major: joint j's entries at [j·Z, (j+1)·Z), Z = :func:`state_size`) lives in the controller's state (the
sampled loop's ``estimator`` block, the exported C's ``est`` array). Per joint:

- ``butterworth``: the backward difference v_k = (q_k − q_{k−1})/H through a second-order Butterworth low-pass of
  cut-off f_c Hz (``velocity_cutoff``), discretised by the bilinear transform with the cut-off pre-warped
  (K = tan(π f_c H)): dq̂_k = b0 v_k + s1, s1 ← b1 v_k − a1 dq̂_k + s2, s2 ← b2 v_k − a2 dq̂_k (transposed direct
  form II), b0 = K²/N, b1 = 2 b0, b2 = b0, a1 = 2(K² − 1)/N, a2 = (1 − √2 K + K²)/N, N = 1 + √2 K + K².
  Memory z = [q_{k−1}, s1, s2]; DC gain 1 (a constant velocity passes unchanged).
- ``alpha_beta``: the α–β tracking filter of a constant-velocity joint model: predict q⁻ = q̂ + H v̂, innovation
  r = q_meas − q⁻, then q̂ ← q⁻ + α r and v̂ ← v̂ + (β/H) r; dq̂_k = v̂ after the correction. Memory z = [q̂, v̂].
  Stable for 0 < α < 2, 0 < β < 4 − 2α (``estimator_alpha``, ``estimator_beta``).

The memory starts at :func:`initial_state` of the first reading (q_{−1} = q_meas,0 and s1 = s2 = 0: dq̂_0 = 0;
q̂ = q_meas,0, v̂ = 0). :func:`update` and :func:`initial_state` are the only definition of each estimator: the
sampled loop's CasADi law calls them on MX, the export emits its C from their SX (:func:`estimator_functions`).
"""

from __future__ import annotations

import math

import casadi as ca

from armgen.derive.errors import InputError

#: the estimators of ``[sampling] velocity_estimator`` ("none": the law uses the measured dq)
ESTIMATORS = ("none", "butterworth", "alpha_beta")
_STATE = {"butterworth": 3, "alpha_beta": 2}


def active(sampling) -> bool:
    """Whether the study's ``[sampling]`` (:class:`armgen.derive.study.Sampling`) estimates the velocity."""
    return sampling is not None and getattr(sampling, "velocity_estimator", "none") != "none"


def state_size(sampling) -> int:
    """Entries of the estimator's memory per joint (0 without an estimator)."""
    return _STATE[sampling.velocity_estimator] if active(sampling) else 0


def estimator_problem(sampling, h: float) -> str | None:
    """(field, message) of a setting the estimator cannot run with at the sample time ``h`` (s), or None: a
    cut-off at or above the Nyquist frequency 1/(2h)."""
    if active(sampling) and sampling.velocity_estimator == "butterworth":
        nyquist = 0.5 / h
        if not sampling.velocity_cutoff < nyquist:
            return ("sampling.velocity_cutoff", f"must be below the Nyquist frequency 1/(2H) = {nyquist:g} Hz at "
                    f"H = {h:g} s (got {sampling.velocity_cutoff:g} Hz)")
    return None


def check_estimator(sampling, h: float) -> None:
    """Raise :class:`InputError` naming the field for :func:`estimator_problem`."""
    problem = estimator_problem(sampling, h)
    if problem is not None:
        raise InputError(problem[1], field=problem[0])


def coefficients(sampling, h: float) -> dict[str, float]:
    """The estimator's constants at the sample time ``h`` (s): butterworth (b0, b1, b2, a1, a2), alpha_beta
    (alpha, beta_h = β/H), plus h."""
    check_estimator(sampling, h)
    if sampling.velocity_estimator == "butterworth":
        K = math.tan(math.pi * sampling.velocity_cutoff * h)
        N = 1.0 + math.sqrt(2.0) * K + K * K
        b0 = K * K / N
        return {"h": h, "b0": b0, "b1": 2.0 * b0, "b2": b0, "a1": 2.0 * (K * K - 1.0) / N,
                "a2": (1.0 - math.sqrt(2.0) * K + K * K) / N}
    return {"h": h, "alpha": float(sampling.estimator_alpha), "beta_h": float(sampling.estimator_beta) / h}


def initial_state(sampling, q_meas):
    """The memory z at the first reading q_meas (CasADi SX/MX column of n joints; joint-major)."""
    n = q_meas.numel()
    zero = ca.DM.zeros(1, 1)
    rows = []
    for j in range(n):
        rows += [q_meas[j], zero, zero] if sampling.velocity_estimator == "butterworth" else [q_meas[j], zero]
    return ca.vertcat(*rows)


def update(sampling, c: dict[str, float], q_meas, z):
    """(dq̂_k, z_{k+1}) from the reading q_meas,k and the memory z_k (CasADi SX/MX; ``c``: :func:`coefficients`)."""
    n = q_meas.numel()
    Z = state_size(sampling)
    dq, nxt = [], []
    for j in range(n):
        zj = z[j * Z:(j + 1) * Z]
        if sampling.velocity_estimator == "butterworth":
            v = (q_meas[j] - zj[0]) / c["h"]
            y = c["b0"] * v + zj[1]
            s1 = c["b1"] * v - c["a1"] * y + zj[2]
            s2 = c["b2"] * v - c["a2"] * y
            dq.append(y)
            nxt += [q_meas[j], s1, s2]
        else:
            q_pred = zj[0] + c["h"] * zj[1]
            r = q_meas[j] - q_pred
            v = zj[1] + c["beta_h"] * r
            dq.append(v)
            nxt += [q_pred + c["alpha"] * r, v]
    return ca.vertcat(*dq), ca.vertcat(*nxt)


def estimator_functions(sampling, h: float, n: int, kind=ca.SX) -> tuple[ca.Function, ca.Function]:
    """(``est_init(q) → z``, ``est(q, z) → (dq_hat, z_next)``) of the study's estimator at ``h`` (s), constants
    substituted: the C the export emits and the function the CasADi law calls."""
    c = coefficients(sampling, h)
    q, z = kind.sym("q", n), kind.sym("z", n * state_size(sampling))
    init = ca.Function("est_init", [q], [ca.densify(initial_state(sampling, q))], ["q"], ["z"])
    dq, z_next = update(sampling, c, q, z)
    est = ca.Function("est", [q, z], [ca.densify(dq), ca.densify(z_next)], ["q", "z"], ["dq_hat", "z_next"])
    return init, est

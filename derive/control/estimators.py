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
- ``observer``: an extended-state observer on the controller's nominal model, driven by the torque the law
  applies. Per joint the state is (q̂, v̂, d̂), d̂ the acceleration the model misses (friction, the disturbance,
  parameter errors). At a reading the prediction (q⁻, v⁻, d⁻) is corrected, r = q_meas − q⁻: q̂ = q⁻ + l1 r,
  v̂ = v⁻ + l2 r, d̂ = d⁻ + l3 r, and dq̂_k = v̂. Once the law has computed τ_k, :func:`record` predicts the next
  sample under the torque applied over [t_k, t_{k+1}) (τ_k, or τ_{k−1} with ``computation_delay``):
  a = D̂(q̂)⁻¹(τ − Ĉ(q̂, v̂) v̂ − Ĝ(q̂) − F̂(v̂)) (all joints; the model's own friction F̂), then per joint
  q⁻ = q̂ + H v̂ + H²/2 (a + d̂), v⁻ = v̂ + H (a + d̂), d⁻ = d̂. The gains (l1, l2, l3) place the three poles of the
  error's dynamics e⁻_{k+1} = F(I − l c) e⁻_k at z = exp(−2π f_o H), f_o = ``observer_bandwidth`` Hz (below the
  Nyquist frequency). Memory z = [q⁻, v⁻, d⁻] per joint, and τ_{k−1} with the delay.

The position the law reads, q_k, is the encoder's q_meas,k; with ``[sampling] position_estimate`` (an estimator
with a position state, :data:`POSITION_ESTIMATORS`) it is the corrected estimate q̂_k instead (the α–β filter's
q̂, the observer's q̂ = q⁻ + l1 r), wherever the law reads q: the error e = q_d − q̂, FBC's fuzzy inputs, the
computed torque D̂(q̂), Ĉ(q̂, dq̂), Ĝ(q̂). :func:`update` returns it beside dq̂_k.

The memory starts at :func:`initial_state` of the first reading (q_{−1} = q_meas,0 and s1 = s2 = 0: dq̂_0 = 0;
q̂ = q_meas,0, v̂ = 0; the observer's q⁻ = q_meas,0, v⁻ = d⁻ = 0 and τ_{−1} = 0). :func:`update`, :func:`record`
and :func:`initial_state` are the only definition of each estimator: the sampled loop's CasADi law calls them on
MX, the export emits its C from their SX (:func:`estimator_functions`, :func:`record_function`).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from armgen.derive.errors import InputError

#: the estimators of ``[sampling] velocity_estimator`` ("none": the law uses the measured dq)
ESTIMATORS = ("none", "butterworth", "alpha_beta", "observer")
#: the estimators with a position state q̂, which ``[sampling] position_estimate`` lets the law read
POSITION_ESTIMATORS = ("observer", "alpha_beta")
_STATE = {"butterworth": 3, "alpha_beta": 2, "observer": 3}


def active(sampling) -> bool:
    """Whether the study's ``[sampling]`` (:class:`armgen.derive.study.Sampling`) estimates the velocity."""
    return sampling is not None and getattr(sampling, "velocity_estimator", "none") != "none"


def state_size(sampling) -> int:
    """Entries of the estimator's memory per joint (0 without an estimator)."""
    if not active(sampling):
        return 0
    return _STATE[sampling.velocity_estimator] + int(uses_torque(sampling) and sampling.computation_delay)


def uses_torque(sampling) -> bool:
    """Whether the estimator reads the law's torque after each sample (:func:`record`): the observer."""
    return active(sampling) and sampling.velocity_estimator == "observer"


def estimator_problem(sampling, h: float) -> str | None:
    """(field, message) of a setting the estimator cannot run with at the sample time ``h`` (s), or None: a
    cut-off or an observer bandwidth at or above the Nyquist frequency 1/(2h)."""
    field = {"butterworth": "velocity_cutoff", "observer": "observer_bandwidth"}.get(
        sampling.velocity_estimator if active(sampling) else None)
    if field is not None:
        nyquist, value = 0.5 / h, getattr(sampling, field)
        if not value < nyquist:
            return (f"sampling.{field}", f"must be below the Nyquist frequency 1/(2H) = {nyquist:g} Hz at "
                    f"H = {h:g} s (got {value:g} Hz)")
    return None


def check_estimator(sampling, h: float) -> None:
    """Raise :class:`InputError` naming the field for :func:`estimator_problem`."""
    problem = estimator_problem(sampling, h)
    if problem is not None:
        raise InputError(problem[1], field=problem[0])


def coefficients(sampling, h: float) -> dict[str, float]:
    """The estimator's constants at the sample time ``h`` (s): butterworth (b0, b1, b2, a1, a2), alpha_beta
    (alpha, beta_h = β/H), observer (l1, l2, l3), plus h."""
    check_estimator(sampling, h)
    if sampling.velocity_estimator == "observer":
        return {"h": h, **observer_gains(sampling.observer_bandwidth, h)}
    if sampling.velocity_estimator == "butterworth":
        K = math.tan(math.pi * sampling.velocity_cutoff * h)
        N = 1.0 + math.sqrt(2.0) * K + K * K
        b0 = K * K / N
        return {"h": h, "b0": b0, "b1": 2.0 * b0, "b2": b0, "a1": 2.0 * (K * K - 1.0) / N,
                "a2": (1.0 - math.sqrt(2.0) * K + K * K) / N}
    return {"h": h, "alpha": float(sampling.estimator_alpha), "beta_h": float(sampling.estimator_beta) / h}


def observer_gains(bandwidth: float, h: float) -> dict[str, float]:
    """(l1, l2, l3) of the observer that put the three eigenvalues of F(I − l c) at exp(−2π ``bandwidth`` h)
    (F the constant-acceleration transition over ``h`` s, c = [1, 0, 0]). Solved on the states scaled to
    (q, h v, h² d), where F = [[1, 1, ½], [0, 1, 1], [0, 0, 1]] and the gains are (l1, h l2, h² l3):
    det(zI − F(I − l c)) is affine in l (a rank-one change of F), so its coefficients at l = 0 and at the three
    unit vectors give them exactly."""
    F = np.array([[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])

    def charpoly(gain):
        M = F @ (np.eye(3) - np.outer(gain, [1.0, 0.0, 0.0]))
        tr = np.trace(M)
        return np.array([-tr, 0.5 * (tr * tr - np.trace(M @ M)), -np.linalg.det(M)])

    p = math.exp(-2.0 * math.pi * bandwidth * h)
    target = np.array([-3.0 * p, 3.0 * p * p, -p ** 3])   # (z − p)³
    base = charpoly(np.zeros(3))
    A = np.column_stack([charpoly(np.eye(3)[i]) - base for i in range(3)])
    gain = np.linalg.solve(A, target - base)
    return {"l1": float(gain[0]), "l2": float(gain[1] / h), "l3": float(gain[2] / (h * h))}


def initial_state(sampling, q_meas):
    """The memory z at the first reading q_meas (CasADi SX/MX column of n joints; joint-major)."""
    n = q_meas.numel()
    zero = ca.DM.zeros(1, 1)
    rows = []
    for j in range(n):
        rows += [q_meas[j]] + [zero] * (state_size(sampling) - 1)
    return ca.vertcat(*rows)


def reads_position_estimate(sampling) -> bool:
    """Whether the law reads the estimator's q̂ in place of the encoder's q (``[sampling] position_estimate``)."""
    return active(sampling) and bool(getattr(sampling, "position_estimate", False))


def update(sampling, c: dict[str, float], q_meas, z):
    """(dq̂_k, z_{k+1}, q_k) from the reading q_meas,k and the memory z_k (CasADi SX/MX; ``c``:
    :func:`coefficients`): q_k the position the law reads, q_meas,k or, with ``position_estimate``, q̂_k."""
    n = q_meas.numel()
    Z = state_size(sampling)
    dq, nxt, pos = [], [], []
    for j in range(n):
        zj = z[j * Z:(j + 1) * Z]
        if sampling.velocity_estimator == "butterworth":
            v = (q_meas[j] - zj[0]) / c["h"]
            y = c["b0"] * v + zj[1]
            s1 = c["b1"] * v - c["a1"] * y + zj[2]
            s2 = c["b2"] * v - c["a2"] * y
            dq.append(y)
            pos.append(q_meas[j])
            nxt += [q_meas[j], s1, s2]
        elif sampling.velocity_estimator == "observer":
            r = q_meas[j] - zj[0]
            v = zj[1] + c["l2"] * r
            q_hat = zj[0] + c["l1"] * r
            dq.append(v)
            pos.append(q_hat)
            nxt += [q_hat, v, zj[2] + c["l3"] * r, *[zj[k] for k in range(3, Z)]]
        else:
            q_pred = zj[0] + c["h"] * zj[1]
            r = q_meas[j] - q_pred
            v = zj[1] + c["beta_h"] * r
            q_hat = q_pred + c["alpha"] * r
            dq.append(v)
            pos.append(q_hat)
            nxt += [q_hat, v]
    if not reads_position_estimate(sampling):
        pos = [q_meas[j] for j in range(n)]
    return ca.vertcat(*dq), ca.vertcat(*nxt), ca.vertcat(*pos)


def record(sampling, c: dict[str, float], fdyn, z, tau):
    """z_{k+1} from the corrected memory z (:func:`update`'s) and the law's torque τ_k (CasADi SX/MX): the
    observer's prediction over [t_k, t_{k+1}) (module docstring); ``fdyn(q, dq, tau)`` → ddq, the controller's
    nominal model (:func:`armgen.derive.mechanics.dynamics.plant_acceleration` of it). The other estimators
    read no torque: z unchanged."""
    if not uses_torque(sampling):
        return z
    n, Z, h = tau.numel(), state_size(sampling), c["h"]
    q_hat = ca.vertcat(*[z[j * Z] for j in range(n)])
    v_hat = ca.vertcat(*[z[j * Z + 1] for j in range(n)])
    applied = ca.vertcat(*[z[j * Z + 3] for j in range(n)]) if Z > 3 else tau
    a = fdyn(q_hat, v_hat, applied)
    nxt = []
    for j in range(n):
        acc = a[j] + z[j * Z + 2]
        nxt += [q_hat[j] + h * v_hat[j] + 0.5 * h * h * acc, v_hat[j] + h * acc, z[j * Z + 2]]
        if Z > 3:
            nxt.append(tau[j])
    return ca.vertcat(*nxt)


def record_function(sampling, h: float, model, kind=ca.SX) -> ca.Function | None:
    """``est_record(z, tau) → z_next`` of the study's estimator at ``h`` (s) on the controller's model robot
    ``model`` (its parameters substituted), None for an estimator that reads no torque."""
    if not uses_torque(sampling):
        return None
    from armgen.derive.mechanics.dynamics import plant_acceleration, robot_functions  # SymPy: only when used
    rf = robot_functions(model)
    pm = ca.DM(rf.p_value) if rf.params.names else ca.DM(0, 1)
    fd = plant_acceleration(model)
    n = model.n
    z, tau = kind.sym("z", n * state_size(sampling)), kind.sym("tau", n)
    out = record(sampling, coefficients(sampling, h), lambda q, dq, t: fd(q, dq, t, pm), z, tau)
    return ca.Function("est_record", [z, tau], [ca.densify(out)], ["z", "tau"], ["z_next"])


def estimator_functions(sampling, h: float, n: int, kind=ca.SX) -> tuple[ca.Function, ca.Function]:
    """(``est_init(q) → z``, ``est(q, z) → (dq_hat, z_next, q_hat)``) of the study's estimator at ``h`` (s),
    constants substituted: the C the export emits and the function the CasADi law calls; ``q_hat`` is the position
    the law reads (:func:`update`: q itself unless ``position_estimate``)."""
    c = coefficients(sampling, h)
    q, z = kind.sym("q", n), kind.sym("z", n * state_size(sampling))
    init = ca.Function("est_init", [q], [ca.densify(initial_state(sampling, q))], ["q"], ["z"])
    dq, z_next, q_law = update(sampling, c, q, z)
    est = ca.Function("est", [q, z], [ca.densify(dq), ca.densify(z_next), ca.densify(q_law)], ["q", "z"],
                      ["dq_hat", "z_next", "q_hat"])
    return init, est

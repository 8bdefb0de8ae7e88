"""The closed loop's parameter vector at a sweep point.

One closed loop serves a whole sweep: every varied quantity is an entry of the closed loop's
parameter vector ``p`` (:mod:`armgen.derive.control.closed_loop`). Design constants are applied by solving
eq. 21 again (:func:`armgen.derive.control.hinf.solve_riccati`) and writing the ``Kp``, ``Kv``, ``Rinv``, ``P``,
``epsilon_tanh``, ``lambda`` and ``L`` blocks; plant uncertainty scales the ``plant.link<i>.<field>``
entries and ``disturbance_scale``.
"""

from __future__ import annotations

import numpy as np

from armgen.derive.control import registry
from armgen.derive.study import SAFEGUARDS, Study, error_dynamics

from armgen.runtime.sweep.axes import SENSING_AXES, plant_blocks


def sensing_changes(values: dict) -> dict:
    """The ``[sampling]`` fields a point's measurement axes (:data:`armgen.runtime.sweep.axes.SENSING_AXES`) set:
    ``encoder_counts`` (counts per revolution; None for the axis value 0: exact q, no encoder),
    ``computation_delay`` (bool; the axis holds 1.0 / 0.0), ``velocity_cutoff`` (Hz); empty when it has none."""
    changes = {k: values[k] for k in SENSING_AXES if k in values}
    if "encoder_counts" in changes:
        changes["encoder_counts"] = float(changes["encoder_counts"]) or None
    if "computation_delay" in changes:
        changes["computation_delay"] = bool(changes["computation_delay"])
    if "velocity_cutoff" in changes:
        changes["velocity_cutoff"] = float(changes["velocity_cutoff"])
    return changes


def point_study(study: Study, values: dict) -> Study:
    """The study with the point's measurement axes set in its ``[sampling]`` (:func:`sensing_changes`); the study
    itself when the point has none."""
    from dataclasses import replace
    changes = sensing_changes(values)
    return replace(study, sampling=replace(study.sampling, **changes)) if changes else study


def sensing_key(values: dict) -> tuple:
    """The point's measurement axes as a hashable key (one sampled loop per distinct key)."""
    return tuple((k, float(values[k])) for k in SENSING_AXES if k in values)


def design_of(study: Study, values: dict) -> dict:
    """The design constants at a point: Q (2n x 2n), R (n x n), epsilon, epsilon_tanh, lam, L (per rule),
    Kp, Kv (per joint), theta0 (Θ̂(0), per rule), and the sampled law's safeguards theta_max, rate_limit (None: off;
    an axis value inf is off too); unswept ones are the study's. Q: ``Q`` (value·I), then ``Q_e`` / ``Q_de`` (the
    diagonal entries weighting e / de, every joint), then ``Q_scale`` (a factor)."""
    n = study.n
    Q = study.Q.copy()
    if "Q" in values:
        Q = np.eye(2 * n) * values["Q"]
    if "Q_e" in values:
        Q[range(n), range(n)] = values["Q_e"]
    if "Q_de" in values:
        Q[range(n, 2 * n), range(n, 2 * n)] = values["Q_de"]
    if "Q_scale" in values:
        Q = Q * values["Q_scale"]
    R = np.eye(n) * values["R"] if "R" in values else study.R.copy()
    eps = values.get("epsilon", study.epsilon)
    if "epsilon_tanh" in values:
        eps_t = values["epsilon_tanh"]
    elif study.epsilon_tanh == study.epsilon:
        eps_t = eps
    else:
        eps_t = study.epsilon_tanh
    return {"Q": Q, "R": R, "epsilon": float(eps), "epsilon_tanh": float(eps_t),
            "lam": float(values.get("lambda", study.lam)),
            "L": np.full(study.fuzzy.rules, values["L"]) if "L" in values else study.L.copy(),
            "Kp": np.full(n, values["Kp"]) if "Kp" in values else study.Kp.copy(),
            "Kv": np.full(n, values["Kv"]) if "Kv" in values else study.Kv.copy(),
            "theta0": np.full(study.fuzzy.rules, values["theta0"]) if "theta0" in values else study.theta0.copy(),
            **{k: (None if values[k] == np.inf else float(values[k])) if k in values else getattr(study, k)
               for k in SAFEGUARDS}}


def point_initial_state(study: Study, loop, values: dict) -> np.ndarray | None:
    """The loop's initial state at a point with a ``theta0`` axis (Θ̂(0) = value, every rule), else None (the
    loop's own): the ``theta`` block of the loop's state layout (continuous or sampled)."""
    if "theta0" not in values or not loop.n_theta:
        return None
    x0 = np.array(loop.x0, dtype=float)
    x0[loop.state.slice("theta")] = values["theta0"]
    return x0


def point_parameters(study: Study, cl, values: dict) -> np.ndarray:
    """The closed loop's ``p`` at a point: the study's values with the point's axes applied.

    Raises :class:`InputError` when eq. 21 has no admissible solution for the point's design.
    """
    from armgen.derive.control.hinf import solve_riccati
    lay, p, n = cl.layout, cl.p_value.copy(), study.n
    blocks = {b for b, _ in lay.blocks}
    for k, v in values.items():
        if k.startswith("plant."):
            for b in plant_blocks(k, n):
                if b in blocks:
                    p[lay.slice(b)] *= v
        elif k == "smoothing":
            for i in range(1, n + 1):
                if f"plant.link{i}.smoothing" in blocks:
                    p[lay.slice(f"plant.link{i}.smoothing")] = v
        elif k == "disturbance":
            p[lay.slice("disturbance_scale")] *= v
    d = design_of(study, values)
    p[lay.slice("Kp")], p[lay.slice("Kv")] = d["Kp"], d["Kv"]
    if registry.controller(cl.controller).compensated:
        A, B = error_dynamics(d["Kp"], d["Kv"])
        P = solve_riccati(A, B, d["Q"], d["R"], d["epsilon"], exact=False)  # a point's P reaches no file
        p[lay.slice("Rinv")] = 1.0 / np.diag(d["R"])
        p[lay.slice("P")] = P.ravel()
        p[lay.slice("epsilon_tanh")] = d["epsilon_tanh"]
        p[lay.slice("lambda")] = d["lam"]
        p[lay.slice("L")] = d["L"]
    return p

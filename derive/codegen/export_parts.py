"""The parts of an exported controller (:mod:`armgen.derive.codegen.export`): SX Functions of the law with the study's
numbers substituted — ``pre`` (‖s‖ and the per-input memberships), ``post`` (τ from the inputs and ρ), the example's
plant — built from the controller's record (:mod:`armgen.derive.control.registry`), and the constants of the rule
kernel: the zero-order-hold coefficients of the adaptation, the "ladder" memberships of equally spaced labels. The
templates' C kernel over the Kronecker structure is rendered from them by :mod:`armgen.derive.codegen.export`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from armgen.derive import exactmath
from armgen.derive.codegen.cemit import c_literal
from armgen.derive.control import registry
from armgen.derive.control.controllers import (CONTROLLERS, controller_layout, controller_values, fuzzy_input_index,
                                               model_friction)
from armgen.derive.errors import InputError, shown
from armgen.derive.mechanics.dynamics import plant_acceleration, robot_functions
from armgen.derive.study import Study


def adaptation_coefficients(lam: float, h: float) -> tuple[float, float]:
    """(e^{−λh}, φ) of the zero-order-hold discretisation; φ = (1 − e^{−λh})/λ, or h when λ = 0."""
    decay = exactmath.exp(-lam * h)
    phi = h if lam == 0.0 else -exactmath.expm1(-lam * h) / lam
    return decay, phi


def sx_memberships(z_i, centres, sigma):
    """Normalised memberships of one SX input (the formula of :func:`armgen.derive.control.fuzzy.input_memberships`:
    Gaussian labels, largest exponent subtracted before exp, divided by the sum)."""
    c = ca.DM(list(centres))
    a = -((z_i - c) ** 2) / (2.0 * sigma**2)
    w = ca.exp(a - ca.mmax(a))
    return w / ca.sum1(w)


@dataclass
class ExportParts:
    """SX Functions of one controller (numbers baked in) and the constants of the fuzzy kernel."""

    study: Study
    controller: str
    pre: ca.Function | None          # (q, dq, q_d, dq_d, ddq_d) -> (snorm, mu): ‖s‖ and memberships
    post: ca.Function                # (q, dq, q_d, dq_d, ddq_d[, rho]) -> tau
    plant: ca.Function               # (q, dq, tau) -> ddq, the plant's forward dynamics (friction, no d(t))
    n: int
    snorm: ca.Function | None = None  # (q, dq, q_d, dq_d, ddq_d) -> snorm only (for the ladder memberships)
    z_names: list[str] = field(default_factory=list)  # fuzzy inputs as C array entries, e.g. "q_d[0]"
    n_inputs: int = 0
    n_labels: int = 0
    n_outer: int = 1
    n_inner: int = 1
    L: np.ndarray = field(default_factory=lambda: np.zeros(0))
    theta0: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lam: float = 0.0

    @property
    def n_theta(self) -> int:
        """Number of rules (length of Θ̂); 0 for ctc."""
        return self.n_outer * self.n_inner if self.pre is not None else 0


def build_parts(study: Study, controller: str) -> ExportParts:
    """SX expressions of the controller's non-fuzzy parts with the study's numbers substituted."""
    if controller not in CONTROLLERS:
        raise InputError(f"--controller must be one of {', '.join(CONTROLLERS)} (got {shown(controller)})")
    n = study.n
    model = robot_functions(study.model)
    lay = controller_layout(study, model)
    pc = controller_values(study, model, lay)  # solves eq. 21 for P (raises InputError naming ε, R, Q)
    get = lambda b: np.asarray(pc[lay.slice(b)], dtype=float)  # noqa: E731
    pm = ca.DM(model.p_value) if model.params.names else ca.DM(0, 1)
    q, dq, q_d, dq_d, ddq_d = (ca.SX.sym(nm, n) for nm in ("q", "dq", "q_d", "dq_d", "ddq_d"))
    e, de = q_d - q, dq_d - dq
    D = model["mass_p"](q, pm)
    H = ca.mtimes(model["coriolis_p"](q, dq, pm), dq) + model["gravity_p"](q, pm)
    if model_friction(lay, controller):   # the computed-torque term's F̂(dq), as the CasADi law's (controllers.py)
        H = H + model["friction_p"](dq, pm)
    v = ddq_d + ca.DM(get("Kv")) * de + ca.DM(get("Kp")) * e
    names = ["q", "dq", "q_d", "dq_d", "ddq_d"]
    args = [q, dq, q_d, dq_d, ddq_d]
    plant = plant_function(study)
    law = registry.controller(controller)
    if not law.compensated:
        tau = ca.densify(ca.mtimes(D, v) + H)
        post = ca.Function("post", args, [tau], names, ["tau"])
        return ExportParts(study, controller, None, post, plant, n)
    P = get("P").reshape(2 * n, 2 * n)
    s = ca.mtimes(ca.DM(P[n:, :]), ca.vertcat(e, de))
    if not law.adaptive:
        u = law.compensation(s, None, ca.DM(get("Rinv")), None)
        tau = ca.densify(ca.mtimes(D, v + u) + H)
        post = ca.Function("post", args, [tau], names, ["tau"])
        return ExportParts(study, controller, None, post, plant, n)
    src = law.fuzzy_source(q, dq, q_d, dq_d)
    zs = [src[k][j] for k, j in fuzzy_input_index(study)]
    fz = study.fuzzy
    mu = ca.vertcat(*[sx_memberships(z, fz.centres, fz.sigma) for z in zs])
    pre = ca.Function("pre", args, [ca.densify(ca.norm_2(s)), ca.densify(mu)], names, ["snorm", "mu"])
    snorm = ca.Function("pre", args, [ca.densify(ca.norm_2(s))], names, ["snorm"])
    z_names = [f"{'q' if k == 'q' else 'dq'}{'_d' if law.fuzzy == 'desired' else ''}[{j}]"
               for k, j in fuzzy_input_index(study)]
    rho = ca.SX.sym("rho")
    u = law.compensation(s, rho, ca.DM(get("Rinv")), float(get("epsilon_tanh")[0]))
    tau = ca.densify(ca.mtimes(D, v + u) + H)
    post = ca.Function("post", args + [rho], [tau], names + ["rho"], ["tau"])
    d, K = len(zs), len(fz.centres)
    d_outer = d // 2
    return ExportParts(study, controller, pre, post, plant, n, snorm, z_names, d, K, K**d_outer,
                       K ** (d - d_outer), get("L"), np.asarray(study.theta0, dtype=float), float(get("lambda")[0]))


def plant_function(study: Study) -> ca.Function:
    """ddq = D⁻¹(τ − C dq − G − F(dq)) of the study's plant as SX, its parameters substituted
    (:func:`armgen.derive.mechanics.dynamics.plant_acceleration`)."""
    rf = robot_functions(study.plant)
    n = study.n
    p = ca.DM(rf.p_value) if rf.params.names else ca.DM(0, 1)
    q, dq, tau = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("tau", n)
    ddq = plant_acceleration(study.plant)(q, dq, tau, p)
    return ca.Function("plant_fdyn", [q, dq, tau], [ca.densify(ddq)], ["q", "dq", "tau"], ["ddq"])


def ladder_constants(parts: ExportParts, precision: str) -> dict | None:
    """Constants of the exported memberships of one input when the labels are equally spaced (else None).

    With centres c_k = c_0 + kΔ, the nearest centre c_m of z has the largest exponent, so (log-sum-exp
    shift by it) w_m = 1, and neighbouring weights have the ratio
        w_{m+j} / w_{m+j−1} = exp(Δ(z − (c_{m+j−1} + c_{m+j})/2)/σ²) = up · G^{j−1},
        up = exp(A d − B), d = z − c_m, A = Δ/σ², B = Δ²/(2σ²), G = exp(−Δ²/σ²),
    and the same downwards with dn = exp(−A d − B). Every factor is ≤ 1 (c_m is the nearest centre),
    so the products only underflow (to 0, as the log-sum-exp form), never overflow: 2 exp per input
    instead of one per label, and no max search. mu = w / Σ w as before.
    """
    if parts.pre is None:
        return None
    c = np.asarray(parts.study.fuzzy.centres, dtype=float)
    K = len(c)
    if K < 2:
        return None
    delta = (c[-1] - c[0]) / (K - 1)
    if not (delta > 0 and np.all(np.abs(c - (c[0] + delta * np.arange(K))) <= 1e-12 * delta)):
        return None
    s2 = float(parts.study.fuzzy.sigma) ** 2
    tiny = 1.2e-38 if precision == "float" else 0.0  # a float literal below FLT_MIN is written as 0

    def lit(x: float) -> str:
        return c_literal(0.0 if abs(x) < tiny else x, precision)

    try:
        return dict(c0=lit(c[0]), inv_delta=lit(1.0 / delta), A=lit(delta / s2), B=lit(delta**2 / (2 * s2)),
                    mid_hi=lit(K - 1.5), half=lit(0.5), centres=[lit(x) for x in c],
                    gpow=[lit(exactmath.exp(-j * delta**2 / s2)) for j in range(K - 1)],
                    # u, d, two exp arguments and calls, 3 per further label, 1/sum, K scalings
                    flops=9 + 3 * (K - 1) + 1 + K)
    except ValueError:  # a constant outside the float range: keep the general form
        return None

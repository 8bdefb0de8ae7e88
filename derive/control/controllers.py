"""The controllers as CasADi expressions on the derived dynamics of the controller's model (docs/conventions.md §4).

    τ = D̂(q) (ddq_d + Kv de + Kp e + u) + Ĉ(q, dq) dq + Ĝ(q) + F̂(dq),   e = q_d − q,  x = [e; de]
    s = Bᵀ P x,   u = u_h + u_f
    u_h = R⁻¹ s                                   (nonlinear H∞ term, P from eq. 21)
    u_f = ρ tanh(ρ s / ε),  ρ = Θ̂ᵀ ξ(z)           (adaptive fuzzy term)
    dΘ̂/dt = −λ Θ̂ + L ξ(z) ‖s‖₂                   (adaptation law, eq. 20)

Sign erratum (stated once, here): the closed loop is dx/dt = A x + B(ψ + δ − u). The paper prints
τh = −R⁻¹BᵀPx and τf = −ρ tanh(·), but its own proof (eqs. 24 and 28) needs +R⁻¹BᵀPx and +ρ tanh(·);
with the printed signs both terms push the error up. We use the signs of the proof.

Controllers (:mod:`armgen.derive.control.registry`, which holds each one's parts): ``ctc`` (u = 0: nominal and
uncompensated), ``hinf`` (u = u_h), ``fuzzy`` (u = u_f, z = (q, dq)), ``fbc`` (u = u_h + u_f, z = (q, dq)),
``ffc`` (u = u_h + u_f, z = (q_d, dq_d)). The fuzzy inputs z are the study's ``fuzzy.inputs`` (names q<j>, dq<j>),
read from the actual state (fuzzy, fbc) or from the desired trajectory (ffc).

Controller parameter vector ``pc`` (layout :func:`controller_layout`): the model robot's link
parameters (``model.<name>``), ``Kp``, ``Kv``, ``Rinv`` (diagonal of R⁻¹), ``P`` (2n x 2n, row-major),
``epsilon_tanh``, ``lambda``, ``L`` (one gain per rule).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from armgen.derive.mechanics.dynamics import RobotFunctions
from armgen.derive.mechanics.kernels import Kernels, robot_kernels
from armgen.derive.control import registry
from armgen.derive.control.fuzzy import basis
from armgen.derive.control.hinf import solve_riccati
from armgen.derive.codegen.layout import Layout
from armgen.derive.study import CONTROLLERS, Study  # noqa: F401 - CONTROLLERS: defined with the schemes



def controller_of(scheme: str) -> str:
    """The name of the controller a scheme uses (:mod:`armgen.derive.control.registry`)."""
    return registry.scheme(scheme).controller


def controller_layout(study: Study, model: RobotFunctions) -> Layout:
    """Layout of the controller parameter vector ``pc``."""
    n, M = study.n, study.fuzzy.rules
    lay = Layout()
    for name in model.params.names:
        lay.add(f"model.{name}", 1)
    for b, k in (("Kp", n), ("Kv", n), ("Rinv", n), ("P", 4 * n * n), ("epsilon_tanh", 1), ("lambda", 1), ("L", M)):
        lay.add(b, k, computed=b == "P")  # P: eq. 21, solved numerically
    return lay


def controller_values(study: Study, model: RobotFunctions, layout: Layout) -> np.ndarray:
    """The study's numeric ``pc`` (P solved from eq. 21)."""
    P = solve_riccati(study.A, study.B, study.Q, study.R, study.epsilon)
    vals = {f"model.{nm}": v for nm, v in zip(model.params.names, model.params.values)}
    vals.update(Kp=study.Kp, Kv=study.Kv, Rinv=1.0 / np.diag(study.R), P=P.ravel(), epsilon_tanh=study.epsilon_tanh,
                L=study.L, **{"lambda": study.lam})
    return layout.pack(vals)


def fuzzy_input_index(study: Study) -> list[tuple[str, int]]:
    """For each fuzzy input: ('q' or 'dq', joint index 0-based)."""
    out = []
    for name in study.fuzzy.inputs:
        kind = "dq" if name.startswith("dq") else "q"
        out.append((kind, int(name[len(kind):]) - 1))
    return out


@dataclass
class ControllerSymbols:
    """MX inputs of a controller function."""

    q: ca.MX
    dq: ca.MX
    q_d: ca.MX
    dq_d: ca.MX
    ddq_d: ca.MX
    theta: ca.MX
    pc: ca.MX


def model_friction(layout: Layout, controller: str) -> bool:
    """Whether ``controller``'s computed-torque term adds the model's friction F̂(dq): its registry record says so
    and the model has friction parameters (``model.link<i>.viscous``/``coulomb`` blocks: only non-zero ones are
    parameters)."""
    from armgen.derive.control.closed_loop import FRICTION_PARAMETERS
    return registry.controller(controller).model_friction and any(
        b.startswith("model.") and b.rsplit(".", 1)[-1] in FRICTION_PARAMETERS for b, _ in layout.blocks)


def model_parameters(layout: Layout, pc: ca.MX) -> ca.MX:
    """The model robot's parameter vector (its ``model.<name>`` blocks of ``pc``, in order)."""
    names = [b for b, _ in layout.blocks if b.startswith("model.")]
    return ca.vertcat(*[pc[layout.slice(b)] for b in names]) if names else ca.MX(0, 1)


def controller_expressions(study: Study, model: Kernels, controller: str, sy: ControllerSymbols,
                           layout: Layout, newton: bool = False, rho: ca.MX | None = None) -> dict[str, ca.MX]:
    """τ, dΘ̂/dt, u, s, ρ, the commanded acceleration a = ddq_d + Kv de + Kp e + u (and ξ, ‖s‖, the fuzzy inputs z)
    of ``controller`` as MX expressions of ``sy``; ``model``: the controller's model robot's kernels
    (:mod:`armgen.derive.mechanics.kernels`, in memory or compiled), τ = D̂(q) a + Ĉ(q, dq) dq + Ĝ(q) + F̂(dq) on
    them (F̂ where :func:`model_friction`).

    ``newton=True`` wraps ρ and ‖s‖ in ``stop_diff`` (values unchanged): the Jacobian then drops the
    dense Θ̂ ↔ (q, dq) coupling that fills in the sparse LU (docs/conventions.md §6). A given ``rho`` replaces Θ̂ᵀξ
    (the torque as a function of ρ; dΘ̂/dt is then not formed).
    """
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}")
    law = registry.controller(controller)
    n = study.n
    pc = sy.pc
    pm = model_parameters(layout, pc)
    Kp, Kv = pc[layout.slice("Kp")], pc[layout.slice("Kv")]
    e, de = sy.q_d - sy.q, sy.dq_d - sy.dq
    out = {"e": e, "de": de, "pm": pm}
    dtheta = ca.MX(0, 1)
    if not law.compensated:
        u = ca.MX.zeros(n, 1)
        s = ca.MX.zeros(n, 1)
        rho = ca.MX(0)
    else:
        x = ca.vertcat(e, de)
        P = ca.reshape(pc[layout.slice("P")], 2 * n, 2 * n).T  # stored row-major
        s = ca.mtimes(P[n:, :], x)  # Bᵀ P x, B = [0; I]
        if not law.adaptive:
            rho = ca.MX(0)
        elif rho is None:
            lam = pc[layout.slice("lambda")]
            src = law.fuzzy_source(sy.q, sy.dq, sy.q_d, sy.dq_d)
            z = ca.vertcat(*[src[k][j] for k, j in fuzzy_input_index(study)])
            xi = basis(z, study.fuzzy.centres, study.fuzzy.sigma)
            rho = ca.dot(sy.theta, xi)
            snorm = ca.norm_2(s)
            if newton:
                rho, snorm = ca.stop_diff(rho, 1), ca.stop_diff(snorm, 1)
            dtheta = -lam * sy.theta + pc[layout.slice("L")] * xi * snorm
            out.update(z=z, xi=xi, snorm=snorm)
        else:
            dtheta = None
        u = law.compensation(s, rho, pc[layout.slice("Rinv")], pc[layout.slice("epsilon_tanh")])
    a = sy.ddq_d + Kv * de + Kp * e + u
    tau = model.computed_torque(sy.q, sy.dq, a, pm, friction=model_friction(layout, controller))
    out.update(tau=tau, dtheta=dtheta, u=u, s=s, rho=rho, a=a)
    return out


def controller_symbols(study: Study, layout: Layout, controller: str) -> ControllerSymbols:
    """Fresh MX symbols for a controller's inputs (Θ̂ is empty for a law that does not adapt)."""
    n = study.n
    M = study.fuzzy.rules if registry.controller(controller).adaptive else 0
    return ControllerSymbols(*(ca.MX.sym(nm, n) for nm in ("q", "dq", "q_d", "dq_d", "ddq_d")),
                             ca.MX.sym("theta", M), ca.MX.sym("pc", layout.size))


def controller_function(study: Study, model: RobotFunctions, controller: str, name: str | None = None,
                        kernels: Kernels | None = None) -> ca.Function:
    """``<study>_<controller>_ctrl(q, dq, q_d, dq_d, ddq_d, theta, pc) → (tau, dtheta)``: the torque
    (N m) and the adaptation law dΘ̂/dt at one instant (on the model's in-memory kernels unless ``kernels``)."""
    lay = controller_layout(study, model)
    sy = controller_symbols(study, lay, controller)
    ex = controller_expressions(study, kernels or robot_kernels(model.robot), controller, sy, lay)
    return ca.Function(name or f"{study.name}_{controller}_ctrl",
                       [sy.q, sy.dq, sy.q_d, sy.dq_d, sy.ddq_d, sy.theta, sy.pc], [ex["tau"], ex["dtheta"]],
                       ["q", "dq", "q_d", "dq_d", "ddq_d", "theta", "pc"], ["tau", "dtheta"])

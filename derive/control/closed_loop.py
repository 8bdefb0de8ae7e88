"""Closed-loop ODE of a scheme: plant + controller + adaptation law, with explicit time (docs/conventions.md §3–4).

State ``x = [Θ̂; q; dq]`` (Θ̂ first: with it last the sparse LU fills in, docs/conventions.md §6); the ``ctc``
schemes (nominal, uncompensated) have no Θ̂. Plant: D ddq + C dq + G + F(dq) + d(t) = τ, i.e.
ddq = D⁻¹(τ − d(t) − ID(q, dq, 0)), a numeric LDLᵀ solve on the plant's kernels
(:mod:`armgen.derive.mechanics.kernels`: the loops call the robots' functions, in memory or compiled, and never
expand them into their own graph); the nominal scheme's plant is the model with its friction zeroed in ``p``.

Functions (all MX; ``p`` layout in ``ClosedLoop.layout``):

- ``<study>_<scheme>_rhs(t, x, p)`` → dx/dt,
- ``<study>_<scheme>_jac(t, x, p)`` → the Newton matrix ∂(dx/dt)/∂x of the ``newton`` formulation
  (ρ and ‖s‖ held constant: the right-hand side is exact, only the Jacobian drops the dense
  Θ̂ ↔ (q, dq) coupling; assembled by blocks, :func:`stop_diff_rhs` is its AD reference), or the
  exact Jacobian for ``formulation="exact"``,
- ``<study>_<scheme>_out(t, x, p)`` → (tau, q_d, dq_d, u): torque (N m), desired trajectory, compensation.

``p`` = [plant link parameters (``plant.<name>``), controller parameters (see
:mod:`armgen.derive.control.controllers`), ``disturbance_scale``, and for motions with data
(:mod:`armgen.derive.motions`) ``trajectory.data``, ``disturbance.data``].

``ClosedLoop.rhs`` is the plain right-hand side (every derivative of it exact). ``ClosedLoop.cvodes_rhs``
is the one an interpreted CVODES run integrates: the same values, with ``jac`` as its CasADi
``custom_jacobian`` — so *any* derivative taken through it (Jacobian, jtimes, sensitivities) sees the
Newton matrix, zero in t and p. Use it for integration only.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from armgen.derive.control import registry
from armgen.derive.control.layouts import parameter_parts, state_layout, study_motions  # noqa: F401 - re-exported
from armgen.derive.control.controllers import (ControllerSymbols, controller_expressions, controller_layout,
                                               controller_of, controller_values, fuzzy_input_index, model_friction)
from armgen.derive.control.fuzzy import basis_derivatives
from armgen.derive.mechanics.kernels import Kernels, robot_kernels
from armgen.derive.mechanics.dynamics import robot_functions  # noqa: F401 - re-exported
from armgen.derive.codegen.layout import Layout
from armgen.derive.mechanics.robot import Robot
from armgen.derive.study import Study

FORMULATIONS = ("newton", "exact")


#: the parameters that :func:`parameter_layout` sets to zero for the nominal scheme's plant (F = 0) and its
#: controller's model (F̂ = 0)
FRICTION_PARAMETERS = ("viscous", "coulomb")


def plant_robot(study: Study, scheme: str) -> Robot:
    """The robot whose dynamics are a scheme's plant: the actual robot, or for ``nominal`` the controller's model
    without friction — the model itself, whose friction parameters :func:`parameter_layout` sets to zero, so that
    one compiled copy of the model's kernels serves the controller and the nominal plant."""
    return study.model if registry.scheme(scheme).plant == "model" else study.plant


def _newton_matrix(study: Study, o: _Ode) -> ca.MX:
    """∂(dx/dt)/∂x with ρ and ‖s‖ held constant, assembled by blocks (equal to AD of the ``stop_diff``
    form, tested), so that no 625-rule operation is differentiated by AD and no robot function is expanded:

        [[ −λ I,  L∘(∂ξ/∂z)‖s‖ ],      Θ̂ rows (the ∂ξ/∂z columns only for inputs read from (q, dq))
         [  0,    ∂(dq, ddq)/∂(q, dq) at fixed ρ ]]

    with ∂ddq/∂(q, dq) = D⁻¹(∂τ/∂(q, dq) − ∂ID/∂(q, dq)) on the plant's kernels and ∂τ/∂(q, dq) from the model's
    (:mod:`armgen.derive.mechanics.kernels`); only the commanded acceleration a(q, dq) is differentiated by AD.
    """
    sy, clay, p, t, ex = o.sy, o.clay, o.p, o.t, o.ex
    n, M = study.n, sy.theta.numel()
    q, dq = sy.q, sy.dq
    z = ca.vertcat(q, dq)
    rho = ca.MX.sym("rho")
    at_rho = controller_expressions(study, o.model, o.controller, sy, clay, rho=rho)
    da = ca.Function("da_dz", [t, q, dq, rho, p], [ca.jacobian(at_rho["a"], z)])
    da_dz = da(t, q, dq, ex["rho"], p)
    dtau_dz = o.model.computed_torque_jacobian(q, dq, ex["a"], ex["pm"], da_dz,
                                               friction=model_friction(clay, o.controller))
    Jzz = ca.vertcat(ca.horzcat(ca.MX(n, n), ca.MX.eye(n)),
                     o.plant.forward_jacobian(q, dq, ex["ddq"], o.pp, dtau_dz))
    if M == 0:
        return Jzz
    cols = [ca.MX(M, 1) for _ in range(2 * n)]
    if registry.controller(o.controller).fuzzy == "measured":  # ξ reads (q, dq), not only the desired trajectory
        dxi = basis_derivatives(ex["z"], study.fuzzy.centres, study.fuzzy.sigma)
        gain = sy.pc[clay.slice("L")] * ex["snorm"]
        for (kind, j), col in zip(fuzzy_input_index(study), dxi):
            cols[j if kind == "q" else n + j] = gain * col
    lam = sy.pc[clay.slice("lambda")]
    top = ca.horzcat(-lam * ca.MX.eye(M), *cols)
    return ca.vertcat(top, ca.horzcat(ca.MX(2 * n, M), Jzz))


@dataclass
class ClosedLoop:
    """A scheme's closed loop: Functions, parameter layout and values, initial state."""

    name: str
    scheme: str
    controller: str
    rhs: ca.Function
    jac: ca.Function
    out: ca.Function
    cvodes_rhs: ca.Function
    layout: Layout
    p_value: np.ndarray
    x0: np.ndarray
    n: int
    n_theta: int
    formulation: str

    @property
    def p_names(self) -> list[str]:
        """Name of every entry of ``p``."""
        return self.layout.names()

    @property
    def state(self) -> Layout:
        """The state's layout (:func:`state_layout`)."""
        return state_layout(self.n, self.n_theta)

    @property
    def sample_time(self) -> None:
        """None: the controller is continuous (a sampled loop has its sample time, s)."""
        return None

    def functions(self) -> list[ca.Function]:
        """The Functions to generate: rhs, its CVODES Jacobian ``jac_<rhs>``, jac, out."""
        return [self.rhs, self.cvodes_jacobian(), self.jac, self.out]

    def cvodes_jacobian(self) -> ca.Function:
        """``jac_<rhs>``: the Newton matrix in the signature CVODES asks for (:func:`cvodes_jacobian`)."""
        return cvodes_jacobian(self.rhs, self.jac)


def with_newton_matrix(rhs: ca.Function, jac: ca.Function) -> ca.Function:
    """``rhs(t, x, p)`` with ``jac(t, x, p)`` as its CasADi ``custom_jacobian`` (:func:`cvodes_jacobian`): the same
    values, and every derivative taken through it (CVODES's Newton iterations included) sees ``jac``, zero in t and
    p. For integration only."""
    t, x, p = (ca.MX.sym(nm, rhs.sparsity_in(k)) for k, nm in enumerate(("t", "x", "p")))
    return ca.Function(rhs.name(), [t, x, p], [rhs(t, x, p)], ["t", "x", "p"], rhs.name_out(),
                       {"custom_jacobian": cvodes_jacobian(rhs, jac), "jac_penalty": 0})


def cvodes_jacobian(rhs: ca.Function, jac: ca.Function) -> ca.Function:
    """``jac_<rhs>(t, x, p, out_ode)`` → (∂/∂t, ∂/∂x, ∂/∂p), the signature of ``rhs.jacobian()`` that
    ``casadi.external`` looks up for CVODES and ``custom_jacobian`` takes. Only the x block is filled,
    with ``jac(t, x, p)``; the t and p blocks are structurally zero — it serves Newton iterations, not
    sensitivities."""
    t, x, p = (ca.MX.sym(nm, rhs.sparsity_in(k)) for k, nm in enumerate(("t", "x", "p")))
    out = ca.MX.sym("out_ode", rhs.sparsity_out(0))
    nx, npar = x.numel(), p.numel()
    return ca.Function(f"jac_{rhs.name()}", [t, x, p, out], [ca.MX(nx, 1), jac(t, x, p), ca.MX(nx, npar)],
                       ["t", "x", "p", "out_ode"], ["jac_ode_t", "jac_ode_x", "jac_ode_p"])


@dataclass
class _Ode:
    """Symbols and expressions of one scheme's closed-loop ODE."""

    t: ca.MX
    x: ca.MX
    p: ca.MX
    ode: ca.MX
    layout: Layout
    clay: Layout
    sy: ControllerSymbols
    ex: dict
    plant: Kernels
    model: Kernels
    pp: ca.MX
    d: ca.MX
    controller: str
    M: int
    p_value: np.ndarray   # the study's values of p (parameter_layout)


def parameter_layout(study: Study, scheme: str) -> tuple[Layout, np.ndarray]:
    """Layout and study values of a scheme's parameter vector ``p`` = [plant link parameters
    (``plant.<name>``), controller parameters (:func:`controller_layout`), ``disturbance_scale``] —
    the ``p`` of the continuous closed loop and of the sampled loop (:mod:`armgen.runtime.sampled.loop`)."""
    plant = robot_functions(plant_robot(study, scheme))
    model = robot_functions(study.model)
    clay = controller_layout(study, model)
    layout = Layout()
    for nm in plant.params.names:
        layout.add(f"plant.{nm}", 1)
    layout.extend(clay)
    layout.add("disturbance_scale", 1)
    nominal = registry.scheme(scheme).plant == "model"
    vals = {f"plant.{nm}": 0.0 if nominal and nm.rsplit(".", 1)[-1] in FRICTION_PARAMETERS else v
            for nm, v in zip(plant.params.names, plant.params.values)}
    cvals = controller_values(study, model, clay)
    for b, _ in clay.blocks:
        # the nominal plant is the model without friction: its computed torque's F̂ is zeroed with it (exact model)
        zero = nominal and b.startswith("model.") and b.rsplit(".", 1)[-1] in FRICTION_PARAMETERS
        vals[b] = 0.0 * cvals[clay.slice(b)] if zero else cvals[clay.slice(b)]
    vals["disturbance_scale"] = 0.0 if nominal else 1.0
    for block, motion in study_motions(study).items():
        if motion.data.size:
            layout.add(block, motion.data.size)
            vals[block] = motion.data
    return layout, layout.pack(vals)


def _closed_loop_ode(study: Study, scheme: str, stop_diff: bool = False, kernels=robot_kernels) -> _Ode:
    n = study.n
    controller = controller_of(scheme)
    plant, model = kernels(plant_robot(study, scheme)), kernels(study.model)
    clay = controller_layout(study, robot_functions(study.model))
    layout, p_value = parameter_layout(study, scheme)

    M = study.fuzzy.rules if registry.controller(controller).adaptive else 0
    t, p = ca.MX.sym("t"), ca.MX.sym("p", layout.size)
    state = state_layout(n, M)
    theta, q, dq = (ca.MX.sym(name, size) for name, size in state.blocks)
    x = ca.vertcat(theta, q, dq)
    parts = parameter_parts(layout)
    pp = p[parts["plant"]] if plant.n_params else ca.MX(0, 1)
    pc = p[parts["controller"]]
    q_d, dq_d, ddq_d = study.trajectory.expressions(t, p[parts["trajectory"]])
    d, _, _ = study.disturbance.expressions(t, p[parts["disturbance"]])
    sy = ControllerSymbols(q, dq, q_d, dq_d, ddq_d, theta, pc)
    ex = controller_expressions(study, model, controller, sy, clay, newton=stop_diff)
    ddq = plant.forward(q, dq, ex["tau"] - p[layout.slice("disturbance_scale")] * d, pp)
    ex.update(ddq=ddq, q_d=q_d, dq_d=dq_d)
    return _Ode(t, x, p, ca.vertcat(ex["dtheta"], dq, ddq), layout, clay, sy, ex, plant, model, pp, d, controller, M,
                p_value)


def stop_diff_rhs(study: Study, scheme: str) -> ca.Function:
    """The right-hand side with ρ and ‖s‖ under ``casadi.stop_diff``: same values as the closed loop's
    ``rhs``; CasADi's AD of it is what the ``newton`` Jacobian assembles by blocks (the reference of the tests)."""
    o = _closed_loop_ode(study, scheme, stop_diff=True)
    return ca.Function(f"{study.name}_{scheme}_rhs_stop_diff", [o.t, o.x, o.p], [o.ode], ["t", "x", "p"], ["ode"])


def build_closed_loop(study: Study, scheme: str, formulation: str = "newton", kernels=robot_kernels) -> ClosedLoop:
    """Assemble the closed loop of ``scheme`` (one of the study's schemes) as MX Functions.

    ``kernels`` maps a robot to its :class:`~armgen.derive.mechanics.kernels.Kernels`: in memory by default; the
    build cache's compiled ones (:func:`armgen.runtime.kernel_library.compiled_kernels`) make the loop's C call
    the robots' libraries instead of holding their dynamics. The right-hand side is the same in both
    formulations; they differ in the Jacobian only."""
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS}")
    o = _closed_loop_ode(study, scheme, kernels=kernels)
    t, x, p, ex, layout = o.t, o.x, o.p, o.ex, o.layout
    name = f"{study.name}_{scheme}"
    rhs = ca.Function(f"{name}_rhs", [t, x, p], [o.ode], ["t", "x", "p"], ["ode"])
    if formulation == "newton":
        J = _newton_matrix(study, o)
        jac = ca.Function(f"{name}_jac", [t, x, p], [J], ["t", "x", "p"], ["jac_ode_x"])
        cvodes_rhs = with_newton_matrix(rhs, jac)   # for integration only
    else:
        jac = ca.Function(f"{name}_jac", [t, x, p], [ca.jacobian(o.ode, x)], ["t", "x", "p"], ["jac_ode_x"])
        cvodes_rhs = rhs
    out = ca.Function(f"{name}_out", [t, x, p], [ex["tau"], ex["q_d"], ex["dq_d"], ex["u"]], ["t", "x", "p"],
                      ["tau", "q_d", "dq_d", "u"])

    x0 = np.concatenate([study.theta0 if o.M else np.zeros(0), study.q0, study.dq0])
    return ClosedLoop(name, scheme, o.controller, rhs, jac, out, cvodes_rhs, layout, o.p_value, x0, study.n, o.M,
                      formulation)

"""The computed-torque term adds the model's friction F̂(dq) (derive/control/registry.py ``model_friction``,
derive/control/controllers.py): with a model that has friction, τ = idyn(q, dq, a) of the model (D̂ a + Ĉ dq + Ĝ
+ F̂), and the closed loop's Newton matrix stays its exact Jacobian; the nominal scheme stays exact (its plant and
its controller's model both without friction); a model without friction keeps the term and its graph as they were
(generated/paper byte-identical: tests/test_codegen_drift.py)."""

import numpy as np
import pytest

from armgen.derive.control import registry
from armgen.derive.control.closed_loop import build_closed_loop, parameter_layout
from armgen.derive.control.controllers import (controller_function, controller_layout, controller_values,
                                               model_friction)
from armgen.derive.mechanics.dynamics import robot_functions
from armgen.runtime.simulate import simulate


@pytest.fixture(scope="module")
def with_friction(tmp_path_factory):
    """The paper's study with the friction-laden plant robot as the model, no disturbance, starting on the motion."""
    import armgen
    study = armgen.load_study("paper")
    q, dq, _ = study.spec.trajectory.values(0.0)
    study = study.replace({"model": "two_link_paper", "disturbance": {"joints": [[], []]},
                           "initial": {"q0": list(q[:, 0]), "dq0": list(dq[:, 0])}})
    return study.spec


def test_every_controller_adds_the_model_friction():
    assert all(c.model_friction for c in registry.CONTROLLERS.values())


def test_ctc_torque_is_the_models_inverse_dynamics_with_friction(with_friction, rng):
    study = with_friction
    model = robot_functions(study.model)
    assert any(l.viscous > 0 for l in study.model.links)
    lay = controller_layout(study, model)
    assert model_friction(lay, "ctc")
    f = controller_function(study, model, "ctc")
    pc = controller_values(study, model, lay)
    for _ in range(5):
        q, dq, q_d, dq_d, ddq_d = (rng.uniform(-1, 1, 2) for _ in range(5))
        a = ddq_d + study.Kv * (dq_d - dq) + study.Kp * (q_d - q)
        tau = f(q, dq, q_d, dq_d, ddq_d, np.zeros(0), pc)[0].full().ravel()
        assert np.allclose(tau, model["idyn"](q, dq, a).full().ravel(), rtol=1e-12, atol=1e-12)
        # without F̂ it would be off by the model's friction (80 N m Coulomb: far from a rounding error)
        assert np.max(np.abs(tau - (model["idyn"](q, dq, a).full().ravel() - model["friction"](dq).full().ravel()))) > 1.0


def test_model_equal_to_plant_tracks_exactly_and_nominal_stays_exact(with_friction):
    study = with_friction
    for scheme in ("uncompensated", "nominal"):
        tr = simulate(build_closed_loop(study, scheme), horizon=2.0, dt=0.01)
        assert np.max(np.abs(tr.q_d - tr.q)) < 1e-6, scheme
    # the paper's own model (no friction) leaves the plant's friction uncompensated: far off
    import armgen
    paper = armgen.load_study("paper").replace({"disturbance": {"joints": [[], []]},
                                                "initial": {"q0": list(tr.q_d[0]), "dq0": list(tr.dq_d[0])}}).spec
    tr = simulate(build_closed_loop(paper, "uncompensated"), horizon=2.0, dt=0.01)
    assert np.max(np.abs(tr.q_d - tr.q)) > 1e-3
    layout, p = parameter_layout(study, "nominal")
    names = layout.names()
    assert all(p[i] == 0.0 for i, nm in enumerate(names) if nm.startswith("model.") and nm.endswith(
        (".viscous", ".coulomb")))


def test_newton_matrix_is_the_exact_jacobian_with_model_friction(with_friction, rng):
    """ctc adapts nothing: its Newton matrix (computed_torque_jacobian, now with ∂F̂/∂dq kept) is the Jacobian of its
    right-hand side."""
    import casadi as ca
    cl = build_closed_loop(with_friction, "uncompensated")
    t, x = ca.MX.sym("t"), ca.MX.sym("x", cl.x0.size)
    exact = ca.Function("J", [t, x], [ca.jacobian(cl.rhs(t, x, cl.p_value), x)])
    for _ in range(5):
        ti, xi = rng.uniform(0, 20), rng.uniform(-1, 1, cl.x0.size)
        ref = np.asarray(exact(ti, xi))
        assert np.max(np.abs(np.asarray(cl.jac(ti, xi, cl.p_value)) - ref)) <= 1e-9 * np.max(np.abs(ref))


@pytest.mark.parametrize("controller", ["ctc", "hinf"])
def test_the_exported_law_adds_the_same_friction_as_the_casadi_law(with_friction, rng, controller):
    """The export's SX (derive/codegen/export_parts.py, emitted into the exported C as it is) and the CasADi law
    give the same τ for a model with friction: F̂(dq) is in both, written once (controllers.model_friction)."""
    from armgen.derive.codegen.export_parts import build_parts
    study = with_friction
    model = robot_functions(study.model)
    lay = controller_layout(study, model)
    f = controller_function(study, model, controller)
    pc = controller_values(study, model, lay)
    post = build_parts(study, controller).post
    for _ in range(5):
        q, dq, q_d, dq_d, ddq_d = (rng.uniform(-1, 1, 2) for _ in range(5))
        want = np.asarray(f(q, dq, q_d, dq_d, ddq_d, np.zeros(0), pc)[0]).ravel()
        got = np.asarray(post(q, dq, q_d, dq_d, ddq_d)).ravel()
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        assert np.abs(want).max() > 0

"""The closed loop against the laws of docs/conventions.md §4 written out here in NumPy, on eq. 31 by hand."""

import tomllib

import numpy as np
import pytest
import scipy.linalg as sla

from armgen.derive.control.closed_loop import build_closed_loop, stop_diff_rhs
from armgen.derive.control.fuzzy import basis_direct
from armgen.derive.study import load_study, shipped_study_path
from armgen.runtime.simulate import simulate

G = 9.81


def eq31(q, dq, m1, r1, m2, r2):
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    D = np.array([[(m1 + m2) * r1**2 + m2 * r2**2 + 2 * m2 * r1 * r2 * c2, m2 * r2**2 + m2 * r1 * r2 * c2],
                  [m2 * r2**2 + m2 * r1 * r2 * c2, m2 * r2**2]])
    C12 = m2 * r1 * r2 * s2
    Cdq = np.array([-C12 * dq[1] * dq[0] - C12 * (dq[0] + dq[1]) * dq[1], C12 * dq[0] ** 2])
    Gv = G * np.array([(m1 + m2) * r1 * np.cos(q[0]) + m2 * r2 * np.cos(q[0] + q[1]), m2 * r2 * np.cos(q[0] + q[1])])
    return D, Cdq + Gv


def desired(t):
    q_d = np.array([0.5 * np.cos(t) + 0.2 * np.sin(3 * t), -0.2 * np.sin(2 * t) - 0.5 * np.cos(t)])
    dq_d = np.array([-0.5 * np.sin(t) + 0.6 * np.cos(3 * t), -0.4 * np.cos(2 * t) + 0.5 * np.sin(t)])
    ddq_d = np.array([-0.5 * np.cos(t) - 1.8 * np.sin(3 * t), 0.8 * np.sin(2 * t) + 0.5 * np.cos(t)])
    return q_d, dq_d, ddq_d


DESIGN = tomllib.loads(shipped_study_path("paper").read_text())["design"]  # the file, not the loader


def reference_rhs(scheme, t, theta, q, dq):
    """dx/dt of docs/conventions.md §4 for the paper's study (gains of the paper, design constants of
    studies/paper.toml)."""
    Kp, Kv = 100.0, 50.0
    Q, R, eps = DESIGN["Q"] * np.eye(4), DESIGN["R"] * np.eye(2), DESIGN["epsilon"]
    lam, L = DESIGN["lambda"], DESIGN["L"]
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Kp * np.eye(2), -Kv * np.eye(2)]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    P = sla.solve_continuous_are(A, B, Q, np.linalg.inv(np.linalg.inv(R) - np.eye(2) / eps))
    q_d, dq_d, ddq_d = desired(t)
    e, de = q_d - q, dq_d - dq
    s = B.T @ P @ np.concatenate([e, de])
    u, dtheta = np.zeros(2), np.zeros(0)
    if scheme in ("fuzzy", "fbc", "ffc"):
        z = np.array([q_d[0], dq_d[0], q_d[1], dq_d[1]]) if scheme == "ffc" else np.array([q[0], dq[0], q[1], dq[1]])
        xi = basis_direct(z, (-1, -0.5, 0, 0.5, 1), 0.2124)
        rho = theta @ xi
        u = rho * np.tanh(rho * s / eps)          # the proof's sign (docs/conventions.md §4 erratum)
        if scheme != "fuzzy":
            u = u + np.linalg.inv(R) @ s
        dtheta = -lam * theta + L * xi * np.linalg.norm(s)
    if scheme == "hinf":                          # the ablation: the H-infinity term alone, nothing adapts
        u = np.linalg.inv(R) @ s
    Dh, Hh = eq31(q, dq, 0.5, 1.0, 0.8, 0.8)
    tau = Dh @ (ddq_d + Kv * de + Kp * e + u) + Hh
    if scheme == "nominal":
        D, H, F, d = Dh, Hh, np.zeros(2), np.zeros(2)
    else:
        D, H = eq31(q, dq, 1.0, 1.0, 1.5, 0.8)
        F, d = 10 * dq + 80 * np.tanh(dq / 0.01), np.array([10 * np.sin(t), 10 * np.cos(t)])
    ddq = np.linalg.solve(D, tau - H - F - d)
    return np.concatenate([dtheta, dq, ddq]), tau


@pytest.fixture(scope="module")
def study():
    return load_study("paper")


@pytest.mark.parametrize("scheme", ["nominal", "uncompensated", "fuzzy", "fbc", "ffc", "hinf"])
def test_rhs_and_torque_equal_the_laws_written_by_hand(study, scheme, rng):
    cl = build_closed_loop(study, scheme)
    for _ in range(20):
        t = rng.uniform(0, 20)
        theta = rng.uniform(-0.5, 2.0, cl.n_theta)
        q, dq = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
        x = np.concatenate([theta, q, dq])
        ref, tau_ref = reference_rhs(scheme, t, theta, q, dq)
        got = np.asarray(cl.rhs(t, x, cl.p_value)).ravel()
        assert np.max(np.abs(got - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref)))
        tau = np.asarray(cl.out(t, x, cl.p_value)[0]).ravel()
        assert np.max(np.abs(tau - tau_ref)) <= 1e-9 * max(1.0, np.max(np.abs(tau_ref)))


def test_newton_formulation_keeps_the_trajectory(study):
    fast = build_closed_loop(study, "fbc", "newton")
    exact = build_closed_loop(study, "fbc", "exact")
    a = simulate(fast, 3.0, 0.01, rtol=1e-9, atol=1e-9)
    b = simulate(exact, 3.0, 0.01, rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(a.q - b.q)) <= 1e-6
    # the Newton matrix really differs: the exact one couples theta into ddq
    J_fast = fast.jac(1.0, fast.x0 + 0.1, fast.p_value)
    J_exact = exact.jac(1.0, exact.x0 + 0.1, exact.p_value)
    assert J_exact.nnz() > J_fast.nnz() + 1000


def test_interpreted_newton_rhs_hands_cvodes_the_newton_matrix(study):
    """``cvodes_rhs`` of the newton formulation carries the block Newton matrix as its Jacobian, so an
    interpreted CVODES run factorises the sparse matrix; ``rhs`` itself keeps its exact derivatives."""
    cl = build_closed_loop(study, "fbc")
    x = cl.x0 + 0.1
    ode = cl.rhs(1.0, x, cl.p_value)
    assert np.array_equal(np.asarray(cl.cvodes_rhs(1.0, x, cl.p_value)), np.asarray(ode))
    J = cl.cvodes_rhs.jacobian()(1.0, x, cl.p_value, ode)[1]
    assert J.nnz() == cl.jac.sparsity_out(0).nnz()
    assert np.max(np.abs(np.asarray(J) - np.asarray(cl.jac(1.0, x, cl.p_value)))) == 0.0
    exact = build_closed_loop(study, "fbc", "exact")
    J_exact = np.asarray(exact.jac(1.0, x, cl.p_value))
    J_rhs = np.asarray(cl.rhs.jacobian()(1.0, x, cl.p_value, ode)[1])
    assert np.count_nonzero(J_exact) > J.nnz() + 1000
    assert np.max(np.abs(J_rhs - J_exact)) <= 1e-9 * np.max(np.abs(J_exact))  # rhs: the exact Jacobian


@pytest.mark.parametrize("scheme", ["uncompensated", "fuzzy", "fbc", "ffc"])
def test_block_newton_matrix_equals_ad_of_the_stop_diff_form(study, scheme, rng):
    """The hand-assembled Newton matrix (−λI, ∂ξ/∂z columns, SX block of the small dynamics) equals
    CasADi's AD of the right-hand side with ρ and ‖s‖ under stop_diff."""
    import casadi as ca
    cl = build_closed_loop(study, scheme)
    ref = stop_diff_rhs(study, scheme)
    t, x, p = ca.MX.sym("t"), ca.MX.sym("x", cl.x0.size), ca.MX.sym("p", cl.p_value.size)
    ad = ca.Function("ad", [t, x, p], [ca.jacobian(ref(t, x, p), x)])
    for _ in range(5):
        tt, xx = rng.uniform(0, 10), cl.x0 + rng.uniform(-0.8, 0.8, cl.x0.size)
        A, B = np.asarray(ad(tt, xx, cl.p_value)), np.asarray(cl.jac(tt, xx, cl.p_value))
        f_ref, f = np.asarray(ref(tt, xx, cl.p_value)), np.asarray(cl.rhs(tt, xx, cl.p_value))
        assert np.max(np.abs(f - f_ref)) <= 1e-14 * max(1.0, np.max(np.abs(f_ref)))  # stop_diff keeps values
        assert np.max(np.abs(A - B)) <= 1e-12 * max(1.0, np.max(np.abs(A)))
        if scheme in ("fuzzy", "fbc"):  # ξ reads (q, dq): the Θ̂ rows have dense (q, dq) columns
            assert np.count_nonzero(B[:cl.n_theta, cl.n_theta:]) > cl.n_theta


def test_the_hinf_schemes_newton_matrix_is_its_exact_jacobian(study, rng):
    """Nothing adapts in hinf (no ρ, no ‖s‖ held constant): its Newton matrix, assembled by blocks on the kernels,
    is the Jacobian of its right-hand side, which the state holds without Θ̂."""
    import casadi as ca
    cl = build_closed_loop(study, "hinf")
    assert cl.n_theta == 0 and cl.x0.size == 4
    t, x = ca.MX.sym("t"), ca.MX.sym("x", 4)
    exact = ca.Function("J", [t, x], [ca.jacobian(cl.rhs(t, x, cl.p_value), x)])
    for _ in range(5):
        ti, xi = rng.uniform(0, 20), rng.uniform(-1, 1, 4)
        ref = np.asarray(exact(ti, xi))
        assert np.max(np.abs(np.asarray(cl.jac(ti, xi, cl.p_value)) - ref)) <= 1e-9 * np.max(np.abs(ref))

"""Eq. 21: the stabilizing solution on each of its three paths, checked by residuals computed here."""

import numpy as np
import pytest

from armgen.derive.errors import InputError
from armgen.derive.hinf import _hamiltonian_solution, solve_riccati

KP, KV = np.diag([100.0, 100.0]), np.diag([50.0, 50.0])
A = np.block([[np.zeros((2, 2)), np.eye(2)], [-KP, -KV]])
B = np.vstack([np.zeros((2, 2)), np.eye(2)])


def residual(P, Q, R, eps):
    """The left side of eq. 21, written out here independently."""
    return A.T @ P + P @ A + Q + P @ B @ (np.eye(2) / eps - np.linalg.inv(R)) @ B.T @ P


def closed_loop_stable(P, R, eps):
    S = np.linalg.inv(R) - np.eye(2) / eps
    return np.max(np.linalg.eigvals(A - B @ S @ B.T @ P).real) < 0


@pytest.mark.parametrize("eps, r, path", [(20.0, 0.05, "care"), (0.05, 0.05, "lyapunov"), (0.5, 1.0, "hinf")])
def test_stabilizing_positive_definite_solution(eps, r, path):
    Q, R = 1000.0 * np.eye(4), r * np.eye(2)
    P = solve_riccati(A, B, Q, R, eps)
    assert np.allclose(P, P.T)
    assert np.min(np.linalg.eigvalsh(P)) > 0
    assert np.linalg.norm(residual(P, Q, R, eps)) <= 1e-8 * np.linalg.norm(Q) * 10
    assert closed_loop_stable(P, R, eps)
    if path == "lyapunov":  # R = eps I: A^T P + P A + Q = 0
        assert np.linalg.norm(A.T @ P + P @ A + Q) <= 1e-8 * 1000


def test_care_path_equals_hamiltonian_schur_path():
    Q, R, eps = 1000.0 * np.eye(4), 0.05 * np.eye(2), 20.0
    S = np.linalg.inv(R) - np.eye(2) / eps
    P_care = solve_riccati(A, B, Q, R, eps)
    P_ham = _hamiltonian_solution(A, B @ S @ B.T, Q, "test")
    assert np.max(np.abs(P_care - P_ham)) <= 1e-10 * np.max(np.abs(P_care))


def test_no_positive_definite_solution_is_rejected_naming_epsilon_R_Q():
    # eps far below R: P B (1/eps - 1/R) B^T P dominates and no stabilizing P > 0 exists
    with pytest.raises(InputError) as err:
        solve_riccati(A, B, 1000.0 * np.eye(4), 1.0 * np.eye(2), 1e-4)
    msg = str(err.value)
    assert "epsilon = 0.0001" in msg and "R = diag(1, 1)" in msg and "Q = diag(1000" in msg

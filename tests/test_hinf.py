"""Eq. 21: the stabilizing solution on each of its three paths, checked by residuals computed here."""

import numpy as np
import pytest

from armgen.derive.errors import InputError
from armgen.derive.control.hinf import _hamiltonian_solution, solve_riccati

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


# ------------------------------------------------------------------------------------------- determinism
def _mp_reference(A, B, Q, R, eps, start, digits=80):
    """Eq. 21 solved in mpmath alone (Newton–Kleinman, each Lyapunov step as a Kronecker linear system), from a
    6-digit start: an independent reference with no LAPACK in it."""
    import mpmath
    with mpmath.workdps(digits):
        mat = lambda M: mpmath.matrix([[mpmath.mpf(float(x)) for x in row] for row in M])  # noqa: E731
        Am, Bm, Qm = mat(A), mat(B), mat(Q)
        W = Bm * (mpmath.inverse(mat(R)) - mpmath.eye(R.shape[0]) / mpmath.mpf(eps)) * Bm.T
        n = A.shape[0]
        P = mpmath.matrix([[mpmath.mpf(float(f"{x:.6g}")) for x in row] for row in start])
        for _ in range(30):
            F = Am.T * P + P * Am + Qm - P * W * P
            Acl = Am - W * P
            # (Acl^T ⊗ I + I ⊗ Acl^T) vec(Δ) = −vec(F), row-major vec
            K = mpmath.zeros(n * n, n * n)
            for i in range(n):
                for j in range(n):
                    for k in range(n):
                        K[i * n + j, k * n + j] += Acl[k, i]
                        K[i * n + j, i * n + k] += Acl[k, j]
            d = mpmath.lu_solve(K, -mpmath.matrix([F[i, j] for i in range(n) for j in range(n)]))
            P = P + mpmath.matrix([[d[i * n + j] for j in range(n)] for i in range(n)])
            if mpmath.norm(d) < mpmath.mpf(10) ** (-digits + 10):
                break
        return [[float(mpmath.nstr(P[i, j], 30)) for j in range(n)] for i in range(n)]


@pytest.mark.parametrize("eps, r, q", [(80.0, 0.5, 100.0), (20.0, 0.05, 1000.0), (0.5, 1.0, 1000.0)])
def test_solution_is_correctly_rounded(eps, r, q):
    """Every entry is the double nearest to the true solution (no LAPACK bits left: the same on every CPU)."""
    Q, R = q * np.eye(4), r * np.eye(2)
    P = solve_riccati(A, B, Q, R, eps)
    ref = np.array(_mp_reference(A, B, Q, R, eps, P))
    ref[np.abs(ref) < 1e-30 * np.max(np.abs(ref))] = 0.0  # exact zeros (decoupled joints) stay zero
    assert np.array_equal(P, ref), np.max(np.abs(P - ref))


def test_polish_removes_solver_noise():
    """Whatever the last digits of the start (LAPACK's kernels differ by CPU), the result has the same bits."""
    from armgen.derive.control.hinf import polish
    Q, R, eps = 100.0 * np.eye(4), 0.5 * np.eye(2), 80.0
    P = solve_riccati(A, B, Q, R, eps)
    rng = np.random.default_rng(7)
    for rel in (1e-15, 1e-12, 1e-9):
        noise = rng.standard_normal(P.shape)
        start = P * (1 + rel * (noise + noise.T) / 2)
        assert not np.array_equal(start, P)
        assert np.array_equal(polish(A, B, Q, R, eps, start), P)


@pytest.mark.parametrize("eps, r, q", [(20.0, 0.05, 1000.0), (0.05, 0.05, 1000.0), (0.5, 1.0, 1000.0),
                                       (80.0, 0.5, 100.0), (2.0, 0.2, 10000.0), (320.0, 5.0, 10.0)])
def test_eigenvector_route_reaches_scipys_solution_bit_for_bit(eps, r, q):
    """The NumPy eigenvector start and SciPy's dedicated solver (docs/conventions.md §4) polish to the same
    stabilizing P."""
    from armgen.derive.control.hinf import _scipy_solution, polish
    Q, R = q * np.eye(4), r * np.eye(2)
    S = np.linalg.inv(R) - np.eye(2) / eps
    assert np.array_equal(solve_riccati(A, B, Q, R, eps), polish(A, B, Q, R, eps, _scipy_solution(A, B, Q, R, S, "t")))


def test_double_precision_steps_agree_with_the_correctly_rounded_solution():
    """exact=False (sweep points) is the same stabilizing P to a few ulps of its largest entry."""
    for eps, r, q in ((80.0, 0.5, 100.0), (0.5, 1.0, 1000.0), (20.0, 0.05, 1000.0)):
        Q, R = q * np.eye(4), r * np.eye(2)
        exact, fast = solve_riccati(A, B, Q, R, eps), solve_riccati(A, B, Q, R, eps, exact=False)
        assert np.max(np.abs(exact - fast)) <= 8 * np.spacing(np.max(np.abs(exact)))


def test_a_remembered_solution_is_a_copy():
    Q, R = 100.0 * np.eye(4), 0.5 * np.eye(2)
    P = solve_riccati(A, B, Q, R, 80.0)
    P[0, 0] = -1.0  # the caller's array: the next caller still gets the solution
    assert solve_riccati(A, B, Q, R, 80.0)[0, 0] > 0

"""The Riccati-like equation (21) of the nonlinear H∞ term and the term itself.

    Aᵀ P + P A + Q + P B (ε⁻¹ I − R⁻¹) Bᵀ P = 0

With S = R⁻¹ − ε⁻¹ I this is Aᵀ P + P A − P B S Bᵀ P + Q = 0. We take the stabilizing solution:
the one spanned by the stable invariant subspace of the Hamiltonian [[A, −B S Bᵀ], [−Q, −Aᵀ]]
(docs/conventions.md §4), whatever the sign of S (S ≻ 0: a standard CARE; S = 0, R = εI: a Lyapunov equation;
otherwise an H∞-type equation).

How: NumPy's eigenvectors of the Hamiltonian's stable eigenvalues give P to a few digits (P = U₂U₁⁻¹), and
Newton's method polishes it (:func:`polish`): the residual of eq. 21 is evaluated in mpmath (186 bits, from the
exact double inputs), each correction solves the linearised (Lyapunov) equation in double, each step gains about
13 digits, and the result is rounded once: the correctly rounded stabilizing solution, the same bits on every CPU
(LAPACK alone differs between CPUs in the last bits, and P reaches generated files). Should the steps not converge
(an ill-conditioned equation), SciPy's dedicated solvers (CARE, Lyapunov, ordered Schur form) give the start
instead. No SciPy import on the usual path (it costs 0.25 s of every command's start).
"""

from __future__ import annotations

import logging

import numpy as np

from armgen.derive.errors import InputError
from armgen.derive.exactmath import to_double

_MP_BITS = 186       # working precision of the Newton polish (53 + 133 guard bits)
_NEWTON_STEPS = 8    # at most; 3 suffice from a LAPACK solution of a well-conditioned equation


def _describe(eps, R, Q) -> str:
    return (f"epsilon = {eps:g}, R = diag({', '.join(f'{r:g}' for r in np.diag(R))}), "
            f"Q = diag({', '.join(f'{x:g}' for x in np.diag(Q))})")


def riccati_residual(A, B, Q, R, eps, P) -> float:
    """Relative residual ‖AᵀP + PA + Q + PB(ε⁻¹I − R⁻¹)BᵀP‖ / (‖Q‖ + ‖AᵀP‖ + ‖PBSBᵀP‖)."""
    S = np.linalg.inv(R) - np.eye(R.shape[0]) / eps
    quad = P @ B @ S @ B.T @ P
    res = A.T @ P + P @ A + Q - quad
    return float(np.linalg.norm(res) / (np.linalg.norm(Q) + 2 * np.linalg.norm(A.T @ P) + np.linalg.norm(quad)))


_SOLVED: dict[tuple, np.ndarray] = {}   # (inputs' bytes, exact) -> P: a study's P is asked for several times
_SOLVED_MAX = 64


def solve_riccati(A, B, Q, R, eps, *, tol: float = 1e-8, exact: bool = True) -> np.ndarray:
    """The symmetric positive definite stabilizing solution P of eq. 21.

    ``exact`` (default): correctly rounded, the same bits on every CPU (:func:`polish`; what reaches generated
    files). ``exact=False``: Newton's steps in double only (a sweep point's P, which no file records): equal to
    the correctly rounded P to a few ulps, and 10–100x cheaper for six joints. Results are remembered per inputs
    (validation, layout and values of one study ask for the same P).

    Raises :class:`InputError` naming ε, R and Q when the Hamiltonian has eigenvalues on the imaginary
    axis, the stabilizing solution is not positive definite, or the residual exceeds ``tol``.
    """
    A, B, Q, R = (np.asarray(M, dtype=float) for M in (A, B, Q, R))
    key = (A.tobytes(), A.shape, B.tobytes(), B.shape, Q.tobytes(), R.tobytes(), R.shape, float(eps), tol, exact)
    hit = _SOLVED.get(key)
    if hit is not None:
        return hit.copy()
    P = _checked_solve(A, B, Q, R, eps, tol, exact)
    if len(_SOLVED) >= _SOLVED_MAX:
        _SOLVED.clear()
    _SOLVED[key] = P.copy()
    return P


def _checked_solve(A, B, Q, R, eps, tol, exact) -> np.ndarray:
    n2, m = B.shape
    eps = float(eps)
    what = _describe(eps, R, Q)
    for label, M in (("A", A), ("B", B), ("Q", Q), ("R", R), ("epsilon", np.array(eps))):
        if not np.all(np.isfinite(M)):
            raise InputError(f"eq. 21: {label} has entries that are not finite (NaN or inf) for {what}",
                             field="design")
    if eps <= 0:
        raise InputError(f"eq. 21 needs epsilon > 0 ({what})", field="design")
    with np.errstate(all="ignore"):  # overflow is detected below, not reported as a warning
        return _solve(A, B, Q, R, eps, m, what, tol, exact)


def _solve(A, B, Q, R, eps, m, what, tol, exact) -> np.ndarray:
    newton = _newton if exact else _newton_double
    try:
        S = np.linalg.inv(R) - np.eye(m) / eps
        if not np.all(np.isfinite(S)):
            raise InputError(f"eq. 21: R⁻¹ − ε⁻¹ I overflows for {what}", field="design")
        P, converged = newton(A, B, Q, R, eps, _stable_subspace_solution(A, B @ S @ B.T, Q, what))
        if not converged:  # an ill-conditioned equation: the dedicated solvers' start, then the steps again
            P, converged = newton(A, B, Q, R, eps, _scipy_solution(A, B, Q, R, S, what))
        if not converged and exact:
            logging.getLogger("armgen").warning(
                "eq. 21: Newton's steps did not converge for %s; P is LAPACK's solution (its last bits may differ "
                "between CPUs)", what)
    except InputError:
        raise
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InputError(f"eq. 21 has no stabilizing solution for {what} ({exc})", field="design") from None
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)):
        raise InputError(f"the solution of eq. 21 is not finite for {what}: the numbers are out of range",
                         field="design")
    eig = np.linalg.eigvalsh(P)
    if eig[0] <= 0:
        raise InputError(f"the stabilizing solution of eq. 21 is not positive definite for {what} "
                         f"(smallest eigenvalue {eig[0]:.3g}); choose a larger epsilon or a smaller R", field="design")
    res = riccati_residual(A, B, Q, R, eps, P)
    if not res <= tol:  # NaN fails too
        raise InputError(f"eq. 21 solved with relative residual {res:.2g} > {tol:g} for {what}", field="design")
    return P


def polish(A, B, Q, R, eps, P0) -> np.ndarray:
    """The correctly rounded solution of eq. 21 nearest to ``P0`` (a stabilizing solution from LAPACK).

    Newton's method on F(P) = AᵀP + PA + Q − P W P, W = B (R⁻¹ − ε⁻¹ I) Bᵀ: F is evaluated in mpmath at
    186 bits from the exact double inputs, the step Δ from the Lyapunov equation (A − W P)ᵀ Δ + Δ (A − W P) = −F
    in double (A − W P is stable at the stabilizing solution). P is kept in mpmath between steps and rounded to
    doubles once at the end, so LAPACK's last-bit differences between CPUs do not reach the result; entries below
    1e-30 of ‖P‖ (beyond the accuracy reached) are exactly zero. Returns ``P0``
    unchanged when the steps do not converge (an ill-conditioned equation: the residual check still applies).
    """
    return _newton(A, B, Q, R, eps, P0)[0]


def _newton(A, B, Q, R, eps, P0) -> tuple[np.ndarray, bool]:
    """:func:`polish` and whether its steps converged."""
    P0 = 0.5 * (P0 + P0.T)
    if not np.all(np.isfinite(P0)):
        return P0, False
    m2 = P0.shape[0]
    eye = np.eye(m2)
    import mpmath   # imported when eq. 21 is solved, not when this module is (a warm run never solves it)
    with mpmath.workprec(_MP_BITS):
        mat = lambda M: mpmath.matrix([[mpmath.mpf(float(x)) for x in row] for row in M])  # noqa: E731
        Am, Bm, Qm = mat(A), mat(B), mat(Q)
        Sm = mpmath.inverse(mat(R)) - mpmath.eye(R.shape[0]) / mpmath.mpf(float(eps))
        Wm = Bm * Sm * Bm.T
        Wd = np.array(Wm.tolist(), dtype=float)
        Pm = mat(P0)
        tiny = mpmath.mpf(2) ** (-_MP_BITS + 40) * max(1.0, float(np.max(np.abs(P0))))
        for _ in range(_NEWTON_STEPS):
            F = Am.T * Pm + Pm * Am + Qm - Pm * Wm * Pm
            F = (F + F.T) / 2
            Acl = A - Wd @ np.array(Pm.tolist(), dtype=float)
            # (A − W P)ᵀ Δ + Δ (A − W P) = −F as one linear system on the row-major entries of Δ
            K = np.kron(Acl.T, eye) + np.kron(eye, Acl.T)
            delta = np.linalg.solve(K, -np.array(F.tolist(), dtype=float).ravel()).reshape(m2, m2)
            if not np.all(np.isfinite(delta)):
                return P0, False
            delta = 0.5 * (delta + delta.T)
            Pm = Pm + mat(delta)
            if float(np.max(np.abs(delta))) <= tiny:
                # an entry below the accuracy reached is zero (e.g. the couplings of decoupled joints, left at
                # 1e-67 by the steps: their bits would depend on where the steps started)
                floor = mpmath.mpf(10) ** -30 * mpmath.mnorm(Pm, 1)
                return np.array([[0.0 if abs(Pm[i, j]) <= floor else to_double(Pm[i, j]) for j in range(m2)]
                                 for i in range(m2)]), True
    return P0, False


def _newton_double(A, B, Q, R, eps, P0, steps: int = 12) -> tuple[np.ndarray, bool]:
    """Newton's steps on eq. 21 in double precision from ``P0`` (the residual in double too): P to a few ulps,
    and whether the steps converged."""
    P = 0.5 * (P0 + P0.T)
    if not np.all(np.isfinite(P)):
        return P, False
    m2 = P.shape[0]
    eye = np.eye(m2)
    W = B @ (np.linalg.inv(R) - np.eye(R.shape[0]) / eps) @ B.T
    for _ in range(steps):
        F = A.T @ P + P @ A + Q - P @ W @ P
        Acl = A - W @ P
        delta = np.linalg.solve(np.kron(Acl.T, eye) + np.kron(eye, Acl.T), -(0.5 * (F + F.T)).ravel()).reshape(m2, m2)
        if not np.all(np.isfinite(delta)):
            return P0, False
        P = P + 0.5 * (delta + delta.T)
        if np.max(np.abs(delta)) <= 4 * np.finfo(float).eps * max(1.0, np.max(np.abs(P))):
            return P, True
    return P, bool(riccati_residual(A, B, Q, R, eps, P) <= 1e-12)


def _stable_subspace_solution(A, W, Q, what) -> np.ndarray:
    """P = U₂ U₁⁻¹ from eigenvectors of H = [[A, −W], [−Q, −Aᵀ]] of its eigenvalues with negative real part:
    the stabilizing solution to a few digits, a starting point for :func:`polish` (NumPy only, no SciPy)."""
    n = A.shape[0]
    H = np.block([[A, -W], [-Q, -A.T]])
    ev, V = np.linalg.eig(H)
    if np.min(np.abs(ev.real)) <= 1e-9 * max(1.0, np.max(np.abs(ev))):
        raise InputError(f"the Hamiltonian of eq. 21 has eigenvalues on the imaginary axis for {what}: "
                         "no stabilizing solution; choose a larger epsilon or a smaller R", field="design")
    stable = ev.real < 0
    if int(stable.sum()) != n:
        raise InputError(f"eq. 21: the Hamiltonian has {int(stable.sum())} stable eigenvalues, expected {n}, for "
                         f"{what}", field="design")
    U = V[:, stable]
    return np.real(np.linalg.solve(U[:n].T, U[n:].T).T)


def _scipy_solution(A, B, Q, R, S, what) -> np.ndarray:
    """The stabilizing solution by SciPy's dedicated solvers (docs/conventions.md §4): a CARE when
    S = R⁻¹ − ε⁻¹ I ≻ 0, a Lyapunov equation when S = 0, else the ordered Schur form of the Hamiltonian."""
    import scipy.linalg as sla
    s_eig = np.linalg.eigvalsh(0.5 * (S + S.T))
    if np.max(np.abs(s_eig)) <= 1e-14 * max(1.0, float(np.max(np.abs(np.linalg.inv(R))))):
        return sla.solve_continuous_lyapunov(A.T, -Q)  # AᵀP + PA = −Q
    if s_eig[0] > 0:
        return sla.solve_continuous_are(A, B, Q, np.linalg.inv(S))
    return _hamiltonian_solution(A, B @ S @ B.T, Q, what)


def _hamiltonian_solution(A, W, Q, what) -> np.ndarray:
    """P from the stable invariant subspace of H = [[A, −W], [−Q, −Aᵀ]] (ordered real Schur form)."""
    n = A.shape[0]
    H = np.block([[A, -W], [-Q, -A.T]])
    ev = np.linalg.eigvals(H)
    if np.min(np.abs(ev.real)) <= 1e-9 * max(1.0, np.max(np.abs(ev))):
        raise InputError(f"the Hamiltonian of eq. 21 has eigenvalues on the imaginary axis for {what}: "
                         "no stabilizing solution; choose a larger epsilon or a smaller R", field="design")
    import scipy.linalg as sla
    T, U, sdim = sla.schur(H, output="real", sort="lhp")
    if sdim != n:
        raise InputError(f"eq. 21: the Hamiltonian has {sdim} stable eigenvalues, expected {n}, for {what}",
                         field="design")
    U11, U21 = U[:n, :n], U[n:, :n]
    return np.linalg.solve(U11.T, U21.T).T  # P = U21 U11⁻¹

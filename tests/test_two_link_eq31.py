"""The derived two-link dynamics equal the paper's eq. 31, written by hand here (docs/conventions.md §3, with the
G1 erratum: cos q1, not cos q2)."""

import numpy as np

G = 9.81
M1, R1, M2, R2 = 1.0, 1.0, 1.5, 0.8  # two_link_paper


def eq31(q, dq):
    q1, q2 = q
    c2, s2 = np.cos(q2), np.sin(q2)
    D11 = (M1 + M2) * R1**2 + M2 * R2**2 + 2 * M2 * R1 * R2 * c2
    D12 = M2 * R2**2 + M2 * R1 * R2 * c2
    D = np.array([[D11, D12], [D12, M2 * R2**2]])
    C12 = M2 * R1 * R2 * s2
    C = np.array([[-C12 * dq[1], -C12 * (dq[0] + dq[1])], [C12 * dq[0], 0.0]])
    Gv = np.array([((M1 + M2) * R1 * np.cos(q1) + M2 * R2 * np.cos(q1 + q2)) * G,
                   M2 * R2 * np.cos(q1 + q2) * G])
    F = 10.0 * dq + 80.0 * np.tanh(dq / 0.01)
    return D, C, Gv, F


def rel(a, b):
    b = np.asarray(b, dtype=float)
    a = np.asarray(a, dtype=float).reshape(b.shape)
    return np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))


def test_two_link_matches_eq31_at_random_states(paper_functions, rng):
    f = paper_functions
    for _ in range(200):
        q, dq, tau = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-50, 50, 2)
        D, C, Gv, F = eq31(q, dq)
        assert rel(f["mass"](q), D) <= 1e-12
        assert rel(f["coriolis"](q, dq), C) <= 1e-12
        assert rel(f["gravity"](q), Gv) <= 1e-12
        assert rel(f["friction"](dq), F) <= 1e-12
        ddq = np.linalg.solve(D, tau - C @ dq - Gv - F)
        assert rel(f["fdyn"](q, dq, tau), ddq) <= 1e-12
        assert rel(f["idyn"](q, dq, ddq), tau) <= 1e-12


def test_parameter_variants_take_p_and_change_with_it(paper_functions, rng):
    f = paper_functions
    p = f.p_value.copy()
    q = rng.uniform(-1, 1, 2)
    assert rel(f["mass_p"](q, p), f["mass"](q)) <= 1e-14
    p[f.params.index("link2.mass")] *= 2.0  # doubling m2 doubles D22 = m2 r2^2
    assert abs(float(f["mass_p"](q, p)[1, 1]) - 2 * M2 * R2**2) <= 1e-12

"""The 625-rule basis: Kronecker form equals the direct formula (8); log-sum-exp keeps it finite."""

import casadi as ca
import numpy as np

from armgen.derive.control.fuzzy import basis, basis_direct

C = (-1.0, -0.5, 0.0, 0.5, 1.0)
SIGMA = 0.2124


def kron_basis(z):
    zs = ca.MX.sym("z", len(z))
    return np.asarray(ca.Function("xi", [zs], [basis(zs, C, SIGMA)])(z)).ravel()


def test_kronecker_basis_equals_formula_8(rng):
    for _ in range(50):
        z = rng.uniform(-1.5, 1.5, 4)
        xi = kron_basis(z)
        ref = basis_direct(z, C, SIGMA)
        assert xi.shape == (625,)
        assert np.max(np.abs(xi - ref)) <= 1e-12 * max(1.0, ref.max())


def test_first_input_varies_slowest():
    # z1 at the NB centre, the rest at PB: all weight on rule (0, 4, 4, 4) = 0*125 + 4*25 + 4*5 + 4
    xi = kron_basis(np.array([-1.0, 1.0, 1.0, 1.0]))
    assert int(np.argmax(xi)) == 124


def test_far_inputs_stay_finite_where_formula_8_gives_nan():
    z = np.array([40.0, -60.0, 0.1, 35.0])
    with np.errstate(invalid="ignore"):
        assert np.isnan(basis_direct(z, C, SIGMA)).all()
    xi = kron_basis(z)
    assert np.all(np.isfinite(xi)) and abs(xi.sum() - 1.0) <= 1e-12
    # far out, every input's weight sits on its nearest label
    assert int(np.argmax(xi)) == 4 * 125 + 0 * 25 + 2 * 5 + 4


def test_the_smallest_sigma_keeps_the_law_finite_and_a_smaller_one_does_not():
    """fuzzy.sigma's lower limit (derive/study.py: MIN_SIGMA): at it the basis and its derivatives stay finite for
    inputs up to 1e12 from a centre; at 1e-160 (refused) the derivatives are NaN already at the centres."""
    from armgen.derive.control.fuzzy import basis_derivatives
    from armgen.derive.study import MIN_SIGMA
    zs = ca.MX.sym("z", 2)

    def values(sigma, z):
        f = ca.Function("f", [zs], [basis(zs, C, sigma), *basis_derivatives(zs, C, sigma)])
        return np.concatenate([np.asarray(v).ravel() for v in f(z)])

    for z in ([0.0, 0.0], [0.3, -0.7], [1e12, -1e12], [0.25, 1.0 + 1e-9]):
        assert np.all(np.isfinite(values(MIN_SIGMA, np.array(z)))), z
    assert not np.all(np.isfinite(values(1e-160, np.array([0.0, 0.0]))))

"""armgen.derive.exactmath: correctly rounded elementary functions (checked against mpmath at 300 bits, and within
one ulp of the machine's libm)."""

import math

import mpmath
import numpy as np

from armgen.derive import exactmath


def _nearest(fn, x):
    with mpmath.workprec(300):
        v = fn(mpmath.mpf(x))
        lo = float(v)  # mpmath truncates toward zero; the nearest double is this one or the next away from zero
        hi = math.nextafter(lo, math.copysign(math.inf, lo))
        return lo if abs(v - lo) <= abs(hi - v) else hi


def test_correctly_rounded_against_300_bits():
    rng = np.random.default_rng(3)
    xs = list(rng.uniform(-20, 20, 300)) + [1e-20, -1e-12, math.pi / 2, 2.5e-8]
    for x in map(float, xs):
        assert exactmath.cos(x) == _nearest(mpmath.cos, x)
        assert exactmath.sin(x) == _nearest(mpmath.sin, x)
        assert exactmath.exp(x) == _nearest(mpmath.exp, x)
        assert exactmath.expm1(x) == _nearest(mpmath.expm1, x)
        assert math.isclose(exactmath.exp(x), math.exp(x), rel_tol=3e-16)
    for x in map(float, rng.uniform(1e-6, 1e6, 100)):
        assert exactmath.log(x) == _nearest(mpmath.log, x)


def test_geometric_grid_has_exact_ends_and_equal_ratios():
    g = exactmath.geometric(1e5, 1e7, 3)
    assert g == [1e5, 1e6, 1e7]
    g = exactmath.geometric(0.05, 0.5, 7)
    assert g[0] == 0.05 and g[-1] == 0.5 and len(g) == 7
    ratios = np.array(g[1:]) / np.array(g[:-1])
    assert np.allclose(ratios, 10 ** (1 / 6), rtol=1e-15)
    assert exactmath.geometric(2.0, 2.0, 1) == [2.0]


def test_a_signed_zero_keeps_its_sign_whatever_came_before():
    for first, second in ((0.0, -0.0), (-0.0, 0.0)):
        for f in (exactmath.sin, exactmath.expm1):
            f(first)
            assert math.copysign(1.0, f(second)) == math.copysign(1.0, second), (f.__name__, first, second)

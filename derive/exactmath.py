"""Correctly rounded elementary functions for numbers that reach generated files.

Generated files must be byte-identical on every CPU. IEEE 754 makes + − × ÷ and √ of doubles correctly rounded
everywhere, but not the transcendental functions: libm, NumPy's SIMD kernels and BLAS/LAPACK choose code paths by
CPU (FMA, AVX2, AVX-512) and may differ in the last bit. Every constant that armgen computes at generation time
through a transcendental function (cos and sin of DH angles and roll–pitch–yaw, the exponentials of the exported
adaptation law and fuzzy memberships, the values of log-spaced sweep axes) goes through this module instead: mpmath
evaluates it with 40 guard digits and rounds once to the nearest double, so the result is the correctly rounded value on
every machine (a true value within 1e-40 of a rounding boundary is the only way to get a different bit, and it does not
occur in practice).
"""

from __future__ import annotations

from functools import lru_cache

_PRECISION = 186  # bits: 53 + 133 guard bits (40 decimal digits)


def _mp():
    import mpmath   # imported on first use
    return mpmath


def to_double(x) -> float:
    """The double nearest to the mpmath number ``x`` (ties to even; ``float(x)`` would truncate)."""
    from mpmath.libmp import round_nearest, to_float
    return to_float(_mp().mpf(x)._mpf_, rnd=round_nearest)


def _rounded(name: str, x: float) -> float:
    # exact without mpmath (so a warm run on an arm whose DH angles are all 0, the paper's, never imports it:
    # about 50 ms): cos, exp of ±0 are 1; sin, expm1 of ±0 are that zero; log 1 is 0
    x = float(x)
    if x == 0.0 and name in ("cos", "exp"):
        return 1.0
    if x == 0.0 and name in ("sin", "expm1"):
        return x
    if x == 1.0 and name == "log":
        return 0.0
    return _evaluated(name, x)


@lru_cache(maxsize=4096)   # a URDF repeats its angles, a study loads it twice; ±0 differ only in sin, expm1 (above)
def _evaluated(name: str, x: float) -> float:
    mpmath = _mp()
    with mpmath.workprec(_PRECISION):
        return to_double(getattr(mpmath, name)(mpmath.mpf(x)))


def cos(x: float) -> float:
    """cos(x) of a double x (rad), correctly rounded to a double."""
    return _rounded("cos", x)


def sin(x: float) -> float:
    """sin(x) of a double x (rad), correctly rounded to a double."""
    return _rounded("sin", x)


def exp(x: float) -> float:
    """e^x of a double x, correctly rounded to a double (0.0 on underflow, inf above the double range)."""
    return _rounded("exp", x)


def expm1(x: float) -> float:
    """e^x − 1 of a double x without cancellation for small |x|, correctly rounded to a double."""
    return _rounded("expm1", x)


def log(x: float) -> float:
    """Natural logarithm of a double x > 0, correctly rounded to a double."""
    return _rounded("log", x)


def geometric(low: float, high: float, count: int) -> list[float]:
    """``count`` values from ``low`` to ``high`` (both > 0, exactly these at the ends) in equal ratios, each
    correctly rounded: low · (high/low)^(k/(count − 1)). Unlike ``numpy.geomspace`` (SIMD log/exp) the same bits
    on every CPU."""
    if count == 1:
        return [float(low)]
    mpmath = _mp()
    with mpmath.workprec(_PRECISION):
        lo, ratio = mpmath.mpf(float(low)), mpmath.mpf(float(high)) / mpmath.mpf(float(low))
        inner = [to_double(lo * ratio ** (mpmath.mpf(k) / (count - 1))) for k in range(1, count - 1)]
    return [float(low), *inner, float(high)]

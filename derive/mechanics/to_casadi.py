"""SymPy → CasADi SX by a memoised tree walk (no strings, no ``eval``).

Identical SymPy subtrees map to one SX node, so the translation shares common subexpressions
the way CSE would.
"""

from __future__ import annotations

import casadi as ca
import sympy as sp

from armgen.derive.errors import ArmgenError

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.tanh: ca.tanh, sp.exp: ca.exp, sp.log: ca.log,
    sp.Abs: ca.fabs, sp.sign: ca.sign, sp.asin: ca.asin, sp.acos: ca.acos, sp.atan: ca.atan,
    sp.sinh: ca.sinh, sp.cosh: ca.cosh,
}


class SympyToCasadi:
    """Translate SymPy expressions into CasADi SX over a fixed symbol → SX mapping."""

    def __init__(self, mapping: dict[sp.Symbol, ca.SX]):
        self.memo: dict[sp.Basic, ca.SX] = dict(mapping)

    def __call__(self, expr) -> ca.SX:
        """Translate one expression (SymPy scalar, int or float)."""
        if not isinstance(expr, sp.Basic):
            return ca.SX(float(expr))
        hit = self.memo.get(expr)
        if hit is not None:
            return hit
        out = self._walk(expr)
        self.memo[expr] = out
        return out

    def _walk(self, e: sp.Basic) -> ca.SX:
        if e.is_Number:
            return ca.SX(float(e))
        if e.is_Symbol:
            raise ArmgenError(f"internal: SymPy symbol {e} has no CasADi counterpart")
        if e.is_Add:
            terms = [self(a) for a in e.args]
            out = terms[0]
            for t in terms[1:]:
                out = out + t
            return out
        if e.is_Mul:
            factors = [self(a) for a in e.args]
            out = factors[0]
            for f in factors[1:]:
                out = out * f
            return out
        if e.is_Pow:
            base, ex = e.args
            b = self(base)
            if ex.is_Integer:
                k = int(ex)
                if k == 2:
                    return b * b
                if k == -1:
                    return 1 / b
                if k == -2:
                    return 1 / (b * b)
                return ca.constpow(b, k)
            if ex == sp.Rational(1, 2):
                return ca.sqrt(b)
            return ca.power(b, self(ex))
        fn = _UNARY.get(e.func)
        if fn is not None:
            return fn(self(e.args[0]))
        raise ArmgenError(f"internal: no CasADi translation for SymPy {e.func.__name__}")

    def matrix(self, M) -> ca.SX:
        """Translate a SymPy matrix (or list of rows/entries) into a dense SX matrix."""
        M = sp.Matrix(M)
        out = ca.SX(M.rows, M.cols)
        for i in range(M.rows):
            for j in range(M.cols):
                out[i, j] = self(M[i, j])
        return out

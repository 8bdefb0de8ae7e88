"""A small C emitter for CasADi SX Functions, in double or single precision.

CasADi's own code generator writes double literals and double math calls (``sin``, ``exp``) even
with ``casadi_real=float``, which is double code behind a typedef. This emitter walks the SX
algorithm (``Function.n_instructions``, ``instruction_id/input/output/constant``) and writes one
``static void`` C function per SX Function with

- real single-precision code for ``precision="float"`` (literals ``1.5f``, ``sinf``, ``expf``, ...),
- one local scalar per work-vector slot (the compiler keeps them in registers), no heap, no globals,
- inputs and outputs as dense arrays named after the Function's ``name_in`` / ``name_out``.

Only the operations the dynamics and controller expressions need are supported; any other raises
``NotImplementedError`` naming the operation (never silently wrong code).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

PRECISIONS = ("double", "float")

# binary operators written infix
_INFIX = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_CMP = {ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "==", ca.OP_NE: "!="}
# unary math functions: op -> C99 double name (float: name + "f")
_UNARY_FN = {ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_EXP: "exp", ca.OP_LOG: "log",
             ca.OP_SQRT: "sqrt", ca.OP_FABS: "fabs", ca.OP_TANH: "tanh", ca.OP_SINH: "sinh", ca.OP_COSH: "cosh",
             ca.OP_ASIN: "asin", ca.OP_ACOS: "acos", ca.OP_ATAN: "atan", ca.OP_FLOOR: "floor", ca.OP_CEIL: "ceil",
             ca.OP_EXPM1: "expm1", ca.OP_LOG1P: "log1p", ca.OP_ERF: "erf", ca.OP_ASINH: "asinh",
             ca.OP_ACOSH: "acosh", ca.OP_ATANH: "atanh"}
_BINARY_FN = {ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow", ca.OP_FMIN: "fmin", ca.OP_FMAX: "fmax",
              ca.OP_ATAN2: "atan2", ca.OP_FMOD: "fmod", ca.OP_COPYSIGN: "copysign", ca.OP_HYPOT: "hypot"}
_NON_FLOP = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ASSIGN}
_OP_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}
FLT_MAX = 3.4028234663852886e38
FLT_MIN = 1.1754943508222875e-38       # the smallest normal float
FLT_TRUE_MIN = 1.401298464324817e-45   # the smallest subnormal float: anything below rounds to 0


def c_literal(value: float, precision: str) -> str:
    """A C literal of ``value``: shortest round-trip double repr, with an ``f`` suffix for float.

    Raises ValueError for non-finite values and, in float mode, for values outside the float range or
    non-zero values so small that they round to 0.
    """
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"cannot emit the non-finite constant {v!r}")
    text = repr(v)
    if "e" not in text and "." not in text:
        text += ".0"
    if precision == "float":
        if abs(v) > FLT_MAX:
            raise ValueError(f"constant {v!r} is outside the float range")
        if 0 < abs(v) < FLT_TRUE_MIN / 2:
            raise ValueError(f"constant {v!r} rounds to 0 in float")
        return text + "f"
    return text


def c_math(name: str, precision: str) -> str:
    """The C99 math function ``name`` for the precision (``sin`` → ``sinf`` for float)."""
    return name + "f" if precision == "float" else name


@dataclass
class Emitted:
    """A C function emitted from an SX Function: its definition and its floating-point operation count."""

    name: str
    code: str
    flops: int
    calls: dict[str, int]


def count_flops(fn: ca.Function) -> int:
    """Arithmetic operations of an SX Function's algorithm (one per instruction that is not an
    input, output, constant or copy; a math call such as ``exp`` counts as one)."""
    return sum(1 for k in range(fn.n_instructions()) if fn.instruction_id(k) not in _NON_FLOP)


def emit_function(fn: ca.Function, name: str, precision: str, real: str, storage: str = "static ") -> Emitted:
    """C definition ``void name(const real *in0, ..., real *out0, ...)`` of the SX Function ``fn``.

    Inputs are read densely (entry ``k`` of input ``i`` is ``in_i[k]``, column-major as in CasADi);
    outputs must be dense (every entry written). ``real`` is the C type name used for scalars.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}")
    if not fn.is_a("SXFunction"):
        raise TypeError(f"{fn.name()} is not an SX Function (expand it first)")
    for i in range(fn.n_in()):
        if not fn.sparsity_in(i).is_dense():
            raise ValueError(f"input {fn.name_in(i)} of {fn.name()} must be dense")
    for i in range(fn.n_out()):
        if not fn.sparsity_out(i).is_dense():
            raise ValueError(f"output {fn.name_out(i)} of {fn.name()} must be dense (use casadi.densify)")
    ins, outs = fn.name_in(), fn.name_out()
    lines: list[str] = []
    used_in: set[int] = set()
    used_w: set[int] = set()
    calls: dict[str, int] = {}
    flops = 0

    def w(k: int) -> str:
        used_w.add(k)
        return f"w{k}"

    def call(fname: str) -> str:
        c = c_math(fname, precision)
        calls[c] = calls.get(c, 0) + 1
        return c

    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        i_in, i_out = fn.instruction_input(k), fn.instruction_output(k)
        if op not in _NON_FLOP:
            flops += 1
        if op == ca.OP_INPUT:
            used_in.add(i_in[0])
            rhs = f"{ins[i_in[0]]}[{i_in[1]}]"
            lines.append(f"{w(i_out[0])} = {rhs};")
            continue
        if op == ca.OP_OUTPUT:
            lines.append(f"{outs[i_out[0]]}[{i_out[1]}] = {w(i_in[0])};")
            continue
        if op == ca.OP_CONST:
            rhs = c_literal(fn.instruction_constant(k), precision)
        elif op == ca.OP_ASSIGN:
            rhs = w(i_in[0])
        elif op in _INFIX:
            rhs = f"{w(i_in[0])} {_INFIX[op]} {w(i_in[1])}"
        elif op == ca.OP_NEG:
            rhs = f"-{w(i_in[0])}"
        elif op == ca.OP_SQ:
            rhs = f"{w(i_in[0])} * {w(i_in[0])}"
        elif op == ca.OP_TWICE:
            rhs = f"{w(i_in[0])} + {w(i_in[0])}"
        elif op == ca.OP_INV:
            rhs = f"{c_literal(1.0, precision)} / {w(i_in[0])}"
        elif op in _UNARY_FN:
            rhs = f"{call(_UNARY_FN[op])}({w(i_in[0])})"
        elif op in _BINARY_FN:
            rhs = f"{call(_BINARY_FN[op])}({w(i_in[0])}, {w(i_in[1])})"
        elif op == ca.OP_SIGN:
            a, one, zero = w(i_in[0]), c_literal(1.0, precision), c_literal(0.0, precision)
            rhs = f"({a} > {zero} ? {one} : ({a} < {zero} ? -{one} : {a}))"
        elif op in _CMP:
            one, zero = c_literal(1.0, precision), c_literal(0.0, precision)
            rhs = f"({w(i_in[0])} {_CMP[op]} {w(i_in[1])} ? {one} : {zero})"
        elif op == ca.OP_IF_ELSE_ZERO:
            zero = c_literal(0.0, precision)
            rhs = f"({w(i_in[0])} != {zero} ? {w(i_in[1])} : {zero})"
        else:
            raise NotImplementedError(f"{fn.name()}: CasADi operation {_OP_NAMES.get(op, op)} is not supported "
                                      "by the C emitter")
        lines.append(f"{w(i_out[0])} = {rhs};")

    params = [f"const {real} *{ins[i]}" for i in range(fn.n_in())] + [f"{real} *{outs[i]}" for i in range(fn.n_out())]
    body = []
    for i in range(fn.n_in()):
        if i not in used_in:
            body.append(f"(void){ins[i]};")
    if used_w:
        decl = sorted(used_w)
        for j in range(0, len(decl), 12):
            body.append(f"{real} " + ", ".join(f"w{x}" for x in decl[j:j + 12]) + ";")
    body += lines
    code = f"{storage}void {name}({', '.join(params)})\n{{\n" + "".join(f"  {ln}\n" for ln in body) + "}\n"
    return Emitted(name, code, flops, calls)

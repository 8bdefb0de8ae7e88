"""Benchmark of code generation: generated C size and gcc compile time per function set.

Run:  python benchmarks/bench_codegen.py [--quick] [--flags -O2]
Prints a table and writes benchmarks/results/codegen.json.

Function sets:
- ``<robot>``: the twelve dynamics functions of each shipped paper robot;
- ``fuzzy625_mx`` / ``fuzzy625_sx``: a stand-in for the adaptive fuzzy part of the closed loop (SPEC §5:
  5 Gaussian labels on 4 inputs, the 625-rule Kronecker basis ξ, ρ = Θ̂ᵀξ, dΘ̂/dt = −λΘ̂ + l ξ ‖s‖), its
  right-hand side and Jacobian, as MX (matrix operations) and SX-expanded (``Function.expand()``);
- ``<study>_<scheme>`` (MX) and, unless --quick, ``<study>_<scheme>_sx`` (expanded): the closed loops of
  the paper's study with their Jacobians, when ``armgen.derive.closed_loop`` is available.

Sizes are bytes of generated .c + .h; compile time is the wall time of one ``cc <flags> -fPIC -shared``
(a single run, 2-core machine: read it as an order of magnitude).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

from armgen.derive import codegen
from armgen.runtime import compiled

RESULTS = Path(__file__).resolve().parent / "results" / "codegen.json"
SIGMA, CENTRES = 0.2124, (-1.0, -0.5, 0.0, 0.5, 1.0)


def fuzzy_standin(kind: str) -> list[ca.Function]:
    """rhs(t, x, p) of a 629-state fuzzy adaptation stand-in, x = [Θ̂ (625); s-like state (4)], and its jacobian."""
    sym = ca.MX if kind == "mx" else ca.SX
    theta, z, t = sym.sym("theta", 625), sym.sym("z", 4), sym.sym("t")
    p = sym.sym("p", 3)  # lambda, l, eps
    xi = None
    c = ca.DM(CENTRES)
    for i in range(4):
        a = -((z[i] - c) ** 2) / (2 * SIGMA**2)
        a = a - ca.mmax(a)  # log-sum-exp normalisation (SPEC §5)
        m = ca.exp(a) / ca.sum1(ca.exp(a))
        xi = m if xi is None else ca.kron(xi, m)
    rho = ca.dot(theta, xi)
    s = z
    u = rho * ca.tanh(rho * s / p[2])
    dtheta = -p[0] * theta + p[1] * xi * ca.norm_2(s)
    dz = -z - u + ca.sin(t)
    x = ca.vertcat(theta, z)
    rhs = ca.Function(f"fuzzy625_{kind}_rhs", [t, x, p], [ca.vertcat(dtheta, dz)], ["t", "x", "p"], ["ode"])
    if kind == "sx":
        # build as MX and expand, as a closed-loop author would
        return codegen.with_jacobian(rhs)
    return codegen.with_jacobian(rhs)


def robot_sets() -> dict[str, list[ca.Function]]:
    from armgen.derive.dynamics import build_functions
    from armgen.derive.robot import load_robot
    out = {}
    for name in ("two_link_paper", "two_link_paper_nominal"):
        out[name] = list(build_functions(load_robot(name)).functions.values())
    return out


def closed_loop_sets(quick: bool) -> dict[str, list[ca.Function]]:
    try:
        from armgen.derive.closed_loop import build_closed_loop
        from armgen.derive.study import load_study
    except ImportError:
        return {}
    study = load_study("paper")
    out = {}
    for scheme in study.schemes:
        cl = build_closed_loop(study, scheme)
        fs = codegen.with_jacobian(cl.rhs)
        out[cl.name] = fs
        if not quick:
            try:
                ex = cl.rhs.expand()
            except RuntimeError:
                continue
            out[f"{cl.name}_sx"] = codegen.with_jacobian(
                ca.Function(f"{cl.name}_sx_rhs", [ex.mx_in(k) if False else ex.sx_in(k) for k in range(ex.n_in())],
                            ex.call([ex.sx_in(k) for k in range(ex.n_in())]), ex.name_in(), ex.name_out()))
    return out


def measure(name: str, fns: list[ca.Function], flags: list[str], workdir: Path) -> dict:
    folder = workdir / name
    t0 = time.perf_counter()
    gen = codegen.generate(folder, fns, name=name)
    t_gen = time.perf_counter() - t0
    size = codegen.c_size(folder)
    t0 = time.perf_counter()
    compiled.build_library(gen.c_sources, folder / f"lib{name}.so", flags=flags, include=[folder])
    t_cc = time.perf_counter() - t0
    kinds = sorted({("MX" if f.is_a("MXFunction") else "SX" if f.is_a("SXFunction") else f.class_name())
                    for f in fns})
    return {"set": name, "functions": len(fns), "types": "/".join(kinds), "c_bytes": size,
            "generate_s": round(t_gen, 3), "compile_s": round(t_cc, 3)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the SX-expanded closed loops (slow to compile)")
    ap.add_argument("--flags", default="-O2", help="compiler flags (default -O2)")
    ap.add_argument("--out", type=Path, default=RESULTS, help=f"JSON results (default {RESULTS})")
    args = ap.parse_args(argv)
    flags = args.flags.split()
    sets = robot_sets()
    mx = fuzzy_standin("mx")
    sets["fuzzy625_mx"] = mx
    sets["fuzzy625_sx"] = [mx[0].expand(), mx[1].expand()]
    sets.update(closed_loop_sets(args.quick))
    rows = []
    with tempfile.TemporaryDirectory(prefix="armgen-bench-") as tmp:
        for name, fns in sets.items():
            rows.append(measure(name, fns, flags, Path(tmp)))
            r = rows[-1]
            print(f"{r['set']:<28} {r['functions']:>3} fns {r['types']:<6} {r['c_bytes'] / 1024:>9.1f} KB "
                  f"gen {r['generate_s']:>7.2f} s   cc {r['compile_s']:>7.2f} s", flush=True)
    cmd = compiled.compiler_command()
    result = {"flags": flags, "compiler": compiled._compiler_identity(tuple(cmd)), "casadi": ca.__version__,
              "python": platform.python_version(), "machine": platform.machine(), "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""How the generated C grows with the joints: the robots' kernels and the closed loops built on them.

Run:  python benchmarks/bench_scaling.py [--random 2-7] [--loops paper,ur5,panda] [--no-compile]
Prints two tables and writes benchmarks/results/scaling.json.

Per shipped chain (two_link_paper, three_link_planar, puma560, ur5, panda, and the xArm7 of example-robot-data through
``benchmarks/robots/xarm7.toml``):

- ``derive_s``: the SymPy derivation and the twelve CasADi functions
  (:func:`armgen.derive.mechanics.dynamics.build_functions`);
- before — the forward dynamics expanded into scalar operations, as the loops had it: ``fdyn_sx`` (D⁻¹(τ − h) through
  CasADi's symbolic QR, :func:`armgen.derive.mechanics.dynamics.plant_acceleration`) and its (q, dq) Jacobian, in
  CasADi instructions and bytes of C;
- after — the kernels the loops call (:mod:`armgen.derive.mechanics.kernels`): instructions and bytes of C of each of
  the functions (one translation unit each), the largest unit, and ``kernels_cc_s``, the wall time of building the
  kernel library from them (the units compiled two at a time);
- ``fdyn_mx_c``: the forward dynamics and its Jacobian as MX on compiled kernels, bytes of C (externals declared).

Per shipped study in ``--loops``: for the uncompensated and ffc loops, bytes of the loop's C (rhs, CVODES Jacobian,
Newton matrix, outputs), its gcc time (kernels cached), and the integration's wall time over one period.

The growth exponent: over random URDF chains of n = 2…7 joints (``tests/urdf_chains.py``, three seeds each), the
least-squares slope of log(instructions) against log(n), before (the Jacobian of fdyn_sx) and after (the kernels'
total). The times are single runs on a shared machine: read them as orders of magnitude; sizes and instruction counts
are exact.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from _results import RESULTS, write_json  # noqa: E402

CHAINS = ["two_link_paper", "three_link_planar", "puma560", "ur5", "panda", str(HERE / "robots" / "xarm7.toml")]


def c_bytes(functions: list[ca.Function]) -> int:
    """Bytes of the C of ``functions`` in one CasADi CodeGenerator (the project's options, no header)."""
    from armgen.derive.codegen.folder import CODEGEN_OPTIONS
    with tempfile.TemporaryDirectory() as d:
        cg = ca.CodeGenerator("x.c", {**CODEGEN_OPTIONS, "with_header": False})
        for f in functions:
            cg.add(f)
        cg.generate(d + os.sep)
        return (Path(d) / "x.c").stat().st_size


def before(robot) -> dict:
    """The expanded forward dynamics and its (q, dq) Jacobian (the loops' old plant)."""
    from armgen.derive.mechanics.dynamics import plant_acceleration
    f = plant_acceleration(robot)
    q, dq, tau, p = (ca.SX.sym(nm, f.size1_in(k)) for k, nm in enumerate(f.name_in()))
    ddq = f(q, dq, tau, p)
    jac = ca.Function("fdyn_jac", [q, dq, tau, p], [ca.jacobian(ddq, ca.vertcat(q, dq))])
    return {"fdyn_sx_instructions": f.n_instructions(), "fdyn_jac_sx_instructions": jac.n_instructions(),
            "fdyn_sx_c": c_bytes([f]), "fdyn_jac_sx_c": c_bytes([jac])}


def after(robot, compile_: bool) -> dict:
    """The kernels' sizes and (compiled) build time; the MX forward dynamics on them."""
    from armgen.derive.mechanics.kernels import robot_kernels
    k = robot_kernels(robot)
    sizes = {f.name()[len(robot.name) + 1:]: c_bytes([f]) for f in k.functions()}
    out = {"kernel_instructions": {f.name()[len(robot.name) + 1:]: f.n_instructions() for f in k.functions()},
           "kernel_c": sizes, "kernel_c_max": max(sizes.values()), "kernel_c_total": sum(sizes.values())}
    if compile_:
        from armgen.runtime.kernel_library import compiled_kernels
        t0 = time.perf_counter()
        lib = compiled_kernels(robot, verbose=False)
        out["kernels_cc_s"] = time.perf_counter() - t0
        n = robot.n
        q, dq, tau, p = (ca.MX.sym(nm, m) for nm, m in (("q", n), ("dq", n), ("tau", n), ("p", lib.kernels.n_params)))
        ddq = lib.kernels.forward(q, dq, tau, p)
        fd = ca.Function("fdyn_mx", [q, dq, tau, p], [ddq, lib.kernels.forward_jacobian(q, dq, ddq, p)])
        out["fdyn_mx_c"] = c_bytes([fd])
    return out


def chain_rows(compile_: bool) -> list[dict]:
    from armgen.derive.mechanics.dynamics import robot_functions
    from armgen.derive.mechanics.robot import load_robot
    rows = []
    for ref in CHAINS:
        robot = load_robot(ref)
        t0 = time.perf_counter()
        robot_functions(robot)
        row = {"robot": robot.name, "joints": robot.n, "derive_s": time.perf_counter() - t0}
        row.update(before(robot))
        row.update(after(robot, compile_))
        rows.append(row)
        print(f"  {robot.name}: done", flush=True)
    return rows


def loop_rows(studies: list[str]) -> list[dict]:
    from armgen.derive.control.closed_loop import build_closed_loop
    from armgen.derive.study import load_study
    from armgen.runtime.compiled import compile_closed_loop
    from armgen.runtime.kernel_library import KernelProvider
    from armgen.runtime.simulate import simulate
    rows = []
    for name in studies:
        study = load_study(name)
        for scheme in ("uncompensated", "ffc"):
            kernels = KernelProvider(verbose=False)
            cl = build_closed_loop(study, scheme, kernels=kernels)
            size = c_bytes(cl.functions())
            t0 = time.perf_counter()
            fns, _ = compile_closed_loop(cl, verbose=False, link=kernels.objects)
            cc = time.perf_counter() - t0
            t0 = time.perf_counter()
            tr = simulate(cl, study.period, study.dt, rhs=fns["rhs"], out=fns["out"], rtol=study.rtol, atol=study.atol)
            rows.append({"study": name, "scheme": scheme, "joints": study.n, "rules": cl.n_theta, "loop_c": size,
                         "loop_cc_s": cc, "integrate_s": time.perf_counter() - t0, "steps": tr.stats.get("steps")})
            print(f"  {name} {scheme}: done", flush=True)
    return rows


def growth(ns: list[int], seeds=(1, 2, 3)) -> dict:
    """Instruction counts over random URDF chains and the fitted exponents (module docstring)."""
    from urdf_chains import random_urdf
    from armgen.derive.mechanics.robot import load_robot
    pts = []
    with tempfile.TemporaryDirectory() as d:
        for n in ns:
            for seed in seeds:
                path = Path(d) / f"chain{n}_{seed}.urdf"
                path.write_text(random_urdf(seed, n), encoding="utf-8")
                robot = load_robot(str(path))
                b = before(robot)
                k = after(robot, False)
                pts.append({"n": robot.n, "seed": seed, "before": b["fdyn_jac_sx_instructions"],
                            "after": sum(k["kernel_instructions"].values())})
    x = np.log([p["n"] for p in pts])
    fit = {key: float(np.polyfit(x, np.log([p[key] for p in pts]), 1)[0]) for key in ("before", "after")}
    return {"points": pts, "exponent": fit}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--random", default="2-7", help="joint counts of the random chains, as lo-hi (default 2-7)")
    ap.add_argument("--loops", default="paper,ur5,panda", help="studies whose loops are built and run ('' for none)")
    ap.add_argument("--no-compile", action="store_true", help="sizes and instruction counts only")
    ap.add_argument("--out", default=str(RESULTS / "scaling.json"), help="where the JSON goes")
    args = ap.parse_args(argv)
    lo, hi = (int(v) for v in args.random.split("-"))
    print("chains:", flush=True)
    chains = chain_rows(not args.no_compile)
    loops = [] if args.no_compile or not args.loops else loop_rows([s for s in args.loops.split(",") if s])
    print("random chains:", flush=True)
    grow = growth(list(range(lo, hi + 1)))

    print(f"\n{'robot':16} {'n':>2} {'derive s':>8} {'fdyn sx':>8} {'jac sx':>8} {'jac sx C':>9} "
          f"{'kernels':>8} {'kern C':>8} {'max TU':>7} {'cc s':>6} {'fdyn mx C':>9}")
    for r in chains:
        ki = sum(r["kernel_instructions"].values())
        print(f"{r['robot']:16} {r['joints']:2d} {r['derive_s']:8.2f} {r['fdyn_sx_instructions']:8d} "
              f"{r['fdyn_jac_sx_instructions']:8d} {r['fdyn_jac_sx_c'] / 1e3:8.0f}K {ki:8d} "
              f"{r['kernel_c_total'] / 1e3:7.0f}K {r['kernel_c_max'] / 1e3:6.0f}K "
              f"{r.get('kernels_cc_s', float('nan')):6.1f} {r.get('fdyn_mx_c', 0) / 1e3:8.0f}K")
    if loops:
        print(f"\n{'study':8} {'scheme':14} {'n':>2} {'rules':>5} {'loop C':>8} {'cc s':>6} {'run s':>6} {'steps':>6}")
        for r in loops:
            print(f"{r['study']:8} {r['scheme']:14} {r['joints']:2d} {r['rules']:5d} {r['loop_c'] / 1e3:7.0f}K "
                  f"{r['loop_cc_s']:6.1f} {r['integrate_s']:6.2f} {r['steps']:6d}")
    e = grow["exponent"]
    print(f"\ngrowth exponent over random chains n = {lo}…{hi}: before {e['before']:.2f} (Jacobian of the expanded "
          f"fdyn), after {e['after']:.2f} (the kernels; goal <= 3)")
    write_json(args.out, {"chains": chains, "loops": loops, "growth": grow,
                          "cflags": os.environ.get("ARMGEN_CFLAGS", "-O2"),
                          "load_average": os.getloadavg()[0]})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

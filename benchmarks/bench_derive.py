"""Benchmark of the derive stage: SymPy derivation + CasADi build time and operation counts.

Run:  python benchmarks/bench_derive.py [--max-links N] [--no-reference]

For n = 2 … 6 planar links (generated here: a vertical-plane chain of uniform cylinders, COM at mid-link),
the PUMA 560 and, when ``example-robot-data`` is installed, its UR5 and Panda URDFs (fingers locked), it measures

- armgen: ``derive`` (s), ``build_functions`` (s), and the operation count of the CasADi Functions —
  ``n_instructions()`` of D, of C, of G, of one Function returning [D, C dq + G], of idyn(q, dq, 0) and of
  fdyn (every one of the twelve functions' counts goes to the JSON);
- on the same planar chains, in the same run, ``sympy.physics.mechanics.LagrangesMethod`` (masses, lengths,
  COMs and izz symbolic as in armgen): the time to form the equations and its mass matrix and forcing,
  and ``sympy.count_ops`` of [mass matrix, forcing] after ``sympy.cse``;
- a cross-check that both mass matrices agree numerically at a random configuration.

For the URDF arms it also compiles the generated C of the twelve functions as ``armgen generate`` emits it (one
``casadi.CodeGenerator``, :func:`armgen.derive.codegen.folder.render_folder`) with armgen's build command (``cc -O2 -fPIC
-shared``, wall time), and each function alone (``cc -O2 -c``), twice: with the C(q, dq) they have (½ ∂(C dq)/∂dq of
the Newton–Euler pass) and, as the peer in the same run, with the SymPy Christoffel C they had before
(``--no-compile`` skips this).

Prints a table and writes ``benchmarks/results/derive.json``. Times are wall-clock seconds of one run.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
import sympy as sp

from armgen.derive.mechanics.dynamics import build_functions
from armgen.derive.mechanics.lagrange import derive
from armgen.derive.mechanics.robot import load_robot, robot_from_dict
from _results import RESULTS, write_json

# Issue #15's goals for the Panda (cmeel-casadi-kin-dyn's crba and rnea instruction counts, measured elsewhere)
PANDA_GOALS = {"total_s": 5.0, "ops_D": 1.5 * 1246, "ops_idyn0": 1.5 * 1329, "compile_s": 5.0}
UR5_GOALS = {"total_s": 3.0}
ARMS = {"ur5": ("ur_description/urdf/ur5_robot.urdf", {}),
        "panda": ("panda_description/urdf/panda.urdf", {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0})}


def example_arm(name: str):
    """The UR5 or Panda of example-robot-data as a URDF robot (None when the package is not installed)."""
    from importlib import metadata

    from armgen.derive.mechanics.urdf import Options, read_urdf, urdf_robot
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return None
    rel, lock = ARMS[name]
    path = dist.locate_file(next(f for f in dist.files if str(f).endswith("/" + rel)))
    return urdf_robot(read_urdf(path), Options(file=str(path), lock=dict(lock)), source=str(path))

G0 = 9.81
RADIUS = 0.03  # m, link cylinders


def planar_links(n: int):
    """Lengths (m) and masses (kg) of the n-link benchmark chain."""
    return [0.5 - 0.05 * i for i in range(n)], [3.0 - 0.4 * i for i in range(n)]


def planar_chain(n: int):
    """An n-link planar arm in a vertical plane (robot file as a dict, validated)."""
    lengths, masses = planar_links(n)
    links = []
    for L, m in zip(lengths, masses):
        iyy = m * (3 * RADIUS**2 + L**2) / 12
        links.append({"joint": "revolute", "dh": {"a": L, "alpha": 0.0, "d": 0.0, "theta": 0.0},
                      "mass": m, "com": [-L / 2, 0.0, 0.0],
                      "inertia": [m * RADIUS**2 / 2, iyy, iyy, 0.0, 0.0, 0.0],
                      "friction": {"viscous": 0.1}})
    return robot_from_dict({"name": f"planar{n}", "convention": "standard", "gravity": [0.0, -G0, 0.0],
                            "links": links}, source=f"<planar chain n={n}>")


def measure_armgen(robot) -> dict:
    """Derivation and build time (s) and CasADi operation counts of ``robot``."""
    t0 = time.perf_counter()
    sym = derive(robot)
    t1 = time.perf_counter()
    f = build_functions(robot, sym)
    t2 = time.perf_counter()
    n = robot.n
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    h = ca.mtimes(f["coriolis"](q, dq), dq) + f["gravity"](q)
    both = ca.Function("both", [q, dq], [f["mass"](q), h])
    idyn0 = ca.Function("idyn0", [q, dq], [f["idyn"](q, dq, ca.DM.zeros(n))])
    return {"derive_s": t1 - t0, "build_s": t2 - t1, "total_s": t2 - t0,
            "ops_D": f["mass"].n_instructions(), "ops_C": f["coriolis"].n_instructions(),
            "ops_G": f["gravity"].n_instructions(), "ops_D_Cdq_G": both.n_instructions(),
            "ops_idyn0": idyn0.n_instructions(), "ops_fdyn": f["fdyn"].n_instructions(),
            "ops_all": {k: fn.n_instructions() for k, fn in f.functions.items()},
            "functions": f}


def _gcc(argv, cwd) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=cwd, check=True)
    return time.perf_counter() - t0


def measure_compile(robot, f) -> dict:
    """gcc -O2 wall time (s) of the twelve functions' generated C, in one file as generated and one by one; the same
    with the SymPy Christoffel C (what URDF robots had before) in place of the Newton–Euler one."""
    from armgen.derive.codegen.folder import render_folder
    from armgen.derive.mechanics.dynamics import to_sx
    from armgen.runtime.compiled import compiler_command

    cc = compiler_command(None)
    ex = to_sx(derive(robot))
    name = robot.name
    sympy_c = {f"{name}_coriolis_p": ca.Function(f"{name}_coriolis_p", [ex.q, ex.dq, ex.p], [ex.C],
                                                 ["q", "dq", "p"], ["C"])}
    qs, dqs = ca.SX.sym("q", robot.n), ca.SX.sym("dq", robot.n)
    sympy_c[f"{name}_coriolis"] = ca.Function(f"{name}_coriolis", [qs, dqs], [sympy_c[f"{name}_coriolis_p"](
        qs, dqs, ca.DM(f.params.values))], ["q", "dq"], ["C"])
    out = {}
    for label, fns in (("newton_euler_C", dict(f.functions)), ("sympy_C", {**f.functions, **sympy_c})):
        with tempfile.TemporaryDirectory(prefix="bench-derive-") as tmp:
            files = render_folder(list(fns.values()), name=name).files
            for fn, data in files.items():
                Path(tmp, fn).write_bytes(data)
            whole = _gcc([*cc, "-O2", "-fPIC", "-shared", f"{name}.c", "-o", f"lib{name}.so", "-lm"], tmp)
            per = {}
            for k, fn in fns.items():
                cg = ca.CodeGenerator(f"{k}.c", {"with_header": False})
                cg.add(fn)
                cg.generate(tmp + os.sep)
                per[k] = {"s": _gcc([*cc, "-O2", "-fPIC", "-c", f"{k}.c", "-o", f"{k}.o"], tmp),
                          "kb": Path(tmp, f"{k}.c").stat().st_size / 1e3, "ops": fn.n_instructions()}
            out[label] = {"compile_s": whole, "c_kb": len(files[f"{name}.c"]) / 1e3, "per_function": per,
                          "ops_C": fns[f"{name}_coriolis"].n_instructions()}
    return out


def lagranges_method(n: int):
    """The same planar chain by sympy.physics.mechanics.LagrangesMethod: (q symbols, M, forcing, params)."""
    import sympy.physics.mechanics as me

    q = me.dynamicsymbols(f"q1:{n + 1}")
    dq = me.dynamicsymbols(f"q1:{n + 1}", 1)
    m = sp.symbols(f"m1:{n + 1}")
    a = sp.symbols(f"a1:{n + 1}")
    c = sp.symbols(f"c1:{n + 1}")  # COM distance from the joint, m
    izz = sp.symbols(f"izz1:{n + 1}")
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    frame, joint, bodies, V = N, O, [], 0
    for i in range(n):
        A = frame.orientnew(f"A{i + 1}", "Axis", [q[i], frame.z])
        A.set_ang_vel(frame, dq[i] * frame.z)
        G = joint.locatenew(f"G{i + 1}", c[i] * A.x)
        G.v2pt_theory(joint, N, A)
        P = joint.locatenew(f"P{i + 1}", a[i] * A.x)
        P.v2pt_theory(joint, N, A)
        body = me.RigidBody(f"B{i + 1}", G, A, m[i], (me.inertia(A, 0, 0, izz[i]), G))
        body.potential_energy = m[i] * G0 * G.pos_from(O).dot(N.y)
        bodies.append(body)
        frame, joint = A, P
    L = me.Lagrangian(N, *bodies)
    lm = me.LagrangesMethod(L, q)
    lm.form_lagranges_equations()
    M, forcing = lm.mass_matrix, lm.forcing
    return q, dq, M, forcing, (m, a, c, izz)


def measure_reference(n: int, f_armgen, rng) -> dict:
    t0 = time.perf_counter()
    q, dq, M, forcing, (m, a, c, izz) = lagranges_method(n)
    t1 = time.perf_counter()
    repl, red = sp.cse([M, forcing])
    ops = int(sum(sp.count_ops(e) for _, e in repl) + sum(sp.count_ops(e) for e in red))
    t2 = time.perf_counter()
    # cross-check: both mass matrices at a random configuration
    lengths, masses = planar_links(n)
    vals = {**dict(zip(m, masses)), **dict(zip(a, lengths)), **{ci: L / 2 for ci, L in zip(c, lengths)},
            **{zi: mi * (3 * RADIUS**2 + L**2) / 12 for zi, mi, L in zip(izz, masses, lengths)}}
    qv = rng.uniform(-np.pi, np.pi, n)
    qs = sp.symbols(f"x1:{n + 1}")
    Mnum = M.xreplace(vals).xreplace(dict(zip(q, qs)))
    Mref = np.array(sp.lambdify([qs], Mnum, "numpy")(qv), dtype=float)
    diff = float(np.max(np.abs(np.array(f_armgen["mass"](qv)) - Mref)) / np.max(np.abs(Mref)))
    return {"derive_s": t1 - t0, "cse_count_s": t2 - t1, "ops_M_forcing_cse": ops, "mass_matrix_rel_diff": diff}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-links", type=int, default=6)
    ap.add_argument("--no-reference", action="store_true", help="skip sympy.physics.mechanics.LagrangesMethod")
    ap.add_argument("--no-compile", action="store_true", help="skip compiling the URDF arms' generated C")
    ap.add_argument("--out", default=str(RESULTS / "derive.json"))
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    rows = []
    cases = [(f"planar{n}", planar_chain(n), n) for n in range(2, args.max_links + 1)]
    cases.append(("puma560", load_robot("puma560"), None))
    for name in ARMS:
        arm = example_arm(name)
        if arm is None:
            print(f"skipped {name}: example-robot-data is not installed", file=sys.stderr)
        else:
            cases.append((name, arm, None))
    for label, robot, n in cases:
        row = {"robot": label, "n": robot.n}
        res = measure_armgen(robot)
        f = res.pop("functions")
        row["armgen"] = res
        if n is not None and not args.no_reference:
            row["lagranges_method"] = ref = measure_reference(n, f, rng)
            row["speedup_derive_build"] = ref["derive_s"] / res["total_s"]
        if label in ARMS and not args.no_compile:
            row["compile"] = measure_compile(robot, f)
            res["compile_s"] = row["compile"]["newton_euler_C"]["compile_s"]
        rows.append(row)
        print(f"done {label}", file=sys.stderr, flush=True)

    head = (f"{'robot':<9} {'n':>2} {'derive s':>9} {'build s':>8} {'total s':>8} {'ops D':>6} {'ops C':>7} "
            f"{'ops G':>6} {'ops D,Cdq+G':>11} {'idyn(0)':>7} {'fdyn':>6} | {'LM s':>7} {'LM ops(cse)':>11} "
            f"{'speedup':>8} {'agree':>8}")
    print(head)
    print("-" * len(head))
    for r in rows:
        g = r["armgen"]
        line = (f"{r['robot']:<9} {r['n']:>2} {g['derive_s']:>9.3f} {g['build_s']:>8.3f} {g['total_s']:>8.3f} "
                f"{g['ops_D']:>6} {g['ops_C']:>7} {g['ops_G']:>6} {g['ops_D_Cdq_G']:>11} {g['ops_idyn0']:>7} "
                f"{g['ops_fdyn']:>6}")
        if "lagranges_method" in r:
            lm = r["lagranges_method"]
            line += (f" | {lm['derive_s']:>7.3f} {lm['ops_M_forcing_cse']:>11} "
                     f"{r['speedup_derive_build']:>7.1f}x {lm['mass_matrix_rel_diff']:>8.1e}")
        print(line)
    for r in rows:
        if "compile" in r:
            ne, sc = r["compile"]["newton_euler_C"], r["compile"]["sympy_C"]
            print(f"{r['robot']}: the twelve functions' C, gcc -O2 (one file, wall): {ne['compile_s']:.2f} s, "
                  f"{ne['c_kb']:.0f} KB, C {ne['ops_C']} ops | with the SymPy Christoffel C (before): "
                  f"{sc['compile_s']:.2f} s, {sc['c_kb']:.0f} KB, C {sc['ops_C']} ops | "
                  f"{sc['compile_s'] / ne['compile_s']:.2f}x faster")
            print("  per function, gcc -O2 -c (s): " + ", ".join(
                f"{k[len(r['robot']) + 1:]} {v['s']:.2f}" + (f" (before {sc['per_function'][k]['s']:.2f})"
                                                            if k.split("_")[-1] == "coriolis"
                                                            or k.endswith("coriolis_p") else "")
                for k, v in ne["per_function"].items()))
    for r in rows:
        goals = {"panda": PANDA_GOALS, "ur5": UR5_GOALS}.get(r["robot"])
        if goals:
            r["goals_15"] = {k: {"goal": v, "measured": r["armgen"][k], "met": r["armgen"][k] <= v}
                             for k, v in goals.items() if k in r["armgen"]}
            print(f"{r['robot']} against issue #15's goals: " + ", ".join(
                f"{k} {g['measured']:.4g} <= {g['goal']:.4g} {'yes' if g['met'] else 'NO'}"
                for k, g in r["goals_15"].items()))
    out = {"benchmark": "derive", "command": "python benchmarks/bench_derive.py",
           "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "sympy": sp.__version__,
                       "casadi": ca.__version__, "platform": platform.platform()},
           "notes": "times: wall-clock s of one run; armgen total = derive + build_functions; LM s = forming "
                    "LagrangesMethod's equations, mass matrix and forcing (cse and counting excluded, in "
                    "cse_count_s); ops: CasADi n_instructions (armgen) vs sympy.count_ops after cse (LM)",
           "rows": rows}
    write_json(args.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

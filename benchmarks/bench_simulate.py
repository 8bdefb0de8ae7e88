"""Benchmark: the ffc closed loop's 40 s simulation, three formulations in one run (issue: code generation).

(a) naive: the closed loop as CasADi SX in memory, exact Newton matrix, state [Θ̂, q, dq];
(b) armgen's formulation interpreted: MX, Newton matrix without the Θ̂ ↔ (q, dq) coupling (docs/conventions.md §6);
(c) armgen's formulation compiled: generated C, built once (cached), loaded with casadi.external;
(d) the floor: CasADi's CVODES, same options, on a trivial ODE of the same size (dx/dt = −x, 629
    states), forced to the step count of (c) by max_step_size — what no right-hand side or Jacobian can beat.
    A lower bound, not a like-for-like run: it has almost no error-test failures and fewer Newton matrix
    set-ups than (c), and its Newton matrix is diagonal.

All at the study's tolerances and output grid; the trajectories are compared against (a).
Usage: python benchmarks/bench_simulate.py [--horizon 40] [--scheme ffc]   (writes benchmarks/results/simulate.json)
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import casadi as ca
import numpy as np

from armgen.derive.control.closed_loop import build_closed_loop
from armgen.derive.study import load_study
from armgen.runtime.compiled import load_closed_loop
from armgen.runtime.simulate import cvodes_integrator, cvodes_stats, integrate_into, simulate
from _results import RESULTS, write_json


def naive_sx(cl):
    """The exact closed loop expanded to SX (every 625-rule operation a scalar node)."""
    return cl.rhs.expand()


def cvodes_floor(nx: int, horizon: float, dt: float, steps: int, rtol: float, atol: float, repeats: int) -> dict:
    """Wall time of armgen's CVODES integrator on dx/dt = −x with ``nx`` states, its step forced to
    horizon/steps: the cost of the integrator itself at that step count (a fresh integrator per run, so
    its counters are per run)."""
    x, t = ca.SX.sym("x", nx), ca.SX.sym("t")
    f = ca.Function("floor_rhs", [t, x, ca.SX.sym("p", 0)], [-x])
    N = int(round(horizon / dt))
    walls, rhs_walls, st = [], [], {}
    for _ in range(repeats):
        I = cvodes_integrator(f, nx, 0, N, dt, rtol, atol, 100000, max_step_size=horizon / steps)
        X = np.empty((N, nx))
        t0 = time.perf_counter()
        _, st = integrate_into(I, np.ones(nx), np.zeros(0), X)
        walls.append(time.perf_counter() - t0)
        rhs_walls.append(float(st["t_wall_daeF"]))
    return {"wall_s": float(np.median(walls)), "walls": walls, "rhs_wall_s": float(np.median(rhs_walls)),
            **cvodes_stats(st)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=40.0, help="simulated time, s (default 40)")
    ap.add_argument("--scheme", default="ffc")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of the fast runs (median reported)")
    args = ap.parse_args()
    study = load_study("paper")
    exact = build_closed_loop(study, args.scheme, "exact")
    newton = build_closed_loop(study, args.scheme, "newton")
    t0 = time.perf_counter()
    compiled = load_closed_loop(newton, verbose=True)
    build_s = time.perf_counter() - t0
    runs = {}

    def run(label, cl, rhs, out, repeats):
        walls, tr = [], None
        for _ in range(repeats):
            tr = simulate(cl, args.horizon, study.dt, rhs=rhs, out=out, rtol=study.rtol, atol=study.atol)
            walls.append(tr.wall_time)
        runs[label] = {"wall_s": float(np.median(walls)), "walls": walls, "q_end": tr.q[-1].tolist(), "_q": tr.q,
                       **tr.stats}
        print(f"  {label:<28} {np.median(walls):8.3f} s", flush=True)

    print(f"{args.scheme} closed loop, {args.horizon:g} s, rtol {study.rtol:g}, atol {study.atol:g}")
    run("(a) naive SX, exact Newton", exact, naive_sx(exact), exact.out, 1)
    run("(b) armgen MX interpreted", newton, newton.cvodes_rhs, newton.out, args.repeats)
    run("(c) armgen compiled", newton, compiled["rhs"], compiled["out"], args.repeats)
    floor = cvodes_floor(newton.x0.size, args.horizon, study.dt, runs["(c) armgen compiled"]["steps"], study.rtol,
                         study.atol, args.repeats)
    print(f"  {'(d) CVODES floor':<28} {floor['wall_s']:8.3f} s", flush=True)
    ref = runs["(a) naive SX, exact Newton"]
    print(f"\n{'formulation':<30}{'wall (s)':>10}{'x real time':>13}{'speed-up vs (a)':>17}{'steps':>8}"
          f"{'rhs evals':>11}{'max |q| diff vs (a)':>21}")
    for label, r in runs.items():
        dq = float(np.max(np.abs(r.pop("_q") - ref["_q"]))) if label != next(iter(runs)) else 0.0
        r["speedup_vs_naive"] = ref["wall_s"] / r["wall_s"]
        r["max_abs_q_diff_vs_naive"] = dq
        print(f"{label:<30}{r['wall_s']:10.3f}{args.horizon / r['wall_s']:13.1f}{r['speedup_vs_naive']:17.1f}"
              f"{r['steps']:8d}{r['rhs_evals']:11d}{dq:21.2e}")
    print(f"{'(d) CVODES floor':<30}{floor['wall_s']:10.3f}{args.horizon / floor['wall_s']:13.1f}"
          f"{ref['wall_s'] / floor['wall_s']:17.1f}{floor['steps']:8d}{floor['rhs_evals']:11d}{'':>21}")
    print(f"\n(d) spends {floor['rhs_wall_s']:.3f} s in its right-hand side: the rest is CVODES' vector operations, "
          f"Newton solves and CasADi's calls for {newton.x0.size} states at {floor['steps']} steps; (c) costs "
          f"{runs['(c) armgen compiled']['wall_s'] / floor['wall_s']:.2f}x the floor.")
    runs["(d) CVODES floor"] = floor
    ref.pop("_q", None)
    out = {"scheme": args.scheme, "horizon_s": args.horizon, "rtol": study.rtol, "atol": study.atol,
           "compile_and_load_s": build_s, "machine": platform.machine(), "cpus": os.cpu_count(),
           "casadi": ca.__version__, "runs": runs}
    write_json(RESULTS / "simulate.json", out)


if __name__ == "__main__":
    main()

"""Why the ffc closed loop's 40 s take ~23k CVODES steps: what the step count depends on (issue: code generation).

Each row integrates the compiled ffc closed loop over the horizon with one change and compares q against a
reference at rtol = atol = 1e-11; then the fuzzy basis along the desired trajectory is measured: its numerical
rank (would a subspace of Θ̂ do?) and how many rules ever matter (could rules be dropped?).

- BDF order 5 (CVODES' default) against armgen's cap of 4;
- rtol 1e-6 instead of the study's 1e-8;
- Θ̂ taken out of the error test: the state holds Θ̂ / 1e10, so its components sit far below atol (an MX
  wrapper around the compiled rhs does the scaling, so its wall time is not comparable with the others).

Usage: python benchmarks/why_steps.py [--horizon 40]   (writes benchmarks/results/why_steps.json)
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

from armgen.derive.control.closed_loop import build_closed_loop
from armgen.derive.control.fuzzy import basis
from armgen.derive.study import load_study
from armgen.runtime import simulate as sim
from armgen.runtime.compiled import load_closed_loop
from _results import RESULTS, write_json


def scaled_rhs(rhs: ca.Function, M: int, nx: int, npar: int, scale: float) -> ca.Function:
    """dx̃/dt for x̃ = [Θ̂ / scale; q; dq]."""
    t, x, p = ca.MX.sym("t"), ca.MX.sym("x", nx), ca.MX.sym("p", npar)
    s = np.concatenate([np.full(M, scale), np.ones(nx - M)])
    return ca.Function("scaled", [t, x, p], [rhs(t, x * s, p) / s])


def run(rhs, cl, horizon, dt, rtol, atol, order, scale=1.0):
    M, nx = cl.n_theta, cl.x0.size
    f = rhs if scale == 1.0 else scaled_rhs(rhs, M, nx, cl.p_value.size, scale)
    s = np.concatenate([np.full(M, scale), np.ones(nx - M)])
    N = int(round(horizon / dt))
    integ = sim.cvodes_integrator(f, nx, cl.p_value.size, N, dt, rtol, atol, 200000, max_order=order)
    X = np.full((N, nx), np.nan)
    t0 = time.perf_counter()
    err, st = sim.integrate_into(integ, cl.x0 / s, cl.p_value, X)
    if err:
        raise RuntimeError(err)
    return X * s, time.perf_counter() - t0, sim.cvodes_stats(st)


def basis_along_trajectory(study, samples: int = 8000) -> np.ndarray:
    """ξ(z_d(t)) (rules x samples) over one period of the desired trajectory (the ffc inputs)."""
    t = ca.MX.sym("t")
    q_d, dq_d, _ = study.trajectory.expressions(t)
    src = {"q": q_d, "dq": dq_d}
    z = ca.vertcat(*[src["dq" if nm.startswith("dq") else "q"][int(nm.lstrip("dq")) - 1] for nm in study.fuzzy.inputs])
    f = ca.Function("xi_t", [t], [basis(z, study.fuzzy.centres, study.fuzzy.sigma)])
    ts = np.linspace(0.0, study.period, samples, endpoint=False)
    return np.asarray(f.map(samples)(ts[None, :]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=40.0, help="simulated time, s (default 40)")
    args = ap.parse_args()
    study = load_study("paper")
    cl = build_closed_loop(study, "ffc")
    rhs = load_closed_loop(cl, verbose=True)["rhs"]
    M = cl.n_theta
    ref, _, _ = run(rhs, cl, args.horizon, study.dt, 1e-11, 1e-11, 5)
    cases = [("armgen: BDF order <= 4, rtol 1e-8", study.rtol, 4, 1.0),
             ("BDF order <= 5 (CVODES default)", study.rtol, 5, 1.0),
             ("rtol 1e-6", 1e-6, 4, 1.0),
             ("Θ̂ out of the error test (Θ̂/1e10)", study.rtol, 4, 1e10)]
    rows = []
    print(f"\n{'case':<40}{'steps':>8}{'rhs evals':>11}{'err. test fails':>17}{'wall (s)':>10}{'max |q - ref|':>15}")
    for label, rtol, order, scale in cases:
        X, wall, st = run(rhs, cl, args.horizon, study.dt, rtol, study.atol, order, scale)
        dq = float(np.max(np.abs(X[:, M:M + cl.n] - ref[:, M:M + cl.n])))
        rows.append({"case": label, "rtol": rtol, "max_order": order, "theta_scale": scale, "wall_s": wall,
                     "max_abs_q_diff_vs_ref": dq, **st})
        print(f"{label:<40}{st['steps']:8d}{st['rhs_evals']:11d}{st['error_test_failures']:17d}{wall:10.3f}{dq:15.2e}")
    Xi = basis_along_trajectory(study)
    sv = np.linalg.svd(Xi, compute_uv=False)
    rank = {f"{tol:g}": int(np.sum(sv / sv[0] > tol)) for tol in (1e-8, 1e-12, 1e-14)}
    peak = Xi.max(axis=1)
    active = {f"{tol:g}": int(np.sum(peak > tol)) for tol in (1e-8, 1e-12, 1e-16)}
    print(f"\nξ(z_d(t)) over one period, {M} rules: numerical rank {rank} (relative singular-value cut-offs);"
          f"\nrules whose membership ever exceeds the cut-off: {active}")
    out = {"horizon_s": args.horizon, "reference": "rtol = atol = 1e-11, BDF order <= 5", "cases": rows,
           "basis_rank": rank, "rules_ever_above": active, "rules": M}
    write_json(RESULTS / "why_steps.json", out)


if __name__ == "__main__":
    main()

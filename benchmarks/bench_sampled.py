"""Benchmark: the 40 s ffc loop sampled at 1 kHz (issue 12), end to end and integration only, in one run.

The design: the paper's study with L = 1e3 (the paper's L = 1e7 diverges within 20 ms at 1 kHz, so there is
no 40 s loop to time). Warm cache: every library is built before the timed runs.

- armgen, Radau: ``run_scheme(..., sampling=SamplingChoice(1e-3))`` — the CasADi law and compiled Radau IIA
  steps, 10^j samples per CasADi call (:mod:`armgen.runtime.sampled.loop`).
- armgen, CVODES: the same with the reference plant step (CVODES restarted every sample).
- (a) naive: a Python loop calling the exported C step through ctypes and CasADi's CVODES integrator once per
  sample (the same compiled plant ODE and options as armgen's CVODES step); the desired trajectory is
  precomputed, in its favour.
- (b) armgen's continuous compiled run of the same scheme and design (``run_scheme`` without sampling).
- (c) the floor of a per-sample restart: CVODES on the same plant restarted every sample with no controller,
  replaying armgen's torques τ_k (the same plant work as armgen's CVODES run), inside CasADi like armgen's.

"end to end": from the loaded study to the metrics (loops loaded from the cache, trajectories and metrics
included); "integration": the time spent crossing the samples (armgen Radau: its steps replayed on its own
torques without the controller; (a): inside the integrator calls; (b): the CVODES call).
Usage: python benchmarks/bench_sampled.py [--horizon 40] [--repeats 3]   (writes benchmarks/results/sampled.json)
"""

from __future__ import annotations

import argparse
import ctypes
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from armgen.derive.codegen.export import render_export
from armgen.derive.study import load_study
from armgen.runtime.metrics import compute_metrics
from armgen.runtime.sampled.plant_step import CvodesStep
from armgen.runtime.sampled.loop import HK_TOL, SampledLoop
from armgen.runtime.sampled.sampling import SamplingChoice
from armgen.runtime.study_run import horizon_window, run_scheme
from _results import RESULTS, write_json

H = 1e-3


def timed(fn, repeats):
    walls, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls)), walls, out


def replay(loop: SampledLoop, kind: str, res, repeats: int) -> float:
    """Wall time of the plant step ``kind`` alone over a run's samples, driven by its recorded τ_k (no
    controller): 10^3 steps per CasADi call (nested mapaccums of 10, as armgen's chunks), p and h constant."""
    n = loop.n
    step = loop.step(kind)
    x, k, tau = ca.MX.sym("x", 2 * n), ca.MX.sym("k"), ca.MX.sym("tau", n)
    hk = loop.hk(loop.p_value)
    p = ca.DM(loop.p_value)
    xn, _ = step(x[:n], x[n:], tau, k * hk[0], hk[0], p[loop.parts["plant"]], p[loop.parts["disturbance_scale"]],
              ca.DM(hk[HK_TOL]))
    one = f = ca.Function("replay_step", [x, k, tau], [xn])
    size = 1
    while size < 1000:
        acc = f.mapaccum(f"replay_acc{size * 10}", 10, [0], [0])
        xs, k0, taus = ca.MX.sym("x", 2 * n), ca.MX.sym("k0"), ca.MX.sym("tau", n, 10 * size)
        X = acc(xs, k0 + ca.DM(np.arange(10) * size).T, taus)
        size *= 10
        f = ca.Function(f"replay_chunk{size}", [xs, k0, taus], [X[:, -1]])
    taus = res.samples.tau.T
    S = taus.shape[1] - 1   # the plant crosses samples 0 .. N-1

    def go():
        xk = np.r_[loop.study.q0, loop.study.dq0]
        for k0 in range(0, S - S % size, size):
            xk = np.asarray(f(xk, k0, taus[:, k0:k0 + size])).ravel()
        for j in range(S - S % size, S):
            xk = np.asarray(one(xk, j, taus[:, j])).ravel()
        return xk
    wall, _, xk = timed(go, repeats)
    assert np.max(np.abs(xk - np.r_[res.samples.q[S], res.samples.dq[S]])) < 1e-6   # the run's plant work
    return wall


def naive(study, T: float, prefix: str, lib: Path) -> dict:
    """(a): per sample, the exported C through ctypes, then one call of CasADi's CVODES integrator."""
    n, M = study.n, study.fuzzy.rules

    class State(ctypes.Structure):
        _fields_ = [("theta", ctypes.c_double * M), ("t", ctypes.c_double), ("steps", ctypes.c_ulong)]
    c = ctypes.CDLL(str(lib))
    vec = ctypes.POINTER(ctypes.c_double)
    step = getattr(c, f"{prefix}_step")
    step.argtypes = [ctypes.POINTER(State), ctypes.c_double] + [vec] * 6
    step.restype = ctypes.c_int
    st = State()
    getattr(c, f"{prefix}_init")(ctypes.byref(st))
    integ = CvodesStep(study, "ffc").integrator
    from armgen.derive.control.closed_loop import parameter_layout, plant_robot, robot_functions
    pp = robot_functions(plant_robot(study, "ffc")).p_value
    N = int(round(T / H))
    t = np.arange(N + 1) * H
    des = study.trajectory.values(t)
    x = np.r_[study.q0, study.dq0]
    Q, TAU = np.empty((N + 1, n)), np.empty((N + 1, n))
    arrs = [np.zeros(n) for _ in range(6)]
    ptrs = [a.ctypes.data_as(vec) for a in arrs]
    t_int = 0.0
    t0 = time.perf_counter()
    for k in range(N + 1):
        arrs[0][:], arrs[1][:] = x[:n], x[n:]
        arrs[2][:], arrs[3][:], arrs[4][:] = des[0][:, k], des[1][:, k], des[2][:, k]
        if step(ctypes.byref(st), float(t[k]), *ptrs) != 0:
            raise RuntimeError(f"the exported step failed at t = {t[k]}")
        Q[k], TAU[k] = x[:n], arrs[5]
        if k == N:
            break
        t1 = time.perf_counter()
        x = np.asarray(integ(x0=x, p=np.r_[arrs[5], t[k], H, pp, 1.0])["xf"]).ravel()
        t_int += time.perf_counter() - t1
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "integration_s": t_int, "q": Q, "tau": TAU, "t": t}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=40.0, help="simulated time, s (default 40)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of the fast runs (median reported)")
    args = ap.parse_args()
    T = args.horizon
    study = load_study("paper").with_design(L=np.full(load_study("paper").fuzzy.rules, 1e3))
    _, window = horizon_window(study, T)
    # warm the cache (not timed)
    for integ in ("radau", "cvodes"):
        run_scheme(study, "ffc", horizon=min(T, study.period), quiet=True, sampling=SamplingChoice(H, integrator=integ))
    run_scheme(study, "ffc", horizon=study.period, quiet=True)
    rows = {}

    def sampled(integ):
        return run_scheme(study, "ffc", horizon=T, quiet=True, sampling=SamplingChoice(H, integrator=integ))

    print(f"ffc at 1 kHz on the paper's arm (L = 1e3), {T:g} s = {int(round(T / H))} samples, rtol {study.rtol:g}")
    for integ in ("radau", "cvodes"):
        wall, walls, res = timed(lambda: sampled(integ), args.repeats if integ == "radau" else 1)
        assert res.error is None, res.error
        rows[f"armgen, {integ}"] = {"wall_s": wall, "walls": walls, "loop_s": res.samples.wall_time,
                                    "Ep": res.metrics.Ep, "_res": res}
        print(f"  armgen {integ:<7} {wall:8.3f} s end to end", flush=True)
    ref = rows["armgen, cvodes"]["_res"]
    loop = SampledLoop(study, "ffc", SamplingChoice(H))
    rows["armgen, radau"]["integration_s"] = replay(loop, "radau", rows["armgen, radau"]["_res"], args.repeats)
    floor = replay(loop, "cvodes", ref, 1)
    rows["armgen, cvodes"]["integration_s"] = floor   # armgen's CVODES plant work is exactly the replay
    with tempfile.TemporaryDirectory() as tmp:
        files, info = render_export(study, "ffc", "double", H)
        for name, text in files.items():
            (Path(tmp) / name).write_text(text)
        lib = Path(tmp) / "libnaive.so"
        subprocess.run(["cc", "-O2", "-fPIC", "-shared", str(Path(tmp) / f"{info['prefix']}.c"), "-o", str(lib), "-lm"],
                       check=True)
        t0 = time.perf_counter()
        nv = naive(study, T, info["prefix"], lib)
        e = study.trajectory.values(nv["t"])[0].T - nv["q"]
        w = (nv["t"] >= window[0] - H / 2)
        rows["(a) naive: Python, ctypes + CVODES per sample"] = {
            "wall_s": time.perf_counter() - t0, "integration_s": nv["integration_s"],
            "Ep": list(np.mean(e[w] ** 2, axis=0))}
    print(f"  (a) naive {rows['(a) naive: Python, ctypes + CVODES per sample']['wall_s']:8.3f} s", flush=True)
    wall, walls, cont = timed(lambda: run_scheme(study, "ffc", horizon=T, quiet=True), args.repeats)
    rows["(b) armgen continuous, compiled"] = {"wall_s": wall, "walls": walls, "integration_s": cont.trajectory.wall_time,
                                              "Ep": cont.metrics.Ep}
    rows["(c) floor: CVODES restarted every sample, no controller"] = {"wall_s": floor, "integration_s": floor}
    a = rows["(a) naive: Python, ctypes + CVODES per sample"]
    b = rows["(b) armgen continuous, compiled"]
    print(f"\n{'run':<58}{'end to end (s)':>15}{'integration (s)':>17}{'E_p vs CVODES ref':>19}")
    for label, r in rows.items():
        r.pop("_res", None)
        dev = "" if "Ep" not in r or label.startswith("(b)") else \
            f"{np.max(np.abs(np.array(r['Ep']) / np.array(ref.metrics.Ep) - 1)):.1e}"
        print(f"{label:<58}{r['wall_s']:15.3f}{r['integration_s']:17.3f}{dev:>19}")
    for integ in ("radau", "cvodes"):
        r = rows[f"armgen, {integ}"]
        r.update(speedup_vs_naive=a["wall_s"] / r["wall_s"], integration_vs_floor=r["integration_s"] / floor,
                 end_to_end_vs_continuous=r["wall_s"] / b["wall_s"])
        print(f"\narmgen ({integ}): {r['speedup_vs_naive']:.1f}x the naive loop end to end (goal >= 5), integration "
              f"{r['integration_vs_floor']:.2f}x the floor (goal <= 2), end to end {r['end_to_end_vs_continuous']:.2f}x "
              f"the continuous compiled run (beyond: <= 3)")
    write_json(RESULTS / "sampled.json", {"horizon_s": T, "sample_time_s": H, "design": "paper, L = 1e3",
                                          "rtol": study.rtol, "atol": study.atol, "machine": platform.machine(),
                                          "cpus": os.cpu_count(), "casadi": ca.__version__, "runs": rows})


if __name__ == "__main__":
    main()

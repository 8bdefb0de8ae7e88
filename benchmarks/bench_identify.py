"""Benchmark: identification and excitation on the UR5 (issue 26, item 8).

- ``identify``: ``armgen.identify("ur5", log)`` of 60 s of 1 kHz samples (q and τ only, so the zero-phase filter,
  the differences and the decimation run; τ = ur5_payload's idyn along a Fourier motion plus 1 % noise), the
  physically consistent fit included, in-process, after the regressor and base parameters are built once (a first
  call that builds them is timed too). Goal ≤ 10 s on the 2-core machine.
- ``excite``: ``armgen.excite("ur5", max_acceleration=5)``. Goal ≤ 60 s.

Usage: python benchmarks/bench_identify.py   (writes benchmarks/results/identify.json)
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from _results import RESULTS, write_json

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))


def main() -> None:
    import armgen
    from armgen.derive.mechanics.robot import load_robot
    from test_identification_fit import fourier_motion, table, torques
    t, q, dq, ddq = fourier_motion(6, seed=3, horizon=60.0, dt=0.001)
    tau = torques(load_robot("ur5_payload"), q, dq, ddq)
    tau += np.random.default_rng(0).normal(size=tau.shape) * 0.01 * np.sqrt(np.mean(tau ** 2, axis=0))
    log = table(t, q, tau)
    t0 = time.perf_counter()
    armgen.identify("ur5", log)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = armgen.identify("ur5", log)
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    ex = armgen.excite("ur5", max_acceleration=5.0)
    excite = time.perf_counter() - t0
    out = {"identify_first_s": first, "identify_s": warm, "identify_rows": int(res.validation["t"].size),
           "excite_s": excite, "excite_condition": ex.motion.condition, "random_phase_condition": ex.motion.random,
           "load_average": os.getloadavg()[0]}
    for k, v in out.items():
        print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")
    write_json(RESULTS / "identify.json", out)


if __name__ == "__main__":
    argparse.ArgumentParser(description="armgen.identify on 60 s of 1 kHz UR5 data (goal <= 10 s) and armgen.excite "
                            "on the UR5 (goal <= 60 s); writes benchmarks/results/identify.json").parse_args()
    main()

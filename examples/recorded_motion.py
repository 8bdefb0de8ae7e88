"""A study on a recorded motion: the paper's arm follows a logged joint motion instead of its sinusoids.

    python examples/recorded_motion.py --out recorded

1. makes a "recording": a 20 s operator motion of the paper's two-link arm (smooth moves between random poses,
   seeded), sampled at 500 Hz and quantised to a 2^16-count encoder, as a log would hold it — positions only,
   ``t, q_d1, q_d2`` — and writes it as ``recorded/motion.csv``;
2. writes ``recorded/recorded.toml``: the paper's study with ``[trajectory] file = "motion.csv"`` (no dq_d, ddq_d
   columns: armgen fits the cubic smoothing spline of the positions with a 4 Hz cut-off, docs/motions.md);
3. checks the study (what armgen made of the file, the approach to the limits) and runs Table 1 over the whole
   recording (the motion does not repeat: the window is the whole run, E_p per window length), writing the CSVs
   and figures into ``recorded/``.
"""

from __future__ import annotations

import argparse
import math
import tomllib
from pathlib import Path

import numpy as np

import armgen

SECONDS = 20.0
RATE = 500.0            # Hz: the log's sample rate
COUNTS = 2 ** 16        # encoder counts per revolution: the log's quantisation


def recording(seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(t, q) of a seeded operator motion: rest-to-rest moves of 1–3 s between random poses within ±1 rad,
    quantised to the encoder."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, SECONDS + 0.5 / RATE, 1.0 / RATE)
    q = np.zeros((t.size, 2))
    start, pose = 0.0, np.array([0.5, -0.5])      # the paper's q_d(0)
    while start < SECONDS:
        length = rng.uniform(1.0, 3.0)
        target = rng.uniform(-1.0, 1.0, 2)
        s = np.clip((t - start) / length, 0.0, 1.0)[:, None]
        inside = (t >= start)[:, None]
        q = np.where(inside, pose + (target - pose) * (10 * s**3 - 15 * s**4 + 6 * s**5), q)
        start, pose = start + length, target
    step = 2 * math.pi / COUNTS
    return t, np.round(q / step) * step


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="recorded", help="folder for the recording, the study and the results")
    ap.add_argument("--schemes", nargs="+", default=["uncompensated", "fbc", "ffc"],
                    help="schemes to run (default: uncompensated fbc ffc)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t, q = recording()
    with open(out / "motion.csv", "w") as f:
        f.write("t,q_d1,q_d2\n")
        for row in np.column_stack([t, q]):
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    paper = tomllib.loads(Path(armgen.load_study("paper").source).read_text())
    from armgen.runtime.sweep.study_writer import to_toml   # the writer of sweeps' best studies
    paper.update(name="recorded", description="the paper's arm on a recorded motion",
                 schemes=args.schemes, plant=armgen.load_robot("two_link_paper").spec.source,
                 model=armgen.load_robot("two_link_paper_nominal").spec.source)
    paper["trajectory"] = {"file": "motion.csv", "cutoff": 4.0}
    paper["simulation"] = {"dt": 0.01}      # the horizon: the whole recording
    (out / "recorded.toml").write_text(to_toml(paper))
    study = armgen.load_study(out / "recorded.toml")
    print(study.describe())
    table = armgen.table1(study, out=out)
    print(table.format())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Small study and sweep files for the sweep tests: the paper's arm with a 25-rule fuzzy system
(inputs dq1, dq2) so that one run over one period (2 pi s) takes a fraction of a second."""

from __future__ import annotations

import math
from pathlib import Path

SMALL_STUDY = """
name = "small"
plant = "two_link_paper"
model = "two_link_paper_nominal"
schemes = ["uncompensated", "fbc", "ffc"]
[trajectory]
period = 6.283185307179586
joints = [
  [ { amplitude = 0.5, omega = 1.0, kind = "cos" }, { amplitude = 0.2, omega = 3.0, kind = "sin" } ],
  [ { amplitude = -0.2, omega = 2.0, kind = "sin" }, { amplitude = -0.5, omega = 1.0, kind = "cos" } ],
]
[disturbance]
joints = [ [ { amplitude = 10.0, omega = 1.0, kind = "sin" } ], [ { amplitude = 10.0, omega = 1.0, kind = "cos" } ] ]
[gains]
Kp = [100.0, 100.0]
Kv = [50.0, 50.0]
[design]
Q = 1000.0
R = 0.05
epsilon = 20.0
lambda = 1.0
L = 1e6
[fuzzy]
inputs = ["dq1", "dq2"]
[simulation]
periods = 1
dt = 0.01
rtol = 1e-6
atol = 1e-6
"""

PERIOD = 2 * math.pi


def write_small(tmp: Path, sweep_body: str, name: str = "sweep.toml") -> Path:
    """Write ``small.toml`` (the study) and the sweep file into ``tmp``; return the sweep's path."""
    tmp = Path(tmp)
    (tmp / "small.toml").write_text(SMALL_STUDY, encoding="utf-8")
    path = tmp / name
    path.write_text('study = "small.toml"\n' + sweep_body, encoding="utf-8")
    return path

"""What the real-arm study tests (tests/test_table1_ur5.py, tests/test_table1_panda.py) check alike: a cold Table 1 of
some schemes in a cache of its own, and a trajectory that keeps its margin to the URDF's joint and velocity limits."""

import numpy as np
import pytest

import armgen
from armgen.derive.study import load_study


def cold_table1(tmp_path_factory, name: str, schemes: list[str]):
    """``armgen.table1`` of the shipped study ``name`` with ``schemes`` only, built in an empty cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("ARMGEN_CACHE", str(tmp_path_factory.mktemp("armgen-cache")))
    try:
        return armgen.table1(armgen.load_study(name).replace({"schemes": schemes}))
    finally:
        mp.undo()


def assert_trajectory_margins(name: str, margin: float, velocity_fraction: float) -> None:
    """Over one period the desired trajectory stays ``margin`` (rad) inside every joint limit and below
    ``velocity_fraction`` of every velocity limit, and the study starts on it (q(0) = q_d(0), dq(0) = dq_d(0))."""
    study = load_study(name)
    t = np.linspace(0.0, study.period, 2001)
    q_d, dq_d, _ = study.trajectory.values(t)
    for j, link in enumerate(study.plant.links):
        f = link.limits
        assert q_d[j].min() >= f.lower + margin and q_d[j].max() <= f.upper - margin, j
        assert np.abs(dq_d[j]).max() <= velocity_fraction * f.velocity, j
    assert np.allclose(study.q0, q_d[:, 0], rtol=0, atol=1e-4) and np.allclose(study.dq0, dq_d[:, 0], rtol=0, atol=1e-12)

"""Excitation (derive/identification/excitation.py, runtime/api/exciting.py, ``armgen excite``): the written study
loads, its motion (read back through the study's own sinusoid sum) stays inside the robot's limits, its condition
number recomputed from that motion is the one reported and well below random-phase motions', and it identifies."""

import subprocess
import sys

import numpy as np
import pytest

import armgen
from armgen.derive.identification.base import base_parameters
from armgen.derive.identification.regressor import regressor, robot_pi
from armgen.derive.mechanics.robot import load_robot
from armgen.derive.study import load_study

from test_identification_fit import table, torques


def scaled_condition(robot, q, dq, ddq):
    reg = regressor(robot)
    W = base_parameters(reg).columns(reg.stacked(q, dq, ddq))
    s = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
    return s[0] / s[-1]


@pytest.fixture(scope="module")
def two_link(tmp_path_factory):
    out = tmp_path_factory.mktemp("excite") / "two_excitation.toml"
    res = armgen.excite("two_link_paper", out=out, max_acceleration=10.0, max_velocity=2.0)
    return res, out


def test_written_study_is_the_motion_inside_the_limits(two_link):
    res, out = two_link
    study = load_study(out)
    assert out.read_text().startswith("# Written by armgen excite")
    assert study.plant.name == study.model.name == "two_link_paper"
    t = np.linspace(0.0, res.motion.period, 5001)
    q, dq, ddq = study.trajectory.values(t)          # (3, n, len(t)): the study's own sinusoid sum
    assert np.all(np.abs(q) <= np.pi) and np.all(np.abs(dq) <= 2.0) and np.all(np.abs(ddq) <= 10.0)
    # the limits are used (the margin is 10 %: every joint reaches one of them within 12 %)
    reach = np.max([np.abs(dq).max(1) / 2.0, np.abs(ddq).max(1) / 10.0, np.ptp(q, axis=1) / (2 * np.pi)], axis=0)
    assert np.all(reach >= 0.88)
    # initial state on the motion
    assert np.allclose(study.q0, q[:, 0], atol=1e-12) and np.allclose(study.dq0, dq[:, 0], atol=1e-12)


def test_condition_number_is_the_motions_and_below_random_phase(two_link):
    res, out = two_link
    study = load_study(out)
    t = np.arange(100) * (res.motion.period / 100)
    q, dq, ddq = study.trajectory.values(t)
    cond = scaled_condition(load_robot("two_link_paper"), q.T, dq.T, ddq.T)
    assert cond == pytest.approx(res.motion.condition, rel=1e-9)
    assert res.motion.condition * 3 <= res.motion.random


def test_excitation_identifies_the_robot(two_link):
    res, _ = two_link
    plant = load_robot("two_link_paper")
    t = np.arange(0.0, 2 * res.motion.period, 0.005)
    q, dq, ddq = res.motion.values(t)
    out = armgen.identify("two_link_paper_nominal", table(t, q, torques(plant, q, dq, ddq), dq, ddq),
                          consistent=False)
    truth = out.base.beta(robot_pi(plant))
    assert np.linalg.norm(out.beta - truth) <= 1e-8 * np.linalg.norm(truth)


def test_a_robot_without_acceleration_limits_needs_one():
    with pytest.raises(armgen.InputError, match="no acceleration limit: give max_acceleration"):
        armgen.excite("ur5")
    r = subprocess.run([sys.executable, "-m", "armgen.runtime.cli", "excite", "ur5", "--margin", "1.5"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "--margin" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_six_joint_study_is_written_valid(tmp_path):
    """The study of a 6-joint robot loads (a default fuzzy system over its 12 states would have 5^12 rules)."""
    from armgen.derive.identification.excitation import Excitation
    from armgen.runtime.api.exciting import study_data
    from armgen.runtime.sweep.study_writer import to_toml
    robot = load_robot("ur5")
    a = np.full((6, 2), 0.1)
    motion = Excitation(10.0, np.zeros(6), a, -a, 5.0, 20.0)
    path = tmp_path / "s.toml"
    path.write_text(to_toml(study_data(robot, motion, "ur5")))
    study = load_study(path)
    q, dq, _ = study.trajectory.values(np.array([0.0]))
    assert np.allclose(q[:, 0], motion.values([0.0])[0][0]) and np.allclose(study.dq0, dq[:, 0])


@pytest.mark.slow
def test_example_identify_ur5_closes_the_loop(tmp_path):
    """examples/identify_ur5.py (2 seeds): the goals of issue 26 item 6 as it prints them (every base parameter
    with a relative standard error below 5 % within 5 % of the plant's, on each seed), and its UR5 excitation
    (``armgen.excite("ur5", max_acceleration=5.0)``) at least 5× better conditioned than the median random-phase
    motion under the same limits (item 3)."""
    import re
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, str(root / "examples" / "identify_ur5.py"), "--seeds", "2"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=3000, env={**__import__("os").environ,
                                                                           "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr[-2000:]
    share = float(re.search(r"standard errors of the plant's: ([\d.]+)%", r.stdout).group(1))
    precise, within = map(int, re.search(r"relative standard error below 5 %: (\d+), within 5 % of the plant's: "
                                         r"(\d+)", r.stdout).groups())
    ratio = float(re.search(r"worst joint and seed: ([\d.]+)", r.stdout).group(1))
    lo, hi = map(float, re.search(r"tool0: ([\d.]+) \.\. ([\d.]+) kg", r.stdout).groups())
    line = next(l for l in r.stdout.splitlines() if "nominal model / identified model, per joint:" in l)
    ep = [float(x) for x in re.findall(r"([\d.]+)x", line.split("per joint:")[1])]
    cond, random = map(float, re.search(r"base regressor ([\d.]+) \(median of 10 random-phase Fourier motions with "
                                        r"the same limits: ([\d.]+)", r.stdout).groups())
    assert cond * 5 <= random
    assert share >= 95 and ratio <= 1.5 and 2.94 <= lo <= hi <= 3.06 and len(ep) == 6 and min(ep) >= 10
    assert precise >= 40 and within == precise

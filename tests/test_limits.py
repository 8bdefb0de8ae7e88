"""Joint limits: read from URDF <limit> and from a DH robot file's [links.limits], printed by check, and the desired
motion checked against them (a crossing is a warning naming the joint, the time and the value; an error under
--strict). They change no dynamics: a robot's cache identity ignores them."""

import tomllib

import numpy as np
import pytest

import armgen
from armgen.derive.errors import InputError
from armgen.derive.mechanics.locate import resolve_robot
from armgen.derive.mechanics.robot import JointLimits, robot_from_dict
from armgen.derive.mechanics.urdf import load_urdf
from armgen.runtime.cli import main
from armgen.runtime.loop_cache import canonical
from urdf_chains import joint_xml, link_xml, robot_xml, write


def two_link():
    return tomllib.loads(resolve_robot("two_link_paper", None).read_text())


def test_a_dh_robot_files_limits_are_read_and_printed():
    data = two_link()
    data["links"][0]["limits"] = {"lower": -1.5, "upper": 2.0, "velocity": 3.0, "effort": 150.0}
    robot = robot_from_dict(data, source="r.toml")
    assert robot.links[0].limits == JointLimits(-1.5, 2.0, 3.0, 150.0, None)
    assert robot.links[1].limits == JointLimits()
    text = armgen.check(resolve_robot("two_link_paper", None)).describe()
    assert "limits: none given" in text
    assert "q in [-1.5, 2] rad, |dq| <= 3 rad/s, |tau| <= 150 N m" in robot_text(robot)


def robot_text(robot):
    from armgen.derive.mechanics.robot import describe_robot
    return describe_robot(robot)


@pytest.mark.parametrize("limits, field", [({"lower": 1.0, "upper": 1.0}, "limits.upper"),
                                           ({"velocity": 0.0}, "limits.velocity"), ({"effort": -5.0}, "limits.effort"),
                                           ({"speed": 1.0}, "limits.speed")])
def test_bad_limits_are_refused_naming_the_field_and_link(limits, field):
    data = two_link()
    data["links"][1]["limits"] = limits
    with pytest.raises(InputError) as err:
        robot_from_dict(data, source="r.toml")
    assert err.value.field == field and "link 2" in str(err.value)


def test_urdf_limits_continuous_joints_and_unknown_efforts(tmp_path):
    rng = np.random.default_rng(3)
    body = (link_xml("base", 1.0, rng) + link_xml("a", 1.0, rng) + link_xml("b", 1.0, rng)
            + joint_xml("j1", "revolute", "base", "a", axis=(0, 0, 1),
                        extra='    <limit lower="-1" upper="1.5" effort="0" velocity="2"/>\n')
            + joint_xml("j2", "continuous", "a", "b", xyz=(0.3, 0, 0), axis=(0, 0, 1),
                        extra='    <limit effort="12" velocity="4"/>\n'))
    robot = load_urdf(write(tmp_path, "arm.urdf", robot_xml("arm", body)))
    assert robot.links[0].limits == JointLimits(-1.0, 1.5, 2.0, None, None)   # effort 0: unknown
    assert robot.links[1].limits == JointLimits(None, None, 4.0, 12.0, None)  # continuous: no position limit


def test_limits_do_not_change_a_robots_cache_identity():
    plain = robot_from_dict(two_link(), source="r.toml")
    data = two_link()
    data["links"][0]["limits"] = {"lower": -1.0, "upper": 1.0}
    limited = robot_from_dict(data, source="r.toml")
    assert limited != plain and canonical(limited) == canonical(plain)


def test_a_motion_past_a_limit_is_a_warning_naming_joint_time_and_value_and_an_error_under_strict(tmp_path, capsys):
    ur5 = armgen.load_study("ur5")
    assert not any("limit" in w for w in ur5.spec.warnings)    # the shipped study stays inside its limits
    offset = list(ur5.spec.trajectory.offsets)
    offset[2] = 3.5                                             # joint 3 (elbow) is limited to ±π
    moved = ur5.replace({"trajectory.offset": offset})
    warning = [w for w in moved.spec.warnings if "upper limit" in w]
    assert len(warning) == 1 and "joint 3" in warning[0] and "at t = " in warning[0] and "3.14159" in warning[0]
    text = moved.describe()
    assert "joint 3: " in text and "below the upper limit" in text
    from pathlib import Path
    from armgen.runtime.sweep.study_writer import to_toml
    source = Path(ur5.spec.source)
    raw = tomllib.loads(source.read_text())
    raw["trajectory"]["offset"] = offset
    raw["plant"] = str(resolve_robot(raw["plant"], source.parent))
    raw["model"] = str(resolve_robot(raw["model"], source.parent))
    study_file = tmp_path / "past.toml"
    study_file.write_text(to_toml(raw))
    assert main(["check", str(study_file)]) == 0
    assert main(["check", "--strict", str(study_file)]) == 2
    err = capsys.readouterr().err
    assert "trajectory" in err and "joint 3" in err and "upper limit" in err


def test_runs_state_the_peak_torques_share_of_the_effort_limits_and_warn_past_them(tmp_path):
    """The paper's arm with effort limits 100 N m (joint 1) and 1000 N m (joint 2): the uncompensated run's peak
    |tau1| (about 185 N m) is past its limit, |tau2|'s within; the summary and table1.json say so."""
    from pathlib import Path
    data = two_link()
    data["name"] = "two_link_limited"
    data["links"][0]["limits"] = {"effort": 100.0}
    data["links"][1]["limits"] = {"effort": 1000.0}
    from armgen.runtime.sweep.study_writer import to_toml
    (tmp_path / "two_link_limited.toml").write_text(to_toml(data))
    paper = Path(armgen.load_study("paper").spec.source)
    text = paper.read_text().replace('plant = "two_link_paper"', 'plant = "two_link_limited"')
    text = text.replace('schemes = ["nominal", "uncompensated", "fuzzy", "fbc", "ffc"]', 'schemes = ["uncompensated"]')
    text = text.replace('name = "paper"', 'name = "limited"').replace("periods = 20", "periods = 1")
    (tmp_path / "limited.toml").write_text(text)
    table = armgen.table1(tmp_path / "limited.toml")
    peak = table.simulations["uncompensated"].metrics.peak_tau
    assert peak[0] > 100.0 and peak[1] < 1000.0
    summary = table.format()
    assert f"({100 * peak[0] / 100.0:.3g} % of effort)" in summary and f"({100 * peak[1] / 1000.0:.3g} % of effort)" \
        in summary
    warnings = [line for line in summary.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "tau1" in warnings[0] and "100 N m" in warnings[0]
    shares = table.as_dict()["schemes"]["uncompensated"]["effort_share"]
    assert shares == pytest.approx([peak[0] / 100.0, peak[1] / 1000.0], rel=1e-12)
    plain = armgen.table1(armgen.load_study("paper").replace({"schemes": ["uncompensated"],
                                                               "simulation.periods": 1}))
    assert "% of effort" not in plain.format() and plain.as_dict()["schemes"]["uncompensated"]["effort_share"] == \
        [None, None]


def sampled_result(tau):
    """A sampled run's SchemeResult whose every controller sample has the torques ``tau`` (rows: samples)."""
    from armgen.runtime.loops import SchemeResult
    from armgen.runtime.metrics import Metrics
    from armgen.runtime.trajectory import Trajectory
    tau = np.asarray(tau, dtype=float)
    t = np.arange(len(tau)) * 1e-3
    zeros = np.zeros_like(tau)
    samples = Trajectory("ffc", t, zeros, zeros, zeros, zeros, tau, zeros, np.zeros(len(t)))
    tv = np.abs(np.diff(tau, axis=0)).sum(axis=0)
    metrics = Metrics([0.0] * tau.shape[1], [0.0] * tau.shape[1], list(np.abs(tau).max(axis=0)),
                      list(np.sqrt((tau ** 2).mean(axis=0))), list(tv))
    return SchemeResult("ffc", samples, metrics, np.zeros((1, tau.shape[1])), samples=samples, sample_time=1e-3)


def test_the_export_verification_bounds_torques_by_the_effort_limits_and_ignores_tiny_ratios():
    """An xArm7-like wrist: the uncompensated loop's |tau2| is 0.0036 N m (0.02 % of a 20 N m limit), the
    controller's 0.063 N m: 17.5x the ratio bound, no sign of chattering. With the limit the joint passes (the
    floor drops its ratio); without one, today's ratio rule fails it; a torque past the limit fails either way."""
    from armgen.runtime.sampled.verify_export import torque_bound_violation
    n = 200
    ramp = np.linspace(0.0, 1.0, n)
    ref = sampled_result(np.column_stack([10.0 * ramp, 0.0036 * ramp]))
    res = sampled_result(np.column_stack([12.0 * ramp, 0.063 * ramp]))
    window = (0.0, (n - 1) * 1e-3)
    assert torque_bound_violation(res, ref, 3.0, window, (50.0, 20.0), 0.01) is None
    reason, t = torque_bound_violation(res, ref, 3.0, window)                # no limits: the ratio rule
    assert "tau2" in reason and "3 x the uncompensated" in reason
    reason, t = torque_bound_violation(res, ref, 3.0, window, (11.0, 20.0), 0.01)
    assert "peak |tau1|" in reason and "effort limit 11 N m" in reason and t == pytest.approx(1e-3 * np.argmax(
        12.0 * ramp > 11.0))
    # above the floor the ratio still applies: a 0.5 N m reference on the 20 N m wrist is 2.5 % of it
    ref2 = sampled_result(np.column_stack([10.0 * ramp, 0.5 * ramp]))
    res2 = sampled_result(np.column_stack([12.0 * ramp, 2.0 * ramp]))
    assert "tau2" in torque_bound_violation(res2, ref2, 3.0, window, (50.0, 20.0), 0.01)[0]


def test_a_wrapper_tightens_the_urdfs_limits_and_never_loosens_them(tmp_path):
    from armgen.derive.mechanics.robot import load_robot
    panda = resolve_robot("panda", None)
    text = panda.read_text()
    tight = tmp_path / "panda_tight.toml"
    tight.write_text(text.replace('name = "panda"', 'name = "panda_tight"') + "\n[limits]\n"
                     "panda_joint4 = { upper = -0.2, velocity = 1.5, acceleration = 10.0 }\n")
    robot = load_robot(tight)           # the wrapper names the URDF by package, so it loads from anywhere
    base = load_robot(panda)
    j4, b4 = robot.links[3].limits, base.links[3].limits
    assert (j4.lower, j4.upper, j4.velocity, j4.effort, j4.acceleration) == (b4.lower, -0.2, 1.5, b4.effort, 10.0)
    assert robot.links[0].limits == base.links[0].limits
    loose = tmp_path / "panda_loose.toml"
    loose.write_text(text.replace('name = "panda"', 'name = "panda_loose"') + "\n[limits]\n"
                     "panda_joint4 = { velocity = 5.0 }\n")
    with pytest.raises(InputError) as err:
        load_robot(loose)
    assert err.value.field == "limits.panda_joint4.velocity" and "never loosens" in str(err.value)
    unknown = tmp_path / "panda_unknown.toml"
    unknown.write_text(text.replace('name = "panda"', 'name = "panda_unknown"') + "\n[limits]\n"
                       "no_such_joint = { velocity = 1.0 }\n")
    with pytest.raises(InputError) as err:
        load_robot(unknown)
    assert err.value.field == "limits.no_such_joint"


def test_an_acceleration_limit_crossed_by_the_desired_motion_is_a_warning():
    from armgen.derive.study import limit_approaches
    ur5 = armgen.load_study("ur5").spec
    a = limit_approaches(ur5)[2]
    assert a.quickest > 0 and not a.problems()
    from dataclasses import replace
    tighter = replace(a, limits=JointLimits(acceleration=a.quickest / 2))
    problems = tighter.problems()
    assert len(problems) == 1 and "joint 3" in problems[0] and "acceleration limit" in problems[0]
    assert "% of the acceleration limit" in tighter.text()


@pytest.mark.slow
@pytest.mark.parametrize("study", ["ur5", "panda"])
def test_the_shipped_continuous_designs_still_fail_their_1khz_export_by_divergence(study, tmp_path):
    """The effort limits and the torque floor change no shipped export's outcome: the UR5's and the Panda's
    continuous-time designs diverge at 1 kHz (within 0.02 s) whatever the torque rules (ur5_1khz and paper_1khz
    verify: tests/test_table1_ur5_1khz.py, tests/test_table1_1khz.py)."""
    outcome = armgen.export("ffc", tmp_path / "out", study=study)
    assert outcome.status == "failed"
    assert "diverged" in outcome.verification.reason and outcome.verification.t < 0.02

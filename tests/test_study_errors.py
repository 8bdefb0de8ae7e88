"""Bad study files get one clear InputError naming the file and the field."""

import tomllib

import pytest

from armgen.derive.errors import InputError
from armgen.derive.study import load_study, shipped_study_path, study_from_dict
from armgen.runtime.cli import main


def paper_dict():
    return tomllib.loads(shipped_study_path("paper").read_text())


def load(d, tmp_path):
    return study_from_dict(d, source=str(tmp_path / "s.toml"), base=shipped_study_path("paper").parent)


def expect(d, tmp_path, field, words):
    with pytest.raises(InputError) as err:
        load(d, tmp_path)
    assert err.value.field == field, str(err.value)
    for w in words:
        assert w in str(err.value)
    assert "s.toml" in str(err.value)


def test_shipped_paper_study_loads_with_paper_values():
    s = load_study("paper")
    assert s.schemes == ("nominal", "uncompensated", "fuzzy", "fbc", "ffc")
    assert s.fuzzy.rules == 625 and s.n == 2
    assert abs(s.horizon - 40 * 3.141592653589793) < 1e-9
    t = 1.234
    qd = s.trajectory.values([t])[0][:, 0]
    import math
    assert abs(qd[0] - (0.5 * math.cos(t) + 0.2 * math.sin(3 * t))) < 1e-15
    assert abs(qd[1] - (-0.2 * math.sin(2 * t) - 0.5 * math.cos(t))) < 1e-15


def test_unknown_scheme(tmp_path):
    d = paper_dict(); d["schemes"] = ["ffc", "pid"]
    expect(d, tmp_path, "schemes", ["'pid'", "nominal"])


def test_negative_gain(tmp_path):
    d = paper_dict(); d["gains"]["Kp"] = [100.0, -1.0]
    expect(d, tmp_path, "gains.Kp[1]", ["> 0", "-1"])


def test_horizon_shorter_than_one_period(tmp_path):
    d = paper_dict(); del d["simulation"]["periods"]; d["simulation"]["horizon"] = 3.0
    expect(d, tmp_path, "simulation.horizon", ["shorter than one period"])


def test_window_outside_horizon(tmp_path):
    d = paper_dict(); d["simulation"]["window"] = [100.0, 200.0]
    expect(d, tmp_path, "simulation.window", ["≤ horizon"])


def test_no_positive_definite_P(tmp_path):
    d = paper_dict(); d["design"]["epsilon"] = 1e-4; d["design"]["R"] = 1.0
    expect(d, tmp_path, "design", ["epsilon", "R", "Q"])


def test_unknown_field(tmp_path):
    d = paper_dict(); d["design"]["gamma"] = 1.0
    expect(d, tmp_path, "design.gamma", ["unknown field"])


def test_rule_base_above_limit_says_how_to_shrink(tmp_path):
    d = paper_dict(); d["fuzzy"]["max_rules"] = 100
    expect(d, tmp_path, "fuzzy.inputs", ["625 rules", "fewer fuzzy.inputs", "max_rules"])


def test_cli_exit_code_2_on_bad_study(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    # robots are named, so they resolve as shipped robots from any folder
    bad.write_text(shipped_study_path("paper").read_text().replace('schemes = ["nominal"', 'schemes = ["bogus"'))
    assert main(["table1", "--study", str(bad), "--interpreted"]) == 2
    assert "'bogus'" in capsys.readouterr().err


def test_a_bare_robot_name_never_resolves_to_a_study_beside_it(tmp_path):
    """A study naming its robots by bare name skips study files of that name next to it (here a study called
    two_link_paper.toml): the shipped robots are found; a robot file of that name next to it still wins."""
    text = shipped_study_path("paper").read_text()
    (tmp_path / "two_link_paper.toml").write_text(text)            # a study with the robot's name
    (tmp_path / "mine.toml").write_text(text)
    s = load_study(tmp_path / "mine.toml")
    assert s.plant.name == "two_link_paper" and s.model.name == "two_link_paper_nominal"
    robot = (shipped_study_path("paper").parents[1] / "robots" / "two_link_paper.toml").read_text()
    (tmp_path / "two_link_paper.toml").write_text(robot.replace("coulomb = 80.0", "coulomb = 40.0", 1))
    assert "coulomb = 40.0" in (tmp_path / "two_link_paper.toml").read_text()
    beside = load_study(tmp_path / "mine.toml")
    assert beside.plant.links[0].coulomb == 40.0 != s.plant.links[0].coulomb

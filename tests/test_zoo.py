"""The model zoo (armgen.derive.mechanics.zoo): every arm loads by name, matches its file in the installed
example-robot-data and Pinocchio's own URDF parser (D, C dq + G, idyn to 1e-9 of the largest entry), and a bare name
resolves beside the study, then in the current folder, then among the shipped robots, then in the zoo."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import armgen
from armgen.derive.errors import InputError
from armgen.derive.mechanics.robot import load_robot
from armgen.derive.mechanics.zoo import ZOO, installed
from armgen.runtime.cli import main

from pin_reference import UrdfReference
from test_pinocchio import TOL, rel
from test_urdf_pinocchio import erd_file

# what the issue asks the zoo to hold, with the movable joints each arm keeps (counted from the URDFs by hand: the
# grippers of so100/so101 and z1's jointGripper locked, Kinova's fingers fixed joints in the file)
ASKED = {"ur3": 6, "ur5": 6, "ur10": 6, "panda": 7, "xarm7": 7, "kinova": 6, "so100": 5, "so101": 5, "z1": 6,
         "finger_edu": 3}
LOCKED = {"so100": {"gripper"}, "so101": {"gripper"}, "z1": {"jointGripper"},
          "panda": {"panda_finger_joint1", "panda_finger_joint2"}}


def test_the_zoo_holds_every_arm_asked_for():
    assert set(ASKED) <= set(ZOO)
    assert {n: ZOO[n].joints for n in ASKED} == ASKED


@pytest.mark.parametrize("name", sorted(ZOO))
def test_every_entry_is_in_the_installed_package_and_loads_by_name(name):
    entry = ZOO[name]
    assert installed(entry)
    assert str(erd_file(entry.path)).endswith(entry.path)          # one file of example-robot-data ends so
    robot = load_robot(name if name not in ("ur5", "panda") else f"zoo:{name}")
    assert robot.is_urdf and robot.name == name and robot.n == entry.joints
    assert robot.source == f"zoo:{name}" and robot.urdf == str(erd_file(entry.path))
    kept = {l.frame.name for l in robot.links}
    assert not kept & LOCKED.get(name, set())
    assert "zoo's entry" in robot.found


def pinocchio_urdf(path, locked, tmp_path):
    """``path``, or a copy whose locked joints that share a link's name are renamed (so100's joint and link
    ``gripper``: Pinocchio's buildReducedModel cannot tell their frames apart); nothing else changes."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    links = {el.get("name") for el in root.findall("link")}
    clash = {j for j in locked if j in links}
    if not clash:
        return path, locked
    for el in root.findall("joint"):
        if el.get("name") in clash:
            el.set("name", el.get("name") + "_joint")
    copy = tmp_path / Path(path).name
    ET.ElementTree(root).write(copy)
    return copy, {(j + "_joint" if j in clash else j): v for j, v in locked.items()}


@pytest.mark.parametrize("name", sorted(ZOO))
def test_every_entry_matches_pinocchio(name, functions_of, rng, tmp_path):
    """D, C dq + G and idyn (friction from the file: Pinocchio's damping dq + friction tanh(dq/0.01)) of each zoo arm
    against Pinocchio's model of the same URDF (root = the entry's base, its locked joints reduced away)."""
    entry = ZOO[name]
    robot = load_robot(f"zoo:{name}")
    ref = UrdfReference(*pinocchio_urdf(erd_file(entry.path), entry.lock, tmp_path), friction=entry.friction == "urdf")
    assert ref.model.nv == robot.n
    assert np.allclose(ref.model.gravity.linear, entry.gravity)
    f = functions_of(robot)
    worst = dict.fromkeys(("D", "Cdq+G", "idyn"), 0.0)
    for _ in range(20):
        q, dq, ddq = rng.uniform(-np.pi, np.pi, robot.n), rng.uniform(-2, 2, robot.n), rng.uniform(-5, 5, robot.n)
        D = ref.D(q)
        idyn = pin.rnea(ref.model, ref.data, ref.config(q), dq, ddq) + ref.F(dq)
        worst["D"] = max(worst["D"], rel(f["mass"](q), D))
        worst["Cdq+G"] = max(worst["Cdq+G"], rel(np.array(f["coriolis"](q, dq)) @ dq + np.array(f["gravity"](q)).ravel(),
                                                  ref.Cdq(q, dq) + ref.G(q)))
        worst["idyn"] = max(worst["idyn"], rel(f["idyn"](q, dq, ddq), idyn))
    assert max(worst.values()) <= TOL, worst


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_shipped_wrappers_keep_their_numbers_and_equal_the_zoo_entry(name):
    shipped, zoo = load_robot(name), load_robot(f"zoo:{name}")
    assert shipped.source.endswith(f"robots/{name}.toml") and "shipped robot" in shipped.found
    assert shipped.links == zoo.links and shipped.gravity == zoo.gravity and shipped.urdf == zoo.urdf


STUDY_TOML = """name = "{name}"
plant = "{robot}"
model = "{robot}"
"""


def test_a_bare_name_resolves_beside_the_study_then_cwd_then_shipped_then_zoo(tmp_path, monkeypatch):
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir(), there.mkdir()
    monkeypatch.chdir(here)
    assert "zoo's entry xarm7" in load_robot("xarm7").found                       # nothing else of that name
    (here / "xarm7.toml").write_text(STUDY_TOML.format(name="s", robot="x"))        # a study: skipped
    assert "zoo's entry xarm7" in load_robot("xarm7").found
    (here / "xarm7.toml").write_text('name = "so100"\nurdf = { package = "example-robot-data", '
                                     'path = "so_arm_description/urdf/so100.urdf" }\nlock = { gripper = 0.0 }\n')
    r = load_robot("xarm7")                                                        # the current folder's robot file
    assert r.name == "so100" and "current folder" in r.found
    (there / "xarm7.toml").write_text('urdf = { package = "example-robot-data", '
                                      'path = "finger_edu_description/robots/finger_edu.urdf" }\n'
                                      'name = "finger_beside"\n')
    r = load_robot("xarm7", base=there)                                           # beside the study comes first
    assert r.name == "finger_beside" and "beside the study" in r.found
    (here / "ur5.toml").unlink() if (here / "ur5.toml").exists() else None
    assert "shipped robot" in load_robot("ur5").found                              # shipped before the zoo


def test_a_study_takes_zoo_arms_as_plant_and_model_and_describe_says_which(tmp_path):
    study = armgen.load_study("panda").replace({"plant": "xarm7", "model": "zoo:xarm7"})
    assert (study.spec.plant.name, study.spec.model.name, study.n) == ("xarm7", "xarm7", 7)
    text = study.describe()
    assert "plant xarm7: 'xarm7': the zoo's entry xarm7 (example-robot-data" in text
    assert "model xarm7: 'zoo:xarm7': the zoo's entry xarm7" in text


def test_check_and_load_robot_by_name_say_the_zoo(capsys):
    assert main(["check", "kinova"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("robot kinova (zoo:kinova): 6 joints")
    assert "found: 'kinova': the zoo's entry kinova (example-robot-data 6" in out
    robot = armgen.load_robot("finger_edu")
    assert robot.n == 3 and robot.mass(np.zeros(3)).shape == (3, 3)


def test_generate_takes_a_zoo_name(tmp_path, capsys):
    out = tmp_path / "gen"
    assert main(["generate", "finger_edu", "--out", str(out)]) == 0
    assert (out / "finger_edu.h").is_file() and "finger_edu_mass" in (out / "finger_edu.h").read_text()


def test_robots_lists_shipped_and_zoo_with_joints_and_installed(capsys):
    listed = armgen.robots()
    zoo = {r.name: r for r in listed if r.kind == "zoo"}
    assert set(zoo) == set(ZOO)
    for name, joints in ASKED.items():
        assert zoo[name].joints == joints and zoo[name].installed
        assert zoo[name].source.startswith("example-robot-data 6") and zoo[name].source.endswith(ZOO[name].path)
    assert zoo["ur5"].shadowed and not zoo["xarm7"].shadowed
    shipped = {r.name: r for r in listed if r.kind == "shipped"}
    assert shipped["two_link_paper"].joints == 2 and shipped["panda"].joints == 7
    assert main(["robots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "joints", "installed", "source"]
    row = next(l for l in lines if l.startswith("xarm7 "))
    assert row.split()[:4] == ["xarm7", "7", "yes", "zoo,"] and "xarm_description/urdf/xarm7.urdf" in row
    assert any(l.startswith("zoo:ur5 ") for l in lines)


def test_a_zoo_arm_without_its_package_names_what_to_install(monkeypatch, capsys):
    from importlib import metadata

    from armgen.derive.mechanics import urdf, zoo

    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(urdf.metadata, "distribution", missing)
    monkeypatch.setattr(zoo, "package_version", lambda: None)
    with pytest.raises(InputError) as exc:
        load_robot("xarm7")
    assert exc.value.file == "zoo:xarm7" and exc.value.field == "urdf.package"
    assert "pip install example-robot-data" in str(exc.value)
    assert not installed(ZOO["xarm7"])


def test_an_unknown_zoo_name_lists_the_zoo(capsys):
    with pytest.raises(InputError, match="no zoo robot 'nope'; the zoo holds ur3, ur5"):
        load_robot("zoo:nope")
    assert main(["check", "not_an_arm"]) == 2
    assert "or the zoo's names (armgen robots)" in capsys.readouterr().err


def test_a_study_written_elsewhere_names_a_zoo_robot_by_its_reference(tmp_path):
    """What a sweep's best study writes for its robots (robot_reference): zoo:<name> for a zoo arm (no file to
    point at), the absolute path for a file; both load from another folder."""
    from armgen.derive.mechanics.robot import robot_reference

    zoo, shipped = load_robot("so101"), load_robot("two_link_paper")
    assert robot_reference(zoo) == "zoo:so101"
    assert robot_reference(shipped).startswith("/") and robot_reference(shipped).endswith("two_link_paper.toml")
    assert load_robot(robot_reference(zoo), base=tmp_path).links == zoo.links


Z1_STUDY = """name = "z1_study"
plant = "z1"
model = "zoo:z1"
schemes = ["nominal", "fbc"]
[trajectory]
period = 6.283185307179586
joints = [[{ amplitude = 0.3, omega = 1.0, kind = "sin" }], [{ amplitude = 0.2, omega = 1.0, kind = "cos" }],
          [{ amplitude = -0.3, omega = 1.0, kind = "cos" }], [{ amplitude = 0.3, omega = 1.0, kind = "sin" }],
          [{ amplitude = 0.3, omega = 1.0, kind = "cos" }], [{ amplitude = 0.3, omega = 2.0, kind = "sin" }]]
offset = [0.0, 1.0, -1.0, 0.0, 0.0, 0.0]
[gains]
Kp = 100.0
Kv = 20.0
[design]
Q = 100.0
R = 0.5
epsilon = 80.0
lambda = 1.0
L = 1e7
[fuzzy]
inputs = ["dq1", "dq2"]
centres = [-0.4, 0.0, 0.4]
sigma = 0.17
[initial]
q0 = [0.0, 1.2, -1.3, 0.0, 0.3, 0.0]
dq0 = [0.3, 0.0, 0.0, 0.3, 0.0, 0.6]
[simulation]
periods = 3
dt = 0.01
"""


def test_a_study_file_names_zoo_arms_and_check_says_which_it_took(tmp_path, capsys):
    (tmp_path / "z1_study.toml").write_text(Z1_STUDY)
    assert main(["check", str(tmp_path / "z1_study.toml")]) == 0
    out = capsys.readouterr().out
    assert "plant z1, model z1, 6 joints" in out.splitlines()[0]
    assert "  plant z1: 'z1': the zoo's entry z1 (example-robot-data 6" in out
    assert "  model z1: 'zoo:z1': the zoo's entry z1 (" in out
    # a robot file z1.toml beside the study comes first
    (tmp_path / "z1.toml").write_text('urdf = { package = "example-robot-data", path = "z1_description/urdf/z1.urdf" }\n'
                                      'name = "z1"\nlock = { jointGripper = 0.5 }\n')
    assert main(["check", str(tmp_path / "z1_study.toml")]) == 2    # plant and model: same name, other robots
    assert "different robots with the same name 'z1'" in capsys.readouterr().err

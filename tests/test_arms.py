"""Real arms by name (issue #15): the shipped wrappers robots/ur5.toml, ur5_payload.toml and panda.toml read their
URDF from the installed example-robot-data (armgen's [robots] extra) and resolve by name in check, generate, studies
and the Python API; without the distribution, one clear error says what to install. (Their dynamics against
Pinocchio: tests/test_urdf_pinocchio.py, which loads them by name.)"""

from importlib import metadata

import numpy as np
import pytest

import armgen
from armgen.derive.codegen.manifest import verify_generated
from armgen.derive.errors import InputError
from armgen.derive.mechanics.robot import load_robot
from armgen.derive.study import load_study
from armgen.runtime.cli import main

# <limit effort> of the URDFs (N m), as the shipped wrappers read them
EFFORT = {"ur5": [150.0, 150.0, 150.0, 28.0, 28.0, 28.0], "panda": [87.0] * 4 + [12.0] * 3}


@pytest.mark.parametrize("name,n", [("ur5", 6), ("ur5_payload", 6), ("panda", 7)])
def test_check_by_name(name, n, capsys):
    assert main(["check", name]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"robot {name} (") and f"{n} joints, URDF " in out
    assert ("ur_description/urdf/ur5_robot.urdf" if name.startswith("ur5") else "panda_description/urdf/panda.urdf") \
        in out
    assert out.count("  link ") == n and "warning" not in out


def test_the_wrappers_hold_what_their_comments_say():
    ur5, loaded, panda = load_robot("ur5"), load_robot("ur5_payload"), load_robot("panda")
    for robot in (ur5, loaded, panda):
        assert robot.is_urdf and robot.gravity == (0.0, 0.0, -9.81)
        assert [l.limits.effort for l in robot.links] == EFFORT["panda" if robot.name == "panda" else "ur5"]
    assert [l.frame.name for l in panda.links] == [f"panda_joint{i}" for i in range(1, 8)]   # fingers locked
    assert {"panda_leftfinger", "panda_rightfinger"} <= set(panda.links[6].frame.links)
    assert all(l.viscous == l.coulomb == 0.0 for l in ur5.links)      # the UR5's <dynamics> are zero
    # the plant of studies/ur5.toml: the same arm plus 3 kg on tool0 (lumped into body 6) and friction on every joint
    assert [l.mass for l in loaded.links[:5]] == [l.mass for l in ur5.links[:5]]
    assert loaded.links[5].mass == pytest.approx(ur5.links[5].mass + 3.0, abs=1e-12)
    assert all(l.viscous > 0 and l.coulomb > 0 for l in loaded.links)


def test_generate_by_name_writes_a_verified_folder(tmp_path):
    out = tmp_path / "ur5"
    assert main(["generate", "ur5", "--out", str(out)]) == 0
    m = verify_generated(out)
    assert m["name"] == "ur5" and len(m["functions"]) == 12
    assert main(["check", str(out)]) == 0


def test_python_api_by_name_matches_the_wrapper_file():
    robot = armgen.load_robot("ur5")
    q, dq = np.array([0.1, -1.0, 1.2, -1.5, -1.57, 0.3]), np.array([0.5, -0.2, 0.7, 0.1, 0.5, 1.0])
    # the gravity torque of the shoulder lift joint with the arm bent forward: tens of N m, below the 150 N m limit
    G = robot.gravity(q)
    assert 10.0 < abs(G[1]) < 150.0
    D = robot.mass(q)
    assert np.allclose(D, D.T, rtol=0, atol=1e-14) and np.all(np.linalg.eigvalsh(D) > 0)
    assert np.allclose(robot.idyn(q, dq, np.zeros(6)), robot.coriolis(q, dq) @ dq + G, rtol=1e-12, atol=1e-12)
    study = armgen.load_study("ur5")
    assert (study.plant.name, study.model.name) == ("ur5_payload", "ur5")


def test_study_names_robot_ur5_not_itself():
    """studies/ur5.toml names the robot ur5: resolved to robots/ur5.toml, not to the study file beside it."""
    study = load_study("ur5")
    assert study.model.source.endswith("robots/ur5.toml") and study.plant.source.endswith("robots/ur5_payload.toml")


@pytest.fixture
def without_example_robot_data(monkeypatch):
    """The extra not installed: importlib.metadata finds no distribution 'example-robot-data'."""
    real = metadata.distribution

    def distribution(name):
        if name.replace("_", "-").lower() == "example-robot-data":
            raise metadata.PackageNotFoundError(name)
        return real(name)
    monkeypatch.setattr(metadata, "distribution", distribution)


INSTALL = ("the URDF is read from the distribution 'example-robot-data', which is not installed: pip install "
           "example-robot-data (armgen's [robots] extra: pip install '.[robots]' in armgen's checkout)")


@pytest.mark.parametrize("argv", [["check", "ur5"], ["check", "panda"], ["generate", "ur5", "--out", "{tmp}/g"],
                                  ["check", "ur5", "--strict"]])
def test_without_the_extra_the_message_says_what_to_install(argv, tmp_path, capsys, without_example_robot_data):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert INSTALL in err and f"robots/{argv[1]}.toml" in err and "field 'urdf.package'" in err
    assert "Traceback" not in err and not (tmp_path / "g").exists()


def test_without_the_extra_studies_and_the_api_say_so_too(without_example_robot_data, tmp_path, capsys):
    with pytest.raises(InputError) as exc:
        armgen.load_robot("panda")
    assert INSTALL in str(exc.value)
    with pytest.raises(InputError) as exc:
        load_study("ur5")
    assert INSTALL in str(exc.value) and "robots/ur5_payload.toml" in str(exc.value)
    assert main(["table1", "--study", "ur5", "--out", str(tmp_path / "t")]) == 2
    assert INSTALL in capsys.readouterr().err and not (tmp_path / "t").exists()

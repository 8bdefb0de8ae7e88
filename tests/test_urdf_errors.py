"""URDF input: every refusal of the issue gives one InputError naming the element (checked on its message); the
CLI and studies take URDF files; a sweep cannot scale DH lengths of a URDF plant."""

import subprocess
import sys

import pytest

from armgen.derive.codegen.manifest import verify_generated
from armgen.derive.errors import InputError
from armgen.derive.mechanics.robot import load_robot
from armgen.runtime.cli import main

from urdf_chains import joint_xml, link_xml, robot_xml, write

AXIS_Z = (0, 0, 1)


def two_joint_urdf(*, j1="revolute", j2="revolute", extra="", name="arm2", link2_mass=1.0, axis2=AXIS_Z,
                   mimic=""):
    """A valid two-joint arm (base → l1 → l2), with pieces to break."""
    inert = dict(com=(0, 0, 0.1), rpy=(0, 0, 0), inertia=(0.01, 0.01, 0.005, 0, 0, 0))
    body = link_xml("base", None) + link_xml("l1", 1.0, **inert) + link_xml("l2", link2_mass, **inert)
    body += joint_xml("j1", j1, "base", "l1", (0, 0, 0.1), axis=AXIS_Z)
    body += joint_xml("j2", j2, "l1", "l2", (0, 0, 0.3), (1.5707963267948966, 0, 0), axis=axis2,
                      extra=f'    <mimic joint="{mimic}"/>\n' if mimic else "")
    return robot_xml(name, body + extra)


def refused(tmp_path, text, *, fname="arm.urdf", wrapper=None):
    """The InputError of loading ``text`` (a URDF), or of the ``wrapper`` TOML around it."""
    path = write(tmp_path, fname, text)
    if wrapper is not None:
        path = write(tmp_path, "arm.toml", f'urdf = "{fname}"\n{wrapper}\n')
    with pytest.raises(InputError) as exc:
        load_robot(path)
    return str(exc.value)


def test_the_valid_arm_loads(tmp_path):
    robot = load_robot(write(tmp_path, "arm.urdf", two_joint_urdf()))
    assert robot.n == 2 and robot.name == "arm2" and robot.is_urdf and robot.warnings == ()


@pytest.mark.parametrize("jtype", ["floating", "planar"])
def test_floating_and_planar_joints_are_refused(tmp_path, jtype):
    msg = refused(tmp_path, two_joint_urdf(j2=jtype))
    assert f"joint 'j2': field 'type': is a {jtype} joint on the base–tip chain" in msg


def test_a_mimic_joint_is_refused_unless_locked(tmp_path):
    text = two_joint_urdf(mimic="j1")
    msg = refused(tmp_path, text)
    assert "joint 'j2': field 'mimic': is a <mimic> of joint 'j1'" in msg and "lock = { j2 = 0.0 }" in msg
    toml = write(tmp_path, "locked.toml", 'urdf = "arm.urdf"\nlock = { j2 = 0.5 }\n')
    assert load_robot(toml).n == 1


def test_several_roots_are_refused(tmp_path):
    msg = refused(tmp_path, two_joint_urdf(extra=link_xml("stray", 1.0, com=(0, 0, 0), rpy=(0, 0, 0),
                                                          inertia=(1, 1, 1, 0, 0, 0))))
    assert "has several roots" in msg and "base, stray" in msg


def test_a_closed_chain_is_refused(tmp_path):
    msg = refused(tmp_path, two_joint_urdf(extra=joint_xml("j3", "revolute", "base", "l2", axis=AXIS_Z)))
    assert "joint 'j3': field 'child': link 'l2' is the child of joints 'j2' and 'j3': a closed chain" in msg


def test_a_loop_without_root_is_refused(tmp_path):
    body = (link_xml("a", 1.0, com=(0, 0, 0), rpy=(0, 0, 0), inertia=(1, 1, 1, 0, 0, 0))
            + link_xml("b", 1.0, com=(0, 0, 0), rpy=(0, 0, 0), inertia=(1, 1, 1, 0, 0, 0))
            + joint_xml("ab", "revolute", "a", "b", axis=AXIS_Z) + joint_xml("ba", "revolute", "b", "a", axis=AXIS_Z))
    assert "every link is some joint's child: a closed chain" in refused(tmp_path, robot_xml("loop", body))


def test_a_moving_link_without_inertial_is_refused(tmp_path):
    msg = refused(tmp_path, two_joint_urdf(link2_mass=None))
    assert "link 'l2': field 'inertial': link 'l2' (moved by joint 'j2') has no <inertial>" in msg
    assert "kinematics-only" in msg and "[links.l2] mass, com, inertia" in msg


def test_a_wrapper_supplies_the_missing_inertial(tmp_path, rng):
    write(tmp_path, "arm.urdf", two_joint_urdf(link2_mass=None))
    toml = write(tmp_path, "arm.toml", 'urdf = "arm.urdf"\n[links.l2]\nmass = 2.0\ncom = [0.0, 0.0, 0.2]\n'
                                       'inertia = [0.02, 0.02, 0.01, 0.0, 0.0, 0.0]\n')
    robot = load_robot(toml)
    assert robot.links[1].mass == 2.0 and robot.links[1].com == (0.0, 0.0, 0.2)


@pytest.mark.parametrize("axis,what", [((0, 0, 0), "non-zero finite direction"),
                                       ((float("nan"), 0, 1), "no _, inf or nan")])
def test_a_zero_or_non_finite_axis_is_refused(tmp_path, axis, what):
    msg = refused(tmp_path, two_joint_urdf(axis2=axis))
    assert "joint 'j2': field 'axis xyz'" in msg and what in msg


def test_the_axis_of_a_fixed_joint_is_ignored(tmp_path):
    robot = load_robot(write(tmp_path, "arm.urdf", two_joint_urdf(j2="fixed", axis2=(0, 0, 0))))
    assert robot.n == 1 and robot.links[0].frame.links == ("l1", "l2")


@pytest.mark.parametrize("key", ["base", "tip"])
def test_a_missing_base_or_tip_is_refused(tmp_path, key):
    msg = refused(tmp_path, two_joint_urdf(), wrapper=f'{key} = "nowhere"')
    assert f"field '{key}': names link 'nowhere', which is not a <link>" in msg and "base, l1, l2" in msg


def test_a_tip_not_below_the_base_is_refused(tmp_path):
    msg = refused(tmp_path, two_joint_urdf(), wrapper='base = "l2"\ntip = "l1"')
    assert "field 'tip': link 'l1' is not below the base link 'l2'" in msg


def test_branching_movable_joints_need_a_tip(tmp_path):
    extra = (link_xml("l3", 1.0, com=(0, 0, 0), rpy=(0, 0, 0), inertia=(0.01, 0.01, 0.01, 0, 0, 0))
             + joint_xml("j3", "prismatic", "l1", "l3", axis=(0, 1, 0)))
    msg = refused(tmp_path, two_joint_urdf(extra=extra))
    assert "the movable joints branch at link 'l1' (joints 'j2', 'j3')" in msg and 'tip = "<link>"' in msg
    robot = load_robot(write(tmp_path, "arm.toml", 'urdf = "arm.urdf"\ntip = "l2"\n'))
    assert robot.n == 2
    assert any("joint 'j3' is movable and off the base–tip chain: links l3 (1 kg)" in w for w in robot.warnings)


def test_a_doctype_is_refused_before_parsing(tmp_path):
    text = '<?xml version="1.0"?>\n<!DOCTYPE robot>\n' + two_joint_urdf().split("\n", 1)[1]
    assert "holds a DOCTYPE declaration: refused" in refused(tmp_path, text)


def test_an_entity_is_refused_before_any_expansion(tmp_path):
    """A billion-laughs file through the CLI in a subprocess (a timeout guards against a hang): exit 2, named."""
    lol = "".join(f'<!ENTITY l{i} "{("&l" + str(i - 1) + ";") * 10}">' for i in range(1, 10))
    text = f'<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY l0 "lol">{lol}]>\n<robot name="x">&l9;</robot>\n'
    path = write(tmp_path, "lol.urdf", text)
    r = subprocess.run([sys.executable, "-m", "armgen.runtime.cli", "check", str(path)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and "holds a DOCTYPE declaration: refused" in r.stderr
    entity_only = '<?xml version="1.0"?>\n<robot name="x"><!ENTITY a "b"></robot>\n'
    assert "holds a ENTITY declaration: refused" in refused(tmp_path, entity_only, fname="e.urdf")


def test_a_doctype_in_utf16_is_refused(tmp_path):
    path = tmp_path / "u16.urdf"
    path.write_bytes(('<?xml version="1.0" encoding="UTF-16"?>\n<!DOCTYPE robot>\n<robot name="x"/>\n')
                     .encode("utf-16"))
    with pytest.raises(InputError, match="DOCTYPE declaration: refused"):
        load_robot(path)


def test_a_file_over_10_mb_is_refused_by_size_before_reading(tmp_path, monkeypatch):
    import armgen.derive.mechanics.urdf as urdf

    path = tmp_path / "big.urdf"
    with open(path, "wb") as fh:
        fh.truncate(10 * 1024 * 1024 + 1)   # sparse: nothing to read
    monkeypatch.setattr(urdf, "open", lambda *a, **k: pytest.fail("the file was opened"), raising=False)
    with pytest.raises(InputError, match=r"is 10485761 bytes, above the 10 MB a URDF may have \(refused before "
                                         r"reading\)"):
        load_robot(path)


def test_an_invalid_robot_name_suggests_a_wrapper(tmp_path):
    msg = refused(tmp_path, two_joint_urdf(name="my-arm"))
    assert "the robot name 'my-arm' (<robot name>) is not a name of" in msg and 'name = "..."' in msg
    assert load_robot(write(tmp_path, "arm.toml", 'urdf = "arm.urdf"\nname = "my_arm"\n')).name == "my_arm"


def test_an_unknown_joint_type_is_refused(tmp_path):
    assert "joint 'j2': field 'type': has type 'spherical'" in refused(tmp_path, two_joint_urdf(j2="spherical"))


@pytest.mark.parametrize("wrapper,words", [
    ('colour = "red"', "unknown field(s) colour"),
    ("lock = { j9 = 0.0 }", "field 'lock': names joint 'j9', which is not a <joint>"),
    ("motor_inertia = { j9 = 0.1 }", "field 'motor_inertia.j9': names joint 'j9', which is not a movable joint"),
    ('friction = "yes"', "field 'friction': must be \"urdf\""),
    ("[links.base]\nmass = 1.0", "field 'links.base': link 'base' is fixed to the base (part of the world)"),
    ('[payload]\nlink = "l2"\nmass = -1.0', "field 'payload.mass': must be ≥ 0"),
    ('urdf = { package = "no-such-armgen-distribution", path = "x.urdf" }',
     "distribution 'no-such-armgen-distribution', which is not installed: pip install no-such-armgen-distribution"),
    ('urdf = { package = "pytest", path = "none/such.urdf" }', "no file of the installed 'pytest'"),
])
def test_wrapper_errors_name_the_field(tmp_path, wrapper, words):
    write(tmp_path, "arm.urdf", two_joint_urdf())
    text = wrapper if wrapper.startswith("urdf") else f'urdf = "arm.urdf"\n{wrapper}'
    with pytest.raises(InputError) as exc:
        load_robot(write(tmp_path, "arm.toml", text + "\n"))
    assert words in str(exc.value)


def test_payload_and_overrides_enter_the_lumped_body(tmp_path):
    write(tmp_path, "arm.urdf", two_joint_urdf())
    robot = load_robot(write(tmp_path, "arm.toml", 'urdf = "arm.urdf"\n[links.l2]\nmass = 3.0\n'
                             '[payload]\nlink = "l2"\nmass = 1.0\ncom = [0.0, 0.0, 0.5]\n'))
    body = robot.links[1]
    assert body.mass == 4.0 and abs(body.com[2] - (3.0 * 0.1 + 1.0 * 0.5) / 4.0) < 1e-15
    # parallel axes: ixx about the joint COM = 0.01 + 3 (0.2)^2... of each part about the common COM
    c = body.com[2]
    assert abs(body.inertia[0] - (0.01 + 3.0 * (0.1 - c) ** 2 + 1.0 * (0.5 - c) ** 2)) < 1e-15


def test_check_and_generate_take_a_urdf(tmp_path, capsys):
    path = write(tmp_path, "arm.urdf", two_joint_urdf())
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "robot arm2" in out and "joint j2, revolute about [0.0, 0.0, 1.0], moves l2" in out
    assert main(["generate", str(path), "--out", str(tmp_path / "g")]) == 0
    m = verify_generated(tmp_path / "g")
    assert m["name"] == "arm2" and "robot:arm.urdf" in m["inputs"] and len(m["functions"]) == 12
    assert m["metadata"]["robots"]["arm2"]["bodies"] == [{"joint": "j1", "links": ["l1"]},
                                                          {"joint": "j2", "links": ["l2"]}]
    assert main(["check", str(tmp_path / "missing.urdf")]) == 2


STUDY = """name = "urdf_study"
plant = "{plant}"
model = "arm.urdf"
schemes = ["uncompensated", "fbc"]
[trajectory]
period = 6.283185307179586
joints = [[{{ amplitude = 0.3, omega = 1.0 }}], [{{ amplitude = 0.2, omega = 2.0, kind = "cos" }}]]
[gains]
Kp = 100.0
Kv = 20.0
"""


def test_a_study_names_urdf_robots_and_a_sweep_cannot_scale_their_lengths(tmp_path):
    from armgen.derive.study import load_study
    from armgen.runtime.sweep.file import load_sweep

    write(tmp_path, "arm.urdf", two_joint_urdf())
    write(tmp_path, "plant.toml", 'urdf = "arm.urdf"\nname = "arm2_plant"\nfriction = { j1 = { viscous = 0.5 } }\n')
    study = load_study(write(tmp_path, "study.toml", STUDY.format(plant="plant.toml")))
    assert study.plant.name == "arm2_plant" and study.model.name == "arm2" and study.plant.links[0].viscous == 0.5
    sweep = 'study = "study.toml"\ngrid = [{ name = "plant.length", values = [0.9, 1.1] }]\n'
    with pytest.raises(InputError) as exc:
        load_sweep(write(tmp_path, "sweep.toml", sweep))
    assert ("axis 'plant.length' scales DH lengths, but the plant arm2_plant is a URDF robot" in str(exc.value)
            and "field 'grid[0].name'" in str(exc.value))
    ok = load_sweep(write(tmp_path, "sweep2.toml", 'study = "study.toml"\n'
                                                   'grid = [{ name = "plant.mass", values = [0.9, 1.1] }]\n'))
    assert len(ok.points) == 2
    # the best point's plant factors scale lumped bodies, which no robot file states: refused, not written wrong
    from armgen.runtime.sweep.study_writer import write_best_study
    with pytest.raises(InputError, match="the plant arm2_plant is a URDF robot: the point's plant factors"):
        write_best_study(ok, {"plant.mass": 1.1, "point": 1, "objective": 0.5}, tmp_path / "best.toml")
    assert not (tmp_path / "best.toml").exists()

"""Bad robot files: one clear InputError naming the file, the link and the field (never a traceback from
SymPy or CasADi); doubts are warnings, errors under strict checking; ``armgen check``'s exit codes."""

import pytest

from armgen.derive.errors import InputError
from armgen.derive.mechanics.robot import load_robot
from armgen.runtime.cli import main

HEAD = """name = "bad"
convention = "standard"
gravity = [0.0, -9.81, 0.0]

[[links]]
joint = "revolute"
dh = { a = 1.0, alpha = 0.0, d = 0.0, theta = 0.0 }
mass = 1.0
com = [-0.5, 0.0, 0.0]
inertia = [0.01, 0.1, 0.1, 0.0, 0.0, 0.0]
"""
LINK2 = """
[[links]]
joint = "revolute"
dh = { a = 0.8, alpha = 0.0, d = 0.0, theta = 0.0 }
mass = 1.5
com = [-0.4, 0.0, 0.0]
inertia = [0.01, 0.08, 0.08, 0.0, 0.0, 0.0]
friction = { viscous = 1.0, coulomb = 2.0, smoothing = 0.01 }
"""


def write(tmp_path, text, name="robot.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def link2_error(tmp_path, old, new, **kw):
    assert old in LINK2
    path = write(tmp_path, HEAD + LINK2.replace(old, new))
    with pytest.raises(InputError) as info:
        load_robot(path, **kw)
    e = info.value
    assert e.file == str(path) and str(path) in str(e)
    return e


def test_the_unmodified_file_is_valid(tmp_path):
    robot = load_robot(write(tmp_path, HEAD + LINK2))
    assert robot.n == 2 and robot.warnings == ()


@pytest.mark.parametrize("old,new,field,words", [
    ("mass = 1.5\n", "", "mass", "missing"),
    ("mass = 1.5\n", "mass = 1.5\ncolour = 3\n", "colour", "unknown"),
    ("theta = 0.0 }", "theta = 0.0, b = 1.0 }", "dh.b", "unknown"),
    ("mass = 1.5", "mass = -1.5", "mass", "≥ 0"),
    ("inertia = [0.01, 0.08, 0.08, 0.0, 0.0, 0.0]", "inertia = [0.01, 0.08, 0.08, 0.5, 0.0, 0.0]", "inertia",
     "positive semidefinite"),
    ("mass = 1.5", "mass = nan", "mass", "finite"),
    ("com = [-0.4, 0.0, 0.0]", "com = [-0.4, inf, 0.0]", "com[1]", "finite"),
    ("com = [-0.4, 0.0, 0.0]", "com = [-0.4, 0.0]", "com", "3 numbers"),
    ("inertia = [0.01, 0.08, 0.08, 0.0, 0.0, 0.0]", "inertia = [0.01, 0.08, 0.08]", "inertia", "6 numbers"),
    ('joint = "revolute"', 'joint = "spherical"', "joint", "revolute, prismatic"),
    ("smoothing = 0.01", "smoothing = -0.01", "friction.smoothing", "> 0"),
    ("smoothing = 0.01", "smoothing = 0.0", "friction.smoothing", "> 0"),
    ("mass = 1.5", 'mass = "heavy"', "mass", "number"),
], ids=["missing", "unknown", "unknown-dh", "negative-mass", "inertia-not-psd", "nan", "inf", "com-length",
        "inertia-length", "joint-type", "negative-smoothing", "zero-smoothing", "not-a-number"])
def test_bad_link_field(tmp_path, old, new, field, words):
    e = link2_error(tmp_path, old, new)
    assert (e.where, e.field) == ("link 2", field)
    assert f"link 2: field '{field}'" in str(e) and words in str(e)


def test_unknown_convention(tmp_path):
    path = write(tmp_path, (HEAD + LINK2).replace('"standard"', '"craig"'))
    with pytest.raises(InputError) as info:
        load_robot(path)
    assert info.value.field == "convention" and "standard, modified" in str(info.value)
    assert str(path) in str(info.value)


def test_not_toml(tmp_path):
    path = write(tmp_path, HEAD + "mass = = 3\n")
    with pytest.raises(InputError, match="not valid TOML") as info:
        load_robot(path)
    assert info.value.file == str(path)


def test_singular_mass_matrix_names_the_joint_that_moves_nothing(tmp_path):
    e = link2_error(tmp_path, "mass = 1.5\ncom = [-0.4, 0.0, 0.0]\ninertia = [0.01, 0.08, 0.08, 0.0, 0.0, 0.0]",
                    "mass = 0.0\ncom = [0.0, 0.0, 0.0]\ninertia = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]")
    assert (e.where, e.field) == ("link 2", "mass") and "singular" in str(e) and "joint 2" in str(e)


def test_singular_mass_matrix_from_redundant_axes(tmp_path):
    """Two prismatic joints along the same axis, only the second link has mass: each joint alone moves it,
    but q1 − q2 moves nothing."""
    head = HEAD.replace('joint = "revolute"', 'joint = "prismatic"').replace("mass = 1.0", "mass = 0.0")
    head = head.replace("inertia = [0.01, 0.1, 0.1, 0.0, 0.0, 0.0]", "inertia = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]")
    text = head + LINK2.replace('joint = "revolute"', 'joint = "prismatic"')
    with pytest.raises(InputError) as info:
        load_robot(write(tmp_path, text))
    e = info.value
    assert "singular" in str(e) and "joints 1, 2" in str(e) and e.where == "link 2"


@pytest.mark.parametrize("edit,field,words", [
    (("inertia = [0.01, 0.1, 0.1, 0.0, 0.0, 0.0]", "inertia = [0.01, 0.01, 0.1, 0.0, 0.0, 0.0]"), "inertia",
     "triangle inequality"),
    (("mass = 1.0\n", "mass = 0.0\n"), "mass", "massless link with rotational inertia"),
], ids=["triangle", "massless"])
def test_doubts_warn_and_fail_under_strict(tmp_path, edit, field, words):
    path = write(tmp_path, HEAD.replace(*edit) + LINK2)
    robot = load_robot(path)
    assert len(robot.warnings) == 1 and words in robot.warnings[0] and "link 1" in robot.warnings[0]
    with pytest.raises(InputError) as info:
        load_robot(path, strict=True)
    assert (info.value.where, info.value.field) == ("link 1", field) and words in str(info.value)


def test_puma560_loads_with_its_published_doubts():
    robot = load_robot("puma560")
    joined = "\n".join(robot.warnings)
    assert "link 1: field 'mass': massless link with rotational inertia" in joined
    assert "link 1: field 'inertia'" in joined and "triangle inequality" in joined
    with pytest.raises(InputError) as info:
        load_robot("puma560", strict=True)
    assert info.value.where == "link 1"


def test_cli_check_valid_file(capsys):
    assert main(["check", "three_link_planar"]) == 0
    out = capsys.readouterr().out
    assert "3 joints" in out and "mass=3 kg" in out and "mass=1 kg" in out and "warning" not in out


def test_cli_check_prints_warnings_and_strict_fails(capsys):
    assert main(["check", "puma560"]) == 0
    out = capsys.readouterr().out
    assert "6 joints" in out and "mass=17.4 kg" in out and "warning: link 1" in out
    assert main(["check", "puma560", "--strict"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("armgen: error:") and "link 1" in err and "Traceback" not in err


def test_cli_check_bad_file_exit_2(tmp_path, capsys):
    path = write(tmp_path, HEAD + LINK2.replace("mass = 1.5", "mass = -1.5"))
    assert main(["check", str(path)]) == 2
    cap = capsys.readouterr()
    assert str(path) in cap.err and "link 2: field 'mass'" in cap.err and cap.out == ""


def test_cli_check_missing_file_exit_2(tmp_path, capsys):
    assert main(["check", str(tmp_path / "nowhere.toml")]) == 2
    assert "not found" in capsys.readouterr().err

"""Reliability, inputs read as they are written (issue #21): numbers in URDF files and on the command line in
plain ASCII decimal, URDF chains of hundreds of fixed joints, compiler variables with an unbalanced quote, array
arguments of the Python API, limits on the work (joints, rules, frequencies against H and dt), echoed values cut
to 100 characters, and a URDF without links named as such."""

import logging
import tomllib
import warnings

import numpy as np
import pytest
from hostile import one_line
from urdf_chains import joint_xml, link_xml, robot_xml, write

import armgen
from armgen.derive.errors import InputError, shown, shown_path
from armgen.derive.files import parse_integer, parse_number
from armgen.derive.mechanics.robot import MAX_JOINTS, load_robot
from armgen.derive.study import MAX_RULES_LIMIT, shipped_study_path, study_from_dict
from armgen.runtime.cli import main
from armgen.runtime.compiled import compile_flags, compiler_command
from armgen.runtime.sampled.sampling import sampling_choice

INERT = dict(com=(0, 0, 0.1), rpy=(0, 0, 0), inertia=(0.01, 0.01, 0.005, 0, 0, 0))


def chain_urdf(*, fixed_before=0, movable=1, fixed_after=0, mass="1.0", fixed_mass=0.1) -> str:
    """base, ``fixed_before`` fixed joints, ``movable`` revolute joints (1 kg links), ``fixed_after`` fixed joints;
    every fixed link weighs ``fixed_mass``; the first movable link's mass is written as ``mass``."""
    body, prev = link_xml("base", None), "base"
    for i in range(fixed_before):
        body += link_xml(f"b{i}", fixed_mass, **INERT) + joint_xml(f"jb{i}", "fixed", prev, f"b{i}", (0, 0, 0.01))
        prev = f"b{i}"
    for k in range(movable):
        body += link_xml(f"m{k}", 1.0, **INERT) + joint_xml(f"jm{k}", "revolute", prev, f"m{k}", (0, 0, 0.1),
                                                           axis=(0, 0, 1) if k % 2 == 0 else (0, 1, 0))
        prev = f"m{k}"
    for i in range(fixed_after):
        body += link_xml(f"t{i}", fixed_mass, **INERT) + joint_xml(f"jt{i}", "fixed", prev, f"t{i}", (0, 0, 0.01))
        prev = f"t{i}"
    return robot_xml("chain", body).replace('<mass value="1.0"/>', f'<mass value="{mass}"/>', 1)


def refused(path, **kw) -> str:
    with pytest.raises(InputError) as info:
        load_robot(path, **kw)
    return str(info.value)


# ---------------------------------------------------------------------------------------------- 4: plain numbers
@pytest.mark.parametrize("text, value", [("10", 10.0), ("-1.5e-3", -1.5e-3), (".5", 0.5), ("5.", 5.0),
                                         ("+2E+2", 200.0), (" 0.25\t", 0.25)])
def test_plain_decimal_numbers_are_read(text, value):
    assert parse_number(text) == value


@pytest.mark.parametrize("text", ["1_0", "\u0661", "\u0661.\u0665", "\uff11", "inf", "-Infinity", "nan", "0x10",
                                  "1e", "e3", ".", "+", "1.5\u00a0", "", "1 2", "1,5"])
def test_other_spellings_are_no_numbers(text):
    with pytest.raises(ValueError):
        parse_number(text)


def test_whole_numbers_are_ascii_digits():
    assert parse_integer("12") == 12 and parse_integer("-3") == -3
    for text in ("1_0", "\u0664", "4.0", "", "+"):
        with pytest.raises(ValueError):
            parse_integer(text)


@pytest.mark.parametrize("mass", ["1_0", "\u0661", "inf", "nan", "0x10"])
def test_a_urdf_number_python_would_take_is_refused(tmp_path, mass):
    msg = refused(write(tmp_path, "arm.urdf", chain_urdf(mass=mass)))
    assert "link 'm0': field 'inertial mass value': must hold 1 plain decimal number" in msg


def test_urdf_numbers_in_plain_decimal_load(tmp_path):
    robot = load_robot(write(tmp_path, "arm.urdf", chain_urdf(mass=" 2.5e0 ")))
    assert robot.links[0].mass == 2.5


@pytest.mark.parametrize("argv, option", [
    (["sweep", "paper_design", "--workers", "1_0"], "--workers"),
    (["sweep", "paper_design", "--workers", "\u0664"], "--workers"),
    (["sweep", "paper_design", "--timeout", "1_0"], "--timeout"),
    (["table1", "--jobs", "\u0662"], "--jobs"),
    (["export", "--controller", "ffc", "--out", "x", "--sample-time", "1_0e-4"], "--sample-time"),
    (["export", "--controller", "ffc", "--out", "x", "--verify-horizon", "nan"], "--verify-horizon"),
    (["simulate", "--scheme", "ffc", "--sample-time", "\u0661e-3"], "--sample-time"),
    (["simulate", "--scheme", "ffc", "--sample-time", "nan"], "--sample-time"),
    (["table1", "--sample-time", "inf"], "--sample-time"),
    (["export", "--controller", "ffc", "--out", "x", "--sample-time", "x"], "--sample-time"),
    (["sweep", "paper_design", "--timeout", "nan"], "--timeout"),
])
def test_command_line_numbers_are_plain_decimal(argv, option, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert f"argument {option}: must be a " in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------- 10: long chains
def test_hundreds_of_fixed_joints_in_a_chain_load(tmp_path):
    """400 fixed joints before the one revolute joint (the default tip is found through them) and 400 after it."""
    robot = load_robot(write(tmp_path, "long.urdf", chain_urdf(fixed_before=400, fixed_after=400)))
    assert robot.n == 1
    assert robot.links[0].mass == pytest.approx(1.0 + 400 * 0.1, rel=1e-12)   # the links after it lumped
    assert len(robot.links[0].frame.links) == 401
    assert robot.links[0].frame.translation[2] == pytest.approx(400 * 0.01 + 0.1, rel=1e-12)


def test_a_long_fixed_branch_off_the_chain_is_lumped(tmp_path):
    text = chain_urdf(movable=1)
    branch, prev = "", "m0"
    for i in range(600):
        branch += link_xml(f"x{i}", 0.01, **INERT) + joint_xml(f"jx{i}", "fixed", prev, f"x{i}", (0.001, 0, 0))
        prev = f"x{i}"
    text = text.replace("</robot>", branch + "</robot>")
    robot = load_robot(write(tmp_path, "branch.urdf", text))
    assert robot.links[0].mass == pytest.approx(1.0 + 600 * 0.01, rel=1e-12)


# ---------------------------------------------------------------------------------------------- 11: CC, CFLAGS
@pytest.mark.parametrize("var, value", [("CC", 'gcc "-O2'), ("ARMGEN_CFLAGS", "-O2 '-g"), ("ARMGEN_CFLAGS", "-O2 \\")])
def test_an_unsplittable_compiler_variable_is_an_input_error(var, value, monkeypatch, tmp_path, capsys):
    monkeypatch.setenv(var, value)
    with pytest.raises(InputError, match=f"^{var} must be .* as a shell splits"):
        compiler_command() if var == "CC" else compile_flags()
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    assert main(["simulate", "--scheme", "uncompensated", "--horizon", "6.3", "--quiet",
                 "--out", str(tmp_path / "o")]) == 2
    line = one_line(capsys.readouterr().err)
    assert line.startswith(f"armgen: error: {var} must be") and "No " in line


def test_an_unsplittable_cc_argument_names_cc():
    with pytest.raises(InputError, match="^cc must be a command line"):
        compiler_command('"gcc')


# ---------------------------------------------------------------------------------------------- 13: API arrays
@pytest.fixture(scope="module")
def paper_robot():
    return armgen.load_robot("two_link_paper")


@pytest.mark.parametrize("q, words", [
    (np.zeros((0, 2)), "with N ≥ 1"),
    ([10**400, 0], "within the float range"),
    ([1j, 0], "got complex numbers"),
    (np.array([1j, 0.0]), "got complex numbers"),
    ([True, False], "real numbers"),
    (["0.1", "0.2"], "real numbers"),
    ([np.nan, 0.0], "finite"),
    ([[0.1, 0.2], [0.3]], "real numbers"),
])
def test_bad_joint_arrays_are_input_errors_naming_q(paper_robot, q, words):
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # no ComplexWarning, no silent cast
        with pytest.raises(InputError) as info:
            paper_robot.mass(q)
    assert info.value.field == "q" and words in str(info.value)


@pytest.mark.parametrize("method, args, name", [
    ("coriolis", ([0.1, 0.2], np.array([1j, 0.0])), "dq"),
    ("idyn", ([0.1, 0.2], [0.0, 0.0], np.zeros((0, 2))), "ddq"),
    ("fdyn", ([0.1, 0.2], [0.0, 0.0], [10**400, 0]), "tau"),
    ("friction", (np.array([0.0, 1j]),), "dq"),
])
def test_every_method_names_its_argument(paper_robot, method, args, name):
    with pytest.raises(InputError) as info:
        getattr(paper_robot, method)(*args)
    assert info.value.field == name


def test_good_arrays_still_evaluate(paper_robot):
    D = paper_robot.mass(np.array([0.1, 0.2]))
    assert np.array_equal(paper_robot.mass([0.1, 0.2]), D)
    assert np.array_equal(paper_robot.mass(np.array([0, 0], dtype=np.int32)), paper_robot.mass([0.0, 0.0]))
    assert paper_robot.mass(np.array([[0.1, 0.2]] * 3)).shape == (3, 2, 2)


# ---------------------------------------------------------------------------------------------- 15: limits on work
def dh_robot(n: int) -> str:
    link = ('[[links]]\njoint = "revolute"\ndh = { a = 0.3, alpha = 0.5, d = 0.1, theta = 0.0 }\nmass = 1.0\n'
            'com = [-0.1, 0.0, 0.0]\ninertia = [0.01, 0.02, 0.02, 0.0, 0.0, 0.0]\n')
    return 'name = "many"\nconvention = "standard"\n' + link * n


def test_joints_at_most_12(tmp_path, capsys):
    assert MAX_JOINTS == 12
    assert load_robot(write(tmp_path, "twelve.toml", dh_robot(12))).n == 12
    assert load_robot(write(tmp_path, "seven.toml", dh_robot(7))).n == 7
    assert main(["check", str(write(tmp_path, "fifty.toml", dh_robot(50)))]) == 2
    line = one_line(capsys.readouterr().err)
    assert "field 'links': has 50 movable joints, above the 12 armgen derives" in line
    msg = refused(write(tmp_path, "thirteen.urdf", chain_urdf(movable=13)))
    assert "field 'tip': has 13 movable joints, above the 12" in msg and "lock" in msg


def study_dict(name="paper"):
    return tomllib.loads(shipped_study_path(name).read_text())


def load(d, tmp_path, **kw):
    return study_from_dict(d, source=str(tmp_path / "s.toml"), base=shipped_study_path("paper").parent, **kw)


def test_rules_at_most_20000(tmp_path):
    assert 5**6 <= MAX_RULES_LIMIT < 1_000_000
    d = study_dict("three_link")   # 3 joints: 6 inputs
    d["fuzzy"].update(inputs=["q1", "dq1", "q2", "dq2", "q3", "dq3"], centres=[-1.0, -0.5, 0.0, 0.5, 1.0],
                      max_rules=15_625)
    d["design"].pop("L", None), d["design"].pop("theta0", None)
    assert load(d, tmp_path).fuzzy.rules == 15_625
    d["fuzzy"].update(centres=[-1.0 + 0.0645 * k for k in range(31)], inputs=["q1", "dq1", "q2", "dq2"],
                      max_rules=923_521)   # 31^4
    with pytest.raises(InputError) as info:
        load(d, tmp_path)
    assert info.value.field == "fuzzy.max_rules" and "integer in [1, 20000]" in str(info.value)
    d["fuzzy"]["max_rules"] = 20_000
    with pytest.raises(InputError) as info:
        load(d, tmp_path)
    assert info.value.field == "fuzzy.inputs" and "923521 rules" in str(info.value) and "at most 20000" in str(
        info.value)


def test_the_ur5_study_is_within_the_limits():
    s = armgen.load_study("ur5").spec
    assert s.fuzzy.rules == 729 and 2 * s.n + s.fuzzy.rules == 741


def fast_disturbance(d, omega):
    d["disturbance"]["joints"][0] = [{"amplitude": 1.0, "omega": omega}]
    return d


def test_a_frequency_above_half_the_output_rate_is_warned_and_refused_under_strict(tmp_path, capsys):
    d = fast_disturbance(study_dict(), 400.0)    # 63.7 Hz > 1/(2 dt) = 50 Hz at dt = 0.01 s
    assert d["simulation"].get("dt", 0.01) == 0.01
    s = load(d, tmp_path)
    assert any("field 'disturbance.joints[0][0].omega': 63.66 Hz" in w and "1/(2 dt) = 50 Hz" in w
               for w in s.warnings)
    with pytest.raises(InputError) as info:
        load(d, tmp_path, strict=True)
    assert info.value.field == "disturbance.joints[0][0].omega" and "strict" in str(info.value)
    assert not any("Hz" in w for w in load(fast_disturbance(study_dict(), 300.0), tmp_path).warnings)  # 47.7 Hz


def test_a_frequency_above_a_tenth_of_the_sample_rate_is_warned_and_refused_under_strict(tmp_path, caplog):
    d = fast_disturbance(study_dict(), 2 * np.pi * 60)   # 60 Hz: below 1/(2 dt) = 125 Hz at dt = 4 ms
    d["simulation"]["dt"] = 0.004
    s = load(d, tmp_path)
    assert not any("Hz" in w for w in s.warnings)
    with caplog.at_level(logging.WARNING, logger="armgen"):
        assert sampling_choice(s, sample_time=0.001).sample_time == 0.001      # 1/(10 H) = 100 Hz: fine
        assert not caplog.records
        assert sampling_choice(s, sample_time=0.002).sample_time == 0.002      # 1/(10 H) = 50 Hz
    assert any("above 1/(10 H) = 50 Hz for the sample time H = 0.002 s" in r.getMessage() for r in caplog.records)
    with pytest.raises(InputError) as info:
        sampling_choice(s, sample_time=0.002, strict=True)
    assert info.value.field == "sample_time" and "1/(10 H)" in str(info.value)
    d["sampling"] = {"sample_time": 0.002}
    assert any("1/(10 H) = 50 Hz" in w for w in load(d, tmp_path).warnings)     # the study's own H, at load
    with pytest.raises(InputError):
        load(d, tmp_path, strict=True)


def test_an_exports_sample_time_is_checked_against_the_frequencies_too(tmp_path, caplog):
    from armgen.runtime.sampled.verify_export import export_sampling
    d = fast_disturbance(study_dict(), 2 * np.pi * 60)   # 60 Hz
    d["simulation"]["dt"] = 0.004
    s = load(d, tmp_path)
    with caplog.at_level(logging.WARNING, logger="armgen"):
        assert export_sampling(s, 0.001) == (0.001, "double")          # 1/(10 H) = 100 Hz: fine
        assert not caplog.records
        assert export_sampling(s, 0.002)[0] == 0.002                   # 1/(10 H) = 50 Hz: warned
    assert any("above 1/(10 H) = 50 Hz" in r.getMessage() for r in caplog.records)
    with pytest.raises(InputError) as info:
        export_sampling(s, 0.002, strict=True)
    assert info.value.field == "sample_time"


@pytest.mark.parametrize("value", ["1_0", "\u0661\u0660", "0x10", "inf", " nan"])
def test_armgen_cc_timeout_is_a_plain_decimal_number(value, monkeypatch):
    from armgen.runtime.compiled import compile_timeout
    monkeypatch.setenv("ARMGEN_CC_TIMEOUT", value)
    with pytest.raises(InputError, match="^ARMGEN_CC_TIMEOUT must be a number of seconds"):
        compile_timeout()
    monkeypatch.setenv("ARMGEN_CC_TIMEOUT", "12.5")
    assert compile_timeout() == 12.5


# ---------------------------------------------------------------------------------------------- 16: echoed values
def test_shown_values_and_paths_are_cut():
    assert shown("abc") == "'abc'" and shown(1.5) == "1.5"
    long = shown("x" * 5_000_000)
    assert long == "'" + "x" * 100 + "'… (5000000 characters)"
    assert shown(list(range(100_000))).endswith(" characters)") and len(shown(list(range(100_000)))) < 130
    path = "/" + "d" * 300 + "/robot.toml"
    assert shown_path(path) == "…" + path[-100:] + f" ({len(path)} characters)"
    assert shown_path("/short/robot.toml") == "/short/robot.toml"


def test_a_5_mb_name_gives_a_short_error_line(tmp_path, capsys):
    name = "a" * 5_000_000 + "__"
    path = write(tmp_path, "big.toml", dh_robot(1).replace('name = "many"', f'name = "{name}"'))
    assert main(["check", str(path)]) == 2
    line = one_line(capsys.readouterr().err)
    assert len(line) < 400 and "field 'name'" in line and "… (5000002 characters)" in line


def test_a_long_urdf_link_name_and_a_long_field_are_cut(tmp_path):
    big = "L" * 1_000_000
    text = chain_urdf().replace("</robot>", f'  <link name="{big}"/>\n  <link name="{big}"/>\n</robot>')
    msg = refused(write(tmp_path, "dup.urdf", text))
    assert len(msg) < 500 and "is defined twice" in msg and "'… (1000000 characters)" in msg
    write(tmp_path, "arm.urdf", chain_urdf(movable=2))
    msg = refused(write(tmp_path, "w.toml", f'urdf = "arm.urdf"\nmotor_inertia = {{ {big} = 0.1 }}\n'))
    assert len(msg) < 600 and "which is not a movable joint" in msg and "(1000000 characters)" in msg


def test_a_long_path_keeps_its_end(tmp_path):
    deep = tmp_path
    for k in range(4):
        deep = deep / (f"{k}" * 60)
    deep.mkdir(parents=True)
    path = write(deep, "robot.toml", dh_robot(1).replace("mass = 1.0", "mass = -1.0"))
    with pytest.raises(InputError) as info:
        load_robot(path)
    msg = str(info.value)
    assert msg.startswith("…" + str(path)[-100:] + f" ({len(str(path))} characters): link 1: field 'mass'")
    assert info.value.file == str(path)
    with pytest.raises(InputError) as info:
        load_robot(deep / "missing.toml")
    assert len(str(info.value)) < 600 and "robot file not found" in str(info.value)


def test_a_long_output_path_keeps_its_end(tmp_path, capsys):
    deep = tmp_path
    for k in range(6):
        deep = deep / (f"{k}" * 100)
    deep.mkdir(parents=True)
    (deep / "taken").write_text("mine")
    assert main(["generate", "two_link_paper", "--out", str(deep / "taken" / "out")]) == 2
    line = one_line(capsys.readouterr().err)
    assert len(line) < 400 and line.count("…") == 2 and "characters)" in line and "exists and is not a folder" in line
    assert (deep / "taken").read_text() == "mine"


# ---------------------------------------------------------------------------------------------- 17: no links
def test_a_urdf_without_links_says_so(tmp_path):
    msg = refused(write(tmp_path, "empty.urdf", '<?xml version="1.0"?>\n<robot name="empty">\n</robot>\n'))
    assert "has no <link> elements" in msg and "closed chain" not in msg


def test_the_api_takes_no_string_for_a_number_of_seconds(tmp_path):
    with pytest.raises(InputError) as info:   # float("1_0") is 10
        armgen.sweep("paper_design", tmp_path / "o", timeout="1_0")
    assert info.value.field == "timeout" and "'1_0'" in str(info.value)
    assert not (tmp_path / "o").exists()

"""Reliability matrix, part 1: every malformed robot and study field gives one InputError naming the field,
the place (link i) and the allowed values or range. Table-driven: (id, mutation, where, field, words).

Extends tests/test_bad_input.py and tests/test_study_errors.py (those cases are not repeated here).
"""

import copy
import math
import tomllib

import pytest

from armgen.derive.errors import InputError
from armgen.derive.mechanics.locate import shipped_robot_path
from armgen.derive.mechanics.robot import robot_from_dict
from armgen.derive.study import shipped_study_path, study_from_dict
from robot_texts import BAD_ROBOT

DELETE = object()


def setv(path, value):
    """Mutation: set (or with ``DELETE``, remove) the entry at ``path`` (keys and list indices)."""
    def mutate(d, tmp_path):
        x = d
        for k in path[:-1]:
            x = x[k]
        if value is DELETE:
            del x[path[-1]]
        else:
            x[path[-1]] = copy.deepcopy(value)
    return mutate


def both(*mutations):
    def mutate(d, tmp_path):
        for m in mutations:
            m(d, tmp_path)
    return mutate


def robot_dict(name="two_link_paper"):
    return tomllib.loads(shipped_robot_path(name).read_text(encoding="utf-8"))


def study_dict():
    return tomllib.loads(shipped_study_path("paper").read_text(encoding="utf-8"))


L1, L2 = ("links", 0), ("links", 1)
nan, inf = math.nan, math.inf

# (id, mutation, where, field, words that must all be in the message)
ROBOT_CASES = [
    # top level
    ("name-missing", setv(("name",), DELETE), None, "name", ["missing"]),
    ("name-space", setv(("name",), "two link"), None, "name", ["letters, digits", "'two link'"]),
    ("name-leading-underscore", setv(("name",), "_arm"), None, "name", ["starting with a letter"]),
    ("name-double-underscore", setv(("name",), "my__arm"), None, "name", ["single underscores"]),
    ("name-trailing-underscore", setv(("name",), "arm_"), None, "name", ["not ending with _"]),
    ("name-non-ascii", setv(("name",), "bras_é"), None, "name", ["letters, digits"]),
    ("name-number", setv(("name",), 7), None, "name", ["got 7"]),
    ("name-empty", setv(("name",), ""), None, "name", ["got ''"]),
    ("name-65-characters", setv(("name",), "a" * 65), None, "name", ["at most 64"]),
    ("convention-missing", setv(("convention",), DELETE), None, "convention", ["missing"]),
    ("convention-number", setv(("convention",), 1), None, "convention", ["standard, modified", "got 1"]),
    ("gravity-length", setv(("gravity",), [0.0, -9.81]), None, "gravity", ["list of 3 numbers", "2 entries"]),
    ("gravity-string", setv(("gravity",), "down"), None, "gravity", ["list of 3 numbers", "'down'"]),
    ("gravity-nan", setv(("gravity",), [0.0, nan, 0.0]), None, "gravity[1]", ["finite"]),
    ("gravity-huge", setv(("gravity",), [0.0, -1e300, 0.0]), None, "gravity[1]", ["at most 1e+12"]),
    ("links-missing", setv(("links",), DELETE), None, "links", ["missing"]),
    ("links-empty", setv(("links",), []), None, "links", ["at least one"]),
    ("links-table", setv(("links",), {"joint": "revolute"}), None, "links", ["at least one"]),
    ("top-unknown", setv(("colour",), "red"), None, "colour", ["unknown", "allowed: convention"]),
    ("top-unknown-int-key", setv((3,), "x"), None, "3", ["unknown"]),
    # links
    ("link-not-table", setv(L1, 1.0), "link 1", None, ["must be a table with fields", "inertia"]),
    ("joint-missing", setv(L1 + ("joint",), DELETE), "link 1", "joint", ["missing"]),
    ("joint-number", setv(L1 + ("joint",), 0), "link 1", "joint", ["revolute, prismatic", "got 0"]),
    ("joint-case", setv(L2 + ("joint",), "Revolute"), "link 2", "joint", ["revolute, prismatic"]),
    ("dh-missing", setv(L1 + ("dh",), DELETE), "link 1", "dh", ["missing"]),
    ("dh-list", setv(L1 + ("dh",), [1.0, 0.0, 0.0, 0.0]), "link 1", "dh", ["table with fields a, alpha, d, theta"]),
    ("dh-alpha-missing", setv(L2 + ("dh", "alpha"), DELETE), "link 2", "dh.alpha", ["missing"]),
    ("dh-d-nan", setv(L2 + ("dh", "d"), nan), "link 2", "dh.d", ["finite"]),
    ("dh-theta-string", setv(L1 + ("dh", "theta"), "0"), "link 1", "dh.theta", ["number", "'0'"]),
    ("dh-a-bool", setv(L1 + ("dh", "a"), True), "link 1", "dh.a", ["number", "True"]),
    ("dh-a-huge", setv(L1 + ("dh", "a"), 1e200), "link 1", "dh.a", ["at most 1e+12 in magnitude"]),
    ("mass-bool", setv(L1 + ("mass",), True), "link 1", "mass", ["number"]),
    ("mass-minus-inf", setv(L1 + ("mass",), -inf), "link 1", "mass", ["finite"]),
    ("mass-huge-int", setv(L1 + ("mass",), 10**400), "link 1", "mass", ["finite"]),
    ("mass-huge", setv(L1 + ("mass",), 1.7e308), "link 1", "mass", ["at most 1e+12"]),
    ("com-string", setv(L1 + ("com",), "origin"), "link 1", "com", ["list of 3 numbers"]),
    ("com-entry-string", setv(L1 + ("com",), [0.0, 0.0, "x"]), "link 1", "com[2]", ["number", "'x'"]),
    ("com-nested", setv(L1 + ("com",), [[0.0], 0.0, 0.0]), "link 1", "com[0]", ["number"]),
    ("inertia-nan", setv(L2 + ("inertia",), [0.1, 0.1, 0.1, nan, 0.0, 0.0]), "link 2", "inertia[3]", ["finite"]),
    ("inertia-negative", setv(L2 + ("inertia",), [-0.1, 0.1, 0.1, 0.0, 0.0, 0.0]), "link 2", "inertia",
     ["not positive semidefinite", "smallest eigenvalue"]),
    ("inertia-too-long", setv(L2 + ("inertia",), [0.0] * 9), "link 2", "inertia", ["list of 6 numbers", "9 entries"]),
    ("friction-list", setv(L1 + ("friction",), [10.0, 80.0]), "link 1", "friction",
     ["table with fields viscous, coulomb, smoothing"]),
    ("friction-unknown", setv(L1 + ("friction", "static"), 1.0), "link 1", "friction.static",
     ["unknown", "allowed: viscous, coulomb, smoothing"]),
    ("friction-viscous-negative", setv(L1 + ("friction", "viscous"), -10.0), "link 1", "friction.viscous", ["≥ 0"]),
    ("friction-coulomb-negative", setv(L2 + ("friction", "coulomb"), -80.0), "link 2", "friction.coulomb", ["≥ 0"]),
    ("friction-coulomb-nan", setv(L2 + ("friction", "coulomb"), nan), "link 2", "friction.coulomb", ["finite"]),
    ("friction-smoothing-string", setv(L2 + ("friction", "smoothing"), "0.01"), "link 2", "friction.smoothing",
     ["number"]),
    ("friction-smoothing-inf", setv(L2 + ("friction", "smoothing"), inf), "link 2", "friction.smoothing", ["finite"]),
    ("motor-inertia-negative", setv(L1 + ("motor_inertia",), -0.1), "link 1", "motor_inertia", ["≥ 0"]),
    ("motor-inertia-inf", setv(L1 + ("motor_inertia",), inf), "link 1", "motor_inertia", ["finite"]),
    ("motor-inertia-list", setv(L1 + ("motor_inertia",), [0.1]), "link 1", "motor_inertia", ["number"]),
    ("massless-chain", both(setv(L1 + ("mass",), 0.0), setv(L2 + ("mass",), 0.0)), "link 1", "mass",
     ["singular", "joint 1 moves no mass"]),
]


def assert_names(e, where, field, words):
    """The message reads '<file>: <where>: field '<field>': <reason>' and the reason holds every word."""
    assert (e.where, e.field) == (where, field), str(e)
    prefix = ": ".join(p for p in (e.file, where, f"field '{field}'" if field else None) if p)
    assert str(e).startswith(prefix + ": "), str(e)
    for w in words:
        assert w in e.reason, (w, str(e))


@pytest.mark.parametrize("mutate,where,field,words", [c[1:] for c in ROBOT_CASES], ids=[c[0] for c in ROBOT_CASES])
def test_malformed_robot_field(mutate, where, field, words, tmp_path):
    d = robot_dict()
    mutate(d, tmp_path)
    src = str(tmp_path / "robot.toml")
    with pytest.raises(InputError) as info:
        robot_from_dict(d, source=src)
    e = info.value
    assert e.file == src, str(e)
    assert_names(e, where, field, words)


T = ("trajectory", "joints")


def model_file(text):
    """Mutation: write ``text`` to a robot file next to the study and name it as the model."""
    def mutate(d, tmp_path):
        (tmp_path / "bad_robot.toml").write_text(text, encoding="utf-8")
        d["model"] = "bad_robot.toml"
    return mutate


# (id, mutation, where, field, words); file is the study's unless the words start with "FILE:"
STUDY_CASES = [
    # top level
    ("not-a-table", lambda d, t: (d.clear(), d.update({"x": 1})), None, "x", ["unknown field", "allowed:"]),
    ("name-missing", setv(("name",), DELETE), None, "name", ["missing"]),
    ("name-space", setv(("name",), "my study"), None, "name", ["letters, digits", "'my study'"]),
    ("name-underscores", setv(("name",), "paper__2"), None, "name", ["single underscores"]),
    ("name-65-characters", setv(("name",), "p" * 65), None, "name", ["at most 64"]),
    ("unknown-top", setv(("solver",), "cvodes"), None, "solver", ["unknown field", "simulation"]),
    ("plant-missing", setv(("plant",), DELETE), None, "plant", ["missing"]),
    ("plant-number", setv(("plant",), 3), None, "plant", ["robot file path or a shipped robot's name", "got 3"]),
    ("plant-empty", setv(("plant",), ""), None, "plant", ["robot file path", "got ''"]),
    ("plant-not-found", setv(("plant",), "no_such_robot"), None, "plant", ["'no_such_robot'", "not found"]),
    ("model-not-found", setv(("model",), "robots/none.toml"), None, "model", ["'robots/none.toml'", "not found"]),
    ("plant-name-too-long", setv(("plant",), "a" * 300), None, "plant",
     ["'" + "a" * 100 + "'… (300 characters)", "not found"]),
    ("model-bad-file", model_file(BAD_ROBOT), "link 1", "mass", ["FILE:bad_robot.toml", "finite"]),
    ("model-not-toml", model_file("mass = = 1"), None, None, ["FILE:bad_robot.toml", "not valid TOML"]),
    ("model-joint-count", setv(("model",), "three_link_planar"), None, "model", ["has 3 joints but the plant has 2"]),
    ("plant-joint-count", setv(("plant",), "three_link_planar"), None, "model", ["has 2 joints but the plant has 3"]),
    ("model-other-robot-same-name", model_file(shipped_robot_path("two_link_paper").read_text(encoding="utf-8")
                                               .replace("mass = 1.5", "mass = 1.6", 1)), None, "model",
     ["'bad_robot.toml'", "different robots with the same name 'two_link_paper'"]),
    # schemes
    ("schemes-empty", setv(("schemes",), []), None, "schemes", ["non-empty", "nominal, uncompensated, fuzzy, fbc, ffc"]),
    ("schemes-string", setv(("schemes",), "ffc"), None, "schemes", ["non-empty list"]),
    ("schemes-twice", setv(("schemes",), ["ffc", "fbc", "ffc"]), None, "schemes", ["twice"]),
    ("schemes-ctc", setv(("schemes",), ["ctc"]), None, "schemes", ["unknown scheme 'ctc'", "allowed: nominal"]),
    # trajectory
    ("trajectory-missing", setv(("trajectory",), DELETE), None, "trajectory", ["missing"]),
    ("trajectory-list", setv(("trajectory",), [1, 2]), None, "trajectory", ["must be a table"]),
    ("period-missing", setv(("trajectory", "period"), DELETE), None, "trajectory.period", ["missing"]),
    ("period-zero", setv(("trajectory", "period"), 0.0), None, "trajectory.period", ["> 0", "got 0"]),
    ("period-negative", setv(("trajectory", "period"), -6.28), None, "trajectory.period", ["> 0"]),
    ("period-nan", setv(("trajectory", "period"), nan), None, "trajectory.period", ["finite"]),
    ("trajectory-unknown", setv(("trajectory", "amplitude"), 1.0), None, "trajectory.amplitude",
     ["unknown field", "joints, offset, period"]),
    ("trajectory-one-joint", setv(T, [[]]), None, "trajectory.joints", ["list of 2 lists of terms"]),
    ("trajectory-three-joints", setv(T, [[], [], []]), None, "trajectory.joints", ["list of 2"]),
    ("trajectory-joint-not-list", setv(T + (0,), {"amplitude": 1.0, "omega": 1.0}), None, "trajectory.joints[0]",
     ["list of terms {amplitude, omega, phase, kind}"]),
    ("term-not-table", setv(T + (1, 0), 0.5), None, "trajectory.joints[1][0]", ["must be a table"]),
    ("term-kind", setv(T + (0, 0, "kind"), "tan"), None, "trajectory.joints[0][0].kind", ["sin or cos", "'tan'"]),
    ("term-omega-negative", setv(T + (0, 1, "omega"), -3.0), None, "trajectory.joints[0][1].omega", ["≥ 0"]),
    ("term-amplitude-missing", setv(T + (1, 1, "amplitude"), DELETE), None, "trajectory.joints[1][1].amplitude",
     ["missing"]),
    ("term-omega-missing", setv(T + (1, 1, "omega"), DELETE), None, "trajectory.joints[1][1].omega", ["missing"]),
    ("term-unknown", setv(T + (0, 0, "frequency"), 1.0), None, "trajectory.joints[0][0].frequency",
     ["unknown field", "amplitude, kind, omega, phase"]),
    ("term-phase-inf", setv(T + (0, 0, "phase"), inf), None, "trajectory.joints[0][0].phase", ["finite"]),
    ("term-amplitude-huge", setv(T + (0, 0, "amplitude"), -1e300), None, "trajectory.joints[0][0].amplitude",
     ["at most 1e+12"]),
    ("trajectory-offset-length", setv(("trajectory", "offset"), [0.0]), None, "trajectory.offset",
     ["a number or a list of 2 numbers", "1 entries"]),
    # disturbance
    ("disturbance-number", setv(("disturbance",), 10.0), None, "disturbance", ["must be a table"]),
    ("disturbance-joints-number", setv(("disturbance", "joints"), 5), None, "disturbance.joints", ["list of 2"]),
    ("disturbance-one-joint", setv(("disturbance", "joints"), [[]]), None, "disturbance.joints", ["list of 2"]),
    ("disturbance-amplitude-string", setv(("disturbance", "joints", 0, 0, "amplitude"), "10"), None,
     "disturbance.joints[0][0].amplitude", ["number", "'10'"]),
    ("disturbance-offset-nan", setv(("disturbance", "offset"), [0.0, nan]), None, "disturbance.offset[1]", ["finite"]),
    # gains
    ("gains-missing", setv(("gains",), DELETE), None, "gains", ["missing"]),
    ("Kv-missing", setv(("gains", "Kv"), DELETE), None, "gains.Kv", ["missing"]),
    ("Kp-length", setv(("gains", "Kp"), [100.0]), None, "gains.Kp", ["list of 2 numbers"]),
    ("Kv-zero", setv(("gains", "Kv"), 0.0), None, "gains.Kv", ["> 0", "got 0"]),
    ("Kp-nan", setv(("gains", "Kp"), [nan, 100.0]), None, "gains.Kp[0]", ["finite"]),
    ("gains-unknown", setv(("gains", "Ki"), 1.0), None, "gains.Ki", ["unknown field", "Kp, Kv"]),
    # design
    ("design-not-table", setv(("design",), "default"), None, "design", ["must be a table"]),
    ("Q-length", setv(("design", "Q"), [1000.0, 1000.0]), None, "design.Q", ["list of 4 numbers", "2 entries"]),
    ("Q-zero", setv(("design", "Q"), 0.0), None, "design.Q", ["> 0"]),
    ("Q-huge", setv(("design", "Q"), 1e300), None, "design.Q", ["at most 1e+12"]),
    ("R-negative", setv(("design", "R"), -0.05), None, "design.R", ["> 0"]),
    ("R-nan-entry", setv(("design", "R"), [0.05, nan]), None, "design.R[1]", ["finite"]),
    ("R-denormal", setv(("design", "R"), 1e-320), None, "design", ["epsilon", "R", "overflows"]),
    ("epsilon-zero", setv(("design", "epsilon"), 0.0), None, "design.epsilon", ["> 0"]),
    ("epsilon-denormal", setv(("design", "epsilon"), 1e-320), None, "design", ["epsilon", "overflows"]),
    ("epsilon-tanh-negative", setv(("design", "epsilon_tanh"), -1.0), None, "design.epsilon_tanh", ["> 0"]),
    ("lambda-negative", setv(("design", "lambda"), -0.1), None, "design.lambda", ["≥ 0"]),
    ("lambda-string", setv(("design", "lambda"), "1"), None, "design.lambda", ["number"]),
    ("L-length", setv(("design", "L"), [1e6, 1e6]), None, "design.L", ["list of 625 numbers", "2 entries"]),
    ("L-negative", setv(("design", "L"), -1.0), None, "design.L", ["≥ 0"]),
    ("theta0-length", setv(("design", "theta0"), [0.0] * 624), None, "design.theta0", ["list of 625 numbers"]),
    ("theta0-inf", setv(("design", "theta0"), inf), None, "design.theta0", ["finite"]),
    # fuzzy
    ("inputs-empty", setv(("fuzzy", "inputs"), []), None, "fuzzy.inputs", ["non-empty", "q1, dq1, q2, dq2"]),
    ("inputs-string", setv(("fuzzy", "inputs"), "q1"), None, "fuzzy.inputs", ["non-empty list"]),
    ("inputs-unknown", setv(("fuzzy", "inputs"), ["q1", "q3"]), None, "fuzzy.inputs",
     ["unknown input 'q3'", "allowed: q1, dq1, q2, dq2"]),
    ("inputs-desired", setv(("fuzzy", "inputs"), ["q_d1"]), None, "fuzzy.inputs", ["unknown input 'q_d1'"]),
    ("inputs-unhashable", setv(("fuzzy", "inputs"), [["q1"]]), None, "fuzzy.inputs", ["unknown input ['q1']"]),
    ("inputs-twice", setv(("fuzzy", "inputs"), ["dq1", "dq2", "dq1"]), None, "fuzzy.inputs", ["twice"]),
    ("centres-empty", setv(("fuzzy", "centres"), []), None, "fuzzy.centres", ["non-empty list"]),
    ("centres-nan", setv(("fuzzy", "centres"), [-1.0, nan, 1.0]), None, "fuzzy.centres[1]", ["finite"]),
    ("centres-number", setv(("fuzzy", "centres"), 0.5), None, "fuzzy.centres", ["non-empty list"]),
    ("sigma-zero", setv(("fuzzy", "sigma"), 0.0), None, "fuzzy.sigma", ["> 0"]),
    ("sigma-negative", setv(("fuzzy", "sigma"), -0.2124), None, "fuzzy.sigma", ["> 0"]),
    ("sigma-underflowing", setv(("fuzzy", "sigma"), 1e-160), None, "fuzzy.sigma",
     ["in [1e-140, 1e+12]", "got 1e-160", "overflow"]),
    ("sigma-below-the-limit", setv(("fuzzy", "sigma"), 9e-141), None, "fuzzy.sigma", ["in [1e-140, 1e+12]"]),
    ("max-rules-zero", setv(("fuzzy", "max_rules"), 0), None, "fuzzy.max_rules", ["integer in [1, 20000]"]),
    ("max-rules-float", setv(("fuzzy", "max_rules"), 1000.0), None, "fuzzy.max_rules", ["integer", "1000.0"]),
    ("max-rules-huge", setv(("fuzzy", "max_rules"), 2**62), None, "fuzzy.max_rules", ["integer in [1, 20000]"]),
    ("rules-over-limit-non-adaptive", both(setv(("schemes",), ["nominal"]), setv(("fuzzy", "centres"),
     list(range(200)))), None, "fuzzy.inputs", ["1600000000 rules", "max_rules = 1000"]),
    ("fuzzy-unknown", setv(("fuzzy", "labels"), 5), None, "fuzzy.labels", ["unknown field", "centres"]),
    # initial
    ("q0-length", setv(("initial", "q0"), [0.0]), None, "initial.q0", ["a number or a list of 2 numbers"]),
    ("dq0-length", setv(("initial", "dq0"), [0.0, 0.0, 0.0]), None, "initial.dq0", ["list of 2 numbers", "3 entries"]),
    ("q0-nan", setv(("initial", "q0"), nan), None, "initial.q0", ["finite"]),
    ("dq0-string", setv(("initial", "dq0"), ["0", 0.0]), None, "initial.dq0[0]", ["number"]),
    ("initial-unknown", setv(("initial", "theta0"), 0.0), None, "initial.theta0", ["unknown field", "dq0, q0"]),
    # simulation
    ("horizon-and-periods", setv(("simulation", "horizon"), 100.0), None, "simulation.horizon",
     ["either simulation.horizon", "or simulation.periods, not both"]),
    ("periods-below-one", setv(("simulation", "periods"), 0.5), None, "simulation.periods", ["≥ 1"]),
    ("periods-huge", setv(("simulation", "periods"), 1e12), None, "simulation.periods", ["horizon", "beyond 1e+12"]),
    ("horizon-negative", both(setv(("simulation", "periods"), DELETE), setv(("simulation", "horizon"), -1.0)), None,
     "simulation.horizon", ["> 0"]),
    ("horizon-inf", both(setv(("simulation", "periods"), DELETE), setv(("simulation", "horizon"), inf)), None,
     "simulation.horizon", ["finite"]),
    ("dt-too-large", setv(("simulation", "dt"), 1.0), None, "simulation.dt", ["at most a tenth of the period"]),
    ("dt-zero", setv(("simulation", "dt"), 0.0), None, "simulation.dt", ["> 0"]),
    ("dt-too-many-samples", setv(("simulation", "dt"), 1e-6), None, "simulation.dt",
     ["629 states", "above 2e+08", "larger dt"]),
    ("window-one-number", setv(("simulation", "window"), [10.0]), None, "simulation.window", ["[t0, t1]"]),
    ("window-string", setv(("simulation", "window"), "last"), None, "simulation.window", ["[t0, t1]"]),
    ("window-reversed", setv(("simulation", "window"), [20.0, 10.0]), None, "simulation.window",
     ["0 ≤ t0 < t1 ≤ horizon"]),
    ("window-negative", setv(("simulation", "window"), [-1.0, 10.0]), None, "simulation.window", ["0 ≤ t0"]),
    ("window-one-step", setv(("simulation", "window"), [10.0, 10.01]), None, "simulation.window",
     ["at least two output steps"]),
    ("window-nan", setv(("simulation", "window"), [nan, 10.0]), None, "simulation.window", ["finite"]),
    ("rtol-zero", setv(("simulation", "rtol"), 0.0), None, "simulation.rtol", ["in [1e-14, 0.01]"]),
    ("rtol-large", setv(("simulation", "rtol"), 0.5), None, "simulation.rtol", ["in [1e-14, 0.01]", "got 0.5"]),
    ("rtol-below-cvodes", setv(("simulation", "rtol"), 1e-300), None, "simulation.rtol", ["in [1e-14, 0.01]"]),
    ("atol-negative", setv(("simulation", "atol"), -1e-8), None, "simulation.atol", ["in [1e-14, 0.01]"]),
    ("atol-below-cvodes", setv(("simulation", "atol"), 1e-300), None, "simulation.atol", ["in [1e-14, 0.01]"]),
    ("atol-nan", setv(("simulation", "atol"), nan), None, "simulation.atol", ["finite"]),
    ("simulation-unknown", setv(("simulation", "method"), "bdf"), None, "simulation.method",
     ["unknown field", "atol, dt, horizon, periods, rtol, window"]),
]


@pytest.mark.parametrize("mutate,where,field,words", [c[1:] for c in STUDY_CASES], ids=[c[0] for c in STUDY_CASES])
def test_malformed_study_field(mutate, where, field, words, tmp_path):
    d = study_dict()
    mutate(d, tmp_path)
    src = str(tmp_path / "s.toml")
    with pytest.raises(InputError) as info:
        study_from_dict(d, source=src, base=tmp_path)
    e = info.value
    file_words = [w[5:] for w in words if w.startswith("FILE:")]
    if file_words:  # the error is about a robot file the study names
        assert file_words[0] in e.file and "s.toml" not in e.file, str(e)
    else:
        assert e.file == src, str(e)
    assert_names(e, where, field, [w for w in words if not w.startswith("FILE:")])


def test_the_unmutated_files_are_valid(tmp_path):
    """The baseline of both tables loads, so each case above fails because of its one mutation."""
    assert robot_from_dict(robot_dict()).n == 2
    s = study_from_dict(study_dict(), source=str(tmp_path / "s.toml"), base=tmp_path)
    assert s.fuzzy.rules == 625 and s.schemes == ("nominal", "uncompensated", "fuzzy", "fbc", "ffc")

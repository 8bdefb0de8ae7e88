"""The field tables of the study, robot and sweep files (derive/study.py STUDY_FIELDS, derive/mechanics/robot.py
ROBOT_FIELDS, runtime/sweep/schema.py SWEEP_FIELDS; derive/fields.py) are what the validators enforce: every key a
table lists is accepted and no other, every number field's range and default are the ones the loader applies."""

import copy
import math
import tomllib

import pytest

from armgen.derive.errors import InputError
from armgen.derive.study import STUDY_FIELDS, TERM_FIELDS, shipped_study_path, study_from_dict

PAPER = tomllib.loads(shipped_study_path("paper").read_text())
#: fields of the trajectory kinds the paper's study (sinusoids) is not: tests/test_motions.py checks them on theirs
OTHER_KINDS = {"trajectory.cutoff", "trajectory.velocity", "trajectory.acceleration"}
NUMBERS = [f for f in STUDY_FIELDS.fields.values() if f.kind in ("number", "numbers")
           and f.name.count(".") == 1 and not f.name.startswith("disturbance.") and f.name not in OTHER_KINDS]


def load(data):
    return study_from_dict(data, source="t.toml", base=shipped_study_path("paper").parent)


def with_value(name, value):
    data = copy.deepcopy(PAPER)
    table, key = name.split(".")
    data.setdefault(table, {})[key] = value
    if name == "simulation.periods":
        data["simulation"].pop("horizon", None)
    if name == "simulation.horizon":
        data["simulation"].pop("periods", None)
    return data


def test_every_table_allows_exactly_its_fields():
    for table in ("", "trajectory", "gains", "design", "fuzzy", "initial", "simulation", "sampling"):
        data = copy.deepcopy(PAPER)
        target = data if not table else data.setdefault(table, {})
        target["not_a_field"] = 1
        with pytest.raises(InputError) as err:
            load(data)
        assert err.value.field == (f"{table}.not_a_field" if table else "not_a_field")
        assert sorted(STUDY_FIELDS.keys(table)) == sorted(str(err.value).split("allowed: ")[1].split(", "))


@pytest.mark.parametrize("field", [f for f in NUMBERS if f.low > -math.inf], ids=lambda f: f.name)
def test_a_number_at_or_below_its_lower_bound_is_refused_naming_it(field):
    bad = field.low if field.strict_low else field.low - abs(field.low) - 1.0
    with pytest.raises(InputError) as err:
        load(with_value(field.name, bad))
    assert err.value.field in (field.name, f"{field.name}[0]") and (">" in str(err.value) or "≥" in str(err.value)
                                                                     or "in [" in str(err.value))


@pytest.mark.parametrize("field", [f for f in NUMBERS if f.high < math.inf], ids=lambda f: f.name)
def test_a_number_above_its_upper_bound_is_refused_naming_it(field):
    with pytest.raises(InputError) as err:
        load(with_value(field.name, field.high * 10))
    assert err.value.field == field.name and f"{field.high:g}" in str(err.value)


@pytest.mark.parametrize("field", [f for f in NUMBERS if isinstance(f.default, float) and f.name.split(".")[0]
                                   in ("design", "simulation", "fuzzy", "sampling")], ids=lambda f: f.name)
def test_an_absent_number_takes_the_tables_default(field):
    data = copy.deepcopy(PAPER)
    table, key = field.name.split(".")
    data.get(table, {}).pop(key, None)
    study = load(data)
    attr = {"design.Q": None, "design.R": None, "design.L": "L", "design.theta0": "theta0", "design.lambda": "lam",
            "design.epsilon": "epsilon", "simulation.dt": "dt", "simulation.rtol": "rtol", "simulation.atol": "atol",
            "fuzzy.sigma": None, "sampling.torque_bound_ratio": None, "sampling.torque_floor": None}[field.name]
    if attr is None:
        value = {"design.Q": lambda s: s.Q[0, 0], "design.R": lambda s: s.R[0, 0],
                 "fuzzy.sigma": lambda s: s.fuzzy.sigma,
                 "sampling.torque_bound_ratio": lambda s: s.sampling.torque_bound_ratio,
                 "sampling.torque_floor": lambda s: s.sampling.torque_floor}[field.name](study)
    else:
        value = getattr(study, attr)
        value = float(value[0]) if hasattr(value, "__len__") else float(value)
    assert value == field.default


def test_a_sinusoid_term_allows_its_fields_and_requires_amplitude_and_omega():
    assert TERM_FIELDS.keys("") == {"amplitude", "omega", "phase", "kind"}
    data = copy.deepcopy(PAPER)
    del data["trajectory"]["joints"][0][0]["omega"]
    with pytest.raises(InputError) as err:
        load(data)
    assert err.value.field == "trajectory.joints[0][0].omega" and "missing" in str(err.value)


def test_the_table_lists_every_field_for_documents():
    rows = STUDY_FIELDS.rows()
    assert {r["name"] for r in rows} >= {"gains.Kp", "design.epsilon", "sampling.velocity"}
    kp = next(r for r in rows if r["name"] == "gains.Kp")
    assert kp["required"] and kp["unit"] == "1/s²" and kp["range"] == "> 0" and kp["size"] == "n"


def robot_data():
    from armgen.derive.mechanics.locate import resolve_robot
    return tomllib.loads(resolve_robot("two_link_paper", None).read_text())


def test_a_robot_links_fields_are_the_tables():
    from armgen.derive.mechanics.robot import ROBOT_FIELDS, robot_from_dict
    data = robot_data()
    data["links"][0]["not_a_field"] = 1
    with pytest.raises(InputError) as err:
        robot_from_dict(data, source="r.toml")
    assert err.value.field == "not_a_field" and "link 1" in str(err.value)
    assert sorted(ROBOT_FIELDS.keys("links[]")) == sorted(str(err.value).split("allowed: ")[1].split(", "))


@pytest.mark.parametrize("key", ["mass", "motor_inertia", "friction.viscous", "friction.coulomb", "friction.smoothing"])
def test_a_robot_number_below_its_bound_is_refused_and_an_absent_one_takes_its_default(key):
    from armgen.derive.mechanics.robot import ROBOT_FIELDS, robot_from_dict
    fld = ROBOT_FIELDS[f"links[].{key}"]
    data = robot_data()
    link = data["links"][0]
    table = link.setdefault("friction", {}) if key.startswith("friction.") else link
    table[key.split(".")[-1]] = fld.low if fld.strict_low else fld.low - 1.0
    with pytest.raises(InputError) as err:
        robot_from_dict(data, source="r.toml")
    assert err.value.field == key and "link 1" in str(err.value)
    if fld.default is not None and key != "mass":
        data = robot_data()
        link = data["links"][0]
        (link.get("friction", {}) if key.startswith("friction.") else link).pop(key.split(".")[-1], None)
        robot = robot_from_dict(data, source="r.toml")
        attr = key.split(".")[-1]
        assert getattr(robot.links[0], attr) == fld.default


SWEEP_BASE = """
study = "paper"
schemes = ["fbc"]
grid = [ { name = "R", values = [0.5] } ]
[random]
count = 2
axes = [ { name = "plant.mass", spread = 0.1 } ]
[constraints]
peak_tau = { ratio = 3.0 }
[objective]
metric = "Ep"
"""


@pytest.mark.parametrize("table", [
    "", "random", "constraints", "constraints.peak_tau", "objective", "grid[]", "random.axes[]"])
def test_every_sweep_table_allows_exactly_its_fields(tmp_path, table):
    from armgen.runtime.sweep.file import load_sweep
    from armgen.runtime.sweep.schema import SWEEP_FIELDS
    text = SWEEP_BASE
    if table == "":
        text = "extra = 1\n" + text
        where = "extra"
    elif table == "grid[]":
        text = text.replace('{ name = "R", values = [0.5] }', '{ name = "R", values = [0.5], extra = 1 }')
        where = "grid[0].extra"
    elif table == "random.axes[]":
        text = text.replace('spread = 0.1 }', 'spread = 0.1, extra = 1 }')
        where = "random.axes[0].extra"
    elif table == "constraints.peak_tau":
        text = text.replace("peak_tau = { ratio = 3.0 }", "peak_tau = { ratio = 3.0, extra = 1 }")
        where = "constraints.peak_tau.extra"
    else:
        text = text.replace(f"[{table}]\n", f"[{table}]\nextra = 1\n")
        where = f"{table}.extra"
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.field == where
    assert sorted(SWEEP_FIELDS.keys(table)) == sorted(str(err.value).split("allowed: ")[1].split(", "))


@pytest.mark.parametrize("old, new, where", [
    ('study = "paper"', 'study = "paper"\nhorizon = 0.0', "horizon"),
    ("spread = 0.1", "spread = 0.0", "random.axes[0].spread"),
    ("peak_tau = { ratio = 3.0 }", "peak_tau = { ratio = -1.0 }", "constraints.peak_tau.ratio"),
])
def test_a_sweep_number_outside_its_fields_range_is_refused_naming_it(tmp_path, old, new, where):
    from armgen.runtime.sweep.file import load_sweep
    path = tmp_path / "s.toml"
    path.write_text(SWEEP_BASE.replace(old, new))
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.field == where and "> 0" in str(err.value)

"""Reliability matrix, part 2: fuzzing the robot and study loaders.

Property: whatever the input — a shipped robot or the paper's study with keys deleted, values replaced by
random JSON-like values, NaN/inf/huge/denormal/negative numbers, unknown keys, wrong nesting; or random
text and bytes in a file — ``robot_from_dict``/``study_from_dict``/``load_robot``/``load_study`` either
return a valid model or raise exactly one :class:`InputError` naming a file. Never another exception type
(KeyError, TypeError, OverflowError, LinAlgError, RecursionError, ...), and never a NumPy warning: warnings
are turned into errors around each call, so an overflow inside the mass-matrix or eq. 21 checks fails too.
"""

import copy
import math
import os
import tomllib
import warnings

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from armgen.derive.errors import InputError
from armgen.derive.mechanics.locate import shipped_robot_path
from armgen.derive.mechanics.robot import Robot, load_robot, robot_from_dict
from armgen.derive.study import Study, load_study, shipped_study_path, study_from_dict

ROBOTS = ("two_link_paper", "two_link_paper_nominal", "three_link_planar", "puma560")
ROBOT_TEXT = {r: shipped_robot_path(r).read_text(encoding="utf-8") for r in ROBOTS}
ROBOT_DICTS = {r: tomllib.loads(t) for r, t in ROBOT_TEXT.items()}
STUDY_TEXT = shipped_study_path("paper").read_text(encoding="utf-8")
STUDY_DICT = tomllib.loads(STUDY_TEXT)
STUDY_BASE = shipped_study_path("paper").parent
# ARMGEN_FUZZ_EXAMPLES=5000 for a deeper run; 200 by default (about 10 s for the whole file)
EXAMPLES = int(os.environ.get("ARMGEN_FUZZ_EXAMPLES", "200"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])

SPECIAL = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7e308, 1e-320, -1e-320, 0.0, -0.0,
                           -1.0, 0, -1, 1, 2**63, 2**64, 10**400, -(10**400), 1e12, 1e13, True, False, "", "nan",
                           "1.0", [], {}, [[]], None])
SCALARS = (st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True)
           | st.text(max_size=12) | SPECIAL)
JSON = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner,
                                                                                        max_size=4), max_leaves=12)
# "special" and "negate" (which also scales by up to 1e300) are listed twice: numbers are most of the leaves
ACTIONS = st.sampled_from(["replace", "special", "special", "delete", "add_key", "wrap_list", "wrap_table", "unwrap",
                           "duplicate", "negate", "negate"])


def paths(node, prefix=()):
    """Every path (keys and list indices) to a node inside ``node``, the root included."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from paths(v, prefix + (i,))


def _at(node, path):
    for k in path:
        node = node[k]
    return node


def mutate(data, root):
    """Apply 1–4 random mutations to a deep copy of ``root``; returns the mutated value."""
    d = {"root": copy.deepcopy(root)}
    for _ in range(data.draw(st.integers(1, 4), label="mutations")):
        every = list(paths(d["root"]))
        leaves = [p for p in every if not isinstance(_at(d["root"], p), (dict, list))]
        pool = data.draw(st.sampled_from([every, leaves or every]), label="pool")  # half the time a leaf
        path = ("root",) + data.draw(st.sampled_from(pool), label="path")
        parent = d
        for k in path[:-1]:
            parent = parent[k]
        key, value = path[-1], parent[path[-1]]
        action = data.draw(ACTIONS, label="action")
        if action == "replace":
            parent[key] = data.draw(JSON, label="value")
        elif action == "special":
            parent[key] = data.draw(SPECIAL, label="value")
        elif action == "delete" and key != "root":
            del parent[key]
        elif action == "add_key" and isinstance(value, dict):
            value[data.draw(st.text(min_size=1, max_size=8), label="key")] = data.draw(JSON, label="value")
        elif action == "wrap_list":
            parent[key] = [value]
        elif action == "wrap_table":
            parent[key] = {data.draw(st.sampled_from(["x", "joints", "a", "period"]), label="key"): value}
        elif action == "unwrap" and isinstance(value, (list, dict)) and value:
            parent[key] = next(iter(value.values())) if isinstance(value, dict) else value[0]
        elif action == "duplicate" and isinstance(value, list):
            value.extend(copy.deepcopy(value))
        elif action == "negate" and isinstance(value, (int, float)) and not isinstance(value, bool):
            factor = data.draw(st.sampled_from([-1, -1e6, 1e6, 1e300, -1e300, 1e-300]), label="factor")
            try:
                parent[key] = value * factor
            except OverflowError:  # an int beyond the float range: keep it, it is odd enough
                pass
    return d["root"]


def valid_or_input_error(load, expected_type):
    """Run ``load()``: a valid model, or one InputError naming a file; NumPy/other warnings are errors."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            result = load()
        except InputError as exc:
            assert exc.file, f"InputError without a file: {exc}"
            assert str(exc) and exc.reason, "empty message"
            return exc
    assert isinstance(result, expected_type)
    return result


@FUZZ
@given(st.data(), st.sampled_from(ROBOTS))
def test_robot_from_dict_fuzz(data, name):
    d = mutate(data, ROBOT_DICTS[name])
    out = valid_or_input_error(lambda: robot_from_dict(d, source="fuzz.toml"), Robot)
    if isinstance(out, Robot):  # what was accepted is a usable robot
        assert out.n >= 1 and all(math.isfinite(l.mass) and l.mass >= 0 for l in out.links)
    else:
        assert out.file == "fuzz.toml"


@FUZZ
@given(st.data())
def test_study_from_dict_fuzz(data):
    d = mutate(data, STUDY_DICT)
    out = valid_or_input_error(lambda: study_from_dict(d, source="fuzz.toml", base=STUDY_BASE), Study)
    if isinstance(out, Study):
        assert 0 <= out.window[0] < out.window[1] <= out.horizon and out.dt <= out.period / 10
        assert out.L.shape == out.theta0.shape == (out.fuzzy.rules,)


@settings(max_examples=50, deadline=None)
@given(JSON)
@example(None)
@example([])
@example({"links": [{}]})
def test_non_table_roots(value):
    for load, typ in ((lambda: robot_from_dict(value), Robot), (lambda: study_from_dict(value), Study)):
        out = valid_or_input_error(load, typ)
        assert isinstance(out, InputError)  # no random value is a valid robot or study


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def text_edits(base):
    """Random character-level edits of a valid TOML text: parser errors and validation errors both."""
    @st.composite
    def edited(draw):
        text = base
        for _ in range(draw(st.integers(1, 5))):
            i = draw(st.integers(0, len(text)))
            j = min(len(text), i + draw(st.integers(0, 20)))
            text = text[:i] + draw(st.text(max_size=10)) + text[j:]
        return text
    return edited()


DEEP = "a = " + "[" * 5000 + "]" * 5000 + "\n"
FILE_CONTENT = (st.binary(max_size=300) | st.text(max_size=300)
                | text_edits(ROBOT_TEXT["two_link_paper"]) | text_edits(STUDY_TEXT))


@FUZZ
@given(FILE_CONTENT)
@example(DEEP)
@example("x = {" * 3000)
@example(b"\xff\xfe\x00bad")
@example(STUDY_TEXT.replace("periods = 20", "periods = nan"))
@example(ROBOT_TEXT["two_link_paper"].replace("mass = 1.0", "mass = 1e400"))
def test_load_files_fuzz(fuzz_dir, content):
    path = fuzz_dir / "input.toml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_bytes(content.encode("utf-8", "surrogatepass"))
    for load, typ in ((lambda: load_robot(path), Robot), (lambda: load_study(path), Study)):
        out = valid_or_input_error(load, typ)
        if isinstance(out, InputError) and out.where is None and out.field is None:
            assert out.file == str(path) or "not found" in out.reason, str(out)


def test_deeply_nested_toml_is_an_input_error(fuzz_dir):
    """tomllib recurses once per nesting level: without a guard this was a RecursionError."""
    path = fuzz_dir / "deep.toml"
    path.write_text(DEEP, encoding="utf-8")
    for load in (load_robot, load_study):
        with pytest.raises(InputError) as info:
            load(path)
        assert info.value.file == str(path) and "nested too deeply" in info.value.reason

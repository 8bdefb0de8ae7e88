"""Exported C controllers (armgen export): strict and sanitizer builds, agreement with the CasADi
controller function + the documented ZOH discretisation, return codes, float vs double."""

from __future__ import annotations

import numpy as np
import pytest

from armgen.derive.control.closed_loop import robot_functions
from armgen.derive.codegen.export_parts import build_parts
from armgen.derive.study import load_study

from export_support import export, feed, reference, rel_err, run, tool

# measured float-vs-double error of τ on random states: about 1.7e-7 of max|τ| (the reported bound is 1e-5)
FLOAT_TAU_BOUND = 1e-5


@pytest.fixture(scope="module")
def paper():
    return load_study("paper")


@pytest.fixture(scope="module")
def exports(paper, tmp_path_factory):
    """Every controller in double, ffc also in float; with harnesses (ffc double: ASan + UBSan)."""
    root = tmp_path_factory.mktemp("export")
    out = {}
    for c in ("ctc", "fuzzy", "fbc", "ffc"):
        ex = export(paper, c, root / c)
        flags = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g"] if c == "ffc" else []
        out[c] = (ex, ex.build_harness(root / f"h_{c}", extra=flags))
    ex = export(paper, "ffc", root / "ffc_float", precision="float")
    out["ffc_float"] = (ex, ex.build_harness(root / "h_ffc_float", extra=["-Wdouble-promotion"]))
    return out


def test_ffc_matches_casadi_at_1000_states_under_sanitizers(paper, exports):
    rows = random_states_with_outliers(paper, 1000)
    got = feed(exports["ffc"][1], rows)
    tau, th1, scale = reference(paper, "ffc", rows)
    assert np.all(got[:, 0] == 0)
    assert rel_err(got[:, 1:3], tau) < 1e-12
    assert rel_err(got[:, 3:], th1, scale) < 1e-12


@pytest.mark.parametrize("controller", ["ctc", "fuzzy", "fbc"])
def test_other_controllers_match_casadi(paper, exports, controller):
    rows = random_states_with_outliers(paper, 300, seed=7)
    ex, exe = exports[controller]
    if controller == "ctc":
        rows = rows[:, :11]
    got = feed(exe, rows)
    tau, th1, scale = reference(paper, controller, rows)
    assert np.all(got[:, 0] == 0)
    assert rel_err(got[:, 1:3], tau) < 1e-12
    if controller != "ctc":
        assert rel_err(got[:, 3:], th1, scale) < 1e-12


def test_schemes_differ(paper, exports):
    """fbc and ffc read the fuzzy inputs from different places: their torques differ."""
    rows = random_states_with_outliers(paper, 20, seed=3)
    a, b = feed(exports["fbc"][1], rows), feed(exports["ffc"][1], rows)
    assert np.max(np.abs(a[:, 1:3] - b[:, 1:3])) > 1e-3


def random_states_with_outliers(study, count, seed=11):
    from export_support import random_states
    rows = random_states(study, count, seed)
    rows[: count // 10, 1:11] *= 20.0  # fuzzy inputs far outside the centres: log-sum-exp must hold
    return rows


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("column", [0, 1, 4, 7, 10])
def test_nonfinite_input_gives_err_input_and_keeps_state(paper, exports, bad, column):
    rows = random_states_with_outliers(paper, 2, seed=5)
    rows[0, column] = bad
    got = feed(exports["ffc"][1], rows)
    assert got[0, 0] == 1 and np.all(got[0, 1:3] == 0)
    assert np.array_equal(got[0, 3:], rows[0, 11:])  # Θ̂ not advanced
    assert got[1, 0] == 0


def test_nonfinite_output_gives_err_output_and_keeps_state(paper, exports):
    rows = random_states_with_outliers(paper, 1, seed=5)
    rows[0, 11:] = 1e308  # ρ overflows
    got = feed(exports["ffc"][1], rows)
    assert got[0, 0] == 2 and np.all(got[0, 1:3] == 0)
    assert np.array_equal(got[0, 3:], rows[0, 11:])


def test_float_build_is_close_to_double(paper, exports):
    rows = random_states_with_outliers(paper, 500, seed=13)[50:]  # no outliers: float's range
    got = feed(exports["ffc_float"][1], rows)
    tau, th1, scale = reference(paper, "ffc", rows)
    assert np.all(got[:, 0] == 0)
    err = np.max(np.abs(got[:, 1:3] - tau)) / np.max(np.abs(tau))
    assert 1e-12 < err < FLOAT_TAU_BOUND  # really single precision, and close
    assert rel_err(got[:, 3:], th1, np.max(scale)) < FLOAT_TAU_BOUND


def test_float_source_is_single_precision(exports):
    src = exports["ffc_float"][0].source.read_text()
    for fn in ("sqrtf(", "expf(", "tanhf(", "sinf(", "cosf("):
        assert fn in src
    import re
    body = re.sub(r"/\*.*?\*/", "", src.split("#include <stddef.h>", 1)[1], flags=re.S)
    assert not re.search(r"\b(sin|cos|exp|tanh|sqrt|fmax)\(", body)
    literals = re.findall(r"(?<![\w.])\d+\.\d*(?:e[-+]?\d+)?f?|(?<![\w.])\d+e[-+]?\d+f?", body)
    assert len(literals) > 20 and all(x.endswith("f") for x in literals)
    assert "double" not in body


def test_plant_function_matches_fdyn(paper, rng):
    parts = build_parts(paper, "ffc")
    fdyn = robot_functions(paper.plant)["fdyn"]
    for x in rng.uniform(-2, 2, (20, 6)):
        a = np.array(parts.plant(x[:2], x[2:4], x[4:])).ravel()
        b = np.array(fdyn(x[:2], x[2:4], x[4:])).ravel()
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_gcc_strict_all_controllers_both_precisions(paper, exports, tmp_path):
    for key, (ex, _) in exports.items():
        run([tool("gcc"), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wshadow", "-c", ex.source,
             "-o", tmp_path / f"{key}.o"])


def test_unequally_spaced_centres_use_the_general_memberships(paper, tmp_path):
    """The exported ladder memberships need equally spaced centres; others keep the SX log-sum-exp form."""
    import dataclasses
    study = dataclasses.replace(paper, fuzzy=dataclasses.replace(paper.fuzzy, centres=(-1.0, -0.4, 0.0, 0.5, 1.0)))
    ex = export(study, "ffc", tmp_path / "uneven")
    assert f"{ex.prefix}_memberships(" not in ex.source.read_text()
    even = export(paper, "ffc", tmp_path / "even")
    assert f"{even.prefix}_memberships(" in even.source.read_text()
    rows = random_states_with_outliers(study, 200, seed=17)
    got = feed(ex.build_harness(tmp_path / "h"), rows)
    tau, th1, scale = reference(study, "ffc", rows)
    assert np.all(got[:, 0] == 0)
    assert rel_err(got[:, 1:3], tau) < 1e-12
    assert rel_err(got[:, 3:], th1, scale) < 1e-12

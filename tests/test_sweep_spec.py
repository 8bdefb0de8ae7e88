"""Sweep files: validation (clear InputErrors naming the field, exit code 2), enumeration of points,
stable run ids, Latin hypercube samples, and the mapping of axis values onto the closed loop's p."""

from __future__ import annotations

import dataclasses
import socket

import numpy as np
import pytest
from sweep_helpers import write_small

from armgen.derive.control.closed_loop import build_closed_loop
from armgen.derive.errors import InputError
from armgen.derive.study import load_study
from armgen.runtime.cli import main
from armgen.runtime.sweep.study_writer import to_toml
from armgen.runtime.sweep.file import load_sweep
from armgen.runtime.sweep.params import point_parameters

GOOD = """
schemes = ["fbc"]
grid = [ { name = "epsilon", grid = "log", from = 1, to = 100, count = 3 }, { name = "R", values = [0.05, 0.1] } ]
"""


def test_grid_points_runs_and_reference_dedup(tmp_path):
    sw = load_sweep(write_small(tmp_path, GOOD))
    assert [a.values for a in sw.grid][0] == pytest.approx((1.0, 10.0, 100.0))
    assert len(sw.points) == 6
    # one fbc run per point; the uncompensated reference ignores epsilon and R: a single run
    assert sum(r.role == "run" for r in sw.runs) == 6
    assert sum(r.role == "reference" for r in sw.runs) == 1
    assert len({r.run_id for r in sw.runs}) == 7
    # ids are stable: loading the same file again gives the same ids
    assert [r.run_id for r in load_sweep(write_small(tmp_path, GOOD)).runs] == [r.run_id for r in sw.runs]


def test_latin_hypercube_strata_and_seed(tmp_path):
    body = """
schemes = ["fbc"]
[random]
count = 10
seed = 7
axes = [ { name = "plant.mass", spread = 0.2 }, { name = "disturbance", from = 0.5, to = 2.0 } ]
"""
    sw = load_sweep(write_small(tmp_path, body))
    assert sw.columns == ["plant.link1.mass", "plant.link2.mass", "disturbance"]
    assert len(sw.points) == 10
    for c, (lo, hi) in zip(sw.columns, [(0.8, 1.2), (0.8, 1.2), (0.5, 2.0)]):
        x = np.array([p[c] for p in sw.points])
        strata = np.floor((x - lo) / (hi - lo) * 10).astype(int)
        assert sorted(strata) == list(range(10))      # one sample in each tenth of the range
    again = load_sweep(write_small(tmp_path, body))
    assert again.points == sw.points
    other = load_sweep(write_small(tmp_path, body.replace("seed = 7", "seed = 8")))
    assert other.points != sw.points
    # every sample changes the plant, so each needs its own reference run
    assert sum(r.role == "reference" for r in sw.runs) == 10


def test_design_point_parameters_equal_a_rebuilt_closed_loop(tmp_path):
    sw = load_sweep(write_small(tmp_path, GOOD))
    study = sw.study
    cl = build_closed_loop(study, "fbc")
    values = {"epsilon": 5.0, "R": 0.2, "L": 1e4, "lambda": 0.3, "Q_scale": 2.0, "Kp": 80.0}
    p = point_parameters(study, cl, values)
    ref = build_closed_loop(study.with_design(epsilon=5.0, epsilon_tanh=5.0, R=np.eye(2) * 0.2, Q=study.Q * 2,
                                              L=np.full(study.fuzzy.rules, 1e4), lam=0.3, Kp=np.full(2, 80.0)),
                            "fbc")
    assert np.allclose(p, ref.p_value, rtol=1e-10, atol=1e-12)
    assert not np.allclose(p, cl.p_value)


def test_plant_point_parameters_equal_a_rebuilt_closed_loop(tmp_path):
    sw = load_sweep(write_small(tmp_path, GOOD))
    study = sw.study
    cl = build_closed_loop(study, "uncompensated")
    values = {"plant.link2.mass": 1.1, "plant.length": 0.9, "plant.link1.friction": 0.5, "disturbance": 2.0}
    p = point_parameters(study, cl, values)
    links = list(study.plant.links)
    links[0] = dataclasses.replace(links[0], a=links[0].a * 0.9, viscous=links[0].viscous * 0.5,
                                   coulomb=links[0].coulomb * 0.5)
    links[1] = dataclasses.replace(links[1], a=links[1].a * 0.9, mass=links[1].mass * 1.1)
    plant = dataclasses.replace(study.plant, links=tuple(links), name="perturbed")
    ref = build_closed_loop(dataclasses.replace(study, plant=plant), "uncompensated")
    ds = ref.layout.slice("disturbance_scale")
    expect = ref.p_value.copy()
    expect[ds] = 2.0
    assert np.allclose(p, expect)


def test_rejected_design_raises_input_error(tmp_path):
    sw = load_sweep(write_small(tmp_path, GOOD))
    cl = build_closed_loop(sw.study, "fbc")
    with pytest.raises(InputError, match="epsilon = 0.01"):
        point_parameters(sw.study, cl, {"epsilon": 0.01})


@pytest.mark.parametrize("body, field, words", [
    ('grid = [ { name = "epsilonn", values = [1.0] } ]', "grid[0].name", "unknown axis 'epsilonn'"),
    ('grid = [ { name = "epsilon", grid = "log", from = 5, to = 5, count = 3 } ]', "grid[0].to", "empty range"),
    ('grid = [ { name = "epsilon", values = [] } ]', "grid[0].values", "empty range"),
    ('grid = [ { name = "epsilon", grid = "linear", from = 1, to = 5, count = -2 } ]', "grid[0].count", "positive"),
    ('grid = [ { name = "R", grid = "log", from = -1, to = 5, count = 2 } ]', "grid[0].from", "log grid"),
    ('grid = [ { name = "plant.link3.mass", values = [1.0] } ]', "grid[0].name", "links are numbered 1..2"),
    ('[random]\ncount = 0\naxes = [ { name = "plant.mass", spread = 0.2 } ]', "random.count", "positive"),
    ('[random]\ncount = 4\naxes = [ { name = "plant.mass", spread = 1.5 } ]', "random.axes[0].spread", "< 1"),
    ('[random]\ncount = 4\nmethod = "sobol"\naxes = [ { name = "plant.mass", spread = 0.2 } ]', "random.method",
     "lhs"),
    ('schemes = ["fbc", "pid"]\ngrid = [ { name = "R", values = [0.1] } ]', "schemes", "unknown scheme 'pid'"),
    ('horizon = 1.0\ngrid = [ { name = "R", values = [0.1] } ]', "horizon", "at least one period"),
    ('grid = [ { name = "R", values = [0.1] } ]\n[constraints]\npeak = 3', "constraints.peak", "unknown key"),
    ('schemes = ["fbc"]', "grid", "no axes"),
    ('grid = [ { name = "R", values = [0.1] } ]\n[constraints]\norder_margin = 0.01', "constraints.order_margin",
     "needs constraints.order"),
    ('grid = [ { name = "R", values = [0.1] } ]\n[constraints]\norder = ["fbc", "uncompensated"]\norder_margin = -1',
     "constraints.order_margin", ">= 0"),
    ('horizon = 1' + '0' * 400 + '\ngrid = [ { name = "R", values = [0.1] } ]', "horizon", "finite number"),
])
def test_bad_sweep_files_name_the_field(tmp_path, capsys, body, field, words):
    path = write_small(tmp_path, body + "\n")
    with pytest.raises(InputError) as exc:
        load_sweep(path)
    assert exc.value.field == field
    assert words in str(exc.value)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"field '{field}'" in err and str(path) in err
    assert not (tmp_path / "out" / "parts").exists()


def test_unreachable_scheduler_is_an_input_error(tmp_path, capsys):
    with socket.socket() as s:       # a free port with nothing listening on it
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = write_small(tmp_path, GOOD)
    rc = main(["sweep", str(path), "--out", str(tmp_path / "out"), "--scheduler", f"tcp://127.0.0.1:{port}",
               "--timeout", "2", "--quiet"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "--scheduler" in err and f"127.0.0.1:{port}" in err
    assert not list((tmp_path / "out").glob("parts/*.parquet"))


def test_shipped_sweeps_load():
    design = load_sweep("paper_design")
    assert set(design.schemes) == {"fuzzy", "fbc", "ffc"} and design.reference == "uncompensated"
    assert {"Q", "R", "epsilon", "lambda", "L"} <= set(design.columns)
    assert design.constraints["min_reduction"]["ffc"] == [246.0, 1050.0]
    assert design.constraints["order_margin"] == 0.001
    for ax in ("smoothing", "epsilon", "R", "lambda", "L"):
        sens = load_sweep(f"paper_sensitivity_{ax}")
        assert sens.columns == [ax] and len(sens.points) >= 2 and sens.horizon == load_study("paper").horizon
    mc = load_sweep("paper_montecarlo")
    assert mc.random_method == "lhs" and mc.seed == 1 and len(mc.points) == 64
    assert load_study("paper").horizon > design.horizon == 40.0


def test_toml_writer_round_trips():
    import tomllib
    data = {"name": "x", "n": 3, "f": 1e-6, "v": [1.0, 2.5], "t": {"a": [{"b": 1.0, "c": "cos"}], "d": True},
            "links": [{"mass": 1.0, "dh": {"a": 1.0}}, {"mass": 2.0, "dh": {"a": 0.5}}]}
    assert tomllib.loads(to_toml(data, "header\nline 2")) == data

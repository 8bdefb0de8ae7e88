"""`armgen table1` integrates schemes in threads: the same numbers as one at a time, and a failing
scheme still leaves the others' results and files."""

import json

import numpy as np

from armgen.runtime import study_run
from armgen.runtime.cli import main

from poison import T_POISON, poisoned

HORIZON = "7.0"  # s: one period of the trajectory plus a little, enough for every scheme's window


def table1(out, *args):
    code = main(["table1", "--horizon", HORIZON, "--out", str(out), "--quiet", "--interpreted", *args])
    summary = out / ("table1.json" if code == 0 else "table1.partial.json")  # a failed run: its own name
    return code, json.loads(summary.read_text())


def test_threads_give_the_numbers_of_one_at_a_time(tmp_path):
    code1, one = table1(tmp_path / "one", "--jobs", "1")
    code2, two = table1(tmp_path / "two", "--jobs", "3")
    assert code1 == code2 == 0
    assert list(two["schemes"]) == list(one["schemes"])  # the study's order, not the order they finished in
    for scheme, m in one["schemes"].items():
        for key, v in m.items():
            assert np.array_equal(np.asarray(two["schemes"][scheme][key]), np.asarray(v)), (scheme, key)
    for scheme in one["schemes"]:
        assert (tmp_path / "two" / f"{scheme}.csv").read_bytes() == (tmp_path / "one" / f"{scheme}.csv").read_bytes()


def test_a_failing_scheme_leaves_the_others_written(tmp_path, monkeypatch):
    real = study_run.loop_functions

    def fake(study, scheme, **kw):
        loop = real(study, scheme, **kw)
        return loop._replace(rhs=poisoned(loop.closed_loop)) if scheme == "fbc" else loop

    monkeypatch.setattr(study_run, "loop_functions", fake)
    code, res = table1(tmp_path, "--jobs", "2")
    assert code == 1
    assert "error" in res["schemes"]["fbc"] and abs(res["schemes"]["fbc"]["t_fail"] - T_POISON) <= 0.011
    for scheme in ("nominal", "uncompensated", "fuzzy", "ffc"):
        assert "Ep" in res["schemes"][scheme]
        assert (tmp_path / f"{scheme}.png").stat().st_size > 1000
    rows = (tmp_path / "fbc.partial.csv").read_text().strip().splitlines()  # the partial trajectory, header off
    assert len(rows) - 1 == round(res["schemes"]["fbc"]["t_fail"] / 0.01) + 1
    assert not (tmp_path / "fbc.csv").exists() and not (tmp_path / "table1.json").exists()


def test_jobs_below_one_is_refused_by_name(tmp_path, capsys):
    assert main(["table1", "--jobs", "0", "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("armgen: error: field '--jobs': must be at least 1") and "Traceback" not in err
    assert not (tmp_path / "table1.json").exists()

"""Sampled runs from the command line: bad input, precedence of the sampling settings, table1.json, partial
results under their own names, and a sweep over the sample time."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from armgen.derive.errors import InputError
from armgen.derive.study import load_study
from armgen.runtime.cli import main
from armgen.runtime.sampled.sampling import sampling_choice
from armgen.runtime.api.table1 import settings_of

from sweep_helpers import write_small

DATA = Path(__file__).parent / "data"
PERIOD = "6.283185307179586"


def study_copy(base: Path, extra: str = "") -> str:
    """A test study's text with its plant robot file as an absolute path (so the copy loads anywhere)."""
    text = base.read_text(encoding="utf-8")
    plant = re.search(r'^plant = "(\w+)"', text, re.M).group(1)
    if (DATA / f"{plant}.toml").is_file():
        text = text.replace(f'plant = "{plant}"', f'plant = "{DATA / (plant + ".toml")}"')
    return text + extra


def with_sampling(tmp_path: Path, sampling: dict, base: Path = DATA / "sampled_convergence.toml") -> Path:
    """A copy of a study file with a [sampling] table appended (robots resolved as shipped names or by path)."""
    text = study_copy(base)
    lines = ["", "[sampling]"] + [f"{k} = {json.dumps(v) if isinstance(v, (str, bool)) else repr(v)}"
                                  for k, v in sampling.items()]
    path = tmp_path / "study.toml"
    path.write_text(text + "\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.mark.parametrize("args, field, words", [
    (["--sample-time", "0"], "--sample-time", "> 0"),
    (["--sample-time", "-0.001"], "--sample-time", "> 0"),
    (["--sample-time", "0.7"], "--sample-time", "a tenth of the trajectory period"),
    (["--sample-time", "0.003"], "--sample-time", "must divide the output step"),
    (["--sample-time", "0.001", "--continuous"], "--sample-time", "not both"),
])
@pytest.mark.parametrize("command", ["simulate", "table1"])
def test_bad_sampling_options_exit_2_naming_the_field(tmp_path, capsys, command, args, field, words):
    extra = ["--scheme", "ffc"] if command == "simulate" else []
    code = main([command, *extra, "--out", str(tmp_path / "out"), "--quiet", "--horizon", PERIOD, *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert f"field '{field}'" in err and words in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("sampling, field, words", [
    ({"sample_time": 0.0}, "sampling.sample_time", "> 0"),
    ({"sample_time": float("nan")}, "sampling.sample_time", "finite"),
    ({"sample_time": float("inf")}, "sampling.sample_time", "finite"),
    ({"sample_time": 1.0}, "sampling.sample_time", "a tenth of the trajectory period"),
    ({"sample_time": 0.0003}, "sampling.sample_time", "must divide the output step"),
    ({"sample_time": "1 ms"}, "sampling.sample_time", "must be a number"),
    ({"precision": "half"}, "sampling.precision", "double, float"),
    ({"integrator": "euler"}, "sampling.integrator", "radau, cvodes"),
    ({"torque_bound_ratio": 0.0}, "sampling.torque_bound_ratio", "> 0"),
    ({"torque_bound_ratio": -3.0}, "sampling.torque_bound_ratio", "> 0"),
    ({"torque_bound_ratio": float("nan")}, "sampling.torque_bound_ratio", "finite"),
    ({"torque_bound_ratio": "3x"}, "sampling.torque_bound_ratio", "must be a number"),
    ({"sample_rate": 1000.0}, "sampling.sample_rate", "unknown field"),
])
def test_bad_sampling_table_exits_2_naming_the_field(tmp_path, capsys, sampling, field, words):
    path = with_sampling(tmp_path, sampling)
    for argv in (["check", str(path)], ["simulate", "--scheme", "ffc", "--study", str(path), "--out",
                                         str(tmp_path / "out"), "--quiet"],
                 ["export", "--controller", "ffc", "--study", str(path), "--out", str(tmp_path / "exp")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"field '{field}'" in err and words in err and str(path) in err, err
    assert not (tmp_path / "out").exists() and not (tmp_path / "exp").exists()


def test_precedence_flag_then_study_then_continuous(tmp_path):
    study = load_study(with_sampling(tmp_path, {"sample_time": 0.0005, "precision": "float", "integrator": "cvodes"}))
    assert sampling_choice(study) == sampling_choice(study, sample_time=5e-4, precision="float", integrator="cvodes")
    c = sampling_choice(study)
    assert (c.sample_time, c.precision, c.integrator, c.exported) == (5e-4, "float", "cvodes", True)
    c = sampling_choice(study, sample_time=0.001, precision="double", integrator="radau")
    assert (c.sample_time, c.precision, c.integrator, c.exported) == (1e-3, "double", "radau", False)
    assert sampling_choice(study, continuous=True).continuous
    plain = load_study(DATA / "sampled_convergence.toml")
    assert sampling_choice(plain).continuous and sampling_choice(plain, sample_time=1e-3).sample_time == 1e-3
    with pytest.raises(InputError, match="field 'precision'"):
        sampling_choice(plain, precision="float")   # the float build is a sampled controller


def test_table1_sampled_records_settings_and_keeps_good_results(tmp_path, capsys):
    """table1 at 1 kHz on the paper's design: the compensated schemes diverge (exit 1), their partial results go
    to <scheme>.partial.csv while a good earlier <scheme>.csv stays; table1.json records sample_time and precision."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "ffc.csv").write_text("an earlier good result\n")
    code = main(["table1", "--sample-time", "0.001", "--horizon", PERIOD, "--out", str(out), "--quiet", "--jobs", "2"])
    captured = capsys.readouterr()
    assert code == 1
    assert "sampled at H = 0.001 s" in captured.out
    assert not (out / "table1.json").exists()   # a failed run's summary has its own name too
    res = json.loads((out / "table1.partial.json").read_text())
    st = res["settings"]
    assert st["sample_time"] == 0.001 and st["precision"] == "double" and st["plant_integrator"] == "radau"
    for s in ("fuzzy", "fbc", "ffc"):
        assert "diverged at t = " in res["schemes"][s]["error"] and res["schemes"][s]["t_fail"] < 0.1
        assert (out / f"{s}.partial.csv").is_file() and (out / f"{s}.partial.png").is_file()
    assert (out / "ffc.csv").read_text() == "an earlier good result\n"
    unc = res["schemes"]["uncompensated"]
    rows = (out / "uncompensated.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 628 + 1   # the output step dt = 0.01 s is kept: t = 0 ... 6.28 s
    assert float(rows[-1].split(",")[0]) == pytest.approx(6.28)
    assert unc["peak_tau"][0] > 100 and unc["tv_tau"][0] > 0
    study = load_study("paper")
    st = settings_of(study, study.horizon, study.window, sampling_choice(study, continuous=True))
    assert st["sample_time"] is None and st["precision"] == "double" and st["plant_integrator"] is None


def test_table1_json_records_the_measurement_model_and_its_estimator():
    """settings.measurement names the encoder, the delay, the estimator with its own settings and whether the law
    reads its position estimate: enough to tell two encoder designs apart from their table1.json alone."""
    from armgen.runtime.api.table1 import measurement_settings
    study = load_study("paper_1khz_encoder")
    m = measurement_settings(study)
    assert (m["encoder_counts"], m["velocity"], m["computation_delay"]) == (65536, "difference", True)
    assert (m["velocity_estimator"], m["velocity_cutoff"], m["position_estimate"]) == ("butterworth", 80.0, False)
    import dataclasses
    observer = dataclasses.replace(study, sampling=dataclasses.replace(
        study.sampling, velocity_estimator="observer", velocity_cutoff=None, observer_bandwidth=15.0,
        position_estimate=True))
    m = measurement_settings(observer)
    assert (m["velocity_estimator"], m["observer_bandwidth"], m["position_estimate"]) == ("observer", 15.0, True)
    assert "velocity_cutoff" not in m
    assert measurement_settings(load_study("paper_1khz")) is None


def test_simulate_uses_the_studys_sampling_unless_continuous(tmp_path, capsys):
    path = with_sampling(tmp_path, {"sample_time": 0.001})
    assert main(["simulate", "--scheme", "uncompensated", "--study", str(path), "--out", str(tmp_path / "s"),
                 "--quiet"]) == 0
    assert "sampled at H = 0.001 s" in capsys.readouterr().out
    assert main(["simulate", "--scheme", "uncompensated", "--study", str(path), "--continuous", "--out",
                 str(tmp_path / "c"), "--quiet", "--interpreted"]) == 0
    assert "Table 1 (this run)" in capsys.readouterr().out   # continuous
    a = np.loadtxt(tmp_path / "s" / "uncompensated.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "c" / "uncompensated.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape   # same output grid
    assert 0 < np.max(np.abs(a[:, 2] - b[:, 2])) < 1e-2   # q1: sampled at 1 kHz differs a little from continuous


def test_sweep_over_the_sample_time(tmp_path):
    """A sample_time grid axis: sampled runs at each value; bad values are refused by name."""
    from armgen.runtime.sweep import run as sweep
    from armgen.runtime.sweep.file import load_sweep
    path = write_small(tmp_path, 'schemes = ["ffc"]\nreference = "uncompensated"\n'
                                 'grid = [ { name = "sample_time", values = [0.001, 0.0005] }, '
                                 '{ name = "L", values = [1e3] } ]\n')
    sw = load_sweep(path)
    assert len(sw.runs) == 4   # the reference at each H too: the sample time changes every loop
    rows = [sweep.run_one(sw.study, sweep.settings_of(sw), r) for r in sw.runs]
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    assert sorted(r["steps"] for r in rows) == [6284, 6284, 12567, 12567]   # samples of one period
    ffc = {r["sample_time"]: r for r in rows if r["scheme"] == "ffc"}
    assert ffc[0.001]["Ep1"] != ffc[0.0005]["Ep1"]
    for bad, words in (("0.003", "must divide"), ("-1.0", "> 0")):
        bad_path = write_small(tmp_path, f'grid = [ {{ name = "sample_time", values = [{bad}] }} ]\n', "bad.toml")
        with pytest.raises(InputError, match=words) as err:
            load_sweep(bad_path)
        assert "grid[0].values" in str(err.value)
    random_path = write_small(tmp_path, '[random]\ncount = 2\naxes = [ { name = "sample_time", from = 1e-4, '
                                        'to = 1e-3 } ]\n', "rnd.toml")
    with pytest.raises(InputError, match="grid axis"):
        load_sweep(random_path)


def test_the_python_api_samples_like_the_command_line(tmp_path):
    """armgen.Study.simulate and armgen.table1 take the sampling options with the CLI's precedence; a diverging
    sampled run raises IntegrationError with the samples reached."""
    import armgen
    study = armgen.load_study(with_sampling(tmp_path, {"sample_time": 0.001}))
    sampled, continuous = study.simulate("uncompensated"), study.simulate("uncompensated", continuous=True)
    assert sampled.t.shape == continuous.t.shape   # the output step is kept
    assert sampled.metrics.Ep != continuous.metrics.Ep
    assert sampled.metrics.Ep == study.simulate("uncompensated", sample_time=0.001, continuous=False).metrics.Ep
    with pytest.raises(InputError, match="field 'sample_time'"):   # the API names its argument
        study.simulate("uncompensated", sample_time=0.003)
    with pytest.raises(armgen.IntegrationError) as err:
        armgen.load_study("paper").simulate("ffc", sample_time=0.001, horizon=float(PERIOD))
    assert "diverged at t = " in str(err.value) and 0.01 < err.value.t_fail < 0.05
    assert err.value.partial.t[-1] <= err.value.t_fail
    table = armgen.table1(study, sample_time=0.0005, jobs=1)
    assert table.settings["sample_time"] == 0.0005 and not table.failed


def test_table1_builds_every_sampled_loop_in_the_main_thread(tmp_path, monkeypatch, capsys):
    """With --jobs 2 the runs go to worker threads, but every library (law, Radau step, CVODES fallback) is
    built before, in the main thread: a signal there kills a running compiler, and no two threads build one entry."""
    import threading

    from armgen.runtime import compiled
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))  # cold: everything is built in this run
    real, threads = compiled._cached_build, []

    def recording(*args, **kwargs):
        threads.append((args[1], threading.current_thread() is threading.main_thread()))
        return real(*args, **kwargs)

    monkeypatch.setattr(compiled, "_cached_build", recording)
    write_small(tmp_path, "")  # small.toml: uncompensated, fbc, ffc over one period, 25 rules
    code = main(["table1", "--study", str(tmp_path / "small.toml"), "--sample-time", "0.001", "--out",
                 str(tmp_path / "out"), "--quiet", "--jobs", "2"])
    assert code in (0, 1) and threads, capsys.readouterr().err
    assert any("radau" in tag for tag, _ in threads) and any("ode" in tag for tag, _ in threads)
    assert all(main_thread for _, main_thread in threads), threads

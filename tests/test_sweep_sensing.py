"""Sweep axes of the measurement model (encoder_counts, computation_delay, velocity_cutoff): every scheme of a point
is measured through them, bad values are refused by name, and the best point's study file keeps them."""

from __future__ import annotations

import pytest
from sweep_helpers import write_small

from armgen.derive.errors import InputError
from armgen.derive.study import load_study
from armgen.runtime.cli import main
from armgen.runtime.sweep import run as S
from armgen.runtime.sweep.file import load_sweep, run_id
from armgen.runtime.sweep.study_writer import write_best_study

SAMPLED = 'grid = [ { name = "sample_time", values = [0.001] }, '
#: the small study read through a 2^16 encoder, velocity differenced through a Butterworth low-pass at 80 Hz
BUTTERWORTH = ('\n[sampling]\nencoder_counts = 65536\nvelocity = "difference"\nvelocity_estimator = "butterworth"\n'
               'velocity_cutoff = 80.0\n')


def with_butterworth(tmp_path):
    """Append the Butterworth [sampling] table to write_small's study (the sample time comes from an axis)."""
    study = tmp_path / "small.toml"
    study.write_text(study.read_text(encoding="utf-8") + BUTTERWORTH, encoding="utf-8")


def test_a_sweep_over_the_encoder_and_the_delay_measures_every_run_through_them(tmp_path):
    """2^12 against 2^20 counts, with and without one sample of delay: four different loops (the reference's too),
    whose rows and run ids carry the values."""
    path = write_small(tmp_path, 'schemes = ["uncompensated"]\nreference = ""\n' + SAMPLED +
                       '{ name = "encoder_counts", values = [4096, 1048576] }, '
                       '{ name = "computation_delay", values = [false, true] } ]\n')
    sw = load_sweep(path)
    assert sw.columns == ["sample_time", "encoder_counts", "computation_delay"] and len(sw.runs) == 4
    assert len({r.run_id for r in sw.runs}) == 4
    rows = {(r["encoder_counts"], r["computation_delay"]): r for r in
            (S.run_one(sw.study, S.settings_of(sw), run) for run in sw.runs)}
    assert all(r["status"] == "ok" for r in rows.values()), [r["error"] for r in rows.values()]
    assert set(rows) == {(4096.0, 0.0), (4096.0, 1.0), (1048576.0, 0.0), (1048576.0, 1.0)}
    for delay in (0.0, 1.0):   # the coarse encoder's quantisation reaches E_p and the torque
        coarse, fine = rows[4096.0, delay], rows[1048576.0, delay]
        assert coarse["Ep1"] != fine["Ep1"] and coarse["tv_tau1"] > fine["tv_tau1"]
    # one sample late: the first sample has no torque and every later one is a sample older
    assert rows[1048576.0, 1.0]["Ep1"] != rows[1048576.0, 0.0]["Ep1"]
    assert rows[1048576.0, 1.0]["peak_tau1"] != rows[1048576.0, 0.0]["peak_tau1"]
    ids = {dict(r.values)["encoder_counts"]: r.run_id for r in sw.runs if dict(r.values)["computation_delay"] == 0}
    assert ids[4096.0] == run_id(sw.fingerprint, "uncompensated", {"sample_time": 0.001, "encoder_counts": 4096.0,
                                                                     "computation_delay": 0.0})


@pytest.mark.parametrize("body, field, words", [
    (SAMPLED + '{ name = "encoder_counts", values = [1] } ]', "grid[1].values", "integers in [2, 1e+12], or 0"),
    (SAMPLED + '{ name = "encoder_counts", values = [4096.5] } ]', "grid[1].values", "integers in [2"),
    (SAMPLED + '{ name = "encoder_counts", values = [-4096] } ]', "grid[1].values", "got -4096"),
    (SAMPLED + '{ name = "encoder_counts", values = ["16 bit"] } ]', "grid[1].values", "integers in [2"),
    (SAMPLED + '{ name = "encoder_counts", values = [nan, 1' + '0' * 400 + '] } ]', "grid[1].values", "got nan"),
    (SAMPLED + '{ name = "computation_delay", values = [1] } ]', "grid[1].values", "true or false (got 1)"),
    (SAMPLED + '{ name = "computation_delay", from = 0, to = 1, count = 2 } ]', "grid[1].values", "not a range"),
    ('grid = [ { name = "encoder_counts", values = [4096] } ]', "grid[0].name", "runs continuous loops"),
    ('grid = [ { name = "computation_delay", values = [true] } ]', "grid[0].name", "runs continuous loops"),
    (SAMPLED + '{ name = "velocity_cutoff", values = [80.0] } ]', "grid[1].name", "velocity_estimator is \"none\""),
    (SAMPLED + '{ name = "R", values = [0.1] } ]\n[random]\ncount = 2\naxes = [ { name = "encoder_counts", '
     'from = 4096, to = 65536 } ]', "random.axes[0].name", "can only be a grid axis"),
])
def test_bad_measurement_axes_name_the_field(tmp_path, capsys, body, field, words):
    path = write_small(tmp_path, body + "\n")
    with pytest.raises(InputError) as exc:
        load_sweep(path)
    assert exc.value.field == field and words in str(exc.value)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"field '{field}'" in err and words in err and "Traceback" not in err
    assert not (tmp_path / "out" / "parts").exists()


@pytest.mark.parametrize("values, words", [("[80.0, 500.0]", "Nyquist frequency 1/(2H) = 500 Hz at H = 0.001 s"),
                                           ("[0.0]", "velocity_cutoff values must be > 0")])
def test_a_cutoff_axis_is_checked_at_every_sample_time(tmp_path, values, words):
    path = write_small(tmp_path, 'grid = [ { name = "sample_time", values = [0.0005, 0.001] }, '
                                 f'{{ name = "velocity_cutoff", values = {values} }} ]\n')
    with_butterworth(tmp_path)
    with pytest.raises(InputError) as exc:
        load_sweep(path)
    assert exc.value.field == "grid[1].values" and words in str(exc.value)


def test_the_best_points_study_keeps_its_measurement_model(tmp_path):
    """The written study of a point reloads with the point's encoder, delay and cut-off; encoder_counts 0 (exact q)
    drops the study's own encoder."""
    path = write_small(tmp_path, 'schemes = ["ffc"]\n' + SAMPLED + '{ name = "encoder_counts", values = [0, 4096] }, '
                       '{ name = "computation_delay", values = [true] }, { name = "velocity_cutoff", '
                       'values = [40.0] } ]\n')
    with_butterworth(tmp_path)
    sw = load_sweep(path)
    assert sw.study.sampling.encoder_counts == 65536 and not sw.study.sampling.computation_delay
    for i, counts in enumerate((None, 4096)):
        out = write_best_study(sw, {**sw.points[i], "point": i, "objective": 1.0}, tmp_path / f"best{i}.toml")
        sm = load_study(out).sampling
        assert (sm.sample_time, sm.encoder_counts, sm.computation_delay) == (0.001, counts, True)
        assert (sm.velocity, sm.velocity_estimator, sm.velocity_cutoff) == ("difference", "butterworth", 40.0)


def test_the_shipped_price_of_sensing_sweep():
    """sweeps/paper_sensing_price.toml: 4 encoders x 2 delays at 1 kHz, every sensing point with its own reference."""
    sw = load_sweep("paper_sensing_price")
    values = {a.name: a.values for a in sw.grid}
    assert values["encoder_counts"] == (4096.0, 16384.0, 65536.0, 1048576.0)
    assert values["computation_delay"] == (0.0, 1.0) and values["sample_time"] == (0.001,)
    assert sw.study.sampling.velocity == "difference" and sw.study.sampling.velocity_estimator != "none"
    refs = [r for r in sw.runs if r.role == "reference"]
    assert len(refs) == 8 and len(sw.runs) == 8 + 2 * len(sw.points)

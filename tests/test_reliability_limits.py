"""Reliability, limits with numbers: what check accepts every command can run (names, one robot as plant and
model, float constants), sweeps refuse what they cannot do (exit 2) or say why they wait, and an interrupt
is one line and exit 1 everywhere (issue #17)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from hostile import one_line
from sweep_helpers import SMALL_STUDY, write_small

from armgen.derive.codegen.cemit import c_literal
from armgen.derive.codegen.manifest import verify_generated
from armgen.derive.mechanics.locate import shipped_robot_path
from armgen.runtime import cli
from armgen.runtime.cli import main
from armgen.runtime.api.sweeping import max_workers
from armgen.runtime.sweep.axes import MAX_POINTS


def err_line(capsys) -> str:
    return one_line(capsys.readouterr().err)


# ---------------------------------------------------------------------------------------------- names, studies, export
def test_a_64_character_name_runs_through_generate_and_a_compiled_simulate(tmp_path, capsys):
    name = "s" + "_x" * 31 + "y"  # 64 characters, the longest a name may have
    assert len(name) == 64
    robot = shipped_robot_path("two_link_paper").read_text().replace('name = "two_link_paper"', f'name = "{name}"')
    (tmp_path / "arm.toml").write_text(robot)
    assert main(["check", str(tmp_path / "arm.toml")]) == 0
    assert main(["generate", str(tmp_path / "arm.toml"), "--out", str(tmp_path / "g")]) == 0
    assert verify_generated(tmp_path / "g")["name"] == name
    study = SMALL_STUDY.replace('name = "small"', f'name = "{name}"').replace('["uncompensated", "fbc", "ffc"]',
                                                                            '["uncompensated"]')
    (tmp_path / "s.toml").write_text(study)
    assert main(["simulate", "--study", str(tmp_path / "s.toml"), "--scheme", "uncompensated", "--quiet",
                 "--out", str(tmp_path / "o")]) == 0  # the cache entry and its temporary library names fit


def test_generate_study_with_one_robot_as_plant_and_model(tmp_path, capsys):
    study = SMALL_STUDY.replace('model = "two_link_paper_nominal"', 'model = "two_link_paper"').replace(
        '["uncompensated", "fbc", "ffc"]', '["uncompensated", "fbc"]')
    (tmp_path / "same.toml").write_text(study)
    assert main(["check", str(tmp_path / "same.toml")]) == 0
    assert main(["generate", "--study", str(tmp_path / "same.toml"), "--out", str(tmp_path / "g")]) == 0
    m = verify_generated(tmp_path / "g")
    names = [f["name"] for f in m["functions"]]
    assert len(names) == len(set(names)) and "two_link_paper_mass" in names and "small_fbc_rhs" in names


def test_float_export_refuses_a_sample_time_whose_phi_is_not_a_float(tmp_path, capsys):
    args = ["export", "--controller", "ffc", "--precision", "float", "--out", str(tmp_path / "x")]
    assert main([*args, "--sample-time", "1e-39"]) == 2
    line = err_line(capsys)
    assert "field '--sample-time'" in line and "phi" in line and "normal float" in line
    assert not (tmp_path / "x").exists()
    with pytest.raises(ValueError, match="rounds to 0 in float"):
        c_literal(1e-46, "float")
    assert c_literal(1e-46, "double") == "1e-46"


# ---------------------------------------------------------------------------------------------- sweeps
SWEEP = 'schemes = ["fbc"]\ngrid = [ { name = "R", values = [0.05, 0.1] } ]\n'


@pytest.mark.parametrize("option, words", [
    (["--timeout", "0"], "field '--timeout': must be a number of seconds in (0, 3600]"),
    (["--scheduler", "ucx://127.0.0.1:8786"], "field '--scheduler': must be a Dask scheduler address tcp://"),
    (["--scheduler", "not an address"], "field '--scheduler'"),
    (["--workers", "1000"], "field '--workers': must be an integer from 1 to"),
], ids=["timeout-zero", "scheduler-ucx", "scheduler-garbage", "workers-1000"])
def test_bad_sweep_options_exit_2_before_anything_starts(option, words, tmp_path, capsys):
    path = write_small(tmp_path, SWEEP)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--quiet", *option]) == 2
    assert words in err_line(capsys)
    assert not (tmp_path / "o").exists()
    assert max_workers() >= 4


@pytest.mark.parametrize("body, field, words", [
    ('grid = [ { name = "R", grid = "log", from = 0.01, to = 1, count = 100000000 } ]', "grid[0].count",
     f"at most {MAX_POINTS}"),
    ('[random]\ncount = 1000000000000\naxes = [ { name = "plant.mass", spread = 0.2 } ]', "random.count",
     f"at most {MAX_POINTS}"),
    ('grid = [ { name = "R", grid = "log", from = 0.01, to = 1, count = 400 },\n'
     '         { name = "epsilon", grid = "log", from = 1, to = 100, count = 400 } ]', "grid", "160000 points"),
    ('schemes = ["uncompensated"]\nreference = ""\ngrid = [ { name = "epsilon", values = [1.0, 2.0] } ]',
     "grid[0].name", "changes no swept closed loop"),
], ids=["grid-1e8", "random-1e12", "product", "design-axis-without-compensator"])
def test_sweeps_refuse_what_they_cannot_run(body, field, words, tmp_path, capsys):
    assert main(["sweep", str(write_small(tmp_path, body + "\n")), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    line = err_line(capsys)  # refused from the counts, before linspace or the sample matrix is allocated
    assert f"field '{field}'" in line and words in line


def frictionless_study(tmp_path, disturbance=True):
    robot = shipped_robot_path("two_link_paper").read_text().replace("coulomb = 80.0", "coulomb = 0.0")
    assert "coulomb = 0.0" in robot
    (tmp_path / "no_coulomb.toml").write_text(robot)
    study = SMALL_STUDY.replace('plant = "two_link_paper"', 'plant = "no_coulomb.toml"')
    if not disturbance:
        study = study.split("[disturbance]")[0] + "[gains]" + study.split("[gains]")[1]
    return study


@pytest.mark.parametrize("axis, disturbance, words", [
    ("smoothing", True, "has no Coulomb friction"),
    ("disturbance", False, "the study has no disturbance"),
])
def test_an_axis_that_changes_nothing_is_refused(axis, disturbance, words, tmp_path, capsys):
    path = write_small(tmp_path, f'schemes = ["fbc"]\ngrid = [ {{ name = "{axis}", values = [0.5, 2.0] }} ]\n')
    (tmp_path / "small.toml").write_text(frictionless_study(tmp_path, disturbance))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    line = err_line(capsys)
    assert "field 'grid[0].name'" in line and words in line


def test_a_scheduler_without_workers_is_a_clear_error_after_the_stated_wait(tmp_path, capsys):
    from distributed import LocalCluster
    path = write_small(tmp_path, SWEEP)
    with LocalCluster(n_workers=0, processes=False, protocol="tcp://", host="127.0.0.1",
                      dashboard_address=":0") as cluster:
        assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--quiet", "--scheduler",
                     cluster.scheduler_address, "--timeout", "1"]) == 1
    line = err_line(capsys)
    assert "has no workers (waited 1 s, --timeout)" in line and "dask_worker" in line


@pytest.mark.slow
def test_ctrl_c_during_a_sweep_is_one_line_without_worker_tracebacks(tmp_path):
    path = write_small(tmp_path, 'horizon = 62.8\nschemes = ["fbc"]\n'
                                 'grid = [ { name = "R", grid = "log", from = 0.01, to = 1, count = 400 } ]\n')
    proc = subprocess.Popen([sys.executable, "-c", "from armgen.runtime.cli import entry; entry()", "sweep", str(path),
                             "--out", str(tmp_path / "o"), "--workers", "2"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 120
    while not list((tmp_path / "o").glob("parts/*.parquet")) and time.time() < deadline:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal does: the whole process group, workers included
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert one_line(err) == "armgen: interrupted"
    assert "KeyboardInterrupt" not in err and all(l.startswith(("sweep [", "armgen: interrupted"))
                                                  for l in err.strip().splitlines()), err


# ---------------------------------------------------------------------------------------------- interrupts
def test_ctrl_c_while_armgen_starts_is_one_line_and_exit_1(monkeypatch, capsys):
    def interrupted():
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "build_parser", interrupted)  # Ctrl-C during the imports of the subcommands
    assert main(["check", "two_link_paper"]) == 1
    assert err_line(capsys) == "armgen: interrupted"


def test_after_an_interrupt_the_console_script_exits_at_once(tmp_path):
    """A Ctrl-C while a worker thread still runs (table1's pool): exit 1, one line, no waiting for the thread,
    no traceback from interpreter shutdown."""
    script = textwrap.dedent("""
        import sys, threading, time
        from armgen.runtime import cli
        from armgen.runtime.cli import cmd_check
        def run(args):
            threading.Thread(target=time.sleep, args=(120,)).start()  # non-daemon, like a CVODES run
            raise KeyboardInterrupt
        cmd_check.run = run
        sys.argv = ["armgen", "check", "two_link_paper"]
        cli.entry()
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)  # thread: 120 s
    assert r.returncode == 1 and r.stderr.strip() == "armgen: interrupted", r.stderr

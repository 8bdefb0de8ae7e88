"""Exported folders on their targets: the closed-loop example, make and CMake builds, Cortex-M4F
cross compilation, ARM Linux under qemu-arm (same torques as x86), determinism, the CLI."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from armgen.derive.study import load_study
from armgen.runtime.cli import main as cli

from export_support import M4, export, feed, m4_compile, random_states, reference, rel_err, run, tool

DATA = Path(__file__).parent / "data"
FLOAT_TAU_BOUND = 1e-5  # as in test_export_c.py


@pytest.fixture(scope="module")
def paper():
    return load_study("paper")


@pytest.fixture(scope="module")
def nominal_plant():
    """The paper's study with the controller's model as the plant (no friction, no disturbance),
    L = 1e3, q(0) = q_d(0): a loop the 1 kHz sampled law tracks (the paper's L = 1e6 design diverges
    when sampled at 1 kHz; see the README of the export)."""
    return load_study(DATA / "export_nominal_plant.toml")


def example_errors(stdout: str) -> np.ndarray:
    """max |e| per joint from the example's summary lines."""
    return np.array([float(x) for x in re.findall(r"max \|e\| = (\S+) rad", stdout)])


@pytest.mark.parametrize("precision", ["double", "float"])
def test_example_tracks_with_make(nominal_plant, tmp_path, precision):
    ex = export(nominal_plant, "ffc", tmp_path / "ffc", precision=precision)
    run([tool("make"), "-C", ex.dir, "-s"])
    r = run([ex.dir / "example"])
    e = example_errors(r.stdout)
    assert e.shape == (2,)
    assert np.all(e < 1e-4), r.stdout  # rad, over the last period; the reference swings ±0.7 rad
    assert np.all(e > 0)


def test_example_float_trajectory_close_to_double(nominal_plant, tmp_path):
    """Whole 4π s closed-loop trajectories of the float and double builds (plant in double both times)."""
    tr = {}
    for prec in ("double", "float"):
        ex = export(nominal_plant, "ffc", tmp_path / prec, precision=prec)
        run([tool("make"), "-C", ex.dir, "-s", "example"])
        out = run([ex.dir / "example", "--trace"]).stdout
        tr[prec] = np.array([ln.split() for ln in out.splitlines() if not ln.startswith("#")], dtype=float)
    d, f = tr["double"], tr["float"]
    assert d.shape == f.shape and d.shape[0] > 12000
    q_err = np.max(np.abs(d[:, 1:3] - f[:, 1:3]))
    tau_err = np.max(np.abs(d[:, 3:5] - f[:, 3:5])) / np.max(np.abs(d[:, 3:5]))
    assert q_err < 1e-4 and tau_err < 1e-3, (q_err, tau_err)


def test_cmake_build_and_paper_example_runs(paper, tmp_path):
    ex = export(paper, "ctc", tmp_path / "ctc")
    run([tool("cmake"), "-S", ex.dir, "-B", tmp_path / "build", "-DCMAKE_BUILD_TYPE=Release"])
    run([tool("cmake"), "--build", tmp_path / "build"])
    r = run([tmp_path / "build" / "example", "6.283185307179586"])
    # the paper's plant with the computed torque law alone: joint 2 sticks in the 80 N m friction
    e = example_errors(r.stdout)
    assert e.shape == (2,) and e[1] > 0.3


def test_paper_ffc_at_1khz_reports_divergence(paper, tmp_path):
    """The paper's design (L = 1e6) is a continuous-time high-gain law: sampled at 1 kHz the
    loop diverges; the example says so and exits 1 instead of printing garbage."""
    ex = export(paper, "ffc", tmp_path / "ffc")
    run([tool("make"), "-C", ex.dir, "-s", "example"])
    r = __import__("subprocess").run([ex.dir / "example", "1"], capture_output=True, text=True)
    assert r.returncode == 1 and "diverged" in r.stderr


def test_the_examples_command_line_takes_plain_decimal_seconds_only(nominal_plant, tmp_path):
    """The exported example checks its own input: SECONDS as strtod would take it (inf, nan, hex, blanks, a trailing
    unit) or beyond its bounds (1e999, 1e7 s) is refused with one line and exit 2; a plain number runs."""
    ex = export(nominal_plant, "ffc", tmp_path / "ffc")
    run([tool("make"), "-C", ex.dir, "-s", "example"])
    sp = __import__("subprocess")
    for bad in ("inf", "nan", "0x10", " 1", "1s", "1e999", "1e7", "0", "-1", "", ".", "1e", "1_0"):
        r = sp.run([ex.dir / "example", bad], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and r.stdout == "", (bad, r.returncode, r.stdout[:200])
        assert r.stderr.count("\n") == 1 and "plain decimal number in (0, 1e+06]" in r.stderr, (bad, r.stderr)
    r = sp.run([ex.dir / "example", "0.05"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("precision", ["double", "float"])
def test_cortex_m4f_cross_compile(paper, tmp_path, precision):
    ex = export(paper, "ffc", tmp_path / precision, precision=precision)
    flags = ["-Wdouble-promotion"] if precision == "float" else []
    size = m4_compile(ex.source, tmp_path / "m4.o", flags)
    text, data, bss = (int(x) for x in size.splitlines()[1].split()[:3])
    assert 0 < text < 32 * 1024 and data == 0 and bss == 0  # no mutable globals
    syms = run([tool("arm-none-eabi-nm"), tmp_path / "m4.o"]).stdout
    if precision == "float":  # single precision on the FPU: no soft-float double helpers
        assert "__aeabi_d" not in syms and " U sinf" in syms
    assert "malloc" not in syms and "printf" not in syms


def test_example_links_for_cortex_m4f(paper, tmp_path):
    """The library objects and the example compile for the M4 with newlib (library only is linked)."""
    ex = export(paper, "fbc", tmp_path / "fbc", precision="float")
    run([tool("arm-none-eabi-gcc"), "-std=c99", "-O2", *M4, "-Wall", "-Wextra", "-Werror", f"-I{ex.dir}", "-c",
         ex.dir / "main.c", "-o", tmp_path / "main.o"])


@pytest.mark.parametrize("precision", ["double", "float"])
def test_arm_linux_qemu_same_torques_as_x86(paper, tmp_path, precision):
    ex = export(paper, "ffc", tmp_path / precision, precision=precision)
    x86 = ex.build_harness(tmp_path / "h_x86")
    arm = ex.build_harness(tmp_path / "h_arm", cc="arm-linux-gnueabihf-gcc", extra=["-static"])
    rows = random_states(paper, 200, seed=21)
    a = feed(x86, rows)
    b = feed(arm, rows, prefix_cmd=[tool("qemu-arm")])
    assert np.all(a[:, 0] == 0) and np.all(b[:, 0] == 0)
    tau, th1, scale = reference(paper, "ffc", rows)
    if precision == "double":
        assert rel_err(b[:, 1:3], a[:, 1:3]) < 1e-12
        assert rel_err(b[:, 1:3], tau) < 1e-12
        assert rel_err(b[:, 3:], th1, scale) < 1e-12
    else:
        assert np.max(np.abs(b[:, 1:3] - tau)) / np.max(np.abs(tau)) < FLOAT_TAU_BOUND
        assert np.max(np.abs(b[:, 1:3] - a[:, 1:3])) / np.max(np.abs(tau)) < FLOAT_TAU_BOUND


def test_export_is_deterministic_and_atomic(paper, tmp_path):
    export(paper, "ffc", tmp_path / "a")
    export(paper, "ffc", tmp_path / "b")
    export(paper, "ffc", tmp_path / "a")  # overwrite a previous export
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == ["CMakeLists.txt", "Makefile", "README.md", "main.c", "manifest.json", "paper_ffc.c", "paper_ffc.h"]
    for n in names:
        assert (tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]  # no temporary folders left
    lib = sum((tmp_path / "a" / n).stat().st_size for n in ("paper_ffc.c", "paper_ffc.h"))
    assert lib < 100 * 1024
    h = (tmp_path / "a" / "paper_ffc.h").read_text()
    assert "#define PAPER_FFC_SAMPLE_TIME  0.001" in h and "PAPER_FFC_N_THETA      625" in h


def test_sample_time_is_compiled_in(paper, tmp_path):
    export(paper, "ffc", tmp_path / "a", sample_time=2e-4)
    h = (tmp_path / "a" / "paper_ffc.h").read_text()
    assert "#define PAPER_FFC_SAMPLE_TIME  0.0002" in h


def test_cli_export_and_bad_input(tmp_path, capsys):
    assert cli(["export", "--controller", "fbc", "--precision", "float", "--no-verify", "--out", str(tmp_path / "x")]) == 0
    assert (tmp_path / "x" / "paper_fbc.h").is_file()
    for bad, msg in ((["--sample-time", "0"], "field '--sample-time': must be a finite number of seconds > 0"),
                     (["--sample-time", "1"], "field '--sample-time': must be at most"),
                     (["--study", "no_such_study"], "study file not found")):
        assert cli(["export", "--controller", "ffc", "--out", str(tmp_path / "y"), *bad]) == 2
        assert msg in capsys.readouterr().err
    (tmp_path / "z").mkdir()
    (tmp_path / "z" / "main.c").write_text("int main(void) { return 0; }  /* precious */")
    assert cli(["export", "--controller", "ffc", "--out", str(tmp_path / "z")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "main.c" in err and "precious" in (tmp_path / "z" / "main.c").read_text()
    with pytest.raises(SystemExit) as exc:
        cli(["export", "--controller", "pid", "--out", str(tmp_path / "y")])
    assert exc.value.code == 2

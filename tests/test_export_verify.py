"""armgen export verifies what it writes: the folder's C in a sampled loop on the study's plant, beside the
uncompensated loop; verified true / false / unknown in README.md; exit codes; the example agrees with the
runtime; the ARM Linux float example gives the host's torques."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from armgen.derive.study import load_study
from armgen.runtime.cli import main
from armgen.runtime.sampled.verify_export import export_status, export_verified

from export_support import run, tool

DATA = Path(__file__).parent / "data"
PERIOD = "6.283185307179586"
NOMINAL = str(DATA / "export_nominal_plant.toml")


def readme_status(folder: Path) -> str:
    return re.search(r"^verified: (\S+)$", (folder / "README.md").read_text(), re.M).group(1)


def test_paper_ffc_at_1khz_exits_1_naming_the_divergence_and_its_time(tmp_path, capsys):
    out = tmp_path / "ffc"
    assert main(["export", "--controller", "ffc", "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    t = float(re.search(r"diverged at t = (\S+) s", err).group(1))
    assert 0.01 < t < 0.05, err
    assert sorted(p.name for p in out.iterdir()) == ["CMakeLists.txt", "Makefile", "README.md", "main.c",
                                                     "manifest.json", "paper_ffc.c", "paper_ffc.h"]
    assert readme_status(out) == "false" and export_status(out) == "failed"
    assert f"diverged at t = {t:g} s" in (out / "README.md").read_text()
    assert main(["export", "--controller", "ffc", "--out", str(tmp_path / "nv"), "--no-verify", "--quiet"]) == 0
    assert readme_status(tmp_path / "nv") == "unknown"


def test_a_stable_design_exits_0_and_says_verified(tmp_path, capsys):
    out = tmp_path / "ffc"
    assert main(["export", "--controller", "ffc", "--study", NOMINAL, "--out", str(out), "--verify-horizon", PERIOD,
                 "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "verified: true" in text and "uncompensated" in text and "ffc (exported C)" in text
    assert readme_status(out) == "true" and export_status(out) == "verified"


def test_torque_bounds_broken_exit_1_and_the_ratio_comes_from_the_study(tmp_path, capsys):
    """A design that chatters at 1 kHz (peak |tau| ~2 kN m against ~52 uncompensated): not verified, unless
    the study's torque_bound_ratio allows it."""
    study = (DATA / "sampled_chattering.toml").read_text().replace(
        'plant = "two_link_paper_viscous"', f'plant = "{DATA / "two_link_paper_viscous.toml"}"')
    path = tmp_path / "study.toml"
    path.write_text(study)
    assert main(["export", "--controller", "ffc", "--study", str(path), "--out", str(tmp_path / "a"), "--quiet"]) == 1
    err = capsys.readouterr().err
    found = re.search(r"(peak \|tau\d\||the total variation of tau\d over \[\S+, \S+\] s) = (\S+) N m exceeds 3 x "
                      r"the uncompensated loop's (\S+) N m \(first at t = (\S+) s\)", err)
    assert found and float(found.group(2)) > 3 * float(found.group(3)) and 0 < float(found.group(4)) < 6.3, err
    path.write_text(study + "\n[sampling]\ntorque_bound_ratio = 1e5\n")
    assert main(["export", "--controller", "ffc", "--study", str(path), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert readme_status(tmp_path / "b") == "true"


def test_an_unverified_export_never_replaces_a_verified_folder_without_force(tmp_path, capsys):
    out = tmp_path / "board"
    args = ["export", "--controller", "ffc", "--study", NOMINAL, "--out", str(out), "--verify-horizon", PERIOD,
            "--quiet"]
    assert main(args) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(args + ["--no-verify"]) == 2
    assert "use --force" in capsys.readouterr().err
    assert main(["export", "--controller", "ffc", "--out", str(out), "--quiet"]) == 1   # the paper's: diverges
    err = capsys.readouterr().err
    assert "use --force" in err and "diverged" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert main(args + ["--no-verify", "--force"]) == 0
    assert readme_status(out) == "unknown"


@pytest.mark.parametrize("precision", ["double", "float"])
def test_the_example_reports_the_runtimes_rms_error(tmp_path, precision):
    """./example T (its RK4 plant) against the verification's sqrt(mean e^2) over the same window and samples."""
    study = load_study(NOMINAL)
    T = 2 * study.period
    outcome = export_verified(study, "ffc", tmp_path / "ex", precision=precision, sample_time=1e-3, horizon=T)
    v = outcome.verification
    assert v.status == "verified" and v.window == pytest.approx((study.period, T))
    run([tool("make"), "-C", tmp_path / "ex", "-s", "example"])
    text = run([tmp_path / "ex" / "example", repr(T)]).stdout
    rms = np.array([float(x) for x in re.findall(r"rms e = (\S+) rad", text)])
    runtime = np.sqrt(v.result.metrics.Ep)
    assert rms.shape == (2,) and np.all(rms > 0)
    assert np.all(np.abs(rms / runtime - 1) < 0.01), (rms, runtime)


def test_arm_linux_float_example_under_qemu_gives_the_host_torques(tmp_path):
    study = load_study(NOMINAL)
    out = tmp_path / "ex"
    export_verified(study, "ffc", out, precision="float", sample_time=1e-3, verify=False)
    run([tool("make"), "-C", out, "-s", "example"])
    arm = tmp_path / "example_arm"
    run([tool("arm-linux-gnueabihf-gcc"), "-std=c99", "-O2", "-static", f"-I{out}", out / "main.c",
         out / "nominal_plant_ffc.c", "-o", arm, "-lm"])
    traces = {}
    for label, cmd in (("host", [out / "example"]), ("arm", [tool("qemu-arm"), arm])):
        text = run([*cmd, PERIOD, "--trace"]).stdout
        traces[label] = np.array([ln.split() for ln in text.splitlines() if not ln.startswith("#")], dtype=float)
    host, armv = traces["host"], traces["arm"]
    assert host.shape == armv.shape and host.shape[0] == 6283
    tau_h, tau_a = host[:, 3:5], armv[:, 3:5]
    assert np.max(np.abs(tau_a - tau_h)) <= 1e-5 * np.max(np.abs(tau_h))


@pytest.mark.parametrize("value, words", [("3", "at least one period"), ("1e999", "finite")])
def test_a_bad_verify_horizon_exits_2_naming_it(tmp_path, capsys, value, words):
    assert main(["export", "--controller", "ffc", "--study", NOMINAL, "--out", str(tmp_path / "x"), "--verify-horizon",
                 value, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--verify-horizon" in err and words in err, err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("value", ["nan", "inf", "x"])
def test_a_verify_horizon_that_is_no_plain_number_is_a_usage_error(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as info:
        main(["export", "--controller", "ffc", "--study", NOMINAL, "--out", str(tmp_path / "x"), "--verify-horizon",
              value, "--quiet"])
    assert info.value.code == 2
    assert "argument --verify-horizon: must be a plain decimal number" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("controller, precision", [("ctc", "double"), ("ffc", "float")])
def test_the_sampled_loop_adapter_builds_warning_free(tmp_path, controller, precision):
    """The CasADi adapter that runs the exported C in the sampled loop: -Wall -Wextra -Werror (its sparsity arrays
    hold exactly 4 + nnz entries: an array one entry short is an out-of-bounds read for CasADi)."""
    from armgen.derive.codegen.export import render_export, render_sampled_adapter
    study = load_study("paper")
    files, info = render_export(study, controller, precision, 1e-3)
    prefix = info["prefix"]
    for name in (f"{prefix}.h", f"{prefix}.c"):
        (tmp_path / name).write_text(files[name])
    n_theta = 0 if controller == "ctc" else study.fuzzy.rules
    (tmp_path / "adapter.c").write_text(render_sampled_adapter(prefix, study.n, n_theta, precision, "adapter"))
    run([tool("gcc"), "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", tmp_path / "adapter.c",
         "-I", tmp_path, "-o", tmp_path / "adapter.o"])

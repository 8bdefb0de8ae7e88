"""runtime/compiled.py: compiled functions equal the in-memory ones and eq. 31; the build cache; errors."""

import os
import stat
import time

import casadi as ca
import numpy as np
import pytest

from armgen.derive.codegen import folder as codegen
from armgen.derive.codegen.manifest import read_manifest
from armgen.derive.errors import BuildError, InputError
from armgen.runtime import compiled
from hostile import running
from test_two_link_eq31 import eq31, rel

NAME = "two_link_paper"


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("armgen-cache")


@pytest.fixture
def use_cache(cache, monkeypatch):
    monkeypatch.setenv("ARMGEN_CACHE", str(cache))
    monkeypatch.delenv("CC", raising=False)
    return cache


@pytest.fixture
def compiled_paper(paper_functions, use_cache):
    return compiled.load_compiled(list(paper_functions.functions.values()), NAME,
                                  jacobians=[f"{NAME}_fdyn_p"], verbose=False)


def test_compiled_functions_equal_in_memory_and_eq31(paper_functions, compiled_paper, rng):
    f, c = paper_functions, compiled_paper
    assert set(c) == set(f.functions) | {f"jac_{NAME}_fdyn_p"}
    p = f.p_value
    for _ in range(100):
        q, dq, tau = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-50, 50, 2)
        D, C, Gv, F = eq31(q, dq)
        ddq = np.linalg.solve(D, tau - C @ dq - Gv - F)
        hand = {"mass": ((q,), D), "coriolis": ((q, dq), C), "gravity": ((q,), Gv), "friction": ((dq,), F),
                "idyn": ((q, dq, ddq), tau), "fdyn": ((q, dq, tau), ddq)}
        for kind, (args, expected) in hand.items():
            mem = np.array(f[kind](*args))
            for name, extra in ((f"{NAME}_{kind}", ()), (f"{NAME}_{kind}_p", (p,))):
                out = np.array(c[name](*args, *extra))
                assert rel(out, mem) <= 1e-12, name
                assert rel(out, expected) <= 1e-12, name


def test_compiled_functions_are_external(compiled_paper):
    g = compiled_paper[f"{NAME}_gravity"]
    assert g.is_a("External") and not g.is_a("SXFunction")
    assert not compiled_paper[f"{NAME}_fdyn"].is_a("MXFunction")


def test_compiled_jacobian_is_used_and_exact(paper_functions, compiled_paper, rng):
    fm, fc = paper_functions["fdyn_p"], compiled_paper[f"{NAME}_fdyn_p"]
    jm, jc = fm.jacobian(), fc.jacobian()
    q, dq, tau = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), rng.uniform(-9, 9, 2)
    p = paper_functions.p_value
    y = fm(q, dq, tau, p)
    for a, b in zip(jm(q, dq, tau, p, y), jc(q, dq, tau, p, y)):
        assert rel(np.array(b), np.array(a)) <= 1e-12
    # integrating a pendulum-like ODE through the compiled function gives the in-memory trajectory
    x, pp, t = ca.MX.sym("x", 4), ca.MX.sym("p", p.size), ca.MX.sym("t")
    grid = np.linspace(0, 1, 11)
    res = []
    for F in (fm, fc):
        ode = ca.vertcat(x[2:], F(x[:2], x[2:], ca.DM.zeros(2), pp))
        I = ca.integrator("I", "cvodes", {"x": x, "p": pp, "t": t, "ode": ode}, 0, grid,
                          {"abstol": 1e-10, "reltol": 1e-10})
        res.append(np.array(I(x0=[0.3, 0.1, 0, 0], p=p)["xf"]))
    assert np.max(np.abs(res[0] - res[1])) <= 1e-8
    assert np.max(np.abs(res[0][:, -1] - [0.3, 0.1, 0, 0])) > 1e-3  # it moved: the test is not vacuous


def test_second_load_is_cached_and_says_so_through_logging(paper_functions, use_cache, capfd, caplog):
    fs = [paper_functions.functions[f"{NAME}_gravity"]]
    with caplog.at_level("INFO", logger="armgen"):
        compiled.load_compiled(fs, "gravity_only")
        first = [r.getMessage() for r in caplog.records]
        caplog.clear()
        compiled.load_compiled(fs, "gravity_only")
        second = [r.getMessage() for r in caplog.records]
    assert first[0] == "generating gravity_only… building…" and first[1].startswith("gravity_only: done (")
    assert second == ["generating gravity_only… (cached)"]
    assert capfd.readouterr().err == ""  # notices are log records, never printed by the library
    entries = [p for p in use_cache.iterdir() if p.name.startswith("gravity_only-")]
    assert len(entries) == 1 and (entries[0] / "libgravity_only.so").is_file()
    assert not [p for p in use_cache.rglob("*") if p.name.endswith(".tmp")]


def test_flags_are_part_of_the_cache_key(paper_functions, use_cache):
    fs = [paper_functions.functions[f"{NAME}_friction"]]
    compiled.load_compiled(fs, "friction_only", flags=["-O1"], verbose=False)
    compiled.load_compiled(fs, "friction_only", flags=["-O2"], verbose=False)
    assert len([p for p in use_cache.iterdir() if p.name.startswith("friction_only-")]) == 2


def test_missing_compiler_is_a_clear_build_error(paper_functions, tmp_path, monkeypatch):
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "/nonexistent")
    with pytest.raises(BuildError, match=r"'/nonexistent'.*not found") as exc:
        compiled.load_compiled([paper_functions.functions[f"{NAME}_mass"]], "mass_only", verbose=False)
    assert "Traceback" not in str(exc.value)
    libs = list((tmp_path / "cache").rglob("*.so")) if (tmp_path / "cache").exists() else []
    assert libs == []


def test_failing_compiler_quotes_its_stderr_and_loads_nothing(paper_functions, tmp_path, monkeypatch, caplog):
    fake = tmp_path / "badcc"
    fake.write_text("#!/bin/sh\nif [ \"$1\" = --version ]; then echo badcc 1.0; exit 0; fi\n"
                    "echo 'badcc: fatal error: out of cheese' >&2\nexit 3\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(fake))
    with pytest.raises(BuildError, match=r"failed \(exit 3\)[\s\S]*out of cheese"):
        with caplog.at_level("INFO", logger="armgen"):
            compiled.load_compiled([paper_functions.functions[f"{NAME}_mass"]], "mass_only")
    assert caplog.records[-1].getMessage() == "mass_only: failed"
    assert list((tmp_path / "cache").rglob("*.so")) == [] and not list((tmp_path / "cache").rglob(".*.tmp"))


def test_never_writes_into_the_current_folder(paper_functions, use_cache, tmp_path, monkeypatch):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    compiled.load_compiled([paper_functions.functions[f"{NAME}_idyn"]], "idyn_only", verbose=False)
    assert list(cwd.iterdir()) == []


def test_cache_location_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "a"))
    assert compiled.cache_dir() == tmp_path / "a"
    monkeypatch.delenv("ARMGEN_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compiled.cache_dir() == tmp_path / "xdg" / "armgen"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert compiled.cache_dir() == tmp_path / "home" / ".cache" / "armgen"


def test_unknown_jacobian_name_is_an_input_error(paper_functions, use_cache):
    with pytest.raises(InputError, match="nope"):
        compiled.load_compiled([paper_functions.functions[f"{NAME}_mass"]], "m", jacobians=["nope"])


def test_load_folder_builds_in_cache_and_refuses_edited_folders(paper_functions, use_cache, tmp_path, rng):
    out = tmp_path / "gen"
    codegen.generate(out, list(paper_functions.functions.values()), name=NAME)
    fns = compiled.load_folder(out, verbose=False)
    q = rng.uniform(-1, 1, 2)
    assert rel(np.array(fns[f"{NAME}_mass"](q)), np.array(paper_functions["mass"](q))) <= 1e-12
    assert sorted(p.name for p in out.iterdir()) == sorted(["manifest.json", *read_manifest(out)["files"]])
    h = out / f"{NAME}.h"
    h.write_text(h.read_text() + "\n/* tweak */\n")
    with pytest.raises(InputError, match=rf"{NAME}\.h"):
        compiled.load_folder(out, verbose=False)


def test_compiler_timeout_kills_it_and_loads_nothing(paper_functions, tmp_path, monkeypatch):
    # a "compiler" that forks a child holding the output pipes, then hangs: the whole group must go
    fake = tmp_path / "slowcc"
    fake.write_text("#!/bin/sh\nif [ \"$1\" = --version ]; then echo slowcc 1.0; exit 0; fi\n"
                    f"sleep 300 &\necho $! > {tmp_path / 'child.pid'}\nwait\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(fake))
    with pytest.raises(BuildError, match="did not finish within 1 s"):
        compiled.load_compiled([paper_functions.functions[f"{NAME}_mass"]], "mass_only", timeout=1,
                               verbose=False)
    child = int((tmp_path / "child.pid").read_text())
    for _ in range(100):  # SIGKILL is delivered asynchronously: give it up to 5 s to land
        if not running(child):
            break
        time.sleep(0.05)
    assert not running(child)  # the compiler's child was killed with it
    assert list((tmp_path / "cache").rglob("*.so")) == []  # nothing half-built

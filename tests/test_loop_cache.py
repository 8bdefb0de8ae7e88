"""Compiled closed loops found by their inputs (runtime/loop_cache.py): a warm run derives nothing, gives the same
numbers, and never uses a record or library that does not match."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import armgen
from armgen.runtime import loop_cache
from armgen.runtime.study_run import loop_functions

WARM_RUN = """
import sys, armgen
sim = armgen.load_study("paper").simulate("uncompensated", horizon=7.0)
print(repr(float(sim.metrics.Ep[1])), "sympy" in sys.modules, "scipy" in sys.modules)
"""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def records(cache):
    return sorted((cache / "loops").glob("*.json"))


def test_a_warm_run_derives_nothing_and_gives_the_same_numbers(cache):
    env = dict(os.environ, ARMGEN_CACHE=str(cache))
    cold, warm = (subprocess.run([sys.executable, "-c", WARM_RUN], env=env, capture_output=True, text=True,
                                 check=True).stdout.split() for _ in range(2))
    assert cold[1] == "True"               # the first run derived the loop (SymPy)
    assert warm[1:] == ["False", "False"]  # the second found it by its inputs: no SymPy; eq. 21 needs no SciPy
    assert warm[0] == cold[0]              # the same library, the same p: the same bits
    assert len(records(cache)) == 1


def test_the_record_holds_what_the_built_loop_holds(cache):
    study = armgen.load_study("paper").spec
    built, _, _ = loop_functions(study, "ffc")
    hit, rhs, out = loop_functions(study, "ffc")
    assert isinstance(hit, loop_cache.CachedLoop) and not isinstance(built, loop_cache.CachedLoop)
    assert np.array_equal(hit.p_value, built.p_value) and np.array_equal(hit.x0, built.x0)
    assert (hit.n, hit.n_theta, hit.scheme, hit.controller) == (built.n, built.n_theta, "ffc", "ffc")
    assert hit.p_names == built.p_names and hit.layout.computed_names() == built.layout.computed_names()
    assert rhs.is_a("External") and out.name() == built.out.name()


def test_changed_inputs_find_another_record(cache):
    study = armgen.load_study("paper")
    loop_functions(study.spec, "uncompensated")
    changed = study.replace({"plant.link2.mass": 1.6}).spec
    cl, _, _ = loop_functions(changed, "uncompensated")
    assert not isinstance(cl, loop_cache.CachedLoop)  # built: no record of these inputs existed
    assert cl.p_value[cl.layout.slice("plant.link2.mass")][0] == 1.6
    assert len(records(cache)) == 2
    assert isinstance(loop_functions(changed, "uncompensated")[0], loop_cache.CachedLoop)


def test_an_edited_record_is_not_used(cache, caplog):
    study = armgen.load_study("paper").spec
    loop_functions(study, "uncompensated")
    path = records(cache)[0]
    rec = json.loads(path.read_text())
    rec["p"][0] *= 2.0  # a "plant.link1.a" the study does not have
    path.write_text(json.dumps(rec))
    with caplog.at_level("WARNING", logger="armgen"):
        cl, _, _ = loop_functions(study, "uncompensated")
    assert not isinstance(cl, loop_cache.CachedLoop) and "was edited" in caplog.text
    assert cl.p_value[0] == study.plant.links[0].a  # the study's own value, from the derivation
    assert isinstance(loop_functions(study, "uncompensated")[0], loop_cache.CachedLoop)  # the record rewritten


def test_a_corrupted_library_is_rebuilt_not_loaded(cache, caplog):
    study = armgen.load_study("paper").spec
    loop_functions(study, "uncompensated")
    lib = next(cache.glob("paper_uncompensated-*/libpaper_uncompensated.so"))
    lib.write_bytes(lib.read_bytes()[:1000])  # truncated
    with caplog.at_level("WARNING", logger="armgen"):
        cl, rhs, _ = loop_functions(study, "uncompensated")
    assert not isinstance(cl, loop_cache.CachedLoop) and "does not match its record" in caplog.text
    assert lib.stat().st_size > 1000 and float(rhs(0.0, np.zeros(4), cl.p_value)[0]) == 0.0


def test_canonical_form_identifies_values_not_files():
    a = armgen.load_study("paper").spec
    b = armgen.load_study("paper").replace({"design.L": 1e7}).spec  # the same values through another route
    assert loop_cache.canonical(a) == loop_cache.canonical(b)
    assert loop_cache.canonical(a) != loop_cache.canonical(armgen.load_study("paper").replace({"design.L": 2e7}).spec)
    with pytest.raises(TypeError):
        loop_cache.canonical(object())


def test_changed_generation_code_finds_no_old_record(cache, monkeypatch):
    """A record written by other derivation or controller code is never used (the key hashes armgen.derive's source)."""
    study = armgen.load_study("paper").spec
    loop_functions(study, "uncompensated")
    assert isinstance(loop_functions(study, "uncompensated")[0], loop_cache.CachedLoop)
    monkeypatch.setattr(loop_cache, "code_fingerprint", lambda: "another checkout")
    assert not isinstance(loop_functions(study, "uncompensated")[0], loop_cache.CachedLoop)



def test_source_fingerprints_cover_subpackages_and_skip_bytecode(tmp_path, monkeypatch):
    """The code fingerprints hash every module of a package, its subpackages' too (derive/ and runtime/ are
    grouped in subpackages), and nothing under __pycache__."""
    root = tmp_path / "fp_probe"
    (root / "sub").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "sub" / "__init__.py").write_text("")
    (root / "sub" / "mod.py").write_text("x = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    packages = (("fp_probe", ".py"),)

    def fingerprint():
        loop_cache.source_fingerprint.cache_clear()
        return loop_cache.source_fingerprint(packages)

    first = fingerprint()
    (root / "sub" / "__pycache__").mkdir()
    (root / "sub" / "__pycache__" / "mod.cpython-311.pyc").write_bytes(b"bytecode")
    assert fingerprint() == first
    (root / "sub" / "mod.py").write_text("x = 2\n")
    edited = fingerprint()
    assert edited != first
    (root / "sub" / "new.py").write_text("")
    assert fingerprint() != edited
    loop_cache.source_fingerprint.cache_clear()
    assert loop_cache.runtime_fingerprint() != loop_cache.code_fingerprint()   # the runtime's sources count too

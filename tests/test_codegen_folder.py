"""derive/codegen/folder.py: generated folders are complete, deterministic, atomic and self-checking."""

import hashlib
import json
import subprocess
import sys
import importlib.util

import numpy as np
import pytest

from armgen.derive.codegen import drift
from armgen.derive.codegen import folder as codegen
from armgen.derive.codegen.manifest import verify_generated
from armgen.derive.mechanics.dynamics import build_functions
from armgen.derive.errors import InputError
from armgen.derive.mechanics.robot import load_robot

NAME = "two_link_paper"
EXPECTED = {f"{NAME}.c", f"{NAME}.h", f"{NAME}_loader.py", "Makefile", "CMakeLists.txt", "README.md"}


@pytest.fixture(scope="module")
def nominal_functions():
    return build_functions(load_robot("two_link_paper_nominal"))


def gen(out, rf, **kw):
    return codegen.generate(out, list(rf.functions.values()), name=rf.robot.name,
                            inputs={"robot.toml": rf.robot.source},
                            p_layouts={rf.robot.name: {"names": rf.params.names, "values": rf.params.values}}, **kw)


def snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_folder_holds_c_build_files_loader_and_manifest(paper_functions, tmp_path):
    g = gen(tmp_path / "out", paper_functions)
    files = {p.name for p in g.path.iterdir()}
    assert files == EXPECTED | {"manifest.json"}
    m = json.loads((g.path / "manifest.json").read_text())
    assert set(m["files"]) == EXPECTED
    for rel, h in m["files"].items():
        assert hashlib.sha256((g.path / rel).read_bytes()).hexdigest() == h
    assert m["inputs"]["robot.toml"] == hashlib.sha256(open(paper_functions.robot.source, "rb").read()).hexdigest()
    assert m["versions"]["casadi"] and m["versions"]["sympy"] and m["versions"]["armgen"]
    assert m["p_layouts"][NAME]["names"] == paper_functions.params.names
    assert [f["name"] for f in m["functions"]] == list(paper_functions.functions)
    assert m["functions"][0]["inputs"] == ["q[2x1]"] and m["functions"][0]["outputs"] == ["D[2x2]"]
    # every exported function is in the one header; no absolute path or temp folder leaks into any file
    header = (g.path / f"{NAME}.h").read_text()
    for f in paper_functions.functions:
        assert f"int {f}(const casadi_real** arg" in header
    for rel in files:
        text = (g.path / rel).read_text()
        assert str(tmp_path) not in text and ".tmp-" not in text
    assert list(tmp_path.iterdir()) == [g.path]  # no temporary sibling left behind


def test_generation_is_deterministic(paper_functions, tmp_path):
    a = gen(tmp_path / "a" / "x", paper_functions)
    b = gen(tmp_path / "b" / "other_name", build_functions(load_robot("two_link_paper")))
    assert snapshot(a.path) == snapshot(b.path)
    assert drift.compare_folders(a.path, b.path) == []


def test_different_robot_gives_different_files(paper_functions, nominal_functions, tmp_path):
    a = gen(tmp_path / "a", paper_functions)
    b = gen(tmp_path / "b", nominal_functions)
    assert snapshot(a.path) != snapshot(b.path)
    assert drift.compare_folders(a.path, b.path)  # reported, not silently equal


def test_regenerating_replaces_armgen_files_only(paper_functions, nominal_functions, tmp_path):
    out = tmp_path / "out"
    gen(out, paper_functions)
    (out / f"lib{NAME}.so").write_bytes(b"the user's build product")
    gen(out, nominal_functions)
    names = {p.name for p in out.iterdir()}
    assert "two_link_paper_nominal.c" in names
    assert not (out / f"{NAME}.c").exists()  # armgen's own stale file, unchanged since: removed
    assert (out / f"lib{NAME}.so").read_bytes() == b"the user's build product"  # not armgen's: left alone
    assert not [n for n in names if ".armgen-" in n or "pending" in n]  # no temporary, backup or journal left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    verify_generated(out)


def test_interrupted_generation_leaves_previous_folder_intact(paper_functions, nominal_functions, tmp_path,
                                                              monkeypatch):
    from armgen.derive.codegen import outfolder
    out = tmp_path / "out"
    gen(out, paper_functions)
    before = snapshot(out)
    real, calls = outfolder._write_bytes, []

    def failing_write(path, data):
        calls.append(path)
        if len(calls) == 4:  # the journal, then three new files under temporary names
            raise OSError(28, "No space left on device (simulated)")
        real(path, data)

    monkeypatch.setattr(outfolder, "_write_bytes", failing_write)
    with pytest.raises(OSError, match="simulated"):
        gen(out, nominal_functions)
    assert len(calls) == 4 and calls[0].name == outfolder.JOURNAL and ".armgen-" in calls[3].name
    assert snapshot(out) == before
    verify_generated(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_failed_rename_of_a_new_file_restores_old(paper_functions, nominal_functions, tmp_path, monkeypatch):
    from armgen.derive.codegen import outfolder
    out = tmp_path / "out"
    gen(out, paper_functions)
    before = snapshot(out)
    real_replace, n = outfolder._replace, []

    def replace(src, dst):
        n.append((src, dst))
        if len(n) == 2:  # the first new file is in; moving the second one in fails
            raise OSError(5, "I/O error (simulated)")
        real_replace(src, dst)

    monkeypatch.setattr(outfolder, "_replace", replace)
    with pytest.raises(OSError, match="simulated"):
        gen(out, nominal_functions)
    monkeypatch.undo()
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_refuses_to_overwrite_a_file_it_did_not_write(paper_functions, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("precious")
    (out / "Makefile").write_text("all:\n\techo mine\n")
    with pytest.raises(InputError, match="Makefile"):
        gen(out, paper_functions)
    assert sorted(p.name for p in out.iterdir()) == ["Makefile", "notes.txt"]  # nothing written
    g = gen(out, paper_functions, force=True)
    assert g.overwritten == ["Makefile"] and (out / "notes.txt").read_text() == "precious"
    verify_generated(out)
    gen(tmp_path / "empty_ok", paper_functions)  # an empty or new folder is fine


def test_hand_edited_file_is_detected_with_its_name(paper_functions, tmp_path):
    g = gen(tmp_path / "out", paper_functions)
    verify_generated(g.path)
    c = g.path / f"{NAME}.c"
    c.write_text(c.read_text().replace("1.5000000000000000e+00", "1.6000000000000000e+00", 1))
    with pytest.raises(InputError, match=rf"{NAME}\.c.*edited or is corrupt"):
        verify_generated(g.path)


def test_missing_file_and_edited_manifest_are_detected(paper_functions, tmp_path):
    g = gen(tmp_path / "out", paper_functions)
    (g.path / "Makefile").unlink()
    with pytest.raises(InputError, match="'Makefile' is missing"):
        verify_generated(g.path)
    g = gen(tmp_path / "out2", paper_functions)
    m = g.path / "manifest.json"
    m.write_text(m.read_text().replace('"format": 1', '"format": 2'))
    with pytest.raises(InputError, match="manifest.json was edited"):
        verify_generated(g.path)
    with pytest.raises(InputError, match="no manifest.json"):
        verify_generated(tmp_path)


def test_build_products_do_not_fail_verification(paper_functions, tmp_path):
    g = gen(tmp_path / "out", paper_functions)
    (g.path / f"lib{NAME}.so").write_bytes(b"\x7fELF")
    assert verify_generated(g.path)["name"] == NAME


def test_bad_names_are_input_errors(paper_functions, tmp_path):
    fs = list(paper_functions.functions.values())
    for bad in ("two-link", "two__link", "_x", "1x"):
        with pytest.raises(InputError, match="not a valid name"):
            codegen.generate(tmp_path / "x", fs, name=bad)
    with pytest.raises(InputError, match="unique"):
        codegen.generate(tmp_path / "x", fs + fs[:1], name="dup")
    assert not (tmp_path / "x").exists()


def _load_module(path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_makefile_builds_and_loader_loads_equal_functions(paper_functions, tmp_path, rng):
    g = gen(tmp_path / "out", paper_functions)
    r = subprocess.run(["make", "-C", str(g.path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    mod = _load_module(g.path / f"{NAME}_loader.py")
    assert mod.P_LAYOUTS[NAME]["names"] == paper_functions.params.names
    assert mod.METADATA == {}  # gen() passes none
    fns = mod.load()
    assert set(fns) == set(paper_functions.functions)
    q, dq, tau = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), rng.uniform(-9, 9, 2)
    a = np.array(fns[f"{NAME}_fdyn"](q, dq, tau)).ravel()
    b = np.array(paper_functions["fdyn"](q, dq, tau)).ravel()
    assert np.max(np.abs(a - b)) <= 1e-12 * max(1, np.max(np.abs(b)))
    verify_generated(g.path)  # building in the folder leaves the generated files untouched


def test_cmakelists_builds_the_library(paper_functions, tmp_path):
    g = gen(tmp_path / "out", paper_functions)
    build = tmp_path / "build"
    r = subprocess.run(["cmake", "-S", str(g.path), "-B", str(build)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(["cmake", "--build", str(build)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (build / f"lib{NAME}.so").is_file()


def test_templates_are_reachable_as_package_resources():
    from importlib import resources
    names = {p.name for p in resources.files("armgen.templates").iterdir()}
    assert {"loader.py.j2", "Makefile.j2", "CMakeLists.txt.j2", "README.md.j2", "manifest.json.j2"} <= names
    text = codegen.render_template("CMakeLists.txt.j2", name="x", armgen_version="0", sources=["x.c"])
    assert "add_library(x SHARED x.c)" in text
    with pytest.raises(Exception, match="undefined"):  # StrictUndefined: a missing variable is an error
        codegen.render_template("CMakeLists.txt.j2", name="x")

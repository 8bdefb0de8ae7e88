"""Generated folders split into translation units (derive/codegen/folder.py: pack_units) whose C stays small as the
joints grow: study folders call the robots' kernels compiled once instead of repeating their dynamics in every loop
(runtime/api/generation.py), every C file at most 300 KB and no C function over 150 KB; the units build with make
(-j2) and CMake, the loader loads every function with the numbers of the in-memory ones, the build id covers every
unit, generation is byte-identical run to run."""

import dataclasses
import importlib.util
import json
import re
import shutil
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from armgen.derive.codegen import drift
from armgen.derive.codegen import folder as codegen
from armgen.derive.codegen.manifest import read_manifest, verify_generated
from armgen.derive.control.closed_loop import build_closed_loop
from armgen.derive.control.controllers import controller_function, controller_of
from armgen.derive.mechanics.dynamics import robot_functions
from armgen.derive.study import load_study

FILE_LIMIT = 300_000      # bytes of one C file
FUNCTION_LIMIT = 150_000  # bytes of one C function
needs_make = pytest.mark.skipif(shutil.which("make") is None, reason="needs make")

#: a C function's definition at column 0 (CasADi's ``static int casadi_f3(…) {`` and the public
#: ``CASADI_SYMBOL_EXPORT int name(…) {``, ``const char* name_build_id(void) { … }``); it runs to the next one
_DEFINITION = re.compile(rb"^(?:static |CASADI_SYMBOL_EXPORT )?[A-Za-z_][\w \*]*?\b(\w+)\([^;{}]*\)\s*\{", re.M)


def c_functions(data: bytes) -> list[tuple[int, str]]:
    """(bytes, name) of every C function defined in ``data``, largest first (a function's bytes run from its
    definition to the next definition: what lies between, constants and comments, counts too)."""
    starts = [(m.start(), m.group(1).decode()) for m in _DEFINITION.finditer(data)]
    ends = [s for s, _ in starts[1:]] + [len(data)]
    return sorted(((end - s, name) for (s, name), end in zip(starts, ends)), reverse=True)


def check_sizes(folder):
    """Every C file of the folder within FILE_LIMIT and every function within FUNCTION_LIMIT; the manifest's
    sources are exactly the folder's C files, <name>.c first. Returns (files, largest file, largest function)."""
    m = verify_generated(folder)
    sources = m["library"]["sources"]
    assert sources[0] == f"{m['name']}.c" and sorted(sources) == sorted(p.name for p in folder.glob("*.c"))
    largest_function = (0, "")
    for rel in sources:
        data = (folder / rel).read_bytes()
        assert len(data) <= FILE_LIMIT, f"{rel}: {len(data)} bytes"
        biggest = c_functions(data)[0]
        assert biggest[0] <= FUNCTION_LIMIT, f"{rel}: {biggest}"
        largest_function = max(largest_function, biggest)
    return len(sources), max((folder / r).stat().st_size for r in sources), largest_function


def _load_module(path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def make(folder, *args):
    r = subprocess.run(["make", "-C", str(folder), *args], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    return r


def rel_err(a, b) -> float:
    a, b = np.array(ca.DM(a)), np.array(ca.DM(b))
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))) if b.size else 0.0


def assert_same_numbers(study, fns, rng, points=2):
    """The library's rhs, jac, out and ctrl functions equal the in-memory ones (on the robots' in-memory kernels)
    to 1e-12 relative at random points near each loop's initial state."""
    model = robot_functions(study.model)
    for scheme in study.schemes:
        cl = build_closed_loop(study, scheme)
        ctrl = controller_function(study, model, controller_of(scheme))
        n_plant = sum(1 for block, _ in cl.layout.blocks if block.startswith("plant."))
        pc = cl.p_value[n_plant:n_plant + ctrl.numel_in(6)]
        for _ in range(points):
            t = rng.uniform(0, 20)
            x = cl.x0 + rng.normal(size=cl.x0.size) * np.r_[np.full(cl.n_theta, 0.5), np.full(2 * cl.n, 0.3)]
            for f in (cl.rhs, cl.jac, cl.out):
                want, got = f.call([t, x, cl.p_value]), fns[f.name()].call([t, x, cl.p_value])
                for w, g in zip(want, got, strict=True):
                    assert rel_err(g, w) <= 1e-12, (f.name(), rel_err(g, w))
            args = [rng.normal(size=ctrl.numel_in(k)) for k in range(6)] + [pc]
            for w, g in zip(ctrl.call(args), fns[ctrl.name()].call(args), strict=True):
                assert rel_err(g, w) <= 1e-12, (ctrl.name(), rel_err(g, w))


# ---------------------------------------------------------------------------------------------- packing
def test_pack_units_keeps_the_order_and_the_limit(paper_functions):
    fns = list(paper_functions.functions.values())
    sizes = [codegen.c_size_of([f]) for f in fns]
    limit = 2 * max(sizes) + 1
    units = codegen.pack_units(fns, limit)
    assert [f.name() for u in units for f in u] == [f.name() for f in fns]  # every function once, in order
    assert len(units) > 1 and all(codegen.c_size_of(u) <= limit for u in units)
    assert [len(u) for u in codegen.pack_units(fns, min(sizes) - 1)] == [1] * len(fns)  # each above it: alone
    assert len(codegen.pack_units(fns, 10 ** 9)) == 1


def test_a_kernel_and_a_loop_calling_it_as_external_go_to_different_units(tmp_path):
    """CasADi refuses to generate a function and an external of the same name together: the definition goes
    into a unit of its own even under a limit that fits everything."""
    x = ca.SX.sym("x", 2)
    kernel = ca.Function("k_sq", [x], [x * x])
    lib = tmp_path / "libk_sq.so"
    c = tmp_path / "k_sq.c"
    c.write_bytes(codegen.render_folder([kernel], name="k_sq").files["k_sq.c"])
    subprocess.run(["cc", "-fPIC", "-shared", str(c), "-o", str(lib), "-lm"], check=True)
    y = ca.MX.sym("y", 2)
    loop = ca.Function("loop", [y], [ca.external("k_sq", str(lib))(y) + 1])
    units = codegen.pack_units([kernel, loop], 10 ** 9)
    assert [[f.name() for f in u] for u in units] == [["k_sq"], ["loop"]]
    rendered = codegen.render_folder([kernel, loop], name="both")  # generates: no name conflict
    assert rendered.manifest["library"]["units"] == {"both.c": ["k_sq"], "both_2.c": ["loop"]}
    assert b"k_sq(" in rendered.files["both_2.c"] and b"static int casadi_f0" in rendered.files["both.c"]


# ---------------------------------------------------------------------------------------------- the paper's study
def test_the_paper_study_folder_is_units_with_one_header(paper_generated):
    folder = paper_generated.path
    n_files, _, _ = check_sizes(folder)
    m = paper_generated.manifest
    units = m["library"]["units"]
    assert n_files > 1 and list(units) == m["library"]["sources"]
    assert [f for fns in units.values() for f in fns] == [f["name"] for f in m["functions"]]  # once each, in order
    header = (folder / "paper.h").read_text()
    for f in m["functions"]:
        assert header.count(f"int {f['name']}(const casadi_real** arg") == 1, f["name"]
    assert header.count("const char* paper_build_id(void);") == 1
    for compiler, lang in (("cc", "c"), ("c++", "c++")):
        if shutil.which(compiler):
            r = subprocess.run([compiler, "-fsyntax-only", "-Wall", "-Werror", "-x", lang, str(folder / "paper.h")],
                               capture_output=True, text=True)
            assert r.returncode == 0, r.stderr


def test_the_loops_call_the_kernels_the_folder_defines_once(paper_generated):
    folder, m = paper_generated.path, paper_generated.manifest
    kernels = m["metadata"]["kernels"]
    assert kernels and all(re.fullmatch(r"two_link_paper(_nominal)?_[0-9a-f]{8}_\w+_p", k) for k in kernels)
    c = {rel: (folder / rel).read_text() for rel in m["library"]["sources"]}
    for k in kernels:
        assert sum(f"CASADI_SYMBOL_EXPORT int {k}(const" in text for text in c.values()) == 1, k
    loop_unit = next(rel for rel, fns in m["library"]["units"].items() if "paper_fuzzy_rhs" in fns)
    called = [k for k in kernels if re.search(rf"^int {k}\(", c[loop_unit], re.M)]  # declared, defined elsewhere
    assert any(k.endswith("_mass_p") for k in called) and any("_idyn_d0_p" in k for k in called)


@pytest.fixture(scope="module")
def paper_built(paper_generated, tmp_path_factory):
    """A copy of the paper's study folder built with make -j2."""
    if shutil.which("make") is None:
        pytest.skip("needs make")
    folder = tmp_path_factory.mktemp("built") / "paper"
    shutil.copytree(paper_generated.path, folder)
    r = make(folder, "-j2")
    assert r.stdout.count(" -c ") == len(paper_generated.manifest["library"]["sources"])  # one object per C file
    return folder


def test_the_built_paper_folder_loads_the_same_numbers(paper_built, rng):
    mod = _load_module(paper_built / "paper_loader.py")
    fns = mod.load()
    assert sorted(fns) == sorted(mod.FUNCTIONS) and len(fns) == len(mod.FUNCTIONS)
    assert_same_numbers(load_study("paper"), fns, rng)
    verify_generated(paper_built)  # building leaves the generated files as they were


def test_the_build_id_covers_every_unit(paper_built, tmp_path, capsys):
    """A folder whose <name>.c differs from the built one's only in the build id line (another disturbance d(t)
    changes the loops' units only) refuses the library built from the other sources."""
    import armgen
    from armgen.runtime.cli import main
    other = tmp_path / "paper"
    d = [[{"amplitude": 12.0, "omega": 1.0, "kind": "sin"}], [{"amplitude": 10.0, "omega": 1.0, "kind": "cos"}]]
    armgen.generate(study=armgen.load_study("paper").replace({"disturbance.joints": d}), out=other)
    line = re.compile(rb'^const char\* paper_build_id\(void\).*\n', re.M)
    assert line.sub(b"", (other / "paper.c").read_bytes()) == line.sub(b"", (paper_built / "paper.c").read_bytes())
    changed = [rel for rel in read_manifest(other)["library"]["sources"][1:]
               if (other / rel).read_bytes() != (paper_built / rel).read_bytes()]
    assert changed
    shutil.copy(paper_built / "libpaper.so", other / "libpaper.so")
    r = subprocess.run([sys.executable, "-c", "import importlib.util, sys\n"
                        "spec = importlib.util.spec_from_file_location('l', sys.argv[1])\n"
                        "mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)\n"
                        "try:\n    mod.load()\nexcept mod.FolderMismatch as exc:\n    print('refused:', exc)\n",
                        str(other / "paper_loader.py")], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip() == f"refused: libpaper.so was built from other sources: run make in {other}", r.stderr
    capsys.readouterr()
    assert main(["check", str(other)]) == 2
    assert "libpaper.so was built from other sources" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("cmake") is None, reason="needs cmake")
def test_the_paper_study_folder_builds_with_cmake(paper_generated, tmp_path):
    build = tmp_path / "build"
    r = subprocess.run(["cmake", "-S", str(paper_generated.path), "-B", str(build)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(["cmake", "--build", str(build), "-j2"], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    from armgen.runtime.compiled import library_build_id
    assert library_build_id(build / "libpaper.so", "paper") == paper_generated.manifest["library"]["build_id"]


def test_without_a_compiler_a_study_folder_is_one_line_and_nothing_written(tmp_path, monkeypatch, capsys):
    from armgen.runtime.cli import main
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert main(["generate", "--study", "paper", "--out", str(tmp_path / "g")]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "generating a study folder compiles the robots' kernels" in err
    assert "no-such-cc" in err and "not found" in err
    assert not (tmp_path / "g").exists()


def test_kernel_names_do_not_depend_on_where_the_urdf_was_read():
    from armgen.derive.mechanics.robot import load_robot
    from armgen.runtime.loop_cache import canonical
    robot = load_robot("panda")
    assert robot.urdf
    assert canonical(dataclasses.replace(robot, urdf="/elsewhere/panda.urdf")) == canonical(robot)
    assert canonical(dataclasses.replace(robot, gravity=(0.0, 0.0, -9.0))) != canonical(robot)


# ---------------------------------------------------------------------------------------------- the Panda
def test_the_panda_robot_folder_stays_small(tmp_path):
    import armgen
    g = armgen.generate("panda", out=tmp_path / "panda")
    n_files, largest, _ = check_sizes(g.path)
    assert n_files > 1 and largest <= FILE_LIMIT


@pytest.mark.slow
@needs_make
def test_the_panda_study_folder_stays_small_builds_and_loads_the_same_numbers(tmp_path, rng):
    """7 joints: every C file at most 300 KB, no function over 150 KB (one 1.67 MB file when the loops held the
    robots' dynamics); generated twice, byte-identical; built with make -j2 CFLAGS=-O1 (the Makefile's documented
    override, as test_compiled_panda_kernels_match_pinocchios_derivatives builds the Panda's kernels: half the
    -O2 build's time; the default flags are built on the paper's folder by paper_built); the same numbers as in
    memory."""
    import armgen
    a = armgen.generate(study="panda", out=tmp_path / "a").path
    b = armgen.generate(study="panda", out=tmp_path / "b").path
    assert drift.compare_folders(a, b) == []
    assert {p.name: p.read_bytes() for p in a.iterdir()} == {p.name: p.read_bytes() for p in b.iterdir()}
    n_files, largest, (function_bytes, function) = check_sizes(a)
    assert n_files > 1 and largest <= FILE_LIMIT and function_bytes <= FUNCTION_LIMIT
    make(a, "-j2", "CFLAGS=-O1")
    mod = _load_module(a / "panda_loader.py")
    fns = mod.load()
    assert len(fns) == len(mod.FUNCTIONS)
    assert_same_numbers(load_study("panda"), fns, rng, points=1)


# ---------------------------------------------------------------------------------------------- ownership, drift
def _robot_folder(out, rf):
    return codegen.generate(out, list(rf.functions.values()), name=rf.robot.name)


def test_unit_files_are_owned_like_every_generated_file(paper_functions, tmp_path, monkeypatch):
    """A user's file named like a unit is refused by name (nothing written); a unit file armgen wrote and a later
    generation no longer needs is removed (unchanged since), and the summary says so."""
    from armgen.derive.errors import InputError
    name = paper_functions.robot.name
    monkeypatch.setattr(codegen, "UNIT_BYTES", 20_000)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / f"{name}_2.c").write_text("int my_code;\n")
    with pytest.raises(InputError, match=rf"{name}_2\.c"):
        _robot_folder(mine, paper_functions)
    assert sorted(p.name for p in mine.iterdir()) == [f"{name}_2.c"]
    out = tmp_path / "out"
    g = _robot_folder(out, paper_functions)
    split = g.manifest["library"]["sources"]
    assert len(split) >= 3 and all((out / rel).is_file() for rel in split)
    monkeypatch.setattr(codegen, "UNIT_BYTES", 10 ** 9)
    g = _robot_folder(out, paper_functions)
    assert g.manifest["library"]["sources"] == [f"{name}.c"] and sorted(g.removed) == sorted(split[1:])
    assert not any((out / rel).exists() for rel in split[1:])
    verify_generated(out)


def test_verify_and_drift_name_an_edited_unit(paper_generated, tmp_path):
    copy = tmp_path / "paper"
    shutil.copytree(paper_generated.path, copy)
    last = paper_generated.manifest["library"]["sources"][-1]
    assert last != "paper.c"
    with open(copy / last, "a") as fh:
        fh.write("/* edited */\n")
    from armgen.derive.errors import InputError
    with pytest.raises(InputError, match=rf"{last}.*edited or is corrupt"):
        verify_generated(copy)
    assert [d.split(":")[0] for d in drift.compare_folders(paper_generated.path, copy)] == [last]

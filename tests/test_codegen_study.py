"""Generated closed loops of the paper's study: compiled = in-memory, the Jacobian CVODES gets, MX stays small."""

import casadi as ca
import numpy as np
import pytest

from armgen.derive.codegen import folder as codegen
from armgen.derive.codegen.manifest import c_size
from armgen.derive.control.closed_loop import build_closed_loop
from armgen.derive.control.controllers import controller_of
from armgen.derive.study import load_study
from armgen.runtime import compiled
from armgen.runtime.simulate import simulate


def rel(a, b):
    a, b = np.array(ca.DM(a)), np.array(ca.DM(b))
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))) if b.size else 0.0


@pytest.fixture(scope="module")
def study():
    return load_study("paper")


@pytest.fixture(scope="module")
def loops(study):
    return {s: build_closed_loop(study, s) for s in study.schemes}


@pytest.fixture(scope="module")
def lib(paper_generated, tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("ARMGEN_CACHE", str(tmp_path_factory.mktemp("cache")))
    mp.delenv("CC", raising=False)
    try:
        yield compiled.load_folder(paper_generated.path, verbose=False)
    finally:
        mp.undo()


def test_study_folder_names_every_function(paper_generated, study):
    names = [f["name"] for f in paper_generated.manifest["functions"]]
    assert len(names) == len(set(names))
    for robot in ("two_link_paper", "two_link_paper_nominal"):
        assert f"{robot}_fdyn_p" in names and f"{robot}_mass" in names
    for s in study.schemes:
        for fn in (f"paper_{s}_rhs", f"jac_paper_{s}_rhs", f"paper_{s}_jac", f"paper_{s}_out"):
            assert fn in names
    for c in ("ctc", "fuzzy", "fbc", "ffc"):
        assert f"paper_{c}_ctrl" in names
    meta = paper_generated.manifest["metadata"]["closed_loops"]["paper_ffc"]
    assert meta["rules"] == 625 and len(meta["x0"]) == 629 and meta["state"] == ["theta", "q", "dq"]
    assert paper_generated.manifest["p_layouts"]["paper_ffc"]["names"][0] == "plant.link1.a"


def test_compiled_closed_loops_equal_in_memory(loops, lib, rng):
    for s, cl in loops.items():
        for _ in range(3):
            t = rng.uniform(0, 20)
            x = cl.x0 + rng.normal(size=cl.x0.size) * np.r_[np.full(cl.n_theta, 0.5), np.full(2 * cl.n, 0.3)]
            for f in (cl.rhs, cl.jac, cl.out):
                a, b = f.call([t, x, cl.p_value]), lib[f.name()].call([t, x, cl.p_value])
                for ai, bi in zip(a, b):
                    assert rel(bi, ai) <= 1e-12, (s, f.name())
            assert rel(lib[cl.rhs.name()](t, x, cl.p_value), np.zeros(x.size)) > 0  # not vacuous


def test_nominal_plant_is_frictionless_in_the_compiled_library(loops, lib):
    # the nominal scheme's plant shares the model's name but has no friction: both must survive codegen
    nom, unc = loops["nominal"], loops["uncompensated"]
    x = np.array([0.1, -0.2, 0.5, -0.4])
    a = np.array(lib[nom.rhs.name()](0.3, x, nom.p_value)).ravel()
    assert rel(a, nom.rhs(0.3, x, nom.p_value)) <= 1e-12
    f_model = np.array(lib["two_link_paper_nominal_friction"]([0.5, -0.4])).ravel()
    assert rel(f_model, np.zeros(2)) == 0.0  # the nominal robot file has no friction either
    assert rel(lib["two_link_paper_friction"]([0.5, -0.4]), np.zeros(2)) > 1  # the plant has


def test_jacobian_for_cvodes_is_the_newton_matrix(loops, lib, rng):
    cl = loops["ffc"]
    x = cl.x0 + rng.normal(size=cl.x0.size) * 0.3
    jf = lib[f"jac_{cl.rhs.name()}"]
    out = cl.rhs(0.5, x, cl.p_value)
    jt, jx, jp = jf.call([0.5, x, cl.p_value, out])
    assert jx.shape == (x.size, x.size)
    assert rel(jx, cl.jac(0.5, x, cl.p_value)) <= 1e-12
    # the Newton matrix drops the dense theta <-> (q, dq) coupling: far sparser than the exact Jacobian
    exact = build_closed_loop(load_study("paper"), "ffc", formulation="exact").jac
    assert cl.jac.sparsity_out(0).nnz() < exact.sparsity_out(0).nnz() / 5
    # casadi.external finds jac_<name> in the library: the external's Jacobian equals it
    ext_j = lib[cl.rhs.name()].jacobian()
    assert rel(ext_j.call([0.5, x, cl.p_value, out])[1], jx) <= 1e-12


def test_compiled_simulation_matches_interpreted(loops, lib):
    cl = loops["fbc"]
    a = simulate(cl, 2.0, 0.01)
    b = simulate(cl, 2.0, 0.01, rhs=lib[cl.rhs.name()], out=lib[cl.out.name()])
    tight = simulate(cl, 2.0, 0.01, rtol=1e-10, atol=1e-10)
    # compiled and interpreted agree as closely as the interpreted run agrees with a 100x tighter one:
    # their step sequences differ at rounding level, so the difference is the integrator's error
    tol_err = np.max(np.abs(a.q - tight.q))
    assert np.max(np.abs(a.q - b.q)) <= max(5 * tol_err, 1e-9) and tol_err < 1e-6
    assert np.max(np.abs(a.tau - b.tau)) <= 1e-3 * np.max(np.abs(a.tau))  # high-gain torque, peak ~400 N m
    assert np.max(np.abs(a.q[-1] - a.q[0])) > 1e-2  # the arm moved


def test_controllers_compiled_equal_in_memory(study, lib, paper_generated, rng):
    from armgen.derive.control.closed_loop import robot_functions
    from armgen.derive.control.controllers import controller_function
    pc = np.array(paper_generated.manifest["p_layouts"]["paper_ctrl"]["values"])
    model = robot_functions(study.model)
    for c in dict.fromkeys(controller_of(s) for s in study.schemes):
        f = controller_function(study, model, c)
        M = f.size1_in(5)
        args = [rng.normal(size=2) * 0.5 for _ in range(5)] + [rng.normal(size=M), pc]
        for a, b in zip(f.call(args), lib[f.name()].call(args)):
            assert rel(b, a) <= 1e-12, c


def test_closed_loops_stay_mx_and_small(loops, tmp_path):
    for cl in loops.values():
        assert cl.rhs.is_a("MXFunction") and cl.jac.is_a("MXFunction")
    g = codegen.generate(tmp_path / "ffc_rhs", [loops["ffc"].rhs], name="ffc_rhs")
    size = c_size(g.path)
    # docs/conventions.md §6: ~14 KB as MX, ~800 KB with the 625-rule Kronecker product SX-expanded
    assert size < 80_000, size


def test_load_closed_loop_compiles_through_the_cache(loops, tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("CC", raising=False)
    caplog.set_level("INFO", logger="armgen")
    cl = loops["uncompensated"]
    c = compiled.load_closed_loop(cl)
    assert "building" in caplog.text
    assert set(c) == {"rhs", "jac", "out"} and all(f.is_a("External") for f in c.values())
    a = simulate(cl, 1.0, 0.01)
    b = simulate(cl, 1.0, 0.01, rhs=c["rhs"], out=c["out"])
    assert np.max(np.abs(a.q - b.q)) <= 1e-6
    caplog.clear()
    compiled.load_closed_loop(cl)
    assert "(cached)" in caplog.text and "building" not in caplog.text

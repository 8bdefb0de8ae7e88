"""D, C dq, G and forward dynamics against Pinocchio (CRBA, RNEA, ABA) built independently from the same
parameters (tests/pin_reference.py), at random states, relative error <= 1e-9."""

import numpy as np
import pytest

from armgen.derive.mechanics.dynamics import build_functions
from armgen.derive.mechanics.lagrange import derive
from armgen.derive.mechanics.robot import load_robot

from chains import random_chain
from pin_reference import Reference

TOL = 1e-9


def rel(a, b):
    a = np.asarray(a, dtype=float).reshape(np.shape(b))
    b = np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-9))


def compare(robot, rng, f, states=25, qscale=np.pi):
    ref = Reference(robot)
    n = robot.n
    for _ in range(states):
        q = rng.uniform(-qscale, qscale, n)
        dq, tau = rng.uniform(-2, 2, n), rng.uniform(-20, 20, n)
        C = np.array(f["coriolis"](q, dq))
        assert rel(f["mass"](q), ref.D(q)) <= TOL
        assert rel(C @ dq, ref.Cdq(q, dq)) <= TOL
        assert rel(f["gravity"](q), ref.G(q)) <= TOL
        assert rel(f["fdyn"](q, dq, tau), ref.fdyn(q, dq, tau)) <= TOL
        # Pinocchio's Coriolis matrix is the Christoffel one as well
        assert rel(C, ref.C(q, dq)) <= TOL
    return f


@pytest.mark.parametrize("name", ["two_link_paper", "two_link_paper_nominal", "three_link_planar", "puma560"])
def test_shipped_robots_match_pinocchio(name, rng, functions_of):
    compare(load_robot(name), rng, functions_of(name))


CHAINS = [(1, 3, "standard"), (2, 3, "modified"), (3, 4, "standard"), (4, 4, "modified"),
          (5, 5, "standard"), (6, 5, "modified"), (7, 6, "standard"), (8, 6, "modified")]


@pytest.mark.parametrize("seed,n,convention", CHAINS)
def test_random_chains_match_pinocchio(seed, n, convention, rng, functions_of):
    robot = random_chain(seed, n, convention)
    assert robot.n == n and robot.convention == convention
    compare(robot, rng, functions_of(robot), states=15)


def test_random_chains_cover_both_joint_types():
    joints = [l.joint for seed, n, conv in CHAINS for l in random_chain(seed, n, conv).links]
    assert "prismatic" in joints and "revolute" in joints


def test_expanded_sympy_matrices_match_pinocchio(rng):
    """The SymPy matrices in q, dq, p alone (the expanded form) agree as well, not only the compact form."""
    import sympy as sp

    robot = load_robot("three_link_planar")
    sym = derive(robot)
    ref = Reference(robot)
    subs_p = dict(zip(sym.params.symbols, sym.params.values))
    D = sp.lambdify([sym.q], sym.D.xreplace(subs_p), "numpy")
    Cdq = sp.lambdify([sym.q, sym.dq], (sym.C * sp.Matrix(sym.dq)).xreplace(subs_p), "numpy")
    G = sp.lambdify([sym.q], sym.G.xreplace(subs_p), "numpy")
    free = set().union(*(M.free_symbols for M in (sym.D, sym.C, sym.G)))
    assert free <= set(sym.q) | set(sym.dq) | set(sym.params.symbols)
    for _ in range(10):
        q, dq = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        assert rel(D(q), ref.D(q)) <= TOL
        assert rel(np.ravel(Cdq(q, dq)), ref.Cdq(q, dq)) <= TOL
        assert rel(np.ravel(G(q)), ref.G(q)) <= TOL


def test_parameter_vector_moves_the_model_like_pinocchio(rng, functions_of):
    """Changing p (here: link 2's mass and link 3's ixx of the PUMA) matches a Pinocchio model of the
    changed robot: the p variants are not stuck at the file's values."""
    from dataclasses import replace

    robot = load_robot("puma560")
    f = functions_of("puma560")
    p = f.p_value.copy()
    p[f.params.index("link2.mass")] = 20.0
    p[f.params.index("link3.inertia.ixx")] = 0.1
    links = list(robot.links)
    links[1] = replace(links[1], mass=20.0)
    links[2] = replace(links[2], inertia=(0.1,) + links[2].inertia[1:])
    ref = Reference(replace(robot, links=tuple(links)))
    for _ in range(5):
        q, dq = rng.uniform(-3, 3, 6), rng.uniform(-2, 2, 6)
        assert rel(f["mass_p"](q, p), ref.D(q)) <= TOL
        assert rel(f["gravity_p"](q, p), ref.G(q)) <= TOL
        assert rel(np.array(f["coriolis_p"](q, dq, p)) @ dq, ref.Cdq(q, dq)) <= TOL

"""The robots' kernels (derive/mechanics/kernels.py) against Pinocchio's analytical derivatives: ∂ID/∂(q, dq) against
``computeRNEADerivatives`` and the forward dynamics' Jacobian D⁻¹(−∂ID/∂(q, dq)) (numeric LDLᵀ) against
``computeABADerivatives`` — the UR5 and the Panda of example-robot-data (friction from their URDF) and random URDF
chains, at random states, relative error ≤ 1e-9; in memory and compiled."""

import casadi as ca
import numpy as np
import pytest

from armgen.derive.mechanics.kernels import robot_kernels
from armgen.derive.mechanics.robot import load_robot

from pin_reference import UrdfReference
from test_pinocchio import TOL, rel
from test_urdf_pinocchio import ARMS, reference
from urdf_chains import random_urdf, write


def numeric(k):
    """The kernels' ID Jacobian and forward-dynamics Jacobian as functions of NumPy arrays."""
    n = k.mass.size1_in(0)
    q, dq, x, p = (ca.MX.sym(nm, m) for nm, m in (("q", n), ("dq", n), ("x", n), ("p", k.n_params)))
    dID = ca.Function("dID", [q, dq, x, p], [k.idyn_jacobian(q, dq, x, p)])
    ddq = k.forward(q, dq, x, p)
    dFD = ca.Function("dFD", [q, dq, x, p], [ddq, k.forward_jacobian(q, dq, ddq, p)])
    return dID, dFD


def worst_errors(k, p, ref, rng, states=10):
    dID, dFD = numeric(k)
    n = ref.model.nv
    worst = {"dID/dq": 0.0, "dID/ddq": 0.0, "fdyn": 0.0, "dFD/dq": 0.0, "dFD/ddq": 0.0}
    for _ in range(states):
        q, dq = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n)
        ddq, tau = rng.uniform(-5, 5, n), rng.uniform(-30, 30, n)
        J = np.array(dID(q, dq, ddq, p))
        rq, rv = ref.idyn_derivatives(q, dq, ddq)
        acc, JF = (np.array(v) for v in dFD(q, dq, tau, p))
        fq, fv = ref.fdyn_derivatives(q, dq, tau)
        for key, (a, b) in {"dID/dq": (J[:, :n], rq), "dID/ddq": (J[:, n:], rv), "fdyn": (acc, ref.fdyn(q, dq, tau)),
                            "dFD/dq": (JF[:, :n], fq), "dFD/ddq": (JF[:, n:], fv)}.items():
            worst[key] = max(worst[key], rel(a, b))
    return worst


@pytest.mark.parametrize("name", sorted(ARMS))
def test_arm_kernels_match_pinocchios_derivatives(name, rng):
    robot = load_robot(name)
    k = robot_kernels(robot)
    from armgen.derive.mechanics.dynamics import robot_functions
    worst = worst_errors(k, robot_functions(robot).p_value, reference(name), rng)
    assert max(worst.values()) <= TOL, worst


@pytest.mark.parametrize("seed,n", [(21, 4), (22, 7)])
def test_random_chain_kernels_match_pinocchios_derivatives(seed, n, tmp_path, rng):
    path = write(tmp_path, f"chain{seed}.urdf", random_urdf(seed, n))
    robot = load_robot(path)
    from armgen.derive.mechanics.dynamics import robot_functions
    worst = worst_errors(robot_kernels(robot), robot_functions(robot).p_value, UrdfReference(path), rng)
    assert max(worst.values()) <= TOL, worst


def test_compiled_panda_kernels_match_pinocchios_derivatives(rng, tmp_path, monkeypatch):
    monkeypatch.setenv("ARMGEN_CFLAGS", "-O1")
    monkeypatch.setenv("ARMGEN_CACHE", str(tmp_path / "cache"))
    from armgen.derive.mechanics.dynamics import robot_functions
    from armgen.runtime import kernel_library
    robot = load_robot("panda")
    lib = kernel_library.compiled_kernels(robot, verbose=False)
    assert lib.library.is_file() and all(o.is_file() for o in lib.objects)
    worst = worst_errors(lib.kernels, robot_functions(robot).p_value, reference("panda"), rng, states=5)
    assert max(worst.values()) <= TOL, worst

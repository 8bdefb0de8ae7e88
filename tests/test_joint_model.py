"""The one joint model (derive/mechanics/kinematics.py): DH rows translated into it give the DH frames, URDF's rpy and
Rodrigues' axis rotation are the rotations they name, written out here with NumPy (an independent reference)."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from armgen.derive.mechanics.kinematics import axis_rotation, chain_kinematics, rpy_matrix

from chains import random_chain


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _t(x, y, z):
    T = np.eye(4)
    T[:3, 3] = x, y, z
    return T


@pytest.mark.parametrize("seed,n,convention", [(1, 5, "standard"), (2, 5, "modified"), (3, 6, "standard"),
                                               (4, 6, "modified")])
def test_dh_rows_in_the_joint_model_give_the_dh_frames(seed, n, convention, rng):
    robot = random_chain(seed, n, convention)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, n)
        kin = chain_kinematics(robot, list(q), math.sin, math.cos)
        T = np.eye(4)
        for i, l in enumerate(robot.links):
            theta, d = l.theta + (q[i] if l.joint == "revolute" else 0.0), l.d + (q[i] if l.joint == "prismatic" else 0)
            z_before = T[:3, 2].copy()
            if convention == "standard":
                T = T @ _rz(theta) @ _t(0, 0, d) @ _t(l.a, 0, 0) @ _rx(l.alpha)
            else:
                T = T @ _rx(l.alpha) @ _t(l.a, 0, 0) @ _rz(theta) @ _t(0, 0, d)
            assert np.allclose(np.array(kin.R[i], float), T[:3, :3], atol=1e-12)
            assert np.allclose(np.array(kin.origin_frames[i], float), T[:3, 3], atol=1e-12)
            axis = z_before if convention == "standard" else T[:3, 2]
            assert np.allclose(np.array(kin.axes[i], float), axis, atol=1e-12)


def test_rpy_is_rz_ry_rx(rng):
    for _ in range(20):
        r, p, y = rng.uniform(-np.pi, np.pi, 3)
        Rx = expm(r * np.array([[0, 0, 0], [0, 0, -1], [0, 1, 0.0]]))
        Ry = expm(p * np.array([[0, 0, 1], [0, 0, 0], [-1, 0, 0.0]]))
        Rz = expm(y * np.array([[0, -1, 0], [1, 0, 0], [0, 0, 0.0]]))
        assert np.allclose(np.array(rpy_matrix(r, p, y)), Rz @ Ry @ Rx, atol=1e-14)
    assert rpy_matrix(0.0, 1.57079632679, 0.0, tol=1e-9) == [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]


def test_axis_rotation_is_the_exponential_of_the_axis(rng):
    for _ in range(20):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        t = rng.uniform(-np.pi, np.pi)
        K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
        assert np.allclose(np.array(axis_rotation(u, math.cos(t), math.sin(t)), float), expm(t * K), atol=1e-14)
    # a coordinate axis costs nothing: the entries are the cosine and sine themselves, exact zeros and ones
    import sympy as sp
    c, s = sp.symbols("c s")
    assert axis_rotation((0.0, -1.0, 0.0), c, s) == [[c, 0, -s], [0, 1.0, 0], [s, 0, c]]

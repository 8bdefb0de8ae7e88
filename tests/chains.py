"""Random serial chains for tests: random DH rows (both conventions, revolute and prismatic joints),
masses, COMs and physically valid inertia tensors (a random box, rotated)."""

from __future__ import annotations

import numpy as np

from armgen.derive.mechanics.robot import robot_from_dict


def random_inertia(rng, mass):
    """The six entries [ixx, iyy, izz, ixy, ixz, iyz] of a box of ``mass`` kg, randomly rotated."""
    a, b, c = rng.uniform(0.02, 0.4, 3)
    principal = mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I = Q @ np.diag(principal) @ Q.T
    return [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]


def random_chain_dict(seed: int, n: int, convention: str) -> dict:
    """A robot file (as a dict) for a random ``n``-joint chain."""
    rng = np.random.default_rng(seed)
    special = [0.0, np.pi / 2, -np.pi / 2, np.pi]
    links = []
    for i in range(n):
        joint = "prismatic" if rng.uniform() < 0.3 else "revolute"
        alpha = float(special[rng.integers(4)] if rng.uniform() < 0.4 else rng.uniform(-np.pi, np.pi))
        mass = float(rng.uniform(0.3, 5.0))
        links.append({
            "joint": joint,
            "dh": {"a": float(rng.uniform(-0.5, 0.5)), "alpha": alpha,
                   "d": float(rng.uniform(-0.3, 0.3)), "theta": float(rng.uniform(-np.pi, np.pi))},
            "mass": mass,
            "com": [float(x) for x in rng.uniform(-0.2, 0.2, 3)],
            "inertia": [float(x) for x in random_inertia(rng, mass)],
            "motor_inertia": float(rng.uniform(0, 0.2)) if rng.uniform() < 0.5 else 0.0,
            "friction": {"viscous": float(rng.uniform(0, 2)), "coulomb": float(rng.uniform(0, 3)),
                         "smoothing": 0.05},
        })
    gdir = rng.normal(size=3)
    return {"name": f"random_{convention}_{n}_{seed}", "convention": convention,
            "gravity": [float(x) for x in 9.81 * gdir / np.linalg.norm(gdir)], "links": links}


def random_chain(seed: int, n: int, convention: str):
    """A validated random ``Robot``."""
    return robot_from_dict(random_chain_dict(seed, n, convention), source=f"<random chain {seed}>")

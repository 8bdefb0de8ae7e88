"""Random URDF chains written for tests, and small URDF snippets.

A random chain has 3–7 movable joints (revolute, continuous, prismatic) at random origins (xyz and rpy, some rpy
multiples of π/2), with axes in any direction (coordinate axes of either sign, or general unnormalised directions),
fixed joints between movable ones whose links carry their own inertias, inertial origins with rpy, a rigid tool fixed
beyond the last joint and random <dynamics damping friction>.
"""

from __future__ import annotations

import numpy as np

from chains import random_inertia


def _vec(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def link_xml(name: str, mass: float | None, rng=None, *, com=None, rpy=None, inertia=None) -> str:
    """A <link>; ``mass`` None: no <inertial> (a kinematics-only link)."""
    if mass is None:
        return f'  <link name="{name}"/>\n'
    com = com if com is not None else rng.uniform(-0.15, 0.15, 3)
    rpy = rpy if rpy is not None else rng.uniform(-np.pi, np.pi, 3)
    ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in (inertia if inertia is not None else random_inertia(rng, mass)))
    return (f'  <link name="{name}">\n    <inertial>\n      <origin xyz="{_vec(com)}" rpy="{_vec(rpy)}"/>\n'
            f'      <mass value="{float(mass)!r}"/>\n'
            f'      <inertia ixx="{ixx!r}" ixy="{ixy!r}" ixz="{ixz!r}" iyy="{iyy!r}" iyz="{iyz!r}" izz="{izz!r}"/>\n'
            f'    </inertial>\n  </link>\n')


def joint_xml(name: str, jtype: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None,
              extra: str = "") -> str:
    """A <joint>."""
    ax = f'    <axis xyz="{_vec(axis)}"/>\n' if axis is not None else ""
    return (f'  <joint name="{name}" type="{jtype}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n{ax}{extra}  </joint>\n')


def robot_xml(name: str, body: str) -> str:
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n{body}</robot>\n'


def _axis(rng):
    if rng.uniform() < 0.5:
        a = np.zeros(3)
        a[rng.integers(3)] = rng.choice([-1.0, 1.0])
        return a
    return rng.normal(size=3) * rng.uniform(0.5, 3.0)   # general and unnormalised


def _rpy(rng):
    if rng.uniform() < 0.3:
        return rng.integers(-2, 3, 3) * (np.pi / 2)
    return rng.uniform(-np.pi, np.pi, 3)


def random_urdf(seed: int, n: int) -> str:
    """The URDF text of a random chain of ``n`` movable joints (robot name ``urdf_chain_<seed>``)."""
    rng = np.random.default_rng(seed)
    body = link_xml("base", 2.0, rng)
    parent = "base"
    kinds = ["revolute", "continuous", "prismatic"]
    for i in range(1, n + 1):
        if rng.uniform() < 0.4:  # a fixed joint before this one, its link with its own inertia
            mid = f"spacer{i}"
            body += link_xml(mid, float(rng.uniform(0.1, 1.0)), rng)
            body += joint_xml(f"fix{i}", "fixed", parent, mid, rng.uniform(-0.3, 0.3, 3), _rpy(rng), axis=(0, 0, 0))
            parent = mid
        kind = kinds[rng.integers(3)] if i > 1 else "revolute"
        child = f"link{i}"
        body += link_xml(child, float(rng.uniform(0.3, 4.0)), rng)
        limit = '    <limit effort="50" lower="-2" upper="2" velocity="3"/>\n' if kind != "continuous" else ""
        dyn = f'    <dynamics damping="{rng.uniform(0, 1.5)!r}" friction="{rng.uniform(0, 2)!r}"/>\n'
        body += joint_xml(f"joint{i}", kind, parent, child, rng.uniform(-0.4, 0.4, 3), _rpy(rng), _axis(rng),
                          extra=limit + dyn)
        parent = child
    body += link_xml("tool", 0.4, rng)
    body += joint_xml("tool_joint", "fixed", parent, "tool", rng.uniform(-0.1, 0.1, 3), _rpy(rng))
    return robot_xml(f"urdf_chain_{seed}", body)


def write(tmp_path, name: str, text: str):
    """Write ``text`` to ``tmp_path/name`` and return the path."""
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p

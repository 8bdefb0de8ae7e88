"""Excitation motions for identification (``armgen.excite`` and ``armgen excite``), written as a study file.

The motion (:mod:`armgen.derive.identification.excitation`) is a sinusoid sum, so the study is complete as it is:
plant = model = the robot, scheme ``uncompensated`` (computed torque with the model), ``[trajectory]`` the Fourier
series, ``[initial]`` on the motion (q(0) = q_d(0), dq(0) = dq_d(0)), one period simulated. ``armgen simulate
--study excitation.toml --scheme uncompensated`` then logs the motion and its torques for ``armgen identify``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armgen.derive.errors import InputError, shown
from armgen.derive.identification.excitation import (DEFAULT_HARMONICS, DEFAULT_MARGIN, DEFAULT_PERIOD, Excitation,
                                                     excitation_limits, optimise)

HEADER = "Written by armgen excite"


@dataclass
class ExcitationResult:
    """What ``armgen.excite`` found: the ``motion`` (:class:`Excitation`: ``condition``, ``random``, ``values(t)``),
    the study file's parsed TOML ``study`` and the ``files`` written."""

    robot: object
    motion: Excitation
    study: dict
    files: list = field(default_factory=list)

    def summary(self) -> str:
        m = self.motion
        return (f"excitation of {self.robot.name}: period {m.period:g} s, {m.a.shape[1]} harmonics per joint; "
                f"condition number of the column-scaled base regressor {m.condition:.4g} (median of 10 random-phase "
                f"Fourier motions with the same limits: {m.random:.4g}, {m.random / m.condition:.2f}x larger)")


def _robot_ref(robot, out: Path | None) -> str:
    from armgen.derive.mechanics.locate import shipped_robot_path
    src = Path(robot.source)
    try:
        if src.resolve() == shipped_robot_path(robot.name).resolve():
            return robot.name
    except OSError:
        pass
    return str(src.resolve())


def excite(robot, *, out: str | Path | None = None, period: float = DEFAULT_PERIOD,
           harmonics: int = DEFAULT_HARMONICS, max_acceleration=None, max_velocity=None,
           margin: float = DEFAULT_MARGIN, friction: bool = True, seed: int = 0) -> ExcitationResult:
    """An excitation motion for ``robot``: per joint a Fourier series of ``harmonics`` harmonics of 1/``period`` Hz,
    inside the robot's position and velocity limits and its acceleration limit (or ``max_acceleration``, rad/s²;
    ``max_velocity`` likewise where the robot has none), each shrunk by ``margin`` (a fraction), optimised for the
    condition number of the column-scaled base regressor (friction columns included unless ``friction=False``).
    With ``out`` (a ``.toml`` path) writes it as a complete study file (plant = model = the robot, scheme
    uncompensated, ``[initial]`` on the motion); a file there that armgen excite did not write is not replaced."""
    from armgen.derive.identification.base import base_parameters
    from armgen.derive.identification.regressor import regressor
    from armgen.runtime.api.identifying import _as_robot, _check_out
    core = _as_robot(robot)
    if out is not None:
        out = _check_out(out, HEADER, suffixes=())
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise InputError(f"must be an integer (got {shown(seed)})", field="seed")
    limits = excitation_limits(core, max_acceleration, max_velocity, margin)
    reg = regressor(core, bool(friction))
    motion = optimise(reg, base_parameters(reg), limits, period, harmonics, seed)
    study = study_data(core, motion, _robot_ref(core, out))
    result = ExcitationResult(core, motion, study)
    if out is not None:
        from armgen.derive.study import load_study
        from armgen.runtime.results import write_text
        from armgen.runtime.sweep.study_writer import to_toml
        text = to_toml(study, f"{HEADER} for {core.name}: condition number {motion.condition:.4g} "
                              f"(random-phase median {motion.random:.4g})")
        out.parent.mkdir(parents=True, exist_ok=True)
        write_text(out, text)
        load_study(out)          # what was written is a study armgen takes
        result.files = [out]
    return result


def study_data(robot, motion: Excitation, ref: str) -> dict:
    """The study file's parsed TOML for ``motion`` on ``robot`` (named ``ref`` in the file)."""
    n, K = motion.a.shape
    w = [2 * math.pi * (k + 1) / motion.period for k in range(K)]
    joints = []
    for j in range(n):
        terms = []
        for k in range(K):
            terms.append({"amplitude": float(motion.a[j, k]), "omega": w[k], "kind": "sin"})
            terms.append({"amplitude": float(motion.b[j, k]), "omega": w[k], "kind": "cos"})
        joints.append(terms)
    q0, dq0, _ = motion.values(np.array([0.0]))
    return {"name": f"{robot.name}_excitation",
            "description": f"identification excitation of {robot.name} (armgen excite)",
            "plant": ref, "model": ref, "schemes": ["uncompensated"],
            "trajectory": {"period": motion.period, "offset": [float(x) for x in motion.centre], "joints": joints},
            "gains": {"Kp": 100.0, "Kv": 20.0},
            # no scheme here adapts: the smallest fuzzy system (3 rules) keeps the study valid for any joint count
            "fuzzy": {"inputs": ["dq1"], "centres": [-0.5, 0.0, 0.5], "sigma": 0.2124},
            "initial": {"q0": [float(x) for x in q0[0]], "dq0": [float(x) for x in dq0[0]]},
            "simulation": {"periods": 1, "dt": 0.001}}

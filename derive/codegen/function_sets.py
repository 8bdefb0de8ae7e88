"""What goes into one generated folder: a robot's dynamics functions, or a study's closed loops,
controllers and both robots' dynamics (``armgen generate``), written by :mod:`armgen.derive.codegen.folder`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import os
from typing import Mapping, Sequence

import casadi as ca

from armgen.derive.codegen.folder import GeneratedFolder, generate

@dataclass
class FunctionSet:
    """What one generated folder holds: functions, ``p`` layouts, metadata, input files."""

    name: str
    functions: list[ca.Function]
    p_layouts: dict[str, dict]
    metadata: dict
    inputs: dict[str, Path]
    description: str


def robot_function_set(robot_functions) -> FunctionSet:
    """The twelve dynamics functions of a robot (:class:`armgen.derive.mechanics.dynamics.RobotFunctions`)."""
    rob = robot_functions.robot
    kind = "from URDF" if rob.is_urdf else f"{rob.convention} DH"
    return FunctionSet(
        rob.name, list(robot_functions.functions.values()),
        {rob.name: {"names": robot_functions.params.names, "values": robot_functions.params.values}},
        {"robots": {rob.name: robot_metadata(rob)}},
        input_files(rob, "robot"),
        f"Dynamics of the robot `{rob.name}` ({rob.n} joints, {kind}): D(q), C(q, dq), G(q), "
        "F(dq), inverse dynamics tau = D ddq + C dq + G + F and forward dynamics ddq = D^-1 (tau - C dq - G - F); "
        "the `_p` variants take the parameter vector p as last input. Units: rad, rad/s, rad/s^2, N m "
        "(m, m/s, N for prismatic joints).")


def robot_metadata(robot) -> dict:
    """What the manifest says about a robot: joints and convention; for a URDF robot also, per joint (``link<i>`` of
    the ``p`` layout), the URDF joint and the links lumped into the body it moves."""
    meta = {"joints": robot.n, "convention": robot.convention}
    if robot.is_urdf:
        meta["bodies"] = [{"joint": l.frame.name, "links": list(l.frame.links)} for l in robot.links]
    return meta


def input_files(robot, label: str) -> dict[str, Path]:
    """The files a robot was read from, keyed ``<label>:<file name>`` (a URDF's as ``<label>-urdf:<file name>``)."""
    out = {}
    for f in robot.files:
        key = f"{label}-urdf" if f == robot.urdf and f != robot.source else label
        out[f"{key}:{Path(f).name}"] = Path(f)
    return out


def study_function_set(study, schemes: Sequence[str] | None = None, kernels=None) -> FunctionSet:
    """Everything generated for a study (:class:`armgen.derive.study.Study`), in one library:

    - the plant's and the model's twelve dynamics functions (``<robot>_mass`` … ``<robot>_fdyn_p``);
    - with ``kernels``, the robots' kernels that the loops and controllers call
      (:mod:`armgen.derive.mechanics.kernels`, named ``<robot>_<digest>_mass_p`` … by the compiled library);
    - per scheme, the closed loop (state ``x = [Θ̂; q; dq]``, time t in s):
      ``<study>_<scheme>_rhs(t, x, p)`` → dx/dt, its ``jacobian()`` ``jac_<study>_<scheme>_rhs`` (which
      ``casadi.external`` hands to CVODES; with the Newton formulation it drops the dense Θ̂ ↔ (q, dq)
      coupling, docs/conventions.md §6), ``<study>_<scheme>_jac(t, x, p)`` → the Newton matrix ∂(dx/dt)/∂x and
      ``<study>_<scheme>_out(t, x, p)`` → (tau, q_d, dq_d, u);
    - per controller, ``<study>_<controller>_ctrl(q, dq, q_d, dq_d, ddq_d, theta, pc)`` → (tau, dtheta).

    Everything stays MX (the 625-rule fuzzy basis is a few matrix operations, not SX-expanded).

    ``kernels``: None builds the loops on the robots' in-memory kernels, so that CasADi writes the robots'
    dynamics into each loop's C again; else a provider of compiled kernels
    (:class:`armgen.runtime.kernel_library.KernelProvider`: called with a robot it returns its
    :class:`~armgen.derive.mechanics.kernels.Kernels` of ``casadi.external`` functions, and ``definitions()`` lists
    the in-memory Functions that define them): the loops' C then only declares the kernels ``extern`` and the
    folder defines them once, each a function of its own.
    """
    from armgen.derive.control.closed_loop import build_closed_loop, robot_functions
    from armgen.derive.mechanics.kernels import robot_kernels
    from armgen.derive.control.controllers import (controller_function, controller_layout, controller_of,
                                                   controller_values)

    schemes = list(study.schemes if schemes is None else schemes)
    plant, model = robot_functions(study.plant), robot_functions(study.model)
    functions: list[ca.Function] = []
    layouts: dict[str, dict] = {}
    meta: dict = {"study": study.name, "schemes": schemes, "closed_loops": {}, "controllers": {},
                  "robots": {"plant": study.plant.name, "model": study.model.name}}
    for role, rob in (("plant", study.plant), ("model", study.model)):
        if rob.is_urdf:
            meta.setdefault("urdf_bodies", {})[role] = robot_metadata(rob)["bodies"]
    # a study may use one robot as plant and model (study.py refuses two different robots of one name)
    for rf in (plant,) if study.plant.name == study.model.name else (plant, model):
        functions += list(rf.functions.values())
        layouts[rf.robot.name] = {"names": rf.params.names, "values": rf.params.values}
    provider = robot_kernels if kernels is None else kernels
    loops = [build_closed_loop(study, scheme, kernels=provider) for scheme in schemes]
    model_kernels = provider(study.model)
    if kernels is not None:
        defined = kernels.definitions()
        functions += defined
        meta["kernels"] = [f.name() for f in defined]
    for scheme, cl in zip(schemes, loops):
        rhs_and_jac = cl.functions()[:2]
        functions += cl.functions()
        layouts[cl.name] = {"names": cl.p_names, "values": [float(v) for v in cl.p_value],
                            "computed": cl.layout.computed_names()}
        meta["closed_loops"][cl.name] = {
            "scheme": scheme, "controller": cl.controller, "formulation": cl.formulation,
            "joints": cl.n, "rules": cl.n_theta, "state": ["theta"] * bool(cl.n_theta) + ["q", "dq"],
            "x0": [float(v) for v in cl.x0], "p_layout": cl.name,
            "functions": {"rhs": cl.rhs.name(), "rhs_jacobian": rhs_and_jac[1].name(), "jac": cl.jac.name(),
                          "out": cl.out.name()}}
    clay = controller_layout(study, model)
    cvals = [float(v) for v in controller_values(study, model, clay)]
    for controller in dict.fromkeys(controller_of(s) for s in schemes):
        f = controller_function(study, model, controller, kernels=model_kernels)
        functions.append(f)
        meta["controllers"][f.name()] = {"controller": controller, "p_layout": f"{study.name}_ctrl"}
    layouts[f"{study.name}_ctrl"] = {"names": clay.names(), "values": cvals, "computed": clay.computed_names()}
    meta["motions"] = {role: motion_metadata(m) for role, m in (("trajectory", study.trajectory),
                                                                 ("disturbance", study.disturbance))}
    inputs = study_inputs(study)
    desc = (f"Study `{study.name}`: plant `{study.plant.name}`, model `{study.model.name}`, schemes "
            f"{', '.join(schemes)}. Closed loops `{study.name}_<scheme>_rhs(t, x, p)` (x = [theta; q; dq], "
            "t in s) with their Jacobians for CVODES, Newton matrices `_jac`, outputs `_out` (tau in N m, "
            "q_d, dq_d, u) and the controllers `_ctrl`; the robots' dynamics functions.")
    return FunctionSet(study.name, functions, layouts, meta, inputs, desc)


def motion_metadata(motion) -> dict:
    """What a generated folder states of a motion: its kind, the sha256 of its data, and for a table its segments
    and the block p holds (``windowed``: p holds its first window; the block of a later time is
    :meth:`armgen.derive.motions.Motion.window`)."""
    out = {"kind": type(motion).__name__, "sha256": motion.fingerprint, "data": int(motion.data.size)}
    if hasattr(motion, "segments"):
        out.update(segments=motion.segments, capacity=motion.capacity, windowed=motion.windowed,
                   end=motion.end, source=motion.source)
    return out


def study_inputs(study) -> dict[str, Path]:
    """The input files of a study, labelled for a manifest (``study:paper.toml``, ``plant:…``, ``model:…``, a
    wrapped URDF as ``plant-urdf:…``; relative labels, no absolute paths): the ones that are files (a study built
    in memory has none)."""
    inputs = {f"study:{Path(study.source).name}": Path(study.source)} if Path(study.source).is_file() else {}
    inputs.update(input_files(study.plant, "plant"))
    inputs.update(input_files(study.model, "model"))
    for role, motion in (("trajectory", study.trajectory), ("disturbance", study.disturbance)):
        for part in getattr(motion, "parts", (motion,)):
            path = getattr(part, "path", "")
            if path and Path(path).is_file():
                inputs[f"{role}:{Path(path).name}"] = Path(path)
    return inputs


def generate_set(out: str | os.PathLike, fs: FunctionSet, *, command: str = "",
                 options: Mapping | None = None, force: bool = False) -> GeneratedFolder:
    """:func:`generate` for a :class:`FunctionSet`."""
    return generate(out, fs.functions, name=fs.name, inputs=fs.inputs, p_layouts=fs.p_layouts,
                    description=fs.description, command=command, options=options, metadata=fs.metadata,
                    force=force)

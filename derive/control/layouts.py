"""The closed loops' state and parameter vectors by name (no CasADi, no SymPy: a cached loop reads them without
deriving anything)."""

from __future__ import annotations

import numpy as np

from armgen.derive.codegen.layout import Layout


def state_layout(n: int, n_theta: int) -> Layout:
    """The continuous closed loop's state x = [Θ̂; q; dq] by name: ``theta`` (one weight per rule, none for a law
    that does not adapt), ``q`` (rad), ``dq`` (rad/s)."""
    lay = Layout()
    for name, size in (("theta", n_theta), ("q", n), ("dq", n)):
        lay.add(name, size)
    return lay


#: the blocks of a loop's ``p`` that hold the data of the desired motion and of the disturbance
#: (:attr:`armgen.derive.motions.Motion.data`), last in the layout and only for motions that have data
MOTION_BLOCKS = ("trajectory.data", "disturbance.data")


def study_motions(study) -> dict[str, object]:
    """The motion whose data each of :data:`MOTION_BLOCKS` holds: the study's trajectory, its disturbance."""
    return dict(zip(MOTION_BLOCKS, (study.trajectory, study.disturbance)))


def motion_mask(layout: Layout) -> np.ndarray:
    """Which entries of a loop's ``p`` are motion data (:data:`MOTION_BLOCKS`)."""
    mask = np.zeros(layout.size, dtype=bool)
    for b, _ in layout.blocks:
        if b in MOTION_BLOCKS:
            mask[layout.slice(b)] = True
    return mask


def parameter_parts(layout: Layout) -> dict[str, slice]:
    """The parts of a loop's ``p`` (:func:`armgen.derive.control.closed_loop.parameter_layout`) by name: ``plant``
    (the plant's link parameters), ``controller`` (the controller's ``pc``,
    :func:`armgen.derive.control.controllers.controller_layout`), ``disturbance_scale``, and ``trajectory`` and
    ``disturbance``: the motions' data (:data:`MOTION_BLOCKS`; empty slices for motions without)."""
    names = [b for b, _ in layout.blocks]
    plant = [b for b in names if b.startswith("plant.")]
    controller = [b for b in names if not b.startswith("plant.") and b != "disturbance_scale"
                  and b not in MOTION_BLOCKS]
    end = layout.size
    motion = {key: layout.slice(block) if block in names else slice(end, end)
              for key, block in zip(("trajectory", "disturbance"), MOTION_BLOCKS)}
    return {"plant": layout.span(plant), "controller": layout.span(controller),
            "disturbance_scale": layout.slice("disturbance_scale"), **motion}

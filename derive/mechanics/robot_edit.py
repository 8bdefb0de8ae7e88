"""Changing a validated robot's link parameters by name, re-validated exactly as a robot file would be.

The names are those of the parameter vector ``p`` of the ``_p`` functions and of sweep axes
(:data:`armgen.derive.mechanics.lagrange.PARAM_FIELDS`): ``link<i>.<field>`` with i counted from 1 and field one of
``a, d, mass, com.x, com.y, com.z, inertia.ixx, inertia.iyy, inertia.izz, inertia.ixy, inertia.ixz, inertia.iyz,
motor_inertia, viscous, coulomb, smoothing``; values are absolute, in the robot file's units (m, kg, kg m^2,
N m s/rad, N m, rad/s). The changed robot goes through :func:`armgen.derive.mechanics.robot.robot_from_dict`, so a bad
value gets the same :class:`InputError` (file, link, field) as in a file.
"""

from __future__ import annotations

import re
from typing import Mapping

from armgen.derive.errors import InputError, shown
from armgen.derive.mechanics.lagrange import PARAM_FIELDS
from armgen.derive.mechanics.robot import Robot, robot_from_dict

_NAME = re.compile(r"link(\d+)\.(.+)")
_INERTIA = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


def robot_to_dict(robot: Robot) -> dict:
    """The robot as the parsed TOML of a robot file that describes it (``robot_from_dict`` gives it back)."""
    links = []
    for l in robot.links:
        links.append({"joint": l.joint, "dh": {"a": l.a, "alpha": l.alpha, "d": l.d, "theta": l.theta},
                      "mass": l.mass, "com": list(l.com), "inertia": list(l.inertia),
                      "friction": {"viscous": l.viscous, "coulomb": l.coulomb, "smoothing": l.smoothing},
                      "motor_inertia": l.motor_inertia})
    return {"name": robot.name, "convention": robot.convention, "gravity": list(robot.gravity), "links": links}


def _place(data: dict, name: str, value, what: str) -> None:
    """Write ``value`` at the link parameter ``name`` of the parsed robot file ``data``."""
    m = _NAME.fullmatch(name)
    if not m or m.group(2) not in PARAM_FIELDS:
        raise InputError(f"unknown robot parameter {shown(name)}: use link<i>.<field> with field one of "
                         f"{', '.join(PARAM_FIELDS)}", field=what)
    i, fld = int(m.group(1)), m.group(2)
    links = data["links"]
    if not 1 <= i <= len(links):
        raise InputError(f"unknown robot parameter {shown(name)}: links are numbered 1..{len(links)}", field=what)
    link = links[i - 1]
    if fld in ("a", "d"):
        link["dh"][fld] = value
    elif fld.startswith("com."):
        link["com"]["xyz".index(fld[-1])] = value
    elif fld.startswith("inertia."):
        link["inertia"][_INERTIA.index(fld.split(".")[1])] = value
    elif fld in ("viscous", "coulomb", "smoothing"):
        link["friction"][fld] = value
    else:  # mass, motor_inertia
        link[fld] = value


def robot_with_values(robot: Robot, values: Mapping[str, object], *, prefix: str = "") -> Robot:
    """``robot`` with the link parameters ``values`` (name → absolute value) replaced, re-validated.

    ``prefix`` (e.g. ``"plant."``) is how the caller names these parameters in its error messages. Raises
    :class:`InputError` naming the parameter for an unknown name and the file's field for a bad value.
    """
    data = robot_to_dict(robot)
    for name, value in values.items():
        _place(data, name, value, f"{prefix}{name}")
    try:
        return robot_from_dict(data, source=robot.source)
    except InputError as exc:  # name the parameter as the caller did: plant.link2.mass, not link 2's 'mass'
        link = (exc.where or "").replace(" ", "")
        fld = (exc.field or "").removeprefix("dh.").removeprefix("friction.").split("[")[0]
        name = f"{prefix}{link}.{fld}" if link and fld else None
        raise InputError(exc.reason, file=exc.file, field=name) from None

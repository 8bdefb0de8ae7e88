"""armgen — symbolic derivation and code generation for robust control of robot manipulators: the Python API.

Reproduce the paper's Table 1 and one figure::

    import armgen
    study = armgen.load_study("paper")
    table = armgen.table1(study)
    print(table.format())
    table.simulations["ffc"].plot("ffc.png")

Everything the command line does is here (the CLI is a thin layer over these functions):

- :func:`load_robot` → :class:`Robot`: a robot's dynamics D(q), C(q, dq), G(q), F(dq), inverse and forward dynamics
  as functions on NumPy arrays (compiled or interpreted), and its CasADi Functions; :func:`robots` lists the
  names it takes (shipped robots and the model zoo).
- :func:`load_study` → :class:`Study`: ``study.simulate(scheme)`` → :class:`Simulation` (NumPy arrays, metrics,
  ``to_pandas()``, ``plot()``); ``study.replace({...})`` for a what-if without a TOML file.
- :func:`table1` → :class:`Table1`: every scheme, the paper's values and the reductions, ``to_json()``, ``to_pandas()``;
  :func:`compare` the figure of several runs side by side (E_p per period, |e| overlaid).
- :func:`generate` (C of a robot's dynamics or a study's closed loops), :func:`export` → :class:`ExportOutcome`
  (C99 of one controller for a board, verified in the sampled loop first), :func:`check` (a robot, study or
  generated folder), :func:`sweep` → :class:`SweepReport` (a design or Monte Carlo sweep on Dask).
- :func:`identify` → :class:`Identification`: a robot's base and physically consistent parameters from a log of
  joint positions and torques, written as a robot file armgen takes; :func:`excite` → :class:`ExcitationResult`: the
  excitation motion for it, written as a study file.

Conventions (docs/conventions.md §2): q, dq, ddq joint positions (rad), velocities (rad/s), accelerations (rad/s²); q_d, dq_d,
ddq_d the desired trajectory; e = q_d − q; x = [e; de]; torques in N m; time in s. Bad input raises
:class:`InputError` naming the argument or the file's field; notices ("cached", "rebuilt") go to
``logging.getLogger("armgen")``.

``SCHEMES`` and ``CONTROLLERS`` map each scheme and controller name to its record (a scheme's controller, plant
and title; a controller's parts: ``hinf``, ``fuzzy``, ``adaptive``, ``summary``).

Importing armgen is cheap: CasADi, SymPy, SciPy, matplotlib and Dask are imported when first used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from armgen.derive import __version__
from armgen.derive.errors import ArmgenError, BuildError, InputError, IntegrationError

__all__ = [
    "__version__",
    # loading
    "load_robot", "load_study", "Robot", "Study", "robots",
    # running
    "Simulation", "Metrics", "table1", "Table1", "compare",
    # generating, exporting, checking, sweeping
    "generate", "export", "ExportOutcome", "check", "sweep", "SweepReport",
    # identifying
    "identify", "Identification", "excite", "ExcitationResult",
    # names and defaults
    "SCHEMES", "CONTROLLERS", "PRECISIONS", "PLANT_INTEGRATORS", "DEFAULT_SAMPLE_TIME",
    # errors
    "ArmgenError", "InputError", "IntegrationError", "BuildError",
]

# public name -> module that defines it (imported on first use, PEP 562)
_LAZY = {
    "load_robot": "armgen.runtime.api.robot_model", "Robot": "armgen.runtime.api.robot_model",
    "robots": "armgen.runtime.api.robot_model",
    "load_study": "armgen.runtime.api.study_model", "Study": "armgen.runtime.api.study_model",
    "Simulation": "armgen.runtime.api.simulation", "Metrics": "armgen.runtime.metrics",
    "compare": "armgen.runtime.api.simulation",
    "table1": "armgen.runtime.api.table1", "Table1": "armgen.runtime.api.table1",
    "generate": "armgen.runtime.api.generation", "check": "armgen.runtime.api.checking",
    "sweep": "armgen.runtime.api.sweeping", "SweepReport": "armgen.runtime.api.sweeping",
    "SCHEMES": "armgen.derive.control.registry", "CONTROLLERS": "armgen.derive.control.registry",
    "PRECISIONS": "armgen.derive.study", "PLANT_INTEGRATORS": "armgen.derive.study",
    "DEFAULT_SAMPLE_TIME": "armgen.derive.study",
    "excite": "armgen.runtime.api.exciting", "ExcitationResult": "armgen.runtime.api.exciting",
    "identify": "armgen.runtime.api.identifying", "Identification": "armgen.runtime.api.identifying",
    "export": "armgen.runtime.api.exporting", "ExportOutcome": "armgen.runtime.sampled.verify_export",
}

# The shipped robot files are the data package ``armgen.robots``; the first import of a subpackage sets it as an
# attribute of its parent, which would hide the function ``robots``. Imported here (its __init__ is empty), it is
# in sys.modules and later imports (importlib.resources) leave ``armgen.robots`` the function.
importlib.import_module("armgen.robots")
globals().pop("robots", None)


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'armgen' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public names only (``__all__``): not the helpers of this module (``importlib``, ``TYPE_CHECKING``)."""
    return sorted(__all__)


if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from armgen.derive.study import CONTROLLERS, DEFAULT_SAMPLE_TIME, PLANT_INTEGRATORS, PRECISIONS, SCHEMES
    from armgen.runtime.api.checking import check
    from armgen.runtime.api.exporting import export
    from armgen.runtime.api.generation import generate
    from armgen.runtime.metrics import Metrics
    from armgen.runtime.api.robot_model import Robot, load_robot, robots
    from armgen.runtime.api.simulation import Simulation, compare
    from armgen.runtime.api.study_model import Study, load_study
    from armgen.runtime.api.sweeping import SweepReport, sweep
    from armgen.runtime.api.table1 import Table1, table1
    from armgen.runtime.sampled.verify_export import ExportOutcome

"""A robot's dynamics as functions on NumPy arrays: the object ``armgen.load_robot`` returns.

Units: q in rad (m for prismatic joints), dq in rad/s, ddq in rad/s², τ in N m (N); D in kg m², C dq, G, F in N m.
The plant model is D(q) ddq + C(q, dq) dq + G(q) + F(dq) = τ (docs/conventions.md §3); ``fdyn`` includes friction and no
disturbance. The functions are the twelve CasADi Functions of :mod:`armgen.derive.mechanics.dynamics`, evaluated either
interpreted (CasADi's virtual machine) or compiled (generated C built once in armgen's cache).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from armgen.derive.errors import InputError, shown

if TYPE_CHECKING:  # pragma: no cover
    import casadi

    from armgen.derive.mechanics.dynamics import RobotFunctions
    from armgen.derive.mechanics.robot import Robot as RobotSpec


def joint_array(value, n: int, name: str) -> np.ndarray:
    """``value`` as a float array of shape (n,) or (N, n) with N ≥ 1, else an :class:`InputError` naming ``name``:
    real numbers only (ints, floats, NumPy integer and float arrays; no bools, complex numbers or strings), each
    finite once a float (an int such as 10**400 is not)."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):    # ragged nested lists
        raw = None
    what = f"real numbers, an array of shape ({n},) or (N, {n})"
    if raw is None or raw.dtype.kind not in "iufO" or (raw.dtype.kind == "O" and not all(
            isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
            for v in raw.flat)):
        kind = "complex numbers" if raw is not None and (raw.dtype.kind == "c" or any(
            isinstance(v, complex) for v in raw.flat)) else shown(value)
        raise InputError(f"must be {what} (got {kind})", field=name)
    try:
        x = raw.astype(float)
    except (OverflowError, TypeError, ValueError):   # an int beyond the float range
        x = None
    if x is None:
        raise InputError(f"must be numbers within the float range (got {shown(value)})", field=name)
    if not np.all(np.isfinite(x)):
        raise InputError(f"must be finite numbers (got {shown(value)})", field=name)
    if x.ndim not in (1, 2) or x.shape[-1] != n or x.size == 0:
        raise InputError(f"must have shape ({n},) or (N, {n}) with N ≥ 1, for the robot's {n} joints (got "
                         f"{x.shape})", field=name)
    return x


class Robot:
    """A validated robot and its dynamics (``armgen.load_robot``).

    Attributes:
        name: the robot's name (prefix of its C functions).
        n: number of joints.
        spec: the validated description (links, gravity, friction; :class:`armgen.derive.mechanics.robot.Robot`).
        compiled: whether the dynamics are evaluated by compiled C (else CasADi's interpreter).
    """

    def __init__(self, spec: "RobotSpec", *, compiled: bool = False):
        self.spec = spec
        self.compiled = bool(compiled)
        self._functions: RobotFunctions | None = None
        self._evaluators: dict[str, casadi.Function] | None = None

    # ------------------------------------------------------------------------------------------ describing
    @property
    def name(self) -> str:
        """The robot's name."""
        return self.spec.name

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.spec.n

    @property
    def warnings(self) -> tuple[str, ...]:
        """Doubts about physical plausibility found while loading (errors under ``strict=True``)."""
        return self.spec.warnings

    def describe(self) -> str:
        """A readable summary: joints (DH rows or URDF joints), masses, friction, warnings (what ``armgen check``
        prints)."""
        from armgen.derive.mechanics.robot import describe_robot
        return describe_robot(self.spec)

    def __repr__(self) -> str:
        return f"<armgen.Robot {self.name}: {self.n} joints, {'compiled' if self.compiled else 'interpreted'}>"

    # ------------------------------------------------------------------------------------------ CasADi
    @property
    def functions(self) -> dict[str, "casadi.Function"]:
        """The twelve CasADi Functions (SX, in memory) by name: ``<name>_mass(q)``, ``_coriolis(q, dq)``,
        ``_gravity(q)``, ``_friction(dq)``, ``_idyn(q, dq, ddq)``, ``_fdyn(q, dq, tau)`` and the ``_p`` variants
        taking the parameter vector ``p`` (layout: :attr:`parameters`) as last input."""
        return dict(self._robot_functions().functions)

    @property
    def parameters(self) -> dict[str, float]:
        """The ``p`` of the ``_p`` functions: name (``link<i>.<field>``) → the robot file's value, in order."""
        rf = self._robot_functions()
        return dict(zip(rf.params.names, map(float, rf.params.values)))

    def _robot_functions(self) -> "RobotFunctions":
        if self._functions is None:
            from armgen.derive.control.closed_loop import robot_functions  # SymPy derivation, once per robot and process
            self._functions = robot_functions(self.spec)
        return self._functions

    def _evaluator(self, kind: str) -> "casadi.Function":
        if self._evaluators is None:
            fns = self._robot_functions().functions
            if self.compiled:
                from armgen.runtime.compiled import load_compiled  # generated C, built once per content hash
                fns = load_compiled(list(fns.values()), self.name, verbose=False)
            self._evaluators = fns
        return self._evaluators[f"{self.name}_{kind}"]

    # ------------------------------------------------------------------------------------------ dynamics
    def _call(self, kind: str, *args) -> np.ndarray:
        f = self._evaluator(kind)
        arrays = [joint_array(a, self.n, f.name_in(k)) for k, a in enumerate(args)]
        batch = {x.shape[0] for x in arrays if x.ndim == 2}
        if len(batch) > 1 or (batch and any(x.ndim == 1 for x in arrays)):
            raise InputError("arguments must all be one state (n,) or all the same number N of states (N, n) "
                             f"(got shapes {', '.join(str(x.shape) for x in arrays)})", field=f.name_in(0))
        shape = (self.n, self.n) if kind in ("mass", "coriolis") else (self.n,)
        if not batch:
            return np.array(f(*arrays)).reshape(shape)
        return np.stack([np.array(f(*[x[i] for x in arrays])).reshape(shape) for i in range(batch.pop())])

    def mass(self, q) -> np.ndarray:
        """Mass matrix D(q) (n x n; kg m²) at q (rad); q of shape (N, n) gives (N, n, n)."""
        return self._call("mass", q)

    def coriolis(self, q, dq) -> np.ndarray:
        """Coriolis/centrifugal matrix C(q, dq) (n x n, Christoffel form: Ḋ − 2C is skew); C dq in N m."""
        return self._call("coriolis", q, dq)

    def gravity(self, q) -> np.ndarray:
        """Gravity torque G(q) (n; N m)."""
        return self._call("gravity", q)

    def friction(self, dq) -> np.ndarray:
        """Joint friction F(dq) = viscous dq + coulomb tanh(dq / smoothing) (n; N m)."""
        return self._call("friction", dq)

    def idyn(self, q, dq, ddq) -> np.ndarray:
        """Inverse dynamics τ = D ddq + C dq + G + F (n; N m)."""
        return self._call("idyn", q, dq, ddq)

    def fdyn(self, q, dq, tau) -> np.ndarray:
        """Forward dynamics ddq = D⁻¹ (τ − C dq − G − F) (n; rad/s²)."""
        return self._call("fdyn", q, dq, tau)


def load_robot(name_or_path: str | Path, *, strict: bool = False, compiled: bool = False) -> Robot:
    """Load and validate a robot: a file, or a name (a shipped robot such as ``"two_link_paper"``, or an arm of the
    model zoo such as ``"xarm7"``: :func:`robots` lists them; ``Robot.spec.found`` says which it took).

    Parameters
    ----------
    name_or_path : str or Path
        A robot TOML file (DH, or a wrapper of a URDF), a URDF file (``.urdf``), or a robot's name: looked for
        in the current folder (``<name>``, ``<name>.toml``), then among the shipped robots, then in the zoo
        (``"zoo:<name>"`` names a zoo arm).
    strict : bool
        Treat doubts about physical plausibility (triangle inequality, massless link with inertia) as errors.
    compiled : bool
        Evaluate the dynamics with compiled C (built once in armgen's cache; needs a C compiler) instead of
        CasADi's interpreter. Both give the same numbers to rounding.

    Raises
    ------
    InputError
        The file is missing or invalid; the message names the file, the link and the field.
    """
    from armgen.derive.mechanics.robot import load_robot as load_spec
    if not isinstance(name_or_path, (str, Path)):
        raise InputError(f"must be a robot file path or a shipped robot's name (got {shown(name_or_path)})",
                         field="name_or_path")
    return Robot(load_spec(name_or_path, strict=strict), compiled=compiled)


def robots() -> list:
    """Every robot that loads by name: the shipped robot files (``robots/*.toml``) and the model zoo's arms of
    example-robot-data (:mod:`armgen.derive.mechanics.zoo`).

    Returns
    -------
    list of Listed
        One record per robot, shipped ones first: ``.name``, ``.joints`` (None for a shipped wrapper whose URDF
        package is not installed), ``.source`` (the shipped file, or ``example-robot-data <version>: <path>``),
        ``.installed`` (whether it loads here), ``.kind`` (``"shipped"`` or ``"zoo"``) and ``.shadowed`` (a zoo
        arm whose name a shipped robot also has: the name loads the shipped file, ``"zoo:<name>"`` the zoo's).
    """
    from armgen.derive.mechanics.zoo import listing
    return listing()

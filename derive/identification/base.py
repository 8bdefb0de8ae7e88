"""Base parameters: the combinations of π that the joint torques determine (Gautier's numerical method).

Some columns of the regressor Y are zero for every motion (the base body's mass: its joint axis is fixed), others
linear combinations of columns before them (a body's mass moves its parent's inertia along). Stacked over random
states (q uniform in ±π, dq in ±2 rad/s, ddq in ±5 rad/s²; prismatic joints in ±0.5 m), the columns, each scaled
to unit norm, are factored W = QR in their order (base to tip, :mod:`.regressor`'s): column j is independent when
|R_jj| > 1e-8 (the part of it that no earlier column explains), dependent otherwise. With W_b the independent and
W_d the dependent columns, W_d = W_b K (K by least squares, entries below 1e-10 set to 0), so that
Y π = Y_b β with the base parameters β = π_b + K π_d, each a named parameter plus a sum of dependent ones.
:meth:`BaseParameters.full` maps β back to a full parameter set (π_b = β, π_d = 0), which gives the same torques.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from armgen.derive.identification.regressor import Regressor

RANK_TOL = 1e-8
ZERO_TOL = 1e-10
STATES = 300


@dataclass(frozen=True)
class BaseParameters:
    """The base parameters of a regressor: ``independent`` and ``dependent`` indices into π, ``K`` (β = π_b +
    K π_d) and the full parameter ``names``."""

    names: tuple[str, ...]
    independent: tuple[int, ...]
    dependent: tuple[int, ...]
    K: np.ndarray

    @property
    def rank(self) -> int:
        return len(self.independent)

    def beta(self, pi) -> np.ndarray:
        """β of a full parameter vector ``pi``."""
        pi = np.asarray(pi, float)
        return pi[list(self.independent)] + self.K @ pi[list(self.dependent)]

    def full(self, beta) -> np.ndarray:
        """A full parameter vector with base parameters ``beta`` (dependent ones 0)."""
        pi = np.zeros(len(self.names))
        pi[list(self.independent)] = beta
        return pi

    def columns(self, Y: np.ndarray) -> np.ndarray:
        """The base regressor Y_b: the independent columns of ``Y`` (Y π = Y_b β)."""
        return Y[:, list(self.independent)]

    def combination(self, k: int, digits: int = 6) -> str:
        """Base parameter ``k`` as a sum of named parameters, e.g. ``upper_arm_link.Ixx + 0.425*forearm_link.m``."""
        parts = [self.names[self.independent[k]]]
        for j, c in zip(self.dependent, self.K[k]):
            if c == 0.0:
                continue
            mag = abs(c)
            coef = "" if abs(mag - 1.0) < 10 ** -digits else f"{mag:.{digits}g}*"
            parts.append(f"{'-' if c < 0 else '+'} {coef}{self.names[j]}")
        return " ".join(parts)

    def combinations(self) -> list[str]:
        """Every base parameter as :meth:`combination`."""
        return [self.combination(k) for k in range(self.rank)]


def random_states(robot, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``count`` random (q, dq, ddq), each count x n (ranges in the module docstring)."""
    rng = np.random.default_rng(seed)
    span = np.array([0.5 if l.joint == "prismatic" else np.pi for l in robot.links])
    q = rng.uniform(-1, 1, (count, robot.n)) * span
    return q, rng.uniform(-2, 2, (count, robot.n)), rng.uniform(-5, 5, (count, robot.n))


def base_from_matrix(names, W: np.ndarray) -> BaseParameters:
    """The base parameters of the stacked regressor ``W`` (rows: samples, columns: π's names)."""
    norms = np.linalg.norm(W, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    Ws = W / scale
    import scipy.linalg   # here, not at the top: the command line builds identify's options on every command
    R = scipy.linalg.qr(Ws, mode="r")[0]
    diag = np.abs(np.diag(R)) if R.shape[0] >= R.shape[1] else np.abs(np.pad(np.diag(R), (0, R.shape[1] - R.shape[0])))
    independent = tuple(int(j) for j in np.flatnonzero((diag > RANK_TOL) & (norms > 0)))
    dependent = tuple(j for j in range(W.shape[1]) if j not in set(independent))
    Wb, Wd = W[:, list(independent)], W[:, list(dependent)]
    K = np.linalg.lstsq(Wb, Wd, rcond=None)[0] if dependent else np.zeros((len(independent), 0))
    K[np.abs(K) < ZERO_TOL] = 0.0
    return BaseParameters(tuple(names), independent, dependent, K)


def base_parameters(reg: Regressor, states: int = STATES, seed: int = 0) -> BaseParameters:
    """The base parameters of ``reg`` over ``states`` random states (see the module docstring)."""
    return _cached(reg, states, seed)


@lru_cache(maxsize=16)
def _cached(reg: Regressor, states: int, seed: int) -> BaseParameters:
    q, dq, ddq = random_states(reg.robot, states, seed)
    return base_from_matrix(reg.names, reg.stacked(q, dq, ddq))

"""The fuzzy basis ξ(z) of paper eq. 7–8 on a full rule grid (docs/conventions.md §4).

Gaussian labels μ_k(z_i) = exp(−(z_i − c_k)² / (2σ²)), product inference, centre-average defuzzifier.
On a full grid ξ is the Kronecker product of the per-input normalised memberships,
ξ = ξ¹ ⊗ ξ² ⊗ … (the first input varies slowest: this fixes the layout of Θ̂). Each input is
normalised with its largest exponent subtracted first (log-sum-exp), so inputs far outside the
centres never give 0/0.

The CasADi version works on SX and MX; with MX it stays a handful of matrix operations (no
625-line scalar expansion). ξ does not depend on the shift by the largest exponent, so its (one-sided)
derivative cancels exactly; it is a chain of ``fmax`` so that SX and MX differentiate it alike.
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np


def input_memberships(z_i, centres, sigma):
    """Normalised memberships of one scalar input over its labels (a column of len(centres))."""
    c = ca.DM(list(centres))
    a = -((z_i - c) ** 2) / (2.0 * sigma**2)
    shift = a[0]
    for k in range(1, a.numel()):
        shift = ca.fmax(shift, a[k])
    w = ca.exp(a - shift)
    return w / ca.sum1(w)


def basis_derivatives(z, centres, sigma) -> list:
    """∂ξ/∂z_i for each input i (columns of len(ξ)): ξ¹ ⊗ … ⊗ ∂ξⁱ/∂z_i ⊗ … , with
    ∂ξⁱ_k/∂z_i = ξⁱ_k (a'_k − Σ_l ξⁱ_l a'_l), a'_k = −(z_i − c_k)/σ² (exact; no AD through the product)."""
    c = ca.DM(list(centres))
    mem = [input_memberships(z[i], centres, sigma) for i in range(z.numel())]
    cols = []
    for i in range(z.numel()):
        da = -(z[i] - c) / sigma**2
        dxi = mem[i] * (da - ca.dot(mem[i], da))
        col = dxi if i == 0 else mem[0]
        for k in range(1, z.numel()):
            col = ca.kron(col, dxi if k == i else mem[k])
        cols.append(col)
    return cols


def basis(z, centres, sigma):
    """ξ(z) for a column ``z`` of inputs: the Kronecker product of per-input memberships."""
    xi = input_memberships(z[0], centres, sigma)
    for i in range(1, z.numel()):
        xi = ca.kron(xi, input_memberships(z[i], centres, sigma))
    return xi


def basis_direct(z, centres, sigma) -> np.ndarray:
    """ξ(z) by the direct formula (8) in floating point: products of memberships over every rule
    divided by their sum (reference for tests; it gives 0/0 far outside the centres)."""
    z = np.asarray(z, dtype=float)
    c = np.asarray(centres, dtype=float)
    mu = [np.exp(-((zi - c) ** 2) / (2 * sigma**2)) for zi in z]
    prods = np.array([np.prod([mu[i][k] for i, k in enumerate(idx)])
                      for idx in itertools.product(range(len(c)), repeat=len(z))])
    return prods / prods.sum()

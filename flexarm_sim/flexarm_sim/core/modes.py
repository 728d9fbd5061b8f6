# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Clamped-guided assumed modes of eqs. (8)-(10) and the mode integrals the model needs.

Eigenproblem (9), boundary conditions (10): phi(0) = phi'(0) = phi'(l) = phi'''(l) = 0.
With phi(x) = C [cosh bx - cos bx - sigma (sinh bx - sin bx)], phi'(l) = 0 gives
sigma = (sinh bl + sin bl) / (cosh bl - cos bl) and phi'''(l) = 0 the frequency
equation tan bl + tanh bl = 0 (roots 2.365020, 5.497804, 8.639380, ... -> (4k - 1) pi / 4).
Normalisation (design.md): (1/l) int_0^l phi_j phi_k dx = delta_jk, so phi is
dimensionless and a modal coordinate u_ik is a displacement in metres.

The hyperbolic part is evaluated as 1/2 (1 - sigma) e^{bx} + 1/2 (1 + sigma) e^{-bx}
with 1 - sigma from the frequency equation, which avoids the cancellation of
cosh - sigma sinh for high modes (exact to ~1e-15 for any N).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

__all__ = ["ModeSet", "frequency_roots", "mode_set"]


def _freq_fn(z: float) -> float:
    # (tan z + tanh z) cos z: same roots for z > 0, no poles.
    return math.sin(z) + math.cos(z) * math.tanh(z)


@functools.lru_cache(maxsize=64)
def _roots(n: int) -> tuple[float, ...]:
    out = []
    for k in range(1, n + 1):
        # f(k pi - pi/2) = (-1)^(k+1), f(k pi) = (-1)^k tanh(k pi): one root in between.
        out.append(brentq(_freq_fn, k * math.pi - math.pi / 2, k * math.pi, xtol=1e-15, rtol=8.9e-16))
    return tuple(out)


def frequency_roots(n: int) -> NDArray[np.float64]:
    """Return the first n roots beta_k l of tan(beta l) + tanh(beta l) = 0 (clamped-guided, eq. 10)."""
    if int(n) != n or n < 1:
        raise ValueError(f"n: must be an integer >= 1, got {n!r}")
    return np.array(_roots(int(n)))


class ModeSet:
    """N clamped-guided mode functions of one link of length l (m), eqs. (8)-(10), with cached integrals.

    Attributes (all read-only arrays):
      length : l (m); n : N.
      beta_l : roots beta_k l (-); beta : beta_k (1/m).
      tip : phi_k(l) (-), used by eq. (59) and the tip masses.
      integral : int_0^l phi_k dx (m).
      moment : int_0^l x phi_k dx (m^2).
      gram : int_0^l phi_j phi_k dx (m), = l I by the normalisation.
      psi : Psi of eq. (49), int_0^l phi''_j phi''_k dx (1/m^3), = l diag(beta^4) (orthogonality).
    """

    def __init__(self, length: float, n: int) -> None:
        if not (math.isfinite(length) and length > 0):
            raise ValueError(f"length: must be a positive finite number (m), got {length!r}")
        self.length = float(length)
        self.n = int(n)
        self.beta_l = frequency_roots(n)
        self.beta = self.beta_l / self.length
        z = self.beta_l
        # 1 - sigma = (e^-z - cos z - sin z) / (cosh z - cos z); at a root cos z + sin z =
        # cos z (1 - tanh z) = 2 cos z e^-2z / (1 + e^-2z) exactly, which is used to avoid cancellation.
        em = np.exp(-z)
        num_log = -z + np.log1p(-2.0 * np.cos(z) * em / (1.0 + em * em))
        den_log = z - math.log(2.0) + np.log1p(em * em - 2.0 * np.cos(z) * em)
        self._log_one_minus_sigma = num_log - den_log
        self.sigma = 1.0 - np.exp(self._log_one_minus_sigma)
        self._one_plus_sigma = 2.0 - np.exp(self._log_one_minus_sigma)
        self._scale = np.ones(self.n)
        # Gauss-Legendre rule on [0, l]; exact to machine precision for products of two modes.
        xg, wg = np.polynomial.legendre.leggauss(64 + 16 * self.n)
        self._xq = 0.5 * self.length * (xg + 1.0)
        self._wq = 0.5 * self.length * wg
        raw = self.phi(self._xq)
        self._scale = 1.0 / np.sqrt((self._wq @ raw**2) / self.length)  # (1/l) int phi^2 = 1
        p0 = self.phi(self._xq)
        p2 = self.phi(self._xq, 2)
        self.tip = self.phi(self.length)
        self.integral = self._wq @ p0
        self.moment = (self._wq * self._xq) @ p0
        # Symmetric by construction, symmetrised exactly: a BLAS product A^T B is not bitwise
        # symmetric on every kernel, and M(q), K, D built from these must be (eigvalsh, Cholesky).
        gram = (p0 * self._wq[:, None]).T @ p0
        psi = (p2 * self._wq[:, None]).T @ p2
        self.gram = 0.5 * (gram + gram.T)
        self.psi = 0.5 * (psi + psi.T)
        for arr in (self.beta_l, self.beta, self.sigma, self.tip, self.integral, self.moment):
            arr.setflags(write=False)
        self.gram.setflags(write=False)
        self.psi.setflags(write=False)

    def phi(self, x: ArrayLike, deriv: int = 0) -> NDArray[np.float64]:
        """Return the deriv-th x-derivative of phi_k at x (m), shape x.shape + (N,); deriv 0..4."""
        if deriv not in (0, 1, 2, 3, 4):
            raise ValueError(f"deriv: must be 0..4, got {deriv!r}")
        x = np.asarray(x, dtype=float)[..., None]
        y = self.beta * x
        grow = 0.5 * np.exp(self._log_one_minus_sigma + y)  # 1/2 (1 - sigma) e^{y}
        decay = 0.5 * self._one_plus_sigma * np.exp(-y)  # 1/2 (1 + sigma) e^{-y}
        d = deriv % 4
        hyper = grow + decay if d % 2 == 0 else grow - decay  # cosh - s sinh | sinh - s cosh
        cy, sy = np.cos(y), np.sin(y)
        trig = (
            -cy + self.sigma * sy,
            sy + self.sigma * cy,
            cy - self.sigma * sy,
            -sy - self.sigma * cy,
        )[d]
        return self._scale * self.beta**deriv * (hyper + trig)

    def slope_difference(self, start: float, length: float) -> NDArray[np.float64]:
        """Return phi'_k(start + length) - phi'_k(start) (1/m) = int phi''_k over the film, eq. (6)."""
        return self.phi(start + length, 1) - self.phi(start, 1)

    def frequencies_hz(self, flexural_rigidity: float, mass_per_length: float) -> NDArray[np.float64]:
        """Natural frequencies (Hz) of the bare clamped-guided beam, eq. (9): w^2 = beta^4 EI / (rho S)."""
        return self.beta**2 * math.sqrt(flexural_rigidity / mass_per_length) / (2.0 * math.pi)


@functools.lru_cache(maxsize=32)
def mode_set(length: float, n: int) -> ModeSet:
    """Return the (cached) ModeSet of N modes for a link of length l (m)."""
    return ModeSet(length, n)

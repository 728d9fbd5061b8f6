# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The deflected centre line of one link, as the contact solver evaluates it.

Grid tables of the mode shapes for the coarse closest-point search, and the exact scalar
evaluation of u(x), u'(x), u''(x) (eq. 8's shape functions, rebuilt from the public
:class:`~flexarm_sim.core.modes.ModeSet` data) for its Newton steps (:mod:`flexarm_sim.core.contact`).
"""

from __future__ import annotations

import math

import numpy as np

from .modes import ModeSet

__all__ = ["LinkShape"]


class LinkShape:
    """Geometry of one link: grid tables and exact scalar mode evaluation (phi, phi', phi'')."""

    def __init__(self, mset: ModeSet, reach: float, half_thickness: float, n_grid: int) -> None:
        self.l = mset.length
        self.L = float(reach)
        self.half = float(half_thickness)
        h = self.l / n_grid
        n_tip = max(1, math.ceil((self.L - self.l) / h - 1e-9))
        xs = np.concatenate(
            [np.linspace(0.0, self.l, n_grid + 1), np.linspace(self.l, self.L, n_tip + 1)[1:]]
        )
        self.xs = xs
        self.xsl = xs.tolist()
        self.last = len(xs) - 1
        tab = mset.phi(np.minimum(xs, self.l))  # tip unit: u(l) held
        self.tab = np.ascontiguousarray(tab)
        self.tip = np.array(mset.tip)
        self._tipl = self.tip.tolist()
        # phi = G e^y + B e^-y + S (-cos y + sigma sin y), y = beta x (modes.py, eq. 8), with the
        # coefficients rebuilt from the public ModeSet data and checked against phi(l).
        z = np.asarray(mset.beta_l)
        em = np.exp(-z)
        log1ms = (-z + np.log1p(-2.0 * np.cos(z) * em / (1.0 + em * em))) - (
            z - math.log(2.0) + np.log1p(em * em - 2.0 * np.cos(z) * em)
        )
        sig = np.asarray(mset.sigma)
        raw_l = 0.5 * np.exp(log1ms + z) + 0.5 * (2.0 - np.exp(log1ms)) * em - np.cos(z) + sig * np.sin(z)
        S = self.tip / raw_l
        self._coef = [
            (float(b), float(g), float(bb), float(s), float(sg))
            for b, g, bb, s, sg in zip(
                mset.beta,
                0.5 * S * np.exp(log1ms),
                0.5 * S * (2.0 - np.exp(log1ms)),
                S,
                sig,
                strict=True,
            )
        ]
        # Bound of |phi_k| over [0, l] (deflection bound of ``near``): dense max + the
        # worst excess between samples, h^2 / 8 max |phi''|, with a factor 1.5 of safety.
        xd = np.linspace(0.0, self.l, 2001)
        hd = xd[1] - xd[0]
        self.phimax = (
            np.abs(mset.phi(xd)).max(axis=0) + hd * hd / 8.0 * np.abs(mset.phi(xd, 2)).max(axis=0) * 1.5
        )

    def eval(self, x: float, u: list[float]) -> tuple[float, float, float, list[float] | None]:
        """u(x), u'(x), u''(x) (m, -, 1/m) and phi(x) (N values; None on the tip unit x >= l: phi(l)).

        u : modal displacements of the link as a list (plain floats: cheaper than numpy here).
        """
        if x >= self.l:
            return sum(t * a for t, a in zip(self._tipl, u, strict=True)), 0.0, 0.0, None
        p0 = []
        d0 = d1 = d2 = 0.0
        for (b, G, B, S, sg), ui in zip(self._coef, u, strict=True):
            y = b * x
            ey = math.exp(y)
            gp = G * ey
            bm = B / ey
            cy, sy = math.cos(y), math.sin(y)
            ph = gp + bm + S * (sg * sy - cy)
            p0.append(ph)
            d0 += ui * ph
            d1 += ui * b * (gp - bm + S * (sy + sg * cy))
            d2 += ui * b * b * (gp + bm + S * (cy - sg * sy))
        return d0, d1, d2, p0

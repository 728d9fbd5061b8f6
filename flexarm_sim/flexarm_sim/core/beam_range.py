# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Validity range of the beam model: deflection ratio and bending stress of each beam, per sample.

The Euler-Bernoulli beams of eqs. (1)-(2) are linear elastic and small-deflection (no
foreshortening, no geometric stiffening). A scenario is evidence only while the arm stays where
that is the physics. Per state v this module computes, for beam i = 1, 2 on a grid of x in
[0, l_i]:

* the deflection ratio max_x |u_i(x)| / l_i with u_i(x) = sum_k u_ik phi_ik(x) (eq. 8);
* the surface bending stress max_x E (h_i / 2) |u_i''(x)| (Pa), h_i the in-plane thickness
  (``beam_thickness_i``), which is compared with ``yield_stress`` of arm_params.yaml.

Limits (design.md, "range of the model"): past 5 % of l_i the small-deflection model is an
approximation a report must flag; ``deflection_limit`` (plant node, default 30 %) is where the
run is stopped because the model has stopped being physics. The grid (``points`` per beam,
ends included) resolves the peaks of the first modes to well under 1 % (the modes are smooth
and the peaks of |u| and |u''| of a clamped-guided beam sit at or near the ends).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["BeamRange", "DEFLECTION_WARNING", "DEFLECTION_LIMIT"]

#: Deflection ratio past which a run is outside the small-deflection model (reported, warned).
DEFLECTION_WARNING = 0.05
#: Default deflection ratio at which the plant stops the run (plant parameter deflection_limit).
DEFLECTION_LIMIT = 0.30


class BeamRange:
    """Deflection ratio and bending stress of both beams of a ``FlexArmModel`` state.

    Parameters
    ----------
    model : FlexArmModel (its ``modes``, ``params``, ``idx_u`` and ``n_modes`` are used).
    points : grid points per beam (ends included), >= 2.
    """

    def __init__(self, model: object, points: int = 33) -> None:
        if int(points) < 2:
            raise ValueError(f"points: must be >= 2, got {points!r}")
        p = model.params  # type: ignore[attr-defined]
        self.n_modes = int(model.n_modes)  # type: ignore[attr-defined]
        self._idx_u = model.idx_u  # type: ignore[attr-defined]
        lengths = (p.link_length1, p.link_length2)
        thick = (p.beam_thickness1, p.beam_thickness2)
        self.lengths = np.array(lengths, dtype=float)
        self.yield_stress = float(p.yield_stress)
        # (points, N) matrices: u_i(x_j) = Phi_i[j] @ u_i / l_i, stress = E h_i / 2 Phi2_i[j] @ u_i
        self._phi = []
        self._phi2 = []
        for i, modes in enumerate(model.modes):  # type: ignore[attr-defined]
            x = np.linspace(0.0, lengths[i], int(points))
            self._phi.append(modes.phi(x) / lengths[i])
            self._phi2.append(modes.phi(x, 2) * (p.youngs_modulus * thick[i] / 2.0))

    def __call__(self, v: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return (deflection_ratio (2,), bending_stress (2,) in Pa) of the state v (eq. 11 order)."""
        u = np.asarray(v, dtype=float)[self._idx_u]
        N = self.n_modes
        # rows: |u_1(x)| / l1, |u_2(x)| / l2, stress 1, stress 2 on the grid (one product per matrix)
        grid = np.empty((4, self._phi[0].shape[0]))
        for i in range(2):
            ui = u[i * N : (i + 1) * N]
            np.dot(self._phi[i], ui, out=grid[i])
            np.dot(self._phi2[i], ui, out=grid[2 + i])
        peak = np.maximum.reduce(np.abs(grid, out=grid), axis=1)
        return peak[:2], peak[2:]

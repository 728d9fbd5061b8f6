# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Isolation of a detected impact: which link, where, how large (beyond the paper).

A generalized-likelihood-ratio (GLR) fit in the spirit of Willsky & Jones (1976)
on the UKF innovations after the impact. Hypothesis h = (link i, position x_i):
an impulse s acting just after sample k_a jumps the state by s·g_h with
g_h = Δv of ``model.apply_impulse`` for a unit impulse (eq. 5, Δq̇ = M⁻¹ Jᵀ).
The collision-free filter does not know it, so its prediction error and
innovations carry the signature

    e_1 = Φ_{k_a} g_h,   G_h(1) = C e_1,
    e_{m+1} = Φ_{k_a+m} (I − K(k_a+m) C) e_m,   G_h(m+1) = C e_{m+1},

(Φ = ∂F/∂v of the RK4 step, by a finite difference through ``model.step``,
batched over all hypotheses). With the innovations ν(k_a+m) and P_yy of eq. (29):
d_h = Σ G_hᵀ P_yy⁻¹ ν, c_h = Σ G_hᵀ P_yy⁻¹ G_h, ŝ_h = d_h / c_h and the
log-likelihood ratio l_h = d_h² / c_h (χ²₁ without an impact). The hypothesis and
the onset k_a (searched over the last few samples) with the largest l_h win.

Its accuracy is limited by the few samples at hand when the event is published
(measured in test_isolation.py); the estimate is reported, not acted on.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from .ukf import UpdateResult


@dataclass(frozen=True)
class Isolation:
    """Best hypothesis of the GLR fit.

    link : 1 or 2; position : x_ci in m from the hub; impulse : ŝ (N·s, sign along
    the link's transverse direction); onset : stamp (the ``key`` passed to ``record``)
    of k_a, the sample whose state first holds the jump (t_c in (t_{k_a−1}, t_{k_a}]);
    llr : l_h of the winner; llr_other_link : best l_h on the other link.
    """

    link: int
    position: float
    impulse: float
    onset: int
    llr: float
    llr_other_link: float


class ImpactIsolator:
    """Keeps the recent UKF updates and fits impact hypotheses on demand.

    Parameters
    ----------
    model : FlexArmModel (``apply_impulse``, batched ``step``, ``C``, ``L1``, ``L2``).
    positions : number of grid positions per link (uniform on (0, L_i]).
    max_onset_lag : onsets k_a = k_d − 1 − j, j = 0..max_onset_lag, are tried.
    history : number of updates kept.

    """

    def __init__(self, model: Any, positions: int = 16, max_onset_lag: int = 2, history: int = 16) -> None:
        self.model = model
        self.C = np.asarray(model.C, dtype=float)
        self.max_onset_lag = int(max_onset_lag)
        grid = []
        for link, reach in ((1, float(model.L1)), (2, float(model.L2))):
            for x in np.linspace(reach / positions, reach, positions):
                grid.append((link, float(x)))
        self.grid = grid
        self._links = np.array([g[0] for g in grid])
        self._hist: deque[tuple[int, UpdateResult, np.ndarray]] = deque(maxlen=int(history))

    def reset(self) -> None:
        """Forget the history (after a filter reset)."""
        self._hist.clear()

    def record(self, key: int, result: UpdateResult, torque: np.ndarray | None = None) -> None:
        """Keep the update of a sample (``key``: its index or stamp) and the torque applied after it."""
        self._hist.append((int(key), result, np.zeros(2) if torque is None else np.asarray(torque, float)))

    def set_torque(self, torque: np.ndarray) -> None:
        """Torque applied after the newest recorded sample (known once the next sample arrives)."""
        if self._hist:
            k, res, _ = self._hist[-1]
            self._hist[-1] = (k, res, np.asarray(torque, dtype=float))

    def unit_jumps(self, v: np.ndarray) -> np.ndarray:
        """State jumps g_h (H, n) of a unit impulse for every hypothesis: Δq̇ = M⁻¹ Jᵀ (eq. 5, design.md).

        Same as ``model.apply_impulse(v, link, x, 1) − v`` (test_isolation.py), with one mass matrix.
        """
        model = self.model
        M = np.asarray(model.mass_matrix(v), dtype=float)
        J = np.array([model.contact_jacobian(v, link, x) for link, x in self.grid])  # (H, n_q)
        dq = np.linalg.solve(M, J.T).T
        N2 = 2 * model.n_modes
        E = np.zeros((len(self.grid), model.n_state))
        E[:, model.idx_du] = dq[:, :N2]
        E[:, model.idx_dtheta] = dq[:, N2:]
        return E

    def _signatures(self, recs: list[tuple[int, UpdateResult, np.ndarray]], E: np.ndarray) -> np.ndarray:
        """G_h(m), m = 1..len(recs)−1, shape (M, H, 4), from the unit jumps E at the onset."""
        model, C = self.model, self.C
        out = []
        for j in range(len(recs) - 1):
            xj, fj = recs[j][1].x, recs[j][2]
            scale = 1e-6 / np.maximum(np.max(np.abs(E), axis=1, keepdims=True), 1e-300)
            pts = model.step(np.vstack([xj[None, :], xj + scale * E]), fj)
            E = (pts[1:] - pts[0]) / scale  # Φ e (finite difference of the RK4 step)
            G = E @ C.T
            out.append(G)
            E = E - G @ recs[j + 1][1].gain.T  # (I − K C) e
        return np.array(out)

    def isolate(self) -> Isolation | None:
        """Fit all hypotheses and onsets to the recorded innovations; None without enough history."""
        if len(self._hist) < 2:
            return None
        hist = list(self._hist)
        # the jumps hardly change over a few samples: one set at the latest onset serves all onsets
        E0 = self.unit_jumps(hist[-2][1].x)
        best: tuple | None = None
        for lag in range(self.max_onset_lag + 1):
            a = len(hist) - 2 - lag
            if a < 0:
                break
            recs = hist[a:]
            G = self._signatures(recs, E0)
            d = np.zeros(len(self.grid))
            c = np.zeros(len(self.grid))
            for m, (_, res, _) in enumerate(recs[1:]):
                Si = np.linalg.inv(res.S)
                d += G[m] @ (Si @ res.innovation)
                c += np.einsum("hi,ij,hj->h", G[m], Si, G[m])
            llr = d * d / np.maximum(c, 1e-300)
            h = int(np.argmax(llr))
            if best is None or llr[h] > best[0]:
                other = llr[self._links != self._links[h]]
                best = (float(llr[h]), h, float(d[h] / c[h]), recs[0][0], float(other.max()))
        if best is None:
            return None
        llr_h, h, s, onset, other = best
        link, x = self.grid[h]
        return Isolation(link=link, position=x, impulse=s, onset=onset, llr=llr_h, llr_other_link=other)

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

(Φ = ∂F/∂v of the RK4 step at the filter's v̂ of the sample, a forward difference along
each state axis: one batched ``model.step`` of n + 1 states per sample, shared by every
hypothesis and onset; the recursion is linear in e, so this equals the difference along each
hypothesis's own jump to first order, test_isolation.py). With the innovations ν(k_a+m) and P_yy of eq. (29):
d_h = Σ G_hᵀ P_yy⁻¹ ν, c_h = Σ G_hᵀ P_yy⁻¹ G_h, ŝ_h = d_h / c_h and the
log-likelihood ratio l_h = d_h² / c_h (χ²₁ without an impact). The hypothesis and
the onset k_a (searched over the last few samples) with the largest l_h win.

Its accuracy is limited by the few samples at hand when the event is published
(measured in test_isolation.py); the estimate is reported, not acted on.

**Refined isolation** (``refine``, a window of M samples after the event). The filter
re-opens its covariance at the event (``event_covariance``), so its innovations stop
carrying the impact after a sample or two: the GLR above cannot use more samples. The
refinement is an output-error fit instead, independent of the filter's gain: from the
estimate v̂(k_a−1 | k_a−1) just before the onset, the model is run open loop with the
torques that were applied, once as is and once per rate axis with a small jump (the
sensitivity of the run; a hypothesis's signature is its jump g_h times it),

    y₀(k_a+m) = C F^m(v̂(k_a−1)),   G_h(m) = ∂/∂s C F^m(v̂(k_a−1) + s g_h),

(``refinement.py`` runs these as the window's samples arrive; ``refine`` at once, the same numbers)

and s is fitted to the measured y(k_a..k_a+M) by least squares weighted with V^{-1/2}
(V: the filter's observation covariance, truncation allowance of the strain channels
included, see ``config.observation_covariance``). Hypotheses on a grid of 32 positions per
link and onsets k_d−j, j = 0..max_onset_lag; the residual cost is minimal at the
winner, and a parabola through the costs of its two neighbours refines the position
(the signature is interpolated linearly to it for ŝ). The weighting matters on a plant
with more modes than the filter: the modes it leaves out dominate the strain response
to an impulse (their curvature at the root is large), and with plain V they pull the fit
off (measured, plant N = 6, E ±5 %, tip masses ±10 %: median position error 16 mm with
V, 7 mm weighted; impulse 17 % / 8 %; the event-time GLR 5 cm and > 100 %).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from .refinement import FD_STEP, Refinement
from .ukf import UpdateResult


@dataclass(frozen=True)
class Isolation:
    """Best hypothesis of the GLR fit.

    link : 1 or 2; position : x_ci in m from the hub; impulse : ŝ (N·s, sign along
    the link's transverse direction); onset : stamp (the ``key`` passed to ``record``)
    of k_a, the sample whose state first holds the jump (t_c in (t_{k_a−1}, t_{k_a}]);
    llr : l_h of the winner; llr_other_link : best l_h on the other link (for a refined fit:
    the drop of the weighted residual cost, squared-norm units, of the winner and of the
    best hypothesis on the other link). refined : from ``refine`` (the output-error fit over
    ``window`` samples), not the event-time GLR. onset_fraction : τ in (0, 1], the impact at
    t_{k_a−1} + τ (t_{k_a} − t_{k_a−1}) (``refine``; 1 from ``isolate``).
    """

    link: int
    position: float
    impulse: float
    onset: int
    llr: float
    llr_other_link: float
    refined: bool = False
    window: int = 0
    onset_fraction: float = 1.0


class ImpactIsolator:
    """Keeps the recent UKF updates and fits impact hypotheses on demand.

    Parameters
    ----------
    model : FlexArmModel (``apply_impulse``, batched ``step``, ``C``, ``L1``, ``L2``).
    positions : number of grid positions per link (uniform on (0, L_i]).
    max_onset_lag : onsets k_a = k_d − 1 − j, j = 0..max_onset_lag, are tried.
    history : number of updates kept (at least what ``window`` needs).
    window : samples after the event used by ``refine`` (0: no refinement).
    V : observation covariance (4, 4) weighting ``refine`` (default: identity).
    refine_positions : grid positions per link of ``refine``.

    """

    def __init__(
        self,
        model: Any,
        positions: int = 16,
        max_onset_lag: int = 2,
        history: int = 16,
        window: int = 0,
        V: np.ndarray | None = None,
        refine_positions: int = 32,
    ) -> None:
        self.model = model
        self.C = np.asarray(model.C, dtype=float)
        self.max_onset_lag = int(max_onset_lag)
        self.window = max(0, int(window))
        self.grid = self._grid(positions)
        self._links = np.array([g[0] for g in self.grid])
        self.refine_grid = self._grid(refine_positions)
        for grid in (self.grid, self.refine_grid):  # the model keeps their state-free rows (~0.2 ms each)
            model.contact_jacobians(np.zeros(model.n_state), grid)
        Vm = np.eye(4) if V is None else np.asarray(V, dtype=float)
        self._whiten = np.linalg.inv(np.linalg.cholesky(Vm))  # V^{-1/2} (lower Cholesky factor)
        idx = np.arange(model.n_state)
        self._vel = np.r_[idx[model.idx_du], idx[model.idx_dtheta]]  # the rates, which a jump moves
        self._phi_cache: dict = {}
        self._pending: Refinement | None = None
        need = self.window + self.max_onset_lag + 2
        self._hist: deque[tuple[int, UpdateResult, np.ndarray]] = deque(maxlen=max(int(history), need))

    def _grid(self, positions: int) -> list[tuple[int, float]]:
        model = self.model
        return [
            (link, float(x))
            for link, reach in ((1, float(model.L1)), (2, float(model.L2)))
            for x in np.linspace(reach / positions, reach, positions)
        ]

    def reset(self) -> None:
        """Forget the history and a pending refinement (after a filter reset)."""
        self._hist.clear()
        self._pending = None

    def record(self, key: int, result: UpdateResult, torque: np.ndarray | None = None) -> None:
        """Keep the update of a sample (``key``: its index or stamp) and the torque applied after it.

        A pending refinement (``begin_refinement``) takes the sample too: its open-loop runs advance
        by one step (the torque of the previous sample, set by ``set_torque``, was applied in between).
        """
        self._hist.append((int(key), result, np.zeros(2) if torque is None else np.asarray(torque, float)))
        r = self._pending
        if r is not None and not r.complete and len(self._hist) >= 2:
            r.add(self._hist[-2], self._hist[-1])

    def set_torque(self, torque: np.ndarray) -> None:
        """Torque applied after the newest recorded sample (known once the next sample arrives)."""
        if self._hist:
            k, res, _ = self._hist[-1]
            self._hist[-1] = (k, res, np.asarray(torque, dtype=float))

    def unit_jumps(
        self, v: np.ndarray, grid: list[tuple[int, float]] | None = None, M: np.ndarray | None = None
    ) -> np.ndarray:
        """State jumps g_h (H, n) of a unit impulse for every hypothesis: Δq̇ = M⁻¹ Jᵀ (eq. 5, design.md).

        Same as ``model.apply_impulse(v, link, x, 1) − v`` (test_isolation.py), with one mass matrix.
        ``grid``: the hypotheses (default: the event-time grid); ``M``: the mass matrix at v, if known.
        """
        model = self.model
        grid = self.grid if grid is None else grid
        M = np.asarray(model.mass_matrix(v), dtype=float) if M is None else M
        J = model.contact_jacobians(v, grid)  # (H, n_q)
        dq = np.linalg.solve(M, J.T).T
        N2 = 2 * model.n_modes
        E = np.zeros((len(grid), model.n_state))
        E[:, model.idx_du] = dq[:, :N2]
        E[:, model.idx_dtheta] = dq[:, N2:]
        return E

    def _transition(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Φ = ∂F/∂v (n, n) of the RK4 step at (x, f): one batched ``model.step`` of n + 1 states.

        A forward difference per state axis (step 1e-6 in state units). The signatures below are
        linear in the jump, so Φ applied to every hypothesis equals the difference along each
        hypothesis's own jump to first order (test_isolation.py), at n + 1 states per sample
        instead of one per hypothesis.
        """
        n = x.shape[0]
        pts = self.model.step(np.vstack([x[None, :], x + FD_STEP * np.eye(n)]), f)
        return ((pts[1:] - pts[0]) / FD_STEP).T

    def _signatures(self, recs: list[tuple[int, UpdateResult, np.ndarray]], E: np.ndarray) -> np.ndarray:
        """G_h(m), m = 1..len(recs)−1, shape (M, H, 4), from the unit jumps E at the onset."""
        C = self.C
        out = []
        for j in range(len(recs) - 1):
            E = E @ self._phi(recs[j]).T  # Φ e
            G = E @ C.T
            out.append(G)
            E = E - G @ recs[j + 1][1].gain.T  # (I − K C) e
        return np.array(out)

    def _phi(self, rec: tuple[int, UpdateResult, np.ndarray]) -> np.ndarray:
        """Φ of the step from a recorded sample (cached per sample: every onset lag shares it)."""
        key = (rec[0], id(rec[1]))
        phi = self._phi_cache.get(key)
        if phi is None:
            phi = self._phi_cache[key] = self._transition(np.asarray(rec[1].x, float), rec[2])
        return phi

    def isolate(self) -> Isolation | None:
        """Fit all hypotheses and onsets to the recorded innovations; None without enough history."""
        if len(self._hist) < 2:
            return None
        hist = list(self._hist)
        self._phi_cache: dict = {}
        # the jumps hardly change over a few samples: one set at the latest onset serves all onsets
        E0 = self.unit_jumps(hist[-2][1].x)
        best: tuple | None = None
        weights: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # P_yy⁻¹, P_yy⁻¹ ν per sample (lags share)
        for lag in range(self.max_onset_lag + 1):
            a = len(hist) - 2 - lag
            if a < 0:
                break
            recs = hist[a:]
            G = self._signatures(recs, E0)
            d = np.zeros(len(self.grid))
            c = np.zeros(len(self.grid))
            for m, (_, res, _) in enumerate(recs[1:]):
                if id(res) not in weights:
                    Si = np.linalg.inv(res.S)
                    weights[id(res)] = (Si, Si @ res.innovation)
                Si, w = weights[id(res)]
                d += G[m] @ w
                c += ((G[m] @ Si) * G[m]).sum(axis=1)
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

    def start_refinement(self, event_key: int, samples_after: int) -> Refinement | None:
        """The :class:`~.refinement.Refinement` of the event at ``event_key`` (k_d), fed the history.

        It will fit the samples k_0 = k_d − max_onset_lag .. k_d + ``samples_after``; the history
        must hold k_0 − 1 and every sample after it that is already recorded. None when it does not.
        """
        hist = list(self._hist)
        keys = [h[0] for h in hist]
        if int(event_key) not in keys:
            return None
        i_d = keys.index(int(event_key))
        a0 = max(1, i_d - self.max_onset_lag)  # earliest onset: the first sample showing the jump
        M = i_d - a0 + 1 + int(samples_after)
        if a0 > i_d or M < 2:
            return None
        r = Refinement(self, hist[a0 - 1], i_d - a0 + 1, M)
        for j in range(a0, min(len(hist), a0 + M)):
            r.add(hist[j - 1], hist[j])
        return r

    def begin_refinement(self, event_key: int) -> None:
        """Refine the event at ``event_key`` over the next ``window`` samples (``record`` feeds it)."""
        self._pending = self.start_refinement(event_key, self.window)

    @property
    def refinement_complete(self) -> bool:
        """A refinement is pending and its window is recorded: ``finish_refinement`` fits it."""
        return self._pending is not None and self._pending.complete

    def finish_refinement(self, V: np.ndarray | None = None) -> Isolation | None:
        """The fit of the pending refinement, once its window is recorded (else None); it is then dropped."""
        r, self._pending = self._pending, None
        if r is None or not r.complete:
            return None
        return r.finish(self._whitening(V))

    def _whitening(self, V: np.ndarray | None) -> np.ndarray:
        return self._whiten if V is None else np.linalg.inv(np.linalg.cholesky(np.asarray(V, float)))

    def refine(self, event_key: int, V: np.ndarray | None = None) -> Isolation | None:
        """Output-error fit of link, position, impulse and onset over the samples since the event.

        ``event_key``: the key of the sample at which the event fired (k_d); the history must
        still hold k_d − max_onset_lag − 1 and every sample after it. None when it does not.
        ``V``: the observation covariance that weights the fit (default: the constructor's).
        The estimator runs the same fit sample by sample (``begin_refinement``): the same result.

        One open-loop run from v̂(k_0 − 1 | k_0 − 1), k_0 = k_d − max_onset_lag, gives y₀; for
        every onset sample k_a ≥ k_0 the jump is added to that run's state at k_a − 1. An impact
        inside an interval lies between two onsets: its signature is taken as
        (1 − τ) G(k_a) + τ G(k_a + 1), τ on a grid of 10 per interval. The best grid position is
        then refined on 9 positions between its two neighbours (the signature is not linear in
        x: near the hub, interpolating it trades position for impulse) and a parabola.
        """
        keys = [h[0] for h in self._hist]
        if int(event_key) not in keys:
            return None
        r = self.start_refinement(event_key, len(keys) - 1 - keys.index(int(event_key)))
        return None if r is None else r.finish(self._whitening(V))

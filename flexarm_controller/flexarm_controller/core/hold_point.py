# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Where the arm was hit: the hold point (X_c, Y_c) of eq. (54) from the recent estimates.

Eq. (54) asks for the tip at the collision time t_c. The a-posteriori estimate of the
sample at which the detector fires, k_d, is the wrong place to read it: the collision-free
update (31) spreads the unexplained innovation of the impact over all states, positions
included, although an impulse jumps only the velocities (Δq̇ = M⁻¹ Jᵀ s, eq. 5; design.md).
Measured on paper_collision (0.5 N s, link 1 at 0.15 m): the tip of v̂(k_d|k_d) is 10.8 mm
from the true tip at the impact; on link 2 (0.5 N s at 0.12 m) 49 mm.

Decision (documented in docs/design.md terms, implemented here):

* the onset sample k_c is the sample of the event's estimated onset time (CollisionEvent
  ``estimated_time``, the isolator's k_a: the first sample whose state holds the jump,
  t_c in (t_{k_c-1}, t_{k_c}]) when it is earlier than the firing sample, else k_d;
* the hold point is read from v̂(k_c - 1 | k_c - 1), the last estimate whose measurements
  all precede the impact, predicted forward to t_c with one RK4 step of the model
  (``model.step``, eqs. 15-17) under the torque f(k_c - 1) that the controller applied over
  that interval, when the onset is known (positions are continuous through the impulse, so
  the predicted positions are those at t_c); without a known onset the estimate of k_d - 1
  itself;
* fallback: if that sample is not in the history (an onset older than the history, a gap of
  rejected estimates), the latest earlier sample in the history not more than
  ``max_gap`` samples before it, predicted forward to the same time; if there is none, the
  estimate of the firing sample (the old rule), and if that is missing too, the last one.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class HoldPoint:
    """The chosen hold point.

    point : (X_c, Y_c), m. k_used : sample whose estimate it came from. t_point : time (s) the
    point is predicted to. source : "before-onset", "gap", "firing-sample" or "last" (fallbacks).
    """

    point: np.ndarray
    k_used: int
    t_point: float
    source: str

    def describe(self) -> str:
        """One line for the log and the status message."""
        return (
            f"hold point from the estimate of k = {self.k_used} at t = {self.t_point:.4f} s ({self.source})"
        )


class EstimateHistory:
    """Recent estimates v̂(k|k) and the torques f(k) applied after them, by integer sample index."""

    def __init__(self, model: Any, size: int = 4096, max_gap: int = 20) -> None:
        self.model = model
        self.dt = float(model.dt)
        self.size = int(size)
        self.max_gap = int(max_gap)
        self._v: OrderedDict[int, np.ndarray] = OrderedDict()
        self._f: dict[int, np.ndarray] = {}

    def record(self, k: int, v_hat: np.ndarray) -> None:
        """Store v̂(k|k) (a finite state) of sample k."""
        self._v[k] = np.array(v_hat, dtype=float)
        while len(self._v) > self.size:
            old, _ = self._v.popitem(last=False)
            self._f.pop(old, None)

    def record_torque(self, k: int, f: np.ndarray) -> None:
        """Store the torque f(k) (N m) applied over [t_k, t_{k+1})."""
        if k in self._v:
            self._f[k] = np.array(f, dtype=float).reshape(2)

    def __contains__(self, k: int) -> bool:
        return k in self._v

    def tip(self, k: int) -> np.ndarray:
        """Estimated tip of sample k (eqs. 57-58), m."""
        return np.asarray(self.model.tip_position(self._v[k]), dtype=float).reshape(2)

    def _predicted_tip(self, k: int, t: float) -> np.ndarray:
        """Tip of v̂(k|k) propagated to t >= t_k by RK4 steps (eqs. 15-17) with the torques applied."""
        v = self._v[k]
        f = self._f.get(k, np.zeros(2))
        for i in range(k, k + self.max_gap + 1):
            h = min(self.dt, t - i * self.dt)
            if h <= 1e-12:
                break
            f = self._f.get(i, f)  # a sample without a command: the plant held the last one
            v = self.model.step(v, f, dt=h)
        return np.asarray(self.model.tip_position(v), dtype=float).reshape(2)

    def hold_point(self, k_d: int, t_onset: float | None) -> HoldPoint | None:
        """Hold point for a detection at sample k_d with estimated onset t_onset (s; None: unknown)."""
        k_c = k_d
        if t_onset is not None and np.isfinite(t_onset):
            k_on = int(round(t_onset / self.dt))
            if k_on < k_d:
                k_c = k_on
        known = k_c < k_d
        j = k_c - 1
        t_c = float(t_onset) if known else j * self.dt
        t_c = max(t_c, j * self.dt)
        if j in self._v:
            return HoldPoint(self._predicted_tip(j, t_c), j, t_c, "before-onset")
        earlier = [i for i in self._v if j - self.max_gap <= i < j]
        if earlier:
            i = max(earlier)
            return HoldPoint(self._predicted_tip(i, t_c), i, t_c, "gap")
        if k_d in self._v:
            return HoldPoint(self.tip(k_d), k_d, k_d * self.dt, "firing-sample")
        if self._v:
            k = next(reversed(self._v))
            return HoldPoint(self.tip(k), k, k * self.dt, "last")
        return None

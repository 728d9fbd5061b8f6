# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Safety envelope of a suspended arm (beyond the paper): detect a diverging hold, then stop.

Armed when the controller suspends (a collision reaction or a request) with the hold point
p_c = (X_c, Y_c) of eq. (54) and the suspend time t_0 (the detection t_d), it watches every
sample k with the estimated tool point p̂(k) (eqs. 57-58 of v̂(k|k)) and the excursion
e(k) = |p̂(k) - p_c|. Any reaction (suspend, retract, compliant) is covered: a retract moves
the reference away from p_c by retract_distance (< envelope_radius) within retract_time
(< divergence_time), so its planned motion stays inside rules (a) and (b). Rules, in the
order they are checked:

(a) envelope: e(k) >= ``envelope_radius``.
(b) divergence: with M_0 = max e(k) over t_0 <= t_k <= t_0 + ``divergence_time`` (the impact's
    own transient, which peaks 90-140 ms after the hit, measured), any later sample with
    e(k) > M_0 + ``divergence_margin`` (a new maximum above the first window's, by the margin).
(c) saturation: the commanded torque at the limit on every sample for longer than
    ``saturation_time`` (consecutive samples x Δt > saturation_time).
(d) inconsistent estimate: v̂(k|k) not finite (at once), or the NIS of the estimate
    (StateEstimate.nis, eqs. 28-29; optional) above ``nis_bound`` on every sample for longer
    than ``nis_time``.

The first rule that fires latches the stop (``TipController`` switches to the damped stop
of core/reaction.py ``JointDamping`` with ``stop_damping``); the reason names the rule and
its numbers. An infinite threshold (``.inf`` in smc.yaml) switches its rule off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SafetyLimits:
    """Thresholds of the rules (SI units; inf switches a rule off)."""

    envelope_radius: float  # m, rule (a)
    divergence_time: float  # s, rule (b)
    divergence_margin: float  # m, rule (b)
    saturation_time: float  # s, rule (c)
    nis_bound: float  # -, rule (d)
    nis_time: float  # s, rule (d)


class SafetyMonitor:
    """The rules (a)-(d) of the module docstring for one suspension at a time; latches the first stop."""

    def __init__(self, limits: SafetyLimits, dt: float) -> None:
        self.limits = limits
        self.dt = float(dt)
        self.stopped = False
        self.reason = ""
        self.rule = (
            ""  # the rule that latched the stop: envelope, diverging, saturated, inconsistent estimate
        )
        self.stops = 0
        self.stop_time: float | None = None
        self.max_excursion = 0.0  # largest e(k) since armed, m
        self._hold: np.ndarray | None = None
        self._t0 = 0.0
        self._m0 = 0.0
        self._sat = 0
        self._nis = 0
        self._nis_max = 0.0

    @property
    def armed(self) -> bool:
        """Watching a suspension."""
        return self._hold is not None and not self.stopped

    def arm(self, t0: float, hold_point: np.ndarray) -> None:
        """Start watching the suspension that began at t0 (s), hold point in m."""
        self._hold = np.asarray(hold_point, dtype=float).reshape(2).copy()
        self._t0 = float(t0)
        self._m0 = 0.0
        self._sat = self._nis = 0
        self._nis_max = 0.0
        self.max_excursion = 0.0

    def disarm(self) -> None:
        """Stop watching (resumed)."""
        self._hold = None

    def _stop(self, t: float, why: str) -> str:
        self.rule = why.split(":")[0]
        self.stopped = True
        self.stops += 1
        self.stop_time = float(t)
        self.reason = f"{why} (t = {t:.3f} s, {t - self._t0:.3f} s after the suspension)"
        return self.reason

    def check(self, t: float, tip: np.ndarray, nis: float | None = None, finite: bool = True) -> str | None:
        """Rules (a), (b), (d) for the estimate of time t (s) with tool point ``tip`` (m); reason or None.

        ``finite``: the whole estimate v̂(k|k) is finite (the tool point alone misses the rates).
        """
        if not self.armed:
            return None
        lim = self.limits
        tip = np.asarray(tip, dtype=float).reshape(2)
        if not finite or not np.isfinite(tip).all():
            return self._stop(t, "inconsistent estimate: state estimate not finite")
        d = tip - self._hold
        e = math.sqrt(d.dot(d))  # |tip - p_c|, as np.linalg.norm computes it
        self.max_excursion = max(self.max_excursion, e)
        if e >= lim.envelope_radius:
            return self._stop(
                t,
                f"envelope: tool estimated {e * 1e3:.1f} mm from the hold point "
                f"(envelope_radius {lim.envelope_radius * 1e3:.1f} mm)",
            )
        if t - self._t0 <= lim.divergence_time + 1e-9:
            self._m0 = max(self._m0, e)
        elif e > self._m0 + lim.divergence_margin:
            return self._stop(
                t,
                f"diverging: excursion {e * 1e3:.1f} mm exceeds the maximum {self._m0 * 1e3:.1f} mm of the "
                f"first {lim.divergence_time:.3f} s by more than divergence_margin "
                f"{lim.divergence_margin * 1e3:.1f} mm",
            )
        if nis is not None and math.isfinite(nis):
            self._nis = self._nis + 1 if nis > lim.nis_bound else 0
            self._nis_max = max(self._nis_max, nis) if self._nis else 0.0
            if self._nis * self.dt > lim.nis_time:
                return self._stop(
                    t,
                    f"inconsistent estimate: NIS above nis_bound {lim.nis_bound:g} for "
                    f"{self._nis * self.dt * 1e3:.0f} ms (> nis_time {lim.nis_time * 1e3:.0f} ms, "
                    f"max {self._nis_max:.3g})",
                )
        return None

    def check_saturation(self, t: float, saturated: bool) -> str | None:
        """Rule (c) for the command of time t (s); reason or None."""
        if not self.armed:
            return None
        self._sat = self._sat + 1 if saturated else 0
        if self._sat * self.dt > self.limits.saturation_time:
            return self._stop(
                t,
                f"saturated: torque at the limit for {self._sat * self.dt * 1e3:.0f} ms continuously "
                f"(> saturation_time {self.limits.saturation_time * 1e3:.0f} ms)",
            )
        return None

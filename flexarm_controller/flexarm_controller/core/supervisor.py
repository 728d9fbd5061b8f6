# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Suspend mode machine of section 5.3 (eqs. 54-55).

TRACKING --(collision event or suspend request)--> SUSPENDED: the reference is
frozen at (X_c, Y_c) (eq. 55), the hold point of eq. (54) that the controller
passes (core/hold_point.py: the estimated tip at the impact, or the last tip
for a request).

A collision reaction may hand its own reference to ``suspend`` (``reference``:
the retract move of core/reaction.py); the hold point (X_c, Y_c) is then still
the collision point, and the reference ends at rest at the reaction's point.

SUSPENDED --(resume request)--> TRACKING: the rest of the interrupted motion
is re-planned with the same quintic law, starting where the suspend reference
rests (the held point, or the retract point; ``resume_from = "reference"``,
default) or at the current estimated tip (``"tip"``). Starting at the held
point keeps the reference, its velocity (zero) and therefore the command
continuous; the arm is within the hold error of that point. Starting at the
tip makes the tracking error zero at the resume sample instead, at the price
of a reference step of the hold error.

Requests that do not apply in the current mode return ``(False, message)``;
nothing here raises on a request.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import StrEnum

import numpy as np

from .kinematics import TwoLinkKinematics
from .trajectory import BrakeToPoint, FixedPoint, TipReference, Trajectory

RESUME_FROM = ("reference", "tip")


class Mode(StrEnum):
    """Controller mode (ControllerStatus.mode)."""

    TRACKING = "TRACKING"
    SUSPENDED = "SUSPENDED"
    #: latched damped stop of the safety monitor (core/safety.py); owned by TipController
    STOPPED = "STOPPED"


def _fmt(p: np.ndarray) -> str:
    return f"({p[0]:.4f}, {p[1]:.4f}) m"


class SuspendSupervisor:
    """Owns the active reference trajectory and the TRACKING / SUSPENDED mode."""

    def __init__(
        self,
        trajectory: Trajectory,
        kinematics: TwoLinkKinematics,
        resume_from: str = "reference",
        min_replan_time: float = 0.5,
        margin: float = 1e-4,
        brake_time: float = 0.0,
    ) -> None:
        if resume_from not in RESUME_FROM:
            raise ValueError(f"resume_from: must be one of {RESUME_FROM}, got {resume_from!r}")
        if not (math.isfinite(min_replan_time) and min_replan_time > 0.0):
            raise ValueError(f"min_replan_time: must be a positive time in s, got {min_replan_time}")
        kinematics.check_path(trajectory.points)
        self.kin = kinematics
        self.resume_from = resume_from
        self.min_replan_time = float(min_replan_time)
        self.margin = float(margin)
        if not (math.isfinite(brake_time) and brake_time >= 0.0):
            raise ValueError(f"brake_time: must be >= 0 s, got {brake_time}")
        self.brake_time = float(brake_time)  # 0: eq. (55) literally (reference frozen at once)
        self.mode = Mode.TRACKING
        self.trajectory: Trajectory = trajectory
        self.hold_position: np.ndarray | None = None  # (X_c, Y_c), eq. (54)
        self.suspend_time: float | None = None
        self.suspend_count = 0
        self.resume_count = 0
        self._interrupted: Trajectory | None = None

    @property
    def interrupted(self) -> Trajectory | None:
        """The motion a suspend interrupted (None while tracking)."""
        return self._interrupted

    def reference(self, t: float) -> TipReference:
        """Tip reference at time t (s) of the active trajectory."""
        return self.trajectory.sample(t)

    def _clamp(self, p: np.ndarray) -> tuple[np.ndarray, str]:
        """Project a point into the reachable annulus (with a margin); return it and a note."""
        L = math.hypot(float(p[0]), float(p[1]))
        lo, hi = self.kin.reach_min + self.margin, self.kin.reach_max - self.margin
        if lo <= L <= hi:
            return p, ""
        if L == 0.0:
            q = np.array([lo, 0.0])
        else:
            q = p * (min(max(L, lo), hi) / L)
        return q, f" (tip {_fmt(p)} outside the workspace, held at {_fmt(q)})"

    def suspend(
        self,
        t: float,
        tip: Sequence[float],
        reason: str = "request",
        reference: Trajectory | None = None,
    ) -> tuple[bool, str]:
        """Freeze the reference at ``tip`` (m) from time t (s) on, eq. (55).

        ``reference``: a reaction's own suspend reference (it must start at ``tip``), used
        instead of eq. (55); ``tip`` stays the hold point (X_c, Y_c).
        """
        if self.mode is Mode.SUSPENDED:
            return (
                False,
                f"already suspended since t = {self.suspend_time:.3f} s at {_fmt(self.hold_position)}",
            )
        p = np.asarray(tip, dtype=float).reshape(2)
        if not np.all(np.isfinite(p)):
            return False, "suspend: tip position is not finite"
        p, note = self._clamp(p)
        self._interrupted = self.trajectory
        if reference is not None:
            self.trajectory = reference
        elif self.brake_time > 0.0:
            self.trajectory = BrakeToPoint(
                self.trajectory.sample(t), t, p, self.brake_time, self.min_replan_time
            )
        else:
            self.trajectory = FixedPoint(p, self.min_replan_time)
        self.hold_position = p.copy()
        self.suspend_time = float(t)
        self.mode = Mode.SUSPENDED
        self.suspend_count += 1
        return True, f"suspended ({reason}) at t = {t:.3f} s, holding {_fmt(p)}{note}"

    def resume(
        self, t: float, tip: Sequence[float] | None = None, from_tip: bool = False
    ) -> tuple[bool, str]:
        """Re-plan the rest of the interrupted motion from the suspend reference's rest point (or the tip).

        ``from_tip``: start at the tip whatever ``resume_from`` says (the compliant reaction).
        """
        if self.mode is Mode.TRACKING:
            return False, "not suspended: already tracking"
        if t < self.trajectory.end_time:
            return False, f"suspend reference still moving until t = {self.trajectory.end_time:.3f} s"
        if self.resume_from == "tip" or from_tip:
            if tip is None or not np.all(np.isfinite(np.asarray(tip, dtype=float))):
                return False, "resume from the tip needs a finite tip estimate"
            start, note = self._clamp(np.asarray(tip, dtype=float).reshape(2))
        else:
            start, note = self.trajectory.points[-1].copy(), ""  # where the suspend reference rests
        assert self._interrupted is not None and self.suspend_time is not None
        new = self._interrupted.remaining(self.suspend_time, start, float(t))
        try:
            self.kin.check_path(new.points)
        except ValueError as exc:
            return False, f"cannot resume: re-planned path leaves the workspace: {exc}"
        self.trajectory = new
        self.mode = Mode.TRACKING
        self._interrupted = None
        self.resume_count += 1
        end = new.points[-1]
        return (
            True,
            f"resumed at t = {t:.3f} s from {_fmt(start)}{note} to {_fmt(end)} by t = {new.end_time:.3f} s",
        )

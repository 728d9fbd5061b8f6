# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Tip reference trajectories in the base frame O1XY (section 6.1, eq. 56).

The paper gives the path (the straight line X + Y = D from (D, 0) to (0, D),
reached at t = 2 s) but not the time law. We use the quintic minimum-jerk law

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,   tau = (t - t0) / T in [0, 1],

which has zero velocity and zero acceleration at both ends, so the reference
starts and stops without a step in the commanded acceleration (that would
excite the beams). Before its start time a trajectory holds its first point and
after its end its last point.

Every trajectory answers ``sample(t) -> TipReference`` (position m, velocity
m/s, acceleration m/s^2) and ``remaining(t_cut, start, t_start)``: the rest of
the motion that was left at ``t_cut``, re-planned from ``start`` beginning at
``t_start`` with the same law (used to resume after a suspend, section 5.3).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TipReference:
    """Reference tip state at one time: position (m), velocity (m/s), acceleration (m/s^2)."""

    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray


def quintic(tau: float) -> tuple[float, float, float]:
    """Minimum-jerk law s(tau), ds/dtau, d2s/dtau2 for tau clipped to [0, 1]."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    t3 = t2 * tau
    s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
    ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2)
    dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2)
    return s, ds, dds


class Trajectory:
    """Interface of a tip reference trajectory."""

    def sample(self, t: float) -> TipReference:
        """Reference at time t (s)."""
        raise NotImplementedError

    def remaining(self, t_cut: float, start: Sequence[float], t_start: float) -> Trajectory:
        """Rest of the motion left at ``t_cut``, from point ``start`` (m) beginning at ``t_start`` (s)."""
        raise NotImplementedError

    @property
    def points(self) -> np.ndarray:
        """Points (m) the trajectory passes through, shape (n, 2); used for workspace checks."""
        raise NotImplementedError

    @property
    def end_time(self) -> float:
        """Time (s) after which the reference is constant."""
        raise NotImplementedError

    def point_behind(
        self, t: float, distance: float, near: Sequence[float] | None = None
    ) -> tuple[np.ndarray, float]:
        """Point of the path ``distance`` m of arc behind a start point, and the arc found (m).

        The start point is the point of the path traversed up to time t (s) nearest to
        ``near`` (m; the hold point: a tool blocked by an obstacle lags the reference), or
        the reference at t when ``near`` is None. The arc found is shorter than
        ``distance`` when the path starts closer (the path's start is returned then).
        Generic search: the reference sampled back in time in 1 ms steps, until it has not
        moved for 1 s (the path's start) or 60 s; subclasses with an explicit geometry
        override it.
        """
        h, still = 1e-3, 0
        pts = [self.sample(t).p]
        for i in range(1, 60_001):
            q = self.sample(t - i * h).p
            still = still + 1 if np.array_equal(q, pts[-1]) else 0
            if still >= 1000:
                break
            pts.append(q)
        P = np.asarray(pts)
        i0 = 0 if near is None else int(np.argmin(np.linalg.norm(P - np.asarray(near, dtype=float), axis=1)))
        arc = 0.0
        for i in range(i0, len(P) - 1):
            step = float(np.linalg.norm(P[i + 1] - P[i]))
            if arc + step >= distance and step > 0.0:
                return P[i] + (P[i + 1] - P[i]) * ((distance - arc) / step), float(distance)
            arc += step
        return P[-1].copy(), arc


class FixedPoint(Trajectory):
    """Constant reference (X, Y): the suspend reference of eq. (55)."""

    def __init__(self, point: Sequence[float], min_move_time: float = 0.5) -> None:
        self._p = np.asarray(point, dtype=float).reshape(2).copy()
        self._min_move_time = float(min_move_time)

    def sample(self, t: float) -> TipReference:
        """Reference at time t: always the point, zero velocity and acceleration."""
        return TipReference(self._p.copy(), np.zeros(2), np.zeros(2))

    def remaining(self, t_cut: float, start: Sequence[float], t_start: float) -> Trajectory:
        """Move back from ``start`` to the point with the quintic law (``min_move_time`` s)."""
        start = np.asarray(start, dtype=float).reshape(2)
        return WaypointTrajectory([start, self._p], [self._min_move_time], t_start, self._min_move_time)

    def point_behind(
        self, t: float, distance: float, near: Sequence[float] | None = None
    ) -> tuple[np.ndarray, float]:
        """A fixed point has no path behind it: the point itself, arc 0."""
        return self._p.copy(), 0.0

    @property
    def points(self) -> np.ndarray:
        """The single point, shape (1, 2)."""
        return self._p.reshape(1, 2).copy()

    @property
    def end_time(self) -> float:
        """Constant from the start: -inf."""
        return -math.inf


class BrakeToPoint(Trajectory):
    """Suspend reference with a continuous start: brake from the current reference state to rest at a point.

    Beyond the paper: eq. (55) freezes the reference at (X_c, Y_c) at once, a step of the
    reference velocity from the path's (up to 0.66 m/s) to zero that saturates the motors and
    rings the beams. Here the reference leaves the interrupted path with its position,
    velocity and acceleration at t0 (so v_eq of section 5.1 is continuous) and reaches the
    hold point at rest after ``brake_time`` s along a quintic Hermite per axis; from then on it
    is eq. (55) exactly. ``brake_time = 0`` is not allowed here (use FixedPoint).
    """

    def __init__(
        self,
        start: TipReference,
        t0: float,
        point: Sequence[float],
        brake_time: float,
        min_move_time: float = 0.5,
    ) -> None:
        if not (math.isfinite(brake_time) and brake_time > 0.0):
            raise ValueError(f"brake_time: must be > 0 s, got {brake_time}")
        self._t0, self._T = float(t0), float(brake_time)
        self._p1 = np.asarray(point, dtype=float).reshape(2).copy()
        p0 = np.asarray(start.p, dtype=float).reshape(2)
        v0 = np.asarray(start.dp, dtype=float).reshape(2) * self._T  # d/dtau
        a0 = np.asarray(start.ddp, dtype=float).reshape(2) * self._T**2
        h = self._p1 - p0
        # quintic Hermite: p(0) = p0, p'(0) = v0, p''(0) = a0, p(1) = p1, p'(1) = p''(1) = 0
        self._c = np.stack(
            [
                p0,
                v0,
                0.5 * a0,
                10 * h - 6 * v0 - 1.5 * a0,
                -15 * h + 8 * v0 + 1.5 * a0,
                6 * h - 3 * v0 - 0.5 * a0,
            ]
        )
        self._fixed = FixedPoint(self._p1, min_move_time)

    def sample(self, t: float) -> TipReference:
        """Reference at time t (s): the braking quintic, then the fixed point."""
        tau = (float(t) - self._t0) / self._T
        if tau >= 1.0:
            return self._fixed.sample(t)
        tau = max(tau, 0.0)
        c, T = self._c, self._T
        pw = np.array([1.0, tau, tau**2, tau**3, tau**4, tau**5])
        d1 = np.array([0.0, 1.0, 2 * tau, 3 * tau**2, 4 * tau**3, 5 * tau**4])
        d2 = np.array([0.0, 0.0, 2.0, 6 * tau, 12 * tau**2, 20 * tau**3])
        return TipReference(pw @ c, (d1 @ c) / T, (d2 @ c) / T**2)

    def remaining(self, t_cut: float, start: Sequence[float], t_start: float) -> Trajectory:
        """As for the fixed point: move from ``start`` back to the hold point."""
        return self._fixed.remaining(t_cut, start, t_start)

    @property
    def points(self) -> np.ndarray:
        """The hold point, shape (1, 2)."""
        return self._fixed.points

    @property
    def end_time(self) -> float:
        """Time (s) at which the reference is at rest at the hold point."""
        return self._t0 + self._T


class WaypointTrajectory(Trajectory):
    """Straight segments between waypoints, each with the quintic law (stops at every waypoint).

    ``waypoints``: (n, 2) points in m; ``durations``: n - 1 segment times in s;
    ``start_time``: when the first segment begins (s). ``min_segment_time`` (s)
    bounds the duration of a re-planned segment from below.
    """

    def __init__(
        self,
        waypoints: Sequence[Sequence[float]],
        durations: Sequence[float],
        start_time: float = 0.0,
        min_segment_time: float = 0.5,
    ) -> None:
        wp = np.asarray(waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 2 or wp.shape[0] < 2:
            raise ValueError(f"waypoints: need at least two (X, Y) points in m, got shape {wp.shape}")
        dur = np.asarray(durations, dtype=float).reshape(-1)
        if dur.shape[0] != wp.shape[0] - 1:
            raise ValueError(f"durations: need {wp.shape[0] - 1} segment times for {wp.shape[0]} waypoints")
        if not (np.all(np.isfinite(wp)) and np.all(np.isfinite(dur)) and np.all(dur > 0.0)):
            raise ValueError("waypoints/durations: must be finite, durations > 0 s")
        if not math.isfinite(start_time):
            raise ValueError("start_time: must be finite (s)")
        self._wp = wp.copy()
        self._dur = dur.copy()
        self._t0 = float(start_time)
        self._bounds = self._t0 + np.concatenate([[0.0], np.cumsum(dur)])
        self._bounds_list = self._bounds.tolist()  # for bisect (per-sample segment lookup)
        self._delta = np.diff(wp, axis=0)  # segment vectors wp[j + 1] - wp[j]
        self._min_segment_time = float(min_segment_time)

    @property
    def waypoints(self) -> np.ndarray:
        """Waypoints (m), shape (n, 2)."""
        return self._wp.copy()

    @property
    def durations(self) -> np.ndarray:
        """Segment durations (s)."""
        return self._dur.copy()

    @property
    def start_time(self) -> float:
        """Start of the first segment (s)."""
        return self._t0

    @property
    def points(self) -> np.ndarray:
        """The waypoints (m), shape (n, 2)."""
        return self._wp.copy()

    @property
    def end_time(self) -> float:
        """End of the last segment (s)."""
        return float(self._bounds[-1])

    def _segment(self, t: float) -> int:
        """Index of the segment active at t (the last one after the end)."""
        j = bisect.bisect_right(self._bounds_list, t) - 1  # = np.searchsorted(..., side="right") - 1
        return min(max(j, 0), len(self._dur) - 1)

    def sample(self, t: float) -> TipReference:
        """Reference at time t (s): quintic law along the active segment."""
        j = self._segment(t)
        T = self._dur[j]
        s, ds, dds = quintic((t - self._bounds[j]) / T)
        d = self._delta[j]
        return TipReference(self._wp[j] + s * d, (ds / T) * d, (dds / (T * T)) * d)

    def point_behind(
        self, t: float, distance: float, near: Sequence[float] | None = None
    ) -> tuple[np.ndarray, float]:
        """Point ``distance`` m of arc behind a start point along the polyline, and the arc found (m).

        Exact geometry. The start point is the projection of ``near`` (m) onto the segments
        up to the one active at time t (s), that one in full (a tool a little ahead of the
        reference projects ahead of it; the nearest projection wins, the latest segment on a
        tie), or the reference at t when ``near`` is None; from there back along its segment,
        then the earlier ones; stops at the first waypoint (arc found < distance) when the
        path is shorter behind it.
        """
        j = self._segment(t)
        p = self.sample(t).p
        if near is not None:
            q = np.asarray(near, dtype=float).reshape(2)
            best = (math.inf, j, p)
            for i in range(j, -1, -1):
                a, b = self._wp[i], self._wp[i + 1]
                d = b - a
                dd = float(d @ d)
                lam = 0.0 if dd == 0.0 else min(max(float((q - a) @ d) / dd, 0.0), 1.0)
                c = a + lam * d
                dist = float(np.linalg.norm(q - c))
                if dist < best[0] - 1e-12:
                    best = (dist, i, c)
            _, j, p = best
        arc = 0.0
        for i in range(j, -1, -1):
            a = self._wp[i]
            seg = float(np.linalg.norm(p - a))
            if arc + seg >= distance and seg > 0.0:
                return p + (a - p) * ((distance - arc) / seg), float(distance)
            arc += seg
            p = a.copy()
        return p, arc

    def remaining(self, t_cut: float, start: Sequence[float], t_start: float) -> Trajectory:
        """Rest of the path left at ``t_cut``: ``start`` -> the waypoints not yet reached.

        The first new segment goes straight from ``start`` to the end of the
        segment that was active at ``t_cut``, with the quintic law and a duration
        whose peak acceleration does not exceed the original segment's
        (5.77 d / T^2 for a distance d: T = T_seg sqrt(d_left / d_seg)), at least
        ``min_segment_time``: a resume then bends the beams no more than the
        motion it continues did (issue #23; scaling T with the distance left, as
        before, asked up to 4x the line's acceleration). Later segments keep their
        durations. When ``t_cut`` is past the end, the rest is the move from
        ``start`` to the final point.
        """
        start = np.asarray(start, dtype=float).reshape(2)
        j = self._segment(t_cut)
        rest = self._wp[j + 1 :]
        seg_len = float(np.linalg.norm(self._wp[j + 1] - self._wp[j]))
        left = float(np.linalg.norm(rest[0] - start))
        if seg_len > 0.0:
            T0 = self._dur[j] * math.sqrt(left / seg_len)
        else:
            T0 = self._dur[j]
        T0 = max(T0, self._min_segment_time)
        return WaypointTrajectory(
            np.vstack([start, rest]),
            np.concatenate([[T0], self._dur[j + 1 :]]),
            t_start,
            self._min_segment_time,
        )


def straight_line(D: float = 0.5, move_time: float = 2.0, start_time: float = 0.0) -> WaypointTrajectory:
    """Paper's reference of section 6.1: X + Y = D (eq. 56) from (D, 0) to (0, D) in ``move_time`` s."""
    if not (math.isfinite(D) and D > 0.0):
        raise ValueError(f"D: must be a positive length in m, got {D}")
    if not (math.isfinite(move_time) and move_time > 0.0):
        raise ValueError(f"move_time: must be a positive time in s, got {move_time}")
    return WaypointTrajectory([[D, 0.0], [0.0, D]], [move_time], start_time)

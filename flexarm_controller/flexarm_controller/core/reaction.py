# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Collision reactions beyond the paper's suspend (section 5.3), after Haddadin et al. (T-RO 2017).

* ``suspend``: eq. (55), hold the hold point (X_c, Y_c) of eq. (54) with the suspend law.
* ``retract``: a reflex: back the tool off along the interrupted path by ``retract_distance``
  (the point of the path that arc length behind the hold point, ``Trajectory.point_behind``;
  along the line itself for eq. 56), reached from the hold point by a quintic move in
  ``retract_time``, then held there by the suspend law. A tool or link pressed against an
  obstacle is taken off it instead of being held against it.
* ``compliant``: joint damping only (``JointDamping``), the arm yields to the obstacle.

``JointDamping`` is also the damped stop of the safety monitor (core/safety.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .smc import LawOutput
from .trajectory import Trajectory, WaypointTrajectory

REACTIONS = ("suspend", "retract", "compliant")


class JointDamping:
    """Passive joint damping: tau_1 = -d_1 dtheta_1, tau_2 = -d_2 (dtheta_2 - dtheta_1), N m.

    theta_2 is absolute (eqs. 38, 57) and motor 2 sits on link 1's tip unit, so link 1 feels
    tau_1 - tau_2 and link 2 tau_2 (eqs. 3-4): the power of the motors is
    (tau_1 - tau_2) dtheta_1 + tau_2 dtheta_2 = tau_1 dtheta_1 + tau_2 (dtheta_2 - dtheta_1).
    Each motor therefore damps its own joint's rate (motor 2: the relative rate), and the
    power is -d_1 dtheta_1^2 - d_2 (dtheta_2 - dtheta_1)^2 <= 0: the law only takes energy
    out of the arm, whatever the beams do. At the torque limit the vector is scaled (every
    component by the same factor > 0), which keeps each term dissipative.

    ``damping``: (d_1, d_2) in N m s/rad, >= 0; ``torque_limit``: N m per joint (inf allowed);
    ``idx_dtheta``: slice of the joint rates in v (eq. 11).
    """

    def __init__(self, damping: Sequence[float], torque_limit: Sequence[float], idx_dtheta: slice) -> None:
        d = np.asarray(damping, dtype=float).reshape(-1)
        if d.shape != (2,) or not np.all(np.isfinite(d)) or np.any(d < 0.0):
            raise ValueError(f"damping: need two finite values >= 0 N m s/rad, got {list(damping)}")
        self.damping = d
        self.torque_limit = np.asarray(torque_limit, dtype=float).reshape(2)
        self.idx_dtheta = idx_dtheta

    def __call__(self, v: np.ndarray) -> LawOutput:
        """Torque for the state estimate v (only its joint rates are used); zero if they are not finite."""
        w1, w2 = np.asarray(v, dtype=float)[self.idx_dtheta].tolist()
        if not (math.isfinite(w1) and math.isfinite(w2)):
            f = np.zeros(2)
            return LawOutput(f=f, f_raw=f.copy(), sigma=np.zeros(2), sigma_norm=0.0, saturated=False)
        f_raw = -self.damping * np.array([w1, w2 - w1])
        r = float((np.abs(f_raw) / self.torque_limit).max())
        f = f_raw / r if r > 1.0 else f_raw
        return LawOutput(f=f, f_raw=f_raw, sigma=np.zeros(2), sigma_norm=0.0, saturated=r > 1.0)


def retract_reference(
    path: Trajectory,
    t_path: float,
    hold: np.ndarray,
    t0: float,
    distance: float,
    duration: float,
    kinematics: Any,
    min_replan_time: float,
) -> tuple[Trajectory | None, str]:
    """Retract move: from ``hold`` (m) at t0 (s) to the path point ``distance`` m behind ``path`` at t_path.

    ``t_path``: time of the impact on the interrupted path (the onset t_c, or t_d); the point
    is searched back along the path traversed up to t_path, from the path point nearest to
    the hold point (``point_behind``: a tool blocked by an obstacle lags the reference, so
    the reference at t_path may be well past the obstacle). The move
    is one straight quintic segment of ``duration`` s (zero velocity and acceleration at both
    ends, continuous v_eq), then a fixed point. Returns (None, why) when the path gives no
    point behind (a fixed-point trajectory, an impact before the motion started) or the
    point is outside the workspace: the caller then holds the hold point (suspend).
    """
    target, arc = path.point_behind(t_path, distance, near=hold)
    if arc <= 0.0 or not np.all(np.isfinite(target)):
        return None, "retract: no path behind the hold point, holding it"
    try:
        kinematics.check_path(np.vstack([hold, target]))
    except ValueError as exc:
        return None, f"retract: target outside the workspace ({exc}), holding the hold point"
    traj = WaypointTrajectory([hold, target], [duration], t0, min_replan_time)
    note = "" if math.isclose(arc, distance) else f" (path starts {arc * 1e3:.1f} mm behind)"
    return traj, (
        f"retract to ({target[0]:.4f}, {target[1]:.4f}) m, {arc * 1e3:.1f} mm back along the path "
        f"by t = {t0 + duration:.3f} s{note}"
    )

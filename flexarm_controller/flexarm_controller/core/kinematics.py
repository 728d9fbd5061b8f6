# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Rigid two-link kinematics of section 5.1 (eqs. 37-40), with analytic derivatives.

Angles are absolute (theta2 is measured from O1X, eq. 38). The forward map is
the rigid part of eqs. (57)-(58): X = L1 cos theta1 + L2 cos theta2,
Y = L1 sin theta1 + L2 sin theta2. Reference joint velocities and accelerations
come from the Jacobian of that map (no finite differences):
theta_dot = J^-1 p_dot, theta_ddot = J^-1 (p_ddot - J_dot theta_dot).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .trajectory import TipReference


@dataclass(frozen=True)
class JointReference:
    """Reference joint angles (rad), rates (rad/s) and accelerations (rad/s^2)."""

    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray


class TwoLinkKinematics:
    """Rigid kinematics of the two-link arm with link lengths L1, L2 (m).

    ``elbow = +1`` is the branch of eqs. (37)-(38) as printed (theta1 = psi + acos(.),
    theta2 = theta1 - acos(.)); it gives theta(0.5, 0) = (0.594, -0.719) rad for
    L1 = 0.34 m, L2 = 0.29 m, the paper's initial angles 0.60 / -0.72 rad.
    ``elbow = -1`` is the mirrored branch.
    """

    def __init__(self, L1: float, L2: float, elbow: int = 1) -> None:
        if not (L1 > 0.0 and L2 > 0.0 and math.isfinite(L1) and math.isfinite(L2)):
            raise ValueError(f"link lengths must be positive and finite, got L1={L1}, L2={L2}")
        if elbow not in (1, -1):
            raise ValueError(f"elbow: must be +1 or -1, got {elbow}")
        self.L1 = float(L1)
        self.L2 = float(L2)
        self.elbow = int(elbow)
        self.reach_max = self.L1 + self.L2
        self.reach_min = abs(self.L1 - self.L2)

    # -- workspace ---------------------------------------------------------------
    def _unreachable(self, p: np.ndarray, L: float) -> ValueError:
        return ValueError(
            f"point ({p[0]:.6g}, {p[1]:.6g}) m at distance {L:.6g} m from O1 is outside the reachable "
            f"annulus |L1-L2| = {self.reach_min:.6g} m <= L <= L1+L2 = {self.reach_max:.6g} m"
        )

    def check_reachable(self, p: Sequence[float]) -> None:
        """Raise ValueError naming the point and the reach if p (m) is outside the workspace."""
        p = np.asarray(p, dtype=float).reshape(2)
        L = float(math.hypot(p[0], p[1]))
        if not (math.isfinite(L) and self.reach_min <= L <= self.reach_max):
            raise self._unreachable(p, L)

    def check_path(self, points: np.ndarray) -> None:
        """Raise ValueError if any straight segment between consecutive points leaves the workspace.

        Along a segment the distance from O1 is largest at an end and smallest
        at the point closest to O1, so those are the points checked.
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        for p in pts:
            self.check_reachable(p)
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            d = b - a
            dd = float(d @ d)
            lam = 0.0 if dd == 0.0 else min(max(-float(a @ d) / dd, 0.0), 1.0)
            self.check_reachable(a + lam * d)

    # -- maps --------------------------------------------------------------------
    def forward(self, theta: Sequence[float]) -> np.ndarray:
        """Rigid tip position (X, Y) in m for absolute angles theta (rad)."""
        t1, t2 = float(theta[0]), float(theta[1])
        return np.array(
            [self.L1 * math.cos(t1) + self.L2 * math.cos(t2), self.L1 * math.sin(t1) + self.L2 * math.sin(t2)]
        )

    def jacobian(self, theta: Sequence[float]) -> np.ndarray:
        """d(X, Y)/d(theta1, theta2), shape (2, 2), in m/rad."""
        t1, t2 = float(theta[0]), float(theta[1])
        return np.array(
            [
                [-self.L1 * math.sin(t1), -self.L2 * math.sin(t2)],
                [self.L1 * math.cos(t1), self.L2 * math.cos(t2)],
            ]
        )

    def inverse(self, p: Sequence[float]) -> np.ndarray:
        """Joint angles (rad) of the tip point p = (X, Y) in m, eqs. (37)-(40).

        Raises ValueError if p is outside the annulus |L1-L2| <= L <= L1+L2.
        """
        p = np.asarray(p, dtype=float).reshape(2)
        X, Y = p.tolist()
        L = math.hypot(X, Y)  # eq. (39)
        if not (math.isfinite(L) and self.reach_min <= L <= self.reach_max) or L == 0.0:
            raise self._unreachable(p, L)
        psi = math.atan2(Y, X)  # eq. (40), quadrant-correct
        L1, L2 = self.L1, self.L2
        a = math.acos(min(1.0, max(-1.0, (L * L + L1 * L1 - L2 * L2) / (2.0 * L * L1))))  # eq. (37)
        b = math.acos(min(1.0, max(-1.0, (L * L - L1 * L1 - L2 * L2) / (2.0 * L1 * L2))))  # eq. (38)
        t1 = psi + self.elbow * a
        t2 = t1 - self.elbow * b
        return np.array([t1, t2])

    def joint_reference(self, ref: TipReference) -> JointReference:
        """Reference angles, rates and accelerations for a tip reference (section 5.1).

        Raises ValueError if the point is unreachable, or at a singular
        configuration (arm stretched or folded) while the reference moves.
        """
        theta = self.inverse(ref.p)
        t1, t2 = theta.tolist()
        s1, c1, s2, c2 = math.sin(t1), math.cos(t1), math.sin(t2), math.cos(t2)
        L1, L2 = self.L1, self.L2
        det = L1 * L2 * math.sin(t2 - t1)
        dp = np.asarray(ref.dp, dtype=float)
        ddp = np.asarray(ref.ddp, dtype=float)
        moving = bool(np.count_nonzero(dp) or np.count_nonzero(ddp))  # a rate or acceleration != 0 (or NaN)
        if abs(det) < 1e-6 * L1 * L2:  # |sin(theta2 - theta1)| below acos resolution near +-1
            if moving:
                raise ValueError(
                    f"point ({ref.p[0]:.6g}, {ref.p[1]:.6g}) m: singular configuration "
                    f"(L = L1+L2 or |L1-L2|), the joint rates of a moving reference are unbounded"
                )
            return JointReference(theta, np.zeros(2), np.zeros(2))
        # J^-1 = (1/det) [[L2 c2, L2 s2], [-L1 c1, -L1 s1]]
        jinv = np.array([[L2 * c2 / det, L2 * s2 / det], [-L1 * c1 / det, -L1 * s1 / det]])
        dtheta = jinv.dot(dp)
        w1, w2 = dtheta.tolist()
        jdot_dtheta = np.array(
            [-L1 * c1 * w1 * w1 - L2 * c2 * w2 * w2, -L1 * s1 * w1 * w1 - L2 * s2 * w2 * w2]
        )
        ddtheta = jinv.dot(ddp - jdot_dtheta)
        return JointReference(theta, dtheta, ddtheta)

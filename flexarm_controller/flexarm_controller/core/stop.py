# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Stops within a beam-deflection budget (beyond the paper's suspend, section 5.3; issue #23).

Eq. (55) freezes the reference at the hold point (X_c, Y_c) at once; the law that holds it then
brakes the arm from up to 0.66 m/s (the line's peak tool speed) at the torque limit, and that
stop alone bends beam 1 by 12-16 % of l1 (measured, N = 6 truth), far outside the small-deflection
model of eqs. (1)-(2) (design.md, "range of the model"). Here every stop the controller commands
-- the suspend of a collision or of a request, the retract, the compliant reaction, the safety
stop -- follows a **deflection-constrained optimal reference**: a tool-point reference r(t) that
the hold LQR (core/hold.py, gain K) tracks, designed by a quadratic programme on the predicted
closed loop: the filter's own model (flexarm_sim, N modes) linearised at rest in the arm's
configuration, one RK4 step of Delta t per sample (eqs. 15-17), f = -K (v - v_eq(r)) with v_eq the
rigid inverse kinematics of r (eqs. 37-40, linearised). Over the stop's horizon:

    min_a   sum_k [ w_p |p(k) - p*|^2 + w_t |r(k) - p(k)|^2 ] + w_s sum_j |a_j - a_{j-1}|^2
            + w_r sum_{k >= k_end - 0.1 s} [ |r(k) - p*|^2 + |dr/dt|^2 + |dp/dt|^2 + |rates|^2 ]
    s.t.    |u_i(l_i, k)| <= b_plan l_i + s_1        (every 5 ms from 20 ms on)
            |f(k)| <= torque_limit + s_2,  |a_j| <= a_max,  s >= 0 (exact penalty on s)

* a: the reference's acceleration, piecewise constant over blocks of ``block`` s; r starts on
  the reference the arm was following (the interrupted path: v_eq is continuous);
* p(k), u_i(l_i, k), f(k): the tool point (eqs. 57-58), the guided-end deflection of each beam
  (eq. 8; where |u_i| peaks for the modes a stop excites) and the torque of the predicted closed
  loop, linear in the estimate v̂ at the plan's start and in a;
* p*: the stop's target -- the hold point (suspend), the retract point (retract); none for the
  safety stop and the compliant reaction (w_p = 0: the reference comes to rest anywhere);
* the w_t term keeps the reference where the closed loop can follow it (without it the
  programme leads the arm with references it cannot track);
* b_plan = (1 - model_margin) x deflection_budget: the plan keeps ``model_margin`` of the budget
  for what the filter's model does not know (the modes it leaves out, parameter error). The
  first 20 ms of a plan are fixed by the state it starts from and are not constrained: an excess
  there would otherwise relax the whole plan through the slack.

The controller (core/controller.py) plans a stop when it begins and plans it again every
``replan_period`` from the newest estimate until its end, k_end = start + ``horizon`` (a
shrinking horizon: every plan is at rest at the target by the same k_end), then the usual law
holds the target. After a collision the arm first coasts ``coast_time`` with zero torque,
because the estimate of the first 20-30 ms after an impact carries the impact in its beam states.
A first plan that predicts more than the whole budget finds the arm already out of the model's
range (a hit the model cannot carry): the controller then stops with the usual law at once.

Why a reference and not a torque plan: a torque sequence planned on the model (tried first)
rides the deflection constraint with bang-bang blocks that ring the modes the model lacks, and
it is open loop between plans; the hold LQR damps the beam modes the whole time (closed-loop
poles 6 and 9 Hz at zeta ~0.3), so the predicted closed loop is well damped and the next plan
continues the last one instead of contradicting it.

The dynamics of the horizontal arm depend on the relative angle theta2 - theta1 only (no gravity;
eqs. 1-4 are invariant under a common rotation), so a programme is built once per relative angle
on a grid (``linearization_step``; measured: a linearisation 0.1 rad away changes a stop's peak
deflection by +0.03 points) and the state is rotated into it. The grid covering the trajectory is
built at start-up (8 programmes for the paper's line, ~40 ms); a stop at another relative angle
builds its entry then (once, ~5 ms).

Measured (issue #23; docs/design.md has the comparisons): a commanded suspend at any time of the
line on an N = 6 truth with E, tip masses +-6-10 %: beam peaks 4.2-4.4 %, tool within 2 mm of the
hold point from +0.5 s (braking at the torque limit: 8.8-14.6 %); the shipped mismatch campaign's
140 in-range hits: hold error p95 2.7 mm, none taken past 5 % by the reaction. QP (60 variables,
~600 rows, quadprog's Goldfarb-Idnani dual active set): 0.5 ms median, 3.3 ms p95 per plan.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import quadprog

from .hold import tip_jacobian, tip_velocity_jacobian
from .trajectory import FixedPoint, TipReference, Trajectory

#: how a stop brakes: ``budget`` (this module) or ``torque_limit`` (the law at once, as before)
STOP_METHODS = ("budget", "torque_limit")

#: weights of the programme (tool error in mm, velocities in mm/s, reference acceleration in m/s^2)
_W_TOOL = 30.0  # tool error to the target at every tool check
_W_SMOOTH = 1e3  # |a_j - a_{j-1}|^2 (and a_0 against the reference's acceleration at the start)
_W_ACC = 1.0  # |a_j|^2
_W_TRACK = 100.0  # |r(k) - p(k)|^2 (mm^2): the reference stays where the closed loop can follow it
_W_REST = 10.0  # over the last _END_TIME: reference and tool at rest (mm/s)^2, reference on the target
_W_RATE = 1e-3  # every rate state (modal rates, joint rates x L1, mm/s): no hidden motion
_W_FREE = 1.0  # no target: the tool velocity (mm/s)^2 over the horizon
_SLACK_LINEAR = 1e8  # per unit of the plan's budget / of the torque limit: an exact penalty
_SLACK_QUAD = 1e-6
_END_TIME = 0.1  # s
#: the first checks of a plan are (nearly) fixed by the state it starts from: the budget binds
#: from here on, so that an excess the plan cannot undo does not relax the rest of it
_CONSTRAIN_FROM = 0.02  # s
_A_MAX = 10.0  # m/s^2, bound of the reference's acceleration (the line's peak is 1.0)
#: check periods: deflection and torque every 5 ms, tool every 10 ms (the first modes are 3-10 Hz)
_DEFLECTION_CHECK = 0.005
_TOOL_CHECK = 0.010
#: points along each beam (fractions of l_i) whose deflection the plan bounds: the guided tip, where
#: |u_i| peaks for the modes a stop excites (bounding l_i / 2 as well changed no measured peak)
_DEFLECTION_POINTS = (1.0,)
#: no programme within this of the stretched (theta2 - theta1 = 0) or folded (pi) arm: the rigid
#: inverse kinematics the plan linearises (det J = L1 L2 sin(theta2 - theta1)) is singular there
_SINGULAR_MARGIN = 0.05  # rad


class StopUnavailable(ValueError):
    """No budgeted stop can be planned here (the arm at a kinematic singularity)."""


@dataclass(frozen=True)
class StopSettings:
    """Settings of the budgeted stop (SI units)."""

    deflection_budget: float  # max |u_i| / l_i the stops keep to (-)
    model_margin: float  # share of the budget left to model error (-), [0, 1)
    horizon: float  # s
    block: float  # s, reference-acceleration blocks
    torque_limit: tuple[float, float]  # N m

    @property
    def plan_budget(self) -> float:
        """The deflection ratio the plan itself may use: (1 - model_margin) x deflection_budget."""
        return (1.0 - self.model_margin) * self.deflection_budget


def _rotation(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


def _condense(S: np.ndarray, Ba: np.ndarray, H: int, blk: int, samples: dict[str, np.ndarray]) -> dict:
    """Prediction s_k = Phi_k s_0 + G_k a (a piecewise constant over blocks) at the given samples."""
    ns, na = S.shape[0], Ba.shape[1]
    nb = -(-H // blk)
    Phi, G = np.eye(ns), np.zeros((ns, na * nb))
    want = {int(k) for ks in samples.values() for k in ks}
    out: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for k in range(1, H + 1):
        j = (k - 1) // blk
        Phi = S @ Phi
        G = S @ G
        G[:, na * j : na * j + na] += Ba
        if k in want:
            out[k] = (Phi.copy(), G.copy())
    return out


class _Programme:
    """The condensed QP of one relative angle (module docstring)."""

    def __init__(self, model: Any, settings: StopSettings, K: np.ndarray, relative_angle: float) -> None:
        m = model
        n, N, dt = int(m.n_state), int(m.n_modes), float(m.dt)
        self.n, self.dt = n, dt
        self.relative_angle = float(relative_angle)
        self.H = H = max(1, int(round(settings.horizon / dt)))
        self.blk = blk = max(1, int(round(settings.block / dt)))
        self.nb = nb = -(-H // blk)
        self.nv = nv = 2 * nb
        self.idx_theta = m.idx_theta
        self.x_lin = np.asarray(m.state(theta=(0.0, self.relative_angle)), dtype=float)
        A, B = m.linearize(self.x_lin, discrete=True)  # one RK4 step (eqs. 15-17)
        Jp = tip_jacobian(m, self.x_lin)  # eqs. (57)-(58) linearised
        Jv = tip_velocity_jacobian(m, self.x_lin, Jp)
        self.tool_lin = np.asarray(m.tip_position(self.x_lin), dtype=float).reshape(2)
        # rigid inverse kinematics linearised (eqs. 37-40): theta = J^-1 dp, dtheta = J^-1 dv
        L1, L2, r = float(m.L1), float(m.L2), self.relative_angle
        Jr = np.array([[0.0, -L2 * math.sin(r)], [L1, L2 * math.cos(r)]])
        Jri = np.linalg.inv(Jr)
        E = np.zeros((n, 4))  # v_eq = E [dp; dv] (section 5.1: beams 0, rigid joint reference)
        E[m.idx_theta, 0:2] = Jri
        E[m.idx_dtheta, 2:4] = Jri
        # closed loop with the reference as augmented state s = [x; dp; dv]
        I2 = np.eye(2)
        S = np.zeros((n + 4, n + 4))
        S[:n, :n] = A - B @ K
        S[:n, n:] = B @ K @ E
        S[n : n + 2, n : n + 2] = I2
        S[n : n + 2, n + 2 :] = dt * I2
        S[n + 2 :, n + 2 :] = I2
        Ba = np.zeros((n + 4, 2))
        Ba[n : n + 2] = 0.5 * dt * dt * I2
        Ba[n + 2 :] = dt * I2
        self.S, self.Ba = S, Ba
        step_d = max(1, int(round(_DEFLECTION_CHECK / dt)))
        step_t = max(1, int(round(_TOOL_CHECK / dt)))
        k_from = max(step_d, int(round(_CONSTRAIN_FROM / dt)))
        kd, kt = np.arange(k_from, H + 1, step_d), np.arange(step_t, H + 1, step_t)
        pred = _condense(S, Ba, H, blk, {"d": kd, "t": kt})
        # output rows on s
        lengths = (m.params.link_length1, m.params.link_length2)
        u0 = np.arange(n)[m.idx_u][0]
        drows = []
        for i in range(2):
            for frac in _DEFLECTION_POINTS:
                row = np.zeros(n + 4)
                row[u0 + i * N : u0 + (i + 1) * N] = np.asarray(m.modes[i].phi(frac * lengths[i])).reshape(N)
                drows.append(row / (settings.plan_budget * lengths[i]))
        Dsel = np.array(drows)
        self.beam_of_row = np.repeat([0, 1], len(_DEFLECTION_POINTS))
        lim = np.asarray(settings.torque_limit, dtype=float).reshape(2)
        lim = np.where(np.isfinite(lim), lim, 1e6)
        Fsel = np.hstack([-K, K @ E]) / lim[:, None]  # f = -K (x - E r), in units of the limit
        Psel = 1e3 * np.hstack([Jp, np.zeros((2, 4))])  # tool (mm)
        self.Psel = Psel
        Vsel = 1e3 * np.hstack([Jv, np.zeros((2, 4))])  # tool velocity (mm/s)
        i_du, i_dth = np.arange(n)[m.idx_du], np.arange(n)[m.idx_dtheta]
        Rsel = np.zeros((len(i_du) + 2, n + 4))  # rate states (mm/s)
        Rsel[np.arange(len(i_du)), i_du] = 1e3
        Rsel[len(i_du) + np.arange(2), i_dth] = 1e3 * L1
        Qsel = np.zeros((4, n + 4))  # the reference: position (mm) and velocity (mm/s)
        Qsel[:, n:] = 1e3 * np.eye(4)

        def stack(sel: np.ndarray, ks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return (
                np.vstack([sel @ pred[int(k)][0] for k in ks]),
                np.vstack([sel @ pred[int(k)][1] for k in ks]),
            )

        self.D_phi, self.D_g = stack(Dsel, kd)
        self.F_phi, self.F_g = stack(Fsel, kd)
        self.P_phi, self.P_g = stack(Psel, kt)
        self.V_phi, self.V_g = stack(Vsel, kt)
        self.R_phi, self.R_g = stack(Rsel, kt)
        self.Q_phi, self.Q_g = stack(Qsel, kt)
        Tsel = np.zeros((2, n + 4))  # reference minus tool (mm)
        Tsel[:, n : n + 2] = 1e3 * np.eye(2)
        Tsel[:, :n] = -1e3 * Jp
        self.T_phi, self.T_g = stack(Tsel, kt)
        self.kt, self.kd = kt, kd
        self.n_rows_per_check = Dsel.shape[0]
        self._end_rows = max(1, int(round(_END_TIME / (step_t * dt))))  # tool checks in the rest window
        # smoothness of a: block j - 1 -> j, block 0 against the reference's acceleration before
        Dd = np.eye(nv)
        for j in range(1, nb):
            Dd[2 * j : 2 * j + 2, 2 * j - 2 : 2 * j] = -I2
        self._base = _W_SMOOTH * Dd.T @ Dd + _W_ACC * np.eye(nv) + _W_TRACK * self.T_g.T @ self.T_g
        self._hessians: dict[tuple[int, bool], np.ndarray] = {}
        # constraints C^T z >= b (quadprog): deflection (slack 0) and torque (slack 1), both sides
        rd, rf = self.D_g.shape[0], self.F_g.shape[0]
        Cz = np.vstack([-self.D_g, self.D_g, -self.F_g, self.F_g, np.zeros((2, nv)), np.eye(nv), -np.eye(nv)])
        Cs = np.zeros((Cz.shape[0], 2))
        Cs[: 2 * rd, 0] = 1.0
        Cs[2 * rd : 2 * rd + 2 * rf, 1] = 1.0
        Cs[2 * rd + 2 * rf : 2 * rd + 2 * rf + 2, :] = np.eye(2)
        self.C = np.ascontiguousarray(np.hstack([Cz, Cs]).T)
        self._a_bounds = np.full(2 * nv, -_A_MAX)

    @staticmethod
    def _hessian(Pz: np.ndarray) -> np.ndarray:
        nv = Pz.shape[0]
        P = np.zeros((nv + 2, nv + 2))
        P[:nv, :nv] = 0.5 * (Pz + Pz.T)
        P[nv:, nv:] = _SLACK_QUAD * np.eye(2)
        return P

    def _weights(self, end: int, free: bool) -> dict[str, np.ndarray]:
        """Per-row weights for a stop that must be at rest from tool check ``end`` on (index)."""
        nt = len(self.kt)
        rest = np.arange(nt) >= max(0, end - self._end_rows)
        rows_r = self.R_g.shape[0] // nt
        return {
            "tool": np.repeat(np.full(nt, 0.0 if free else _W_TOOL), 2),
            "vel": np.repeat(np.where(rest, _W_REST, 0.0), 2) + (_W_FREE if free else 0.0),
            "rate": np.repeat(np.where(rest, _W_REST, _W_RATE), rows_r),
            "ref_pos": np.repeat(np.where(rest & (not free), _W_REST, 0.0), 4)
            * np.tile([1.0, 1.0, 0, 0], nt),
            "ref_vel": np.repeat(np.where(rest, _W_REST, 0.0), 4) * np.tile([0, 0, 1.0, 1.0], nt),
        }

    def _hessian_for(self, end: int, free: bool) -> np.ndarray:
        key = (end, free)
        P = self._hessians.get(key)
        if P is None:
            w = self._weights(end, free)
            Pz = (
                self._base
                + (self.P_g.T * w["tool"]) @ self.P_g
                + (self.V_g.T * w["vel"]) @ self.V_g
                + (self.R_g.T * w["rate"]) @ self.R_g
                + (self.Q_g.T * (w["ref_pos"] + w["ref_vel"])) @ self.Q_g
            )
            P = self._hessians[key] = self._hessian(Pz)
        return P

    def solve(
        self, s0: np.ndarray, target: np.ndarray | None, a_prev: np.ndarray, end: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Reference accelerations (nb, 2) and the slack (2,) from the augmented start state s0.

        ``target``: the tool target as a deviation from the linearisation's tool (m, rotated
        frame), None for a stop to rest; ``a_prev``: the reference's acceleration before (m/s^2);
        ``end``: the sample (from the start) by which the stop is to be at rest (default: the
        horizon; a replan of a stop in progress keeps the stop's own end: a shrinking horizon).
        """
        nv = self.nv
        end_check = len(self.kt) if end is None else int(np.searchsorted(self.kt, min(end, self.H)))
        free = target is None
        P = self._hessian_for(end_check, free)
        w = self._weights(end_check, free)
        q = np.zeros(nv + 2)
        g = self.R_g.T @ (w["rate"] * (self.R_phi @ s0)) + self.V_g.T @ (w["vel"] * (self.V_phi @ s0))
        g += _W_TRACK * self.T_g.T @ (self.T_phi @ s0)
        ref = self.Q_phi @ s0
        if free:
            g += self.Q_g.T @ (w["ref_vel"] * ref)
        else:
            t4 = np.tile(np.r_[1e3 * np.asarray(target, dtype=float), 0.0, 0.0], len(self.kt))
            g += self.Q_g.T @ ((w["ref_pos"] + w["ref_vel"]) * (ref - t4))
            cpos = self.P_phi @ s0 - np.tile(1e3 * np.asarray(target, dtype=float), len(self.kt))
            g += self.P_g.T @ (w["tool"] * cpos)
        q[:nv] = g
        q[:2] -= _W_SMOOTH * np.asarray(a_prev, dtype=float)
        q[nv:] = _SLACK_LINEAR
        d0, f0 = self.D_phi @ s0, self.F_phi @ s0
        b = np.concatenate([d0 - 1.0, -1.0 - d0, f0 - 1.0, -1.0 - f0, np.zeros(2), self._a_bounds])
        x = quadprog.solve_qp(P, -q, self.C, b)[0]
        return x[:nv].reshape(self.nb, 2), x[nv:]


class StopPlan(Trajectory):
    """One planned stop: the reference of its horizon, then the target at rest (a Trajectory).

    ``k0``: the sample the plan starts at; ``target``: tool target (m) or None (the reference
    comes to rest where the plan ends it); ``predicted_peak``: the plan's peak deflection ratio per
    beam (linear closed loop); ``predicted_travel``: largest predicted tool distance from its
    position at the start (m); ``slack``: how far past the plan's budget (units of it) and past
    the torque limit (units of it) the programme had to go; ``solve_ms``: the programme's time.
    """

    def __init__(
        self,
        prog: _Programme,
        k0: int,
        dt: float,
        rotation: float,
        s0: np.ndarray,
        a: np.ndarray,
        slack: np.ndarray,
        target: np.ndarray | None,
        plan_budget: float,
        solve_ms: float,
    ) -> None:
        self.k0, self.dt, self.target = int(k0), float(dt), target
        self.samples = prog.H
        self.slack, self.solve_ms = slack, float(solve_ms)
        # the reference per sample: piecewise-constant acceleration integrated exactly
        z = a.reshape(-1)
        acc = np.repeat(a, prog.blk, axis=0)[: prog.H]
        v = s0[prog.n + 2 :] + np.vstack([np.zeros(2), np.cumsum(acc, axis=0) * dt])
        p = s0[prog.n : prog.n + 2] + np.vstack(
            [np.zeros(2), np.cumsum(v[:-1] * dt + 0.5 * acc * dt * dt, axis=0)]
        )
        R = _rotation(rotation)
        self._p = (p + prog.tool_lin) @ R.T  # base frame, m
        self._v = v @ R.T
        self._a = np.vstack([acc, np.zeros((1, 2))]) @ R.T
        self.end_point = self._p[-1].copy()
        self._fixed = FixedPoint(self.end_point)
        defl = np.abs(prog.D_phi @ s0 + prog.D_g @ z).reshape(-1, prog.n_rows_per_check) * plan_budget
        self.predicted_peak = np.array([defl[:, prog.beam_of_row == i].max() for i in (0, 1)])
        tool = (prog.P_phi @ s0 + prog.P_g @ z).reshape(-1, 2) * 1e-3  # deviation from tool_lin
        tool0 = prog.Psel[:, : prog.n] @ s0[: prog.n] * 1e-3
        self.predicted_travel = float(np.max(np.linalg.norm(tool - tool0, axis=1))) if len(tool) else 0.0

    @property
    def end_sample(self) -> int:
        """First sample after the plan's horizon."""
        return self.k0 + self.samples

    def active(self, k: int) -> bool:
        """Sample k is inside the plan's horizon."""
        return self.k0 <= k < self.end_sample

    def acceleration_at(self, k: int) -> np.ndarray:
        """The reference's acceleration over sample k (m/s^2, base frame)."""
        i = min(max(k - self.k0, 0), self.samples)
        return self._a[i]

    def sample(self, t: float) -> TipReference:
        """Reference at time t (s)."""
        i = int(round(t / self.dt)) - self.k0
        if i >= self.samples:
            return self._fixed.sample(t)
        i = max(i, 0)
        return TipReference(self._p[i].copy(), self._v[i].copy(), self._a[i].copy())

    def remaining(self, t_cut: float, start: Sequence[float], t_start: float) -> Trajectory:
        """As for the fixed point it ends at."""
        return self._fixed.remaining(t_cut, start, t_start)

    @property
    def points(self) -> np.ndarray:
        """Where the reference rests at the end, shape (1, 2)."""
        return self._fixed.points

    @property
    def end_time(self) -> float:
        """Time the reference comes to rest (s)."""
        return self.end_sample * self.dt

    def point_behind(
        self, t: float, distance: float, near: Sequence[float] | None = None
    ) -> tuple[np.ndarray, float]:
        """No path behind a stop: its rest point, arc 0."""
        return self._fixed.point_behind(t, distance, near)


class BudgetedStop:
    """Plans stops within the deflection budget (module docstring) for one model.

    ``gain``: the hold LQR's state-feedback gain K (2, n) that tracks the planned reference;
    ``relative_angles``: theta2 - theta1 (rad) the stops are expected at (the trajectory's),
    whose programmes are built now; ``linearization_step``: grid of relative angles (rad).
    """

    def __init__(
        self,
        model: Any,
        settings: StopSettings,
        gain: np.ndarray,
        relative_angles: Iterable[float] = (),
        linearization_step: float = 0.1,
    ) -> None:
        s = settings
        if not (math.isfinite(s.deflection_budget) and 0.0 < s.deflection_budget < 1.0):
            raise ValueError(f"deflection_budget: must be in (0, 1), got {s.deflection_budget}")
        if not (math.isfinite(s.model_margin) and 0.0 <= s.model_margin < 1.0):
            raise ValueError(f"stop_model_margin: must be in [0, 1), got {s.model_margin}")
        if not (math.isfinite(s.horizon) and s.horizon >= 10 * model.dt):
            raise ValueError(f"stop_horizon: must be >= 10 samples ({10 * model.dt} s), got {s.horizon}")
        if not (math.isfinite(s.block) and 0.0 < s.block <= s.horizon):
            raise ValueError(f"stop_block: must be within (0, stop_horizon], got {s.block}")
        self.model = model
        self.settings = settings
        self.K = np.ascontiguousarray(np.asarray(gain, dtype=float).reshape(2, int(model.n_state)))
        self.step = float(linearization_step)
        self._programmes: dict[int, _Programme] = {}
        self.built_late = 0
        for r in relative_angles:
            try:
                self._programme(float(r))
            except StopUnavailable:
                pass  # a motion through the singularity: a stop there falls back (controller)
        self.built_late = 0  # programmes built at a stop (outside the start-up grid)

    @property
    def grid(self) -> list[float]:
        """Relative angles (rad) with a programme built."""
        return sorted(b * self.step for b in self._programmes)

    def _programme(self, relative_angle: float) -> _Programme:
        b = int(round(relative_angle / self.step))
        prog = self._programmes.get(b)
        if prog is None:
            if abs(math.sin(b * self.step)) < math.sin(_SINGULAR_MARGIN):
                raise StopUnavailable(
                    f"relative angle {relative_angle:.3f} rad: the arm is (nearly) stretched or folded, "
                    "where the tool-point stop is singular"
                )
            prog = _Programme(self.model, self.settings, self.K, b * self.step)
            self._programmes[b] = prog
            self.built_late += 1
        return prog

    def plan(
        self,
        k0: int,
        v_hat: np.ndarray,
        reference: TipReference,
        target: Sequence[float] | None,
        end: int | None = None,
    ) -> StopPlan:
        """The stop from the estimate v̂ of sample k0 to ``target`` (tool point, m; None: to rest).

        ``reference``: the reference the arm was following (position, velocity, acceleration in
        the base frame); the stop's reference continues from it. ``end``: the sample index by
        which the stop is to be at rest (default: k0 + horizon).
        """
        prog, rot, Rt, s0 = self._start(v_hat, reference)
        tgt = None if target is None else np.asarray(target, dtype=float).reshape(2)
        t_rel = None if tgt is None else Rt @ tgt - prog.tool_lin
        t = time.perf_counter()
        a, slack = prog.solve(
            s0, t_rel, Rt @ np.asarray(reference.ddp, dtype=float), None if end is None else end - k0
        )
        ms = 1e3 * (time.perf_counter() - t)
        return StopPlan(prog, k0, float(self.model.dt), rot, s0, a, slack, tgt, self.settings.plan_budget, ms)

    def _start(
        self, v_hat: np.ndarray, reference: TipReference
    ) -> tuple[_Programme, float, np.ndarray, np.ndarray]:
        """The programme of v̂'s relative angle, the rotation into it and the augmented start state."""
        m = self.model
        v = np.asarray(v_hat, dtype=float).reshape(int(m.n_state))
        th = v[m.idx_theta]
        prog = self._programme(float(th[1] - th[0]))
        rot = float(th[0] - prog.x_lin[m.idx_theta][0])  # rotate so that theta1 = theta1 of x_lin
        Rt = _rotation(-rot)
        vr = v.copy()
        vr[m.idx_theta] = th - rot
        s0 = np.concatenate(
            [
                vr - prog.x_lin,
                Rt @ np.asarray(reference.p, dtype=float) - prog.tool_lin,
                Rt @ np.asarray(reference.dp, dtype=float),
            ]
        )
        return prog, rot, Rt, s0

    def predict(self, k0: int, v_hat: np.ndarray, reference: Trajectory) -> tuple[np.ndarray, float]:
        """What the hold LQR does following ``reference`` from v̂ of sample k0 (the usual law's stop).

        The same linear closed loop as the plans, the reference given instead of optimised (its
        acceleration averaged over each block). Returns the predicted peak deflection ratio per
        beam, from ``_CONSTRAIN_FROM`` on, and the peak torque in units of the torque limit (> 1:
        the law would saturate, where the linear prediction no longer holds).
        """
        t0 = k0 * float(self.model.dt)
        prog, _, Rt, s0 = self._start(v_hat, reference.sample(t0))
        blk_s = prog.blk * prog.dt
        a = np.concatenate([Rt @ reference.sample(t0 + (j + 0.5) * blk_s).ddp for j in range(prog.nb)])
        d = np.abs(prog.D_phi @ s0 + prog.D_g @ a).reshape(-1, prog.n_rows_per_check)
        f = np.abs(prog.F_phi @ s0 + prog.F_g @ a)
        peak = np.array([d[:, prog.beam_of_row == i].max() for i in (0, 1)]) * self.settings.plan_budget
        return peak, float(f.max())


def relative_angles_of(trajectory: Any, kinematics: Any, dt: float = 0.01) -> list[float]:
    """theta2 - theta1 (rad) along a trajectory's reference (IK of eqs. 37-40), sampled every dt s."""
    t0 = getattr(trajectory, "start_time", 0.0)
    t1 = trajectory.end_time
    if not math.isfinite(t1):
        t1 = t0
    t0 = t0 if math.isfinite(t0) else t1
    out = []
    for t in np.arange(t0, t1 + dt, dt):
        th = kinematics.inverse(trajectory.sample(float(t)).p)
        out.append(float(th[1] - th[0]))
    return out

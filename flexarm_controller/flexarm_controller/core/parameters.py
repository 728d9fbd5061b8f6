# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The ``smc`` node's parameter table: type, default, unit, rule and description per key.

The one place these are written (``config/smc.yaml``, the commented parameter file with the
measurements behind each default, is kept equal by a test; docs/parameters.md is generated
with ``flexarm params --markdown``). Rules across keys (waypoints against segment times, the
retract inside the envelope, ...) are checked after the table by ``config.validate``.
"""

from __future__ import annotations

from flexarm_sim.core.parameter_table import Param

from .design import LINEARIZATIONS
from .reaction import REACTIONS
from .stop import STOP_METHODS
from .supervisor import RESUME_FROM

TRAJECTORY_KINDS = ("line", "point", "waypoints")
#: laws that can hold the suspend point: the tool-point LQR (core/hold.py) or the paper's law (53)
SUSPEND_LAWS = ("lqr", "smc")

#: q1..q12 of the cost functional (48) (smc.yaml explains the departures from section 6.1).
Q_DEFAULTS = (50.0, 1000.0, 0.5, 0.01, 500.0, 1000.0, 0.5, 0.01, 10.0, 5e5, 10.0, 5e5)
_Q_MEANING = {
    1: "Theta1 = q1 I + q3 Psi1: beam-1 rates du1",
    2: "Theta2 = q2 I + q4 Psi1: beam-1 displacements u1",
    3: "curvature weight of du1 (Psi1)",
    4: "curvature weight of u1 (Psi1)",
    5: "Theta3 = q5 I + q7 Psi2: beam-2 rates du2",
    6: "Theta4 = q6 I + q8 Psi2: beam-2 displacements u2",
    7: "curvature weight of du2 (Psi2)",
    8: "curvature weight of u2 (Psi2)",
    9: "joint-1 rate error",
    10: "joint-1 angle error",
    11: "joint-2 rate error",
    12: "joint-2 angle error",
}
_RECOVERY_Q = (1e4, 1000.0, 0.5, 0.01, 1e4, 1000.0, 0.5, 0.01, 1e5, 5e6, 1e5, 5e6)


def _p(name: str, type_: str, default: object, description: str, unit: str = "", **rule: object) -> Param:
    return Param(name, type_, default, description, unit, **rule)  # type: ignore[arg-type]


#: Declared parameters of the smc node, in declaration order.
SMC_PARAMETERS: tuple[Param, ...] = (
    *(
        _p(f"q{i}", "double", Q_DEFAULTS[i - 1], f"q{i} of eq. (48): {_Q_MEANING[i]}", ge=0.0)
        for i in range(1, 13)
    ),
    _p("F", "double", 100.0, "nonlinear gain of eq. (53); its sign must match S B_e (eq. 51)", "N m"),
    _p("delta", "double", 100.0, "boundary-layer constant of eq. (53), units of sigma", gt=0.0),
    _p(
        "torque_limit",
        "double_array",
        (20.0, 20.0),
        "|tau1|, |tau2| limits; commands clipped, counted",
        "N m",
        gt=0.0,
        size=2,
        allow_inf=True,
    ),
    _p("modes", "int", 2, "N: modes per link of the design model (as the estimator's)", ge=1, le=12),
    _p(
        "dt",
        "double",
        1e-3,
        "Delta t of the model (eq. 15); the plant's and ukf's (the launcher passes it)",
        "s",
        gt=0.0,
        le=0.1,
    ),
    _p("arm_params_file", "string", "", "arm parameter YAML; empty: flexarm_sim's default"),
    _p(
        "linearization",
        "string",
        "start",
        "linearisation point of A_e, B_e (eq. 44): zero (A(0)), start "
        "(the trajectory's start), angles (linearization_angles)",
        one_of=LINEARIZATIONS,
    ),
    _p("linearization_angles", "double_array", (0.0, 0.0), "angles of linearization = angles", "rad", size=2),
    _p("elbow", "int", 1, "IK branch of eqs. (37)-(38): +1 as printed, -1 mirrored", one_of=(1, -1)),
    _p(
        "initial_theta1",
        "double",
        0.60,
        "expected initial theta1 (section 6.1): checked against the trajectory's start",
        "rad",
    ),
    _p("initial_theta2", "double", -0.72, "expected initial theta2", "rad"),
    _p(
        "trajectory_kind",
        "string",
        "line",
        "line (eq. 56), point (fixed reference) or waypoints",
        one_of=TRAJECTORY_KINDS,
    ),
    _p("trajectory_D", "double", 0.5, "D of the line X + Y = D from (D, 0) to (0, D) (eq. 56)", "m", gt=0.0),
    _p("move_time", "double", 2.0, "duration of the line (quintic minimum-jerk time law)", "s", gt=0.0),
    _p("start_time", "double", 0.0, "time after the first sample (t0) at which the motion starts", "s"),
    _p("trajectory_point", "double_array", (0.5, 0.0), "reference of kind point", "m", size=2),
    _p(
        "trajectory_waypoints",
        "double_array",
        (0.5, 0.0, 0.3, 0.3, 0.0, 0.5),
        "flat X0, Y0, X1, Y1, ... of kind waypoints (>= 2 points)",
        "m",
    ),
    _p("segment_times", "double_array", (1.0, 1.0), "one duration per waypoint segment", "s", gt=0.0),
    _p("suspend_on_collision", "bool", True, "suspend on a collision event (section 5.3)"),
    _p(
        "resume_from",
        "string",
        "reference",
        "reference: re-plan from the held point; tip: from the estimated tip",
        one_of=RESUME_FROM,
    ),
    _p(
        "suspend_brake_time",
        "double",
        0.0,
        "0: eq. (55) literally; > 0: brake to rest at (X_c, Y_c) in this long, then eq. (55)",
        "s",
        ge=0.0,
    ),
    _p("suspend_q1", "double", 1e5, "suspend_law smc: q1 of the suspend hyperplane", ge=0.0),
    _p("suspend_q5", "double", 500.0, "suspend_law smc: q5 of the suspend hyperplane", ge=0.0),
    _p(
        "suspend_recovery_q",
        "double_array",
        _RECOVERY_Q,
        "suspend_law smc: q1..q12 of the recovery hyperplane for a hard hit",
        ge=0.0,
        size=12,
    ),
    _p(
        "suspend_recovery_sigma",
        "double_array",
        (500.0, 100.0),
        "suspend_law smc: [on, off] |sigma| of the recovery (0 <= off <= on; on = 0: off)",
        ge=0.0,
        size=2,
    ),
    _p(
        "suspend_law",
        "string",
        "lqr",
        "law that holds (X_c, Y_c): lqr (tool-point LQR, core/hold.py) or "
        "smc (law 53 on the suspend hyperplane)",
        one_of=SUSPEND_LAWS,
    ),
    _p("hold_tip_position_weight", "double", 1e6, "hold LQR: weight of the tip error", "1/m^2", ge=0.0),
    _p(
        "hold_tip_velocity_weight",
        "double",
        1000.0,
        "hold LQR: weight of the tip velocity",
        "s^2/m^2",
        ge=0.0,
    ),
    _p(
        "hold_higher_mode_rate_weight",
        "double",
        100.0,
        "hold LQR: weight of the higher-mode rates du_ij, j >= 2",
        "s^2/m^2",
        ge=0.0,
    ),
    _p("hold_state_weight", "double", 1e-3, "hold LQR: weight of |v_e|^2", gt=0.0),
    _p("hold_torque_weight", "double", 10.0, "hold LQR: weight of |f|^2", "1/(N m)^2", gt=0.0),
    _p(
        "min_replan_time",
        "double",
        0.5,
        "shortest duration of a re-planned segment after resume",
        "s",
        gt=0.0,
    ),
    _p(
        "watchdog_timeout",
        "double",
        0.02,
        "wall time without a valid estimate before the safe stop "
        "(safe_stop commands, never taken as a sample's command by a lockstep plant)",
        "s",
        gt=0.0,
    ),
    _p(
        "collision_sync_timeout",
        "double",
        0.005,
        "wall time an estimate whose detector fired waits for its collision event",
        "s",
        ge=0.0,
    ),
    _p(
        "reaction",
        "string",
        "suspend",
        "what a collision event does: suspend (eq. 55), retract or compliant (core/reaction.py)",
        one_of=REACTIONS,
    ),
    _p(
        "retract_distance",
        "double",
        0.03,
        "retract: path behind the hold point (< envelope_radius)",
        "m",
        gt=0.0,
    ),
    _p(
        "retract_time",
        "double",
        0.2,
        "retract: duration of the quintic move (< divergence_time)",
        "s",
        gt=0.0,
    ),
    _p(
        "compliant_damping",
        "double_array",
        (2.0, 0.5),
        "compliant: joint damping (d1, d2)",
        "N m s/rad",
        ge=0.0,
        size=2,
    ),
    _p(
        "envelope_radius",
        "double",
        0.15,
        "safety (a): estimated tool point this far from the hold point -> damped stop",
        "m",
        gt=0.0,
        allow_inf=True,
    ),
    _p(
        "divergence_time",
        "double",
        0.3,
        "safety (b): window of the impact's own transient",
        "s",
        gt=0.0,
        allow_inf=True,
    ),
    _p(
        "divergence_margin",
        "double",
        0.01,
        "safety (b): a later excursion beyond the window's maximum by this -> damped stop",
        "m",
        ge=0.0,
    ),
    _p(
        "saturation_time",
        "double",
        0.1,
        "safety (c): torque at the limit on every sample for longer",
        "s",
        gt=0.0,
        allow_inf=True,
    ),
    _p("nis_bound", "double", 1e4, "safety (d): NIS of the estimate above this ...", gt=0.0, allow_inf=True),
    _p(
        "nis_time",
        "double",
        0.1,
        "safety (d): ... for longer than this (or a non-finite estimate)",
        "s",
        gt=0.0,
        allow_inf=True,
    ),
    _p(
        "stop_damping",
        "double_array",
        (5.0, 1.0),
        "joint damping (d1, d2) of the latched damped stop (after its budgeted stop to rest; "
        "alone with stop_method torque_limit or an arm already out of range)",
        "N m s/rad",
        gt=0.0,
        size=2,
    ),
    _p(
        "lost_estimate_damping",
        "double_array",
        (0.7, 0.18),
        "stop_method budget: joint damping (d1, d2) of the damped stop when the estimate is lost "
        "(safety rule d: no plan can be trusted); gains that keep a stop from full line speed "
        "within the deflection budget",
        "N m s/rad",
        gt=0.0,
        size=2,
    ),
    _p(
        "stop_method",
        "string",
        "budget",
        "how every stop brakes: budget (a deflection-constrained optimal stop, core/stop.py) or "
        "torque_limit (the hold law or the damped stop at once)",
        one_of=STOP_METHODS,
    ),
    _p(
        "deflection_budget",
        "double",
        0.05,
        "max |u_i| / l_i that suspend, retract, compliant and safety stops keep both beams to",
        gt=0.0,
        lt=1.0,
    ),
    _p(
        "stop_model_margin",
        "double",
        0.25,
        "share of deflection_budget the stop's plan leaves to what its model lacks (plan at "
        "(1 - margin) x budget)",
        ge=0.0,
        lt=1.0,
    ),
    _p("stop_horizon", "double", 0.6, "duration of a planned stop; the usual law after it", "s", gt=0.0),
    _p(
        "stop_block",
        "double",
        0.02,
        "the planned stop's reference acceleration is constant over blocks this long",
        "s",
        gt=0.0,
    ),
    _p(
        "stop_coast_time",
        "double",
        0.03,
        "after a collision the arm coasts this long with zero torque before its stop is "
        "planned (the estimate settles)",
        "s",
        ge=0.0,
    ),
    _p(
        "contact_onset_time",
        "double",
        0.0,
        "a collision whose estimated onset lies this long before its detection is a contact: "
        "no coasting, its stop is planned at once (0: off)",
        "s",
        ge=0.0,
    ),
    _p(
        "stop_replan_period",
        "double",
        0.02,
        "a stop is planned again from the estimate this often until stop_horizon has passed; 0: once",
        "s",
        ge=0.0,
    ),
    _p(
        "suspend_at",
        "double",
        -1.0,
        "request a suspend at this time after t0 (the set_suspend service's request, at that "
        "sample); < 0: never",
        "s",
    ),
)

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The ``ukf`` node's parameter table: type, default, unit, rule and description per key.

The one place these are written (``config/ukf.yaml``, the commented parameter file, is kept
equal by a test; docs/parameters.md is generated with ``flexarm params --markdown``). Rules
across keys (the size of ``initial_state`` for N, κ against 4N + 4) are checked after the
table by ``config.parse_settings``.
"""

from __future__ import annotations

from flexarm_sim.core.parameter_table import Param
from flexarm_sim.core.simulation import PROCESS_NOISE_STATES

from .detectors import DEFAULT_MOMENTUM_THRESHOLD, METHODS
from .momentum import DEFAULT_GAIN, DEFAULT_LINK2_RATIO, DEFAULT_SCALE, DEFAULT_VELOCITY_BANDWIDTH
from .ukf import UPDATE_POINTS

#: Blocks of the initial covariance P0 (diagonal, per state group of eq. 11) and their units.
P0_UNITS = {
    "modal_velocity": "(m/s)^2",
    "modal_displacement": "m^2",
    "joint_rate": "(rad/s)^2",
    "joint_angle": "rad^2",
}
P0_DEFAULTS = {"modal_velocity": 1e-6, "modal_displacement": 1e-8, "joint_rate": 1e-6, "joint_angle": 1e-6}
#: Blocks of the covariance added at a collision event (beyond the paper).
EVENT_COV_DEFAULTS = {"modal_velocity": 1e-2, "joint_rate": 1.0}

#: Declared parameters of the ukf node, in declaration order.
UKF_PARAMETERS: tuple[Param, ...] = (
    Param("modes", "int", 2, "N: assumed modes per link (eq. 8); state size 4N + 4 (eq. 11)", ge=1, le=12),
    Param(
        "dt", "double", 1e-3, "Delta t: sample period of the RK4 discretisation (eq. 15)", "s", gt=0.0, le=0.1
    ),
    Param("arm_params_file", "string", "", "arm parameter YAML; empty: flexarm_sim's config/arm_params.yaml"),
    Param("kappa", "int", 0, "kappa of eq. (19); 0: W0 = 0, every weight >= 0 (4N + 4 + kappa > 0)"),
    Param(
        "update_points",
        "string",
        "redraw",
        "eqs. (27)-(30) on sigma points redrawn from (v(k+1|k), P(k+1|k)) as filterpy does, or the "
        "propagated X_i(k+1|k) (the paper read literally)",
        one_of=UPDATE_POINTS,
    ),
    Param(
        "process_noise_intensity",
        "double",
        1e-5,
        "W: Q_d = W dt on the states of process_noise_states, added in eq. (26)",
        "state unit^2/s",
        ge=0.0,
    ),
    Param(
        "process_noise_states",
        "string",
        "all",
        "where W enters Q_d: all (G = I, the paper's W, needed by r(k) > 1e-7 of eq. 36) or rates "
        "(u_dot, theta_dot: a consistent NIS)",
        one_of=PROCESS_NOISE_STATES,
    ),
    Param(
        "observation_noise", "double", 1e-8, "v of V = v I_4 (eq. 29), per sample", "output unit^2", gt=0.0
    ),
    Param(
        "strain_model_error",
        "double",
        0.0,
        "added to V on the two strain channels: the strain of the modes the filter leaves out "
        "(beyond the paper; flexarm campaign --calibrate measures it)",
        "rad^2",
        ge=0.0,
    ),
    Param(
        "strain_model_error_after_event",
        "double",
        0.0,
        "the same from the first collision event on, until ukf/reset (an impact rings the left-out modes); "
        "never below strain_model_error",
        "rad^2",
        ge=0.0,
    ),
    Param("initial_theta1", "double", 0.60, "initial estimate of theta1, arm at rest (section 6.1)", "rad"),
    Param("initial_theta2", "double", -0.72, "initial estimate of theta2", "rad"),
    Param(
        "initial_state",
        "double_array",
        (),
        "full v0 in the order of eq. (11), 4N + 4 values; empty: at rest at the thetas above",
    ),
    *(
        Param(
            f"initial_covariance.{k}",
            "double",
            P0_DEFAULTS[k],
            f"P0 block of the {k} states (eq. 11)",
            u,
            gt=0.0,
        )
        for k, u in P0_UNITS.items()
    ),
    Param(
        "detector",
        "string",
        "paper",
        "which detector raises collision events: paper (r > epsilon, eq. 36), nis (chi-square), "
        "strain_nis (the NIS of the strain channels) or momentum (the rigid arm's generalized-momentum "
        "residual, joints only)",
        one_of=METHODS,
    ),
    Param("paper_threshold", "double", 1e-7, "epsilon of eq. (36) (section 6.2)", "output unit^2", gt=0.0),
    Param(
        "nis_false_alarm_probability",
        "double",
        1.0 / 3.6e6,
        "NIS false-alarm probability per sample: 1/3.6e6 = one per hour at 1 kHz -> 36.09",
        gt=0.0,
        lt=1.0,
    ),
    Param(
        "nis_threshold",
        "double",
        0.0,
        "NIS threshold; > 0 overrides the chi-square(4) quantile above",
        ge=0.0,
    ),
    Param(
        "strain_nis_threshold",
        "double",
        0.0,
        "threshold of the strain channels' NIS; 0: the chi-square(2) quantile of nis_false_alarm_probability",
        ge=0.0,
    ),
    Param(
        "momentum_observer",
        "bool",
        False,
        "run the generalized-momentum observer beside the UKF (on whenever detector is momentum)",
    ),
    Param(
        "momentum_threshold",
        "double",
        DEFAULT_MOMENTUM_THRESHOLD,
        "threshold of the momentum statistic max_i |r_i| / momentum_scale_i",
        gt=0.0,
    ),
    Param("momentum_gain", "double", DEFAULT_GAIN, "K_O: the residual's bandwidth", "1/s", gt=0.0),
    Param(
        "momentum_velocity_bandwidth",
        "double",
        DEFAULT_VELOCITY_BANDWIDTH,
        "cut-off of the filter that differentiates the potentiometers (and filters the torques)",
        "Hz",
        gt=0.0,
    ),
    Param(
        "momentum_scale",
        "double_array",
        DEFAULT_SCALE,
        "sigma_i of the statistic per joint (theta1, theta2)",
        "N m",
    ),
    Param(
        "momentum_link2_ratio",
        "double",
        DEFAULT_LINK2_RATIO,
        "isolation by the observer's theory: link 2 when |iota2| > this x |iota1|",
        gt=0.0,
    ),
    Param(
        "rearm_time",
        "double",
        0.2,
        "a latched detector re-arms after its statistic stayed below threshold this long",
        "s",
        gt=0.0,
    ),
    *(
        Param(
            f"event_covariance.{k}",
            "double",
            v,
            f"added to the {k} block of P(k|k) at a collision event (beyond the paper; 0: off)",
            P0_UNITS[k],
            ge=0.0,
        )
        for k, v in EVENT_COV_DEFAULTS.items()
    ),
    Param(
        "reopen_while_detected",
        "bool",
        False,
        "keep adding event_covariance while the statistic stays above threshold after an event",
    ),
    Param(
        "reopen_quiet_time", "double", 0.02, "re-opening ends after this long below threshold", "s", gt=0.0
    ),
    Param("reopen_factor", "double", 100.0, "re-opening starts again above this times the threshold", ge=1.0),
    Param(
        "onset_search",
        "double",
        0.06,
        "event onset: hinge fit of the whitened strain innovations over this long (0: isolator's only)",
        "s",
        ge=0.0,
    ),
    Param("onset_lookback", "double", 0.2, "the onset search extends to this long", "s", gt=0.0),
    Param(
        "contact_onset_time",
        "double",
        0.0,
        "an event whose onset lies this long before it is a contact: re-opened while it lasts (0: off)",
        "s",
        ge=0.0,
    ),
    Param(
        "isolation", "bool", True, "GLR fit of link, position and impulse on each event (beyond the paper)"
    ),
    Param(
        "isolation_window",
        "double",
        0.03,
        "output-error fit over this window after an event, published on collision_isolation; 0: off",
        "s",
        ge=0.0,
    ),
    Param(
        "max_gap", "int", 100, "most missing sample intervals predicted across; longer re-initialises", ge=1
    ),
    Param(
        "log_throttle_period",
        "double",
        1.0,
        "at most one log line per kind of bad input per period",
        "s",
        gt=0.0,
    ),
)

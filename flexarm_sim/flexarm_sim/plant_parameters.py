# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The ``plant`` node's parameter table: type, default, unit, rule and description per key.

The one place these are written (``config/plant.yaml`` is kept equal by a test;
docs/parameters.md is generated from it by ``flexarm params --markdown``). Rules that join
several keys (``duration`` a multiple of ``dt``, the obstacle, the events inside the run) are
checked after the table by ``plant_config.check_config``. Arm parameters
(``config/arm_params.yaml``) are declared beside it as ``arm.<key>``: :data:`ARM_PARAMETERS`.
"""

from __future__ import annotations

from flexarm_sim.core.beam_range import DEFLECTION_LIMIT
from flexarm_sim.core.contact import Obstacle
from flexarm_sim.core.parameter_table import Param
from flexarm_sim.core.simulation import PROCESS_NOISE_STATES

MODES = ("lockstep", "realtime")
_OBSTACLE = {name: Obstacle.__dataclass_fields__[name].default for name in ("stiffness", "damping")}

#: Declared parameters of the plant node, in declaration order.
PLANT_PARAMETERS: tuple[Param, ...] = (
    Param(
        "mode",
        "string",
        "lockstep",
        "lockstep: deterministic, waits for each sample's command; "
        "realtime: paced at 1/dt of wall time, zero-order hold of the newest command",
        one_of=MODES,
    ),
    Param("dt", "double", 0.001, "Delta t: sample period (section 6)", "s", ge=1e-6, le=0.1),
    Param("modes", "int", 2, "N: assumed modes per link (eq. 8)", ge=1, le=12),
    Param(
        "duration",
        "double",
        3.0,
        "simulated time; samples k = 0..K, K = round(duration / dt), then exit 0",
        "s",
        gt=0.0,
    ),
    Param("initial_theta1", "double", 0.60, "theta1(0), arm at rest (section 6.1)", "rad"),
    Param("initial_theta2", "double", -0.72, "theta2(0) (section 6.1)", "rad"),
    Param("seed", "int", 0, "seed of the process and observation noise", ge=0),
    Param("process_noise", "bool", True, "w(k) ~ N(0, W dt) per sample (eq. 12, design.md)"),
    Param(
        "process_noise_states",
        "string",
        "rates",
        "where w enters: rates (u_dot, theta_dot; gamma of "
        "eq. 12 are forces) or all (every state: the UKF's own Q_d of eq. 26)",
        one_of=PROCESS_NOISE_STATES,
    ),
    Param("observation_noise", "bool", True, "eta(k) ~ N(0, V) on y (eq. 13)"),
    Param("params_file", "string", "", "arm parameter YAML; empty: the package's config/arm_params.yaml"),
    Param("collision_link", "int", 0, "i of the scenario impulse of eq. (5): 0 none, 1 or 2", ge=0, le=2),
    Param(
        "collision_position",
        "double",
        0.15,
        "x_ci: impulse point from the link's hub, in (0, L_i] (checked when collision_link is set)",
        "m",
    ),
    Param(
        "collision_time",
        "double",
        1.0,
        "t_c in [0, duration] (checked when collision_link is set): applied in the step (t_k, t_k+1] "
        "holding it (0: the first step); relative to the first sample",
        "s",
    ),
    Param("collision_impulse", "double", 0.5, "s_i0 of eq. (5), signed along the link's normal", "N s"),
    Param(
        "contact_link", "int", 0, "link of a sustained transverse contact force: 0 none, 1 or 2", ge=0, le=2
    ),
    Param(
        "contact_position",
        "double",
        0.15,
        "contact point from the link's hub, in (0, L_i] (checked when contact_link is set)",
        "m",
    ),
    Param(
        "contact_start",
        "double",
        1.0,
        "contact force on [contact_start, contact_end), >= 0 (checked when contact_link is set)",
        "s",
    ),
    Param("contact_end", "double", 1.2, "end of the contact force (> contact_start)", "s"),
    Param("contact_force", "double", 2.0, "transverse contact force, signed along the link's normal", "N"),
    Param(
        "obstacle_x", "double", 0.0, "centre X of a round post in the base frame O1XY (core/contact.py)", "m"
    ),
    Param("obstacle_y", "double", 0.0, "centre Y of the post", "m"),
    Param("obstacle_radius", "double", 0.0, "radius of the post; 0: no obstacle", "m", ge=0.0),
    Param(
        "obstacle_stiffness",
        "double",
        _OBSTACLE["stiffness"],
        "k of the Hunt-Crossley force F = k d^1.5 + lambda d^1.5 d_dot (a soft rubber sleeve: 6 N at 1 mm)",
        "N/m^1.5",
        gt=0.0,
    ),
    Param(
        "obstacle_damping",
        "double",
        _OBSTACLE["damping"],
        "lambda of the Hunt-Crossley force (lambda / k = 1.5 s/m: restitution ~0.7 at 0.3 m/s)",
        "N s/m^2.5",
        ge=0.0,
    ),
    Param(
        "deflection_limit",
        "double",
        DEFLECTION_LIMIT,
        "range of the model: a beam deflected past this "
        "ratio of its length (or a non-finite state) ends the run, exit 4",
        gt=0.0,
        le=1.0,
    ),
    Param(
        "command_timeout",
        "double",
        2.0,
        "lockstep: no torque_command for t_k in this much wall time -> exit 3",
        "s",
        gt=0.0,
    ),
    Param(
        "autostart",
        "bool",
        True,
        "start once torque_command has a publisher and strain min_subscribers "
        "subscribers; false: wait for the plant/start service",
    ),
    Param(
        "min_subscribers",
        "int",
        1,
        "strain subscribers (and recorder matches) awaited before the start",
        ge=0,
    ),
    Param(
        "substeps",
        "int",
        1,
        "RK4 sub-steps per sample period (at least the stable number for N is used)",
        ge=1,
        le=1000,
    ),
    Param(
        "realtime_priority",
        "int",
        50,
        "realtime: SCHED_FIFO priority of the loop thread (50: the one ros2_control's controller "
        "manager uses; the loop sleeps between periods); 0: normal scheduling (falls back to it "
        "where the OS refuses, and says so in the log). The loop container with a CPU of its own "
        "(--loop-cpu) waits busily at normal scheduling instead",
        ge=0,
        le=99,
    ),
)

#: Units and meaning of the arm parameters (Table 1 and section 6 of the paper), declared as
#: ``arm.<key>`` by the plant node (default: the value of arm_params.yaml); checked by ArmParams.
ARM_PARAMETERS: dict[str, tuple[str, str]] = {
    "link_length1": ("m", "l1: length of beam 1 (Table 1)"),
    "link_length2": ("m", "l2: length of beam 2"),
    "tip_offset1": ("m", "h1: rigid tip offset of link 1"),
    "tip_offset2": ("m", "h2: rigid tip offset of link 2"),
    "youngs_modulus": ("Pa", "E: Young's modulus of the beams"),
    "density": ("kg/m^3", "rho: density of the beams"),
    "cross_section1": ("m^2", "S1: cross-section of beam 1"),
    "cross_section2": ("m^2", "S2: cross-section of beam 2"),
    "beam_thickness1": ("m", "in-plane (bending) thickness of beam 1"),
    "beam_width1": ("m", "out-of-plane width of beam 1"),
    "beam_thickness2": ("m", "in-plane thickness of beam 2"),
    "beam_width2": ("m", "out-of-plane width of beam 2"),
    "kelvin_voigt_damping": ("Pa s", "c_D: Kelvin-Voigt structural damping (0: none)"),
    "hub_inertia1": ("kg m^2", "J1: hub inertia of joint 1"),
    "hub_inertia2": ("kg m^2", "J2: hub inertia of joint 2"),
    "tip_inertia1": ("kg m^2", "J3: tip inertia of link 1"),
    "tip_inertia2": ("kg m^2", "J4: tip inertia of link 2"),
    "tip_mass1": ("kg", "m1: tip mass of link 1"),
    "tip_mass2": ("kg", "m2: tip mass of link 2"),
    "sensor_position": ("m", "xi: strain gauge position from the hub"),
    "sensor_length": ("m", "b_s: strain gauge length"),
    "sensor_width": ("m", "strain gauge width (not used by the model)"),
    "sensor_gain1": ("", "a1: strain output gain (eq. 13)"),
    "sensor_gain2": ("", "a2: strain output gain"),
    "sensor_gain3": ("", "a3: potentiometer gain"),
    "sensor_gain4": ("", "a4: potentiometer gain"),
    "process_noise_intensity": ("state unit^2/s", "W (diagonal) of the plant's process noise (0: none)"),
    "observation_noise": ("output unit^2", "V (diagonal) of the observation noise (0: none)"),
    "collision_impulse": ("N s", "s_i0 of the collision service's default impulse"),
    "yield_stress": ("Pa", "sigma_y: yield stress, the range check of the elastic beam model"),
}

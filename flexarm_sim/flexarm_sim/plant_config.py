# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Parameters of the ``plant`` node and the plant core they build (pure: no rclpy).

``DEFAULTS`` (kept equal to config/plant.yaml by a test), ``check_config`` (raw values ->
:class:`PlantConfig`, ConfigError naming the key) and ``build_plant`` (PlantConfig -> model,
core Plant with the scenario's events and obstacle, range figures). The node
(``plant_node.py``) only adapts them to ROS; an offline runner builds the same plant without
middleware.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from flexarm_sim import exit_codes
from flexarm_sim.core.beam_range import BeamRange
from flexarm_sim.core.contact import Obstacle
from flexarm_sim.core.factory import build_model
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.parameter_table import ParameterTable
from flexarm_sim.core.params import ArmParams, ParameterError
from flexarm_sim.core.simulation import ContactForce, Impulse, Plant
from flexarm_sim.plant_parameters import PLANT_PARAMETERS

# the plant's exit codes (flexarm_sim.exit_codes names every executable's)
EXIT_OK = exit_codes.OK
EXIT_SIMULATION_ERROR = exit_codes.FAILURE
EXIT_BAD_PARAMETER = exit_codes.BAD_PARAMETER
EXIT_COMMAND_TIMEOUT = exit_codes.PLANT_COMMAND_TIMEOUT
EXIT_OUT_OF_RANGE = exit_codes.PLANT_OUT_OF_RANGE


class ConfigError(ParameterError):
    """A plant parameter is invalid; ``key`` names it and the message starts with it."""


#: The plant node's declared parameters (type, default, unit, rule, description: plant_parameters.py).
TABLE = ParameterTable("plant", PLANT_PARAMETERS, ConfigError, extra=", arm.<key of arm_params.yaml>")

#: Declared parameters and their defaults (also written out in config/plant.yaml; a test keeps them equal).
DEFAULTS: dict[str, Any] = TABLE.defaults()

#: Arm parameters the plant's own parameters already set (``dt``, ``modes``); not offered as ``arm.*``.
_ARM_KEYS_SET_ELSEWHERE = {"dt": "dt", "n_modes": "modes"}
ARM_PREFIX = "arm."


def arm_key_name(key: str) -> str:
    """The plant parameter behind a ``load_params`` key: ``dt``, ``modes``, ``params_file``, ``arm.<key>``."""
    if key in _ARM_KEYS_SET_ELSEWHERE:
        return _ARM_KEYS_SET_ELSEWHERE[key]
    return "params_file" if key == "file" else ARM_PREFIX + key


@dataclass(frozen=True)
class PlantConfig:
    """Validated parameters of the plant node (see DEFAULTS and config/plant.yaml)."""

    mode: str
    dt: float
    modes: int
    duration: float
    initial_theta1: float
    initial_theta2: float
    seed: int
    process_noise: bool
    process_noise_states: str
    observation_noise: bool
    params_file: str
    collision_link: int
    collision_position: float
    collision_time: float
    collision_impulse: float
    contact_link: int
    contact_position: float
    contact_start: float
    contact_end: float
    contact_force: float
    obstacle_x: float
    obstacle_y: float
    obstacle_radius: float
    obstacle_stiffness: float
    obstacle_damping: float
    deflection_limit: float
    command_timeout: float
    autostart: bool
    min_subscribers: int
    substeps: int
    realtime_priority: int
    arm_overrides: dict[str, Any]

    @property
    def dt_ns(self) -> int:
        """Sample period in integer nanoseconds (as ros_common.dt_to_ns)."""
        return int(round(float(self.dt) * 1e9))

    @property
    def samples(self) -> int:
        """Index K of the last sample (samples k = 0..K)."""
        return int(round(self.duration / self.dt))


# --- parameter checks ---------------------------------------------------------


def check_config(values: dict[str, Any], arm_overrides: dict[str, Any] | None = None) -> PlantConfig:
    """Validate raw parameter values (DEFAULTS keys); raise ConfigError naming the key at fault."""
    out = TABLE.validate(values)  # types, ranges, choices and unknown keys, per key
    dt, duration = out["dt"], out["duration"]
    if duration < dt:
        raise ConfigError("duration", f"must be at least one sample period dt = {dt} s, got {duration}")
    ratio = duration / dt
    if abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
        raise ConfigError("duration", f"must be a whole number of samples of dt = {dt} s, got {duration}")
    out["arm_overrides"] = dict(arm_overrides or {})
    if out["obstacle_radius"] > 0:
        try:
            Obstacle(
                x=out["obstacle_x"],
                y=out["obstacle_y"],
                radius=out["obstacle_radius"],
                stiffness=out["obstacle_stiffness"],
                damping=out["obstacle_damping"],
            )
        except ParameterError as exc:  # the core's "radius" -> obstacle_radius
            raise ConfigError(f"obstacle_{exc.key}", exc.message) from None
    if out["collision_link"]:
        if out["collision_time"] < 0 or out["collision_time"] > duration:
            raise ConfigError(
                "collision_time", f"must be in [0, duration = {duration}] s, got {out['collision_time']}"
            )
    if out["contact_link"]:
        if out["contact_start"] < 0:
            raise ConfigError("contact_start", f"must be >= 0 s, got {out['contact_start']}")
        if out["contact_end"] <= out["contact_start"]:
            raise ConfigError(
                "contact_end",
                f"must be after contact_start = {out['contact_start']} s, got {out['contact_end']}",
            )
    return PlantConfig(**out)


def link_reach(params: ArmParams, link: int) -> float:
    """Largest contact position x on ``link`` (m from its hub): L_i = l_i + h_i (beam and rigid tip unit)."""
    return float(params.rigid_length1 if link == 1 else params.rigid_length2)


def check_position(key: str, params: ArmParams, link: int, x: float) -> None:
    """Raise ConfigError unless 0 < x <= L_link."""
    reach = link_reach(params, link)
    if not 0.0 < x <= reach:
        raise ConfigError(key, f"must be in (0, {reach:g}] m on link {link}, got {x}")


@dataclass
class PlantCore:
    """The simulated arm built from a :class:`PlantConfig` (pure, no ROS): what the plant node drives.

    params : the arm parameters (arm_params.yaml with the overrides, dt, N); model : FlexArmModel;
    plant : the core Plant (noise, events, obstacle) at its initial state with the scenario's
    collision / contact scheduled; beam_range : the range figures per state; substeps : RK4
    sub-steps per sample (at least the stable number for N); compiled : the numba kernels are in use.
    """

    params: ArmParams
    model: FlexArmModel
    plant: Plant
    beam_range: BeamRange
    substeps: int
    compiled: bool


def build_plant(cfg: PlantConfig, warmup: bool = True) -> PlantCore:
    """Build the plant core of the node's configuration; ConfigError names the parameter at fault."""
    try:  # the one model factory of flexarm_sim (the ukf's and smc's come from it too)
        model = build_model(cfg.params_file, dt=cfg.dt, n_modes=cfg.modes, overrides=cfg.arm_overrides)
    except ParameterError as exc:
        raise ConfigError(arm_key_name(exc.key), exc.message) from None
    params = model.params
    # Compile (or load from cache) the core's fast kernels now, not in the first sample.
    compiled = bool(model.warmup()) if warmup else False
    obstacles = ()
    if cfg.obstacle_radius > 0:
        obstacles = (
            Obstacle(
                x=cfg.obstacle_x,
                y=cfg.obstacle_y,
                radius=cfg.obstacle_radius,
                stiffness=cfg.obstacle_stiffness,
                damping=cfg.obstacle_damping,
            ),
        )
    # RK4 sub-steps: at least the stable number for this N (a plant with more modes than the
    # filter, e.g. N = 6, needs 2 at dt = 1 ms); the contact integrator adds its own when needed
    substeps = max(cfg.substeps, model.stable_substeps(cfg.dt))
    plant = Plant(
        model,
        seed=cfg.seed,
        process_noise=cfg.process_noise,
        observation_noise=cfg.observation_noise,
        substeps=substeps,
        process_noise_states=cfg.process_noise_states,
        obstacles=obstacles,
    )
    plant.reset(model.state(theta=(cfg.initial_theta1, cfg.initial_theta2)))
    if cfg.collision_link:
        check_position("collision_position", params, cfg.collision_link, cfg.collision_position)
        # t_c = 0 means the first step, as for the service
        t_c = cfg.collision_time if cfg.collision_time > 0 else cfg.dt
        plant.schedule(
            Impulse(
                link=cfg.collision_link,
                position=cfg.collision_position,
                time=t_c,
                impulse=cfg.collision_impulse,
            )
        )
    if cfg.contact_link:
        check_position("contact_position", params, cfg.contact_link, cfg.contact_position)
        plant.schedule(
            ContactForce(
                link=cfg.contact_link,
                position=cfg.contact_position,
                start=cfg.contact_start,
                end=cfg.contact_end,
                force=cfg.contact_force,
            )
        )
    return PlantCore(params, model, plant, BeamRange(model), substeps, compiled)

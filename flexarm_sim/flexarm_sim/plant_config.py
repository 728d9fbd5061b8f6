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

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from flexarm_sim import exit_codes
from flexarm_sim.core.beam_range import DEFLECTION_LIMIT, BeamRange
from flexarm_sim.core.contact import Obstacle
from flexarm_sim.core.factory import build_model
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import ArmParams, ParameterError
from flexarm_sim.core.simulation import PROCESS_NOISE_STATES, ContactForce, Impulse, Plant

# the plant's exit codes (flexarm_sim.exit_codes names every executable's)
EXIT_OK = exit_codes.OK
EXIT_SIMULATION_ERROR = exit_codes.FAILURE
EXIT_BAD_PARAMETER = exit_codes.BAD_PARAMETER
EXIT_COMMAND_TIMEOUT = exit_codes.PLANT_COMMAND_TIMEOUT
EXIT_OUT_OF_RANGE = exit_codes.PLANT_OUT_OF_RANGE
MODES = ("lockstep", "realtime")

#: Defaults of the obstacle's contact law (stiffness, damping), as the core's Obstacle has them.
OBSTACLE_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Obstacle)}

#: Declared parameters and their defaults (also written out in config/plant.yaml; a test keeps them equal).
DEFAULTS: dict[str, Any] = {
    "mode": "lockstep",
    "dt": 0.001,
    "modes": 2,
    "duration": 3.0,
    "initial_theta1": 0.60,
    "initial_theta2": -0.72,
    "seed": 0,
    "process_noise": True,
    "process_noise_states": "rates",
    "observation_noise": True,
    "params_file": "",
    "collision_link": 0,
    "collision_position": 0.15,
    "collision_time": 1.0,
    "collision_impulse": 0.5,
    "contact_link": 0,
    "contact_position": 0.15,
    "contact_start": 1.0,
    "contact_end": 1.2,
    "contact_force": 2.0,
    "obstacle_x": 0.0,
    "obstacle_y": 0.0,
    "obstacle_radius": 0.0,
    "obstacle_stiffness": OBSTACLE_DEFAULTS["stiffness"],
    "obstacle_damping": OBSTACLE_DEFAULTS["damping"],
    "deflection_limit": DEFLECTION_LIMIT,
    "command_timeout": 2.0,
    "autostart": True,
    "min_subscribers": 1,
    "substeps": 1,
    "realtime_priority": 0,
}

#: Arm parameters the plant's own parameters already set (``dt``, ``modes``); not offered as ``arm.*``.
_ARM_KEYS_SET_ELSEWHERE = {"dt": "dt", "n_modes": "modes"}
ARM_PREFIX = "arm."


class ConfigError(ParameterError):
    """A plant parameter is invalid; ``key`` names it and the message starts with it."""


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


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(key, f"must be a finite number, got {value!r}")
    return float(value)


def _integer(key: str, value: Any, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(key, f"must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ConfigError(key, f"must be {rng}, got {value!r}")
    return int(value)


def _boolean(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(key, f"must be true or false, got {value!r}")
    return value


def _string(key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(key, f"must be a string, got {value!r}")
    return value


def _choice(key: str, value: Any, allowed: Sequence[str]) -> str:
    value = _string(key, value)
    if value not in allowed:
        raise ConfigError(key, f"must be one of {', '.join(allowed)}, got {value!r}")
    return value


def check_config(values: dict[str, Any], arm_overrides: dict[str, Any] | None = None) -> PlantConfig:
    """Validate raw parameter values (DEFAULTS keys); raise ConfigError naming the key at fault."""
    v = dict(DEFAULTS)
    v.update(values)
    mode = _string("mode", v["mode"])
    if mode not in MODES:
        raise ConfigError("mode", f"must be one of {', '.join(MODES)}, got {mode!r}")
    dt = _number("dt", v["dt"])
    if not 1e-6 <= dt <= 0.1:
        raise ConfigError("dt", f"must be a sample period in [1e-6, 0.1] s, got {dt}")
    duration = _number("duration", v["duration"])
    if duration < dt:
        raise ConfigError("duration", f"must be at least one sample period dt = {dt} s, got {duration}")
    ratio = duration / dt
    if abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
        raise ConfigError("duration", f"must be a whole number of samples of dt = {dt} s, got {duration}")
    out = dict(
        mode=mode,
        dt=dt,
        modes=_integer("modes", v["modes"], 1, 12),
        duration=duration,
        initial_theta1=_number("initial_theta1", v["initial_theta1"]),
        initial_theta2=_number("initial_theta2", v["initial_theta2"]),
        seed=_integer("seed", v["seed"], 0),
        process_noise=_boolean("process_noise", v["process_noise"]),
        process_noise_states=_choice("process_noise_states", v["process_noise_states"], PROCESS_NOISE_STATES),
        observation_noise=_boolean("observation_noise", v["observation_noise"]),
        params_file=_string("params_file", v["params_file"]),
        collision_link=_integer("collision_link", v["collision_link"], 0, 2),
        collision_position=_number("collision_position", v["collision_position"]),
        collision_time=_number("collision_time", v["collision_time"]),
        collision_impulse=_number("collision_impulse", v["collision_impulse"]),
        contact_link=_integer("contact_link", v["contact_link"], 0, 2),
        contact_position=_number("contact_position", v["contact_position"]),
        contact_start=_number("contact_start", v["contact_start"]),
        contact_end=_number("contact_end", v["contact_end"]),
        contact_force=_number("contact_force", v["contact_force"]),
        obstacle_x=_number("obstacle_x", v["obstacle_x"]),
        obstacle_y=_number("obstacle_y", v["obstacle_y"]),
        obstacle_radius=_number("obstacle_radius", v["obstacle_radius"]),
        obstacle_stiffness=_number("obstacle_stiffness", v["obstacle_stiffness"]),
        obstacle_damping=_number("obstacle_damping", v["obstacle_damping"]),
        deflection_limit=_number("deflection_limit", v["deflection_limit"]),
        command_timeout=_number("command_timeout", v["command_timeout"]),
        autostart=_boolean("autostart", v["autostart"]),
        min_subscribers=_integer("min_subscribers", v["min_subscribers"], 0),
        substeps=_integer("substeps", v["substeps"], 1, 1000),
        realtime_priority=_integer("realtime_priority", v["realtime_priority"], 0, 99),
        arm_overrides=dict(arm_overrides or {}),
    )
    if out["obstacle_radius"] < 0:
        r = out["obstacle_radius"]
        raise ConfigError("obstacle_radius", f"must be >= 0 m (0 = no obstacle), got {r}")
    if out["obstacle_radius"] > 0:
        try:
            Obstacle(
                x=out["obstacle_x"],
                y=out["obstacle_y"],
                radius=out["obstacle_radius"],
                stiffness=out["obstacle_stiffness"],
                damping=out["obstacle_damping"],
            )
        except ValueError as exc:
            field, _, message = str(exc).partition(": ")  # the core's "radius: ..." -> obstacle_radius
            raise ConfigError(f"obstacle_{field}", message) from None
    if not 0.0 < out["deflection_limit"] <= 1.0:
        raise ConfigError(
            "deflection_limit", f"must be a ratio of the beam length in (0, 1], got {out['deflection_limit']}"
        )
    if out["command_timeout"] <= 0:
        raise ConfigError("command_timeout", f"must be > 0 s, got {out['command_timeout']}")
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
        key = getattr(exc, "key", "")
        if key in ("dt", "n_modes"):
            raise ConfigError(_ARM_KEYS_SET_ELSEWHERE[key], str(exc).split(": ", 1)[-1]) from None
        if key == "file":
            raise ConfigError("params_file", f"{str(exc).split(': ', 1)[-1]}") from None
        raise ConfigError(f"{ARM_PREFIX}{key}", str(exc).split(": ", 1)[-1]) from None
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

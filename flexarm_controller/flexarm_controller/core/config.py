# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Parameters of the controller: defaults from ``config/smc.yaml``, validation naming the key."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from flexarm_sim.core.parameter_table import ParameterTable
from flexarm_sim.core.params import ParameterError, flatten_parameters

from .parameters import SMC_PARAMETERS, SUSPEND_LAWS, TRAJECTORY_KINDS

__all__ = ["SUSPEND_LAWS", "TABLE", "TRAJECTORY_KINDS", "ConfigError", "ControllerConfig", "validate"]


class ConfigError(ParameterError):
    """A controller parameter is missing or invalid; ``key`` names it (flexarm_sim's ParameterError)."""

    def __init__(self, key: str, message: str) -> None:
        ValueError.__init__(self, f"parameter '{key}': {message}")
        self.key = key
        self.message = message


#: The smc node's declared parameters (type, default, unit, rule, description: parameters.py).
TABLE = ParameterTable("smc", SMC_PARAMETERS, ConfigError)


def default_config_path() -> Path:
    """Path of ``smc.yaml``: the installed share directory if it holds it, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory

        p = Path(get_package_share_directory("flexarm_controller")) / "config" / "smc.yaml"
        if p.is_file():
            return p
    except Exception:  # not installed / no ament index: fall back to the source tree
        pass
    return Path(__file__).resolve().parents[2] / "config" / "smc.yaml"


def load_defaults(path: str | Path | None = None) -> dict[str, Any]:
    """Flat dict ``{"q1": 50.0, "trajectory_D": 0.5, ...}``: the table's defaults, or a parameter file's."""
    if path is None:
        return TABLE.defaults()
    path = Path(path)
    with open(path, encoding="utf-8") as fh:
        doc = yaml.safe_load(fh) or {}
    # ROS parameter-file layout: {<node or /**>: {ros__parameters: {...}}}
    for value in doc.values():
        if isinstance(value, Mapping) and "ros__parameters" in value:
            return flatten_parameters(value["ros__parameters"])
    raise ConfigError("ros__parameters", f"{path} has no '<node>: ros__parameters:' section")


@dataclass(frozen=True)
class ControllerConfig:
    """Validated controller parameters (SI units)."""

    q: tuple[float, ...]
    F: float
    delta: float
    torque_limit: tuple[float, float]
    n_modes: int
    arm_params_file: str
    linearization: str
    linearization_angles: tuple[float, float]
    elbow: int
    initial_theta: tuple[float, float]
    trajectory_kind: str
    D: float
    move_time: float
    start_time: float
    point: tuple[float, float]
    waypoints: tuple[tuple[float, float], ...]
    segment_times: tuple[float, ...]
    suspend_on_collision: bool
    resume_from: str
    min_replan_time: float
    suspend_brake_time: float
    suspend_q1: float
    suspend_q5: float
    suspend_recovery_q: tuple[float, ...]
    suspend_recovery_sigma: tuple[float, float]
    suspend_law: str
    hold_tip_position_weight: float
    hold_tip_velocity_weight: float
    hold_higher_mode_rate_weight: float
    hold_state_weight: float
    hold_torque_weight: float
    watchdog_timeout: float
    collision_sync_timeout: float
    reaction: str
    retract_distance: float
    retract_time: float
    compliant_damping: tuple[float, float]
    envelope_radius: float
    divergence_time: float
    divergence_margin: float
    saturation_time: float
    nis_bound: float
    nis_time: float
    stop_damping: tuple[float, float]
    lost_estimate_damping: tuple[float, float]
    stop_method: str
    deflection_budget: float
    stop_model_margin: float
    stop_horizon: float
    stop_block: float
    stop_coast_time: float
    contact_onset_time: float
    stop_replan_period: float
    suspend_at: float
    dt: float = 1e-3  # Δt of the model (s): the same as the plant's and the ukf's


def validate(values: Mapping[str, Any]) -> ControllerConfig:
    """Check a flat parameter dict (missing keys take the table's defaults); ConfigError names the key.

    Each value is checked by its entry of :data:`TABLE` (type, range, choices, sizes; unknown
    keys refused), then the rules across keys below.
    """
    v = TABLE.validate(values)
    arm_file = v["arm_params_file"]
    if arm_file and not Path(arm_file).is_file():
        raise ConfigError("arm_params_file", f"no such file: {arm_file}")
    wp_flat = v["trajectory_waypoints"]
    if len(wp_flat) % 2 or len(wp_flat) < 4:
        raise ConfigError("trajectory_waypoints", f"needs X0, Y0, X1, Y1, ... (>= 2 points), got {wp_flat}")
    waypoints = tuple((wp_flat[i], wp_flat[i + 1]) for i in range(0, len(wp_flat), 2))
    seg = v["segment_times"]
    if v["trajectory_kind"] == "waypoints" and len(seg) != len(waypoints) - 1:
        raise ConfigError(
            "segment_times", f"needs {len(waypoints) - 1} durations for {len(waypoints)} waypoints"
        )
    rs = v["suspend_recovery_sigma"]
    if rs[0] > 0.0 and rs[1] > rs[0]:
        raise ConfigError(
            "suspend_recovery_sigma", f"needs [on, off] with 0 <= off <= on (on = 0: off), got {list(rs)}"
        )
    if v["retract_distance"] >= v["envelope_radius"]:
        raise ConfigError(
            "retract_distance",
            f"must be < envelope_radius = {v['envelope_radius']} m (the retract would breach it)",
        )
    if v["retract_time"] >= v["divergence_time"]:
        raise ConfigError(
            "retract_time",
            f"must be < divergence_time = {v['divergence_time']} s (the planned move counts as divergence)",
        )
    if v["stop_horizon"] < 10 * v["dt"]:
        raise ConfigError("stop_horizon", f"must be >= 10 samples ({10 * v['dt']} s)")
    if v["stop_block"] > v["stop_horizon"]:
        raise ConfigError("stop_block", f"must be <= stop_horizon = {v['stop_horizon']} s")
    renamed = {"modes": "n_modes", "trajectory_D": "D", "trajectory_point": "point"}
    out = {renamed.get(k, k): x for k, x in v.items() if not (k[0] == "q" and k[1:].isdigit())}
    out["q"] = tuple(v[f"q{i}"] for i in range(1, 13))
    out["initial_theta"] = (out.pop("initial_theta1"), out.pop("initial_theta2"))
    out["waypoints"] = waypoints
    del out["trajectory_waypoints"]
    return ControllerConfig(**out)


def load_config(
    overrides: Mapping[str, Any] | None = None, path: str | Path | None = None
) -> ControllerConfig:
    """Defaults from the parameter file, ``overrides`` on top (flat keys), validated.

    An override key that the file does not define is an error naming the key.
    """
    values = load_defaults(path)
    for k, v in (overrides or {}).items():
        if k not in values:
            raise ConfigError(k, "unknown parameter")
        values[k] = v
    return validate(values)


def build_model(cfg: ControllerConfig) -> Any:
    """The flexarm_sim model the design uses (same parameters and modes as the estimator)."""
    from flexarm_sim.core.factory import build_model as build_arm_model

    try:  # the scenario's Δt and N, as plant and ukf get them
        return build_arm_model(cfg.arm_params_file, dt=cfg.dt, n_modes=cfg.n_modes)
    except ParameterError as exc:
        key = {"dt": "dt", "n_modes": "modes"}.get(exc.key, "arm_params_file")
        raise ConfigError(key, str(exc)) from exc

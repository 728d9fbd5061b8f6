# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Parameters of the controller: defaults from ``config/smc.yaml``, validation naming the key."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from flexarm_sim.core.params import ParameterError, flatten_parameters

from .design import LINEARIZATIONS
from .reaction import REACTIONS
from .supervisor import RESUME_FROM

TRAJECTORY_KINDS = ("line", "point", "waypoints")
#: laws that can hold the suspend point: the tool-point LQR (core/hold.py) or the paper's law (53)
SUSPEND_LAWS = ("lqr", "smc")


class ConfigError(ParameterError):
    """A controller parameter is missing or invalid; ``key`` names it (flexarm_sim's ParameterError)."""

    def __init__(self, key: str, message: str) -> None:
        ValueError.__init__(self, f"parameter '{key}': {message}")
        self.key = key
        self.message = message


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
    """Flat dict ``{"q1": 50.0, "trajectory_D": 0.5, ...}`` of the parameter file's values."""
    path = Path(path) if path is not None else default_config_path()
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
    dt: float = 1e-3  # Δt of the model (s): the same as the plant's and the ukf's


def _num(values: Mapping[str, Any], key: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if key not in values:
        raise ConfigError(key, "missing")
    v = values[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(key, f"must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ConfigError(key, f"must be finite, got {v}")
    if positive and v <= 0.0:
        raise ConfigError(key, f"must be > 0, got {v}")
    if nonneg and v < 0.0:
        raise ConfigError(key, f"must be >= 0, got {v}")
    return v


def _limit(values: Mapping[str, Any], key: str) -> float:
    """A positive threshold; ``.inf`` (switches its rule off) allowed."""
    if key not in values:
        raise ConfigError(key, "missing")
    v = values[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or v <= 0.0:
        raise ConfigError(key, f"must be a number > 0 (.inf: off), got {v!r}")
    return float(v)


def _vec(
    values: Mapping[str, Any], key: str, size: int | None = None, allow_inf: bool = False
) -> list[float]:
    if key not in values:
        raise ConfigError(key, "missing")
    v = values[key]
    if isinstance(v, (str, bytes)) or not hasattr(v, "__iter__"):
        raise ConfigError(key, f"must be a list of numbers, got {v!r}")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ConfigError(key, f"must be a list of numbers, got {list(v)!r}")
        x = float(x)
        if math.isnan(x) or (not allow_inf and not math.isfinite(x)):
            raise ConfigError(key, f"entries must be finite, got {list(v)!r}")
        out.append(x)
    if size is not None and len(out) != size:
        raise ConfigError(key, f"needs {size} values, got {len(out)}")
    return out


def _choice(values: Mapping[str, Any], key: str, choices: tuple[str, ...]) -> str:
    if key not in values:
        raise ConfigError(key, "missing")
    v = values[key]
    if v not in choices:
        raise ConfigError(key, f"must be one of {', '.join(choices)}, got {v!r}")
    return str(v)


def _bool(values: Mapping[str, Any], key: str) -> bool:
    if key not in values:
        raise ConfigError(key, "missing")
    v = values[key]
    if not isinstance(v, bool):
        raise ConfigError(key, f"must be true or false, got {v!r}")
    return v


def _int(values: Mapping[str, Any], key: str) -> int:
    if key not in values:
        raise ConfigError(key, "missing")
    v = values[key]
    if isinstance(v, bool) or not isinstance(v, int):
        raise ConfigError(key, f"must be an integer, got {v!r}")
    return int(v)


def validate(values: Mapping[str, Any]) -> ControllerConfig:
    """Check a flat parameter dict (see ``load_defaults``); raise ConfigError naming the bad key."""
    q = tuple(_num(values, f"q{i}", nonneg=True) for i in range(1, 13))
    F = _num(values, "F")
    delta = _num(values, "delta", positive=True)
    lim = _vec(values, "torque_limit", 2, allow_inf=True)
    if any(x <= 0.0 for x in lim):
        raise ConfigError("torque_limit", f"limits must be > 0 N m, got {lim}")
    n_modes = _int(values, "modes")
    if n_modes < 1:
        raise ConfigError("modes", f"must be >= 1, got {n_modes}")
    dt = _num(values, "dt", positive=True)
    if dt > 0.1:
        raise ConfigError("dt", f"{dt} s is not a plausible sample period (expected ~1e-3 s)")
    arm_file = values.get("arm_params_file", "")
    if not isinstance(arm_file, str):
        raise ConfigError("arm_params_file", f"must be a path string, got {arm_file!r}")
    if arm_file and not Path(arm_file).is_file():
        raise ConfigError("arm_params_file", f"no such file: {arm_file}")
    init = (_num(values, "initial_theta1"), _num(values, "initial_theta2"))
    lin = _choice(values, "linearization", LINEARIZATIONS)
    lin_angles = _vec(values, "linearization_angles", 2)
    elbow = _int(values, "elbow")
    if elbow not in (1, -1):
        raise ConfigError("elbow", f"must be +1 or -1, got {elbow}")
    kind = _choice(values, "trajectory_kind", TRAJECTORY_KINDS)
    D = _num(values, "trajectory_D", positive=True)
    move_time = _num(values, "move_time", positive=True)
    start_time = _num(values, "start_time")
    point = _vec(values, "trajectory_point", 2)
    wp_flat = _vec(values, "trajectory_waypoints")
    if len(wp_flat) % 2 or len(wp_flat) < 4:
        raise ConfigError("trajectory_waypoints", f"needs X0, Y0, X1, Y1, ... (>= 2 points), got {wp_flat}")
    waypoints = tuple((wp_flat[i], wp_flat[i + 1]) for i in range(0, len(wp_flat), 2))
    seg = _vec(values, "segment_times")
    if kind == "waypoints" and len(seg) != len(waypoints) - 1:
        raise ConfigError(
            "segment_times", f"needs {len(waypoints) - 1} durations for {len(waypoints)} waypoints"
        )
    if any(x <= 0.0 for x in seg):
        raise ConfigError("segment_times", f"durations must be > 0 s, got {seg}")
    on_collision = _bool(values, "suspend_on_collision")
    resume_from = _choice(values, "resume_from", RESUME_FROM)
    min_replan = _num(values, "min_replan_time", positive=True)
    brake = _num(values, "suspend_brake_time", nonneg=True)
    sq1 = _num(values, "suspend_q1", nonneg=True)
    sq5 = _num(values, "suspend_q5", nonneg=True)
    rq = _vec(values, "suspend_recovery_q", 12)
    if any(x < 0.0 for x in rq):
        raise ConfigError("suspend_recovery_q", f"weights must be >= 0, got {rq}")
    rs = _vec(values, "suspend_recovery_sigma", 2)
    if rs[0] < 0.0 or rs[1] < 0.0 or (rs[0] > 0.0 and rs[1] > rs[0]):
        raise ConfigError(
            "suspend_recovery_sigma", f"needs [on, off] with 0 <= off <= on (on = 0: off), got {rs}"
        )
    suspend_law = _choice(values, "suspend_law", SUSPEND_LAWS)
    hold_w = {
        key: _num(values, key, positive=key in ("hold_state_weight", "hold_torque_weight"), nonneg=True)
        for key in (
            "hold_tip_position_weight",
            "hold_tip_velocity_weight",
            "hold_higher_mode_rate_weight",
            "hold_state_weight",
            "hold_torque_weight",
        )
    }
    watchdog = _num(values, "watchdog_timeout", positive=True)
    sync = _num(values, "collision_sync_timeout", nonneg=True)
    safety = _safety(values)
    return ControllerConfig(
        q=q,
        F=F,
        delta=delta,
        torque_limit=(lim[0], lim[1]),
        n_modes=n_modes,
        dt=dt,
        arm_params_file=arm_file,
        linearization=lin,
        linearization_angles=(lin_angles[0], lin_angles[1]),
        elbow=elbow,
        initial_theta=init,
        trajectory_kind=kind,
        D=D,
        move_time=move_time,
        start_time=start_time,
        point=(point[0], point[1]),
        waypoints=waypoints,
        segment_times=tuple(seg),
        suspend_on_collision=on_collision,
        resume_from=resume_from,
        min_replan_time=min_replan,
        suspend_brake_time=brake,
        suspend_q1=sq1,
        suspend_q5=sq5,
        suspend_recovery_q=tuple(rq),
        suspend_recovery_sigma=(rs[0], rs[1]),
        suspend_law=suspend_law,
        **hold_w,
        watchdog_timeout=watchdog,
        collision_sync_timeout=sync,
        **safety,
    )


def _safety(values: Mapping[str, Any]) -> dict[str, Any]:
    """Collision reaction and safety-envelope keys (core/reaction.py, core/safety.py), validated."""
    out: dict[str, Any] = {"reaction": _choice(values, "reaction", REACTIONS)}
    for key in ("envelope_radius", "divergence_time", "saturation_time", "nis_bound", "nis_time"):
        out[key] = _limit(values, key)
    out["divergence_margin"] = _num(values, "divergence_margin", nonneg=True)
    out["retract_distance"] = _num(values, "retract_distance", positive=True)
    out["retract_time"] = _num(values, "retract_time", positive=True)
    if out["retract_distance"] >= out["envelope_radius"]:
        raise ConfigError(
            "retract_distance",
            f"must be < envelope_radius = {out['envelope_radius']} m (the retract would breach it)",
        )
    if out["retract_time"] >= out["divergence_time"]:
        raise ConfigError(
            "retract_time",
            f"must be < divergence_time = {out['divergence_time']} s (the planned move counts as divergence)",
        )
    for key, lo in (("compliant_damping", "nonneg"), ("stop_damping", "positive")):
        d = _vec(values, key, 2)
        if any(x < 0.0 for x in d) or (lo == "positive" and any(x <= 0.0 for x in d)):
            raise ConfigError(
                key, f"needs two joint damping gains {'>=' if lo == 'nonneg' else '>'} 0 N m s/rad, got {d}"
            )
        out[key] = (d[0], d[1])
    return out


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

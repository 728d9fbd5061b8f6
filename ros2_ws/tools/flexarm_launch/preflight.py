# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Check every node's parameters before any process starts (``flexarm launch``, ``flexarm run``).

The checks are the nodes' own, applied to the parameters the launcher would write to the
parameter file (:func:`flexarm_launch.launch.node_parameters`):

* plant: the declared names (``flexarm_sim.plant_config.DEFAULTS`` and ``arm.<ArmParams field>``,
  as the plant node refuses any other), ``check_config`` and the arm overrides as
  ``build_plant`` reads them (``load_params``);
* ukf: ``flexarm_estimator.core.config.parse_settings({**load_defaults(), **params})`` (refuses
  unknown keys itself);
* smc: the names of ``flexarm_controller.core.config.load_defaults()`` (the smc node declares only
  those and would silently ignore a typo) and ``validate({**load_defaults(), **params})``;
* recorder: only the keys of :data:`RECORDER_PARAMETERS` (the recorder's options it maps to).

:func:`check_parameters` raises :class:`PreflightError` whose message names
``parameters.<node>.<key>``; :func:`build_cores` returns what ``runner.build_graph`` builds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from flexarm_sim.core.params import ParameterError

#: ``parameters.recorder`` keys the launcher passes to the recorder: key -> (type, CLI option).
RECORDER_PARAMETERS: dict[str, tuple[type, str]] = {
    "chunk_size": (int, "--chunk-size"),
    "flush_interval": (float, "--flush-interval"),
    "poll_interval": (float, "--poll-interval"),
    "depth": (int, "--depth"),
    "log_time": (str, "--log-time"),
}


class PreflightError(ParameterError):
    """A node parameter is unknown or invalid; ``node`` and ``key`` name it (flexarm_sim's ParameterError)."""

    def __init__(self, node: str, key: str, message: str) -> None:
        ValueError.__init__(self, f"parameters.{node}.{key}: {message}")
        self.node = node
        self.key = key
        self.message = message


def plant_known_keys() -> set[str]:
    """Parameter names the plant node declares (any other is refused by the node)."""
    from flexarm_sim.core.params import ArmParams
    from flexarm_sim.plant_config import _ARM_KEYS_SET_ELSEWHERE, ARM_PREFIX, DEFAULTS

    arm = {
        ARM_PREFIX + f.name for f in dataclasses.fields(ArmParams) if f.name not in _ARM_KEYS_SET_ELSEWHERE
    }
    return set(DEFAULTS) | arm


def check_plant(params: Mapping[str, Any]) -> Any:
    """Return the plant's ``PlantConfig``; PreflightError names a bad key."""
    from flexarm_sim.core.params import ParameterError, load_params
    from flexarm_sim.plant_config import _ARM_KEYS_SET_ELSEWHERE, ARM_PREFIX, ConfigError, check_config

    known = plant_known_keys()
    for key in params:
        if key not in known:
            raise PreflightError("plant", key, "unknown parameter of node plant")
    values = {k: v for k, v in params.items() if not k.startswith(ARM_PREFIX)}
    arm = {k[len(ARM_PREFIX) :]: v for k, v in params.items() if k.startswith(ARM_PREFIX)}
    try:
        cfg = check_config(values, arm)
    except ConfigError as exc:
        raise PreflightError("plant", exc.key, exc.message) from None
    overrides = dict(arm)
    overrides.update(dt=cfg.dt, n_modes=cfg.modes)
    try:  # what build_plant reads (without building the model)
        load_params(cfg.params_file or None, overrides=overrides)
    except ParameterError as exc:
        key = getattr(exc, "key", "") or "arm"
        if key in _ARM_KEYS_SET_ELSEWHERE:
            name = _ARM_KEYS_SET_ELSEWHERE[key]
        elif key == "file":
            name = "params_file"
        else:
            name = ARM_PREFIX + key
        raise PreflightError("plant", name, exc.message) from None
    return cfg


def check_ukf(params: Mapping[str, Any]) -> Any:
    """Return the ukf's ``UkfSettings``; PreflightError names a bad key."""
    from flexarm_estimator.core import config as ecfg

    try:
        return ecfg.parse_settings({**ecfg.load_defaults(), **params})
    except ecfg.ParameterError as exc:
        raise PreflightError("ukf", exc.key, exc.message) from None


def check_smc(params: Mapping[str, Any]) -> Any:
    """Return the smc's ``ControllerConfig``; PreflightError names a bad key."""
    from flexarm_controller.core import config as ccfg

    defaults = ccfg.load_defaults()
    for key in params:
        if key not in defaults:
            raise PreflightError("smc", key, "unknown parameter of node smc")
    try:
        return ccfg.validate({**defaults, **params})
    except ccfg.ConfigError as exc:
        raise PreflightError("smc", exc.key, exc.message) from None


def check_recorder(params: Mapping[str, Any]) -> list[str]:
    """Return the recorder options of ``parameters.recorder``; PreflightError names a bad key."""
    argv: list[str] = []
    for key, value in params.items():
        if key not in RECORDER_PARAMETERS:
            raise PreflightError(
                "recorder",
                key,
                f"unknown parameter of the recorder (known: {', '.join(RECORDER_PARAMETERS)})",
            )
        typ, opt = RECORDER_PARAMETERS[key]
        ok = (
            isinstance(value, typ) and not isinstance(value, bool)
            if typ is not float
            else isinstance(value, int | float) and not isinstance(value, bool)
        )
        if not ok:
            raise PreflightError("recorder", key, f"must be a {typ.__name__}, got {value!r}")
        if key == "log_time" and value not in ("stamp", "receive"):
            raise PreflightError("recorder", key, f"must be stamp or receive, got {value!r}")
        if key in ("chunk_size", "poll_interval") and value <= 0:
            raise PreflightError("recorder", key, f"must be > 0, got {value!r}")
        if key in ("depth", "flush_interval") and value < 0:
            raise PreflightError("recorder", key, f"must be >= 0, got {value!r}")
        argv += [opt, str(value)]
    return argv


def check_parameters(
    params: Mapping[str, Mapping[str, Any]], recorder: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Check every node's parameters; return ``{node: validated config}`` (recorder: its CLI options)."""
    checks = {"plant": check_plant, "ukf": check_ukf, "smc": check_smc}
    out: dict[str, Any] = {}
    for node, p in params.items():
        if node in checks:
            out[node] = checks[node](p)
    out["recorder"] = check_recorder(recorder or {})
    return out


def build_cores(sc: Any) -> tuple[Any, Any, Any, Any]:
    """(plant core, estimator, controller, plant config) of a scenario, as the three nodes build them.

    What ``flexarm_launch.runner.build_graph`` does, after :func:`check_parameters` (so a bad key is
    a PreflightError naming it).
    """
    from flexarm_controller.core import config as ccfg
    from flexarm_controller.core.controller import TipController
    from flexarm_estimator.core import config as ecfg
    from flexarm_sim.plant_config import build_plant

    from flexarm_launch.launch import node_parameters

    params = node_parameters(sc, autostart=True, min_subscribers=1)
    checked = check_parameters(params)
    plant_cfg = checked["plant"]
    core = build_plant(plant_cfg)
    estimator = ecfg.build_estimator(checked["ukf"])
    cfg = checked["smc"]
    ctrl = TipController(ccfg.build_model(cfg), cfg)
    return core, estimator, ctrl, plant_cfg

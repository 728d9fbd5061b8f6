# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Check every node's parameters before any process starts (``flexarm launch``, ``flexarm run``).

The checks are the nodes' own, applied to the parameters the launcher would write to the
parameter file (:func:`flexarm_launch.node_params.node_parameters`):

* plant: the declared names (the table ``flexarm_sim.plant_config.TABLE`` and
  ``arm.<ArmParams field>``, as the plant node refuses any other), ``check_config`` and the arm
  overrides as ``build_plant`` reads them (``load_params``);
* ukf: ``flexarm_estimator.core.config.parse_settings(params)``;
* smc: ``flexarm_controller.core.config.validate(params)``;

each of which checks every value against the node's parameter table (type, range, choices;
unknown keys refused with a close match suggested) and then its rules across keys;
* recorder: only the keys of :data:`RECORDER_TABLE` (the recorder's options they map to).

:func:`check_parameters` raises :class:`PreflightError` whose message names
``parameters.<node>.<key>``; :func:`build_cores` returns what ``runner.build_graph`` builds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from flexarm_sim.core.parameter_table import Param, ParameterTable
from flexarm_sim.core.params import ParameterError

#: ``parameters.recorder`` keys the launcher passes to the recorder (flexarm_tools/recorder.py options).
RECORDER_TABLE = ParameterTable(
    "recorder",
    (
        Param("chunk_size", "int", 32 * 1024, "bytes per MCAP chunk", "B", gt=0),
        Param(
            "flush_interval",
            "double",
            0.01,
            "flush a partial chunk after this long (bounds a crash's loss)",
            "s",
            ge=0.0,
        ),
        Param("poll_interval", "double", 0.01, "time between takes of the polled subscriptions", "s", gt=0.0),
        Param("depth", "int", 0, "subscription queue depth; 0: keep all", ge=0),
        Param(
            "log_time",
            "string",
            "stamp",
            "what an MCAP message's log_time is: the header stamp or the receive time",
            one_of=("stamp", "receive"),
        ),
    ),
)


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


def check_driver(params: Mapping[str, Any]) -> Any:
    """Return the generic driver node's ``DriverConfig``; PreflightError names a bad key."""
    from flexarm_sim.driver_config import DriverConfigError, check_driver_config

    try:
        return check_driver_config(dict(params))
    except DriverConfigError as exc:
        raise PreflightError("driver", exc.key, exc.message) from None


def check_plant(params: Mapping[str, Any]) -> Any:
    """Return the plant's ``PlantConfig``; PreflightError names a bad key."""
    from flexarm_sim.core.params import ParameterError, load_params
    from flexarm_sim.plant_config import ARM_PREFIX, TABLE, ConfigError, arm_key_name, check_config

    known = plant_known_keys()
    for key in params:
        if key not in known:
            raise PreflightError("plant", key, TABLE.unknown_message(key))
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
        raise PreflightError("plant", arm_key_name(exc.key), exc.message) from None
    return cfg


def check_ukf(params: Mapping[str, Any]) -> Any:
    """Return the ukf's ``UkfSettings``; PreflightError names a bad key."""
    from flexarm_estimator.core import config as ecfg

    try:
        return ecfg.parse_settings(dict(params))  # the table's defaults for the rest
    except ecfg.ParameterError as exc:
        raise PreflightError("ukf", exc.key, exc.message) from None


def check_smc(params: Mapping[str, Any]) -> Any:
    """Return the smc's ``ControllerConfig``; PreflightError names a bad key."""
    from flexarm_controller.core import config as ccfg

    try:  # the table refuses unknown keys itself
        return ccfg.validate(dict(params))
    except ccfg.ConfigError as exc:
        raise PreflightError("smc", exc.key, exc.message) from None


def check_recorder(params: Mapping[str, Any]) -> list[str]:
    """Return the recorder options of ``parameters.recorder``; PreflightError names a bad key."""
    try:
        for key, value in params.items():
            RECORDER_TABLE.check(key, value)
    except ParameterError as exc:
        raise PreflightError("recorder", exc.key, exc.message) from None
    return [x for key, value in params.items() for x in ("--" + key.replace("_", "-"), str(value))]


def check_parameters(
    params: Mapping[str, Mapping[str, Any]], recorder: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Check every node's parameters; return ``{node: validated config}`` (recorder: its CLI options)."""
    checks = {"plant": check_plant, "driver": check_driver, "ukf": check_ukf, "smc": check_smc}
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

    from flexarm_launch.node_params import node_parameters

    params = node_parameters(sc, autostart=True, min_subscribers=1)
    checked = check_parameters(params)
    plant_cfg = checked["plant"]
    core = build_plant(plant_cfg)
    estimator = ecfg.build_estimator(checked["ukf"])
    cfg = checked["smc"]
    ctrl = TipController(ccfg.build_model(cfg), cfg)
    return core, estimator, ctrl, plant_cfg

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The ``driver`` node's parameters: which hardware, its parameter file, and the loop around it.

The one table of the generic driver node (``ros2 run flexarm_sim driver``; config/driver.yaml
holds the same defaults, docs/parameters.md is generated from it). The loop keys mean what
they mean on the plant node (``plant_parameters.py``); the hardware keys say which
:class:`~flexarm_sim.hardware.HardwareInterface` runs behind the topic contract and what its
``configure`` gets (:mod:`flexarm_sim.hardware.loading`). Pure: no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from flexarm_sim.core.beam_range import DEFLECTION_LIMIT
from flexarm_sim.core.parameter_table import Param, ParameterTable
from flexarm_sim.core.params import ParameterError
from flexarm_sim.plant_parameters import MODES, PLANT_PARAMETERS

__all__ = [
    "DRIVER_PARAMETERS",
    "TABLE",
    "DriverConfig",
    "DriverConfigError",
    "LoopSettings",
    "check_driver_config",
]


class DriverConfigError(ParameterError):
    """A driver node parameter is invalid; ``key`` names it and the message starts with it."""


_PLANT = {p.name: p for p in PLANT_PARAMETERS}

#: Declared parameters of the driver node, in declaration order.
DRIVER_PARAMETERS: tuple[Param, ...] = (
    Param(
        "hardware",
        "string",
        "sim",
        "the HardwareInterface behind the topics: sim (the simulator's driver), package.module:Class, "
        "or path/file.py:Class; built without arguments",
    ),
    Param(
        "hardware_params",
        "string",
        "",
        "YAML mapping for the driver's configure() (sim: the plant node's parameters, plant.yaml "
        "keys and arm.<key>); empty: {}",
    ),
    Param(
        "mode",
        "string",
        "lockstep",
        "lockstep: each sample waits for its command (a simulator, a virtual-clock bus); realtime: "
        "paced at 1/dt of wall time, or by the driver's own clock (its read() waits for the sample), "
        "zero-order hold of the newest command",
        one_of=MODES,
    ),
    Param(
        "duration",
        "double",
        0.0,
        "samples k = 0..K, K = round(duration / dt), then exit 0; 0: the driver's own end (the "
        "simulator's duration), or until stopped",
        "s",
        ge=0.0,
    ),
    Param(
        "deflection_limit",
        "double",
        DEFLECTION_LIMIT,
        "with a driver that reports ground truth (the simulator): a beam deflected past this ratio "
        "of its length ends the run, exit 4",
        gt=0.0,
        le=1.0,
    ),
    _PLANT["command_timeout"],
    _PLANT["autostart"],
    _PLANT["min_subscribers"],
    _PLANT["realtime_priority"],
)

TABLE = ParameterTable("driver", DRIVER_PARAMETERS, DriverConfigError)


@dataclass(frozen=True)
class LoopSettings:
    """What the node's scheduler and start logic need, whatever the driver (plant or generic)."""

    mode: str
    samples: int  # K, index of the last sample (a huge number: until stopped)
    command_timeout: float
    autostart: bool
    min_subscribers: int
    realtime_priority: int
    deflection_limit: float


#: K of a run without an end (until SIGINT / SIGTERM or the driver's own end).
UNBOUNDED = 2**62


@dataclass(frozen=True)
class DriverConfig:
    """Validated parameters of the driver node."""

    hardware: str
    hardware_params: str
    mode: str
    duration: float
    deflection_limit: float
    command_timeout: float
    autostart: bool
    min_subscribers: int
    realtime_priority: int

    def loop(self, dt_ns: int, driver_samples: int | None) -> LoopSettings:
        """The loop of this configuration for a driver of period ``dt_ns`` (its own K, if any)."""
        if self.duration > 0:
            samples = int(round(self.duration * 1e9 / dt_ns))
        else:
            samples = UNBOUNDED if driver_samples is None else int(driver_samples)
        return LoopSettings(
            self.mode,
            samples,
            self.command_timeout,
            self.autostart,
            self.min_subscribers,
            self.realtime_priority,
            self.deflection_limit,
        )


def check_driver_config(values: dict[str, Any]) -> DriverConfig:
    """Validate raw parameter values; DriverConfigError names the key at fault."""
    out = TABLE.validate(values)
    if not str(out["hardware"]).strip():
        raise DriverConfigError("hardware", "must name a driver (sim, package.module:Class or file.py:Class)")
    return DriverConfig(**out)

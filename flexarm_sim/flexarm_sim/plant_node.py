# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""ROS 2 node ``plant``: the simulated flexible arm on the topic contract of docs/design.md.

Wiring only, split the way ros2_control splits hardware from its loop:

* the arm is a driver behind the hardware interface: :class:`flexarm_sim.hardware.sim_driver.SimDriver`
  (the core ``Plant`` of :mod:`flexarm_sim.core`: model, RK4, noise, collisions, obstacle);
* the timing is a scheduler that works with any driver: :mod:`flexarm_sim.scheduler`
  (lockstep or realtime, and the rules for the commands it takes);
* this node declares the parameters, moves samples and commands between them and DDS, and
  serves ``inject_collision`` and ``plant/start``.

Publishes every sample k (stamp t_k = k dt, integer nanoseconds):
``strain`` (y1, y2), ``potentiometer`` (theta1, theta2 = y3, y4; effort = the
torque applied over [t_{k-1}, t_k)), ``ground_truth`` and ``/clock`` (= t_k).
Subscribes ``torque_command``; serves ``inject_collision`` and, with
``autostart: false``, ``plant/start``. With ``autostart: true`` it starts once the
``torque_command`` writers have been matched for 0.2 s (their transient-local history, an
earlier run's commands, arrives before sample 0 and is counted stale) and ``strain`` has
``min_subscribers`` readers.

Timing modes (parameter ``mode``, :mod:`flexarm_sim.scheduler`):

* ``lockstep``: publish y(k), wait for the torque command stamped t_k, integrate
  to t_{k+1}, repeat. Deterministic for a seed; as fast as the graph answers. A
  command with another stamp is rejected and counted; no command within
  ``command_timeout`` s ends the node with exit code 3.
* ``realtime``: a thread steps on an absolute 1/dt wall-clock schedule
  (``time.monotonic_ns`` deadlines, no drift) and applies the newest valid
  command (zero-order hold). The command stamped t_j belongs to the step
  [t_{j+1}, t_{j+2}); it is *late* if it arrives after that step began, and a
  step that begins without it counts as *missing*.

Commands refused (counted in ``ground_truth.rejected_commands``, by reason in the closing
line, one throttled warning per reason): malformed, non-finite, off the sample grid (more
than 1 µs from every k dt), stale (received before sample 0, or stamped for a sample not
published yet: an earlier run's transient-local history), old (lockstep: a sample that has
its command). A ``torque_command`` with ``safe_stop`` set (the smc watchdog's zero torque: no
valid estimate for ``watchdog_timeout`` s) is never the command of a sample: in lockstep it
is ignored (counted in ``safe_stops``, logged; the plant keeps waiting for the real
command stamped t_k), in realtime its torque becomes the held torque from the next
step on until a real command (any valid stamp newer than the last real one) replaces it.

Obstacle (parameters ``obstacle_*``, radius 0 = none): a fixed post in the arm's plane that any
point of either deflected link or the tool can run into; Hunt-Crossley normal force, see
:mod:`flexarm_sim.core.contact`. ``ground_truth.contact_force`` carries its force each sample.

Range of the model (:mod:`flexarm_sim.core.beam_range`): every sample ``ground_truth`` carries the
deflection ratio and bending stress of both beams. When a beam's deflection passes
``deflection_limit`` (ratio of l_i, default 0.30) or the state is not finite, the plant publishes
that sample, logs an error line starting with ``out of range:`` and ends with exit code 4: past it
the small-deflection model of eqs. (1)-(2) is no longer physics and the run is not evidence.

Exit codes: 0 after the last sample K = round(duration / dt) or on SIGINT/SIGTERM,
1 if the core fails otherwise, 2 for a bad parameter (the message names the key), 3 for a
lockstep command timeout, 4 when the state left the model's range (``out of range:``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor

from flexarm_sim.core.params import ArmParams
from flexarm_sim.driver_config import LoopSettings
from flexarm_sim.driver_node import HISTORY_SETTLE_S, DriverNode, SensorMessages
from flexarm_sim.hardware import HardwareInterface, Sample
from flexarm_sim.hardware.sim_driver import SimDriver
from flexarm_sim.node_process import run_node
from flexarm_sim.plant_config import (  # the node's parameter API (re-exported for its users)
    _ARM_KEYS_SET_ELSEWHERE,
    ARM_PREFIX,
    DEFAULTS,
    EXIT_BAD_PARAMETER,
    EXIT_COMMAND_TIMEOUT,
    EXIT_OK,
    EXIT_OUT_OF_RANGE,
    EXIT_SIMULATION_ERROR,
    TABLE,
    ConfigError,
    PlantConfig,
    build_plant,  # noqa: F401 - importable from here as before the driver split
    check_config,
    link_reach,  # noqa: F401
)
from flexarm_sim.plant_parameters import ARM_PARAMETERS

__all__ = [
    "DEFAULTS",
    "EXIT_BAD_PARAMETER",
    "EXIT_COMMAND_TIMEOUT",
    "EXIT_OK",
    "EXIT_OUT_OF_RANGE",
    "EXIT_SIMULATION_ERROR",
    "HISTORY_SETTLE_S",
    "ConfigError",
    "PlantConfig",
    "PlantNode",
    "Sample",
    "SensorMessages",
    "check_config",
    "main",
]


class PlantNode(DriverNode):
    """Simulator node: the generic driver node (:mod:`flexarm_sim.driver_node`) with ``SimDriver``.

    The simulator is built from the node's own ROS parameters (``plant_parameters.py``,
    config/plant.yaml, ``arm.<key>``); ground truth, ``/clock``, ``inject_collision`` and the range
    check come with it. ``in_container``: see :class:`~flexarm_sim.driver_node.DriverNode`.
    """

    NODE_NAME = "plant"

    def _configure(self) -> tuple[HardwareInterface, LoopSettings]:
        self.cfg = self._read_parameters()
        driver = SimDriver()
        driver.configure(self.cfg)  # build_plant: ConfigError names the key
        core = driver.core
        assert core is not None
        self.params, self.model, self.plant = core.params, core.model, core.plant
        self.beam_range, self.substeps, self.compiled_core = core.beam_range, core.substeps, core.compiled
        cfg = self.cfg
        loop = LoopSettings(
            cfg.mode,
            cfg.samples,
            cfg.command_timeout,
            cfg.autostart,
            cfg.min_subscribers,
            cfg.realtime_priority,
            cfg.deflection_limit,
        )
        return driver, loop

    def _read_parameters(self) -> PlantConfig:
        values = self.declare_table(TABLE)  # plant_parameters.py: type, default, unit, rule per key
        arm: dict[str, Any] = {}
        for f in dataclasses.fields(ArmParams):
            if f.name in _ARM_KEYS_SET_ELSEWHERE:
                continue
            unit, text = ARM_PARAMETERS.get(f.name, ("", ""))
            desc = ParameterDescriptor(
                description=f"{text} [{unit}]; unset: arm_params.yaml", dynamic_typing=True, read_only=True
            )
            p = self.declare_parameter(ARM_PREFIX + f.name, None, desc)
            if p.value is not None:
                arm[f.name] = p.value
        unknown = self.undeclared_parameters()
        if unknown:
            raise ConfigError(unknown[0], TABLE.unknown_message(unknown[0]))
        return check_config(values, arm)

    def describe(self) -> str:
        """The start-up log line's first part: timing, N, sub-steps, seed, noise, core."""
        cfg = self.cfg
        return (
            f"{cfg.mode}, dt = {cfg.dt} s, K = {cfg.samples} samples ({cfg.duration} s), N = {cfg.modes} "
            f"({self.substeps} RK4 sub-steps), "
            f"seed {cfg.seed}, noise process={cfg.process_noise} observation={cfg.observation_noise}, "
            f"core {'compiled' if self.compiled_core else 'numpy'}"
        )

    def truth_modes(self) -> int:
        """N of the simulated arm (``ArmState.modes``)."""
        return int(self.cfg.modes)

    def close(self) -> None:
        """Stop the realtime thread (the simulator needs no closing)."""
        from flexarm_sim.scheduler import RealtimeScheduler

        if isinstance(self.scheduler, RealtimeScheduler):
            self.scheduler.stop()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run flexarm_sim plant``; returns the process exit code."""
    return run_node(PlantNode, args=args)

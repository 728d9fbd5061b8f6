# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The loop container's telemetry node for a driver other than the simulator (``--hardware module:Class``).

The simulator's telemetry is the plant node itself (``PlantNode(in_container=True)``: ground truth,
/clock, collision injection, the range check). A real arm has none of that: this node, named
``driver``, publishes what the arm measures, ``strain`` and ``potentiometer`` (the same messages as
the plant's, ``plant_node.SensorMessages``), serves ``plant/start`` when it does not start by
itself, and offers the loop what the plant node offers it (``cfg.mode``, ``cfg.samples``,
``started``, ``halted``, ``done``, the fault and finish handling).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from flexarm_sim.hardware import DriverError, HardwareInterface, OutOfRange, Sample
from flexarm_sim.plant_node import SensorMessages
from flexarm_sim.ros_common import DEFAULT_NAMESPACE, SERVICES, TOPICS, FlexarmNode, data_publisher

from flexarm_sim import exit_codes


@dataclass(frozen=True)
class DriverRun:
    """What the container needs of a run: timing mode, last sample index K, SCHED_FIFO priority."""

    mode: str
    samples: int
    realtime_priority: int = 0


class DriverTelemetry(FlexarmNode):
    """Publishes a driver's samples as ``strain`` + ``potentiometer``; start and end of the run."""

    def __init__(
        self, driver: HardwareInterface, run: DriverRun, autostart: bool = True, **kwargs: Any
    ) -> None:
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger

        from flexarm_msgs.msg import Strain

        kwargs.setdefault("namespace", DEFAULT_NAMESPACE)
        super().__init__("driver", **kwargs)
        self.driver = driver
        self.cfg = run
        self.start_requested = autostart
        self.halted = False
        self._sensors = SensorMessages()
        self._pub_strain = data_publisher(self, Strain, TOPICS["strain"], run.mode)
        self._pub_joint = data_publisher(self, JointState, TOPICS["potentiometer"], run.mode)
        if not autostart:
            self.create_service(Trigger, SERVICES["plant_start"], self._on_start)

    @property
    def started(self) -> bool:
        """The loop may run."""
        return self.start_requested

    @property
    def sensor_messages(self) -> tuple[Any, Any]:
        """The ``strain`` and ``potentiometer`` messages of the last sample."""
        return self._sensors.strain, self._sensors.joint

    def _on_start(self, _req: Any, resp: Any) -> Any:
        resp.success = not self.start_requested
        resp.message = "started" if resp.success else "already started"
        self.start_requested = True
        return resp

    def publish_sensors(self, sample: Sample) -> None:
        """Queue (or publish) ``strain`` and ``potentiometer`` of ``sample``."""
        self._sensors.fill(sample)
        self.emit(self._pub_strain, self._sensors.strain)
        self.emit(self._pub_joint, self._sensors.joint)

    def publish_truth(self, sample: Sample, snapshot: Any) -> None:
        """A real arm has no ground truth to publish."""

    def _on_fault(self, exc: DriverError) -> None:
        self.get_logger().error(f"{'out of range' if isinstance(exc, OutOfRange) else 'driver fault'}: {exc}")
        self.halted = True
        self.exit_code = exit_codes.PLANT_OUT_OF_RANGE if isinstance(exc, OutOfRange) else exit_codes.FAILURE
        self.done = True

    def _on_finished(self, summary: str) -> None:
        self.get_logger().info(summary)
        self.done = True

    def close(self) -> None:
        """Leave the arm safe (the driver's ``close``: zero torque)."""
        self.driver.close()

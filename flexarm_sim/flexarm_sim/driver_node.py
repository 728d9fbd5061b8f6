# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
r"""ROS 2 node ``driver``: any hardware interface behind the topic contract (``ros2 run flexarm_sim driver``).

What ros2_control's generic system node is to a hardware component: a user writes the driver
(:class:`flexarm_sim.hardware.HardwareInterface`: ``configure`` / ``read`` / ``write``), and this
node runs it with the plant node's scheduler and topics, nothing written by hand::

    ros2 run flexarm_sim driver --ros-args -p hardware:=my_arm.driver:MyArmDriver \\
        -p hardware_params:=my_arm.yaml -p mode:=realtime

(parameters: ``driver_config.py``, config/driver.yaml). Every sample k the scheduler reads
(stamp t_k on the driver's own clock, any origin) is published as ``strain`` (y1, y2) and
``potentiometer`` (θ1, θ2; effort = the torque the driver applied over [t_{k-1}, t_k)), with
one stamp; ``torque_command`` goes to the scheduler, which applies the driver contract's rules
(stale, off grid, old, late, missing, ``safe_stop``: :mod:`flexarm_sim.scheduler`). With
``autostart: false`` it waits for ``plant/start`` (the service name of the plant: the launcher
and the other nodes need not know which one runs).

A driver that knows more than hardware does -- the simulator's ``SimDriver`` (``hardware: sim``):
its ``truth()`` and ``snapshot()`` -- also gets ``ground_truth`` and ``/clock`` (= t_k) published
and the range check (``deflection_limit``, exit 4); with ``inject()`` the node serves
``inject_collision``. The plant node (:mod:`flexarm_sim.plant_node`) is this node with the
simulator built from its own ROS parameters.

Exit codes: 0 after the last sample K (``duration``; 0: the driver's own end, or until
SIGINT / SIGTERM), 1 if the driver fails, 2 for a bad parameter, a driver that cannot be
loaded or configured (the message names the key or the file), 3 for a lockstep command
timeout, 4 when the driver reports its state out of range (``OutOfRange``, or the ground
truth past ``deflection_limit``).
"""

from __future__ import annotations

import array
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.exceptions import InvalidHandle
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from flexarm_msgs.msg import ArmState, Strain, TorqueCommand
from flexarm_msgs.srv import InjectCollision
from flexarm_sim import exit_codes
from flexarm_sim.core.params import ParameterError
from flexarm_sim.driver_config import TABLE, DriverConfigError, LoopSettings, check_driver_config
from flexarm_sim.hardware import DriverError, HardwareInterface, OutOfRange, Sample
from flexarm_sim.hardware.loading import HardwareLoadError, load_hardware, read_hardware_params
from flexarm_sim.node_process import run_node
from flexarm_sim.ros_common import (
    DATA_QOS,
    DEFAULT_NAMESPACE,
    JOINT_NAMES,
    SERVICES,
    TOPICS,
    FlexarmNode,
    Throttle,
    data_publisher,
    finite_vector,
    stamp_to_ns,
)
from flexarm_sim.scheduler import CommandCounters, LockstepScheduler, RealtimeScheduler, SchedulerHooks

__all__ = ["DriverNode", "SensorMessages", "main"]

#: s the torque_command writers must have been matched before autostart (their history arrives first).
HISTORY_SETTLE_S = 0.2


class SensorMessages:
    """The ``strain`` and ``potentiometer`` messages of a sample: allocated once, refilled per sample.

    Both share one stamp object (``stamp``; the plant's ground truth and /clock share it too).
    ``potentiometer`` carries θ1, θ2 in ``position`` and the torque applied over [t_{k-1}, t_k)
    in ``effort`` (empty when the driver cannot tell).
    """

    def __init__(self) -> None:
        self.stamp = Time()
        self.strain = Strain()
        self.strain.header.stamp = self.stamp
        self.joint = JointState()
        self.joint.header.stamp = self.stamp
        self.joint.name = list(JOINT_NAMES)

    def fill(self, sample: Sample) -> None:
        """Refill both from ``sample`` (stamp t_k, y1 y2, θ1 θ2, applied torque)."""
        t_ns = sample.stamp_ns
        self.stamp.sec = t_ns // 1_000_000_000
        self.stamp.nanosec = t_ns % 1_000_000_000
        self.strain.strain = sample.strain
        self.joint.position = array.array("d", sample.theta.tobytes())
        f = sample.torque
        self.joint.effort = array.array("d", b"" if f is None else f.tobytes())


class DriverNode(FlexarmNode):
    """A driver and a scheduler behind the topic contract (module docstring).

    ``in_container``: driven by the loop container, not by a scheduler: no scheduler and no
    command subscription; the container reads and writes :attr:`driver` itself, calls
    :meth:`publish_sample` and waits for :attr:`start_requested` (``plant/start``, or autostart
    once ``strain`` has its readers). Subclasses (the plant node) override :meth:`_configure`.
    """

    NODE_NAME = "driver"

    def __init__(self, *, in_container: bool = False, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", DEFAULT_NAMESPACE)
        super().__init__(self.NODE_NAME, **kwargs)
        self.done = False
        self.exit_code = exit_codes.OK
        self._halted = False  # out of range: no more steps, the node ends shortly
        self.in_container = in_container
        self.start_requested = False  # in a container: plant/start called (or autostart ready)
        self.scheduler: LockstepScheduler | RealtimeScheduler | None = None
        self.counters = CommandCounters()  # the scheduler's own once there is one
        self.driver: HardwareInterface | None = None
        try:
            self.driver, self.loop = self._configure()
        except (ParameterError, HardwareLoadError) as exc:
            self.get_logger().error(f"bad parameter: {exc}")
            self._end(exit_codes.BAD_PARAMETER)
            return
        self._has_truth = callable(getattr(self.driver, "truth", None)) and callable(
            getattr(self.driver, "snapshot", None)
        )
        self._setup_ros()

    # --- configuration (the plant node overrides this) --------------------------

    def _configure(self) -> tuple[HardwareInterface, LoopSettings]:
        """Declare the parameters, load and configure the driver; the loop around it."""
        values = self.declare_table(TABLE)  # driver_config.py: type, default, unit, rule per key
        unknown = self.undeclared_parameters()
        if unknown:
            raise DriverConfigError(unknown[0], TABLE.unknown_message(unknown[0]))
        self.cfg = check_driver_config(values)
        cls = load_hardware(self.cfg.hardware)
        try:
            driver = cls()
        except TypeError as exc:
            raise HardwareLoadError(
                f"hardware: {self.cfg.hardware} cannot be built without arguments: {exc}"
            ) from exc
        params = read_hardware_params(self.cfg.hardware_params)
        try:
            driver.configure(params)
        except ParameterError as exc:  # the simulator's own check: it names the key
            raise HardwareLoadError(f"hardware_params: {exc}") from exc
        except (DriverError, ValueError, TypeError, KeyError, OSError) as exc:
            # a driver's configure() refusing its parameters, or its hardware not there
            raise HardwareLoadError(
                f"hardware_params: {self.cfg.hardware} refused them: {type(exc).__name__}: {exc}"
            ) from exc
        own = getattr(driver, "last_k", None)
        return driver, self.cfg.loop(driver.dt_ns, own if isinstance(own, int) else None)

    def describe(self) -> str:
        """The start-up log line's first part: what runs here."""
        end = "until stopped" if self.loop.samples >= 2**61 else f"K = {self.loop.samples} samples"
        return f"hardware {self.cfg.hardware}, {self.loop.mode}, dt = {self.driver.dt_ns * 1e-9:g} s, {end}"

    def truth_modes(self) -> int:
        """N of the ground truth's state (``ArmState.modes``), 0 without ground truth."""
        cfg = getattr(self.driver, "config", None)
        return int(getattr(cfg, "modes", 0) or 0)

    # --- ROS wiring ----------------------------------------------------------------

    def _setup_ros(self) -> None:
        loop = self.loop
        self._last_k = loop.samples
        self._throttle = Throttle(1.0)
        # Pre-allocated messages: all share one stamp object (mutated per sample); array
        # fields are assigned per sample (rclpy copies them when it does not check fields).
        self._sensors = SensorMessages()
        sm = self._sensors
        self._stamp, self._strain, self._joint = sm.stamp, sm.strain, sm.joint
        self._pub_strain = data_publisher(self, Strain, TOPICS["strain"], loop.mode)
        self._pub_joint = data_publisher(self, JointState, TOPICS["potentiometer"], loop.mode)
        if self._has_truth:
            self._truth = ArmState()
            self._truth.header.stamp = self._stamp
            self._truth.modes = self.truth_modes()
            self._clock_msg = Clock()
            self._clock_msg.clock = self._stamp
            self._pub_truth = data_publisher(self, ArmState, TOPICS["ground_truth"], loop.mode)
            self._pub_clock = data_publisher(self, Clock, "/clock", loop.mode)
        # raw: a malformed (e.g. truncated) command reaches us and is counted instead of dropped silently
        self._sub_cmd = None
        if not self.in_container:  # (in a container the command goes to the driver directly)
            self._sub_cmd = self.create_subscription(
                TorqueCommand, TOPICS["torque_command"], self._on_command_raw, DATA_QOS, raw=True
            )
        if callable(getattr(self.driver, "inject", None)):
            self._srv_inject = self.create_service(
                InjectCollision, SERVICES["inject_collision"], self._on_inject
            )
        self._srv_start = None
        if not loop.autostart:
            self._srv_start = self.create_service(Trigger, SERVICES["plant_start"], self._on_start)
        hooks = SchedulerHooks(
            publish=self.publish_sample,
            warn=self._warn,
            info=self.get_logger().info,
            fault=self._on_fault,
            finished=self._on_finished,
            alive=self.context.ok,
        )
        assert self.driver is not None
        if self.in_container:
            pass
        elif loop.mode == "lockstep":
            self.scheduler = LockstepScheduler(self.driver, self._last_k, loop.command_timeout, hooks)
        else:
            self.scheduler = RealtimeScheduler(
                self.driver, self._last_k, hooks, priority=loop.realtime_priority
            )
        if self.scheduler is not None:
            self.counters = self.scheduler.counters
        self._timer = self.create_timer(0.05, self._on_timer)
        self._waiting_logged = 0.0
        self._writers = 0  # torque_command writers matched, and since when (autostart settle)
        self._writers_since = 0.0
        self.get_logger().info(
            f"{self.describe()}; "
            + (
                f"starts when {self.resolve_topic_name(TOPICS['torque_command'])} has a publisher and "
                f"{self.resolve_topic_name(TOPICS['strain'])} {loop.min_subscribers} subscriber(s)"
                if loop.autostart
                else f"waiting for {self.resolve_service_name(SERVICES['plant_start'])}"
            )
        )

    # --- start / end -------------------------------------------------------------

    @property
    def sensor_messages(self) -> tuple[Strain, JointState]:
        """The ``strain`` and ``potentiometer`` messages of the last sample (refilled every sample)."""
        return self._strain, self._joint

    @property
    def halted(self) -> bool:
        """The range check stopped the run: no more steps (the node ends 0.3 s later, exit 4)."""
        return self._halted

    @property
    def started(self) -> bool:
        """Time has started (the scheduler's first sample, or the container's start)."""
        return self.start_requested if self.scheduler is None else self.scheduler.started

    def _ready(self, now: float) -> bool:
        if self._sub_cmd is None:  # in a container: the readers of the samples only
            return self._pub_strain.get_subscription_count() >= self.loop.min_subscribers
        writers = self._sub_cmd.get_publisher_count()
        if writers != self._writers:
            self._writers, self._writers_since = writers, now
        return (
            writers >= 1
            and now - self._writers_since >= HISTORY_SETTLE_S
            and self._pub_strain.get_subscription_count() >= self.loop.min_subscribers
        )

    def _on_start(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        if self.started or self.done:
            resp.success = False
            resp.message = "already started" if not self.done else "finished"
            return resp
        self.start()
        resp.success = True
        end = "until stopped" if self._last_k >= 2**61 else f"{self._last_k} samples"
        resp.message = f"started ({self.loop.mode}) at t_0 = 0, {end}"
        return resp

    def start(self) -> None:
        """Publish sample 0 and begin stepping (lockstep: wait for commands; realtime: start the loop)."""
        if self.started or self.done:
            return
        if self.scheduler is None:
            self.start_requested = True  # the container's loop begins
            return
        self.scheduler.start()

    def _end(self, code: int) -> None:
        self.exit_code = max(self.exit_code, code)
        self.done = True

    def _on_finished(self, summary: str) -> None:
        """After the last sample (and its answer or a short grace): log the summary, end with 0."""
        self.get_logger().info(summary)
        self._end(exit_codes.OK)

    def _on_fault(self, exc: DriverError) -> None:
        """The driver failed: a non-finite state is a range stop (exit 4), anything else exit 1."""
        if isinstance(exc, OutOfRange):
            self._out_of_range(str(exc))
        else:
            self.get_logger().error(str(exc))
            self._end(exit_codes.FAILURE)

    def _warn(self, key: str, text: str) -> None:
        self._throttle(key, self.get_logger().warning, text)

    def close(self) -> None:
        """Stop the realtime thread and close the driver (called before the node is destroyed)."""
        if isinstance(self.scheduler, RealtimeScheduler):
            self.scheduler.stop()
        if self.driver is not None and not self.in_container:  # (the container closes its own)
            try:
                self.driver.close()  # zero torque: a real arm is left safe
            except Exception as exc:  # noqa: BLE001 - closing must not hide the run's outcome
                self.get_logger().warning(f"driver close() failed: {exc}")

    def _on_timer(self) -> None:
        if self.done or not self.context.ok():
            return  # (the EventsExecutor may still deliver a timer event after SIGINT/SIGTERM)
        try:
            self._check_progress()
        except InvalidHandle:
            if self.context.ok():
                raise

    def _check_progress(self) -> None:
        now = time.monotonic()
        if not self.started:
            if self.loop.autostart and self._ready(now):
                self.start()
            elif now - self._waiting_logged > 10.0:
                if self._waiting_logged:
                    writers = "-" if self._sub_cmd is None else self._sub_cmd.get_publisher_count()
                    self.get_logger().info(
                        f"still waiting to start: torque_command publishers {writers}, "
                        f"strain subscribers {self._pub_strain.get_subscription_count()}"
                    )
                self._waiting_logged = now
            return
        if isinstance(self.scheduler, LockstepScheduler):
            timeout = self.scheduler.poll()  # (or, after the last sample, the end of its grace)
            if timeout is not None:
                self.get_logger().error(timeout)
                self._end(exit_codes.PLANT_COMMAND_TIMEOUT)

    # --- samples -------------------------------------------------------------------

    def publish_sample(self, sample: Sample) -> None:
        """Publish what the driver read: strain, potentiometer (and ground_truth, /clock if it has them)."""
        self.publish_sensors(sample)
        if self._has_truth:
            self.publish_truth(sample, self.driver.snapshot())  # type: ignore[union-attr]

    def publish_sensors(self, sample: Sample) -> None:
        """Publish ``strain`` y1, y2 and ``potentiometer`` θ1, θ2 (effort: the torque over [t_{k-1}, t_k))."""
        self._sensors.fill(sample)
        self.emit(self._pub_strain, self._strain)
        self.emit(self._pub_joint, self._joint)

    def publish_truth(self, sample: Sample, snapshot: Any) -> None:
        """Publish ``ground_truth`` and ``/clock`` of ``sample``; the range check may end the run (exit 4).

        ``snapshot``: the driver's ``snapshot()`` taken when the sample was read (a loop container
        calls this after its ``write``, off the critical path). Nothing without ground truth.
        """
        if not self._has_truth:
            return
        t_ns = sample.stamp_ns
        truth = self.driver.truth(snapshot)  # type: ignore[union-attr]
        self._truth.state = array.array("d", truth.state.tobytes())
        self._truth.tip.x = float(truth.tip[0])
        self._truth.tip.y = float(truth.tip[1])
        self._truth.applied_torque = sample.torque if sample.torque is not None else np.zeros(2)
        self._truth.collision_applied = truth.collision_applied
        ratio = truth.deflection_ratio
        self._truth.deflection_ratio = ratio
        self._truth.bending_stress = truth.bending_stress
        self._truth.contact_force = truth.contact_force
        c = self.counters
        self._truth.rejected_commands = c.rejected
        self._truth.late_commands = c.late
        self._truth.missing_commands = c.missing
        self.emit(self._pub_truth, self._truth)
        self.emit(self._pub_clock, self._clock_msg)
        if ratio.max() > self.loop.deflection_limit:
            i = int(np.argmax(ratio))
            k = t_ns // self.driver.dt_ns  # type: ignore[union-attr]
            self._out_of_range(
                f"beam {i + 1} deflection {100 * ratio[i]:.1f} % of l{i + 1} > deflection_limit "
                f"{100 * self.loop.deflection_limit:.0f} % at t = {t_ns * 1e-9:.3f} s (k = {k}): the "
                f"small-deflection beam model no longer holds"
            )

    def _out_of_range(self, why: str) -> None:
        """Stop the run: the state left the range where the model is physics (exit code 4).

        Nothing is stepped or published after this; the node lingers 0.3 s before it ends so
        that the last sample (the one out of range) reaches the recorder and the other nodes.
        """
        if self.done or self._halted:
            return
        self._halted = True
        self.get_logger().error(f"out of range: {why}")
        if self.scheduler is not None:
            self.scheduler.halt()
        timer = threading.Timer(0.3, self._end, args=(exit_codes.PLANT_OUT_OF_RANGE,))
        timer.daemon = True
        timer.start()

    # --- commands ------------------------------------------------------------------

    def _on_command_raw(self, data: bytes) -> None:
        if self.done or self._halted or not self.context.ok() or self.scheduler is None:
            return
        try:
            msg = deserialize_message(data, TorqueCommand)
        except Exception:  # noqa: BLE001 - any undecodable payload is bad input, never a crash
            self.scheduler.reject(
                "malformed", f"torque_command: malformed message ({len(data)} bytes) rejected"
            )
            return
        f = finite_vector(msg.torque, 2)
        if f is None:
            self.scheduler.reject(
                "nonfinite", f"torque_command: non-finite or wrong-size torque {msg.torque!r} rejected"
            )
            return
        safe_stop = bool(getattr(msg, "safe_stop", False))
        self.scheduler.on_command(stamp_to_ns(msg.header.stamp), f, safe_stop)

    # --- collision injection (a simulated driver) ---------------------------------

    def _on_inject(
        self, req: InjectCollision.Request, resp: InjectCollision.Response
    ) -> InjectCollision.Response:
        ok, text = self.inject(int(req.link), float(req.position), float(req.impulse), float(req.time))
        resp.success = ok
        resp.message = text
        if ok:
            self.get_logger().info(f"inject_collision: {text}")
        else:
            self._throttle("inject", self.get_logger().warning, f"inject_collision refused: {text}")
        return resp

    def inject(self, link: int, position: float, impulse: float, t_c: float) -> tuple[bool, str]:
        """Schedule an impulse (eq. 5); ``t_c`` = 0 means the next sample. Return (accepted, message)."""
        if self.done:
            return False, "the run has finished"
        inject = getattr(self.driver, "inject", None)
        if inject is None:
            return False, "this driver cannot inject collisions"
        return inject(link, position, impulse, t_c)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run flexarm_sim driver``; returns the process exit code."""
    return run_node(DriverNode, args=args)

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

import array
import dataclasses
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidHandle
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from flexarm_msgs.msg import ArmState, Strain, TorqueCommand
from flexarm_msgs.srv import InjectCollision
from flexarm_sim.core.params import ArmParams, ParameterError
from flexarm_sim.hardware import DriverError, OutOfRange, Sample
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

__all__ = ["DEFAULTS", "ConfigError", "PlantConfig", "PlantNode", "SensorMessages", "check_config", "main"]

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


class PlantNode(FlexarmNode):
    """Simulator node: the simulated arm (``SimDriver``) and a scheduler behind the topic contract."""

    def __init__(self, *, in_container: bool = False, **kwargs: Any) -> None:
        """The plant node; ``in_container``: driven by the loop container, not by a scheduler.

        In a container there is no scheduler and no command subscription: the container
        reads and writes :attr:`driver` itself, calls :meth:`publish_sample` and waits for
        :attr:`start_requested` (``plant/start``, or autostart once ``strain`` has its readers).
        """
        kwargs.setdefault("namespace", DEFAULT_NAMESPACE)
        super().__init__("plant", **kwargs)
        self.done = False
        self.exit_code = EXIT_OK
        self._halted = False  # out of range: no more steps, the node ends shortly
        self.in_container = in_container
        self.start_requested = False  # in a container: plant/start called (or autostart ready)
        self.scheduler: LockstepScheduler | RealtimeScheduler | None = None
        self.counters = CommandCounters()  # the scheduler's own once there is one
        try:
            self.cfg = self._read_parameters()
            self._setup_core()
        except (ConfigError, ParameterError) as exc:
            self.get_logger().error(f"bad parameter: {exc}")
            self._end(EXIT_BAD_PARAMETER)
            return
        self._setup_ros()

    # --- configuration ---------------------------------------------------------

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

    def _setup_core(self) -> None:
        self.driver = SimDriver()
        self.driver.configure(self.cfg)  # build_plant: ConfigError names the key
        core = self.driver.core
        assert core is not None
        self.params, self.model, self.plant = core.params, core.model, core.plant
        self.beam_range, self.substeps, self.compiled_core = core.beam_range, core.substeps, core.compiled

    def _setup_ros(self) -> None:
        cfg = self.cfg
        self._last_k = cfg.samples
        self._lockstep = cfg.mode == "lockstep"
        self._throttle = Throttle(1.0)
        # Pre-allocated messages: all four share one stamp object (mutated per sample); array
        # fields are assigned per sample (rclpy copies them when it does not check fields).
        self._sensors = SensorMessages()
        sm = self._sensors
        self._stamp, self._strain, self._joint = sm.stamp, sm.strain, sm.joint
        self._truth = ArmState()
        self._truth.header.stamp = self._stamp
        self._truth.modes = cfg.modes
        self._clock_msg = Clock()
        self._clock_msg.clock = self._stamp
        # publishers first (the sample topics), then the command path
        self._pub_strain = data_publisher(self, Strain, TOPICS["strain"], cfg.mode)
        self._pub_joint = data_publisher(self, JointState, TOPICS["potentiometer"], cfg.mode)
        self._pub_truth = data_publisher(self, ArmState, TOPICS["ground_truth"], cfg.mode)
        self._pub_clock = data_publisher(self, Clock, "/clock", cfg.mode)
        # raw: a malformed (e.g. truncated) command reaches us and is counted instead of dropped silently
        self._sub_cmd = None
        if not self.in_container:  # (in a container the command goes to the driver directly)
            self._sub_cmd = self.create_subscription(
                TorqueCommand, TOPICS["torque_command"], self._on_command_raw, DATA_QOS, raw=True
            )
        self._srv_inject = self.create_service(InjectCollision, SERVICES["inject_collision"], self._on_inject)
        self._srv_start = None
        if not cfg.autostart:
            self._srv_start = self.create_service(Trigger, SERVICES["plant_start"], self._on_start)
        hooks = SchedulerHooks(
            publish=self.publish_sample,
            warn=self._warn,
            info=self.get_logger().info,
            fault=self._on_fault,
            finished=self._on_finished,
            alive=self.context.ok,
        )
        if self.in_container:
            pass
        elif self._lockstep:
            self.scheduler = LockstepScheduler(self.driver, self._last_k, cfg.command_timeout, hooks)
        else:
            self.scheduler = RealtimeScheduler(
                self.driver, self._last_k, hooks, priority=cfg.realtime_priority
            )
        if self.scheduler is not None:
            self.counters = self.scheduler.counters
        self._timer = self.create_timer(0.05, self._on_timer)
        self._waiting_logged = 0.0
        self._writers = 0  # torque_command writers matched, and since when (autostart settle)
        self._writers_since = 0.0
        self.get_logger().info(
            f"{cfg.mode}, dt = {cfg.dt} s, K = {self._last_k} samples ({cfg.duration} s), N = {cfg.modes} "
            f"({self.substeps} RK4 sub-steps), "
            f"seed {cfg.seed}, noise process={cfg.process_noise} observation={cfg.observation_noise}, "
            f"core {'compiled' if self.compiled_core else 'numpy'}; "
            + (
                f"starts when {self.resolve_topic_name(TOPICS['torque_command'])} has a publisher and "
                f"{self.resolve_topic_name(TOPICS['strain'])} {cfg.min_subscribers} subscriber(s)"
                if cfg.autostart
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
            return self._pub_strain.get_subscription_count() >= self.cfg.min_subscribers
        writers = self._sub_cmd.get_publisher_count()
        if writers != self._writers:
            self._writers, self._writers_since = writers, now
        return (
            writers >= 1
            and now - self._writers_since >= HISTORY_SETTLE_S
            and self._pub_strain.get_subscription_count() >= self.cfg.min_subscribers
        )

    def _on_start(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        if self.started or self.done:
            resp.success = False
            resp.message = "already started" if not self.done else "finished"
            return resp
        self.start()
        resp.success = True
        resp.message = f"started ({self.cfg.mode}) at t_0 = 0, {self._last_k} samples"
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
        self._end(EXIT_OK)

    def _on_fault(self, exc: DriverError) -> None:
        """The driver failed: a non-finite state is a range stop (exit 4), anything else exit 1."""
        if isinstance(exc, OutOfRange):
            self._out_of_range(str(exc))
        else:
            self.get_logger().error(str(exc))
            self._end(EXIT_SIMULATION_ERROR)

    def _warn(self, key: str, text: str) -> None:
        self._throttle(key, self.get_logger().warning, text)

    def close(self) -> None:
        """Stop the realtime thread (called by run_nodes before the node is destroyed)."""
        if isinstance(self.scheduler, RealtimeScheduler):
            self.scheduler.stop()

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
            if self.cfg.autostart and self._ready(now):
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
                self._end(EXIT_COMMAND_TIMEOUT)

    # --- samples -------------------------------------------------------------------

    def publish_sample(self, sample: Sample) -> None:
        """Publish y(k), potentiometer(k), ground_truth(k), /clock of the sample the scheduler read."""
        self.publish_sensors(sample)
        self.publish_truth(sample, self.driver.snapshot())

    def publish_sensors(self, sample: Sample) -> None:
        """Publish ``strain`` y1, y2 and ``potentiometer`` θ1, θ2 (effort: the torque over [t_{k-1}, t_k))."""
        assert sample.torque is not None  # the simulator always knows the torque it applied
        self._sensors.fill(sample)
        self.emit(self._pub_strain, self._strain)
        self.emit(self._pub_joint, self._joint)

    def publish_truth(self, sample: Sample, snapshot: Any) -> None:
        """Publish ``ground_truth`` and ``/clock`` of ``sample``; the range check may end the run (exit 4).

        ``snapshot``: ``SimDriver.snapshot()`` taken when the sample was read (a loop container
        calls this after its ``write``, off the critical path).
        """
        t_ns = sample.stamp_ns
        truth = self.driver.truth(snapshot)
        self._truth.state = array.array("d", truth.state.tobytes())
        self._truth.tip.x = float(truth.tip[0])
        self._truth.tip.y = float(truth.tip[1])
        self._truth.applied_torque = sample.torque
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
        if ratio.max() > self.cfg.deflection_limit:
            i = int(np.argmax(ratio))
            k = t_ns // self.driver.dt_ns
            self._out_of_range(
                f"beam {i + 1} deflection {100 * ratio[i]:.1f} % of l{i + 1} > deflection_limit "
                f"{100 * self.cfg.deflection_limit:.0f} % at t = {t_ns * 1e-9:.3f} s (k = {k}): the "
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
        timer = threading.Timer(0.3, self._end, args=(EXIT_OUT_OF_RANGE,))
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

    # --- collision injection ------------------------------------------------------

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
            return False, "the plant has finished"
        return self.driver.inject(link, position, impulse, t_c)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run flexarm_sim plant``; returns the process exit code."""
    return run_node(PlantNode, args=args)

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""ROS 2 node ``plant``: the simulated flexible arm on the topic contract of docs/design.md.

Adapter only: the physics (model, RK4, noise, collisions) lives in
:mod:`flexarm_sim.core`; this node moves samples and commands between the core
``Plant`` and DDS.

Publishes every sample k (stamp t_k = k dt, integer nanoseconds):
``strain`` (y1, y2), ``potentiometer`` (theta1, theta2 = y3, y4; effort = the
torque applied over [t_{k-1}, t_k)), ``ground_truth`` and ``/clock`` (= t_k).
Subscribes ``torque_command``; serves ``inject_collision`` and, with
``autostart: false``, ``plant/start``.

Timing modes (parameter ``mode``):

* ``lockstep``: publish y(k), wait for the torque command stamped t_k, integrate
  to t_{k+1}, repeat. Deterministic for a seed; as fast as the graph answers. A
  command with another stamp is rejected and counted; no command within
  ``command_timeout`` s ends the node with exit code 3.
* ``realtime``: a thread steps on an absolute 1/dt wall-clock schedule
  (``time.monotonic_ns`` deadlines, no drift) and applies the newest valid
  command (zero-order hold). The command stamped t_j belongs to the step
  [t_{j+1}, t_{j+2}); it is *late* if it arrives after that step began, and a
  step that begins without it counts as *missing*.

A ``torque_command`` with ``safe_stop`` set (the smc watchdog's zero torque: no valid
estimate for ``watchdog_timeout`` s) is never the command of a sample: in lockstep it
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
import math
import os
import sys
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
from flexarm_sim.core.simulation import Impulse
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
    build_plant,
    check_config,
    link_reach,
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
    finite_vector,
    run_node,
    stamp_to_ns,
)

__all__ = ["DEFAULTS", "ConfigError", "PlantConfig", "PlantNode", "check_config", "main"]


class PlantNode(FlexarmNode):
    """Simulator node: the core ``Plant`` behind the topic contract, lockstep or realtime."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", DEFAULT_NAMESPACE)
        super().__init__("plant", **kwargs)
        self.done = False
        self.exit_code = EXIT_OK
        self._thread: threading.Thread | None = None
        self._halted = False  # out of range: no more steps, the node ends shortly
        self._stop = threading.Event()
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
        core = build_plant(self.cfg)
        self.params, self.model, self.plant = core.params, core.model, core.plant
        self.beam_range, self.substeps, self.compiled_core = core.beam_range, core.substeps, core.compiled

    def _setup_ros(self) -> None:
        cfg = self.cfg
        self._dt_ns = cfg.dt_ns
        self._last_k = cfg.samples
        self._lockstep = cfg.mode == "lockstep"
        self._throttle = Throttle(1.0)
        # sample / command bookkeeping (realtime: shared with the loop thread under _cmd_lock)
        self._cmd_lock = threading.Lock()
        self._plant_lock = threading.Lock()
        self._started = False
        self._finishing = False
        self._k = 0  # index of the last published sample
        self._applied = np.zeros(2)  # torque over [t_{k-1}, t_k)
        self._latest = np.zeros(2)  # realtime: newest valid command (zero-order hold)
        self._latest_index = -1  # its sample index j (stamp t_j)
        self._current_step = -1  # realtime: index of the step the loop began last
        self.rejected = 0
        self.safe_stops = 0  # safe_stop commands of the controller watchdog received
        self.late = 0
        self.missing = 0
        self._wait_since = 0.0
        self._t_start = 0.0
        self._t_last = 0.0
        # Pre-allocated messages: all four share one stamp object (mutated per sample); array
        # fields are assigned per sample (rclpy copies them when it does not check fields).
        self._stamp = Time()
        self._strain = Strain()
        self._strain.header.stamp = self._stamp
        self._joint = JointState()
        self._joint.header.stamp = self._stamp
        self._joint.name = list(JOINT_NAMES)
        self._truth = ArmState()
        self._truth.header.stamp = self._stamp
        self._truth.modes = cfg.modes
        self._clock_msg = Clock()
        self._clock_msg.clock = self._stamp
        # publishers first (the sample topics), then the command path
        self._pub_strain = self.create_publisher(Strain, TOPICS["strain"], DATA_QOS)
        self._pub_joint = self.create_publisher(JointState, TOPICS["potentiometer"], DATA_QOS)
        self._pub_truth = self.create_publisher(ArmState, TOPICS["ground_truth"], DATA_QOS)
        self._pub_clock = self.create_publisher(Clock, "/clock", DATA_QOS)
        # raw: a malformed (e.g. truncated) command reaches us and is counted instead of dropped silently
        self._sub_cmd = self.create_subscription(
            TorqueCommand, TOPICS["torque_command"], self._on_command_raw, DATA_QOS, raw=True
        )
        self._srv_inject = self.create_service(InjectCollision, SERVICES["inject_collision"], self._on_inject)
        self._srv_start = None
        if not cfg.autostart:
            self._srv_start = self.create_service(Trigger, SERVICES["plant_start"], self._on_start)
        self._timer = self.create_timer(0.05, self._on_timer)
        self._waiting_logged = 0.0
        self._rt_lateness = np.zeros(self._last_k + 1)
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

    def _ready(self) -> bool:
        return (
            self._sub_cmd.get_publisher_count() >= 1
            and self._pub_strain.get_subscription_count() >= self.cfg.min_subscribers
        )

    def _on_start(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        if self._started or self.done:
            resp.success = False
            resp.message = "already started" if not self.done else "finished"
            return resp
        self.start()
        resp.success = True
        resp.message = f"started ({self.cfg.mode}) at t_0 = 0, {self._last_k} samples"
        return resp

    def start(self) -> None:
        """Publish sample 0 and begin stepping (lockstep: wait for commands; realtime: start the loop)."""
        if self._started or self.done:
            return
        self._started = True
        self._t_start = time.monotonic()
        if self._lockstep:
            self._publish_sample(0, False)
            self._wait_since = time.monotonic()
        else:
            # The loop thread must get the GIL back quickly after its sleep: the default switch
            # interval (5 ms) would show up as 5 ms wake-up jitter whenever a callback runs.
            sys.setswitchinterval(2e-4)
            self._thread = threading.Thread(target=self._realtime_loop, name="plant_realtime", daemon=True)
            self._thread.start()

    def _end(self, code: int) -> None:
        self.exit_code = max(self.exit_code, code)
        self.done = True

    def _finish(self) -> None:
        """After the last sample (and its answer or a short grace): log the summary, end with 0."""
        wall = max(self._t_last - self._t_start, 1e-9)
        msg = (
            f"done: samples 0..{self._last_k} in {wall:.3f} s wall "
            f"({self._last_k / wall:.0f} samples/s); "
            f"commands rejected {self.rejected}, late {self.late}, missing {self.missing}, "
            f"safe_stop {self.safe_stops}"
        )
        if not self._lockstep:
            lat = self._rt_lateness * 1e6
            msg += (
                f"; wake-up lateness mean {lat.mean():.0f} us, p99 {np.percentile(lat, 99):.0f} us, "
                f"max {lat.max():.0f} us, overruns {int(np.sum(lat > self.cfg.dt * 1e6))}"
            )
        self.get_logger().info(msg)
        self._end(EXIT_OK)

    def close(self) -> None:
        """Stop the realtime thread (called by run_nodes before the node is destroyed)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)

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
        if not self._started:
            if self.cfg.autostart and self._ready():
                self.start()
            elif now - self._waiting_logged > 10.0:
                if self._waiting_logged:
                    self.get_logger().info(
                        "still waiting to start: torque_command publishers "
                        f"{self._sub_cmd.get_publisher_count()}, "
                        f"strain subscribers {self._pub_strain.get_subscription_count()}"
                    )
                self._waiting_logged = now
            return
        if self._lockstep and now - self._wait_since > self.cfg.command_timeout:
            if self._finishing:  # the graph never answered the last sample: that is fine
                self._finish()
                return
            t_k = self._k * self.cfg.dt
            self.get_logger().error(
                f"no torque_command stamped t_k = {t_k:.6f} s (k = {self._k}) within command_timeout = "
                f"{self.cfg.command_timeout} s; is the controller running? "
                f"(rejected {self.rejected} commands so far)"
            )
            self._end(EXIT_COMMAND_TIMEOUT)

    # --- samples -------------------------------------------------------------------

    def _publish_sample(self, k: int, event: bool) -> None:
        """Publish y(k), potentiometer(k), ground_truth(k), /clock for the plant's current state."""
        t_ns = k * self._dt_ns
        self._stamp.sec = t_ns // 1_000_000_000
        self._stamp.nanosec = t_ns % 1_000_000_000
        y = self.plant.measure()
        f = self._applied
        self._strain.strain = y[:2]
        self._joint.position = array.array("d", y[2:4].tobytes())
        self._joint.effort = array.array("d", f.tobytes())
        self._pub_strain.publish(self._strain)
        self._pub_joint.publish(self._joint)
        self._k = k
        if k == self._last_k:
            self._t_last = time.monotonic()
        # off the critical path: the estimator already has its inputs
        v = self.plant.state
        self._truth.state = array.array("d", v.tobytes())
        tip = self.model.tip_position(v)
        self._truth.tip.x = float(tip[0])
        self._truth.tip.y = float(tip[1])
        self._truth.applied_torque = f
        self._truth.collision_applied = bool(event)
        ratio, stress = self.beam_range(v)
        self._truth.deflection_ratio = ratio
        self._truth.bending_stress = stress
        self._truth.contact_force = float(self.plant.contact_force)
        self._truth.rejected_commands = self.rejected
        self._truth.late_commands = self.late
        self._truth.missing_commands = self.missing
        self._pub_truth.publish(self._truth)
        self._pub_clock.publish(self._clock_msg)
        if ratio.max() > self.cfg.deflection_limit:
            i = int(np.argmax(ratio))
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
        self._stop.set()
        timer = threading.Timer(0.3, self._end, args=(EXIT_OUT_OF_RANGE,))
        timer.daemon = True
        timer.start()

    def _step(self, f: np.ndarray) -> bool | None:
        """Integrate one sample period with torque f; None (and the node ends, exit 1) if the core fails."""
        try:
            with self._plant_lock:
                return bool(self.plant.step(f))
        except FloatingPointError as exc:
            self._out_of_range(f"state not finite in the step from k = {self.plant.k} ({exc})")
            return None
        except ValueError as exc:
            self.get_logger().error(f"simulation failed in the step from k = {self.plant.k}: {exc}")
            self._end(EXIT_SIMULATION_ERROR)
            return None

    # --- commands ------------------------------------------------------------------

    def _reject(self, key: str, text: str) -> None:
        self.rejected += 1
        self._throttle(key, self.get_logger().warning, f"{text} (rejected {self.rejected} so far)")

    def _on_command_raw(self, data: bytes) -> None:
        if self.done or self._halted or not self.context.ok():
            return
        try:
            msg = deserialize_message(data, TorqueCommand)
        except Exception:  # noqa: BLE001 - any undecodable payload is bad input, never a crash
            self._reject("malformed", f"torque_command: malformed message ({len(data)} bytes) rejected")
            return
        f = finite_vector(msg.torque, 2)
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if f is None:
            self._reject(
                "nonfinite", f"torque_command: non-finite or wrong-size torque {msg.torque!r} rejected"
            )
            return
        if bool(getattr(msg, "safe_stop", False)):
            self._on_safe_stop(f, stamp_ns)
        elif self._lockstep:
            self._on_command_lockstep(f, stamp_ns)
        else:
            self._on_command_realtime(f, stamp_ns)

    def _on_safe_stop(self, f: np.ndarray, stamp_ns: int) -> None:
        """The controller watchdog's safe stop: lockstep ignores it, realtime holds its torque."""
        self.safe_stops += 1
        if not self._lockstep:
            with self._cmd_lock:
                self._latest = f  # the held torque; _latest_index stays: the step still counts missing
        self._throttle(
            "safe_stop",
            self.get_logger().warning,
            f"safe_stop torque_command stamped {stamp_ns * 1e-9:.9f} s "
            + ("ignored (lockstep waits for the real command)" if self._lockstep else "held")
            + f" ({self.safe_stops} so far)",
        )

    def _on_command_lockstep(self, f: np.ndarray, stamp_ns: int) -> None:
        if self.done:
            return
        expected = self._k * self._dt_ns
        if not self._started or stamp_ns != expected:
            self._reject(
                "stamp",
                f"torque_command stamped {stamp_ns * 1e-9:.9f} s rejected: "
                + (
                    f"waiting for t_k = {expected * 1e-9:.9f} s (k = {self._k})"
                    if self._started
                    else "not started"
                ),
            )
            return
        if self._finishing:  # the graph answered the last sample
            self._finish()
            return
        event = self._step(f)
        if event is None:
            return
        self._applied = f
        self._publish_sample(self._k + 1, event)
        self._wait_since = time.monotonic()
        if self._k >= self._last_k:
            self._finishing = True
            self._wait_since = time.monotonic() - max(0.0, self.cfg.command_timeout - 1.0)

    def _on_command_realtime(self, f: np.ndarray, stamp_ns: int) -> None:
        j, rem = divmod(stamp_ns, self._dt_ns)
        with self._cmd_lock:
            published = self._k if self._started else -1
            bad = rem != 0 or j < 0 or j > published
            if not bad:
                late = self._current_step >= j + 1  # its step [t_{j+1}, t_{j+2}) has begun without it
                if late:
                    self.late += 1
                if j > self._latest_index:
                    self._latest = f
                    self._latest_index = j
        if bad:
            self._reject(
                "stamp",
                f"torque_command stamped {stamp_ns * 1e-9:.9f} s rejected: not a published sample time "
                f"(last sample t_k = {published * self._dt_ns * 1e-9:.9f} s)",
            )
        elif late:
            self._throttle(
                "late",
                self.get_logger().warning,
                f"late torque_command for t_{j} (step {j + 1} began without it; {self.late} late so far)",
            )

    # --- realtime loop ------------------------------------------------------------

    def _realtime_loop(self) -> None:
        period = self._dt_ns
        self._raise_priority()
        t0 = time.monotonic_ns() + period  # the first deadline one period ahead: the thread is running
        k = 0
        event = False
        f = self._latest
        try:
            while not self._stop.is_set():
                deadline = t0 + k * period  # absolute schedule: lateness never accumulates
                now = time.monotonic_ns()
                if deadline > now:
                    time.sleep((deadline - now) * 1e-9)
                    now = time.monotonic_ns()
                self._rt_lateness[k] = (now - deadline) * 1e-9
                last = k >= self._last_k
                with self._cmd_lock:
                    # The torque of step k is chosen at its deadline, before y(k) goes out: a command
                    # computed from y(k) acts from t_{k+1} on (causal, as on hardware).
                    if not last:
                        self._current_step = k
                        if k >= 1 and self._latest_index != k - 1:
                            self.missing += 1
                        f = self._latest
                    self._k = k
                self._publish_sample(k, event)
                if last:
                    break
                event = self._step(f)
                if event is None:
                    return
                self._applied = f
                k += 1
            else:
                return
            self._stop.wait(0.25)  # linger a moment: the last samples reach slow subscribers
            if not self._stop.is_set():
                self._finish()
        except Exception as exc:  # noqa: BLE001 - context shut down under us (SIGINT) or a real bug
            if self._stop.is_set() or not self.context.ok():
                return
            self.get_logger().error(f"realtime loop failed at k = {k}: {exc!r}")
            self._end(1)

    def _raise_priority(self) -> None:
        """Run the loop thread under SCHED_FIFO at ``realtime_priority`` (0: leave it as it is)."""
        prio = self.cfg.realtime_priority
        if not prio:
            return
        try:
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, os.sched_param(prio))
            self.get_logger().info(f"realtime loop thread runs SCHED_FIFO, priority {prio}")
        except (AttributeError, OSError) as exc:
            self.get_logger().warning(f"realtime_priority {prio} not granted ({exc}); normal scheduling")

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
        if link not in (1, 2):
            return False, f"link: must be 1 or 2, got {link}"
        reach = link_reach(self.params, link)
        if not (math.isfinite(position) and 0.0 < position <= reach):
            return False, f"position: must be in (0, {reach:g}] m on link {link}, got {position}"
        if not math.isfinite(impulse):
            return False, f"impulse: must be a finite number of N s, got {impulse}"
        if not math.isfinite(t_c) or t_c < 0:
            return False, f"time: must be >= 0 s (0 = next sample), got {t_c}"
        with self._plant_lock:
            k_now = int(self.plant.k)  # the next step integrates (t_k, t_{k+1}]
            if t_c == 0:
                t_ns = (k_now + 1) * self._dt_ns
            else:
                t_ns = int(round(t_c * 1e9))
                if t_ns <= k_now * self._dt_ns:
                    return False, (
                        f"time: t_c = {t_c} s is not after the plant's current time t_k = "
                        f"{k_now * self._dt_ns * 1e-9:.6f} s (k = {k_now})"
                    )
            if t_ns > self._last_k * self._dt_ns:
                return (
                    False,
                    f"time: t_c = {t_ns * 1e-9} s is after the end of the run ({self.cfg.duration} s)",
                )
            try:
                self.plant.schedule(Impulse(link=link, position=position, time=t_ns * 1e-9, impulse=impulse))
            except ValueError as exc:
                return False, str(exc)
        k_hit = -(-t_ns // self._dt_ns)
        return True, (
            f"impulse {impulse} N s on link {link} at x = {position} m, t_c = {t_ns * 1e-9:.6f} s "
            f"(in the step ending at sample {k_hit})"
        )


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run flexarm_sim plant``; returns the process exit code."""
    return run_node(PlantNode, args=args)

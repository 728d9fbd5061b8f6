# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""ROS 2 node ``smc``: sliding-mode tip controller with suspend control (section 5).

Adapter only: the per-sample computation is ``flexarm_controller.core.TipController``.

* on ``state_estimate(k)``: f(k) by eq. (53), published as ``torque_command``
  stamped with the estimate's t_k, plus ``reference`` and ``controller_status``;
* on ``collision``: the collision reaction (``reaction``: suspend / retract / compliant) at the
  hold point of eq. (54): the tip of the last estimate before the event's ``estimated_time``
  (core/hold_point.py);
* after a suspension the safety monitor (core/safety.py) may latch the damped stop, mode
  STOPPED, logged once at error level with its reason (``stop_reason``, ``safety_stops``);
* service ``set_suspend``: suspend / resume; a request that does not apply answers
  ``success = false`` with the reason;
* watchdog (wall clock, a liveness check): after ``watchdog_timeout`` s without a
  valid estimate it commands zero torque (see ``_on_watchdog``), reports
  ``watchdog_active`` and recovers on the next valid estimate.

Time is the estimate's stamp, never wall time (the watchdog measures only how long
the estimates have been missing). Clock origin (docs/design.md, "Driver clock"): the
controller's time is t = t_k − t0, t0 the stamp of the first estimate
(core/clock.py), so the reference (56) starts at ``start_time`` after the first
sample whatever the driver's clock origin, and so do the hold, suspend and safety
timers. An estimate stamped before the last one processed is a driver restart: t0 is
re-based on it, the controller state reset (``TipController.reset``), counted in
``ControllerStatus.driver_restarts`` and logged once per restart. Published stamps
stay the driver's. Parameters the node does not declare end it at start-up (exit 2).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from flexarm_sim.node_process import run_node
from flexarm_sim.ros_common import (
    BASE_FRAME,
    DATA_QOS,
    DEFAULT_NAMESPACE,
    SERVICES,
    TOPICS,
    FlexarmNode,
    Throttle,
    data_publisher,
    dt_to_ns,
    finite_vector,
    ns_to_stamp,
    stamp_to_ns,
)
from geometry_msgs.msg import Point, PointStamped

from flexarm_controller.core.clock import SampleClock, StampKind
from flexarm_controller.core.config import TABLE, ConfigError, build_model, validate
from flexarm_controller.core.controller import TipController
from flexarm_controller.core.supervisor import Mode
from flexarm_msgs.msg import CollisionEvent, ControllerStatus, StateEstimate, TorqueCommand
from flexarm_msgs.srv import SetSuspend
from flexarm_sim import exit_codes

NAN_POINT = (math.nan, math.nan)


class SmcNode(FlexarmNode):
    """Sliding-mode controller node (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("smc", namespace=kwargs.pop("namespace", DEFAULT_NAMESPACE), **kwargs)
        self.exit_code = 0
        self._throttle = Throttle(1.0)
        values = self.declare_table(TABLE)  # core/parameters.py: type, default, unit, rule per key
        unknown = self.undeclared_parameters()
        if unknown:
            raise ConfigError(unknown[0], TABLE.unknown_message(unknown[0]))
        self.cfg = validate(values)  # ConfigError names the key
        self.model = build_model(self.cfg)
        self.ctrl = TipController(self.model, self.cfg)
        compiled = self.ctrl.warmup()  # the model kernels now, not in the first collision's sample
        self.n = int(self.model.n_state)
        self.dt_ns = dt_to_ns(self.model.dt)
        self._check_initial_angles()
        if self.ctrl.sampled_radius >= 1.0:
            self.get_logger().warning(
                f"gains: the sampled loop of eq. (53) linearised at sigma = 0 has spectral radius "
                f"{self.ctrl.sampled_radius:.3f} >= 1 at dt = {self.model.dt} s (reduce F/delta or q)"
            )

        self.pub_cmd = data_publisher(self, TorqueCommand, TOPICS["torque_command"])
        self.pub_ref = data_publisher(self, PointStamped, TOPICS["reference"])
        self.pub_status = data_publisher(self, ControllerStatus, TOPICS["controller_status"])
        self.create_subscription(StateEstimate, TOPICS["state_estimate"], self._on_estimate, DATA_QOS)
        self.create_subscription(CollisionEvent, TOPICS["collision"], self._on_collision, DATA_QOS)
        self.create_service(SetSuspend, SERVICES["set_suspend"], self._on_set_suspend)
        # Messages built once and refilled every sample (no per-sample message construction;
        # rclpy serializes at publish, so reusing them is safe).
        self._cmd = TorqueCommand()
        self._cmd.header.frame_id = BASE_FRAME
        self._ref = PointStamped()
        self._ref.header.frame_id = BASE_FRAME
        self._status = ControllerStatus()
        self._status.header.frame_id = BASE_FRAME
        self._status.hold_position.x, self._status.hold_position.y = NAN_POINT
        self._hold_point = (None, NAN_POINT)  # (hold_position array, its (x, y)) last published

        # counters (ControllerStatus)
        self.commands_sent = 0
        self.rejected_estimates = 0
        self.watchdog_trips = 0
        self.watchdog_active = False
        self.driver_restarts = 0
        self.clock = SampleClock(self.dt_ns)  # t0 (first estimate's stamp), the last accepted stamp, the grid
        self._last_wall: float | None = None  # monotonic time of the last accepted estimate
        self._safe_ns: int | None = None  # stamp of the last zero-torque watchdog command
        self._last_sigma = math.nan
        self._prev_fired = False
        self._stop_logged = False
        self._events_k: set[int] = set()  # sample indices of collision events received
        self._early_events: list[CollisionEvent] = []  # events received before the first estimate
        self._deferred: StateEstimate | None = None
        self._sync_timer = None
        period = min(self.cfg.watchdog_timeout / 4.0, 0.005)
        self._watchdog_timer = self.create_timer(period, self._on_watchdog)
        self.get_logger().info(
            f"smc ready: N = {self.cfg.n_modes}, linearization = {self.cfg.linearization}, "
            f"F = {self.cfg.F}, delta = {self.cfg.delta}, "
            f"sampled-loop radius {self.ctrl.sampled_radius:.4f}, trajectory = {self.cfg.trajectory_kind}, "
            f"watchdog {self.cfg.watchdog_timeout * 1e3:.0f} ms, "
            f"hold-point prediction {'compiled' if compiled else 'numpy (numba off)'}"
        )

    # -- helpers --------------------------------------------------------------------
    def _check_initial_angles(self) -> None:
        tip0 = self.ctrl.kin.forward(self.cfg.initial_theta)
        ref0 = self.ctrl.reference(self.cfg.start_time)[0].p
        gap = float(np.linalg.norm(tip0 - ref0))
        if gap > 5e-3:
            self.get_logger().warning(
                f"initial_theta1/2 put the tip {gap * 1e3:.1f} mm from the trajectory start "
                f"({ref0[0]:.4f}, {ref0[1]:.4f}) m: expect a transient at the start"
            )

    def _reject(self, why: str) -> None:
        self.rejected_estimates += 1
        self._throttle("reject", self.get_logger().warning, f"state_estimate rejected: {why}")

    def _publish(self, pub: Any, msg: Any) -> None:
        """Publish (or queue: ``FlexarmNode.emit``); after SIGINT/SIGTERM a destroyed handle is no error."""
        try:
            self.emit(pub, msg)
        except Exception:  # rclpy: InvalidHandle / RCLError after the context shut down
            if self.context.ok():
                raise

    def _publish_status(self, stamp: Any) -> None:
        msg = self._status
        msg.header.stamp = stamp
        msg.mode = self.ctrl.mode.value
        msg.reaction = self.cfg.reaction
        msg.stop_reason = self.ctrl.stop_reason
        msg.safety_stops = self.ctrl.safety_stops
        msg.watchdog_active = self.watchdog_active
        hp = self.ctrl.hold_position
        if hp is not self._hold_point[0]:  # the hold point changes on suspend only
            xy = NAN_POINT if hp is None else (float(hp[0]), float(hp[1]))
            self._hold_point = (hp, xy)
            msg.hold_position.x, msg.hold_position.y = xy
        msg.sigma_norm = float(self._last_sigma)
        msg.commands_sent = self.commands_sent
        msg.saturated_commands = self.ctrl.saturated_commands
        msg.rejected_estimates = self.rejected_estimates
        msg.watchdog_trips = self.watchdog_trips
        msg.driver_restarts = self.driver_restarts
        self._publish(self.pub_status, msg)

    def _publish_command(self, stamp: Any, f: Sequence[float], safe_stop: bool = False) -> None:
        cmd = self._cmd
        cmd.header.stamp = stamp
        cmd.torque[0] = float(f[0])
        cmd.torque[1] = float(f[1])
        cmd.safe_stop = bool(safe_stop)
        self._publish(self.pub_cmd, cmd)
        self.commands_sent += 1

    # -- callbacks ------------------------------------------------------------------
    def _on_estimate(self, msg: StateEstimate) -> None:
        if self._deferred is not None:  # keep the order: the deferred one goes first
            self._flush_deferred()
        t_ns = stamp_to_ns(msg.header.stamp)
        st = self.clock.classify(t_ns)
        if st.kind is StampKind.REPEAT:
            self._reject(f"repeated stamp {t_ns * 1e-9:.6f} s")
            return
        if st.kind is StampKind.OFF_GRID:
            self._reject(f"stamp {t_ns * 1e-9:.9f} s is off the sample grid t0 + k dt (more than 1 us)")
            return
        v = finite_vector(msg.state, self.n)  # a RESTART stamp is handled in _process
        if v is None:
            self._reject(f"state must be {self.n} finite values, got {len(msg.state)}")
            if len(msg.state) == self.n and self.ctrl.mode is not Mode.TRACKING:
                # after a detection an inconsistent estimate is a safety rule (d): the core
                # latches the damped stop and commands zero torque for this sample
                self._process(msg, t_ns, np.asarray(msg.state, dtype=float))
            return
        k = self._k(t_ns)
        rising = bool(msg.detector_fired) and not self._prev_fired
        wait = (
            rising
            and self.cfg.collision_sync_timeout > 0.0
            and self.cfg.suspend_on_collision
            and self.ctrl.mode is Mode.TRACKING
            and k not in self._events_k
        )
        if wait:
            # The collision event of this sample may still be in flight on its own topic:
            # wait for it (bounded) so that the suspend acts on this very sample (determinism).
            self._deferred = msg
            self._sync_timer = self.create_timer(self.cfg.collision_sync_timeout, self._flush_deferred)
            return
        self._process(msg, t_ns, v)

    def _flush_deferred(self) -> None:
        if self._sync_timer is not None:
            self._sync_timer.cancel()
            self.destroy_timer(self._sync_timer)
            self._sync_timer = None
        msg, self._deferred = self._deferred, None
        if msg is not None:
            t_ns = stamp_to_ns(msg.header.stamp)
            v = finite_vector(msg.state, self.n)
            self._process(msg, t_ns, v if v is not None else np.asarray(msg.state, dtype=float))

    def _k(self, t_ns: int) -> int:
        """Sample index relative to t0 (the stamp itself before the first estimate)."""
        rel = self.clock.relative_ns(t_ns)
        return int(round((t_ns if rel is None else rel) / self.dt_ns))

    def _driver_restart(self, t_ns: int) -> None:
        """The driver's clock went back: re-base t0, reset the controller state, count and log it."""
        last = self.clock.last_ns
        self.clock.reset()
        self.ctrl.reset()
        self.driver_restarts += 1
        self._prev_fired = False
        self._stop_logged = False
        self._events_k.clear()
        self._safe_ns = None
        self.get_logger().warning(
            f"driver restart: estimate stamped {t_ns * 1e-9:.6f} s after {(last or 0) * 1e-9:.6f} s; "
            f"clock origin t0 re-based, controller reset to TRACKING (driver_restarts {self.driver_restarts})"
        )

    def _process(self, msg: StateEstimate, t_ns: int, v: np.ndarray) -> None:
        self._prev_fired = bool(msg.detector_fired)
        mode_before = self.ctrl.mode
        st = self.clock.classify(t_ns)
        if st.kind in (StampKind.REPEAT, StampKind.OFF_GRID):  # (a deferred one overtaken by a later one)
            self._reject(f"{st.kind.value} stamp {t_ns * 1e-9:.9f} s")
            return
        if st.kind is StampKind.RESTART:
            self._driver_restart(t_ns)
            st = self.clock.classify(t_ns)
        self.clock.accept(st)
        if self._early_events:  # events that came before the first estimate, now that t0 is set
            early, self._early_events = self._early_events, []
            for ev in early:
                self._on_collision(ev)
        out = self.ctrl.step(st.t, v, nis=float(msg.nis))
        self._last_wall = time.monotonic()
        self._safe_ns = None
        self._last_sigma = out.sigma_norm
        if self.ctrl.stop_note:  # a planned stop (core/stop.py): what it predicts, once per stop
            self.get_logger().info(self.ctrl.stop_note)
            self.ctrl.stop_note = ""
        if out.mode is Mode.STOPPED:
            if not self._stop_logged:
                self._stop_logged = True
                self.get_logger().error(f"safety stop at t = {t_ns * 1e-9:.3f} s: {self.ctrl.last_message}")
        elif out.mode is not mode_before and self.ctrl.last_message:
            self.get_logger().warning(self.ctrl.last_message)
        if self.watchdog_active:
            self.watchdog_active = False
            self.get_logger().info(f"watchdog: estimates back at t = {t_ns * 1e-9:.3f} s, control resumed")
        if out.saturated:
            # formatted only when logged (numpy's str costs ~0.1 ms, here at up to 1 kHz)
            self._throttle(
                "sat", self.get_logger().warning, lambda: f"torque saturated: {out.f_raw} N m -> {out.f} N m"
            )
        stamp = msg.header.stamp
        self._publish_command(stamp, out.f)
        ref = self._ref
        ref.header.stamp = stamp
        ref.point.x = float(out.reference[0])
        ref.point.y = float(out.reference[1])
        self._publish(self.pub_ref, ref)
        self._publish_status(stamp)

    def _on_collision(self, msg: CollisionEvent) -> None:
        t_ns = stamp_to_ns(msg.header.stamp)
        rel = self.clock.relative_ns(t_ns)
        if rel is None:
            # before the first estimate: the event's own topic can overtake the estimates (DDS
            # orders one topic only); kept, and taken once the first estimate has set t0
            self._early_events.append(msg)
            return
        if rel < 0:
            # stamped before t0: an event of the driver's previous run
            self.ctrl.collisions_ignored += 1
            self.get_logger().info(
                f"collision event stamped {t_ns * 1e-9:.6f} s ignored: " + "older than the clock origin t0"
            )
            return
        self._events_k.add(self._k(t_ns))
        on_ns = stamp_to_ns(msg.estimated_time)
        on_rel = on_ns - (t_ns - rel)
        # unset (0), not earlier than the event or before t0: unknown
        t_onset = on_rel * 1e-9 if on_ns != 0 and 0 <= on_rel < rel else None
        ok, text = self.ctrl.notify_collision(rel * 1e-9, t_onset)
        text = f"collision event at t = {t_ns * 1e-9:.3f} s (link {msg.link}, {msg.method}): {text}"
        # one severity per call site (rclpy refuses to change it between calls)
        if ok:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        if self._deferred is not None:
            self._flush_deferred()

    def _on_set_suspend(self, request: SetSuspend.Request, response: SetSuspend.Response) -> Any:
        ok, text = self.ctrl.set_suspend(bool(request.suspend))
        response.success = bool(ok)
        response.message = text
        hp = self.ctrl.hold_position if self.ctrl.mode is not Mode.TRACKING else None
        hp = NAN_POINT if hp is None else (float(hp[0]), float(hp[1]))
        response.hold_position = Point(x=hp[0], y=hp[1], z=0.0)
        if ok:
            self.get_logger().info(f"set_suspend({request.suspend}): {text}")
        else:
            self.get_logger().warning(f"set_suspend({request.suspend}): {text}")
        return response

    def _on_watchdog(self) -> None:
        """Safe state: zero torque when no valid estimate came for ``watchdog_timeout`` s (wall clock).

        Zero torque, not "hold": without estimates there is no feedback, and a
        held non-zero torque keeps accelerating a horizontal arm; with zero
        torque the arm coasts and the Kelvin-Voigt damping takes the vibration
        out. The command is repeated every timeout while the estimates stay
        away, stamped one sample after the previous command (t_last + dt, ...),
        with ``safe_stop = true``: a lockstep plant never takes it as the command
        of that sample (the real one, computed when the estimate comes, is), a
        realtime plant holds it until a real command arrives, and the ukf never
        lets it replace a real command of the same stamp. So the default 20 ms
        works under a plain ``ros2 run`` of the nodes in either timing mode.
        Armed after the first valid estimate.
        """
        last_ns = self.clock.last_ns
        if self._last_wall is None or last_ns is None:
            return
        now = time.monotonic()
        if now - self._last_wall < self.cfg.watchdog_timeout:
            return
        if not self.watchdog_active:
            self.watchdog_active = True
            self.watchdog_trips += 1
            self.get_logger().error(
                f"watchdog: no valid state_estimate for {self.cfg.watchdog_timeout * 1e3:.0f} ms "
                f"after t = {last_ns * 1e-9:.3f} s: commanding zero torque (safe_stop)"
            )
        self._last_wall = now  # next safe command after another timeout
        self._safe_ns = (self._safe_ns if self._safe_ns is not None else last_ns) + self.dt_ns
        stamp = ns_to_stamp(self._safe_ns)
        self._publish_command(stamp, (0.0, 0.0), safe_stop=True)
        self._publish_status(stamp)

    def close(self) -> None:
        """Release timers (called by ``run_node`` before the node is destroyed)."""
        if self._sync_timer is not None:
            self._sync_timer.cancel()


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``smc``: run the node; exit 2 with the key named on a bad parameter."""
    try:
        return run_node(SmcNode, args=args)
    except ConfigError as exc:
        print(f"smc: bad parameter: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER


if __name__ == "__main__":
    sys.exit(main())

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""ROS 2 node ``ukf``: UKF state estimate and collision events (adapter only; algorithms in ``core``).

Subscribes ``strain``, ``potentiometer`` and ``torque_command``; publishes
``state_estimate`` (every sample) and ``collision`` (once per detected
collision); serves ``ukf/reset`` (std_srvs/Trigger). Follows the lockstep
protocol of docs/design.md: sample k is filtered when both halves with stamp
t_k are in and the torque applied over [t_{k−1}, t_k) is known
(``potentiometer.effort``, else the ``torque_command`` stamped t_{k−1}).

Driver clock (docs/design.md, "Driver clock"): any clock origin works (the filter
uses stamp differences only). A complete sample stamped before the last processed
one (not a repeat) is a driver restart: the filter is re-initialised from v̂0, P0,
the assembler cleared and the detectors re-armed, logged once per restart and
counted (``driver_restarts``, in the periodic counters line and at exit). A gap
of more than ``max_gap`` intervals re-initialises the filter (``gap_resets``).
``ukf/reset`` also forgets the last stamp. Parameters the node does not declare
(a typo in a params file or ``-p``) end it at start-up with exit code 2.

Run: ``ros2 run flexarm_estimator ukf [--ros-args -r __ns:=/flexarm -p detector:=nis]``.
"""

from __future__ import annotations

import array
import math
import sys
from typing import Any

import numpy as np
from flexarm_sim.node_process import run_node
from flexarm_sim.ros_common import (
    BASE_FRAME,
    DATA_QOS,
    DEFAULT_NAMESPACE,
    JOINT_NAMES,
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
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from flexarm_msgs.msg import CollisionEvent, StateEstimate, Strain, TorqueCommand
from flexarm_sim import exit_codes

from .core.assembler import SampleAssembler
from .core.config import TABLE, ParameterError, build_estimator, parse_settings
from .core.estimator import Estimate


def _doubles(a: np.ndarray) -> array.array:
    """A float64[] message field from a numpy vector (its bytes: ~7x cheaper than element-wise)."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return out


#: momentum_residual while the momentum observer is off
_NAN2 = np.full(2, math.nan)


class UkfNode(FlexarmNode):
    """The ``ukf`` node of the topic contract (docs/design.md)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("ukf", namespace=DEFAULT_NAMESPACE, **kwargs)
        self.exit_code = 0
        values = self.declare_table(TABLE)  # core/parameters.py: type, default, unit, rule per key
        unknown = self.undeclared_parameters()
        if unknown:
            raise ParameterError(unknown[0], TABLE.unknown_message(unknown[0]))
        self.settings = parse_settings(values)  # ParameterError names the key
        s = self.settings
        self.estimator = build_estimator(s)
        self.model = self.estimator.ukf.model
        # Compile (or load from numba's cache) the model kernel now, not at the first sample:
        # an empty cache costs seconds, longer than the plant's lockstep command timeout.
        warmup = getattr(self.model, "warmup", None)
        if callable(warmup):
            warmup()
        self.dt_ns = dt_to_ns(self.model.dt)
        self.assembler = SampleAssembler(self.dt_ns, max_gap=s.max_gap)
        self.driver_restarts = 0
        self.rejected: dict[str, int] = {}
        self.throttle = Throttle(s.log_throttle_period)
        self.collisions = 0

        self.pub_est = data_publisher(self, StateEstimate, TOPICS["state_estimate"])
        self.pub_col = data_publisher(self, CollisionEvent, TOPICS["collision"])
        # the refined isolation of the last event, isolation_window after it (core/isolation.py)
        self.pub_iso = data_publisher(self, CollisionEvent, TOPICS["collision_isolation"])
        self.create_subscription(Strain, TOPICS["strain"], self._on_strain, DATA_QOS)
        self.create_subscription(JointState, TOPICS["potentiometer"], self._on_potentiometer, DATA_QOS)
        self.create_subscription(TorqueCommand, TOPICS["torque_command"], self._on_torque, DATA_QOS)
        self.create_service(Trigger, SERVICES["ukf_reset"], self._on_reset)
        self._counters_timer = self.create_timer(10.0, self._log_counters)
        # The estimate message is built once and refilled every sample (rclpy serializes at
        # publish, so reusing it is safe): no per-sample message construction.
        self._est_msg = StateEstimate()
        self._est_msg.header.frame_id = BASE_FRAME
        self._est_msg.tip.z = 0.0
        thr = self.estimator.monitor.threshold
        self.get_logger().info(
            f"ukf: N={s.modes}, n={self.model.n_state}, dt={self.model.dt} s, kappa={s.kappa}, "
            f"detector={s.detector} (threshold {thr:.6g}), namespace {self.get_namespace()}"
        )

    # ------------------------------------------------------------ bad input
    def _reject(self, reason: str, text: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1
        self.throttle(reason, self.get_logger().warning, f"rejected {reason}: {text}")

    @property
    def samples_rejected(self) -> int:
        """Rejected messages, plus samples dropped by the assembler (stale, duplicate, incomplete)."""
        c = self.assembler.counters
        return (
            sum(self.rejected.values()) + c.stale + c.duplicate + c.incomplete + c.stale_commands + c.off_grid
        )

    # ------------------------------------------------------------ callbacks
    def _on_strain(self, msg: Strain) -> None:
        y = finite_vector(msg.strain, 2)
        if y is None:
            self._reject("strain", f"non-finite or wrong size {list(msg.strain)}")
            return
        self._run(self.assembler.add_strain(stamp_to_ns(msg.header.stamp), y))

    def _on_potentiometer(self, msg: JointState) -> None:
        names = list(msg.name)
        if sorted(names) != sorted(JOINT_NAMES) or len(names) != 2:
            self._reject("potentiometer", f"joint names {names}, expected {list(JOINT_NAMES)}")
            return
        order = [names.index(j) for j in JOINT_NAMES]
        theta = finite_vector(msg.position, 2)
        if theta is None:
            self._reject("potentiometer", f"position non-finite or wrong size {list(msg.position)}")
            return
        effort = None
        if len(msg.effort) > 0:
            effort = finite_vector(msg.effort, 2)
            if effort is None:
                self._reject("potentiometer", f"effort non-finite or wrong size {list(msg.effort)}")
                return
            effort = effort[order]
        self._run(self.assembler.add_potentiometer(stamp_to_ns(msg.header.stamp), theta[order], effort))

    def _on_torque(self, msg: TorqueCommand) -> None:
        f = finite_vector(msg.torque, 2)
        if f is None:
            self._reject("torque_command", f"non-finite or wrong size {list(msg.torque)}")
            return
        safe = bool(getattr(msg, "safe_stop", False))
        self._run(self.assembler.add_torque_command(stamp_to_ns(msg.header.stamp), f, safe_stop=safe))

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.estimator.reset()
        self.assembler.forget_clock()
        response.success = True
        response.message = "ukf re-initialised to v0, P0; detectors re-armed; last stamp forgotten"
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------- publish
    def counters_line(self) -> str:
        """The assembler's and the node's counters in one line (logged every 10 s and at exit)."""
        c = self.assembler.counters
        return (
            f"counters: samples {self.estimator.samples_processed}, driver_restarts {self.driver_restarts}, "
            f"gap_resets {c.gap_resets}, stale {c.stale}, duplicate {c.duplicate}, "
            f"incomplete {c.incomplete}, off_grid {c.off_grid}, "
            f"stale_commands {c.stale_commands}, torque_fallbacks {c.torque_fallbacks}, "
            f"rejected {dict(sorted(self.rejected.items()))}"
        )

    def _log_counters(self) -> None:
        self.get_logger().info(self.counters_line())

    def close(self) -> None:
        """Log the counters once more before the node goes (called by ``run_node``)."""
        try:
            self._counters_timer.cancel()
        except Exception:  # noqa: BLE001 - the timer is already destroyed after the context shut down
            pass
        try:
            self.get_logger().info(self.counters_line())
        except Exception:  # noqa: BLE001 - logging after the context shut down
            pass

    def _run(self, samples: list) -> None:
        for sample in samples:
            if sample.driver_restart:
                self.driver_restarts += 1
                self.estimator.reset()  # v̂0, P0, detectors re-armed, isolator cleared
                self.get_logger().warning(
                    f"driver restart: sample stamped {sample.t_ns * 1e-9:.6f} s is older than the last one "
                    f"processed; filter re-initialised from v0, P0, detectors re-armed "
                    f"(driver_restarts {self.driver_restarts})"
                )
            elif sample.gap_reset:
                self.estimator.reset()
                self.throttle(
                    "gap",
                    self.get_logger().warning,
                    f"gap of more than max_gap = {self.settings.max_gap} samples before t = "
                    f"{sample.t_ns * 1e-9:.6f} s: filter re-initialised from v0, P0 "
                    f"(gap_resets {self.assembler.counters.gap_resets})",
                )
            est = self.estimator.process(sample)
            if est is None:
                self._reject("filter", f"no finite estimate at t = {sample.t_ns * 1e-9:.6f} s")
                continue
            self._publish(est)

    def _publish(self, est: Estimate) -> None:
        r = est.result
        mon = est.monitor
        sel = mon.selected
        e = self.estimator
        stamp = ns_to_stamp(est.t_ns)
        msg = self._est_msg
        msg.header.stamp = stamp
        msg.state = _doubles(r.x)
        msg.covariance_diagonal = _doubles(np.diagonal(r.P))
        msg.tip.x = float(est.tip[0])
        msg.tip.y = float(est.tip[1])
        msg.residual_r = r.r
        msg.nis = r.nis
        msg.strain_nis = float(mon.strain_nis.statistic)
        mom = est.momentum
        if mom is None:
            msg.momentum = math.nan
            msg.momentum_residual = _NAN2
        else:
            msg.momentum = mom.statistic
            msg.momentum_residual = mom.residual
        msg.detector = mon.method
        msg.threshold = sel.threshold
        msg.detector_fired = sel.above
        msg.samples_processed = e.samples_processed
        msg.samples_rejected = self.samples_rejected
        msg.covariance_repairs = e.covariance_repairs
        msg.step_time_us = est.step_time_us
        msg.step_time_max_us = e.step_time_max_us
        msg.deadline_misses = e.deadline_misses
        self.emit(self.pub_est, msg)
        if mon.event:
            self.collisions += 1
            ev = CollisionEvent()
            ev.header.stamp = stamp
            ev.header.frame_id = BASE_FRAME
            ev.method = mon.method
            ev.statistic = sel.statistic
            ev.threshold = sel.threshold
            iso = est.isolation
            if iso is None:
                ev.link = CollisionEvent.LINK_UNKNOWN
                ev.position = math.nan
                ev.impulse = math.nan
                ev.estimated_time = stamp
            else:
                ev.link = int(iso.link)
                ev.position = float(iso.position)
                ev.impulse = float(iso.impulse)
                ev.estimated_time = ns_to_stamp(iso.onset)
            if est.onset_ns is not None:  # the earlier of the isolator's and the raised run's (core/onset.py)
                ev.estimated_time = ns_to_stamp(est.onset_ns)
            self.emit(self.pub_col, ev)
            self._log_event(est, mon, sel, r, iso)
        if est.refined_isolation is not None:
            self._publish_refined(est, mon)

    def _publish_refined(self, est: Any, mon: Any) -> None:
        iso = est.refined_isolation
        ev = CollisionEvent()
        ev.header.stamp = ns_to_stamp(est.t_ns)  # the sample that completed the window
        ev.header.frame_id = BASE_FRAME
        ev.method = mon.method
        ev.statistic = float(iso.llr)  # drop of the weighted residual cost of the fit
        ev.threshold = float(iso.llr_other_link)  # the same for the best hypothesis on the other link
        ev.link = int(iso.link)
        ev.position = float(iso.position)
        ev.impulse = float(iso.impulse)
        # t_c = t_{k_a - 1} + tau dt (onset: the stamp of k_a, tau: onset_fraction)
        ev.estimated_time = ns_to_stamp(iso.onset - round((1.0 - iso.onset_fraction) * self.dt_ns))
        self.emit(self.pub_iso, ev)
        self.get_logger().info(
            f"collision isolated over {iso.window} samples: link {iso.link}, x = {iso.position:.3f} m, "
            f"s = {iso.impulse:.3g} N s, onset t = {iso.onset * 1e-9:.3f} s"
        )

    def _log_event(self, est: Any, mon: Any, sel: Any, r: Any, iso: Any) -> None:
        self.get_logger().info(
            f"collision detected at t = {est.t_ns * 1e-9:.3f} s by '{mon.method}' "
            f"(statistic {sel.statistic:.4g} > {sel.threshold:.4g}; r = {r.r:.4g}, NIS = {r.nis:.4g})"
            + (
                ""
                if iso is None
                else f"; isolated: link {iso.link}, x = {iso.position:.3f} m, s = {iso.impulse:.3g} N s"
            )
        )


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run flexarm_estimator ukf``; exit 0 on SIGINT/SIGTERM, 2 on a bad parameter."""
    try:
        return run_node(UkfNode, args=args)
    except ParameterError as exc:
        print(f"ukf: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER


if __name__ == "__main__":
    sys.exit(main())

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Test helper process: publishes every contract type for N samples (stamps t_k = k * dt).

Waits until every publisher has at least one subscription (so nothing is lost to
discovery), publishes sample k = 0..N-1 every ``--period`` seconds (0: as fast as
possible) and writes ``--log`` (JSON: topic counts, per-sample publish wall times) at the
end. Every topic is reliable and transient local like the contract's DATA_QOS, with a
history of ``--depth`` (default 1000, so that DDS can always repair a loss on a loaded
machine); ``--clock-best-effort`` publishes ``/clock`` best effort and volatile instead
(like rclpy's ClockQoS). ``--mode lockstep|realtime`` uses the graph's own writers instead
(``flexarm_sim.ros_common.data_publisher``: keep all with flow control, or keep last 1000), and
the log then also holds ``flow_wait_s``, how long the writes waited for a reader.
One CollisionEvent is published, at k = N // 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from flexarm_msgs.msg import ArmState, CollisionEvent, ControllerStatus, StateEstimate, Strain, TorqueCommand

DT_NS = 1_000_000


def stamp(k: int) -> Time:
    """Stamp of sample k."""
    t = k * DT_NS
    return Time(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)


def messages(k: int, n: int) -> dict[str, object]:
    """Messages of sample k (topic key -> message)."""
    st = stamp(k)
    s = Strain()
    s.header.stamp = st
    s.strain = [1e-4 * k, -1e-4 * k]
    p = JointState()
    p.header.stamp = st
    p.name = ["joint1", "joint2"]
    p.position = [0.6 + 1e-4 * k, -0.72]
    p.effort = [] if k == 0 else [0.01 * k, -0.01 * k]
    tc = TorqueCommand()
    tc.header.stamp = st
    tc.torque = [0.01 * k, -0.02 * k]
    se = StateEstimate()
    se.header.stamp = st
    se.state = [0.0] * 12
    se.covariance_diagonal = [1e-6] * 12
    se.tip.x = 0.5 - 1e-4 * k
    se.tip.y = 1e-4 * k
    se.residual_r = 1e-9 * (1 + k)
    se.nis = 4.0
    se.detector = "paper"
    se.threshold = 1e-7
    se.samples_processed = k + 1
    gt = ArmState()
    gt.header.stamp = st
    gt.state = [0.0] * 12
    gt.modes = 2
    gt.tip.x = 0.5 - 1e-4 * k
    gt.tip.y = 1e-4 * k
    gt.applied_torque = [0.01 * k, -0.02 * k]
    gt.collision_applied = k == n // 2
    ref = PointStamped()
    ref.header.stamp = st
    ref.header.frame_id = "base"
    ref.point.x = 0.5 - 1e-4 * k
    ref.point.y = 1e-4 * k
    cs = ControllerStatus()
    cs.header.stamp = st
    cs.mode = "TRACKING"
    cs.hold_position.x = float("nan")
    cs.hold_position.y = float("nan")
    cs.commands_sent = k + 1
    ck = Clock()
    ck.clock = st
    out: dict[str, object] = {
        "strain": s,
        "potentiometer": p,
        "torque_command": tc,
        "state_estimate": se,
        "ground_truth": gt,
        "reference": ref,
        "controller_status": cs,
        "/clock": ck,
    }
    if k == n // 2:
        ev = CollisionEvent()
        ev.header.stamp = st
        ev.method = "paper"
        ev.statistic = 1e-6
        ev.threshold = 1e-7
        ev.link = 1
        ev.position = float("nan")
        ev.impulse = float("nan")
        ev.estimated_time = st
        out["collision"] = ev
    return out


TYPES = {
    "strain": Strain,
    "potentiometer": JointState,
    "torque_command": TorqueCommand,
    "state_estimate": StateEstimate,
    "collision": CollisionEvent,
    "ground_truth": ArmState,
    "reference": PointStamped,
    "controller_status": ControllerStatus,
    "/clock": Clock,
}


def main(argv: list[str] | None = None) -> int:
    """Publish the samples; returns 0, or 3 if subscribers did not appear in time."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--namespace", default="/flexarm")
    ap.add_argument("--samples", type=int, default=300)
    ap.add_argument("--period", type=float, default=0.001)
    ap.add_argument("--log", default=None)
    ap.add_argument("--started", default=None, help="file written when publishing starts")
    ap.add_argument("--published", default=None, help="file written once the last sample is published")
    ap.add_argument("--wait-timeout", type=float, default=20.0)
    ap.add_argument("--ack-timeout", type=float, default=5.0, help="s to wait for acks at the end")
    ap.add_argument("--depth", type=int, default=1000)
    ap.add_argument("--clock-best-effort", action="store_true")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default=None, help="the graph's own writers")
    a = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("synthetic_publisher")
    data_qos = QoSProfile(depth=a.depth, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    clock_qos = (
        QoSProfile(depth=a.depth, reliability=ReliabilityPolicy.BEST_EFFORT)
        if a.clock_best_effort
        else data_qos
    )
    pubs = {}
    for key, cls in TYPES.items():
        name = key if key.startswith("/") else f"{a.namespace}/{key}"
        if a.mode is not None:
            from flexarm_sim.ros_common import data_publisher

            pubs[key] = data_publisher(node, cls, name, a.mode)
        else:
            pubs[key] = node.create_publisher(cls, name, clock_qos if key == "/clock" else data_qos)
    deadline = time.monotonic() + a.wait_timeout
    while any(p.get_subscription_count() < 1 for p in pubs.values()):
        if time.monotonic() > deadline:
            print("synthetic_publisher: no subscribers", file=sys.stderr)
            return 3
        time.sleep(0.01)
    time.sleep(0.2)  # let the matching settle on both sides
    if a.started:
        with open(a.started, "w", encoding="utf-8") as f:
            f.write(str(time.time_ns()))
    counts = {k: 0 for k in TYPES}
    wall = []
    t0 = time.monotonic()
    for k in range(a.samples):
        if a.period > 0:
            while time.monotonic() < t0 + k * a.period:
                time.sleep(0.0002)
        for key, msg in messages(k, a.samples).items():
            pubs[key].publish(msg)
            counts[key] += 1
        wall.append(time.time_ns())
    t_pub = time.monotonic()
    if a.published:
        with open(a.published, "w", encoding="utf-8") as f:
            f.write(str(time.time_ns()))
    for p in pubs.values():
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=a.ack_timeout))
    t_ack = time.monotonic()
    if a.log:
        with open(a.log, "w", encoding="utf-8") as f:
            flow = sum(getattr(p, "flow_wait_s", 0.0) for p in pubs.values())
            json.dump({"counts": counts, "wall_ns": wall, "dt_ns": DT_NS, "flow_wait_s": flow}, f)
    node.destroy_node()
    rclpy.try_shutdown()
    t_end = time.monotonic()
    print(
        f"synthetic_publisher: published {a.samples} samples in {t_pub - t0:.3f} s, "
        f"acks {t_ack - t_pub:.3f} s, shutdown {t_end - t_ack:.3f} s",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

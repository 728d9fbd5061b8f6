# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Test helper process: receives topics raw and writes what arrived (topic, stamp) in order.

``--topics NAME:pkg/msg/Type ...``; exits when ``--expect`` messages arrived in total or
after ``--timeout`` s, writing ``--out`` (JSON: list of [topic, stamp ns, receive order]).
Optionally echoes a ``flexarm_msgs/StateEstimate`` with the same stamp for every message
of ``--echo-from`` onto ``--echo-to`` (a stand-in UKF for the replay lockstep test).
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
import time
from importlib import import_module

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile


def main(argv: list[str] | None = None) -> int:
    """Run until the expected count or the timeout; returns 0 if the count was reached."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--topics", nargs="+", required=True)
    ap.add_argument("--expect", type=int, required=True)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--out", required=True)
    ap.add_argument("--ready", default=None, help="file written once subscribed")
    ap.add_argument("--echo-from", default=None)
    ap.add_argument("--echo-to", default=None)
    a = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("counting_subscriber")
    got: list[list[object]] = []
    echo_pub = None
    if a.echo_to:
        from flexarm_msgs.msg import StateEstimate

        echo_pub = node.create_publisher(StateEstimate, a.echo_to, QoSProfile(depth=100))

    def make_cb(topic: str):  # noqa: ANN202
        def cb(data: bytes) -> None:
            sec, nsec = struct.unpack_from("<iI", data, 4)
            t = sec * 1_000_000_000 + nsec
            got.append([topic, t, len(got)])
            if echo_pub is not None and topic == a.echo_from:
                from flexarm_msgs.msg import StateEstimate

                m = StateEstimate()
                m.header.stamp.sec = sec
                m.header.stamp.nanosec = nsec
                echo_pub.publish(m)

        return cb

    for entry in a.topics:
        name, _, typ = entry.partition(":")
        pkg, _, cls_name = typ.split("/")
        cls = getattr(import_module(f"{pkg}.msg"), cls_name)
        # transient local, as the contract: samples written while this reader was being matched arrive too
        qos = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(cls, name, make_cb(name), qos, raw=True)
    if a.ready:
        with open(a.ready, "w", encoding="utf-8") as f:
            f.write("ready")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + a.timeout
    while len(got) < a.expect and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    with open(a.out, "w", encoding="utf-8") as f:
        json.dump(got, f)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if len(got) >= a.expect else 1


if __name__ == "__main__":
    sys.exit(main())

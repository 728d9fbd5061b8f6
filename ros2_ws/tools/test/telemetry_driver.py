# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Helper of test_telemetry.py: node publishers handed to a TelemetryLink, as the loop container does.

Usage: telemetry_driver.py MODE N BAG STATUS  (MODE lockstep|realtime; N messages per topic).
Prints one JSON line: what the link reports, the subscription count seen through the proxy, the
proxy's QoS, and whether the node still holds its own writers.
"""

import json
import sys
import time

import rclpy
from flexarm_launch.telemetry import LinkPublisher, TelemetryLink
from flexarm_sim.ros_common import data_publisher

from flexarm_msgs.msg import Strain, TorqueCommand

mode, n, bag, status = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
rclpy.init(args=["telemetry_driver", "--ros-args", "-r", "__ns:=/flexarm"])
node = rclpy.create_node("plant")
node.strain_pub = data_publisher(node, Strain, "strain", mode)
node.cmd_pub = data_publisher(node, TorqueCommand, "torque_command")  # keep last 10000
listener = rclpy.create_node("listener", namespace="/flexarm")
got: list[int] = []
listener.create_subscription(Strain, "strain", lambda m: got.append(m.header.stamp.nanosec), 10)
record = {"out": bag, "log_time": "stamp", "chunk_size": 4096, "flush_interval": 0.01, "status_file": status}
link = TelemetryLink(
    realtime=mode == "realtime", ros_args=["--ros-args", "-r", "__ns:=/flexarm"], record=record
)
adopted = link.adopt([node])
link.start()
for pub in adopted:
    node.destroy_publisher(pub)
assert isinstance(node.strain_pub, LinkPublisher)
assert not [p for p in node.publishers if p.topic_name.endswith(("/strain", "/torque_command"))]
end = time.monotonic() + 20
while node.strain_pub.get_subscription_count() < 1 and time.monotonic() < end:
    rclpy.spin_once(listener, timeout_sec=0.05)
subs = node.strain_pub.get_subscription_count()
msg, cmd = Strain(), TorqueCommand()
for k in range(n):  # stamps t0 + k ms, t0 = 5000 s (any clock origin)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 5000 + k // 1000, (k % 1000) * 1_000_000
    msg.strain = [1e-6 * k, -1e-6 * k]
    cmd.header.stamp = msg.header.stamp
    cmd.torque = [0.001 * k, 0.0]
    node.strain_pub.publish(msg)
    node.cmd_pub.publish(cmd)
    if mode == "lockstep" or k == n - 1:  # realtime: one burst, more than the pipe takes at once
        link.flush()
backlog = link.max_backlog_bytes
end = time.monotonic() + 10
while len(got) < min(n, 10) and time.monotonic() < end:
    rclpy.spin_once(listener, timeout_sec=0.05)
done = link.close()
print(
    json.dumps(
        {
            "done": done,
            "subs": subs,
            "max_backlog_bytes": backlog,
            "listener_got": len(got),
            "qos_depth": node.cmd_pub.qos_profile.depth,
        }
    ),
    flush=True,
)
node.destroy_node()
listener.destroy_node()
rclpy.try_shutdown()

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Message types of the topic contract of ``docs/design.md`` (pure, no rclpy).

The topic *names* are spelled in ``flexarm_sim.ros_common.TOPICS``; this module adds
the type of each (keys are the same) and the absolute ``/clock`` topic, so that the
recorder can subscribe before any publisher exists.
"""

from __future__ import annotations

DEFAULT_NAMESPACE = "/flexarm"

#: Contract topic key -> ROS 2 type name (``pkg/msg/Type``).
CONTRACT_TYPES: dict[str, str] = {
    "strain": "flexarm_msgs/msg/Strain",
    "potentiometer": "sensor_msgs/msg/JointState",
    "torque_command": "flexarm_msgs/msg/TorqueCommand",
    "state_estimate": "flexarm_msgs/msg/StateEstimate",
    "collision": "flexarm_msgs/msg/CollisionEvent",
    "collision_isolation": "flexarm_msgs/msg/CollisionEvent",
    "ground_truth": "flexarm_msgs/msg/ArmState",
    "reference": "geometry_msgs/msg/PointStamped",
    "controller_status": "flexarm_msgs/msg/ControllerStatus",
    "loop_status": "flexarm_msgs/msg/LoopStatus",
}

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"

#: Topics a hardware driver publishes (what ``flexarm replay`` sends by default).
SENSOR_TOPICS: tuple[str, ...] = ("strain", "potentiometer")


def join_topic(namespace: str, name: str) -> str:
    """Return the absolute topic of ``name`` in ``namespace`` (absolute names are kept)."""
    if name.startswith("/"):
        return name
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{name}"


def contract_topics(
    namespace: str = DEFAULT_NAMESPACE, names: dict[str, str] | None = None
) -> dict[str, str]:
    """Return ``{absolute topic: type}`` of every contract topic, ``/clock`` included.

    ``names`` maps contract keys to topic names relative to the namespace (pass
    ``flexarm_sim.ros_common.TOPICS``); by default the keys are the names.
    """
    names = names or {k: k for k in CONTRACT_TYPES}
    out = {join_topic(namespace, names.get(key, key)): typ for key, typ in CONTRACT_TYPES.items()}
    out[CLOCK_TOPIC] = CLOCK_TYPE
    return out

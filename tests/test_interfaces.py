# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Interfaces of issue #2: every flexarm_msgs type imports, constructs, round-trips; topics cross processes.

Run as a script (``python tests/test_interfaces.py publish PREFIX``) this module is
the publishing side of the two-process test: it publishes one filled message of
every topic type, each after its subscriber has matched.
"""

from __future__ import annotations

import importlib
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosidl_parser import definition as rdef

pytestmark = pytest.mark.ros

#: (module, class) of every topic type of the contract (docs/design.md).
TOPIC_TYPES = [
    ("flexarm_msgs.msg", "Strain"),
    ("sensor_msgs.msg", "JointState"),
    ("flexarm_msgs.msg", "TorqueCommand"),
    ("flexarm_msgs.msg", "ArmState"),
    ("flexarm_msgs.msg", "StateEstimate"),
    ("flexarm_msgs.msg", "CollisionEvent"),
    ("flexarm_msgs.msg", "ControllerStatus"),
    ("geometry_msgs.msg", "PointStamped"),
    ("rosgraph_msgs.msg", "Clock"),
]


def msg_class(module: str, name: str) -> type:
    """Import ``module.name``."""
    return getattr(importlib.import_module(module), name)


def flexarm_interfaces() -> list[tuple[str, str]]:
    """Every interface that the installed flexarm_msgs package declares, as (module, name)."""
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory("flexarm_msgs"))
    found = [("flexarm_msgs.msg", p.stem) for p in sorted((share / "msg").glob("*.msg"))]
    found += [("flexarm_msgs.srv", p.stem) for p in sorted((share / "srv").glob("*.srv"))]
    return found


def message_classes(module: str, name: str) -> list[type]:
    """The message classes of an interface: the message itself, or a service's Request and Response."""
    cls = msg_class(module, name)
    if module.endswith(".srv"):
        return [cls.Request, cls.Response]
    return [cls]


def _basic(typename: str, i: int) -> Any:
    if typename in ("float", "double", "float32", "float64"):
        return 0.25 + i
    if typename == "boolean":
        return True
    if typename in ("octet", "char", "uint8", "int8", "byte"):
        return (i % 100) + 1
    if "int" in typename:
        return 1000 + i
    raise AssertionError(f"filler: unhandled basic type {typename}")


def _value(slot: Any, i: int) -> Any:
    if isinstance(slot, rdef.BasicType):
        return _basic(slot.typename, i)
    if isinstance(slot, rdef.AbstractString):
        return f"s{i}"
    if isinstance(slot, rdef.NamespacedType):
        cls = msg_class(".".join(slot.namespaces), slot.name)
        return filled(cls, i)
    if isinstance(slot, rdef.Array):
        return [_value(slot.value_type, i + j) for j in range(slot.size)]
    if isinstance(slot, rdef.AbstractSequence):
        n = 3 if not isinstance(slot, rdef.BoundedSequence) else min(3, slot.maximum_size)
        return [_value(slot.value_type, i + j) for j in range(n)]
    raise AssertionError(f"filler: unhandled slot type {slot!r}")


def filled(cls: type, seed: int = 0) -> Any:
    """An instance of ``cls`` with every field set to a non-default value derived from ``seed``."""
    msg = cls()
    for j, (name, slot) in enumerate(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True)):
        setattr(msg, name, _value(slot, seed + 7 * j + 1))
    return msg


def example(module: str, name: str) -> Any:
    """The message of a topic type that the two-process test sends (NaN where the contract uses it)."""
    msg = filled(msg_class(module, name), seed=3)
    if name == "CollisionEvent":
        msg.position = math.nan
        msg.impulse = math.nan
    return msg


def msg_equal(a: Any, b: Any) -> bool:
    """Field-by-field equality of two messages where NaN equals NaN."""
    if hasattr(a, "get_fields_and_field_types"):
        if type(a) is not type(b):
            return False
        return all(msg_equal(getattr(a, f), getattr(b, f)) for f in a.get_fields_and_field_types())
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    if isinstance(a, (list, tuple, np.ndarray)) or hasattr(a, "typecode"):
        la, lb = list(a), list(b)
        return len(la) == len(lb) and all(msg_equal(x, y) for x, y in zip(la, lb, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        fa, fb = float(a), float(b)
        return (math.isnan(fa) and math.isnan(fb)) or fa == fb
    return a == b


# --- tests ------------------------------------------------------------------


def test_flexarm_msgs_declares_the_contract_interfaces() -> None:
    names = {n for _, n in flexarm_interfaces()}
    expected = {"Strain", "TorqueCommand", "ArmState", "StateEstimate", "CollisionEvent", "ControllerStatus"}
    assert expected | {"InjectCollision", "SetSuspend"} <= names


@pytest.mark.parametrize(
    "module,name", sorted(set(flexarm_interfaces() + TOPIC_TYPES)), ids=lambda x: str(x).split(".")[0]
)
def test_interface_roundtrips_through_serialization(module: str, name: str) -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    for cls in message_classes(module, name):
        default = cls()
        back = deserialize_message(serialize_message(default), cls)
        assert msg_equal(back, default) and back == default
        msg = filled(cls, seed=5)
        assert not msg_equal(msg, default) or not cls.get_fields_and_field_types(), "filler changed nothing"
        back = deserialize_message(serialize_message(msg), cls)
        assert msg_equal(back, msg), f"{cls.__name__}: {back} != {msg}"


def test_collision_event_roundtrips_nan() -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    from flexarm_msgs.msg import CollisionEvent

    msg = example("flexarm_msgs.msg", "CollisionEvent")
    back = deserialize_message(serialize_message(msg), CollisionEvent)
    assert math.isnan(back.position) and math.isnan(back.impulse)
    assert msg_equal(back, msg)
    back.impulse = 0.1
    assert not msg_equal(back, msg)  # the comparison sees a real difference


def test_msg_equal_sees_differences() -> None:
    from flexarm_msgs.msg import ArmState

    a, b = filled(ArmState, 1), filled(ArmState, 1)
    assert msg_equal(a, b)
    b.state = list(b.state)[:-1]
    assert not msg_equal(a, b)
    b = filled(ArmState, 1)
    b.applied_torque[1] = math.nan
    assert not msg_equal(a, b)


def test_every_topic_type_crosses_processes(spawn: Any, ros_context: Any) -> None:
    """One process publishes each topic type (after matching); this process receives equal messages."""
    import uuid

    from flexarm_sim.ros_common import DATA_QOS
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    prefix = f"/itest_{uuid.uuid4().hex[:8]}"
    node = Node("interfaces_receiver", context=ros_context)
    got: dict[str, Any] = {}
    for module, name in TOPIC_TYPES:
        node.create_subscription(
            msg_class(module, name),
            f"{prefix}/{name.lower()}",
            lambda m, name=name: got.setdefault(name, m),
            DATA_QOS,
        )
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    child = spawn([sys.executable, __file__, "publish", prefix])
    try:
        end = time.monotonic() + 30.0
        while len(got) < len(TOPIC_TYPES) and time.monotonic() < end and child.proc.poll() in (None, 0):
            ex.spin_once(timeout_sec=0.05)
        rc = child.wait(10.0)
        assert rc == 0, f"publisher exited {rc}:\n{child.output()}"
        missing = [n for _, n in TOPIC_TYPES if n not in got]
        assert not missing, f"not received: {missing}\n{child.output()}"
        for module, name in TOPIC_TYPES:
            assert msg_equal(got[name], example(module, name)), f"{name}: {got[name]}"
        assert math.isnan(got["CollisionEvent"].position)
    finally:
        ex.shutdown()
        node.destroy_node()


def publish_main(prefix: str) -> int:
    """Publishing side of the two-process test; returns the exit code."""
    import rclpy
    from flexarm_sim.ros_common import DATA_QOS
    from rclpy.node import Node

    rclpy.init()
    try:
        node = Node("interfaces_publisher")
        pubs = [
            (node.create_publisher(msg_class(m, n), f"{prefix}/{n.lower()}", DATA_QOS), example(m, n), n)
            for m, n in TOPIC_TYPES
        ]
        end = time.monotonic() + 20.0
        for pub, msg, name in pubs:
            while pub.get_subscription_count() < 1:
                if time.monotonic() > end:
                    print(f"no subscriber matched {name}", file=sys.stderr)
                    return 1
                time.sleep(0.01)
            pub.publish(msg)
        for pub, _, name in pubs:
            if not pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10)):
                print(f"{name} not acknowledged", file=sys.stderr)
                return 1
        node.destroy_node()
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "publish":
        sys.exit(publish_main(sys.argv[2]))
    print("usage: test_interfaces.py publish PREFIX", file=sys.stderr)
    sys.exit(2)

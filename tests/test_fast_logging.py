# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The nodes' logger (flexarm_sim.fast_logging): rclpy's records, without its source-file lookup.

Every flexarm node logs through it (``FlexarmNode.get_logger``); the loop container logs from the
control chain, where rclpy's own lookup cost milliseconds per message. What reaches ``/rosout``
must be what rclpy's logger sends: level, logger name, text, and the caller's function, file and
line (not the logger module's).
"""

from __future__ import annotations

import inspect
import time
from typing import Any

import pytest


@pytest.fixture
def node_and_log(ros_context: Any) -> Any:
    from flexarm_sim.ros_common import FlexarmNode
    from rcl_interfaces.msg import Log
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    node = FlexarmNode("fast_logging_probe", namespace="/fastlog", context=ros_context)
    listener = Node("rosout_listener", context=ros_context)
    got: list[Any] = []
    listener.create_subscription(
        Log, "/rosout", got.append, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    )
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(listener)
    end = time.monotonic() + 5.0
    while time.monotonic() < end and not listener.count_publishers("/rosout"):
        ex.spin_once(timeout_sec=0.05)
    try:
        yield node, got, ex
    finally:
        ex.shutdown()
        node.destroy_node()
        listener.destroy_node()


def _wait(ex: Any, got: list[Any], n: int) -> list[Any]:
    end = time.monotonic() + 5.0
    while time.monotonic() < end and len(_mine(got)) < n:
        ex.spin_once(timeout_sec=0.05)
    return _mine(got)


def _mine(got: list[Any]) -> list[Any]:
    return [m for m in got if m.name == "fastlog.fast_logging_probe"]


def _info(log: Any, msg: str) -> int:
    """Log ``msg`` at INFO from here; the line of the call."""
    line = inspect.currentframe().f_lineno + 1
    assert log.info(msg) is True
    return line


def test_records_reach_rosout_with_the_callers_function_file_and_line(node_and_log: Any) -> None:
    from flexarm_sim.fast_logging import FastLogger

    node, got, ex = node_and_log
    log = node.get_logger()
    assert isinstance(log, FastLogger) and node.get_logger() is log
    time.sleep(0.3)  # the listener matched the node's rosout writer
    line = _info(log, "first 1")
    assert log.debug("not shown") is False  # below the default level: nothing sent
    log.warning("second 2")
    log.error("third 3")
    recs = _wait(ex, got, 3)
    assert [(r.level, r.msg) for r in recs] == [(20, "first 1"), (30, "second 2"), (40, "third 3")]
    first, second = recs[0], recs[1]
    assert (first.function, first.line) == ("_info", line)
    assert first.file == __file__
    assert second.function == "test_records_reach_rosout_with_the_callers_function_file_and_line"


def test_filters_and_other_calls_go_to_rclpys_logger(node_and_log: Any) -> None:
    node, got, ex = node_and_log
    log = node.get_logger()
    time.sleep(0.3)
    for i in range(3):
        log.info(f"once {i}", once=True)  # rclpy's Once filter: the first only
    log.warning("after")
    recs = _wait(ex, got, 2)
    assert [r.msg for r in recs] == ["once 0", "after"]
    assert log.get_child("sub").name == "fastlog.fast_logging_probe.sub"
    assert log.name == "fastlog.fast_logging_probe"

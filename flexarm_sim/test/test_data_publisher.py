# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""DataPublisher (ros_common): what a keep-last (realtime) writer does when the middleware refuses a write.

Fast DDS refuses a keep-last write now and then ("cannot publish data") when a reader has stopped
taking and samples are written as fast as possible; raising there ended the node (about one run in
five of ``tests/faults/test_under_load.py``). Here the refusal is made by hand, in front of the real
rclpy publisher: a short one is retried and the sample goes out once, a lasting one drops the
sample (counted, never raised, bounded in time), any other error is raised, and a keep-all
writer's refusal is still the flow control's (it waits).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

pytestmark = pytest.mark.ros

REFUSED = "Failed to publish: cannot publish data, at /project/src/rmw_publish.cpp:68"


@pytest.fixture
def node() -> Iterator[Any]:
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    rclpy.init(context=ctx, domain_id=117, signal_handler_options=SignalHandlerOptions.NO)
    n = Node("data_publisher_test", context=ctx)
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def refusals(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """Rclpy's Publisher.publish refuses the first ``state['refuse']`` writes, then publishes."""
    from rclpy.publisher import Publisher

    real = Publisher.publish
    state: dict[str, Any] = {"refuse": 0, "calls": 0, "sent": 0, "error": REFUSED}

    def publish(self: Any, msg: Any) -> None:
        state["calls"] += 1
        if state["refuse"] > 0:
            state["refuse"] -= 1
            raise RuntimeError(state["error"])
        real(self, msg)
        state["sent"] += 1

    monkeypatch.setattr(Publisher, "publish", publish)
    return state


def _publisher(node: Any, mode: str) -> Any:
    from flexarm_sim.ros_common import data_publisher

    from flexarm_msgs.msg import Strain

    return data_publisher(node, Strain, "strain", mode)


def test_a_short_refusal_is_retried_and_the_sample_goes_out_once(node: Any, refusals: dict) -> None:
    from flexarm_msgs.msg import Strain

    pub = _publisher(node, "realtime")
    refusals["refuse"] = 3
    pub.publish(Strain())
    assert refusals["sent"] == 1 and refusals["calls"] == 4
    assert pub.dropped == 0 and pub.flow_wait_s == 0.0  # a keep-last writer never counts as waiting


def test_a_lasting_refusal_drops_the_sample_counted_and_bounded(node: Any, refusals: dict) -> None:
    from flexarm_sim.ros_common import REFUSED_RETRY_S

    from flexarm_msgs.msg import Strain

    pub = _publisher(node, "realtime")
    refusals["refuse"] = 10**9
    t0 = time.monotonic()
    pub.publish(Strain())
    took = time.monotonic() - t0
    assert pub.dropped == 1 and refusals["sent"] == 0
    assert REFUSED_RETRY_S <= took < REFUSED_RETRY_S + 0.5
    refusals["refuse"] = 0
    pub.publish(Strain())  # the next sample goes out as usual
    assert refusals["sent"] == 1 and pub.dropped == 1


def test_any_other_publish_error_is_raised(node: Any, refusals: dict) -> None:
    from flexarm_msgs.msg import Strain

    pub = _publisher(node, "realtime")
    refusals["refuse"], refusals["error"] = 1, "Failed to publish: something else"
    with pytest.raises(RuntimeError, match="something else"):
        pub.publish(Strain())
    assert pub.dropped == 0


def test_a_keep_all_writer_still_waits_for_its_reader(node: Any, refusals: dict) -> None:
    from flexarm_msgs.msg import Strain

    pub = _publisher(node, "lockstep")
    refusals["refuse"] = 30  # ~0.3 s of refusals: the flow control waits them out, drops nothing
    pub.publish(Strain())
    assert refusals["sent"] == 1 and pub.dropped == 0 and pub.flow_wait_s > 0.0

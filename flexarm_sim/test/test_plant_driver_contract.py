# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The plant node keeps the driver contract's command rules (issue #12), as a process on loopback DDS.

A late-joining plant gets an earlier run's transient-local torque_command history and uses none
of it; off-grid stamps are refused, a stamp within 1 µs of t_k is the command of sample k.
The test process plays the graph with the Graph of test_plant_node.py; its own domains 107-110.
"""

from __future__ import annotations

import itertools
import re
from typing import Any

import numpy as np
import pytest
import test_plant_node as tpn  # the plant node tests' process graph (same directory)

from flexarm_msgs.msg import TorqueCommand

spawn = tpn.spawn
ros_env = tpn.ros_env
graph = tpn.graph
DT_NS = tpn.DT_NS
_domains = itertools.cycle(range(107, 111))


@pytest.fixture
def ros_domain_id() -> int:
    """Domains 107-110: this module's own."""
    return next(_domains)


def answer_torque(k: int) -> list[float]:
    return [0.01 * (k % 7), -0.02]


@pytest.mark.ros
def test_late_joining_plant_ignores_an_earlier_runs_command_history(spawn: Any, graph: Any) -> None:
    from flexarm_sim.ros_common import sample_stamp
    from rclpy.serialization import serialize_message

    ns = tpn.unique_ns()
    g = graph(ns, answer=None)
    # the controller's writer has served an earlier run: 600 commands, stamps 0..599 (transient local)
    for k in range(600):
        cmd = TorqueCommand()
        cmd.header.stamp = sample_stamp(k, DT_NS)
        cmd.torque = np.array([9.9, 9.9])
        g.pub.publish(cmd)

    def off_grid(k: int, offset_ns: int) -> bytes:
        cmd = TorqueCommand()
        t = k * DT_NS + offset_ns
        cmd.header.stamp.sec, cmd.header.stamp.nanosec = t // 1_000_000_000, t % 1_000_000_000
        cmd.torque = np.array(answer_torque(k)) if offset_ns <= 1000 else np.array([5.0, 5.0])
        return serialize_message(cmd)

    def answer(k: int) -> Any:
        if k == 20:  # 3 µs late: off the grid; then 0.5 µs late: the command of sample 20
            return [off_grid(k, 3000), off_grid(k, 500)]
        return [answer_torque(k)]

    g.answer = answer
    child = spawn(tpn.plant_argv(ns, duration=0.1, seed=2))
    rc = tpn.wait_exit(child, 60.0)
    out = child.output()
    assert rc == 0, out
    g.drain(101)
    assert [t for t, _, _ in g.strain] == [k * DT_NS for k in range(101)]
    effort = np.array([list(j.effort) for j in g.joint])
    expected = np.array([[0.0, 0.0]] + [answer_torque(k) for k in range(100)])
    assert np.array_equal(effort, expected)  # never 9.9 (history) nor 5.0 (off grid)
    rejected, late, missing = tpn.final_counters(out)
    assert (rejected, late, missing) == (601, 0, 0), out
    assert re.search(r"\(off_grid 1, stale 600\)", out), out
    assert g.truth[0].rejected_commands == 600  # all of the history before sample 0
    assert "received before the first sample" in out and "not on the sample grid" in out
    assert "Traceback" not in out

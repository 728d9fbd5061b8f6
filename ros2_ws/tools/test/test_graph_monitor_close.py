# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The launcher's bounded end: ``call_bounded`` and ``GraphMonitor.close`` with a teardown that hangs.

A DDS participant deletion that never returns must not keep ``flexarm launch`` from exiting
after its summary (a CI run saw a launcher still alive 240 s after printing it).
"""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import pytest
from flexarm_launch.graph_monitor import GraphMonitor, call_bounded


def test_a_call_that_returns_is_true() -> None:
    out: list[int] = []
    assert call_bounded(lambda: out.append(1), 5.0) is True
    assert out == [1]


def test_a_call_that_hangs_is_false_after_the_timeout() -> None:
    release = threading.Event()
    t0 = time.monotonic()
    try:
        assert call_bounded(release.wait, 0.2) is False
        assert 0.2 <= time.monotonic() - t0 < 2.0
    finally:
        release.set()  # let the thread end


def test_an_error_of_the_call_is_raised_to_the_caller() -> None:
    def boom() -> None:
        raise RuntimeError("participant deletion failed")

    with pytest.raises(RuntimeError, match="participant deletion failed"):
        call_bounded(boom, 5.0)


def test_the_monitor_close_gives_up_on_a_hanging_shutdown() -> None:
    release = threading.Event()
    calls: list[str] = []
    mon = GraphMonitor.__new__(GraphMonitor)  # its node and rclpy replaced: only close() is under test
    mon.node = SimpleNamespace(destroy_node=lambda: calls.append("destroy_node"))
    mon.rclpy = SimpleNamespace(try_shutdown=lambda: (calls.append("try_shutdown"), release.wait()))
    try:
        assert mon.close(timeout_s=0.2) is False
        assert calls == ["destroy_node", "try_shutdown"]
    finally:
        release.set()
    mon.rclpy = SimpleNamespace(try_shutdown=lambda: calls.append("again"))
    assert mon.close(timeout_s=5.0) is True and calls[-1] == "again"

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Shared fixtures of the repository-level tests: ROS domains, environments, child processes.

Every process test gets its own ``ROS_DOMAIN_ID`` (from the pytest-xdist worker id
and a counter, inside 50-59), an environment that keeps DDS on loopback, and a
``spawn`` fixture that stops every child it started by pid (SIGTERM, then
SIGKILL) and removes the ``/dev/shm/fastdds_*`` segments those children left
behind when they did not exit cleanly.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from flexarm_tools.shm import held_segments, remove_orphan_segments

# DDS never leaves the machine, also for the rclpy contexts of the test process itself.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

#: ROS domains reserved for these tests (other suites use other ranges).
DOMAIN_IDS = tuple(range(50, 60))
_counter = itertools.count()


def _worker() -> tuple[int, int]:
    """Return (index, count) of this pytest-xdist worker ((0, 1) without xdist)."""
    name = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    try:
        index = int(name.lstrip("gw"))
    except ValueError:
        index = 0
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    return index, max(count, 1)


def next_domain_id() -> int:
    """Return a domain id no other worker uses at the same time (cycles through this worker's share)."""
    index, count = _worker()
    mine = DOMAIN_IDS[index % len(DOMAIN_IDS) :: max(1, min(count, len(DOMAIN_IDS)))]
    return mine[next(_counter) % len(mine)]


@pytest.fixture
def ros_domain_id() -> int:
    """A ROS_DOMAIN_ID for this test alone."""
    return next_domain_id()


@pytest.fixture
def ros_env(ros_domain_id: int) -> dict[str, str]:
    """Environment for child processes: this test's domain, DDS on loopback, unbuffered output."""
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(ros_domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
    )
    return env


@dataclass
class Child:
    """A process started by the ``spawn`` fixture; output goes to files (no pipe can fill up)."""

    argv: list[str]
    proc: subprocess.Popen
    out_path: Path
    segments: set[str] = field(default_factory=set)

    @property
    def pid(self) -> int:
        """Process id."""
        return self.proc.pid

    def note_segments(self) -> None:
        """Remember the shared-memory segments the child holds now (for cleanup after it is gone)."""
        self.segments |= held_segments(self.pid)

    def output(self) -> str:
        """Everything the child wrote to stdout and stderr so far."""
        return self.out_path.read_text(errors="replace") if self.out_path.exists() else ""

    def wait(self, timeout: float) -> int | None:
        """Wait up to ``timeout`` s for the child to exit; return its exit code or None."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.note_segments()
            rc = self.proc.poll()
            if rc is not None:
                return rc
            time.sleep(0.02)
        return self.proc.poll()

    def send(self, sig: int) -> None:
        """Send ``sig`` to the child (by pid)."""
        self.note_segments()
        if self.proc.poll() is None:
            os.kill(self.pid, sig)

    def stop(self, grace: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL after ``grace`` s; return the exit code."""
        self.note_segments()
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                continue
        return self.proc.poll()


@pytest.fixture
def spawn(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Callable[..., Child]]:
    """Start child processes (own session, this test's environment); all are stopped on teardown."""
    children: list[Child] = []

    def _spawn(argv: list[str], env: dict[str, str] | None = None, **kwargs: Any) -> Child:
        out = tmp_path / f"child{len(children)}.log"
        with open(out, "wb") as fh:
            proc = subprocess.Popen(
                [str(a) for a in argv],
                env=env if env is not None else ros_env,
                stdout=fh,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
                **kwargs,
            )
        child = Child(argv=list(argv), proc=proc, out_path=out)
        children.append(child)
        return child

    try:
        yield _spawn
    finally:
        for child in children:
            child.stop()
        for child in children:
            remove_orphan_segments(child.segments)


@pytest.fixture
def ros_context(ros_domain_id: int) -> Iterator[Any]:
    """An initialised rclpy Context of the test process on this test's domain (shut down after)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)

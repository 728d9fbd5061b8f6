# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Fixtures of the flexarm_tools tests: own ROS domains (80-89), child processes stopped by pid.

``procs`` starts helper processes in their own session with this test's environment
(``ROS_DOMAIN_ID`` from 80-89, DDS on loopback) and, on teardown (also when the test
fails), stops each one by pid (SIGINT, SIGTERM, then SIGKILL) and removes the Fast DDS
shared-memory segments a killed child left behind (only segments the child held and
whose lock nobody holds any more).
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from flexarm_tools.shm import held_segments, remove_orphan_segments

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

TEST_DIR = Path(__file__).resolve().parent
DOMAINS = tuple(range(80, 90))
_next = itertools.count()


def _domain() -> int:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0").lstrip("gw")
    base = int(worker) if worker.isdigit() else 0
    return DOMAINS[(base * 3 + next(_next)) % len(DOMAINS)]


class Proc:
    """A child process; output goes to a log file."""

    def __init__(self, argv: list[str], env: dict[str, str], log: Path) -> None:
        self.argv = argv
        self.log = log
        with open(log, "wb") as fh:
            self.popen = subprocess.Popen(
                argv,
                env=env,
                stdout=fh,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        self.segments: set[str] = set()

    @property
    def pid(self) -> int:
        """Process id."""
        return self.popen.pid

    def output(self) -> str:
        """What the child printed so far."""
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def note(self) -> None:
        """Remember the shared-memory segments the child holds (cleanup after a kill)."""
        if self.popen.poll() is None:
            self.segments |= held_segments(self.pid)

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the child by pid."""
        self.note()
        if self.popen.poll() is None:
            os.kill(self.pid, sig)

    def wait(self, timeout: float) -> int | None:
        """Wait for the exit code (None on timeout)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.note()
            rc = self.popen.poll()
            if rc is not None:
                return rc
            time.sleep(0.02)
        return self.popen.poll()

    def stop(self) -> None:
        """SIGINT, SIGTERM, SIGKILL (2 s apart) until the child is gone."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.popen.poll() is not None:
                break
            self.signal(sig)
            try:
                self.popen.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                pass


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment of child processes: a domain in 80-89 for this test, DDS on loopback."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(_domain()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    return env


@pytest.fixture
def procs(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Callable[..., Proc]]:
    """Start Python helper processes (``procs("-m", "flexarm_tools.recorder", ...)``); all stopped after."""
    children: list[Proc] = []

    def start(*args: object) -> Proc:
        p = Proc([sys.executable, *map(str, args)], ros_env, tmp_path / f"proc{len(children)}.log")
        children.append(p)
        return p

    try:
        yield start
    finally:
        for p in children:
            p.stop()
        for p in children:
            remove_orphan_segments(p.segments)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Skip the ``ros`` tests of this directory when rclpy is not importable."""
    try:
        import rclpy  # noqa: F401
    except ImportError:
        skip = pytest.mark.skip(reason="rclpy not available (source ros2_ws/activate)")
        for item in items:
            if "ros" in item.keywords and str(TEST_DIR) in str(item.fspath):
                item.add_marker(skip)

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Helpers of the clock / restart fault tests (issue #12): domains, reference run, graph pieces.

Used by test_replay_clock.py, test_nan_storm.py and test_plain_run.py, which import the
fixtures ``ros_domain_id`` (overriding tests/conftest.py's for those modules only) and
``reference_run``. Domains 96-101: tests/ uses 20-39 and 50-59, the node tests 60-79,
the tools tests 80-89, the launcher / recorder fault tests of this directory 90-95.
The ``spawn`` fixture of tests/conftest.py starts every child in its own session and
stops it by pid on teardown, also when a test fails.
"""

from __future__ import annotations

import atexit
import contextlib
import itertools
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
SCENARIO = ROOT / "ros2_ws" / "config" / "scenarios" / "paper_collision.yaml"
DURATION = 1.3  # s: the hit at 1.0 s, detected at 1.001 s, and 0.3 s of reaction
NS = "/flexarm"
DT_NS = 1_000_000
EXE = {
    "plant": ROOT / "ros2_ws" / "install" / "flexarm_sim" / "lib" / "flexarm_sim" / "plant",
    "ukf": ROOT / "ros2_ws" / "install" / "flexarm_estimator" / "lib" / "flexarm_estimator" / "ukf",
    "smc": ROOT / "ros2_ws" / "install" / "flexarm_controller" / "lib" / "flexarm_controller" / "smc",
}


def env_for(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    return env


def launch(args: list[str], domain: int, timeout: float = 150.0) -> subprocess.CompletedProcess:
    """Run ``flexarm launch ARGS`` in its own session; the whole group is killed by pid on the way out."""
    proc = subprocess.Popen(
        [sys.executable, str(FLEXARM), "launch", *args],
        env=env_for(domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        out, err = "", "timed out"
    finally:
        if proc.poll() is None:
            for sig in (signal.SIGINT, signal.SIGKILL):
                try:
                    os.killpg(proc.pid, sig)
                    proc.wait(timeout=8)
                    break
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    continue
            out2, err2 = proc.communicate()
            out, err = out + out2, err + err2
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def params_of_run(bag: Path) -> dict[str, dict[str, Any]]:
    """The parameters the launcher gave each node ({node: {key: value}}) from ``BAG.params.yaml``."""
    doc = yaml.safe_load((bag.parent / f"{bag.name}.params.yaml").read_text())
    return {key.rsplit("/", 1)[-1]: value["ros__parameters"] for key, value in doc.items()}


def write_params(path: Path, params: dict[str, dict[str, Any]]) -> Path:
    path.write_text(yaml.safe_dump({f"/**/{n}": {"ros__parameters": p} for n, p in params.items()}))
    return path


def node_argv(name: str, params_file: Path) -> list[str]:
    return [str(EXE[name]), "--ros-args", "--params-file", str(params_file), "-r", f"__ns:={NS}"]


def recorder_argv(out: Path, ready: Path) -> list[str]:
    """The project's recorder, log time = receive time (a restarted clock keeps the arrival order).

    Its status file (``<ready>.status``, see ``wait_matched``) says which writers it matched.
    """
    return [
        sys.executable, "-m", "flexarm_tools.recorder", "--out", str(out), "--namespace", NS,
        "--log-time", "receive", "--ready-file", str(ready), "--status-file", str(_status_of(ready)),
    ]  # fmt: skip


def _status_of(ready: Path) -> Path:
    return ready.with_name(ready.name + ".status")


def wait_matched(ready: Path, topics: list[str], children: list[Any], timeout: float = 30.0) -> None:
    """Until the recorder of ``recorder_argv(_, ready)`` has matched a writer on each of ``topics``.

    A writer that the recorder matches only after it published gets its transient-local
    history delivered after its newer samples (Fast DDS): an arrival-ordered bag (log time
    = receive time) then starts in the middle. Tests that read the arrival order wait here
    before the data flows.
    """
    status, end = _status_of(ready), time.monotonic() + timeout
    want = [f"{NS}/{t}" for t in topics]
    while True:
        for c in children:
            assert c.proc.poll() is None, f"{c.argv[0]} exited {c.proc.poll()}:\n{c.output()}"
        try:
            matched = json.loads(status.read_text(encoding="utf-8")).get("matched", {})
        except (OSError, ValueError):
            matched = {}
        if all(int(matched.get(t, 0)) > 0 for t in want):
            return
        assert time.monotonic() < end, f"recorder matched {matched} within {timeout} s, wanted {want}"
        time.sleep(0.05)


def replay_argv(bag: Path, *extra: Any) -> list[str]:
    return [sys.executable, "-m", "flexarm_tools.replay", str(bag), *[str(e) for e in extra]]


def wait_file(path: Path, children: list[Any], timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        for c in children:
            assert c.proc.poll() is None, f"{c.argv[0]} exited {c.proc.poll()}:\n{c.output()}"
        assert time.monotonic() < end, f"{path} not written within {timeout} s"
        time.sleep(0.05)


def wait_log(child: Any, text: str, timeout: float = 30.0) -> None:
    end = time.monotonic() + timeout
    while text not in child.output():
        assert child.proc.poll() is None, f"{child.argv[0]} exited {child.proc.poll()}:\n{child.output()}"
        assert time.monotonic() < end, f"{text!r} not logged within {timeout} s:\n{child.output()}"
        time.sleep(0.05)


def finish_recorder(rec: Any) -> None:
    rec.send(signal.SIGINT)
    assert rec.wait(20) == 0, rec.output()


def read_bag(path: Path) -> dict[str, list[Any]]:
    """Decoded messages per topic in log-time order (rosbags)."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[Any]] = {}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def stamp_ns(msg: Any) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def k_of(msg: Any, t0_ns: int = 0) -> int:
    return round((stamp_ns(msg) - t0_ns) / DT_NS)


def split_runs(msgs: list[Any]) -> list[list[Any]]:
    """Split an arrival-ordered stream where its stamps go back (a driver restart)."""
    runs: list[list[Any]] = [[]]
    for m in msgs:
        if runs[-1] and stamp_ns(m) < stamp_ns(runs[-1][-1]):
            runs.append([])
        runs[-1].append(m)
    return runs


def detection_t(log: str) -> float:
    """Time of the first ``collision detected at t = X s`` line of a ukf log."""
    m = re.search(r"collision detected at t = ([0-9.]+) s", log)
    assert m, log[-3000:]
    return float(m.group(1))


def all_finite(values: Any) -> bool:
    return all(math.isfinite(float(v)) for v in values)


REFERENCE_DOMAIN = 101
TEST_DOMAINS = tuple(range(96, 101))
_domains = itertools.count()
_reference: dict[str, Any] = {}


@pytest.fixture
def ros_domain_id() -> int:
    """A ROS_DOMAIN_ID of 96-100 (per pytest-xdist worker and call)."""
    index = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").lstrip("gw") or 0)
    return TEST_DOMAINS[(next(_domains) + 2 * index) % len(TEST_DOMAINS)]


@pytest.fixture
def work(tmp_path: Path) -> Path:
    return tmp_path


@pytest.fixture
def reference_run() -> dict[str, Any]:
    """``flexarm launch`` of paper_collision (1.3 s) with a bag, once per process: bag, params, output."""
    if not _reference:
        root = Path(tempfile.mkdtemp(prefix="flexarm-faults-"))
        atexit.register(shutil.rmtree, root, True)
        bag = root / "bag"
        res = launch(
            [str(SCENARIO), "--set", f"duration={DURATION}", "--record", str(bag)], domain=REFERENCE_DOMAIN
        )
        assert res.returncode == 0, res.stdout + res.stderr
        _reference.update(bag=bag, params=params_of_run(bag), stdout=res.stdout + res.stderr)
    return _reference


@contextlib.contextmanager
def cpu_hog_per_core() -> Iterator[list[subprocess.Popen]]:
    """One busy-looping process per core while the block runs; each killed by pid on the way out."""
    hogs = [
        subprocess.Popen(
            [sys.executable, "-c", "while True:\n    pass\n"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        for _ in range(os.cpu_count() or 1)
    ]
    try:
        yield hogs
    finally:
        for h in hogs:
            if h.poll() is None:
                os.kill(h.pid, signal.SIGKILL)
            h.wait(timeout=10)

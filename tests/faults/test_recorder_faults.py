# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Recorder faults of issue #12: a SIGKILL of the recorder, a recording under CPU load.

* SIGKILL of the recorder while 8 topics come at 1 kHz: >= 99 % of the messages published
  before the kill are in the recovered bag (the flush policy of flexarm_tools.recorder).
* A launched lockstep recording with a CPU hog per core beside it holds every sample of every
  per-sample topic from k = 0, and the launch summary and the bag's custom_data say none was lost.

Domains 90-95; every process (CPU hogs included) is stopped by pid at teardown, also on failure.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from faultlib import cpu_hog_per_core
from flexarm_launch.recording import per_sample_topics
from test_launcher_signals import (
    SCEN,
    TOOLS_TEST,
    Procs,
    domain,
    env_for,
    launcher_argv,
    output,
    wait_for,
)

pytestmark = [pytest.mark.ros]


@pytest.fixture(name="procs")
def _procs(tmp_path: Path) -> Iterator[Procs]:
    """Processes of one test, all stopped by pid at teardown (also on failure)."""
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.stop_all()


PER_SAMPLE = per_sample_topics()  # one message per sample k (flexarm_launch.recording)


def test_sigkill_of_the_recorder_loses_at_most_1_percent(procs: Procs, tmp_path: Path) -> None:
    from flexarm_tools import bag

    env = env_for(domain())
    out, ready, log, started = (
        tmp_path / "bag",
        tmp_path / "ready.json",
        tmp_path / "pub.json",
        tmp_path / "go",
    )
    rec = procs.start(
        [sys.executable, "-m", "flexarm_tools.recorder", "--out", out, "--ready-file", ready], env
    )
    wait_for(ready.exists, 30, "recorder ready", rec)
    pub = procs.start(
        [
            sys.executable,
            TOOLS_TEST / "synthetic_publisher.py",
            "--samples",
            6000,
            "--period",
            0.001,
            "--log",
            log,
            "--started",
            started,
            "--ack-timeout",
            0.05,
        ],
        env,
    )
    wait_for(started.exists, 30, "publisher started", pub)
    time.sleep(2.5)
    os.kill(rec.pid, signal.SIGKILL)
    kill_ns = time.time_ns()
    rec.wait(timeout=5)
    assert pub.wait(timeout=60) == 0, output(pub)
    wall = json.loads(log.read_text())["wall_ns"]
    samples = sum(1 for w in wall if w <= kill_ns)
    sent = 8 * samples + (1 if samples > len(wall) // 2 else 0)
    assert samples > 1500, f"publisher too slow for the test to mean anything ({samples} samples)"
    assert not (out / "metadata.yaml").exists()
    report = bag.recover(out)
    assert report.rewritten
    d = bag.info(out)
    assert d["complete"] and d["metadata_consistent"]
    assert d["message_count"] >= 0.99 * sent, (d["message_count"], sent)
    # per topic too: every topic's first sample k = 0 and no gap
    for m_topic in PER_SAMPLE:
        stamps = [m.log_time for m in bag.read_messages(out, [m_topic])]
        assert stamps[0] == 0 and stamps == [k * 1_000_000 for k in range(len(stamps))], m_topic


@pytest.fixture
def cpu_hogs() -> Iterator[list[subprocess.Popen]]:
    """One busy-looping process per core, each stopped by pid at teardown."""
    with cpu_hog_per_core() as hogs:
        yield hogs


def test_lockstep_recording_is_complete_from_k0_under_cpu_load(
    procs: Procs, tmp_path: Path, cpu_hogs: list[subprocess.Popen]
) -> None:
    from flexarm_tools import bag

    bag_dir = tmp_path / "bag"
    duration = 1.0
    samples = int(round(duration / 0.001)) + 1
    launcher = procs.start(
        launcher_argv(
            SCEN / "paper_collision.yaml",
            "--set",
            f"duration={duration}",
            "--set",
            "collision.time=0.5",
            "--record",
            bag_dir,
            "--match-timeout",
            120,
        ),
        env=env_for(domain()),
        log="launcher.log",
    )
    assert all(h.poll() is None for h in cpu_hogs)
    rc = launcher.wait(timeout=240)
    text = output(launcher)
    assert rc == 0, text
    assert "none lost" in text, text
    for topic in PER_SAMPLE:
        stamps = [m.log_time for m in bag.read_messages(bag_dir, [topic])]
        assert stamps == [k * 1_000_000 for k in range(samples)], (topic, len(stamps), stamps[:3])
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    lost = json.loads(meta["custom_data"]["flexarm.messages_lost"])
    assert set(PER_SAMPLE) <= set(lost) and not any(lost.values()), lost
    rep = json.loads((bag_dir / "summary.json").read_text())["recording"]
    assert rep["total_lost"] == 0
    assert rep["publisher_counters"] == {
        "state_estimate.samples_processed": samples,
        "controller_status.commands_sent": samples,
    }

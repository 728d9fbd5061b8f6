# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""flexarm replay: topic selection and timing (pure), and republishing to subscriber processes."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pytest
from flexarm_tools import bag, replay
from tools_testlib import TEST_DIR, design_run, store, write_run_bag

SUBSCRIBER = TEST_DIR / "counting_subscriber.py"
N = 400


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run_bag(
        tmp_path_factory.mktemp("replay") / "run", design_run(n=N, k_impact=200, k_detect=203)
    )


# ---------------------------------------------------------------- pure parts


def test_select_and_remap() -> None:
    topics = ["/flexarm/strain", "/flexarm/potentiometer", "/flexarm/state_estimate", "/clock", "/other/x"]
    assert replay.detect_namespace(topics) == "/flexarm"
    assert replay.select_topics(topics, None, "/flexarm", clock=False) == topics[:2]
    assert replay.select_topics(topics, ["state_estimate", "/clock"], "/flexarm", clock=False) == [
        "/flexarm/state_estimate",
        "/clock",
    ]
    assert replay.select_topics(topics, ["all"], "/flexarm", clock=True) == [
        t for t in topics if t != "/clock"
    ]
    assert replay.select_topics(topics, ["x"], "/flexarm", clock=False) == ["/other/x"]
    with pytest.raises(KeyError):
        replay.select_topics(topics, ["ground_truth"], "/flexarm", clock=False)
    assert replay.remap("/flexarm/strain", "/flexarm", "/hw") == "/hw/strain"
    assert replay.remap("/flexarm/strain", "/flexarm", None) == "/flexarm/strain"
    assert replay.remap("/clock", "/flexarm", "/hw") == "/clock"
    assert replay.remap("/other/x", "/flexarm", "/hw") == "/other/x"


def test_groups_and_release_times() -> None:
    msgs = [bag.RawMessage("/a", "", t, t, 0, b"") for t in (0, 0, 5_000_000, 10_000_000, 10_000_000)]
    groups = replay.group_by_time(msgs)
    assert [(g.log_time, len(g.messages)) for g in groups] == [(0, 2), (5_000_000, 1), (10_000_000, 2)]
    assert replay.release_times(groups, 1.0) == pytest.approx([0.0, 0.005, 0.010])
    assert replay.release_times(groups, 2.0) == pytest.approx([0.0, 0.0025, 0.005])
    assert replay.release_times(groups, 0.0) == [0.0, 0.0, 0.0]


def test_clock_cdr_decodes() -> None:
    msg = store().deserialize_cdr(replay.clock_cdr(3_000_000_123), "rosgraph_msgs/msg/Clock")
    assert (msg.clock.sec, msg.clock.nanosec) == (3, 123)


# ---------------------------------------------------------------- processes


def _ready(path: Path, proc, timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert proc.popen.poll() is None, proc.output()
        assert time.monotonic() < end, proc.output()
        time.sleep(0.02)


@pytest.mark.ros
def test_replay_with_clock_and_namespace(procs, run_bag: Path, tmp_path: Path) -> None:
    got, ready = tmp_path / "got.json", tmp_path / "ready"
    topics = ["/hw/strain:flexarm_msgs/msg/Strain", "/hw/potentiometer:sensor_msgs/msg/JointState"]
    sub = procs(
        SUBSCRIBER, "--topics", *topics, "/clock:rosgraph_msgs/msg/Clock",
        "--expect", 3 * N, "--out", got, "--ready", ready, "--timeout", 40,
    )  # fmt: skip
    _ready(ready, sub)
    rp = procs("-m", "flexarm_tools.replay", run_bag, "--rate", 4, "--clock", "--namespace", "/hw")
    assert rp.wait(60) == 0, rp.output()
    assert sub.wait(30) == 0, sub.output()
    elapsed = float(re.search(r"published (\d+) messages in ([\d.]+) s", rp.output()).group(2))
    assert elapsed >= (N - 1) * 1e-3 / 4 * 0.95  # the recorded 0.399 s at rate 4

    received = json.loads(got.read_text())
    recorded = {
        t: [m.log_time for m in bag.read_messages(run_bag, [t])]
        for t in ("/flexarm/strain", "/flexarm/potentiometer")
    }
    for src, dst in (("/flexarm/strain", "/hw/strain"), ("/flexarm/potentiometer", "/hw/potentiometer")):
        assert [t for name, t, _ in received if name == dst] == recorded[src]  # all, in order, same stamps
    assert [t for name, t, _ in received if name == "/clock"] == recorded["/flexarm/strain"]


@pytest.mark.ros
def test_lockstep_as_fast_as_possible(procs, run_bag: Path, tmp_path: Path) -> None:
    got, ready = tmp_path / "got.json", tmp_path / "ready"
    sub = procs(
        SUBSCRIBER, "--topics", "/flexarm/strain:flexarm_msgs/msg/Strain",
        "/flexarm/potentiometer:sensor_msgs/msg/JointState", "--expect", 2 * N, "--out", got,
        "--ready", ready, "--echo-from", "/flexarm/strain", "--echo-to", "/flexarm/state_estimate",
    )  # fmt: skip
    _ready(ready, sub)
    rp = procs("-m", "flexarm_tools.replay", run_bag, "--rate", 0, "--lockstep", "state_estimate")
    assert rp.wait(60) == 0, rp.output()
    assert sub.wait(30) == 0, sub.output()
    received = json.loads(got.read_text())
    strain = [t for name, t, _ in received if name == "/flexarm/strain"]
    assert strain == [k * 1_000_000 for k in range(N)]


@pytest.mark.ros
def test_no_subscriber_exits_3(procs, run_bag: Path) -> None:
    rp = procs("-m", "flexarm_tools.replay", run_bag, "--wait-timeout", 0.3)
    assert rp.wait(30) == replay.EXIT_NO_SUBSCRIBERS
    assert "no subscriber" in rp.output()


def test_unknown_topic_exits_1(run_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert replay.main([str(run_bag), "--topics", "nonexistent"]) == replay.EXIT_BAG
    assert "not in the bag" in capsys.readouterr().err

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""flexarm replay --time-offset (issue #12): every stamp shifted, a driver whose clock started elsewhere."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from flexarm_tools import bag, msgdefs, replay
from test_tools_replay import SUBSCRIBER, _ready
from tools_testlib import design_run, write_run_bag

N = 200
OFFSET_S = 1_000_000.0  # 10^6 s
OFFSET_NS = 1_000_000_000_000_000


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run_bag(
        tmp_path_factory.mktemp("replay_offset") / "run", design_run(n=N, k_impact=100, k_detect=103)
    )


def test_shift_stamp_patches_only_the_leading_time(run_bag: Path) -> None:
    (m,) = [x for x in bag.read_messages(run_bag, ["/flexarm/strain"])][5:6]
    t = msgdefs.cdr_stamp_ns(m.data)
    out = replay.shift_stamp(m.data, OFFSET_NS + 123)
    assert msgdefs.cdr_stamp_ns(out) == t + OFFSET_NS + 123
    assert len(out) == len(m.data) and out[12:] == m.data[12:] and out[:4] == m.data[:4]
    assert replay.shift_stamp(out, -(OFFSET_NS + 123)) == bytes(m.data)
    with pytest.raises(ValueError, match="outside"):
        replay.shift_stamp(m.data, -t - 1)  # before 0 s
    with pytest.raises(ValueError, match="outside"):
        replay.shift_stamp(m.data, 2**31 * 1_000_000_000)
    assert replay.offset_ns(1e6) == OFFSET_NS and replay.offset_ns(-0.0015) == -1_500_000


def test_offset_that_makes_a_stamp_negative_exits_1(
    run_bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        replay.main([str(run_bag), "--time-offset", "-1", "--wait-for-subscribers", "0"]) == replay.EXIT_BAG
    )
    assert "--time-offset" in capsys.readouterr().err


@pytest.mark.ros
def test_replay_with_time_offset_shifts_headers_and_clock(procs, run_bag: Path, tmp_path: Path) -> None:
    got, ready = tmp_path / "got.json", tmp_path / "ready"
    sub = procs(
        SUBSCRIBER, "--topics", "/flexarm/strain:flexarm_msgs/msg/Strain",
        "/flexarm/potentiometer:sensor_msgs/msg/JointState", "/clock:rosgraph_msgs/msg/Clock",
        "--expect", 3 * N, "--out", got, "--ready", ready, "--timeout", 40,
    )  # fmt: skip
    _ready(ready, sub)
    rp = procs("-m", "flexarm_tools.replay", run_bag, "--rate", 0, "--clock", "--time-offset", OFFSET_S)
    assert rp.wait(60) == 0, rp.output()
    assert sub.wait(30) == 0, sub.output()
    received = json.loads(got.read_text())
    recorded = [m.log_time for m in bag.read_messages(run_bag, ["/flexarm/strain"])]
    want = [t + OFFSET_NS for t in recorded]
    for topic in ("/flexarm/strain", "/flexarm/potentiometer", "/clock"):
        assert [t for name, t, _ in received if name == topic] == want, topic

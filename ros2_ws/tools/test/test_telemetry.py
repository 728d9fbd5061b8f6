# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The loop container's telemetry link (flexarm_launch/telemetry.py) and its in-process recorder.

* framing: messages split across pipe reads at any byte are put back together, in order, and a
  torn last message is reported, not published (no ROS);
* the recorder alone: log time = header stamp, sequence 1, 2, ..., topics without messages listed,
  the status file the launcher reads (no ROS);
* end to end (``telemetry_driver.py``, a node handing its publishers to the link as the container
  does): every message published and recorded in order, in lockstep (blocking pipe) and in
  realtime (non-blocking: a burst larger than the pipe waits in the loop's buffer, nothing is
  lost); the proxy reports the telemetry writer's readers; the node keeps no writer of its own.
"""

from __future__ import annotations

import json
import os
import random
import threading
from pathlib import Path

import pytest
from flexarm_launch.telemetry import FRAME, _serve
from tools_testlib import TEST_DIR


def _frames(messages: list[tuple[int, bytes]]) -> bytes:
    return b"".join(FRAME.pack(i, len(d)) + d for i, d in messages)


def test_frames_split_anywhere_come_out_whole_and_in_order() -> None:
    rng = random.Random(7)
    messages = [
        (rng.randrange(3), bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300))))
        for _ in range(500)
    ]
    blob = _frames(messages) + FRAME.pack(1, 50) + b"x" * 20  # and a torn last one
    r, w = os.pipe()

    def writer() -> None:  # odd pieces, so that frames and headers straddle the reads
        i = 0
        while i < len(blob):
            n = rng.randrange(1, 97)
            os.write(w, blob[i : i + n])
            i += n
        os.close(w)

    out: list[tuple[int, bytes]] = []
    t = threading.Thread(target=writer)
    t.start()
    publish = [lambda d, i=i: out.append((i, d)) for i in range(3)]
    count, torn = _serve(r, publish, ["/a", "/b", "/c"], None, lambda: None)
    t.join()
    os.close(r)
    assert out == messages and count == 500
    assert torn == FRAME.size + 20


@pytest.mark.ros
def test_inprocess_recorder_writes_the_recorders_bag(tmp_path: Path) -> None:
    from flexarm_tools import bag
    from flexarm_tools.inprocess_recorder import InProcessRecorder
    from rclpy.serialization import serialize_message

    from flexarm_msgs.msg import Strain

    status = tmp_path / "status.json"
    rec = InProcessRecorder(tmp_path / "bag", namespace="/arm", status_file=status)
    msg = Strain()
    for k in (0, 1, 2):
        msg.header.stamp.sec, msg.header.stamp.nanosec = 7, k * 1_000_000
        assert rec.write("/arm/strain", serialize_message(msg))
    assert not rec.write("/arm/not_in_the_contract", b"\0\1\0\0")
    rec.close()
    msgs = list(bag.read_decoded(tmp_path / "bag", ["/arm/strain"]))
    assert [m.log_time for m, _ in msgs] == [7_000_000_000, 7_001_000_000, 7_002_000_000]
    assert [m.sequence for m, _ in msgs] == [1, 2, 3]
    info = bag.info(tmp_path / "bag")
    assert info["complete"] and info["metadata_consistent"]
    counts = {t["name"]: t["count"] for t in info["topics"]}
    assert counts["/arm/strain"] == 3 and counts["/arm/torque_command"] == 0 and counts["/clock"] == 0
    doc = json.loads(status.read_text())
    assert doc["final"] and doc["received"]["/arm/strain"] == 3 and not any(doc["lost"].values())
    with pytest.raises(ValueError, match="log_time"):
        InProcessRecorder(tmp_path / "other", log_time="wall")


@pytest.mark.ros
@pytest.mark.parametrize(("mode", "n"), [("lockstep", 3000), ("realtime", 20000)])
def test_the_link_publishes_and_records_everything_in_order(procs, tmp_path: Path, mode: str, n: int) -> None:
    from flexarm_tools import bag

    out, status = tmp_path / "bag", tmp_path / "status.json"
    p = procs(TEST_DIR / "telemetry_driver.py", mode, n, out, status)
    assert p.wait(180) == 0, p.output()
    res = json.loads(next(ln for ln in p.output().splitlines() if ln.startswith("{")))
    assert res["subs"] >= 1  # the listener, seen through the proxy
    assert res["listener_got"] >= min(n, 10)  # DDS readers still get the topics
    assert res["done"]["exit_code"] == 0 and res["done"]["torn_bytes"] == 0
    assert res["done"]["messages"] == 2 * n
    assert res["done"]["sent"] == {"/flexarm/strain": n, "/flexarm/torque_command": n}
    assert res["qos_depth"] == 10_000  # the proxy keeps the node publisher's QoS
    if mode == "realtime":
        assert res["max_backlog_bytes"] > 0  # the burst outran the pipe: it waited, none was lost
    for topic in ("/flexarm/strain", "/flexarm/torque_command"):
        msgs = list(bag.read_decoded(out, [topic]))
        assert [m.sequence for m, _ in msgs] == list(range(1, n + 1))
        assert [m.log_time for m, _ in msgs] == [5000 * 10**9 + k * 10**6 for k in range(n)]
    strain = [d for _, d in bag.read_decoded(out, ["/flexarm/strain"])]
    assert [round(s.strain[0] * 1e6) for s in strain] == list(range(n))
    meta = bag.info(out)
    assert meta["complete"] and meta["metadata_consistent"]
    doc = json.loads(status.read_text())
    assert doc["received"]["/flexarm/strain"] == n and not any(doc["lost"].values())

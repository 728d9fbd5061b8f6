# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Recorder process tests: exact counts after SIGINT, a readable bag after SIGKILL, --duration."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest
import yaml
from flexarm_tools import bag, msgdefs
from flexarm_tools.contract import CONTRACT_TYPES
from tools_testlib import TEST_DIR

PUBLISHER = TEST_DIR / "synthetic_publisher.py"

STRING_PUBLISHER = """
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("note_publisher")
pub = node.create_publisher(String, "/flexarm/note", 100)
end = time.monotonic() + 20
while pub.get_subscription_count() < 1 and time.monotonic() < end:
    time.sleep(0.02)
time.sleep(0.2)
for i in range(20):
    pub.publish(String(data=f"note {i}"))
pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
node.destroy_node()
rclpy.try_shutdown()
"""


def test_resolve_topics_and_ros_args() -> None:
    from flexarm_tools.recorder import resolve_topics, split_ros_args

    everything = resolve_topics("/flexarm", None)
    assert len(everything) == len(CONTRACT_TYPES) + 1 and everything["/clock"] == "rosgraph_msgs/msg/Clock"
    assert everything["/flexarm/potentiometer"] == "sensor_msgs/msg/JointState"
    assert resolve_topics("/arm", ["strain", "clock", "/x/y:std_msgs/String", "z"]) == {
        "/arm/strain": "flexarm_msgs/msg/Strain",
        "/clock": "rosgraph_msgs/msg/Clock",
        "/x/y": "std_msgs/msg/String",
        "/arm/z": None,
    }
    assert split_ros_args(["--out", "b", "--ros-args", "-r", "__ns:=/a"]) == (
        ["--out", "b"],
        ["--ros-args", "-r", "__ns:=/a"],
    )


def _wait_file(path: Path, proc, timeout: float = 20.0) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert proc.popen.poll() is None, proc.output()
        assert time.monotonic() < end, f"{path} not written:\n{proc.output()}"
        time.sleep(0.02)


def _start_recorder(procs, out: Path, ready: Path, *extra: str):
    rec = procs("-m", "flexarm_tools.recorder", "--out", out, "--ready-file", ready, *extra)
    _wait_file(ready, rec)
    return rec


@pytest.mark.ros
def test_sigint_finishes_bag_with_exact_counts(procs, tmp_path: Path) -> None:
    out, ready, log = tmp_path / "bag", tmp_path / "ready.json", tmp_path / "pub.json"
    rec = _start_recorder(procs, out, ready)
    info = json.loads(ready.read_text())
    assert info["pid"] == rec.pid and "/clock" in info["topics"]
    assert len(info["topics"]) == len(CONTRACT_TYPES) + 1
    t0 = time.time_ns()
    pub = procs(PUBLISHER, "--samples", 300, "--period", 0.0005, "--log", log)
    assert pub.wait(60) == 0, pub.output()
    t1 = time.time_ns()
    time.sleep(0.3)
    rec.signal(signal.SIGINT)
    assert rec.wait(15) == 0, rec.output()
    assert f"recording {len(CONTRACT_TYPES) + 1} topics" in rec.output()

    sent = json.loads(log.read_text())["counts"]
    expected = {("/clock" if k == "/clock" else f"/flexarm/{k}"): n for k, n in sent.items()}
    d = bag.info(out)
    assert d["complete"] and d["metadata_consistent"]
    assert {t["name"]: t["count"] for t in d["topics"] if t["count"]} == expected
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == sum(expected.values()) == 8 * 300 + 1
    assert meta["duration"]["nanoseconds"] == 299 * 1_000_000

    # log_time = the message's own stamp; publish_time = receive time
    for m, msg in bag.read_decoded(out):
        st = msg.clock if m.topic == "/clock" else msg.header.stamp
        assert m.log_time == st.sec * 1_000_000_000 + st.nanosec
        assert t0 <= m.publish_time <= t1
    # offered QoS as discovered from the publisher
    qos = {t["name"]: t["offered_qos_profiles"] for t in d["topics"]}
    assert qos["/clock"][0]["reliability"] == "reliable"
    assert qos["/flexarm/strain"][0]["reliability"] == "reliable"
    assert qos["/flexarm/strain"][0]["durability"] == "transient_local"
    assert "flexarm.sequence_gaps" not in (meta["custom_data"] or {})
    assert "WARNING" not in rec.output()

    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    with AnyReader([out]) as r:
        n = sum(1 for c, _, raw in r.messages() if r.deserialize(raw, c.msgtype) is not None)
    assert n == sum(expected.values())
    store = get_typestore(Stores.LATEST)
    for t in {t["type"] for t in d["topics"] if t["type"].startswith("flexarm_msgs/")}:
        store.register(get_types_from_msg(msgdefs.ament_msg_source(t), t))
    with Reader(out) as r:
        assert sum(1 for c, _, raw in r.messages() if store.deserialize_cdr(raw, c.msgtype)) == n


@pytest.mark.ros
def test_sigkill_leaves_recoverable_bag(procs, tmp_path: Path) -> None:
    out, ready = tmp_path / "bag", tmp_path / "ready.json"
    log, started = tmp_path / "pub.json", tmp_path / "started"
    rec = _start_recorder(procs, out, ready, "--chunk-size", 16384)
    pub_args = (
        "--samples",
        1500,
        "--period",
        0.001,
        "--log",
        log,
        "--started",
        started,
        "--ack-timeout",
        0.05,
    )
    pub = procs(PUBLISHER, *pub_args)
    _wait_file(started, pub)
    time.sleep(0.8)
    rec.signal(signal.SIGKILL)
    kill_ns = time.time_ns()
    assert rec.wait(5) == -signal.SIGKILL
    assert pub.wait(60) == 0, pub.output()

    wall = json.loads(log.read_text())["wall_ns"]
    samples = sum(1 for w in wall if w <= kill_ns)
    sent = 8 * samples + (1 if samples > len(wall) // 2 else 0)
    assert samples > 300, "publisher too slow for the test to mean anything"
    assert not (out / "metadata.yaml").exists()

    s = bag.scan(out)
    assert not s.complete
    assert s.message_count >= 0.9 * sent, (s.message_count, sent)
    assert s.message_count <= 8 * len(wall) + 1
    report = bag.recover(out)
    assert report.rewritten and report.message_count == s.message_count
    d = bag.info(out)
    assert d["complete"] and d["metadata_consistent"] and d["message_count"] == s.message_count

    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as r:
        assert sum(1 for _ in r.messages()) == s.message_count


@pytest.mark.ros
def test_best_effort_clock_is_recorded(procs, tmp_path: Path) -> None:
    out, ready, log = tmp_path / "bag", tmp_path / "ready.json", tmp_path / "pub.json"
    rec = _start_recorder(procs, out, ready, "--log-time", "receive")
    pub = procs(PUBLISHER, "--samples", 200, "--period", 0.002, "--log", log, "--clock-best-effort")
    assert pub.wait(60) == 0, pub.output()
    time.sleep(0.3)
    rec.signal(signal.SIGTERM)
    assert rec.wait(15) == 0, rec.output()
    assert "/clock: a publisher offers only best effort, volatile; subscribing so" in rec.output()
    d = bag.info(out)
    counts = {t["name"]: t["count"] for t in d["topics"]}
    assert counts["/flexarm/strain"] == 200
    assert 150 <= counts["/clock"] <= 200  # best effort: no repair of a loss
    qos = {t["name"]: t["offered_qos_profiles"] for t in d["topics"]}
    assert qos["/clock"][0]["reliability"] == "best_effort"
    assert qos["/clock"][0]["durability"] == "volatile"
    # --log-time receive: log time = publish time = receive time
    assert all(m.log_time == m.publish_time > 10**18 for m in bag.read_messages(out))


@pytest.mark.ros
def test_untyped_topic_subscribed_when_discovered(procs, tmp_path: Path) -> None:
    out, ready = tmp_path / "bag", tmp_path / "ready.json"
    rec = _start_recorder(procs, out, ready, "--topics", "strain", "note")
    assert "waiting for the type of: /flexarm/note" in rec.output()
    pub = procs("-c", STRING_PUBLISHER)
    assert pub.wait(60) == 0, pub.output()
    rec.signal(signal.SIGINT)
    assert rec.wait(15) == 0, rec.output()
    assert "recording /flexarm/note (std_msgs/msg/String)" in rec.output()
    assert "/flexarm/note: a publisher offers only volatile; subscribing so" in rec.output()
    notes = [(m.msgtype, msg.data) for m, msg in bag.read_decoded(out, ["/flexarm/note"])]
    assert notes == [("std_msgs/msg/String", f"note {i}") for i in range(20)]


@pytest.mark.ros
def test_duration_stops_and_topic_selection(procs, tmp_path: Path) -> None:
    out, ready = tmp_path / "bag", tmp_path / "ready.json"
    rec = _start_recorder(
        procs, out, ready, "--duration", 0.5, "--topics", "strain", "/flexarm/potentiometer"
    )
    assert rec.wait(15) == 0, rec.output()
    assert json.loads(ready.read_text())["topics"] == ["/flexarm/potentiometer", "/flexarm/strain"]
    d = bag.info(out)
    assert d["complete"] and d["message_count"] == 0
    assert sorted(t["name"] for t in d["topics"]) == ["/flexarm/potentiometer", "/flexarm/strain"]


@pytest.mark.ros
def test_refuses_existing_output(procs, tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "x").write_text("x")
    rec = procs("-m", "flexarm_tools.recorder", "--out", tmp_path / "bag")
    assert rec.wait(20) == 2
    assert "exists" in rec.output()


@pytest.mark.ros
def test_node_in_process_counts_sequence_gaps(tmp_path: Path, ros_env: dict[str, str]) -> None:
    rclpy = pytest.importorskip("rclpy")
    from flexarm_tools.recorder import RecorderConfig, make_recorder_node, resolve_topics
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from tools_testlib import exact_cdr, stamp

    from flexarm_msgs.msg import Strain

    ctx = Context()
    domain = int(ros_env["ROS_DOMAIN_ID"])
    rclpy.init(context=ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        cfg = RecorderConfig(
            out=tmp_path / "bag", topics=resolve_topics("/flexarm", ["strain"]), handle_signals=False
        )
        node = make_recorder_node(cfg, context=ctx)
        gid = {"implementation_identifier": "x", "data": b"\x01" * 16}
        for seq in (1, 2, 3, 5, 6, 9):  # 4, 7, 8 missing
            m = Strain()
            m.header.stamp = stamp(seq * 1_000_000)
            info = {
                "received_timestamp": 10**18 + seq,
                "publication_sequence_number": seq,
                "publisher_gid": gid,
            }
            node._record("/flexarm/strain", exact_cdr(m), info)
        assert node.sequence_gaps() == {"/flexarm/strain": 3}
        node.request_stop()
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        t0 = time.monotonic()
        while ctx.ok() and time.monotonic() - t0 < 5:
            ex.spin_once(timeout_sec=0.05)
        assert not ctx.ok()  # the node shut its context down once quiet
        node.close()
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert json.loads(meta["custom_data"]["flexarm.sequence_gaps"]) == {"/flexarm/strain": 3}
    assert [m.log_time for m in bag.read_messages(tmp_path / "bag")] == [
        s * 1_000_000 for s in (1, 2, 3, 5, 6, 9)
    ]
    assert [m.sequence for m in bag.read_messages(tmp_path / "bag")] == [1, 2, 3, 5, 6, 9]

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Bag writer and reader: schemas, metadata, three independent readers, truncation and recovery."""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import pytest
import yaml
from flexarm_tools import bag, msgdefs
from flexarm_tools.bagwriter import BagWriter, qos_to_dict
from flexarm_tools.contract import CLOCK_TYPE, CONTRACT_TYPES
from tools_testlib import DATA_QOS, design_run, exact_cdr, write_run_bag

N = 300


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("bags") / "run"
    return write_run_bag(path, design_run(n=N, k_impact=100, k_detect=103), chunk_size=8 * 1024)


# ---------------------------------------------------------------- message definitions


def test_full_definition_has_every_dependency_once() -> None:
    text = msgdefs.full_definition("flexarm_msgs/msg/ArmState")
    sections = text.split("=" * 80 + "\n")
    assert sections[0].startswith("# Ground truth")
    heads = [s.splitlines()[0] for s in sections[1:]]
    assert sorted(heads) == [
        "MSG: builtin_interfaces/Time",
        "MSG: geometry_msgs/Point",
        "MSG: std_msgs/Header",
    ]
    for line in text.splitlines():
        assert not (set(line) == {"="} and len(line) != 80)


def test_type_hash_matches_rosbags_hash() -> None:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    for typ in [*CONTRACT_TYPES.values(), CLOCK_TYPE]:
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(msgdefs.full_definition(typ), typ))
        assert msgdefs.type_hash(typ) == store.hash_rihs01(typ), typ


def test_every_contract_type_has_a_leading_stamp() -> None:
    assert msgdefs.stamp_kind(CLOCK_TYPE) == "time"
    for typ in CONTRACT_TYPES.values():
        assert msgdefs.stamp_kind(typ) == "header", typ
    assert msgdefs.stamp_kind("std_msgs/msg/String") is None


def test_cdr_stamp_read_without_deserializing() -> None:
    from rosgraph_msgs.msg import Clock

    from flexarm_msgs.msg import StateEstimate

    m = StateEstimate()
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345_678_901
    assert msgdefs.cdr_stamp_ns(exact_cdr(m)) == 12_345_678_901
    c = Clock()
    c.clock.sec, c.clock.nanosec = 3, 7
    assert msgdefs.cdr_stamp_ns(exact_cdr(c)) == 3_000_000_007
    big_endian = b"\x00\x00\x00\x00" + (5).to_bytes(4, "big") + (9).to_bytes(4, "big")
    assert msgdefs.cdr_stamp_ns(big_endian) == 5_000_000_009
    assert msgdefs.cdr_stamp_ns(b"\x00\x01\x00\x00\xff\xff\xff\xff\x00\x00\x00\x00") is None


def test_contract_keys_match_ros_common() -> None:
    ros_common = pytest.importorskip("flexarm_sim.ros_common")
    assert set(ros_common.TOPICS) == set(CONTRACT_TYPES)


def test_qos_of_an_rclpy_profile() -> None:
    rclpy_qos = pytest.importorskip("rclpy.qos")
    d = qos_to_dict(rclpy_qos.QoSProfile(depth=100))
    assert d["history"] == "keep_last" and d["depth"] == 100
    assert d["reliability"] == "reliable" and d["durability"] == "volatile"
    best = qos_to_dict(rclpy_qos.QoSProfile(depth=1, reliability=rclpy_qos.ReliabilityPolicy.BEST_EFFORT))
    assert best["reliability"] == "best_effort"


# ---------------------------------------------------------------- writer output


def test_metadata_yaml_consistent_with_contents(run_bag: Path) -> None:
    meta = yaml.safe_load((run_bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run_0.mcap"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    times = {}
    for m in bag.read_messages(run_bag):
        times.setdefault(m.topic, []).append(m.log_time)
    # a topic of the contract with no message (collision_isolation here) is listed with 0
    assert {t: c for t, c in counts.items() if c} == {t: len(v) for t, v in times.items()}
    assert counts["/flexarm/strain"] == N and counts["/flexarm/collision"] == 1
    assert meta["message_count"] == sum(counts.values())
    assert meta["starting_time"]["nanoseconds_since_epoch"] == 0
    assert meta["duration"]["nanoseconds"] == (N - 1) * 1_000_000
    for t in meta["topics_with_message_count"]:
        tm = t["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        assert tm["offered_qos_profiles"] == [DATA_QOS]
        assert tm["type_description_hash"] == msgdefs.type_hash(tm["type"])
    assert "&id" not in (run_bag / "metadata.yaml").read_text()


def test_mcap_records_for_ros2_tools(run_bag: Path) -> None:
    from mcap.reader import make_reader

    with open(run_bag / "run_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 8 * N + 1
        assert summary.statistics.channel_message_counts
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg"
            assert schema.name.count("/msg/") == 1
            assert schema.data.decode() == msgdefs.full_definition(schema.name)
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert yaml.safe_load(ch.metadata["offered_qos_profiles"]) == [DATA_QOS]
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        metas = list(reader.iter_metadata())
        assert [m.name for m in metas] == ["rosbag2"]
        inner = yaml.safe_load(metas[0].metadata["serialized_metadata"])
        assert inner["version"] == 9 and inner["message_count"] == 8 * N + 1


def test_rosbags_anyreader_reads_and_decodes(run_bag: Path) -> None:
    from rosbags.highlevel import AnyReader

    run = design_run(n=N, k_impact=100, k_detect=103)
    with AnyReader([run_bag]) as r:
        assert r.message_count == 8 * N + 1
        conns = [c for c in r.connections if c.topic == "/flexarm/ground_truth"]
        tips = [r.deserialize(raw, c.msgtype).tip for c, _, raw in r.messages(connections=conns)]
    assert len(tips) == N
    assert tips[57].x == pytest.approx(run.gt_tip[57, 0]) and tips[57].y == pytest.approx(run.gt_tip[57, 1])


def test_rosbags_reader_with_own_typestore(run_bag: Path) -> None:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.LATEST)
    for typ in CONTRACT_TYPES.values():
        if typ.startswith("flexarm_msgs/"):
            store.register(get_types_from_msg(msgdefs.ament_msg_source(typ), typ))
    seen = {}
    with Reader(run_bag) as r:
        assert r.message_count == 8 * N + 1
        for c, t, raw in r.messages():
            msg = store.deserialize_cdr(raw, c.msgtype)
            stamp = msg.clock if c.topic == "/clock" else msg.header.stamp
            assert stamp.sec * 1_000_000_000 + stamp.nanosec == t
            seen[c.topic] = seen.get(c.topic, 0) + 1
        assert {c.topic: c.msgcount for c in r.connections if c.msgcount} == seen


def test_mcap_ros2_reader(run_bag: Path) -> None:
    from mcap_ros2.reader import read_ros2_messages

    msgs = list(read_ros2_messages(str(run_bag / "run_0.mcap"), topics=["/flexarm/potentiometer"]))
    assert len(msgs) == N
    assert list(msgs[0].ros_msg.effort) == [] and len(msgs[1].ros_msg.effort) == 2
    assert [m.log_time_ns for m in msgs] == [k * 1_000_000 for k in range(N)]
    assert all(m.publish_time_ns == m.log_time_ns + 50_000 for m in msgs)


def test_own_reader_decodes_in_log_time_order(run_bag: Path) -> None:
    decoded = list(bag.read_decoded(run_bag, ["/flexarm/reference", "/flexarm/strain"]))
    assert len(decoded) == 2 * N
    times = [m.log_time for m, _ in decoded]
    assert times == sorted(times)
    ref = [d for m, d in decoded if m.topic == "/flexarm/reference"]
    assert ref[10].header.frame_id == "base"


def test_writer_refuses_existing_bag(run_bag: Path) -> None:
    with pytest.raises(FileExistsError):
        BagWriter(run_bag)


def test_empty_topic_listed_with_zero_count(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "empty") as w:
        w.add_topic("/flexarm/collision", "flexarm_msgs/msg/CollisionEvent")
    d = bag.info(tmp_path / "empty")
    assert d["complete"] and d["message_count"] == 0
    assert [(t["name"], t["count"]) for t in d["topics"]] == [("/flexarm/collision", 0)]


# ---------------------------------------------------------------- truncation and recovery


@pytest.mark.parametrize("fraction", [0.03, 0.2, 0.5, 0.77, 0.97, 0.9995])
def test_truncated_bag_reads_and_recovers(run_bag: Path, tmp_path: Path, fraction: float) -> None:
    from mcap.reader import NonSeekingReader
    from rosbags.highlevel import AnyReader

    src = (run_bag / "run_0.mcap").read_bytes()
    msgs = list(bag.read_messages(run_bag, order="file"))
    full = [(m.topic, m.log_time, m.data) for m in msgs]
    # where each message record ends in the file (chunks are not compressed)
    ends, pos = [], 0
    for m in msgs:
        body = struct.pack("<HIQQ", m.channel_id, m.sequence, m.log_time, m.publish_time) + m.data
        pos = src.index(b"\x05" + struct.pack("<Q", len(body)) + body, pos) + 9 + len(body)
        ends.append(pos)
    cut = int(len(src) * fraction)
    d = tmp_path / "cut"
    d.mkdir()
    (d / "cut_0.mcap").write_bytes(src[:cut])

    s = bag.scan(d)
    assert not s.complete
    got = [(m.topic, m.log_time, m.data) for m in s.messages]
    # every message whose record is wholly before the cut, also from the truncated chunk
    assert got == full[: sum(e <= cut for e in ends)]

    # mcap's own streaming reader, CRCs off, file order: everything before the cut chunk
    n_stream = 0
    with open(d / "cut_0.mcap", "rb") as f:
        try:
            for _ in NonSeekingReader(f, validate_crcs=False).iter_messages(log_time_order=False):
                n_stream += 1
        except Exception:  # noqa: BLE001 (EndOfFile at the cut)
            pass
    assert len(got) - 70 <= n_stream <= len(got)  # all but the cut chunk (8 KiB, < 70 messages)

    report = bag.recover(d)
    assert report.rewritten and report.message_count == len(got)
    assert (d / "cut_0.mcap.truncated").is_file()
    info = bag.info(d)
    assert info["complete"] and info["metadata_consistent"] and info["message_count"] == len(got)
    with AnyReader([d]) as r:
        again = [(c.topic, t, bytes(raw)) for c, t, raw in r.messages()]
    assert sorted(again) == sorted(got)


def test_recover_complete_bag_only_regenerates_metadata(run_bag: Path, tmp_path: Path) -> None:
    d = tmp_path / "copy"
    shutil.copytree(run_bag, d)
    before = (d / "run_0.mcap").read_bytes()
    (d / "metadata.yaml").unlink()
    report = bag.recover(d)
    assert not report.rewritten and report.metadata_written
    assert (d / "run_0.mcap").read_bytes() == before
    assert bag.info(d)["metadata_consistent"]
    assert not bag.recover(d).metadata_written

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""flexarm info: ros2-bag-info-like text, JSON, truncated bags and --recover."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from flexarm_tools import info
from flexarm_tools.contract import CONTRACT_TYPES
from tools_testlib import design_run, write_run_bag

N = 200


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run_bag(tmp_path_factory.mktemp("info") / "run", design_run(n=N, k_impact=100, k_detect=103))


def test_text_report(run_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert info.main([str(run_bag)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == "Files:             run_0.mcap"
    assert "Storage id:        mcap" in lines
    assert "ROS Distro:        kilted" in lines
    assert "State:             complete" in lines
    assert "Duration:          0.199000000s" in lines
    assert lines[lines.index("Duration:          0.199000000s") + 1].endswith("(0.000000000)")
    assert f"Messages:          {8 * N + 1}" in lines
    topic_lines = [x for x in lines if "Topic: " in x]
    assert len(topic_lines) == len(CONTRACT_TYPES) + 1  # and /clock
    assert topic_lines[0].startswith("Topic information: Topic: /clock ")
    strain = next(x for x in topic_lines if "/flexarm/strain " in x)
    assert "Type: flexarm_msgs/msg/Strain" in strain and f"Count: {N} " in strain
    assert strain.endswith("Serialization Format: cdr")


def test_json_report(run_bag: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert info.main([str(run_bag / "run_0.mcap"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["message_count"] == 8 * N + 1 and d["complete"] and d["metadata_consistent"]
    assert {t["name"]: t["count"] for t in d["topics"]}["/flexarm/collision"] == 1
    assert d["duration_ns"] == (N - 1) * 1_000_000


def test_truncated_bag_and_recover(run_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "cut"
    d.mkdir()
    data = (run_bag / "run_0.mcap").read_bytes()
    (d / "cut_0.mcap").write_bytes(data[: len(data) // 2])
    assert info.main([str(d)]) == 0
    out = capsys.readouterr().out
    assert "State:             TRUNCATED" in out
    assert info.main([str(d), "--recover"]) == 0
    captured = capsys.readouterr()
    assert "State:             complete" in captured.out and "recovered" in captured.err
    assert (d / "metadata.yaml").is_file()


def test_missing_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert info.main([str(tmp_path / "nothing")]) == 1
    assert "no bag" in capsys.readouterr().err
    (tmp_path / "copy").mkdir()
    shutil.copy(Path(__file__), tmp_path / "copy" / "x.mcap")
    assert info.main([str(tmp_path / "copy")]) == 1


def test_human_size() -> None:
    assert info.human_size(512) == "512 B"
    assert info.human_size(2048) == "2.0 KiB"
    assert info.human_size(3 * 1024**2) == "3.0 MiB"

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The launcher's report on a recording: losses by sequence number, and a tail short of K + 1 samples."""

from __future__ import annotations

from pathlib import Path

from flexarm_launch.recording import lockstep_expected, recording_line, recording_report


def _status(received: dict[str, int], lost: dict[str, int] | None = None) -> dict:
    return {"final": True, "received": received, "lost": lost or dict.fromkeys(received, 0)}


def test_a_complete_lockstep_recording_is_not_short(tmp_path: Path) -> None:
    exp = lockstep_expected("/arm/", 1200)  # any namespace, any K
    assert exp["/arm/strain"] == exp["/clock"] == 1201 and len(exp) == 8
    received = {**exp, "/arm/collision": 1, "/arm/torque_command": 1205}  # + safe_stop commands: not short
    rep = recording_report(tmp_path / "bag", _status(received), exp)
    assert rep["short"] == {} and rep["total_lost"] == 0
    assert recording_line(rep).endswith("none lost (every publisher's sequence complete)")


def test_a_missing_tail_is_reported_although_no_sequence_has_a_gap(tmp_path: Path) -> None:
    exp = lockstep_expected("/flexarm", 3000)
    received = {**exp, "/flexarm/ground_truth": 2990, "/clock": 0}
    rep = recording_report(tmp_path / "bag", _status(received), exp)
    assert rep["short"] == {"/flexarm/ground_truth": 11, "/clock": 3001}
    line = recording_line(rep)
    assert (
        "none lost" in line
        and "SHORT of the run's 3001 samples: /clock -3001, /flexarm/ground_truth -11" in line
    )
    lost = recording_line(recording_report(tmp_path / "bag", _status(received, {"/clock": 4}), exp))
    assert "LOST 4: /clock 4" in lost and "SHORT" in lost


def test_without_expectations_nothing_is_short(tmp_path: Path) -> None:
    rep = recording_report(tmp_path / "bag", _status({"/flexarm/strain": 5}))
    assert rep["short"] == {} and "SHORT" not in recording_line(rep)
    assert (
        recording_report(None, _status({})) is None and recording_report(tmp_path, {"final": False}) is None
    )

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm campaign`` (issue #11, step 3) on Dask.

The embedded LocalCluster and an external scheduler with two workers on loopback; results appended
run by run, ``--resume`` after a SIGKILL, the report's keys recomputed here from results.jsonl.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dask.distributed")
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
SCENARIOS = ROOT / "ros2_ws" / "config" / "scenarios"
SMALL = """
name: small
base: nis_collision
duration: 1.3
runs: {runs}
collision_free_runs: {free}
seed: 3
hits: {{links: [1, 2], position: [0.3, 1.0], time: [0.5, 0.7], impulse: [0.02, 0.1]}}
detectors: [paper, nis, strain_nis, momentum]
"""
KEYS = {
    "runs",
    "collision_free_runs",
    "false_alarms",
    "false_alarms_per_hour",
    "detection_rate",
    "delay_ms_p50",
    "delay_ms_p95",
    "link_accuracy",
    "position_error_m_p50",
    "impulse_error_rel_p50",
    "hold_error_mm_p95",
}


def _campaign(tmp_path: Path, runs: int, free: int) -> Path:
    p = tmp_path / "small.yaml"
    p.write_text(SMALL.format(runs=runs, free=free))
    return p


def _cmd(*args: str) -> list[str]:
    return [sys.executable, str(FLEXARM), "campaign", *args]


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONUNBUFFERED="1")


def _results(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


def _check_report(out: Path, runs: int, free: int) -> None:
    """Every key of summary.json, recomputed from results.jsonl independently of the report code."""
    res = _results(out)
    ids = [r["run_id"] for r in res]
    assert sorted(ids) == list(range(runs + free)), ids  # every run exactly once
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"paper", "nis", "strain_nis", "momentum"}
    hours = sum(r["collision_free_time_s"] for r in res) / 3600
    hits = [r for r in res if r["kind"] == "hit"]
    for d, s in summary.items():
        assert KEYS <= set(s), KEYS - set(s)
        # detection by position: 8 bins per link over its drawn positions, recomputed
        for link in {r["link"] for r in hits}:
            mine = [r for r in hits if r["link"] == link]
            pos = np.array([r["position_m"] for r in mine])
            edges = np.linspace(pos.min(), pos.max() + 1e-9, 9)
            b = s["detection_by_position"][str(link)]
            np.testing.assert_allclose(b["edges_m"], edges)
            for i in range(8):
                inb = [r for r in mine if edges[i] <= r["position_m"] < edges[i + 1]]
                assert b["hits"][i] == len(inb)
                if inb:
                    rate = np.mean([r["detectors"][d]["detected"] for r in inb])
                    assert b["rate"][i] == pytest.approx(rate)
                    assert ([edges[i], edges[i + 1]] in b["bins_below_target"]) == (rate < 0.95)
                else:
                    assert b["rate"][i] is None
        own = [r["detectors"][d]["isolation"] for r in hits if r["detectors"][d].get("isolation")]
        if d == "momentum" and own:  # the observer's own link, at its own detections
            assert s["own_isolation"]["link_accuracy"] == pytest.approx(
                np.mean([i["link_right"] for i in own])
            )
        elif d != "momentum":
            assert s["own_isolation"] is None
        assert s["runs"] == runs and s["collision_free_runs"] == free
        fa = sum(r["detectors"][d]["false_alarms"] for r in res)
        assert s["false_alarms"] == fa and s["false_alarms_per_hour"] == pytest.approx(fa / hours)
        det = [r for r in hits if r["detectors"][d]["detected"]]
        assert s["detection_rate"] == pytest.approx(len(det) / len(hits))
        delays = [r["detectors"][d]["delay_ms"] for r in det]
        if delays:
            assert s["delay_ms_p50"] == pytest.approx(float(np.median(delays)))
    # isolation and hold: in range only (no range stop, and the hit itself inside the model)
    inside = [r for r in hits if not r.get("stopped_by_range_check") and not r.get("hit_out_of_range")]
    sel = [r for r in inside if r.get("isolation")]
    nis = summary["nis"]
    assert nis["runs_out_of_range"] == len(hits) - len(inside)
    if sel:
        assert nis["link_accuracy"] == pytest.approx(np.mean([r["isolation"]["link_right"] for r in sel]))
        pos = [r["isolation"]["position_error_m"] for r in sel]
        assert nis["position_error_m_p50"] == pytest.approx(float(np.median(pos)))
    holds = [r["hold_error_mm"] for r in inside if r.get("hold_error_mm") is not None]
    if holds:
        assert nis["hold_error_mm_p95"] == pytest.approx(float(np.percentile(holds, 95)))
    rg = nis["range"]
    assert rg["hits_out_of_range_runs"] == [r["run_id"] for r in res if r.get("hit_out_of_range")]
    assert rg["reaction_out_of_range_runs"] == [r["run_id"] for r in res if r.get("reaction_out_of_range")]
    # the counterfactual is asked only of the runs that left the model, and it decides who left it
    for r in hits:
        left = bool(max(r["deflection_peak"]) > 0.05 or r["stopped_by_range_check"])
        assert (r["collision_alone_deflection_peak"] is not None) == left
        assert r["hit_out_of_range"] + r["reaction_out_of_range"] == left
    assert (out / "report.md").is_file() and (out / "detection.png").stat().st_size > 1000
    # the truth: every hit is a real impulse at its drawn place; the detector the shipped reaction
    # acts on (strain_nis, calibrated on the mismatch family) detects every one of them
    missed = [
        (r["run_id"], r["link"], r["impulse_Ns"])
        for r in hits
        if not r["detectors"]["strain_nis"]["detected"]
    ]
    assert not missed, missed
    assert not any(r.get("error") for r in res)


def test_campaign_on_the_local_cluster(tmp_path):
    out = tmp_path / "out"
    res = subprocess.run(
        _cmd(str(_campaign(tmp_path, 4, 2)), "--out", str(out), "--workers", "2"),
        capture_output=True,
        text=True,
        timeout=300,
        env=_env(),
    )
    assert res.returncode == 0, res.stdout + res.stderr
    _check_report(out, 4, 2)
    assert "6/6 runs" in res.stderr
    # finished: a second run without --resume refuses to overwrite; with --resume nothing is redone
    again = subprocess.run(
        _cmd(str(tmp_path / "small.yaml"), "--out", str(out)), capture_output=True, text=True, timeout=120
    )
    assert again.returncode == 2 and "--resume" in again.stderr


def test_resume_after_sigkill_counts_every_run_once(tmp_path):
    out = tmp_path / "out"
    camp = _campaign(tmp_path, 6, 2)
    proc = subprocess.Popen(
        _cmd(str(camp), "--out", str(out), "--workers", "2"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=_env(),
        start_new_session=True,
    )
    try:
        end = time.monotonic() + 180
        while time.monotonic() < end:
            p = out / "results.jsonl"
            if p.is_file() and len(p.read_text().splitlines()) >= 2:
                break
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its cluster, mid-run
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    before = len((out / "results.jsonl").read_text().splitlines())
    assert 2 <= before < 8, before
    with open(out / "results.jsonl", "a") as fh:
        fh.write('{"run_id": 7, "kind": "fr')  # a torn last line, as a kill mid-write leaves
    res = subprocess.run(
        _cmd(str(camp), "--out", str(out), "--workers", "2", "--resume"),
        capture_output=True,
        text=True,
        timeout=300,
        env=_env(),
    )
    assert res.returncode == 0, res.stdout + res.stderr
    _check_report(out, 6, 2)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_campaign_on_an_external_scheduler_and_two_workers(tmp_path):
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    bindir = Path(sys.executable).parent
    procs = [
        subprocess.Popen(
            [str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    ]
    try:
        time.sleep(2.0)
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        str(bindir / "dask"),
                        "worker",
                        addr,
                        "--nthreads",
                        "1",
                        "--host",
                        "127.0.0.1",
                        "--no-dashboard",
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    start_new_session=True,
                    env=_env(),  # PYTHONPATH of ros2_ws/activate: the workers import flexarm_launch
                )
            )
        out = tmp_path / "out"
        res = subprocess.run(
            _cmd(str(_campaign(tmp_path, 3, 1)), "--out", str(out), "--scheduler", addr),
            capture_output=True,
            text=True,
            timeout=300,
            env=_env(),
        )
        assert res.returncode == 0, res.stdout + res.stderr
        assert addr in res.stderr
        _check_report(out, 3, 1)
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


def test_unknown_campaign_keys_are_refused(tmp_path):
    from flexarm_launch.campaign_spec import CampaignError, validate_campaign

    for raw, key in (
        ({"runz": 3}, "runz"),
        ({"hits": {"speed": 1}}, "hits.speed"),
        ({"hits": {"links": [3]}}, "hits.links"),
        ({"detectors": ["magic"]}, "detectors"),
        ({"base": "no_such_scenario"}, "base"),
        ({"hits": {"time": [0.5, 9.0]}}, "hits.time"),
    ):
        with pytest.raises(CampaignError) as err:
            validate_campaign(raw)
        assert str(err.value).startswith(key), str(err.value)


def test_range_accounting_counts_each_run_where_it_belongs():
    """A draw the model cannot carry is a hit out of range; one it can, whose run stays in, is neither.

    The collision alone (the same run with the motors off from the impact on) decides: 0.3 N s at
    mid-link 1 bends beam 1 past 5 % by itself, 0.03 N s does not (and the budgeted stop keeps
    the run inside). The report counts them apart and the campaign warns about the first.
    """
    from flexarm_launch.campaign import _range_warning, evaluate_run
    from flexarm_launch.campaign_report import summarize_campaign
    from flexarm_launch.campaign_spec import RunSpec, _scenario_for, validate_campaign

    c = validate_campaign(
        {
            "name": "acct",
            "base": "nis_collision",
            "duration": 1.6,
            "runs": 2,
            "collision_free_runs": 1,
            "hits": {"time": [0.5, 1.0]},
        }
    )
    base = c["base_scenario"]

    def hit(i: int, s0: float) -> RunSpec:
        col = {"link": 1, "position": 0.15, "time": 0.9, "impulse": s0}
        return RunSpec(i, "hit", 100 + i, 1, 0.15, 0.9, s0, _scenario_for(c, base, 100 + i, col))

    free = RunSpec(2, "free", 102, None, None, None, None, _scenario_for(c, base, 102, None))
    res = [evaluate_run(s, ["nis"], 0.005) for s in (hit(0, 0.03), hit(1, 0.3), free)]
    assert not any(r.get("error") for r in res), [r.get("error") for r in res]
    small, big, quiet = res
    assert max(small["deflection_peak"]) <= 0.05 and small["collision_alone_deflection_peak"] is None
    assert not small["hit_out_of_range"] and not small["reaction_out_of_range"]
    assert max(big["collision_alone_deflection_peak"]) > 0.05 and big["hit_out_of_range"]
    assert not big["reaction_out_of_range"]  # counted once, where it belongs
    assert not quiet["hit_out_of_range"] and not quiet["reaction_out_of_range"]
    assert "hits_out_of_range" in _range_warning(big) and _range_warning(small) == ""
    rg = summarize_campaign(res, ["nis"])["nis"]["range"]
    assert rg["hits_out_of_range_runs"] == [1] and rg["reaction_out_of_range_runs"] == []
    # the stop's figures are in the results
    assert small["stop_distance_mm"] is not None and small["stop_settle_s"] is not None


def test_a_contact_the_stop_keeps_inside_is_evidence_though_motors_off_would_leave():
    """The outcome comes first: motors off is not the least a reaction can do against a post.

    obstacle_link2: with the motors off from the first contact the arm's momentum carries beam 2
    into the post, past 5 %; the budgeted stop brakes and keeps the run inside. The run is then
    neither out of range (its holds count), and the counterfactual is not run at all.
    """
    from flexarm_launch.campaign import collision_alone_peak, evaluate_run
    from flexarm_launch.campaign_spec import RunSpec
    from flexarm_launch.scenario import load

    sc = load(SCENARIOS / "obstacle_link2.yaml", ["duration=2.0"]).data
    spec = RunSpec(0, "obstacle", 7, 2, 0.2, 1.4, None, sc)
    r = evaluate_run(spec, ["strain_nis"], 0.02)  # the scenario's reaction acts on strain_nis
    assert r.get("error") is None, r.get("error")
    assert r["contact"] and r["detectors"]["strain_nis"]["detected"]
    assert max(r["deflection_peak"]) <= 0.05
    assert not r["hit_out_of_range"] and not r["reaction_out_of_range"]
    assert r["collision_alone_deflection_peak"] is None
    assert max(collision_alone_peak(spec, 0.001)) > 0.05

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm campaign --calibrate`` (issue #11, step 4).

Declustering, the tail fit, the calibration file the nodes read, and a small calibrated campaign
with obstacle runs end to end.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from flexarm_estimator.core.detectors import LatchedThreshold
from flexarm_launch.campaign_calibrate import cluster_peaks, fit_tail, load_calibration
from flexarm_launch.node_params import node_parameters, resolve_scenario
from flexarm_launch.scenario import ScenarioError, load
from scipy.stats import chi2

ROOT = Path(__file__).resolve().parents[1]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cluster_peaks_count_the_latched_detector_events(seed):
    rng = np.random.default_rng(seed)
    stat = rng.chisquare(4, 20_000)
    stat[rng.integers(0, len(stat), 5)] = np.nan  # NaN counts as above, as in the detector
    for level in (9.0, 14.0, 20.0):
        det = LatchedThreshold(level, 50)
        events = sum(det(s).event for s in stat)
        peaks = cluster_peaks(stat, level, 50)
        assert len(peaks) == events
        assert all(p > level for p in peaks)


@pytest.mark.parametrize("seed", [7, 8, 9])
def test_tail_fit_extrapolates_a_known_rate(seed):
    # iid chi-square(4) samples at 1 kHz: the level with r events per hour is ~ chi2.isf(r / 3.6e6, 4)
    # for rare events; 0.2 h of data, extrapolated to 1 and 0.1 per hour (5x and 50x beyond the data)
    rng = np.random.default_rng(seed)
    runs = [rng.chisquare(4, 3000) for _ in range(240)]
    hours = 240 * 3.0 / 3600
    fit = fit_tail(runs, hours, (100.0, 1.0, 0.1), rearm=200)
    assert fit["method"].startswith("exponential tail")
    for rate in (1.0, 0.1):
        exact = chi2.isf(rate / 3.6e6, 4)
        # the upper 90 % bound of the tail: at or a little above the exact level
        assert exact * 0.97 <= fit["levels"][str(rate)] <= exact * 1.15, (rate, fit)
    # 100 per hour is within the data (20 events): the empirical level
    assert fit["levels"]["100.0"] == pytest.approx(chi2.isf(100 / 3.6e6, 4), rel=0.15)
    assert fit["levels"]["0.1"] > fit["levels"]["1.0"] > fit["levels"]["100.0"]


def _calibration_file(tmp_path: Path) -> Path:
    p = tmp_path / "calibration.yaml"
    p.write_text(
        yaml.safe_dump({"/**/ukf": {"ros__parameters": {"nis_threshold": 55.5, "strain_model_error": 4e-8}}})
    )
    return p


def test_parameter_files_reach_the_nodes_and_parameters_win(tmp_path):
    cal = _calibration_file(tmp_path)
    sc = load(resolve_scenario("nis_collision"), [f"parameter_files=[{cal}]"])
    params = node_parameters(sc, autostart=True, min_subscribers=1)
    assert params["ukf"]["nis_threshold"] == 55.5 and params["ukf"]["strain_model_error"] == 4e-8
    sc = load(
        resolve_scenario("nis_collision"), [f"parameter_files=[{cal}]", "parameters.ukf.nis_threshold=60.0"]
    )
    assert node_parameters(sc, autostart=True, min_subscribers=1)["ukf"]["nis_threshold"] == 60.0
    assert load_calibration(cal) == {"nis_threshold": 55.5, "strain_model_error": 4e-8}


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"/**/recorder": {"ros__parameters": {"x": 1}}}, "section '/**/recorder'"),
        ({"/**/ukf": {"nis_threshold": 3}}, "ros__parameters"),
    ],
)
def test_bad_parameter_files_name_the_key(tmp_path, body, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(body))
    with pytest.raises(ScenarioError, match=r"parameter_files\[0\]") as exc:
        load(resolve_scenario("nis_collision"), [f"parameter_files=[{bad}]"])
    assert message in str(exc.value)
    with pytest.raises(ScenarioError, match=r"parameter_files\[0\]: no such parameter file"):
        load(resolve_scenario("nis_collision"), [f"parameter_files=[{tmp_path / 'missing.yaml'}]"])


SMALL = """
name: small-calibrated
base: nis_collision
duration: 1.3
runs: 3
collision_free_runs: 1
seed: 5
truth: {modes: 4, perturb: {youngs_modulus: 0.03}}
hits: {links: [1, 2], position: [0.3, 1.0], time: [0.5, 0.7], impulse: [0.05, 0.1]}
obstacles: {runs: 2, links: [2], position: [0.5, 1.0], time: [0.6, 1.0]}
calibration: {runs: 10, passes: 1, false_alarms_per_hour: 10.0}
parameters: {ukf: {strain_model_error_after_event: 1.0e-6}}
"""


@pytest.mark.slow
def test_calibrated_campaign_with_obstacles_end_to_end(tmp_path):
    camp = tmp_path / "small.yaml"
    camp.write_text(SMALL)
    out = tmp_path / "out"
    res = subprocess.run(
        [
            sys.executable,
            str(FLEXARM),
            "campaign",
            str(camp),
            "--out",
            str(out),
            "--workers",
            "2",
            "--calibrate",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
    )
    assert res.returncode == 0, res.stdout + res.stderr
    cal = json.loads((out / "calibration.json").read_text())
    values = load_calibration(out / "calibration.yaml")  # a ROS 2 parameter file of the ukf node
    assert set(values) == {
        "nis_threshold",
        "paper_threshold",
        "strain_nis_threshold",
        "momentum_threshold",
        "strain_model_error",
    }
    assert values == pytest.approx(cal["parameters"])
    assert cal["runs"] == 10 and len(set(cal["seeds"])) == 10
    results = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert not set(cal["seeds"]) & {r["seed"] for r in results}  # calibration seeds of their own
    assert sorted(r["run_id"] for r in results) == list(range(6))
    for r in results:  # every run ran with the calibrated thresholds
        assert r["detectors"]["nis"]["threshold"] == pytest.approx(values["nis_threshold"])
        assert r["detectors"]["paper"]["threshold"] == pytest.approx(values["paper_threshold"])
    summary = json.loads((out / "summary.json").read_text())
    obs = [r for r in results if r["kind"] == "obstacle"]
    assert len(obs) == 2 and all(r["link"] == 2 for r in obs)
    for d, s in summary.items():
        assert s["calibrated"] is True
        assert [row["false_alarms_per_hour"] for row in s["price"]] == sorted(
            (row["false_alarms_per_hour"] for row in s["price"]), reverse=True
        )
        o = s["obstacles"]
        touched = [r for r in obs if r.get("contact")]
        assert o["runs"] == 2 and o["runs_with_contact"] == len(touched)
        if touched:
            assert o["detection_rate"] == pytest.approx(
                np.mean([r["detectors"][d]["detected"] for r in touched])
            )
        hits = [r for r in results if r["kind"] == "hit"]
        by_link = s["detection_by_impulse"]
        assert sum(sum(b["hits"]) for b in by_link.values()) == len(hits)
    # the contact is real: the post is met close to when it was placed for (a mm or two of bending)
    for r in obs:
        assert r["contact"] and abs(r["contact_time_s"] - r["time_s"]) <= 0.02, r
    report = (out / "report.md").read_text()
    assert "## Calibration" in report and "## Obstacle runs" in report and "## Range of the model" in report
    # --resume reuses the calibration instead of redoing it
    again = subprocess.run(
        [sys.executable, str(FLEXARM), "campaign", str(camp), "--out", str(out), "--resume"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert again.returncode == 0, again.stderr
    assert "calibration thresholds" not in again.stderr, again.stderr
    assert json.loads((out / "calibration.json").read_text()) == cal

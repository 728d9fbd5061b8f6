# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The campaign report's comparison against the momentum observer (issue #25), on synthetic results."""

from __future__ import annotations

import numpy as np
import pytest


def _hits(link: int, impulses: np.ndarray, detected: np.ndarray) -> list[dict]:
    return [
        {"link": link, "impulse_Ns": float(j), "position_m": 0.2, "detected": bool(d)}
        for j, d in zip(impulses, detected, strict=True)
    ]


def test_ratio_is_exact_where_both_detect_and_a_bound_where_the_observer_sees_nothing():
    from flexarm_launch.campaign_report import against_momentum, detection_by_impulse

    imp = np.linspace(0.02, 0.6, 80)  # 8 bins of 10 hits, edges 0.02 + k * 0.0725
    hits = _hits(1, imp, np.ones(80))
    mine = detection_by_impulse(hits, [True] * 80)  # every bin: smallest = the lowest edge
    edges = np.linspace(imp.min(), imp.max() + 1e-12, 9)
    first = next(b for b in range(8) if edges[b] >= 0.3)  # the lowest bin wholly above 0.3 N s
    mom = detection_by_impulse(hits, list(imp >= edges[first]))  # the observer sees from its edge on
    assert mom["1"]["smallest_detectable_impulse_Ns"] == pytest.approx(edges[first])
    r = against_momentum(mine, mom)["1"]
    assert r["bound"] == "="
    assert r["smallest_Ns"] == pytest.approx(0.02)
    assert r["ratio"] == pytest.approx(0.02 / edges[first])

    none = detection_by_impulse(hits, [False] * 80)
    r = against_momentum(mine, none)["1"]
    assert r["bound"] == "<" and r["momentum_smallest_Ns"] is None
    assert r["ratio"] == pytest.approx(0.02 / 0.6)  # below mine / the largest hit drawn
    r = against_momentum(none, mom)["1"]
    assert r["bound"] == ">" and r["ratio"] == pytest.approx(0.6 / edges[first])
    r = against_momentum(none, none)["1"]
    assert r["ratio"] is None and r["bound"] is None


def test_summary_gives_every_other_detector_its_ratio_per_link():
    from flexarm_launch.campaign_report import summarize_campaign

    rng = np.random.default_rng(5)
    results = []
    for i in range(48):
        link = 1 + i % 2
        j = float(rng.uniform(0.01, 0.3))
        dets = {}
        for d, seen in (("strain_nis", j > 0.02), ("momentum", j > 0.2)):
            dets[d] = {
                "false_alarms": 0,
                "detected": seen,
                "delay_ms": 2.0 if seen else None,
                "pre_max": 1.0,
                "post_max": 50.0 if seen else 2.0,
                "threshold": 10.0,
            }
        results.append(
            {
                "id": i,
                "kind": "hit",
                "link": link,
                "impulse_Ns": j,
                "position_m": 0.1 + 0.01 * i,
                "collision_free_time_s": 1.0,
                "selected_detector": "strain_nis",
                "detectors": dets,
            }
        )
    s = summarize_campaign(results, ["strain_nis", "momentum"])
    assert "against_momentum" not in s["momentum"]
    am = s["strain_nis"]["against_momentum"]
    assert set(am) == {"1", "2"}
    for link, v in am.items():
        a = s["strain_nis"]["smallest_detectable_impulse_Ns"][link]
        b = s["momentum"]["smallest_detectable_impulse_Ns"][link]
        assert v["smallest_Ns"] == a and v["momentum_smallest_Ns"] == b
        assert a is not None and b is not None  # both see the top of the drawn range
        assert v["bound"] == "=" and v["ratio"] == pytest.approx(a / b) and v["ratio"] < 0.5


def test_every_shipped_campaign_validates_and_expands():
    """The shipped campaign files load (every sampled run is a valid scenario) with their counts."""
    from flexarm_launch.campaign_spec import CAMPAIGN_DIR, expand, load_campaign

    files = sorted(CAMPAIGN_DIR.glob("*.yaml"))
    assert {p.stem for p in files} >= {"paper", "mismatch", "momentum"}
    for p in files:
        c = load_campaign(p)
        runs = expand(c)
        kinds = [r.kind for r in runs]
        assert kinds.count("hit") == c["runs"], p.name
        assert kinds.count("free") == c["collision_free_runs"], p.name

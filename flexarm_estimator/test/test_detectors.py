# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Detectors of section 4 (eqs. 34-36) and the NIS test: thresholds, latching, re-arming."""

from __future__ import annotations

import math

import numpy as np
import pytest
from flexarm_estimator.core.detectors import (
    CollisionMonitor,
    DetectorError,
    LatchedThreshold,
    nis_threshold,
)
from scipy.stats import chi2


def test_nis_threshold_is_the_chi2_quantile_of_one_false_alarm_per_hour():
    thr = nis_threshold(1.0 / 3.6e6, 4)
    assert thr == pytest.approx(36.09, abs=0.01)
    # the tail probability above it is the requested one
    assert chi2.sf(thr, 4) == pytest.approx(1.0 / 3.6e6, rel=1e-9)
    assert nis_threshold(1e-3, 4) == pytest.approx(18.47, abs=0.01)


@pytest.mark.parametrize("p", [0.0, 1.0, -0.1, math.nan])
def test_bad_false_alarm_probability_names_the_key(p):
    with pytest.raises(DetectorError, match="nis_false_alarm_probability"):
        nis_threshold(p)


def test_latch_fires_once_per_excursion_and_rearms_after_quiet_time():
    det = LatchedThreshold(threshold=1.0, rearm_samples=3)
    stats = [0.5, 2.0, 3.0, 0.1, 2.0, 0.1, 0.1, 0.1, 5.0, 0.2]
    out = [det(s) for s in stats]
    assert [d.above for d in out] == [s > 1.0 for s in stats]
    # event at index 1; the excursion at 4 is inside the quiet time (reset of the count);
    # after three quiet samples (5, 6, 7) it re-arms and fires at 8
    assert [i for i, d in enumerate(out) if d.event] == [1, 8]
    assert det.events == 2


def test_nan_statistic_counts_as_above_threshold():
    det = LatchedThreshold(threshold=1.0, rearm_samples=1)
    d = det(math.nan)
    assert d.above and d.event


def test_monitor_computes_both_and_selects_one():
    mon = CollisionMonitor(method="paper", paper_threshold=1e-7, rearm_time=0.01, dt=1e-3)
    assert mon.nis.rearm_samples == 10
    out = mon(r=2e-7, nis=1.0)
    assert out.paper.event and not out.nis.event
    assert out.event and out.selected is out.paper
    assert mon.threshold == 1e-7
    mon2 = CollisionMonitor(method="nis")
    out2 = mon2(r=2e-7, nis=1.0)
    assert not out2.event and out2.paper.event  # the paper detector still runs, but does not raise
    assert mon2.threshold == pytest.approx(36.09, abs=0.01)


def test_monitor_reset_rearms():
    mon = CollisionMonitor(method="nis", rearm_time=10.0)
    assert mon(0.0, 100.0).event
    assert not mon(0.0, 0.0).event and not mon(0.0, 100.0).event
    mon.reset()
    assert mon(0.0, 100.0).event


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"method": "glr"}, "detector"),
        ({"paper_threshold": -1.0}, "paper_threshold"),
        ({"rearm_time": 0.0}, "rearm_time"),
        ({"nis_false_alarm_probability": 2.0}, "nis_false_alarm_probability"),
    ],
)
def test_monitor_rejects_bad_parameters(kwargs, key):
    with pytest.raises(DetectorError, match=key):
        CollisionMonitor(**kwargs)


def test_nis_false_alarm_rate_matches_target_on_chi2_samples():
    """On genuine χ²₄ draws the latch-free exceedance rate equals p (binomial 5σ band)."""
    rng = np.random.default_rng(3)
    p = 1e-3
    mon = CollisionMonitor(method="nis", nis_false_alarm_probability=p, rearm_time=1e-3, dt=1e-3)
    draws = rng.chisquare(4, size=200_000)
    above = sum(mon(0.0, float(s)).nis.above for s in draws)
    n = draws.size
    assert abs(above - n * p) <= 5 * math.sqrt(n * p * (1 - p))

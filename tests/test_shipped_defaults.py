# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The shipped NIS defaults hold on arms that are not the filter's model (issue #25).

``nis_collision`` as shipped (its thresholds and strain model error from
``config/calibration/mismatch.yaml``), uncalibrated, offline (``flexarm run``'s cores):

* no false alarm in 20 collision-free runs of arms drawn like the ``mismatch`` campaign's (seeds
  that are not its calibration's) nor in 20 of a truth that no file names (N = 5; E, tip mass 1,
  hub inertia 2 and the tip inertias drawn in ranges of their own);
* hits on link 1 right at and on its tip unit (0.29-0.34 m, the former blind zone), at random
  times and signs, detected by the detector the reaction acts on within 20 ms.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "ros2_ws" / "tools"))

from flexarm_estimator.core.detectors import LatchedThreshold  # noqa: E402
from flexarm_launch.runner import run_scenario  # noqa: E402
from flexarm_launch.scenario import load  # noqa: E402

pytestmark = pytest.mark.slow

SCENARIO = ROOT / "ros2_ws" / "config" / "scenarios" / "nis_collision.yaml"
MISMATCH = yaml.safe_load((ROOT / "ros2_ws" / "config" / "campaigns" / "mismatch.yaml").read_text())["truth"]
UNNAMED = {
    "modes": 5,
    "perturb": {
        "youngs_modulus": 0.12,
        "tip_mass1": 0.12,
        "hub_inertia2": 0.08,
        "tip_inertia1": 0.1,
        "tip_inertia2": 0.1,
    },
}
DETECTORS = ("strain_nis", "nis", "paper")


def _truth(t: dict) -> str:
    return "truth=" + yaml.safe_dump(t, default_flow_style=True).strip()


def _events(run, d: str) -> list[int]:
    stat = {"strain_nis": run.strain_nis, "nis": run.nis, "paper": run.r}[d]
    det = LatchedThreshold(run.thresholds[d], 200)
    return [k for k, s in enumerate(stat) if det(s).event]


@pytest.mark.parametrize("family, truth", [("mismatch", MISMATCH), ("unnamed", UNNAMED)])
def test_no_false_alarm_in_20_collision_free_runs(family, truth):
    alarms = {}
    for seed in range(7001, 7021):
        sc = load(SCENARIO, ["collision=null", f"seed={seed}", _truth(truth)])
        assert sc["detector"]["method"] == "strain_nis"
        run = run_scenario(sc)
        assert run.stopped_by_range_check is None
        for d in DETECTORS:
            if _events(run, d):
                alarms.setdefault(d, []).append((seed, _events(run, d)[0]))
        assert not run.events, (seed, run.events)  # the graph itself raised no event
    assert not alarms, f"{family}: false alarms (seed, sample) {alarms}"


def test_hits_at_link_1s_tip_unit_are_detected():
    rng = np.random.default_rng(25)
    for seed in range(5):
        x = float(rng.uniform(0.29, 0.34))
        t = float(np.round(rng.uniform(0.5, 1.9), 3))
        s0 = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.04, 0.05))
        col = f"collision={{link: 1, position: {x}, time: {t}, impulse: {s0}}}"
        run = run_scenario(load(SCENARIO, [col, f"seed={300 + seed}", _truth(UNNAMED)]))
        k_c = round(t / 1e-3)
        assert run.events, (x, t, s0)
        first = run.events[0]
        assert first["method"] == "strain_nis" and k_c < first["k"] <= k_c + 20, (x, t, s0, first["k"] - k_c)

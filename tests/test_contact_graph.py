# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Graph tests of issue #10: obstacle contacts, reactions, the model's range check (from the bag).

Each run is ``flexarm launch`` as a user types it, recorded; every figure is read back from
the bag with ``rosbags`` and taken against the plant's ground truth (true tool position at the
first contact sample, ``ArmState.contact_force`` > 0), never against the controller's belief.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_graph import SCEN, _domain, launch, read_bag, stamp_s

pytestmark = [pytest.mark.ros, pytest.mark.slow]

# detection within 10 ms of the first contact sample: the shipped thresholds are calibrated for arms
# that are not the filter's model (config/calibration/mismatch.yaml), conservative on its own; the
# contacts here come 4 ms (link 2) and 7 ms (link 1) after the first contact sample (5 ms before the
# calibration, at the chi-square threshold)
DETECT_WITHIN_S = 10e-3
HOLD_MM = 5.0  # suspend: tool within 5 mm of the true tool position at first contact from t_d + 0.5 s
RELEASE_S = 0.1  # retract: contact force back to 0 within 100 ms of the detection, and stays 0


def _run(tmp_path_factory, scenario: str, *sets: str):
    bag = tmp_path_factory.mktemp(scenario) / "bag"
    args = [str(SCEN / f"{scenario}.yaml"), "--record", str(bag)]
    for s in sets:
        args += ["--set", s]
    res = launch(args, next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    return bag, res, read_bag(bag)


def _truth(msgs):
    gt = [m for _, m in msgs["/flexarm/ground_truth"]]
    t = np.array([stamp_s(m) for m in gt])
    tip = np.array([[m.tip.x, m.tip.y] for m in gt])
    force = np.array([m.contact_force for m in gt])
    ratio = np.array([list(m.deflection_ratio) for m in gt])
    return t, tip, force, ratio


@pytest.fixture(scope="module", params=["obstacle_link1", "obstacle_link2"])
def suspend_run(request, tmp_path_factory):
    return request.param, *_run(tmp_path_factory, request.param)


def test_contact_detected_within_10_ms_and_held_where_it_hit(suspend_run):
    name, bag, res, msgs = suspend_run
    t, tip, force, ratio = _truth(msgs)
    assert len(t) == 3001, name
    hit = np.flatnonzero(force > 0.0)
    assert len(hit), f"{name}: the arm never touched the post"
    k0 = int(hit[0])
    t0 = t[k0]
    events = msgs.get("/flexarm/collision", [])
    assert events, f"{name}: contact at t = {t0:.3f} s not detected"
    t_d = stamp_s(events[0][1])
    assert t0 <= t_d <= t0 + DETECT_WITHIN_S + 1e-9, (name, t0, t_d)  # and no event before the contact
    status = [m for _, m in msgs["/flexarm/controller_status"]]
    assert all(m.mode == "SUSPENDED" for m in status if stamp_s(m) >= t_d + 1e-3), name
    after = t >= t_d + 0.5
    err = np.linalg.norm(tip[after] - tip[k0], axis=1)
    assert err.max() <= HOLD_MM * 1e-3, (name, err.max())
    # a physical contact: the beams stay in the small-deflection range
    assert ratio.max() < 0.05, (name, ratio.max(axis=0))
    summary = json.loads((bag / "summary.json").read_text())
    assert summary["impact"]["kind"] == "contact"
    assert summary["hold"]["reference_point"] == "ground_truth_impact"
    assert summary["hold"]["max_error_m"] == pytest.approx(err.max(), abs=1e-9)
    assert "hold error vs ground-truth impact point" in res.stdout
    assert summary["range"]["warnings"] == [], summary["range"]


@pytest.mark.parametrize("name", ["obstacle_link1", "obstacle_link2"])
def test_retract_releases_the_contact(tmp_path_factory, name):
    _, res, msgs = _run(tmp_path_factory, name, "reaction=retract")
    t, tip, force, _ = _truth(msgs)
    t_d = stamp_s(msgs["/flexarm/collision"][0][1])
    late = t >= t_d + RELEASE_S
    assert force[late].max() == 0.0, (name, t[late][force[late] > 0][:3])
    status = [m for _, m in msgs["/flexarm/controller_status"]]
    assert {m.reaction for m in status} == {"retract"}
    assert all(m.mode != "STOPPED" for m in status)
    # backed off, and stays near the retract point: no excursion beyond the envelope
    k0 = int(np.flatnonzero(force > 0)[0])
    assert np.linalg.norm(tip[t >= t_d] - tip[k0], axis=1).max() < 0.15


def test_impulse_out_of_range_stops_the_run_with_its_message(tmp_path):
    """A 3 N s hit on link 2 bends it far past 30 %: the plant stops, the bag closes, exit 6."""
    bag = tmp_path / "bag"
    res = launch(
        [
            str(SCEN / "nis_collision.yaml"),
            "--set",
            "collision.link=2",
            "--set",
            "collision.impulse=3.0",
            "--record",
            str(bag),
        ],
        next(_domain),
    )
    assert res.returncode == 6, res.stdout + res.stderr
    assert "range check" in res.stderr and "out of range: beam 2 deflection" in res.stderr, res.stderr
    msgs = read_bag(bag)  # metadata.yaml written: the rosbag2 reader opens it
    t, tip, _, ratio = _truth(msgs)
    assert 1.0 < t[-1] < 1.2, t[-1]  # stopped soon after the hit at 1 s
    assert ratio[-1, 1] > 0.30
    assert np.linalg.norm(tip, axis=1).max() < 0.63 * 1.05  # never thrown out of the reach L1 + L2
    summary = json.loads((bag / "summary.json").read_text())
    assert "out of range" in summary["stopped_by_range_check"]


@pytest.mark.parametrize("name", ["obstacle_link1", "obstacle_link2"])
def test_contact_detected_with_a_plant_richer_than_the_filter(tmp_path, name):
    """Truth richer than the filter: plant N = 6, E +5 %, tip masses -10 % / +10 %.

    Filter and controller keep the nominal N = 2 model. The contact is still detected within
    10 ms of its first sample (measured: 7 ms on link 1, 2 ms on link 2; nominal 4 / 2 ms), no
    event comes before it, and the tool never leaves the safety envelope or the arm's reach.
    """
    import yaml

    doc = yaml.safe_load((SCEN / f"{name}.yaml").read_text())
    doc["parameters"]["plant"] = {
        "modes": 6,
        "arm.youngs_modulus": 1.1e11 * 1.05,
        "arm.tip_mass1": 0.3 * 0.9,
        "arm.tip_mass2": 0.02 * 1.1,
    }
    scen = tmp_path / f"{name}_truth6.yaml"
    scen.write_text(yaml.safe_dump(doc))
    bag = tmp_path / "bag"
    res = launch([str(scen), "--record", str(bag)], next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    msgs = read_bag(bag)
    t, tip, force, _ = _truth(msgs)
    assert len(msgs["/flexarm/ground_truth"][0][1].state) == 4 * 6 + 4  # the plant ran N = 6
    assert len(msgs["/flexarm/state_estimate"][0][1].state) == 4 * 2 + 4  # the filter N = 2
    k0 = int(np.flatnonzero(force > 0)[0])
    t_d = stamp_s(msgs["/flexarm/collision"][0][1])
    assert t[k0] <= t_d <= t[k0] + 0.010 + 1e-9, (name, t[k0], t_d)
    after = t >= t_d
    assert np.linalg.norm(tip[after] - tip[k0], axis=1).max() < 0.15, name
    assert np.linalg.norm(tip, axis=1).max() < 0.63

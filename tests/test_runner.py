# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm run``: the graph without middleware gives what the launched graph gives (issue #11, step 1).

The offline runner builds the plant, the estimator and the controller exactly as the three
nodes do (same scenario, same node parameters) and calls them in the lockstep order. Compared
with a recorded ``flexarm launch`` of the same scenario and seed: the same detection sample and
the same true tool path, commands and estimates to 1e-9.
"""

from __future__ import annotations

import numpy as np
import pytest
from flexarm_launch.node_params import resolve_scenario
from flexarm_launch.runner import run_scenario
from flexarm_launch.scenario import load
from test_graph import SCEN, _domain, launch, read_bag, stamp_s


def _series(msgs, topic, fn):
    return {round(stamp_s(m) * 1000): fn(m) for _, m in msgs[topic]}


@pytest.mark.ros
@pytest.mark.slow
def test_runner_equals_the_launched_graph(tmp_path):
    """obstacle_link2: contact, NIS event, covariance re-opening, suspend — every path of the loop."""
    bag = tmp_path / "bag"
    res = launch([str(SCEN / "obstacle_link2.yaml"), "--record", str(bag)], next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    msgs = read_bag(bag)
    off = run_scenario(load(resolve_scenario("obstacle_link2")))
    k_graph = round(stamp_s(msgs["/flexarm/collision"][0][1]) * 1000)
    # the shipped (calibrated) strain NIS sees the contact within a few ms of its first sample
    assert off.detection_sample == k_graph and 1401 <= k_graph <= 1405, (off.detection_sample, k_graph)
    tips = _series(msgs, "/flexarm/ground_truth", lambda m: (m.tip.x, m.tip.y))
    cmds = _series(msgs, "/flexarm/torque_command", lambda m: tuple(m.torque))
    est = _series(msgs, "/flexarm/state_estimate", lambda m: tuple(m.state))
    ks = sorted(tips)
    assert ks == list(range(len(off.t_ns))) == list(range(3001))
    np.testing.assert_allclose(np.array([tips[k] for k in ks]), off.tip, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array([cmds[k] for k in ks]), off.torque, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array([est[k] for k in ks]), off.estimate, rtol=0, atol=1e-9)
    force = _series(msgs, "/flexarm/ground_truth", lambda m: m.contact_force)
    np.testing.assert_allclose(np.array([force[k] for k in ks]), off.contact_force, rtol=0, atol=1e-9)


@pytest.mark.ros
@pytest.mark.slow
def test_suspend_at_in_the_graph_equals_offline(tmp_path):
    """The scenario key suspend_at: the same commanded suspend, at the same sample, in both."""
    sets = ["--set", "collision=null", "--set", "suspend_at=0.95", "--set", "duration=1.8"]
    bag = tmp_path / "bag"
    res = launch([str(SCEN / "nis_collision.yaml"), *sets, "--record", str(bag)], next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    msgs = read_bag(bag)
    off = run_scenario(load(resolve_scenario("nis_collision"), [s for s in sets if s != "--set"]))
    modes = _series(msgs, "/flexarm/controller_status", lambda m: m.mode)
    ks = sorted(modes)
    assert [modes[k] for k in ks] == off.mode
    assert ks[off.mode.index("SUSPENDED")] == 950
    tips = _series(msgs, "/flexarm/ground_truth", lambda m: (m.tip.x, m.tip.y))
    np.testing.assert_allclose(np.array([tips[k] for k in ks]), off.tip, rtol=0, atol=1e-9)
    assert off.deflection[950:].max() <= 0.05  # the stop within the budget


def test_suspend_at_offline_summary_has_the_stop():
    """Flexarm run's summary of a commanded suspend: where and how far the stop went, in range."""
    from flexarm_launch.report_lines import summary_lines
    from flexarm_tools.summary import summarize

    off = run_scenario(load(resolve_scenario("nis_collision"), ["collision=null", "suspend_at=1.2"]))
    s = summarize(off.run_data())
    stop = s["stop"]
    assert stop["start_time_s"] == pytest.approx(1.2) and stop["mode"] == "SUSPENDED"
    assert 0.005 < stop["distance_m"] < 0.1 and stop["settle_time_s"] < 0.8
    assert max(stop["deflection_ratio_peak"]) <= 0.05 and not stop["left_range"]
    # the tracking figures end where the commanded suspend begins (no collision event here)
    assert s["collision_events"] == 0 and s["tracking"]["end_time_s"] == pytest.approx(1.199)
    assert s["tracking"]["max_m"] < 0.005
    line = next(x for x in summary_lines(s) if x.startswith("stop (SUSPENDED) from t = 1.200 s"))
    assert f"{1e3 * stop['distance_m']:.1f} mm on" in line


def test_runner_stops_at_the_range_check_like_the_plant():
    """hard_collision: 1 N s bends beam 1 past 30 %: the run ends there with the plant's message."""
    off = run_scenario(load(resolve_scenario("hard_collision")))
    assert off.stopped_by_range_check and "beam 1 deflection" in off.stopped_by_range_check
    assert 1000 < len(off.t_ns) - 1 < 1100  # stopped a few samples after the hit at 1 s
    assert off.deflection[-1, 0] > 0.30 >= off.deflection[-2, 0]
    assert off.detection_sample == 1001


def test_runner_summary_is_the_bag_summary_shape():
    """The run converts to RunData: summarize() reports it as it reports a bag."""
    from flexarm_tools.summary import summarize

    off = run_scenario(load(resolve_scenario("nis_collision"), ["duration=1.6"]))
    s = summarize(off.run_data())
    assert s["impact"]["kind"] == "impulse" and s["impact"]["time_s"] == pytest.approx(1.0)
    assert s["detection_delay_s"] == pytest.approx(1e-3)
    assert s["hold"]["reference_point"] == "ground_truth_impact"
    assert s["hold"]["max_error_m"] < 5e-3


def test_runner_refuses_realtime():
    with pytest.raises(ValueError, match="mode"):
        run_scenario(load(resolve_scenario("nis_collision"), ["mode=realtime"]))

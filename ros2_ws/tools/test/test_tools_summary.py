# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""summary.json figures of merit from hand-built runs with known answers (pure: no ROS graph).

Impact (impulse or contact), contact, hold errors against the ground-truth impact point
and the controller's hold point, excursion and reach, the model's range warnings, the
controller's modes, old bags without the new message fields, and the launcher's range
stop decision and printed lines.
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from flexarm_launch import launch
from flexarm_tools import plot, rundata, summary

MS = 1_000_000  # ns
#: Arm of the tests: reach L1 + L2 = 0.34 + 0.29 = 0.63 m, yield 0.4 GPa (the defaults of arm_params.yaml).
ARM = SimpleNamespace(rigid_length1=0.34, rigid_length2=0.29, yield_stress=4.0e8)


def _run(n: int = 100, **kw: Any) -> rundata.RunData:
    """A run of n samples (1 ms): tool at (0.3, 0.2) m, nothing happening unless kw says so."""
    tip = np.tile([0.3, 0.2], (n, 1))
    base = dict(
        start_ns=0,
        end_ns=(n - 1) * MS,
        gt_t=np.arange(n, dtype=np.int64) * MS,
        gt_tip=tip,
        gt_collision=np.zeros(n, dtype=bool),
        gt_torque=np.zeros((n, 2)),
        gt_deflection=np.full((n, 2), 1e-3),
        gt_stress=np.full((n, 2), 1e6),
        gt_contact=np.zeros(n),
    )
    base.update(kw)
    return rundata.RunData(**base)


def _event(k: int) -> rundata.CollisionEventData:
    return rundata.CollisionEventData(k * MS, "paper", 1e-5, 1e-7, 1)


def _status(n: int, modes: list[str], hold: np.ndarray | None = None, **kw: Any) -> dict[str, Any]:
    h = np.full((n, 2), math.nan) if hold is None else hold
    return dict(status_t=np.arange(n, dtype=np.int64) * MS, status_mode=modes, status_hold=h, **kw)


# ------------------------------------------------------------------------- impact and contact


def test_impact_from_collision_applied() -> None:
    run = _run()
    run.gt_collision[40] = True
    run.gt_tip[40] = [0.31, 0.21]
    run.events = [_event(43)]
    s = summary.summarize(run, params=ARM)
    assert s["impact"] == {"time_s": 0.04, "kind": "impulse", "tip_m": [0.31, 0.21], "contact_force_N": 0.0}
    assert s["ground_truth_collision_time_s"] == pytest.approx(0.04)
    assert s["detection_delay_s"] == pytest.approx(0.003)
    assert s["contact"] is None


def test_impact_from_contact_force() -> None:
    """Contact alone (collision_applied never set) is an impact; its figures and whether it ended."""
    run = _run()
    run.gt_contact[30:60] = np.linspace(1.0, 4.0, 30)
    run.gt_tip[30] = [0.305, 0.2]
    run.events = [_event(35)]
    s = summary.summarize(run, params=ARM)
    assert s["impact"]["kind"] == "contact" and s["impact"]["time_s"] == pytest.approx(0.03)
    assert s["impact"]["tip_m"] == [0.305, 0.2] and s["impact"]["contact_force_N"] == pytest.approx(1.0)
    assert s["ground_truth_collision_time_s"] is None  # the flag alone saw nothing
    assert s["detection_delay_s"] == pytest.approx(0.005)
    c = s["contact"]
    assert c["first_time_s"] == pytest.approx(0.03) and c["last_time_s"] == pytest.approx(0.059)
    assert c["samples"] == 30 and c["max_force_N"] == pytest.approx(4.0) and c["ended"] is True

    run.gt_contact[60:] = 2.0  # still pressing at the last sample
    c = summary.summarize(run, params=ARM)["contact"]
    assert c["ended"] is False and c["samples"] == 70 and c["last_time_s"] == pytest.approx(0.099)


def test_impulse_before_contact_is_an_impulse_and_unsorted_stamps() -> None:
    run = _run()
    run.gt_collision[20] = True
    run.gt_contact[50:55] = 3.0
    order = np.arange(100)[::-1]  # stamps in reverse: the summary sorts them
    for name in ("gt_t", "gt_tip", "gt_collision", "gt_contact", "gt_deflection", "gt_stress", "gt_torque"):
        setattr(run, name, getattr(run, name)[order])
    s = summary.summarize(run, params=ARM)
    assert s["impact"]["kind"] == "impulse" and s["impact"]["time_s"] == pytest.approx(0.02)
    assert s["contact"]["first_time_s"] == pytest.approx(0.05) and s["contact"]["samples"] == 5


# ------------------------------------------------------------------------- hold and excursion


def _hold_run() -> tuple[rundata.RunData, np.ndarray, np.ndarray]:
    """Impact at k = 40 at P; detection at k = 43; hold point P + (3, -4) mm; tool wanders after."""
    n = 1000
    run = _run(n)
    p = np.array([0.3, 0.2])
    run.gt_collision[40] = True
    t = np.arange(n) * 1e-3
    run.gt_tip[40:] = p + np.stack([0.002 * np.cos(30 * t[40:]), 0.001 * np.sin(30 * t[40:])], axis=1)
    run.gt_tip[40] = p
    hp = p + [0.003, -0.004]
    modes = ["TRACKING"] * 43 + ["SUSPENDED"] * (n - 43)
    hold = np.full((n, 2), math.nan)
    hold[43:] = hp
    for k, v in _status(n, modes, hold).items():
        setattr(run, k, v)
    run.events = [_event(43)]
    return run, p, hp


def test_hold_errors_against_both_references() -> None:
    run, p, hp = _hold_run()
    s = summary.summarize(run, params=ARM)
    h = s["hold"]
    after = run.gt_t >= (43 + 500) * MS
    d_true = np.linalg.norm(run.gt_tip[after] - p, axis=1)
    d_hp = np.linalg.norm(run.gt_tip[after] - hp, axis=1)
    assert h["from_time_s"] == pytest.approx(0.543) and h["samples"] == int(after.sum()) == 457
    assert h["reference_point"] == "ground_truth_impact" and h["reference_position_m"] == pytest.approx(p)
    assert h["hold_position_m"] == pytest.approx(hp)
    assert h["max_error_m"] == pytest.approx(d_true.max()) and h["final_error_m"] == pytest.approx(d_true[-1])
    assert h["hold_point_max_error_m"] == pytest.approx(d_hp.max())
    assert h["hold_point_final_error_m"] == pytest.approx(d_hp[-1])
    assert h["hold_point_offset_m"] == pytest.approx(0.005)
    assert h["max_error_m"] < 0.0025 < h["hold_point_max_error_m"]  # the offset hold point looks worse
    json.dumps(s, allow_nan=False)


def test_hold_without_ground_truth_uses_the_hold_point() -> None:
    run, p, hp = _hold_run()
    run.est_t, run.est_tip = run.gt_t.copy(), run.gt_tip + 1e-4
    run.gt_t, run.gt_tip, run.gt_collision = rundata._empty_t(), rundata._empty2(), np.zeros(0, dtype=bool)
    s = summary.summarize(run, params=ARM)
    h = s["hold"]
    after = run.est_t >= 543 * MS
    d_hp = np.linalg.norm(run.est_tip[after] - hp, axis=1)
    assert s["tip_source"] == "state_estimate" and s["impact"] is None and s["range"] is None
    assert h["reference_point"] == "hold_point" and h["reference_position_m"] == pytest.approx(hp)
    assert h["max_error_m"] == pytest.approx(d_hp.max()) == h["hold_point_max_error_m"]
    assert h["final_error_m"] == pytest.approx(d_hp[-1]) == h["hold_point_final_error_m"]
    assert h["hold_point_offset_m"] is None
    assert s["excursion"]["max_from_impact_m"] is None and s["excursion"]["tip_source"] == "state_estimate"


def test_excursion_and_reach() -> None:
    run, p, hp = _hold_run()
    s = summary.summarize(run, params=ARM)
    e = s["excursion"]
    after = run.gt_tip[43:]
    assert e["from_time_s"] == pytest.approx(0.043) and e["samples"] == len(after)
    assert e["max_from_impact_m"] == pytest.approx(np.linalg.norm(after - p, axis=1).max())
    assert e["max_from_hold_point_m"] == pytest.approx(np.linalg.norm(after - hp, axis=1).max())
    assert e["max_from_base_m"] == pytest.approx(np.linalg.norm(after, axis=1).max())
    assert e["reach_m"] == pytest.approx(0.63)
    assert e["outside_reach"] is False and e["ended_outside_reach"] is False

    run.gt_tip[600] = [0.5, 0.5]  # |tip| = 0.707 m > 0.63 m once, back inside at the end
    e = summary.summarize(run, params=ARM)["excursion"]
    assert e["max_from_base_m"] == pytest.approx(math.sqrt(0.5)) and e["outside_reach"] is True
    assert e["ended_outside_reach"] is False
    run.gt_tip[-1] = [0.6, 0.3]
    e = summary.summarize(run, params=ARM)["excursion"]
    assert e["ended_outside_reach"] is True and e["final_from_base_m"] == pytest.approx(math.hypot(0.6, 0.3))


def test_default_arm_parameters() -> None:
    from flexarm_sim.core.params import load_params

    p = load_params()
    run, _, _ = _hold_run()
    s = summary.summarize(run)
    assert s["excursion"]["reach_m"] == pytest.approx(p.rigid_length1 + p.rigid_length2)
    assert s["range"]["yield_stress_Pa"] == pytest.approx(p.yield_stress)


# ------------------------------------------------------------------------- range


def test_range_warnings_past_small_deflection_and_yield() -> None:
    run = _run()
    run.gt_deflection[70] = [0.198, 0.01]
    run.gt_stress[72] = [1.2e9, 1.0e8]
    r = summary.summarize(run, params=ARM)["range"]
    assert r["deflection_ratio_peak"] == pytest.approx([0.198, 0.01])
    assert r["deflection_peak_time_s"] == pytest.approx([0.07, 0.07])
    assert r["bending_stress_peak_Pa"] == pytest.approx([1.2e9, 1.0e8])
    assert r["bending_stress_peak_time_s"] == pytest.approx([0.072, 0.072])
    assert r["yield_stress_Pa"] == 4.0e8
    assert r["warnings"] == [
        "beam 1 deflection peaked at 19.8 % of l1 (> 5 %: outside the small-deflection model)",
        "beam 1 bending stress peaked at 1.2 GPa > yield 0.40 GPa",
    ]
    run.gt_deflection[80] = [0.01, 0.06]
    run.gt_stress[80] = [1.0, 4.5e8]
    w = summary.summarize(run, params=ARM)["range"]["warnings"]
    assert w[1].startswith("beam 2 deflection peaked at 6.0 % of l2") and w[3].startswith("beam 2 bending")


def test_no_range_warning_at_or_below_the_limits() -> None:
    run = _run()
    run.gt_deflection[50] = [0.05, 0.049]  # 5 % exactly is not past 5 %
    run.gt_stress[50] = [4.0e8, 3.9e8]  # yield exactly is not past it
    r = summary.summarize(run, params=ARM)["range"]
    assert r["warnings"] == [] and r["deflection_ratio_peak"] == pytest.approx([0.05, 0.049])
    no_yield = SimpleNamespace(rigid_length1=0.34, rigid_length2=0.29)  # params without yield_stress
    run.gt_stress[50] = [5e9, 5e9]
    r = summary.summarize(run, params=no_yield)["range"]
    assert r["yield_stress_Pa"] is None and r["warnings"] == []


def test_range_ignores_non_finite_samples() -> None:
    run = _run()
    run.gt_deflection[10] = [math.nan, 0.02]
    run.gt_stress[:, 0] = math.nan
    r = summary.summarize(run, params=ARM)["range"]
    assert r["deflection_ratio_peak"] == pytest.approx([1e-3, 0.02])
    assert r["bending_stress_peak_Pa"][0] is None and r["bending_stress_peak_time_s"][0] is None
    json.dumps(r, allow_nan=False)


# ------------------------------------------------------------------------- controller


def test_controller_modes_and_damped_stop() -> None:
    n = 10
    modes = ["TRACKING"] * 3 + ["SUSPENDED"] * 3 + ["STOPPED"] * 2 + ["SUSPENDED", "STOPPED"]
    reasons = [""] * 6 + ["hold diverged: 12 mm from the hold point"] * 2 + ["", "envelope"]
    run = _run(n, **_status(n, modes, status_reaction=["retract"] * n, status_stop_reason=reasons))
    run.status_safety_stops = np.array([0] * 6 + [1, 1, 1, 2], dtype=np.int64)
    c = summary.summarize(run, params=ARM)["controller"]
    assert c["reaction"] == "retract"
    assert c["stopped_time_s"] == pytest.approx(0.006)
    assert c["stop_reason"] == "hold diverged: 12 mm from the hold point"
    assert c["safety_stops"] == 2
    assert [(m["mode"], m["time_s"]) for m in c["modes"]] == [
        ("TRACKING", 0.0),
        ("SUSPENDED", 0.003),
        ("STOPPED", 0.006),
        ("SUSPENDED", 0.008),
        ("STOPPED", 0.009),
    ]


# ------------------------------------------------------------------------- messages, old bags


def _stamped(k: int) -> SimpleNamespace:
    return SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=k * MS))


def _arm_state(k: int, *, new: bool, collision: bool = False, contact: float = 0.0) -> SimpleNamespace:
    m = SimpleNamespace(
        header=_stamped(k),
        tip=SimpleNamespace(x=0.3 + 1e-3 * k, y=0.2),
        applied_torque=np.array([0.1, -0.1]),
        collision_applied=collision,
        rejected_commands=0,
        late_commands=0,
        missing_commands=0,
    )
    if new:
        m.deflection_ratio = np.array([0.01 * k, 0.001])
        m.bending_stress = np.array([1e7 * k, 1e6])
        m.contact_force = contact
    return m


def _controller_status(k: int, mode: str, *, new: bool) -> SimpleNamespace:
    nan = math.nan
    hold = SimpleNamespace(x=0.3, y=0.2) if mode != "TRACKING" else SimpleNamespace(x=nan, y=nan)
    m = SimpleNamespace(header=_stamped(k), mode=mode, hold_position=hold)
    if new:
        m.reaction, m.stop_reason, m.safety_stops = "suspend", "limit" if mode == "STOPPED" else "", 1
    return m


def _triples(new: bool) -> list[tuple[str, int, Any]]:
    out: list[tuple[str, int, Any]] = []
    for k in range(10):
        out.append(("ground_truth", k * MS, _arm_state(k, new=new, collision=k == 4, contact=2.0 * (k >= 6))))
        mode = "TRACKING" if k < 5 else ("SUSPENDED" if k < 8 else "STOPPED")
        out.append(("controller_status", k * MS, _controller_status(k, mode, new=new)))
    ev = SimpleNamespace(
        header=_stamped(5), method="nis", statistic=80.0, threshold=36.0, link=2, position=math.nan
    )
    out.append(("collision", 5 * MS, ev))
    return out


def test_messages_with_the_new_fields() -> None:
    run = rundata.run_from_messages(_triples(new=True))
    assert run.gt_deflection[:, 0] == pytest.approx(0.01 * np.arange(10))
    assert run.gt_stress[3] == pytest.approx([3e7, 1e6])
    assert run.gt_contact.tolist() == [0.0] * 6 + [2.0] * 4
    assert run.status_reaction == ["suspend"] * 10 and run.status_stop_reason[-1] == "limit"
    assert run.status_safety_stops.tolist() == [1] * 10
    s = summary.summarize(run, params=ARM)
    assert s["impact"]["kind"] == "impulse" and s["impact"]["time_s"] == pytest.approx(0.004)
    assert s["contact"]["first_time_s"] == pytest.approx(0.006) and s["contact"]["ended"] is False
    assert s["range"]["deflection_ratio_peak"] == pytest.approx([0.09, 0.001])
    assert s["range"]["warnings"][0].startswith("beam 1 deflection peaked at 9.0 %")
    assert s["controller"]["reaction"] == "suspend" and s["controller"]["stop_reason"] == "limit"
    assert s["controller"]["stopped_time_s"] == pytest.approx(0.008)


def test_old_bag_messages_without_the_new_fields_still_load() -> None:
    run = rundata.run_from_messages(_triples(new=False))
    assert (
        np.isnan(run.gt_deflection).all() and np.isnan(run.gt_stress).all() and np.isnan(run.gt_contact).all()
    )
    assert run.status_reaction == [""] * 10 and run.status_safety_stops.tolist() == [0] * 10
    s = summary.summarize(run, params=ARM)
    assert s["impact"] == {
        "time_s": pytest.approx(0.004),
        "kind": "impulse",
        "tip_m": pytest.approx([0.304, 0.2]),
        "contact_force_N": None,
    }
    assert s["detection_delay_s"] == pytest.approx(0.001)
    assert s["contact"] is None and s["range"] is None
    assert s["hold"]["reference_point"] == "ground_truth_impact"
    c = s["controller"]
    assert c["reaction"] is None and c["safety_stops"] == 0 and c["stop_reason"] == ""
    assert [m["mode"] for m in c["modes"]] == ["TRACKING", "SUSPENDED", "STOPPED"]
    json.dumps(s, allow_nan=False)


def test_hand_built_run_without_the_new_columns() -> None:
    """A RunData built by someone else (no range, contact or reaction columns) still summarises."""
    run = rundata.RunData(
        gt_t=np.arange(5, dtype=np.int64) * MS,
        gt_tip=np.zeros((5, 2)),
        gt_collision=np.array([0, 0, 1, 0, 0], bool),
    )
    run.status_t, run.status_mode, run.status_hold = (
        run.gt_t.copy(),
        ["TRACKING"] * 5,
        np.full((5, 2), math.nan),
    )
    s = plot.summarize(run, params=ARM)
    assert s["impact"]["time_s"] == pytest.approx(0.002) and s["range"] is None and s["contact"] is None
    assert s["controller"]["modes"] == [{"mode": "TRACKING", "time_s": 0.0}]
    assert plot.summarize is summary.summarize and plot.RunData is rundata.RunData


# ------------------------------------------------------------------------- launcher


def test_plant_exit_outcome() -> None:
    assert launch.plant_exit_outcome(0) == "done"
    assert (
        launch.plant_exit_outcome(launch.PLANT_EXIT_OUT_OF_RANGE) == "range" == launch.plant_exit_outcome(4)
    )
    for code in (1, 2, 3, 5, -9, None):
        assert launch.plant_exit_outcome(code) == "crash"
    assert launch.EXIT_RANGE_STOP == 6


def test_plant_exit_code_matches_the_plant() -> None:
    from flexarm_sim import plant_config

    assert launch.PLANT_EXIT_OUT_OF_RANGE == plant_config.EXIT_OUT_OF_RANGE == 4


def test_range_stop_reason_from_the_plant_log() -> None:
    log = (
        "[INFO] [1.0] [flexarm.plant]: started\n"
        "[ERROR] [1.2] [flexarm.plant]: "
        "out of range: beam 1 deflection 31.2 % of l1 > limit 30 % at t = 1.004 s\n"
        "[INFO] [1.3] [flexarm.plant]: shutting down\n"
    )
    assert (
        launch.range_stop_reason(log)
        == "out of range: beam 1 deflection 31.2 % of l1 > limit 30 % at t = 1.004 s"
    )
    fallback = launch.range_stop_reason("no such line\n", "/tmp/x/plant.log")
    assert fallback.startswith("out of range:") and "/tmp/x/plant.log" in fallback


def test_samples_done_from_the_plant_log() -> None:
    """What the launcher's summary takes when its best-effort progress reader missed the last samples."""
    log = (
        "[INFO] [1.0] [flexarm.plant]: lockstep, dt = 0.001 s, K = 7000 samples\n"
        "[INFO] [8.9] [flexarm.plant]: done: samples 0..7000 in 21.991 s wall (318 samples/s); "
        "commands rejected 0\n"
        "[INFO] [9.0] [flexarm.ukf]: counters: samples 7001\n"
    )
    assert launch.samples_done(log) == 7000
    container = "[INFO] [2.1] [flexarm.plant]: container finished: 3001 samples\n"
    assert launch.samples_done(container) == 3000
    assert launch.samples_done("[INFO] [1.0] [flexarm.plant]: started\n") is None


def _event_msg(t_s: float) -> SimpleNamespace:
    sec = int(t_s)
    return SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=round((t_s - sec) * 1e9))),
        method="paper",
        statistic=1e-5,
        threshold=1e-7,
    )


def test_summary_lines_of_a_contact_run_with_warnings() -> None:
    run, p, hp = _hold_run()
    run.gt_contact[40:60] = 5.0
    run.gt_deflection[50] = [0.198, 0.01]
    run.gt_stress[50] = [1.2e9, 2e8]
    run.gt_tip[-1] = [0.6, 0.3]
    run.status_mode[-3:] = ["STOPPED"] * 3
    run.status_reaction = ["suspend"] * len(run.status_t)
    run.status_stop_reason = [""] * (len(run.status_t) - 3) + ["hold diverged"] * 3
    s = summary.summarize(run, params=ARM)
    lines = launch.summary_lines(s, event=_event_msg(0.043), scheduled_impact_s=None)
    text = "\n".join(lines)
    h = s["hold"]
    assert "detection delay: 3.0 ms after the ground-truth impact (contact) at t = 0.040 s" in lines
    assert "contact: t = 0.040 to 0.059 s (20 samples), max force 5 N, ended" in lines
    assert (
        f"hold error vs ground-truth impact point: max {1e3 * h['max_error_m']:.2f} mm, "
        f"end {1e3 * h['final_error_m']:.2f} mm (from t = 0.543 s)"
    ) in lines
    assert (
        f"hold error vs the controller's hold point: max {1e3 * h['hold_point_max_error_m']:.2f} mm" in text
    )
    assert "hold point offset from the true impact point: 5.00 mm" in lines
    assert (
        "deflection peak: beam 1 19.8 %, beam 2 1.0 %; "
        "stress peak: beam 1 1200.0 MPa, beam 2 200.0 MPa (yield 400 MPa)" in lines
    )
    assert (
        "warning: beam 1 deflection peaked at 19.8 % of l1 (> 5 %: outside the small-deflection model)"
        in lines
    )
    assert "warning: beam 1 bending stress peaked at 1.2 GPa > yield 0.40 GPa" in lines
    assert "warning: controller entered STOPPED at t = 0.997 s: hold diverged" in lines
    assert any(
        x.startswith("controller: reaction suspend; modes TRACKING (0.000 s) -> SUSPENDED (0.043 s)")
        for x in lines
    )
    assert any(x.startswith("warning: the tool ended outside the arm's reach: 0.671 m") for x in lines)


def test_summary_lines_without_a_bag() -> None:
    lines = launch.summary_lines({}, event=_event_msg(1.003), scheduled_impact_s=1.0)
    assert lines[1] == "detection delay: 3.0 ms after the impact at 1.0 s"
    assert not any("hold error" in x or "warning" in x for x in lines)
    assert launch.summary_lines({}, event=None, scheduled_impact_s=None) == [
        "no collision event (none scheduled)"
    ]
    missed = {"impact": {"time_s": 0.5, "kind": "contact"}}
    assert launch.summary_lines(missed, event=None) == [
        "no collision detected (ground-truth contact at t = 0.500 s)"
    ]
    early = {"impact": {"time_s": 1.01, "kind": "impulse"}, "detection_delay_s": -0.007}
    assert (
        "warning: the collision event came 7.0 ms before the ground-truth impact (impulse) at t = 1.010 s"
        in (launch.summary_lines(early, event=_event_msg(1.003)))
    )

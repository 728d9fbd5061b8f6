# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Collision reactions suspend / retract / compliant (core/reaction.py) and the path search behind a point."""

from __future__ import annotations

import math

import numpy as np
import pytest
from flexarm_controller.core.config import ConfigError, load_config
from flexarm_controller.core.controller import TipController
from flexarm_controller.core.kinematics import TwoLinkKinematics
from flexarm_controller.core.reaction import JointDamping
from flexarm_controller.core.supervisor import Mode
from flexarm_controller.core.trajectory import (
    BrakeToPoint,
    FixedPoint,
    TipReference,
    WaypointTrajectory,
    straight_line,
)

sim = pytest.importorskip("flexarm_sim.core.simulation")
KIN = TwoLinkKinematics(0.34, 0.29)
LINE_DIR = np.array([-1.0, 1.0]) / math.sqrt(2.0)  # direction of motion along X + Y = D (eq. 56)


# -- the point behind on the path ------------------------------------------------------------
def test_point_behind_on_the_line():
    line = straight_line(0.5, 2.0)
    p = line.sample(1.0).p
    q, arc = line.point_behind(1.0, 0.03)
    assert arc == pytest.approx(0.03)
    np.testing.assert_allclose(q, p - 0.03 * LINE_DIR, atol=1e-12)
    # from the projection of a point off the path, not from the reference (a blocked tool lags it)
    near = line.sample(0.8).p + 0.002 * np.array([1.0, 1.0]) / math.sqrt(2.0)
    q, _ = line.point_behind(1.0, 0.03, near=near)
    np.testing.assert_allclose(q, line.sample(0.8).p - 0.03 * LINE_DIR, atol=1e-12)
    q, arc = line.point_behind(0.01, 0.03)  # the path started closer than 30 mm behind
    assert arc < 0.03
    np.testing.assert_allclose(q, [0.5, 0.0], atol=1e-15)


def test_point_behind_turns_back_round_a_waypoint():
    wp = WaypointTrajectory([[0.5, 0.0], [0.4, 0.0], [0.4, 0.2]], [1.0, 1.0])
    q, arc = wp.point_behind(1.5, 0.13)  # 0.1 m along the second segment, then 0.03 m on the first
    assert arc == pytest.approx(0.13)
    np.testing.assert_allclose(q, [0.43, 0.0], atol=1e-12)
    # generic time search (Trajectory.point_behind) agrees with the geometry
    q_gen, arc_gen = super(WaypointTrajectory, wp).point_behind(1.5, 0.13)
    np.testing.assert_allclose(q_gen, q, atol=2e-4)
    assert arc_gen == pytest.approx(0.13)


def test_point_behind_without_a_path():
    assert FixedPoint([0.3, 0.3]).point_behind(5.0, 0.03)[1] == 0.0
    rest = TipReference(np.array([0.3, 0.3]), np.zeros(2), np.zeros(2))
    brake = BrakeToPoint(rest, 1.0, [0.3, 0.3], 0.2)  # starts at rest at its point: no path behind
    q, arc = brake.point_behind(2.0, 0.03)
    assert arc == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(q, [0.3, 0.3], atol=1e-12)


# -- joint damping (compliant reaction and damped stop) ---------------------------------------
def test_joint_damping_is_dissipative_and_within_the_limit(arm_model):
    m = arm_model
    law = JointDamping((2.0, 0.5), (20.0, 20.0), m.idx_dtheta)
    v = m.state(theta=(0.3, 0.1), dtheta=(1.0, 3.0))
    out = law(v)
    np.testing.assert_allclose(out.f, [-2.0, -0.5 * (3.0 - 1.0)])  # motor 2 damps the relative rate
    assert not out.saturated
    rng = np.random.default_rng(1)
    for _ in range(200):
        w = 30.0 * rng.standard_normal(2)
        out = law(m.state(dtheta=tuple(w)))
        assert np.all(np.abs(out.f) <= 20.0 + 1e-12)
        # motor power (tau1 - tau2) dtheta1 + tau2 dtheta2 (eqs. 3-4) never positive
        assert (out.f[0] - out.f[1]) * w[0] + out.f[1] * w[1] <= 1e-12
        if out.saturated:  # scaled as a vector
            np.testing.assert_allclose(out.f[0] * out.f_raw[1] - out.f[1] * out.f_raw[0], 0.0, atol=1e-9)
    bad = m.state(dtheta=(math.nan, 0.0))
    np.testing.assert_allclose(law(bad).f, 0.0)
    with pytest.raises(ValueError, match="damping"):
        JointDamping((-1.0, 0.0), (20.0, 20.0), m.idx_dtheta)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("reaction", "flee"),
        ("retract_distance", 0.0),
        ("retract_distance", 0.2),  # >= envelope_radius
        ("retract_time", 0.5),  # >= divergence_time
        ("compliant_damping", [1.0, -0.1]),
        ("compliant_damping", [1.0]),
        ("stop_damping", [0.0, 1.0]),
    ],
)
def test_reaction_keys_are_validated(key, value):
    with pytest.raises(ConfigError) as err:
        load_config({key: value})
    assert err.value.key == key


# -- closed loop -------------------------------------------------------------------------------
def test_retract_backs_off_along_the_path_and_holds(arm_model, run_loop):
    """stop_method torque_limit: the retract reference of core/reaction.py (a quintic in retract_time)."""
    m = arm_model
    cfg = load_config({"reaction": "retract", "stop_method": "torque_limit"})
    ctrl = TipController(m, cfg)
    run = run_loop(m, ctrl, duration=2.0, events=[sim.Impulse(link=1, position=0.1, time=1.0, impulse=0.1)])
    k_d = run.k_det
    hold = ctrl.hold_position
    target = run.ref[-1]
    k_end = k_d + round(cfg.retract_time / m.dt)
    # on the line X + Y = D, retract_distance behind the hold point's projection onto it
    assert target.sum() == pytest.approx(0.5, abs=1e-12)
    proj = hold - ((hold.sum() - 0.5) / 2.0) * np.ones(2)
    np.testing.assert_allclose(target, proj - cfg.retract_distance * LINE_DIR, atol=1e-12)
    np.testing.assert_allclose(run.ref[k_d], hold, atol=1e-12)  # starts at the hold point
    steps = np.linalg.norm(np.diff(run.ref[k_d:], axis=0), axis=1)
    assert steps.max() < 1.875 * np.linalg.norm(target - hold) * m.dt / cfg.retract_time + 1e-9  # quintic
    np.testing.assert_allclose(run.ref[k_end:], np.broadcast_to(target, run.ref[k_end:].shape), atol=1e-12)
    dist = np.linalg.norm(run.tip - target, axis=1)
    late = float(dist[k_d + 500 :].max())
    print(f"\nretract: tool within {1e3 * late:.2f} mm of the retract point from t_d + 0.5 s")
    assert late <= 5e-3
    assert all(md is Mode.SUSPENDED for md in run.mode[k_d:]) and ctrl.safety_stops == 0
    # resume: the rest of the line is re-planned from the retract point (no reference step)
    ok, msg = ctrl.set_suspend(False, t=2.0)
    assert ok, msg
    np.testing.assert_allclose(ctrl.reference(2.0)[0].p, target, atol=1e-12)


def test_budgeted_retract_backs_off_to_the_point_behind_and_holds(arm_model, run_loop, beam_deflection):
    """The budgeted stop (core/stop.py) to the retract point: no reference step, within the budget."""
    m = arm_model
    cfg = load_config({"reaction": "retract"})
    ctrl = TipController(m, cfg)
    run = run_loop(m, ctrl, duration=2.5, events=[sim.Impulse(link=1, position=0.15, time=1.0, impulse=0.05)])
    k_d = run.k_det
    hold = ctrl.hold_position
    target = run.ref[-1]
    assert target.sum() == pytest.approx(0.5, abs=1e-12)  # on the line, retract_distance behind
    proj = hold - ((hold.sum() - 0.5) / 2.0) * np.ones(2)
    np.testing.assert_allclose(target, proj - cfg.retract_distance * LINE_DIR, atol=1e-12)
    steps = np.linalg.norm(np.diff(run.ref[k_d - 20 :], axis=0), axis=1)
    assert steps.max() < 1e-3  # the reference leaves the line where it was: no step
    dist = np.linalg.norm(run.tip - target, axis=1)
    late = float(dist[k_d + 500 :].max())
    peak = beam_deflection(m, run.v[k_d:]).max()
    print(
        f"\nbudgeted retract: tool within {1e3 * late:.2f} mm of the retract point from t_d + 0.5 s, "
        f"peak {peak:.3f}"
    )
    assert late <= 5e-3 and peak <= cfg.deflection_budget
    assert all(md is Mode.SUSPENDED for md in run.mode[k_d:]) and ctrl.safety_stops == 0


@pytest.mark.parametrize("method", ["torque_limit", "budget"])
def test_resume_is_refused_while_the_retract_moves(arm_model, method):
    m = arm_model
    ctrl = TipController(m, load_config({"reaction": "retract", "stop_method": method}))
    _ref, jr, _ = ctrl.reference(1.0)
    v = m.state(theta=tuple(jr.theta))
    for k in range(990, 1001):
        ctrl.step(k * m.dt, v)
    assert ctrl.notify_collision(1.0, 0.999)[0]
    ctrl.step(1.001, v)
    ok, msg = ctrl.set_suspend(False, t=1.05)
    assert not ok and ("moving" in msg or "stopping" in msg), msg
    if method == "torque_limit":
        assert ctrl.set_suspend(False, t=1.2)[0]
    else:  # the stop runs coast + horizon, then settles on its target 0.2 s
        for k in range(1002, 1901):
            ctrl.step(k * m.dt, v)
        ok, msg = ctrl.set_suspend(False, t=1.9)
        assert ok, msg


@pytest.fixture(scope="module")
def wall_runs(arm_model, run_loop, wall_plant):
    """The tool driven against a wall by the tracking law until the NIS detector fires.

    Wall parallel to link 2 at the reference of t = 1.5 s (there link 2 is nearly normal to the
    line, so the path runs into the wall). The tracking law keeps pushing the tool onto the
    wall; it bounces back on it every 50-100 ms (4-7 N, a few ms each) and the collision-free
    filter absorbs the first contacts (clamping, science.md): the NIS detector fires ~140 ms
    after the first one. Measured: suspend holds the tool where it was pressed and the contacts
    go on for ~550 ms; retract has none after the detection.
    """
    cache = {}

    def get(reaction):
        if reaction not in cache:
            m = arm_model
            ctrl = TipController(m, load_config({"reaction": reaction}))
            ref, jr, _ = ctrl.reference(1.5)
            th2 = jr.theta[1]
            plant = wall_plant(m, ref.p, np.array([-math.sin(th2), math.cos(th2)]))
            run = run_loop(m, ctrl, duration=2.2, plant=plant)
            assert run.detections, f"{reaction}: no detection"
            contact = np.flatnonzero(run.force > 0.0)
            k_d = run.k_det
            after = contact[contact >= k_d]
            print(
                f"\nwall, {reaction}: first contact k = {contact[0]}, detection k = {k_d}, peak force "
                f"{run.force.max():.1f} N; contact after t_d on {after.size} samples, last "
                f"{(after[-1] - k_d) if after.size else 0} ms after t_d; mode at the end {run.mode[-1]}"
            )
            cache[reaction] = (run, after - k_d)
        return cache[reaction]

    return get


def test_retract_releases_a_pressed_tool_within_100_ms(wall_runs):
    run, after = wall_runs("retract")
    assert run.k_det - np.flatnonzero(run.force > 0.0)[0] > 50  # pressed for a while before detection
    assert after.size == 0 or after.max() <= 100  # contact force 0 from t_d + 100 ms on


def test_suspend_keeps_a_pressed_tool_on_the_wall(wall_runs):
    """Why retract: suspend holds the tool where it was pressed, and the contact goes on."""
    _run, after = wall_runs("suspend")
    assert after.size > 0 and after.max() > 100


@pytest.mark.parametrize("method", ["torque_limit", "budget"])
def test_compliant_commands_only_joint_damping(arm_model, run_loop, method):
    """torque_limit: joint damping from the detection; budget: after a stop to rest within the budget."""
    m = arm_model
    cfg = load_config({"reaction": "compliant", "stop_method": method})
    ctrl = TipController(m, cfg)
    run = run_loop(m, ctrl, duration=2.5, events=[sim.Impulse(link=2, position=0.08, time=1.2, impulse=0.02)])
    k_d = run.k_det
    if method == "budget":
        assert ctrl.stops_planned == 1
        k_d += round((cfg.stop_coast_time + cfg.stop_horizon) / m.dt)  # the damping from the stop's end
    w = run.vh[k_d:, m.idx_dtheta]
    tau = -np.array(cfg.compliant_damping) * np.stack([w[:, 0], w[:, 1] - w[:, 0]], axis=1)
    scale = np.maximum(1.0, np.max(np.abs(tau) / np.array(cfg.torque_limit), axis=1))
    np.testing.assert_allclose(run.f[k_d:], tau / scale[:, None], atol=1e-12)
    assert all(md is Mode.SUSPENDED for md in run.mode[k_d:]) and ctrl.safety_stops == 0
    rates = np.abs(run.v[:, m.idx_dtheta])
    print(
        f"\ncompliant: joint rates {rates[k_d]} rad/s at t_d, {rates[-1]} at the end; tool "
        f"{1e3 * np.linalg.norm(run.tip[-1] - ctrl.hold_position):.1f} mm from the hold point at the end"
    )
    assert np.all(rates[-100:] < 0.05)  # the arm came to rest


def test_compliant_resume_starts_at_the_tip(arm_model):
    """The compliant arm is wherever the obstacle pushed it: the resumed motion starts at the tip."""
    m = arm_model
    ctrl = TipController(m, load_config({"reaction": "compliant"}))
    _ref, jr, _ = ctrl.reference(1.0)
    v = m.state(theta=tuple(jr.theta))
    for k in range(995, 1001):
        ctrl.step(k * m.dt, v)
    assert ctrl.notify_collision(1.0)[0] and ctrl.compliant
    pushed = m.state(theta=tuple(jr.theta + np.array([0.05, -0.03])))
    out = ctrl.step(1.2, pushed)  # within divergence_time: a 2 cm push is not a divergence
    assert out.mode is Mode.SUSPENDED
    ok, msg = ctrl.set_suspend(False, t=1.2)
    assert ok, msg
    np.testing.assert_allclose(ctrl.reference(1.2)[0].p, m.tip_position(pushed), atol=1e-12)
    assert not ctrl.compliant

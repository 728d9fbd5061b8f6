# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Safety envelope after a suspension (core/safety.py): each rule on a constructed case, the damped stop.

Constructed cases: the controller sees a rigid arm at rest on the path, a collision at
t_d = 1 s, then estimates whose tool point leaves the hold point as prescribed (the rules
only look at the estimate, its NIS and the command's saturation).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from flexarm_controller.core.config import ConfigError, load_config
from flexarm_controller.core.controller import TipController
from flexarm_controller.core.safety import SafetyLimits, SafetyMonitor
from flexarm_controller.core.supervisor import Mode

sim = pytest.importorskip("flexarm_sim.core.simulation")
T_D = 1.0
OFF = math.inf


#: the rules are tested on the hold law of the suspension itself (stop_method torque_limit: no
#: coasting, no planned stop in between); the budgeted stop's safety stop is in test_stop.py
RULES = {"stop_method": "torque_limit"}


def suspended(model, **overrides):
    """Controller suspended by a collision at t_d = 1 s, the arm at rest at the reference of 1 s."""
    ctrl = TipController(model, load_config({**RULES, **overrides}))
    ref, jr, _ = ctrl.reference(T_D)
    v0 = model.state(theta=tuple(jr.theta))
    for k in range(990, 1001):
        ctrl.step(k * model.dt, v0)
    ok, msg = ctrl.notify_collision(T_D)
    assert ok, msg
    np.testing.assert_allclose(ctrl.hold_position, model.tip_position(v0), atol=1e-12)
    return ctrl


def at(ctrl, model, offset, dtheta=(0.0, 0.0)):
    """Rigid state whose tool point is the hold point + offset (m)."""
    p = ctrl.hold_position + np.asarray(offset, dtype=float)
    return model.state(theta=tuple(ctrl.kin.inverse(p)), dtheta=dtheta)


def feed(ctrl, model, offsets, nis=None, t0=T_D + 1e-3):
    """Step the controller with the tool at hold + offsets[i] at t0 + i dt; return (times, outputs)."""
    outs, ts = [], []
    for i, off in enumerate(offsets):
        t = t0 + i * model.dt
        outs.append(ctrl.step(t, at(ctrl, model, off), nis=None if nis is None else nis[i]))
        ts.append(t)
    return np.array(ts), outs


def stop_time(ts, outs):
    i = next(i for i, o in enumerate(outs) if o.mode is Mode.STOPPED)
    return ts[i]


DIR = np.array([0.6, 0.8])


def test_envelope_rule(arm_model):
    m = arm_model
    ctrl = suspended(m, saturation_time=OFF)
    ts, outs = feed(ctrl, m, [1e-3 * (i + 1) * DIR for i in range(200)])  # 1 mm per sample
    assert stop_time(ts, outs) == pytest.approx(T_D + 0.150, abs=1.5e-3)  # e = 150 mm
    assert "envelope" in ctrl.stop_reason and "150.0 mm" in ctrl.stop_reason
    assert ctrl.safety_stops == 1 and ctrl.mode is Mode.STOPPED


def test_divergence_rule(arm_model):
    m = arm_model
    ctrl = suspended(m, saturation_time=OFF)
    ts, outs = feed(ctrl, m, [1e-4 * (i + 1) * DIR for i in range(600)])  # 0.1 m/s away from the hold point
    # max of the first divergence_time = 0.3 s: 30 mm; fires above 30 + 10 mm, at 0.4 s
    assert stop_time(ts, outs) == pytest.approx(T_D + 0.401, abs=1.5e-3)
    assert "diverging" in ctrl.stop_reason and "30.0 mm" in ctrl.stop_reason


def test_divergence_rule_ignores_a_decaying_transient(arm_model):
    m = arm_model
    ctrl = suspended(m, saturation_time=OFF)
    t = np.arange(1500) * m.dt
    e = 0.08 * np.exp(-t / 0.3) * np.abs(np.sin(2 * np.pi * 4.5 * t))  # the first beam mode ringing down
    _ts, outs = feed(ctrl, m, [x * DIR for x in e])
    assert all(o.mode is Mode.SUSPENDED for o in outs) and ctrl.stop_reason == ""


def test_saturation_rule(arm_model):
    m = arm_model
    ctrl = suspended(m)
    ts, outs = feed(ctrl, m, [0.1 * DIR] * 300)  # 100 mm off: the hold law asks for more than 20 N m
    assert all(o.saturated for o in outs[:100])
    assert stop_time(ts, outs) == pytest.approx(T_D + 1e-3 + 0.100, abs=1.5e-3)
    assert "saturated" in ctrl.stop_reason and "101 ms" in ctrl.stop_reason


def test_nis_rule_and_non_finite_estimate(arm_model):
    m = arm_model
    ctrl = suspended(m)
    nis = [5e4] * 50 + [5.0] + [5e4] * 150  # a short burst (as after any hit) does not count
    ts, outs = feed(ctrl, m, [np.zeros(2)] * len(nis), nis=nis)
    assert stop_time(ts, outs) == pytest.approx(ts[51] + 0.100, abs=1.5e-3)
    assert (
        "NIS above nis_bound 1e+04" in ctrl.stop_reason or "NIS above nis_bound 10000" in ctrl.stop_reason
    ), ctrl.stop_reason
    ctrl = suspended(m)
    bad = at(ctrl, m, np.zeros(2))
    bad[0] = math.nan
    out = ctrl.step(T_D + 1e-3, bad)
    assert out.mode is Mode.STOPPED and "not finite" in ctrl.stop_reason
    np.testing.assert_allclose(out.f, 0.0)  # nothing to feed back


def test_stop_latches_and_damps_within_the_limits(arm_model):
    m = arm_model
    ctrl = suspended(m)
    bad = at(ctrl, m, np.zeros(2))
    bad[m.idx_dtheta.start] = math.nan
    ctrl.step(T_D + 1e-3, bad)
    assert ctrl.mode is Mode.STOPPED
    ok, msg = ctrl.set_suspend(False)
    assert not ok and "stopped" in msg
    assert not ctrl.set_suspend(True)[0]
    assert not ctrl.notify_collision(T_D + 0.01)[0]
    for w in [(1.0, -2.0), (30.0, -50.0)]:  # the damped stop of stop_damping (5, 1) N m s/rad
        out = ctrl.step(T_D + 0.01, at(ctrl, m, np.zeros(2), dtheta=w))
        raw = -np.array([5.0, 1.0]) * np.array([w[0], w[1] - w[0]])
        np.testing.assert_allclose(out.f, raw / max(1.0, np.abs(raw).max() / 20.0))
        assert np.all(np.abs(out.f) <= 20.0) and out.mode is Mode.STOPPED
    assert ctrl.safety_stops == 1


def test_monitor_is_armed_by_a_suspension_only():
    mon = SafetyMonitor(SafetyLimits(0.15, 0.3, 0.01, 0.1, 36.1, 0.1), 1e-3)
    assert mon.check(0.0, np.array([9.0, 9.0])) is None and not mon.armed
    mon.arm(1.0, np.zeros(2))
    assert mon.check(1.001, np.array([0.2, 0.0])) is not None and mon.stopped
    mon.disarm()
    assert not mon.armed


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("envelope_radius", 0.0),
        ("divergence_time", -1.0),
        ("divergence_margin", -0.01),
        ("saturation_time", math.nan),
        ("nis_bound", "high"),
        ("nis_time", 0.0),
    ],
)
def test_safety_keys_are_validated(key, value):
    with pytest.raises(ConfigError) as err:
        load_config({key: value})
    assert err.value.key == key


def test_rules_switch_off_with_inf():
    cfg = load_config({"envelope_radius": math.inf, "saturation_time": math.inf})
    assert cfg.envelope_radius == math.inf


# -- closed loop: the link-2 hit that used to throw the arm ----------------------------------
@pytest.fixture(scope="module")
def link2_hit(arm_model, run_loop):
    """0.5 N s on link 2 at 0.12 m, t = 1.2 s (detected at 1.201 s by the paper's r(k) > 1e-7)."""

    def get(overrides):
        ctrl = TipController(arm_model, load_config(overrides))
        imp = sim.Impulse(link=2, position=0.12, time=1.2, impulse=0.5)  # far out of range (~100 % of l2)
        return run_loop(arm_model, ctrl, duration=3.0, events=[imp], detector="paper")

    return get


def test_link2_hit_ends_in_a_damped_stop_inside_the_reach(arm_model, link2_hit):
    m = arm_model
    run = link2_hit({})
    ctrl = run.ctrl
    k_d, k_c = run.k_det, 1200
    assert k_d == 1201
    k_s = round(ctrl.safety.stop_time / m.dt)
    hit = run.tip[k_c]
    dist = np.linalg.norm(run.tip - hit, axis=1)
    reach = m.L1 + m.L2
    rates = np.abs(run.v[:, m.idx_dtheta])
    err_hold = np.linalg.norm(ctrl.hold_position - hit)
    print(
        f"\nlink 2, 0.5 N s: {ctrl.stop_reason}; hold point {1e3 * err_hold:.2f} mm from the true tip; "
        f"tool max {1e3 * dist[k_d:].max():.0f} mm from it, {1e3 * dist[-1]:.0f} mm at the end; "
        f"|tool| max after the stop + 0.2 s {np.linalg.norm(run.tip[k_s + 200 :], axis=1).max():.3f} m "
        f"(reach {reach:.2f} m); joint rates at the stop {rates[k_s]}, at the end {rates[-1]} rad/s"
    )
    assert err_hold <= 1e-3
    assert "envelope" in ctrl.stop_reason and k_s - k_d < 100
    assert all(md is Mode.STOPPED for md in run.mode[k_s:]) and ctrl.safety_stops == 1
    # damped stop: within the limits, the joint damping of stop_damping on the estimate
    assert np.all(np.abs(run.f[k_s:]) <= np.array(ctrl.cfg.torque_limit) + 1e-12)
    w = run.vh[k_s:, m.idx_dtheta]
    raw = -np.array(ctrl.cfg.stop_damping) * np.stack([w[:, 0], w[:, 1] - w[:, 0]], axis=1)
    scale = np.maximum(1.0, np.max(np.abs(raw) / np.array(ctrl.cfg.torque_limit), axis=1))
    np.testing.assert_allclose(run.f[k_s:], raw / scale[:, None], atol=1e-12)
    # never thrown: inside the reach once the impact's own deflection has rung down, joints slowing
    assert np.linalg.norm(run.tip[k_s + 200 :], axis=1).max() <= reach
    assert dist[-500:].max() <= 0.3
    assert np.all(rates[-200:].max(axis=0) < 0.25 * rates[k_s])


def test_link2_hit_throws_the_arm_without_the_safety_monitor(link2_hit):
    """The finding: the hold LQR saturated for ~0.9 s at a time pumps energy into beam 2 (~500 % of l2)."""
    off = {key: math.inf for key in ("envelope_radius", "divergence_time", "saturation_time", "nis_bound")}
    run = link2_hit({**RULES, **off})  # the hold law from the detection on (with the budgeted stop
    # the arm coasts 30 ms first and is thrown ~0.4 m: the same failure, the monitor is still needed)
    dist = np.linalg.norm(run.tip - run.tip[1200], axis=1)
    print(f"\nlink 2, 0.5 N s, safety off: tool {dist[-1]:.2f} m from the hit point at the end")
    assert dist[-1] > 0.5 and run.ctrl.safety_stops == 0

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Stops within the deflection budget (core/stop.py, issue #23), on a plant richer than the filter.

The truth here is N = 6 modes per link with E, the tip masses and hub 1's inertia off nominal by
amounts drawn from a seed (the filter and the controller keep N = 2 nominal): the plan's model
is not the plant. Every figure is taken on the truth: the beams' deflection ratio and stress
(flexarm_sim BeamRange of the truth model), the true tool against the hold point or the true tip
at the impact. The times of the commanded suspends are drawn from a seed over the whole motion,
so no test names a time a scenario uses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from flexarm_controller.core.config import ConfigError, load_config
from flexarm_controller.core.controller import TipController
from flexarm_controller.core.kinematics import TwoLinkKinematics
from flexarm_controller.core.stop import BudgetedStop, StopSettings, relative_angles_of
from flexarm_controller.core.supervisor import Mode
from flexarm_controller.core.trajectory import TipReference, straight_line

sim = pytest.importorskip("flexarm_sim.core.simulation")
model_mod = pytest.importorskip("flexarm_sim.core.model")
params_mod = pytest.importorskip("flexarm_sim.core.params")
br_mod = pytest.importorskip("flexarm_sim.core.beam_range")
ecfg = pytest.importorskip("flexarm_estimator.core.config")

THETA0 = (0.60, -0.72)
BUDGET = 0.05
#: ukf settings of the NIS scenarios; a threshold above the truth's collision-free NIS tail
#: (the chi-square one holds for the filter's own model only: issue #25)
ESTIMATOR = {"process_noise_states": "rates", "detector": "nis", "nis_threshold": 80.0}


def truth_model(seed: int):
    """N = 6, E +-8 %, tip masses +-12 / 15 %, hub 1 +-5 %: drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    p0 = params_mod.load_params()
    over = {
        "youngs_modulus": p0.youngs_modulus * (1 + rng.uniform(-0.08, 0.08)),
        "tip_mass1": p0.tip_mass1 * (1 + rng.uniform(-0.12, 0.12)),
        "tip_mass2": p0.tip_mass2 * (1 + rng.uniform(-0.15, 0.15)),
        "hub_inertia1": p0.hub_inertia1 * (1 + rng.uniform(-0.05, 0.05)),
    }
    return model_mod.FlexArmModel(params_mod.load_params(overrides=over), n_modes=6)


def run_truth(model, truth, ctrl, *, duration=3.0, hit=None, seed=0, on_sample=None, detect=True):
    """Truth plant -> the ukf node's estimator -> ctrl; returns per-sample truth records.

    ``on_sample(k, ctrl, v_hat) -> v_hat``: a hook before the controller's step (a request, a
    corrupted estimate). ``detect``: collision events reach the controller.
    """
    from flexarm_estimator.core.assembler import ReadySample

    est = ecfg.build_estimator(ecfg.parse_settings({**ecfg.load_defaults(), **ESTIMATOR}), model)
    plant = sim.Plant(truth, seed=seed, process_noise_states="rates", substeps=truth.stable_substeps())
    plant.reset(truth.state(theta=THETA0))
    if hit is not None:
        plant.schedule(hit)
    br = br_mod.BeamRange(truth)
    K = round(duration / model.dt)
    rec = {"tip": np.zeros((K + 1, 2)), "defl": np.zeros((K + 1, 2)), "stress": np.zeros((K + 1, 2))}
    rec["mode"], rec["k_d"] = [], None
    f = np.zeros(2)
    for k in range(K + 1):
        v = plant.state
        rec["tip"][k] = truth.tip_position(v)
        rec["defl"][k], rec["stress"][k] = br(v)
        e = est.process(
            ReadySample(k * 1_000_000, plant.measure(), (f,) if k else (), ("command",) * (k > 0), k == 0)
        )
        if detect and e.monitor.event and rec["k_d"] is None:
            rec["k_d"] = k
            ctrl.notify_collision(k * model.dt, e.isolation.onset * 1e-9 if e.isolation else None)
        vh = e.result.x if on_sample is None else on_sample(k, ctrl, e.result.x)
        out = ctrl.step(k * model.dt, vh, nis=e.result.nis)
        rec["mode"].append(out.mode)
        f = np.asarray(out.f, dtype=float)
        if k < K:
            plant.step(f)
    return rec


@pytest.fixture(scope="module")
def model():
    return model_mod.FlexArmModel(params_mod.load_params(), n_modes=2)


def request_at(T):
    def hook(k, ctrl, v_hat):
        if k == round(T / ctrl.dt):
            ok, msg = ctrl.set_suspend(True)
            assert ok, msg
        return v_hat

    return hook


def _suspend_times(n=4, seed=23):
    rng = np.random.default_rng(seed)
    return [float(np.round(x, 3)) for x in rng.uniform(0.3, 1.8, n)] + [1.0]  # and full line speed


@pytest.mark.parametrize("T", _suspend_times())
def test_a_commanded_suspend_at_any_time_stays_in_range_on_a_richer_truth(model, T):
    truth = truth_model(seed=int(T * 1000))
    ctrl = TipController(model, load_config({"suspend_on_collision": False}))
    rec = run_truth(model, truth, ctrl, hit=None, on_sample=request_at(T), detect=False)
    k = round(T / model.dt)
    peak = rec["defl"][k:].max(axis=0)
    hold = ctrl.hold_position
    late = np.linalg.norm(rec["tip"][k + 500 :] - hold, axis=1).max()
    travel = np.linalg.norm(rec["tip"][k:] - rec["tip"][k], axis=1).max()
    print(
        f"\nsuspend at {T} s: peak {100 * peak} %, stop distance {1e3 * travel:.0f} mm, "
        f"hold {1e3 * late:.2f} mm"
    )
    assert ctrl.stops_planned == 1 and ctrl.stops_out_of_range == 0
    assert peak.max() <= BUDGET, peak
    assert rec["stress"][k:].max() < truth.params.yield_stress
    assert late <= 5e-3
    assert all(m is Mode.SUSPENDED for m in rec["mode"][k:])


def test_the_torque_limit_stop_leaves_the_range_from_full_line_speed(model):
    """Why: the hold law braking at the torque limit (stop_method torque_limit) bends beam 1 past 5 %."""
    truth = truth_model(seed=1000)
    ctrl = TipController(model, load_config({"suspend_on_collision": False, "stop_method": "torque_limit"}))
    rec = run_truth(model, truth, ctrl, on_sample=request_at(1.0), detect=False)
    peak = rec["defl"][1000:].max()
    print(f"\ntorque-limit stop at 1.0 s: peak {100 * peak:.1f} %")
    assert peak > 1.5 * BUDGET


def test_the_safety_stop_stays_in_range(model):
    """A safety stop at full speed (the envelope rule fires during the stop): to rest within the budget."""
    truth = truth_model(seed=7)
    cfg = {"suspend_on_collision": False, "envelope_radius": 0.02, "retract_distance": 0.01}
    ctrl = TipController(model, load_config(cfg))
    rec = run_truth(model, truth, ctrl, on_sample=request_at(1.0), detect=False)
    assert ctrl.safety_stops == 1 and "envelope" in ctrl.stop_reason
    k_s = round(ctrl.safety.stop_time / model.dt)
    assert k_s < 1200  # during the stop, the arm still fast
    peak = rec["defl"][1000:].max(axis=0)
    speed = np.linalg.norm(rec["tip"][-1] - rec["tip"][-201]) / 0.2  # mean over the last 0.2 s (beams ring)
    print(
        f"\nsafety stop at {ctrl.safety.stop_time:.3f} s: peak {100 * peak} %, "
        f"final tool speed {speed:.4f} m/s"
    )
    assert peak.max() <= BUDGET
    assert speed < 0.01  # at rest
    assert all(m is Mode.STOPPED for m in rec["mode"][k_s:])


def test_a_lost_estimate_stops_within_the_budget(model):
    """Rule (d) at full speed: no plan (the estimate is not finite), the gentle lost-estimate damping."""
    truth = truth_model(seed=11)
    ctrl = TipController(model, load_config({"suspend_on_collision": False}))

    def hook(k, c, v_hat):
        request_at(1.0)(k, c, v_hat)
        if k == 1005:
            v_hat = v_hat.copy()
            v_hat[0] = math.nan
        return v_hat

    rec = run_truth(model, truth, ctrl, on_sample=hook, detect=False)
    assert ctrl.safety.rule == "inconsistent estimate" and ctrl.stop_plan is None
    peak = rec["defl"][1000:].max(axis=0)
    print(f"\nlost estimate at 1.005 s: peak {100 * peak} %, {ctrl.last_message}")
    assert peak.max() <= BUDGET
    assert "lost_estimate_damping" in ctrl.last_message


def _hits(n=6, seed=5):
    """In-range impulses: link 1 0.03-0.06 N s, link 2 0.008-0.013 N s, any position and time."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        link = 1 + i % 2
        reach = (0.34, 0.29)[link - 1]
        s = rng.uniform(0.03, 0.06) if link == 1 else rng.uniform(0.008, 0.013)
        out.append(
            (
                link,
                float(rng.uniform(0.3, 1.0) * reach),
                float(np.round(rng.uniform(0.5, 1.8), 3)),
                float(s * rng.choice([-1.0, 1.0])),
                int(rng.integers(0, 1000)),
            )
        )
    return out


@pytest.mark.parametrize(("link", "x", "t_c", "s0", "seed"), _hits())
def test_in_range_hits_are_held_within_the_budget_on_a_richer_truth(model, link, x, t_c, s0, seed):
    truth = truth_model(seed)
    ctrl = TipController(model, load_config())
    hit = sim.Impulse(link=link, position=x, time=t_c, impulse=s0)
    rec = run_truth(model, truth, ctrl, hit=hit, seed=seed)
    k_c, k_d = round(t_c / model.dt), rec["k_d"]
    assert k_d is not None and k_c < k_d <= k_c + 5, k_d
    hold = np.linalg.norm(rec["tip"][k_d + 500 :] - rec["tip"][k_c], axis=1).max()  # vs the TRUE impact tip
    peak = rec["defl"][k_c:].max(axis=0)
    print(
        f"\nlink {link} x {x:.3f} t {t_c} {s0:+.4f} N s: detected +{k_d - k_c}, "
        f"hold {1e3 * hold:.2f} mm, peak {100 * peak} %"
    )
    assert ctrl.stops_planned == 1 and ctrl.stops_out_of_range == 0 and ctrl.safety_stops == 0
    assert hold <= 5e-3
    assert peak.max() <= BUDGET


def test_a_hit_out_of_range_is_stopped_by_the_usual_law(model):
    """0.5 N s (paper_collision): no stop keeps 5 % after it; the hold law at once, and it says so."""
    ctrl = TipController(model, load_config())
    rec = run_truth(model, model, ctrl, hit=sim.Impulse(link=1, position=0.15, time=1.0, impulse=0.5))
    assert ctrl.stops_out_of_range == 1 and ctrl.stop_plan is None
    assert "out of the model's range" in ctrl.stop_note
    assert rec["defl"].max() > BUDGET


# -- the planner itself ---------------------------------------------------------------------------
def _planner(model, ctrl):
    return BudgetedStop(
        model,
        StopSettings(BUDGET, 0.25, 0.6, 0.02, (20.0, 20.0)),
        ctrl.stop_tracking_law.K,
        relative_angles_of(ctrl._trajectory, ctrl.kin),
    )


def test_a_plan_starts_on_its_reference_and_rests_at_its_target(model):
    ctrl = TipController(model, load_config())
    planner = _planner(model, ctrl)
    line = straight_line(0.5, 2.0)
    kin = TwoLinkKinematics(model.L1, model.L2)
    for t in (0.7, 1.0, 1.4):
        ref = line.sample(t)
        jr = kin.joint_reference(ref)
        v = model.state(theta=tuple(jr.theta), dtheta=tuple(jr.dtheta))
        k0 = round(t / model.dt)
        plan = planner.plan(k0, v, ref, ref.p)
        s = plan.sample(t)
        np.testing.assert_allclose(s.p, ref.p, atol=1e-12)
        np.testing.assert_allclose(s.dp, ref.dp, atol=1e-12)
        assert plan.slack.max() <= 1e-6 and plan.predicted_peak.max() <= 0.75 * BUDGET + 1e-9
        end = plan.sample((plan.end_sample - 1) * model.dt)
        assert np.linalg.norm(end.p - ref.p) < 3e-3 and np.linalg.norm(end.dp) < 0.02
        assert plan.sample((plan.end_sample + 5) * model.dt).p.tolist() == plan.end_point.tolist()


def test_a_plan_does_not_depend_on_the_arm_s_orientation(model):
    """Only theta2 - theta1 matters (no gravity): the same stop, rotated, is the rotated plan."""
    ctrl = TipController(model, load_config())
    planner = _planner(model, ctrl)
    kin = TwoLinkKinematics(model.L1, model.L2)
    ref = straight_line(0.5, 2.0).sample(1.0)
    jr = kin.joint_reference(ref)
    a = 0.4
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    v1 = model.state(theta=tuple(jr.theta), dtheta=tuple(jr.dtheta))
    v2 = model.state(theta=tuple(jr.theta + a), dtheta=tuple(jr.dtheta))
    ref2 = TipReference(R @ ref.p, R @ ref.dp, R @ ref.ddp)
    p1, p2 = planner.plan(1000, v1, ref, ref.p), planner.plan(1000, v2, ref2, ref2.p)
    for k in (1000, 1100, 1300, 1599):
        np.testing.assert_allclose(p2.sample(k * model.dt).p, R @ p1.sample(k * model.dt).p, atol=1e-9)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("deflection_budget", 1.5),
        ("deflection_budget", 0.0),
        ("stop_model_margin", 1.0),
        ("stop_method", "brake"),
        ("stop_horizon", 0.005),
        ("stop_block", 0.9),
        ("stop_coast_time", -0.01),
        ("lost_estimate_damping", [0.0, 1.0]),
    ],
)
def test_bad_stop_settings_name_the_key(key, value):
    with pytest.raises(ConfigError) as err:
        load_config({key: value})
    assert err.value.key == key


def test_suspend_at_requests_a_suspend_at_its_sample_only(model):
    ctrl = TipController(model, load_config({"suspend_at": 0.25}))
    v = model.state(theta=THETA0)
    modes = [ctrl.step(k * model.dt, v).mode for k in range(300)]
    assert modes.index(Mode.SUSPENDED) == 250 and ctrl.supervisor.suspend_count == 1
    never = TipController(model, load_config())
    assert all(never.step(k * model.dt, v).mode is Mode.TRACKING for k in range(300))


@pytest.mark.parametrize("relative", [0.0, 0.03, -0.04, math.pi - 0.02])
def test_a_stop_at_the_singular_arm_falls_back_to_the_usual_law(model, relative):
    """Stretched or folded (sin(theta2 - theta1) ~ 0): no tool-point plan; the law stops it, it says so.

    The planner refuses with StopUnavailable (its rigid inverse kinematics is singular there); the
    controller counts the stop in ``stops_unplanned``, notes why, and its step never raises.
    """
    ctrl = TipController(model, load_config())
    v = model.state(theta=(0.4, 0.4 + relative))
    with pytest.raises(ValueError, match="stretched or folded"):
        _planner(model, ctrl).plan(0, v, TipReference(model.tip_position(v), np.zeros(2), np.zeros(2)), None)
    outs = []
    for k in range(40):
        if k == 5:
            assert ctrl.set_suspend(True)[0]
        outs.append(ctrl.step(k * model.dt, v))
    assert ctrl.stops_unplanned == 1 and ctrl.stop_plan is None and ctrl._stop is None
    assert "no budgeted stop" in ctrl.stop_note and "stretched or folded" in ctrl.stop_note
    assert outs[-1].mode is Mode.SUSPENDED and all(np.all(np.isfinite(o.f)) for o in outs)


def test_predict_tells_a_gentle_reference_from_a_violent_one(model):
    """BudgetedStop.predict: the closed loop on a given reference, as the plans see it.

    At rest on its own reference the arm stays put (no deflection, no torque); at line speed a
    reference that jumps to rest (eq. 55 at full speed) is predicted far past the budget, which
    is why the stops are planned (and why a retract's own quintic is taken only when it keeps it).
    """
    from flexarm_controller.core.trajectory import FixedPoint

    ctrl = TipController(model, load_config())
    planner = _planner(model, ctrl)
    kin = TwoLinkKinematics(model.L1, model.L2)
    line = straight_line(0.5, 2.0)
    p0 = line.sample(0.0).p
    v_rest = model.state(theta=tuple(kin.inverse(p0)))
    peak, torque = planner.predict(0, v_rest, FixedPoint(p0))
    assert peak.max() < 1e-3 * BUDGET and torque < 1e-2  # (the linearisation is 0.05 rad off at most)
    ref = line.sample(1.0)
    jr = kin.joint_reference(ref)
    v_fast = model.state(theta=tuple(jr.theta), dtheta=tuple(jr.dtheta))
    peak, torque = planner.predict(1000, v_fast, FixedPoint(ref.p))
    assert peak.max() > 2 * BUDGET

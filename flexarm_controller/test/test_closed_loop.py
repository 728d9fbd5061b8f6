# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Closed loop offline on the flexarm_sim plant: tracking (section 6.1) and suspend control (section 6.2).

The plant is ``flexarm_sim.core.simulation.Plant`` as the scenarios run it: observation noise
V = 1e-8 I and process noise w ~ N(0, W dt) on the rate states (``process_noise_states="rates"``,
the forces gamma of eq. 12). With w on every state (``"all"``, G = I) the 3 mm target is out of
reach for any controller: that noise alone moves the uncontrolled tip by 15 mm (std) in 3 s,
and even the tip-optimal discrete LQR state feedback keeps 1.8 mm (std) at 11 N m torque
noise (issue #5 report). ``test_tracking_without_process_noise`` runs the noise-free plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from flexarm_controller.core.config import load_config
from flexarm_controller.core.controller import TipController
from flexarm_controller.core.design import PAPER_DELTA, PAPER_F, PAPER_Q
from flexarm_controller.core.supervisor import Mode

sim = pytest.importorskip("flexarm_sim.core.simulation")
model_mod = pytest.importorskip("flexarm_sim.core.model")
params_mod = pytest.importorskip("flexarm_sim.core.params")

THETA0 = (0.60, -0.72)  # section 6.1
#: every rule of the safety monitor switched off (core/safety.py: an infinite threshold)
SAFETY_OFF = {key: math.inf for key in ("envelope_radius", "divergence_time", "saturation_time", "nis_bound")}
IMPULSE = 0.1  # N s, issue #5 / nis_collision scenario
DURATION = 3.0


@pytest.fixture(scope="module")
def model():
    return model_mod.FlexArmModel(params_mod.load_params(), n_modes=2)


def _event_covariance(model):
    """Diagonal the ukf node adds to P(k|k) on a collision event (its default config)."""
    cfg = pytest.importorskip("flexarm_estimator.core.config")
    est = cfg.build_estimator(cfg.parse_settings(cfg.load_defaults()), model=model)
    return est.event_covariance


def closed_loop(model, ctrl, *, events=(), detect_k=None, ukf=None, monitor=None, process_noise=True, seed=0):
    """Run 3 s; the controller gets the true state, or the UKF estimate if ``ukf`` is given.

    ``detect_k``: sample at which a (true-event) collision is reported to the controller.
    ``monitor``: a flexarm_estimator CollisionMonitor fed with the UKF's r and NIS.
    Returns a dict of per-sample arrays.
    """
    plant = sim.Plant(
        model, seed=seed, process_noise=process_noise, observation_noise=True, process_noise_states="rates"
    )
    plant.reset(model.state(theta=THETA0))
    for ev in events:
        plant.schedule(ev)
    K = round(DURATION / model.dt)
    tip, ref, f, mode, est_tip = (np.zeros((K + 1, 2)), np.zeros((K + 1, 2)), np.zeros((K + 1, 2)), [], [])
    states = np.zeros((K + 1, model.n_state))
    f_prev = np.zeros(2)
    detections = []
    for k in range(K + 1):
        t = k * model.dt
        v = plant.state
        if ukf is not None:
            res = ukf.step(plant.measure(), f_prev)
            v_hat = res.x
            if monitor is not None and monitor(res.r, res.nis).event:
                detections.append(k)
                ctrl.notify_collision(t)
                # the estimator node's reaction (flexarm_estimator config event_covariance)
                ukf.P = ukf.P + np.diag(_event_covariance(model))
        else:
            v_hat = v
            if detect_k is not None and k == detect_k:
                detections.append(k)
                ctrl.notify_collision(t)
        out = ctrl.step(t, v_hat)
        tip[k], ref[k], f[k], states[k] = model.tip_position(v), out.reference, out.f, v
        est_tip.append(model.tip_position(v_hat))
        mode.append(out.mode)
        if k < K:
            plant.step(out.f)
            f_prev = out.f
    err = np.linalg.norm(tip - ref, axis=1)
    return dict(
        tip=tip,
        ref=ref,
        f=f,
        mode=mode,
        err=err,
        est_tip=np.array(est_tip),
        detections=detections,
        ctrl=ctrl,
        v=states,
    )


def summary(run) -> str:
    e = run["err"]
    return (
        f"RMS {1e3 * math.sqrt(np.mean(e**2)):.3f} mm, max {1e3 * e.max():.3f} mm, "
        f"final {1e3 * e[-1]:.4f} mm, peak |tau| {np.abs(run['f']).max(axis=0)} N m"
    )


def assert_tracks(run):
    e = run["err"]
    rms = math.sqrt(np.mean(e**2))
    assert rms <= 3e-3, summary(run)
    assert e[-1] <= 1e-3, summary(run)
    # the reference really went from (D, 0) to (0, D)
    np.testing.assert_allclose(run["ref"][0], [0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(run["ref"][-1], [0.0, 0.5], atol=1e-12)


@pytest.mark.parametrize("linearization", ["start", "zero"])
def test_tracking_with_true_state(model, linearization):
    ctrl = TipController(model, load_config({"linearization": linearization}))
    run = closed_loop(model, ctrl)
    print(f"\ntrue state, linearization {linearization}: {summary(run)}")
    assert_tracks(run)
    assert ctrl.saturated_commands == 0
    assert all(md is Mode.TRACKING for md in run["mode"])


@pytest.mark.parametrize("seed", [1, 2])
def test_tracking_with_other_noise_seeds(model, seed):
    ctrl = TipController(model, load_config())
    run = closed_loop(model, ctrl, seed=seed)
    print(f"\ntrue state, seed {seed}: {summary(run)}")
    assert_tracks(run)


def test_tracking_without_process_noise(model):
    ctrl = TipController(model, load_config())
    run = closed_loop(model, ctrl, process_noise=False)
    print(f"\ntrue state, no process noise: {summary(run)}")
    assert_tracks(run)


def test_papers_gains_do_not_track(model):
    """Finding behind the defaults: the paper's q, F, delta lag the line by centimetres."""
    over = {f"q{i + 1}": float(q) for i, q in enumerate(PAPER_Q)}
    over.update(F=PAPER_F, delta=PAPER_DELTA)
    ctrl = TipController(model, load_config(over))
    assert ctrl.sampled_radius > 1.0  # F/delta = 2: reaching dynamics beyond the sampling rate
    run = closed_loop(model, ctrl)
    print(f"\npaper's gains, true state: {summary(run)}")
    assert math.sqrt(np.mean(run["err"] ** 2)) > 10e-3
    assert TipController(model, load_config()).sampled_radius < 1.0


def test_tracking_with_the_ukf(model):
    ukf_mod = pytest.importorskip("flexarm_estimator.core.ukf")
    ukf = ukf_mod.FlexArmUKF(model, v0=model.state(theta=THETA0))
    ctrl = TipController(model, load_config())
    run = closed_loop(model, ctrl, ukf=ukf)
    print(f"\nUKF estimate: {summary(run)}")
    assert_tracks(run)


@pytest.fixture(scope="module")
def collision_runs(model):
    """Section 6.2 runs (impulse on link 1, x = 0.15 m, t_c = 1 s, 0.1 N s), computed once.

    0.1 N s is the impulse of issue #5 and of the nis_collision scenario; paper_collision
    (0.5 N s) and hard_collision (1.0 N s) are in ``hard_hit_runs``.

    The impulse acts at the end of step 999 -> 1000; y(1001) is the first sample that shows
    it (design.md), so a detector can fire at k = 1001 at the earliest. "true1"/"true5": the
    true event reported 1 ms / 5 ms (the slowest detection the issue allows) after t_c, the
    controller fed by the true state; "ukf": UKF estimate and its NIS detector.
    """
    cache = {}

    def get(name):
        if name not in cache:
            imp = sim.Impulse(link=1, position=0.15, time=1.0, impulse=IMPULSE)
            ctrl = TipController(model, load_config())
            if name == "ukf":
                ukf_mod = pytest.importorskip("flexarm_estimator.core.ukf")
                det_mod = pytest.importorskip("flexarm_estimator.core.detectors")
                ukf = ukf_mod.FlexArmUKF(model, v0=model.state(theta=THETA0))
                monitor = det_mod.CollisionMonitor(method="nis", dt=model.dt)
                run = closed_loop(model, ctrl, events=[imp], ukf=ukf, monitor=monitor)
            else:
                run = closed_loop(model, ctrl, events=[imp], detect_k=1000 + int(name[4:]))
            assert run["detections"], f"{name}: no detection"
            run["k_det"] = run["detections"][0]
            hold = run["ctrl"].hold_position
            run["hold"] = hold
            run["dist"] = np.linalg.norm(run["tip"] - hold, axis=1)
            k0 = run["k_det"] + round(0.5 / model.dt)
            print(
                f"\n{name}: detection at k = {run['k_det']}, hold ({hold[0]:.4f}, {hold[1]:.4f}) m, "
                f"tip distance from it after t_d + 0.5 s: max {1e3 * run['dist'][k0:].max():.2f} mm, "
                f"final {1e3 * run['dist'][-1]:.3f} mm; peak |tau| {np.abs(run['f']).max(axis=0)} N m"
            )
            cache[name] = run
        return cache[name]

    return get


SCENARIOS = ["true1", "true5", "ukf"]


@pytest.mark.parametrize("name", SCENARIOS)
def test_suspend_holds_the_detected_tip(collision_runs, model, name):
    """Eq. (54): the hold point is the tip of the last estimate before the firing sample."""
    run = collision_runs(name)
    k_det = run["k_det"]
    if name == "ukf":
        assert 1001 <= k_det <= 1005, k_det
    else:
        assert run["detections"] == [k_det]
    # the hold-point rule of core/hold_point.py (the onset is not reported here)
    np.testing.assert_allclose(run["hold"], run["est_tip"][k_det - 1], atol=1e-12)
    assert all(md is Mode.TRACKING for md in run["mode"][:k_det])
    assert all(md is Mode.SUSPENDED for md in run["mode"][k_det:])
    assert np.linalg.norm(run["ref"][-1] - np.array([0.0, 0.5])) > 0.1  # the line would have gone on


@pytest.mark.parametrize("detect", [1, "ukf"])
def test_budgeted_stop_leaves_the_path_smoothly_and_rests_at_the_hold_point(model, detect):
    """An in-range hit (0.05 N s, link 1 at 0.15 m, full line speed): no reference step, eq. (55) after.

    The arm coasts ``stop_coast_time`` (the reference goes on along the line), the planned stop's
    reference starts on the line and rests at the hold point after the stop's end (a short quintic
    closes the plan's last millimetre); the beams stay within the deflection budget (the hit alone:
    ~2.5 %). (Not with the true state reported 5 ms late: the tracking law fed with the true state
    reacts to the hit at the torque limit for those 5 samples and bends beam 1 to 12 % itself.)
    """
    ctrl = TipController(model, load_config())
    imp = sim.Impulse(link=1, position=0.15, time=1.0, impulse=0.05)
    if detect == "ukf":
        ukf_mod = pytest.importorskip("flexarm_estimator.core.ukf")
        det_mod = pytest.importorskip("flexarm_estimator.core.detectors")
        ukf = ukf_mod.FlexArmUKF(model, v0=model.state(theta=THETA0))
        monitor = det_mod.CollisionMonitor(method="nis", dt=model.dt)
        run = closed_loop(model, ctrl, events=[imp], ukf=ukf, monitor=monitor)
    else:
        run = closed_loop(model, ctrl, events=[imp], detect_k=1000 + detect)
    assert run["detections"] and ctrl.stops_planned == 1 and ctrl.stops_out_of_range == 0
    k_det = run["detections"][0]
    steps = np.linalg.norm(np.diff(run["ref"][k_det - 50 :], axis=0), axis=1)
    assert steps.max() < 1e-3, steps.max()  # the line's own step is 0.66 mm per sample
    hold = ctrl.hold_position
    k_end = k_det + round((ctrl.cfg.stop_coast_time + ctrl.cfg.stop_horizon) / model.dt)
    np.testing.assert_allclose(
        run["ref"][k_end + 200 :], np.broadcast_to(hold, run["ref"][k_end + 200 :].shape)
    )
    assert np.linalg.norm(run["ref"][k_end] - hold) < 5e-3
    dist = np.linalg.norm(run["tip"] - hold, axis=1)
    assert dist[k_det + 500 :].max() <= 3e-3
    from flexarm_sim.core.beam_range import BeamRange

    peak = max(float(BeamRange(model)(v)[0].max()) for v in run["v"][k_det:])
    assert peak <= ctrl.cfg.deflection_budget, peak


def test_torque_limit_stop_freezes_the_reference_at_the_detected_tip(model):
    """stop_method torque_limit: eq. (55) literally, the reference at the hold point from t_d on."""
    ctrl = TipController(model, load_config(overrides={"stop_method": "torque_limit"}))
    imp = sim.Impulse(link=1, position=0.15, time=1.0, impulse=IMPULSE)
    run = closed_loop(model, ctrl, events=[imp], detect_k=1001)
    hold = ctrl.hold_position
    np.testing.assert_allclose(run["ref"][1001:], np.broadcast_to(hold, run["ref"][1001:].shape))
    dist = np.linalg.norm(run["tip"] - hold, axis=1)
    assert dist[1501:].max() <= 5e-3


@pytest.mark.parametrize("name", SCENARIOS)
def test_suspend_comes_to_rest_at_the_hold_point(collision_runs, name):
    run = collision_runs(name)
    assert run["dist"][-200:].max() <= 5e-3  # within 5 mm over the last 0.2 s of the run


@pytest.mark.parametrize("name", SCENARIOS)
def test_suspend_holds_within_5_mm_from_half_a_second_after_detection(collision_runs, model, name):
    run = collision_runs(name)
    k0 = run["k_det"] + round(0.5 / model.dt)
    assert run["dist"][k0:].max() <= 5e-3


def test_resume_after_suspend_reaches_the_goal(model):
    """Suspend at 1 s (request), resume at 1.9 s: no reference jump, the tip ends at (0, D).

    A resume during the budgeted stop (1.0 to 1.6 s: stop_horizon, then 0.2 s settling on the
    target) is refused.
    """
    ctrl = TipController(model, load_config())
    plant = sim.Plant(model, seed=0, process_noise=False, observation_noise=False)
    plant.reset(model.state(theta=THETA0))
    refs, errs = [], []
    K = round(4.0 / model.dt)
    for k in range(K + 1):
        t = k * model.dt
        if k == 1000:
            assert ctrl.set_suspend(True)[0]
        if k == 1500:
            ok, msg = ctrl.set_suspend(False)
            assert not ok and "still stopping" in msg, msg
        if k == 1900:
            ok, msg = ctrl.set_suspend(False)
            assert ok, msg
        out = ctrl.step(t, plant.state)
        refs.append(out.reference)
        errs.append(np.linalg.norm(model.tip_position(plant.state) - out.reference))
        if k < K:
            plant.step(out.f)
    refs = np.array(refs)
    jumps = np.linalg.norm(np.diff(refs, axis=0), axis=1)
    # suspend: the stop's reference starts on the line (no step); resume: the re-planned path
    # starts at the held point (quintic); everywhere the per-sample motion of the laws
    assert jumps[999] < 1e-3 and jumps[1899] < 1e-7
    assert jumps.max() < 1e-3
    np.testing.assert_allclose(refs[-1], [0.0, 0.5], atol=1e-12)
    errs = np.array(errs)
    print(
        f"\nresume test: max error {1e3 * errs.max():.2f} mm (the stop at 1 s overshoots), "
        f"max over the last 1 s {1e3 * errs[3000:].max():.3f} mm, final {1e3 * errs[-1]:.4f} mm"
    )
    assert errs[-1] < 1e-3
    assert errs[3000:].max() < 3e-3  # the resumed motion is tracked again (3 mm: the tracking target)


@pytest.fixture(scope="module")
def hard_hit_runs(model):
    """Hits on link 1 at x = 0.15 m, t_c = 1 s, UKF in the loop, detector as in the scenarios.

    ``get(impulse, law="lqr", recovery=True)`` -> (run, max tip distance from the hold point
    from t_d + 0.5 s on, in m). |impulse| >= 0.5 N s uses the paper's r(k) > 1e-7 (as
    paper_collision, 0.5 N s, and hard_collision, 1.0 N s), smaller ones the NIS test.
    ``law``: suspend_law ("lqr": tool-point hold LQR, "smc": law (53) on the suspend
    hyperplane); ``recovery=False`` switches the SMC's recovery hyperplane off.
    These runs compare the suspend laws themselves, so the safety monitor (core/safety.py) is
    off where it would end them in STOPPED: a 1 N s hit (beyond the model's range: beam 1 bent
    by ~38 % of l1) takes the tool ~0.15 m from the hold point (envelope), and the SMC suspend
    law stays at the torque limit for 0.6-1.8 s and its excursion grows again after 0.3 s
    (saturation, divergence). The default configuration (hold LQR, 0.5 N s) runs with it on.
    """
    cache = {}
    ukf_mod = pytest.importorskip("flexarm_estimator.core.ukf")
    det_mod = pytest.importorskip("flexarm_estimator.core.detectors")

    def get(impulse, law="lqr", recovery=True, seed=0):
        key = (impulse, law, recovery, seed)
        if key not in cache:
            ov = {"suspend_law": law}
            safety_on = abs(impulse) < 1.0 and law == "lqr"
            if not safety_on:
                ov.update(SAFETY_OFF)
            if not recovery:
                ov["suspend_recovery_sigma"] = [0.0, 0.0]
            ctrl = TipController(model, load_config(overrides=ov))
            ukf = ukf_mod.FlexArmUKF(model, v0=model.state(theta=THETA0))
            method = "paper" if abs(impulse) >= 0.5 else "nis"
            monitor = det_mod.CollisionMonitor(method=method, dt=model.dt)
            imp = sim.Impulse(link=1, position=0.15, time=1.0, impulse=impulse)
            run = closed_loop(model, ctrl, events=[imp], ukf=ukf, monitor=monitor, seed=seed)
            assert run["detections"], f"{impulse} N s: no detection"
            k_det = run["detections"][0]
            assert run["ctrl"].safety_stops == 0, run["ctrl"].stop_reason
            dist = np.linalg.norm(run["tip"] - run["ctrl"].hold_position, axis=1)
            run["k_det"], run["dist"], run["recovery_samples"] = k_det, dist, ctrl.recovery_samples
            hold_max = float(dist[k_det + round(0.5 / model.dt) :].max())
            print(
                f"\n{impulse:+.1f} N s, {law}, recovery {recovery}, seed {seed}: detection ({method}) at "
                f"k = {k_det}, max distance from the hold point after t_d + 0.5 s {1e3 * hold_max:.2f} mm, "
                f"final {1e3 * dist[-1]:.2f} mm, recovery samples {ctrl.recovery_samples}"
            )
            cache[key] = (run, hold_max)
        return cache[key]

    return get


@pytest.mark.parametrize("impulse,seed", [(0.5, 0), (-0.5, 0), (0.5, 3), (-0.5, 3)])
def test_paper_collision_hit_is_held_within_5_mm(hard_hit_runs, impulse, seed):
    """paper_collision (0.5 N s, r(k) > 1e-7): detected at k = 1001, held within 5 mm (hold LQR)."""
    run, hold_max = hard_hit_runs(impulse, seed=seed)
    assert run["k_det"] == 1001
    assert hold_max <= 5e-3
    assert run["dist"][-1] <= 2e-3


@pytest.mark.parametrize("impulse", [1.0, -1.0])
def test_hard_hit_is_held_by_the_hold_lqr(hard_hit_runs, impulse):
    """hard_collision (1.0 N s): the hold LQR keeps the tip within ~8 mm (the SMC: 14-27 mm)."""
    run, hold_max = hard_hit_runs(impulse)
    _smc_run, smc_max = hard_hit_runs(impulse, law="smc")
    assert run["k_det"] == 1001
    assert hold_max <= 0.012
    assert hold_max < 0.75 * smc_max
    assert run["dist"][-1] <= 3e-3


@pytest.mark.parametrize("impulse", [0.5, 1.0])
def test_hold_lqr_beats_the_smc_suspend(hard_hit_runs, impulse):
    """The same hit, the paper's law (53) on the suspend hyperplane + recovery (suspend_law smc)."""
    _run, lqr_max = hard_hit_runs(impulse)
    run, smc_max = hard_hit_runs(impulse, law="smc")
    assert run["recovery_samples"] > 0
    assert smc_max <= (0.035 if impulse == 1.0 else 0.2)  # bounded (27 mm / ~100 mm), far from 5 mm
    assert lqr_max < 0.5 * smc_max


def test_hard_hit_throws_the_tip_without_the_recovery_hyperplane(hard_hit_runs):
    """SMC suspend without the recovery: the clipped suspend law saturates and the tip is thrown."""
    _run, hold_max = hard_hit_runs(1.0, law="smc", recovery=False)
    assert hold_max > 0.1


def test_second_beam_mode_bounds_the_hold_of_a_1_Ns_hit(model):
    """Why hard_collision is not held within 5 mm: the 42 Hz mode's amplitude and its fastest decay.

    After a 1 N s hit at x = 0.15 m on link 1 (arm at rest at the reference of t = 1 s), the
    second coupled mode carries ~6 mm of tool-point amplitude; with both motors at 20 N m no
    torque takes more than ~3 mm/s off it, so > 4 mm of it remain at t_d + 0.5 s whatever the
    law. At 0.5 N s half the amplitude, and the bound leaves room for 5 mm.
    """
    from flexarm_controller.core.hold import second_mode_decay_bound

    ctrl = TipController(model, load_config())
    _ref, jr, _veq = ctrl.reference(1.0)
    v0 = model.state(theta=tuple(jr.theta))
    out = {}
    for s0 in (0.5, 1.0):
        v = model.apply_impulse(v0, 1, 0.15, s0)
        amp, rate = second_mode_decay_bound(model, v0, v, (20.0, 20.0), 42.4)
        out[s0] = (amp, rate)
        print(f"\n{s0} N s: 42.4 Hz mode tip amplitude {1e3 * amp:.2f} mm, decay ≤ {1e3 * rate:.2f} mm/s")
    amp1, rate1 = out[1.0]
    assert 4e-3 < amp1 < 8e-3 and rate1 < 4e-3
    assert amp1 - 0.5 * rate1 > 4e-3  # left at t_d + 0.5 s at best
    assert out[0.5][0] == pytest.approx(0.5 * amp1, rel=1e-6)  # linear in the impulse
    assert out[0.5][0] - 0.5 * out[0.5][1] < 2.5e-3

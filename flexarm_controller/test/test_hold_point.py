# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Hold point (X_c, Y_c) of eq. (54) from the last estimate before the impact (core/hold_point.py).

Closed loop with the UKF pipeline of the ukf node (conftest.py): the hold point is compared
with the plant's ground-truth tip at the impact. An impulse at t_c = t_k acts in the step
k-1 -> k (design.md), so v(k) already carries the velocity jump and tip(v(k)) is the tip at
the impact (positions do not jump).

Before this rule the hold point was the tip of the firing sample's a-posteriori estimate:
10.8 mm off on paper_collision (0.5 N s, link 1 at 0.15 m), 49 mm for 0.5 N s on link 2 at
0.12 m, 9.4 mm for 0.1 N s on link 2 at 0.10 m (measured).
"""

from __future__ import annotations

import numpy as np
import pytest
from flexarm_controller.core.config import load_config
from flexarm_controller.core.controller import TipController
from flexarm_controller.core.hold_point import EstimateHistory
from flexarm_controller.core.supervisor import Mode

sim = pytest.importorskip("flexarm_sim.core.simulation")

#: (link, x m, t_c s, impulse N s, detector): deflection <= ~5 % of the link (max_x |u_i| / l_i);
#: "oracle": the NIS detector does not see this hit (link 1 at 0.25 m: NIS ~ 7 at 0.1 N s, it
#: needs 0.3 N s, 10 % deflection), so the event is reported at k_c + 1 with the onset, as the
#: estimator would report a detected one.
CASES = [
    (1, 0.10, 1.0, 0.1, "nis"),
    (1, 0.20, 1.0, 0.1, "nis"),
    (1, 0.25, 1.0, 0.1, "oracle"),
    (2, 0.08, 1.2, 0.02, "nis"),
    (2, 0.15, 1.2, -0.02, "nis"),
    (2, 0.20, 1.2, 0.02, "nis"),
]


@pytest.mark.parametrize(("link", "x", "t_c", "s0", "det"), CASES)
def test_hold_point_is_the_true_tip_at_the_impact(
    arm_model, run_loop, beam_deflection, link, x, t_c, s0, det
):
    m = arm_model
    k_c = round(t_c / m.dt)
    ctrl = TipController(m, load_config())
    oracle = (k_c + 1, t_c) if det == "oracle" else None
    run = run_loop(
        m,
        ctrl,
        duration=t_c + 1.3,
        events=[sim.Impulse(link=link, position=x, time=t_c, impulse=s0)],
        oracle=oracle,
    )
    # the hit's own deflection (the suspension of the arm moving at up to 0.66 m/s bends beam 1
    # by ~14 % whatever the hit): its free response from rest at the configuration of the hit
    v = m.apply_impulse(m.state(theta=tuple(run.v[k_c][m.idx_theta])), link, x, s0)
    free = [v := m.step(v, np.zeros(2)) for _ in range(150)]
    defl = beam_deflection(m, np.array(free)).max(axis=0)
    assert defl[link - 1] <= 0.06, defl  # within the model's small-deflection range
    assert run.detections, "not detected"
    k_d, onset = run.detections[0]
    assert k_c + 1 <= k_d <= k_c + 3, k_d
    hit = run.tip[k_c]  # ground truth at the impact
    hold = ctrl.hold_position
    err_hold = float(np.linalg.norm(hold - hit))
    old = float(np.linalg.norm(run.est_tip[k_d] - hit))  # the firing sample's estimate (old rule)
    dist = np.linalg.norm(run.tip - hit, axis=1)
    late = float(dist[k_d + round(0.5 / m.dt) :].max())
    print(
        f"\nlink {link} x = {x} m, {s0} N s ({det}, k_d = {k_d}, onset {onset:.4f} s): deflection "
        f"{100 * defl[link - 1]:.1f} %; hold point {1e3 * err_hold:.2f} mm from the true tip at the impact "
        f"(firing-sample estimate: {1e3 * old:.2f} mm); tool from t_d + 0.5 s within {1e3 * late:.2f} mm; "
        f"max excursion {1e3 * dist[k_d:].max():.1f} mm"
    )
    assert err_hold <= 1e-3
    assert late <= 5e-3
    assert all(md is Mode.SUSPENDED for md in run.mode[k_d:]) and ctrl.safety_stops == 0
    # eq. (55) once the budgeted stop (core/stop.py) has ended and settled on the hold point
    cfg = ctrl.cfg
    k_rest = k_d + round((cfg.stop_coast_time + cfg.stop_horizon + 0.2) / m.dt) + 1
    np.testing.assert_allclose(run.ref[k_rest:], np.broadcast_to(hold, run.ref[k_rest:].shape))


def test_unknown_onset_uses_the_sample_before_the_firing_one(arm_model, run_loop):
    """estimated_time = the stamp (no isolation): the estimate of k_d - 1, still within 1 mm here."""
    m = arm_model
    ctrl = TipController(m, load_config())
    run = run_loop(
        m,
        ctrl,
        duration=1.1,
        events=[sim.Impulse(link=1, position=0.1, time=1.0, impulse=0.1)],
        oracle=(1001, 1.001),
    )
    np.testing.assert_allclose(ctrl.hold_position, run.est_tip[1000], atol=1e-12)
    assert np.linalg.norm(ctrl.hold_position - run.tip[1000]) <= 1e-3


# -- the rule and its fallbacks on a synthetic history ---------------------------------------
@pytest.fixture
def moving(arm_model):
    """History of an arm turning at 1 rad/s about joint 1 (rigid), samples 0..99, no torque."""
    m = arm_model
    hist = EstimateHistory(m)
    for k in range(100):
        hist.record(k, m.state(theta=(0.5 + 1e-3 * k, -0.5), dtheta=(1.0, 0.0)))
        hist.record_torque(k, np.zeros(2))
    return m, hist


def test_rule_before_onset_with_prediction(moving):
    m, hist = moving
    hp = hist.hold_point(60, 57e-3)  # fired at 60, onset 57: estimate of 56 predicted to t = 57 ms
    assert hp.source == "before-onset" and hp.k_used == 56 and hp.t_point == pytest.approx(0.057)
    exact = m.tip_position(m.step(hist._v[56], np.zeros(2)))
    np.testing.assert_allclose(hp.point, exact, atol=1e-12)
    assert np.linalg.norm(hp.point - hist.tip(56)) > 1e-4  # the prediction moved it (1 rad/s)
    hp = hist.hold_point(60, 0.060)  # onset not earlier than the firing sample: unknown
    assert hp.k_used == 59 and hp.t_point == pytest.approx(0.059)
    np.testing.assert_allclose(hp.point, hist.tip(59), atol=1e-15)
    assert hist.hold_point(60, None).k_used == 59
    assert hist.hold_point(60, float("nan")).k_used == 59


def test_rule_fallbacks(moving, arm_model):
    m, hist = moving
    for k in range(50, 57):  # a gap of rejected estimates before the onset
        del hist._v[k]
    hp = hist.hold_point(60, 0.057)
    assert hp.source == "gap" and hp.k_used == 49
    exact = m.tip_position(m.step(hist._v[49], np.zeros(2), dt=8e-3, substeps=8))  # 49 -> 57 ms
    np.testing.assert_allclose(hp.point, exact, atol=1e-9)
    for k in range(30, 50):  # now no estimate within max_gap = 20 samples before the onset
        del hist._v[k]
    hp = hist.hold_point(60, 0.057)
    assert hp.source == "firing-sample" and hp.k_used == 60
    empty = EstimateHistory(arm_model, size=8)
    assert empty.hold_point(5, None) is None
    for k in range(20, 30):
        empty.record(k, hist._v[k])
    assert len(empty._v) == 8  # bounded
    hp = empty.hold_point(25, 0.001)  # onset long before the oldest kept sample: the firing sample
    assert hp.source == "firing-sample" and hp.k_used == 25
    hp = empty.hold_point(40, 0.001)  # neither: the last estimate
    assert hp.source == "last" and hp.k_used == 29


def test_warmup_loads_the_kernels_the_hold_point_prediction_steps_with():
    """The kernels the first collision's hold-point prediction steps with are loaded by warmup().

    The smc node calls ``TipController.warmup()`` at start-up, so that prediction (model.step)
    does not pay numba's start-up inside its sample.
    """
    from flexarm_sim.core.model import FlexArmModel
    from flexarm_sim.core.params import load_params

    model = FlexArmModel(load_params(), n_modes=2)  # a fresh model: no kernel loaded yet
    assert not isinstance(model._fk, tuple)
    ctrl = TipController(model, load_config())
    assert ctrl.warmup() is True
    assert isinstance(model._fk, tuple)  # the compiled (rk4, rhs, constants) the prediction uses
    rk4 = model._fk[0]
    n_sigs = len(rk4.signatures)
    hist = EstimateHistory(model, max_gap=2)
    v = model.state(theta=(0.6, -0.72))
    hist.record(10, v)
    hist.record_torque(10, np.array([0.1, -0.1]))
    assert hist.hold_point(12, 11.4 * model.dt) is not None
    assert len(rk4.signatures) == n_sigs  # the prediction ran on the warmed specialization

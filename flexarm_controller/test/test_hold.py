# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Tool-point hold LQR of the SUSPENDED mode (core/hold.py) and its configuration."""

from __future__ import annotations

import numpy as np
import pytest
from flexarm_controller.core.config import ConfigError, load_config
from flexarm_controller.core.controller import TipController
from flexarm_controller.core.hold import (
    TipHoldLQR,
    higher_mode_rate_indices,
    tip_jacobian,
    tip_velocity_jacobian,
)
from flexarm_controller.core.supervisor import Mode

model_mod = pytest.importorskip("flexarm_sim.core.model")
params_mod = pytest.importorskip("flexarm_sim.core.params")
sim = pytest.importorskip("flexarm_sim.core.simulation")

WEIGHTS = dict(
    tip_position_weight=1e6,
    tip_velocity_weight=1e3,
    higher_mode_rate_weight=100.0,
    state_weight=1e-3,
    torque_weight=10.0,
)


@pytest.fixture(scope="module")
def model():
    return model_mod.FlexArmModel(params_mod.load_params(), n_modes=2)


def test_tip_jacobian_matches_finite_differences(model):
    v0 = model.state(theta=(0.3, -0.2), u=[1e-3, -2e-4, 5e-4, 1e-4])
    J = tip_jacobian(model, v0)
    h = 1e-7
    fd = np.stack(
        [
            (model.tip_position(v0 + h * e) - model.tip_position(v0 - h * e)) / (2 * h)
            for e in np.eye(model.n_state)
        ],
        axis=1,
    )
    np.testing.assert_allclose(J, fd, atol=1e-7)
    assert np.all(J[:, model.idx_du] == 0.0) and np.all(J[:, model.idx_dtheta] == 0.0)


def test_tip_velocity_rows_give_the_tip_velocity(model):
    """J_v v = d(tip)/dt for a small motion from rest (chain rule through the rates)."""
    v0 = model.state(theta=(0.3, -0.2))
    Jv = tip_velocity_jacobian(model, v0)
    rates = model.state(dtheta=(0.1, -0.05), du=[1e-3, 2e-3, -1e-3, 5e-4])
    h = 1e-6
    pos_step = np.zeros(model.n_state)
    pos_step[model.idx_theta] = rates[model.idx_dtheta] * h
    pos_step[model.idx_u] = rates[model.idx_du] * h
    fd = (model.tip_position(v0 + pos_step) - model.tip_position(v0)) / h
    np.testing.assert_allclose(Jv @ rates, fd, rtol=1e-5, atol=1e-10)


def test_higher_mode_rate_indices(model):
    idx = higher_mode_rate_indices(model)
    du = np.arange(model.n_state)[model.idx_du]
    assert idx == [int(du[1]), int(du[3])]  # du_12, du_22 for N = 2


def test_hold_lqr_is_stable_and_scales_at_the_limit(model):
    v0 = model.state(theta=(0.594, -0.719))
    law = TipHoldLQR(model, v0, torque_limit=(20.0, 20.0), **WEIGHTS)
    assert law.spectral_radius < 1.0
    small = np.zeros(model.n_state)
    small[model.idx_theta] = [1e-4, -1e-4]
    out = law(small)
    assert not out.saturated and np.allclose(out.f, -law.K @ small)
    big = 1e4 * small
    out = law(big)
    assert out.saturated and np.max(np.abs(out.f)) == pytest.approx(20.0)
    # scaled as a vector: same direction as the unsaturated command
    np.testing.assert_allclose(out.f / np.linalg.norm(out.f), out.f_raw / np.linalg.norm(out.f_raw))


@pytest.mark.parametrize(
    "key,value",
    [
        ("state_weight", 0.0),
        ("torque_weight", -1.0),
        ("tip_position_weight", float("nan")),
        ("higher_mode_rate_weight", -5.0),
    ],
)
def test_hold_lqr_rejects_bad_weights_naming_them(model, key, value):
    w = dict(WEIGHTS, **{key: value})
    with pytest.raises(ValueError, match=f"hold_{key}"):
        TipHoldLQR(model, model.state(theta=(0.594, -0.719)), **w)


def test_config_names_the_bad_hold_key():
    with pytest.raises(ConfigError) as ei:
        load_config(overrides={"suspend_law": "pid"})
    assert ei.value.key == "suspend_law"
    with pytest.raises(ConfigError) as ei:
        load_config(overrides={"hold_torque_weight": 0.0})
    assert ei.value.key == "hold_torque_weight"
    assert load_config().suspend_law == "lqr"


def test_suspend_law_switch(model):
    """lqr: the hold law acts while SUSPENDED only; smc: no hold law (the paper's law 53).

    The suspend law holds from the first suspended sample with stop_method torque_limit; with
    the budgeted stop both follow the stop's reference with the hold LQR first (test_stop.py).
    """
    old_stop = {"stop_method": "torque_limit"}
    lqr = TipController(model, load_config(overrides=old_stop))
    smc = TipController(model, load_config(overrides={"suspend_law": "smc", **old_stop}))
    assert lqr.hold_law is not None and smc.hold_law is None
    v = model.state(theta=(0.60, -0.72))
    a, b = lqr.step(0.0, v), smc.step(0.0, v)
    np.testing.assert_allclose(a.f, b.f)  # TRACKING: the same law (53)
    assert lqr.set_suspend(True)[0] and smc.set_suspend(True)[0]
    v2 = model.state(theta=(0.601, -0.72))
    a, b = lqr.step(0.001, v2), smc.step(0.001, v2)
    assert a.mode is Mode.SUSPENDED
    _ref, _jr, v_eq = lqr.reference(0.001)
    np.testing.assert_allclose(a.f_raw, -lqr.hold_law.K @ (v2 - v_eq))
    assert not np.allclose(a.f_raw, b.f_raw)


def test_hold_without_a_hit_stays_within_a_millimetre(model):
    """A suspend request during the motion, UKF-free, true state with plant noise: < 1 mm after 0.5 s."""
    ctrl = TipController(model, load_config())
    plant = sim.Plant(
        model, seed=1, process_noise=True, observation_noise=False, process_noise_states="rates"
    )
    plant.reset(model.state(theta=(0.60, -0.72)))
    dist = []
    for k in range(2001):
        if k == 1000:
            assert ctrl.set_suspend(True)[0]
        out = ctrl.step(k * model.dt, plant.state)
        if k >= 1000:
            dist.append(np.linalg.norm(model.tip_position(plant.state) - ctrl.hold_position))
        plant.step(out.f)
    assert max(dist[500:]) < 1e-3, max(dist[500:])

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""A contact is stopped at once, an impulse coasts first (contact_onset_time, issue #23).

The estimator's onset (CollisionEvent.estimated_time) of a contact lies well before its detection
(the force grew from zero: flexarm_estimator core/onset.py); an impulse's onset is the sample
before it. The controller, on the true state here, gets either at a time of the motion no
scenario names and plans its stop with or without the coast.
"""

from __future__ import annotations

import numpy as np
import pytest
from flexarm_controller.core.config import load_config
from flexarm_controller.core.controller import TipController

sim = pytest.importorskip("flexarm_sim.core.simulation")
model_mod = pytest.importorskip("flexarm_sim.core.model")
params_mod = pytest.importorskip("flexarm_sim.core.params")

THETA0 = (0.60, -0.72)


@pytest.fixture(scope="module")
def model():
    return model_mod.FlexArmModel(params_mod.load_params(), n_modes=2)


def _stop_after(model, lead_s: float, k_d: int, **over):
    """The stop job the controller starts for a collision detected at k_d with its onset lead_s before."""
    ctrl = TipController(model, load_config(overrides=over))
    plant = sim.Plant(model, seed=k_d, process_noise_states="rates")
    plant.reset(model.state(theta=THETA0))
    for k in range(k_d + 2):
        t = k * model.dt
        if k == k_d:
            ok, msg = ctrl.notify_collision(t, t - lead_s)
            assert ok, msg
        out = ctrl.step(t, plant.state)
        plant.step(out.f)
    job = ctrl._stop
    assert job is not None
    return job.coast_until - job.k_start, ctrl.last_message


@pytest.mark.parametrize("k_d", [731, 1187])
def test_a_contact_is_not_coasted_an_impulse_is(model, k_d):
    cfg = load_config()
    coast = round(cfg.stop_coast_time / model.dt)
    assert coast > 0
    on = {"contact_onset_time": 0.008}
    assert _stop_after(model, 0.025, k_d, **on)[0] == 0  # onset 25 ms before: a contact
    assert _stop_after(model, 0.002, k_d, **on)[0] == coast  # 2 ms: an impulse
    assert _stop_after(model, 0.025, k_d, contact_onset_time=0.0)[0] == coast  # off: every one coasts


def test_contact_onset_time_is_checked():
    with pytest.raises(Exception, match="contact_onset_time"):
        load_config(overrides={"contact_onset_time": -1.0})
    assert np.isfinite(load_config().contact_onset_time)

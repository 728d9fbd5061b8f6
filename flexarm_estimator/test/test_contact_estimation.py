# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Filter process noise on the rates, and the covariance re-opened during a contact (issue #10).

The plant is flexarm_sim's Plant with its default noise (w on the rate states only) and, where
a contact is needed, a post (flexarm_sim.core.contact.Obstacle) that a constant hub torque turns
beam 1 into; the estimator is built from the ukf node's parameters (``build_estimator``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from flexarm_estimator.core import config as ecfg
from flexarm_estimator.core.assembler import ReadySample
from flexarm_sim.core import simulation as sim
from flexarm_sim.core.contact import Obstacle
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params

THETA0 = (0.60, -0.72)


@pytest.fixture(scope="module")
def model() -> FlexArmModel:
    return FlexArmModel(load_params(), n_modes=2)


def _estimator(model, **over):
    values = ecfg.load_defaults()
    values.update(detector="nis", **over)
    return ecfg.build_estimator(ecfg.parse_settings(values), model=model)


def _run(model, est, torque, samples, obstacle=None, seed=0):
    """Open loop: torque(k) applied; returns (NIS, contact force, event samples) per sample."""
    obstacles = (obstacle,) if obstacle else ()
    plant = sim.Plant(model, seed=seed, process_noise_states="rates", obstacles=obstacles)
    plant.reset(model.state(theta=THETA0))
    nis, force, events = np.zeros(samples), np.zeros(samples), []
    f = np.zeros(2)
    for k in range(samples):
        torques = (f,) if k else ()
        sample = ReadySample(k * 1_000_000, plant.measure(), torques, ("command",) * len(torques), k == 0)
        e = est.process(sample)
        nis[k], force[k] = e.result.nis, plant.contact_force
        if e.monitor.event:
            events.append(k)
        f = np.asarray(torque(k), dtype=float)
        plant.step(f)
    return nis, force, events


def _post_ahead_of_beam1(x: float = 0.15, gap_rad: float = 0.08) -> Obstacle:
    a = THETA0[0] + gap_rad  # 0.15 m * sin(0.08) = 12 mm from the axis: ~1.5 mm gap at r_eff = 10.5 mm
    return Obstacle(x=x * math.cos(a), y=x * math.sin(a), radius=0.01)


def test_process_noise_on_the_rates_only(model):
    s = ecfg.parse_settings({**ecfg.load_defaults(), "process_noise_states": "rates"})
    q = np.diag(ecfg.process_noise_covariance(s, model))
    W = s.process_noise_intensity * model.dt
    assert np.all(q[model.idx_du] == W) and np.all(q[model.idx_dtheta] == W)
    assert np.all(q[model.idx_u] == 0.0) and np.all(q[model.idx_theta] == 0.0)
    s_all = ecfg.parse_settings(ecfg.load_defaults())
    assert s_all.process_noise_states == "all"  # the paper's W (its r(k) > 1e-7 needs it)
    assert np.allclose(ecfg.process_noise_covariance(s_all, model), W * np.eye(model.n_state))
    with pytest.raises(ecfg.ParameterError, match="process_noise_states"):
        ecfg.parse_settings({**ecfg.load_defaults(), "process_noise_states": "positions"})


def test_rates_noise_makes_the_nis_chi_square(model):
    """The plant's noise model in the filter: mean NIS ~ m = 4; the paper's W on every state: ~1."""
    hold = lambda k: (0.0, 0.0)  # noqa: E731
    means = {}
    for states in ("rates", "all"):
        nis, _, _ = _run(model, _estimator(model, process_noise_states=states), hold, 2500)
        means[states] = float(nis[100:].mean())
    assert 3.5 < means["rates"] < 4.6, means
    assert means["all"] < 2.0, means


def test_contact_is_seen_in_a_few_samples_with_rates_noise(model):
    """Beam 1 turned slowly (~4 cm/s) into a post: NIS sees it in ~6 samples (rates), ~70 (all)."""
    push = lambda k: (0.3, 0.0)  # noqa: E731
    delay = {}
    for states in ("rates", "all"):
        est = _estimator(model, process_noise_states=states)
        nis, force, events = _run(model, est, push, 400, _post_ahead_of_beam1())
        k0 = int(np.flatnonzero(force > 0)[0])
        assert not [k for k in events if k < k0], (states, events, k0)  # no event before the contact
        delay[states] = (events[0] - k0) if events else math.inf
    assert delay["rates"] <= 10, delay
    assert delay["all"] > 5 * delay["rates"], delay


def test_covariance_stays_open_while_the_contact_lasts(model):
    """reopen_while_detected: P re-opened through the contact; the episode ends once the NIS is quiet."""
    push = lambda k: (0.3, 0.0) if k < 250 else (-0.6, 0.0)  # noqa: E731  # press, then pull away
    runs = {}
    for reopen in (False, True):
        est = _estimator(model, process_noise_states="rates", reopen_while_detected=reopen)
        nis, force, events = _run(model, est, push, 600, _post_ahead_of_beam1())
        runs[reopen] = (est, nis, force, events)
    est, nis, force, events = runs[True]
    assert events and est.reopened_samples > 10, est.reopened_samples
    assert not est._episode  # released (pulled away) and quiet: no re-opening any more
    in_contact = np.flatnonzero(force > 0)
    k_off = int(in_contact[-1])
    # with the covariance re-opened the filter follows the arm through the contact; without, its
    # NIS runs away while the contact lasts
    window = slice(events[0] + 5, k_off)
    assert np.median(runs[True][1][window]) < 100.0, np.median(runs[True][1][window])
    assert np.median(runs[False][1][window]) > 10 * np.median(runs[True][1][window])
    assert runs[False][0].reopened_samples == 0

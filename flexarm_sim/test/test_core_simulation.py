# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Plant, events and the offline loop of flexarm_sim.core.simulation (design.md timing rules)."""

from __future__ import annotations

import numpy as np
import pytest
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params
from flexarm_sim.core.simulation import ContactForce, Impulse, Plant, SimResult, simulate


@pytest.fixture(scope="module")
def model():
    return FlexArmModel(load_params(), n_modes=2)


def zero(k, t, y):
    return (0.0, 0.0)


def v0(model):
    return model.state(theta=(0.60, -0.72))


def test_plant_is_deterministic_for_a_seed(model):
    a = simulate(model, 0.2, v0(model), zero, seed=3)
    b = simulate(model, 0.2, v0(model), zero, seed=3)
    c = simulate(model, 0.2, v0(model), zero, seed=4)
    np.testing.assert_array_equal(a.v, b.v)
    np.testing.assert_array_equal(a.y, b.y)
    assert np.abs(a.v - c.v).max() > 1e-6 and np.abs(a.y - c.y).max() > 1e-6
    assert isinstance(a, SimResult)
    assert a.t.shape == (201,) and a.v.shape == (201, 12) and a.y.shape == (201, 4)
    assert a.f.shape == (201, 2) and a.tip.shape == (201, 2) and a.event_flags.shape == (201,)
    np.testing.assert_allclose(a.t[[0, 100, 200]], [0.0, 0.1, 0.2])


def test_noise_free_plant_is_the_model_step_and_reset_restarts(model):
    plant = Plant(model, seed=0, process_noise=False, observation_noise=False)
    plant.reset(v0(model))
    v = v0(model)
    f = np.array([0.05, -0.02])
    for _ in range(50):
        assert plant.step(f) is False
        v = model.step(v, f)
    np.testing.assert_array_equal(plant.state, v)
    np.testing.assert_array_equal(plant.measure(), model.observe(v))
    assert plant.k == 50 and abs(plant.t - 0.05) < 1e-15
    plant.reset(v0(model))
    assert plant.k == 0 and np.array_equal(plant.state, v0(model))


def test_noise_statistics_are_w_dt_and_v(model):
    plant = Plant(model, seed=1)
    plant.reset(v0(model))
    n = 1500
    w = np.empty((n, model.n_state))
    eta = np.empty((n, 4))
    for k in range(n):
        v = plant.state
        eta[k] = plant.measure() - model.observe(v)
        assert np.array_equal(plant.measure(), eta[k] + model.observe(v))  # one draw per sample
        plant.step((0.0, 0.0))
        w[k] = plant.state - model.step(v, (0.0, 0.0))  # w(k) ~ N(0, W dt), G = I
    var_w = w.var(axis=0)
    np.testing.assert_allclose(var_w, 1e-5 * 1e-3, rtol=0.15)
    np.testing.assert_allclose(eta.var(axis=0), 1e-8, rtol=0.15)
    assert np.abs(np.corrcoef(w[:, :4].T) - np.eye(4)).max() < 0.1


def test_impulse_at_1s_acts_in_the_step_ending_at_k1000(model):
    ev = Impulse(link=1, position=0.15, time=1.0, impulse=0.1)
    base = simulate(model, 1.01, v0(model), zero, seed=0)
    hit = simulate(model, 1.01, v0(model), zero, events=[ev], seed=0)
    assert np.flatnonzero(hit.event_flags).tolist() == [1000]
    # Same noise streams: identical up to and including y(1000) (y depends on positions only).
    np.testing.assert_array_equal(hit.y[:1001], base.y[:1001])
    np.testing.assert_array_equal(hit.v[:1000], base.v[:1000])
    assert np.abs(hit.v[1000] - base.v[1000]).max() > 1e-3  # the velocities jumped at t = 1 s
    assert np.abs(hit.y[1001, 0] - base.y[1001, 0]) > 1e-4  # first visible in y(1001)
    np.testing.assert_array_equal(hit.v[1000, model.idx_u], base.v[1000, model.idx_u])


def test_impulse_off_the_grid_splits_the_step(model):
    plant = Plant(model, process_noise=False, observation_noise=False)
    plant.reset(v0(model))
    plant.schedule(Impulse(link=2, position=0.2, time=0.0123, impulse=-0.05))
    f = np.array([0.1, 0.0])
    for _ in range(12):
        assert not plant.step(f)
    v = plant.state
    assert plant.step(f)
    # Reference: integrate to t_c, jump, integrate the rest of the step.
    w = model.step(v, f, dt=0.3e-3)
    w = model.apply_impulse(w, 2, 0.2, -0.05)
    w = model.step(w, f, dt=0.7e-3)
    np.testing.assert_allclose(plant.state, w, rtol=1e-12, atol=1e-15)
    assert plant.events == ()


def test_contact_force_acts_only_in_its_window(model):
    plant = Plant(model, process_noise=False, observation_noise=False)
    plant.reset(v0(model))
    plant.schedule(ContactForce(link=1, position=0.15, start=0.0105, end=0.0205, force=2.0))
    flags = [plant.step((0.0, 0.0)) for _ in range(21)]
    v_end = plant.state
    flags += [plant.step((0.0, 0.0)) for _ in range(9)]
    assert [k + 1 for k, a in enumerate(flags) if a] == list(range(11, 22))
    # Force x duration = 0.02 N s along +n1: the contact point moves that way, and the joint
    # momenta (no elastic force acts on theta) gain J^T 0.02 on theta (an impulse's jump).
    free = simulate(model, 0.021, v0(model), zero, process_noise=False, observation_noise=False)
    J = model.contact_jacobian(v_end, 1, 0.15)
    speed = J @ model.split(v_end)[1]  # velocity of the contact point along n1
    assert speed > 0.01 and abs(J @ model.split(free.v[-1])[1]) < 1e-9
    dp = model.generalized_momentum(v_end) - model.generalized_momentum(free.v[-1])
    np.testing.assert_allclose(dp[4:], 0.02 * J[4:], rtol=1e-3, atol=1e-7)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"link": 3, "position": 0.1, "time": 1.0, "impulse": 0.1}, "link"),
        ({"link": True, "position": 0.1, "time": 1.0, "impulse": 0.1}, "link"),
        ({"link": 1, "position": 0.0, "time": 1.0, "impulse": 0.1}, "position"),
        ({"link": 1, "position": float("nan"), "time": 1.0, "impulse": 0.1}, "position"),
        ({"link": 1, "position": 0.1, "time": -0.1, "impulse": 0.1}, "time"),
        ({"link": 1, "position": 0.1, "time": 1.0, "impulse": "big"}, "impulse"),
    ],
)
def test_bad_impulse_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        Impulse(**kwargs)


def test_schedule_checks_against_the_model(model):
    plant = Plant(model)
    with pytest.raises(ValueError, match="^position:"):
        plant.schedule(Impulse(link=1, position=0.35, time=1.0, impulse=0.1))  # L1 = 0.34 m
    with pytest.raises(ValueError, match="^position:"):
        plant.schedule(Impulse(link=2, position=0.30, time=1.0, impulse=0.1))  # L2 = 0.29 m
    plant.schedule(Impulse(link=2, position=0.29, time=1.0, impulse=0.1))  # the tool point is allowed
    with pytest.raises(ValueError, match="^end:"):
        ContactForce(link=1, position=0.1, start=0.5, end=0.5, force=1.0)
    plant.step((0.0, 0.0))
    with pytest.raises(ValueError, match="^time:"):
        plant.schedule(Impulse(link=1, position=0.1, time=0.001, impulse=0.1))  # already at t = 1 ms
    with pytest.raises(ValueError, match="^substeps:"):
        Plant(model, substeps=0)


def test_controller_sees_each_sample_and_its_torque_is_held(model):
    calls = []

    def ctrl(k, t, y):
        calls.append((k, t, y.copy()))
        return (0.01 * k, 0.0)

    res = simulate(model, 0.01, v0(model), ctrl, process_noise=False, observation_noise=False)
    assert [c[0] for c in calls] == list(range(11))
    np.testing.assert_allclose([c[1] for c in calls], np.arange(11) * 1e-3)
    np.testing.assert_array_equal(np.stack([c[2] for c in calls]), res.y)
    np.testing.assert_allclose(res.f[:, 0], 0.01 * np.arange(11))
    np.testing.assert_allclose(res.v[5], model.step(res.v[4], res.f[4]))


def test_six_modes_need_substeps_and_run_stably():
    m = FlexArmModel(load_params(), 6)
    plant = Plant(m, substeps=None, process_noise=True)
    assert plant.substeps == m.stable_substeps() >= 2
    plant.reset(m.state(theta=(0.6, -0.72)))
    for _ in range(300):
        plant.step((0.0, 0.0))
    assert np.all(np.isfinite(plant.state)) and np.abs(plant.state[m.idx_u]).max() < 0.05

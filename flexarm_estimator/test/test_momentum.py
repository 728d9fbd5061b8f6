# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The generalized-momentum observer (core/momentum.py): its rigid model, its theory, its parameters.

The observer's own model is the rigid two-link arm. These tests simulate it independently of the
observer's code (Lagrange's equations with M(θ) from the shared model and ∂M/∂θ by central
differences; RK4 at 0.25 ms), with random torques, arm poses, hit links, positions, times and seeds:

* collision-free, the residual is zero-mean (noise-free: tiny against a hit's; with the
  potentiometers' noise: its mean within the batch-means error of zero);
* at a hit, the residual's integral steps by the impulse's joint projection Jᵀ s0 (its theory:
  ṙ = K_O (τ_ext − r)), and the observer's isolation names the link (and on link 2 the position).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from flexarm_estimator.core.config import ParameterError, build_estimator, parse_settings
from flexarm_estimator.core.detectors import CollisionMonitor
from flexarm_estimator.core.momentum import MomentumError, MomentumObserver, RigidArm
from flexarm_sim.core.factory import build_model

DT = 1e-3


@pytest.fixture(scope="module")
def model():
    return build_model("", dt=DT, n_modes=2)


@pytest.fixture(scope="module")
def rigid(model):
    return RigidArm.from_model(model)


def test_rigid_block_is_the_shared_models_at_straight_beams(model, rigid):
    rng = np.random.default_rng(11)
    jt = slice(model.n_q - 2, model.n_q)
    for _ in range(20):
        v = np.zeros(model.n_state)
        v[-2:] = rng.uniform(-math.pi, math.pi, 2)
        np.testing.assert_allclose(rigid.mass(v[-2:]), model.mass_matrix(v)[jt, jt], rtol=1e-10, atol=1e-14)
        for link, reach in ((1, model.L1), (2, model.L2)):
            x = float(rng.uniform(0.02, reach))
            s0 = float(rng.uniform(-0.2, 0.2))
            want = model.contact_jacobian(v, link, x)[jt] * s0
            np.testing.assert_allclose(rigid.joint_impulse(v[-2:], link, x, s0), want, rtol=1e-10, atol=1e-15)


def _simulate_rigid(rigid, seed: int, hit: tuple[int, float, float, float] | None, noise: float = 0.0):
    """The rigid arm under smooth random torques (RK4, 4 substeps a sample): (y, applied torque)."""
    rng = np.random.default_rng(seed)
    K = 2000
    th = rng.uniform(-1.0, 1.0, 2)
    w = rng.uniform(-0.5, 0.5, 2)
    amp, freq, ph = rng.uniform(0.05, 0.4, 2), rng.uniform(0.5, 4.0, 2), rng.uniform(0, 2 * math.pi, 2)
    h = 1e-6

    def mass(q):
        return rigid.mass(q)

    def acc(q, dq, f):
        M = mass(q)
        dM = [(mass(q + h * e) - mass(q - h * e)) / (2 * h) for e in np.eye(2)]  # ∂M/∂θ_j
        Mdot = sum(dM[j] * dq[j] for j in range(2))
        dT = np.array([0.5 * dq @ dM[j] @ dq for j in range(2)])
        return np.linalg.solve(M, f @ rigid.Qf + dT - Mdot @ dq)

    ys, fs = np.zeros((K + 1, 4)), np.zeros((K + 1, 2))
    for k in range(K + 1):
        ys[k, 2:] = th + noise * rng.standard_normal(2)
        if k == K:
            break
        f = amp * np.sin(2 * math.pi * freq * k * DT + ph)
        sub = DT / 4
        for j in range(4):
            if hit is not None and k == hit[3] and j == 2:  # mid-interval: the impulse of eq. (5)
                w = w + np.linalg.solve(mass(th), rigid.joint_impulse(th, hit[0], hit[1], hit[2]))
            s = np.r_[th, w]

            def rhs(s, f=f):
                return np.r_[s[2:], acc(s[:2], s[2:], f)]

            k1 = rhs(s)
            k2 = rhs(s + 0.5 * sub * k1)
            k3 = rhs(s + 0.5 * sub * k2)
            k4 = rhs(s + sub * k3)
            s = s + sub / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            th, w = s[:2], s[2:]
        fs[k + 1] = f
    return ys, fs


def _residuals(rigid, ys, fs, **kw):
    obs = MomentumObserver(rigid, DT, **kw)
    return np.array([obs.step(ys[k], None if k == 0 else fs[k]).residual for k in range(len(ys))]), obs


@pytest.mark.parametrize("seed", [3, 17])
def test_zero_mean_on_its_own_model_without_collision(rigid, seed):
    ys, fs = _simulate_rigid(rigid, seed, None)
    R, _ = _residuals(rigid, ys, fs)
    clean = np.abs(R[50:]).max(axis=0)
    # against what a small hit gives: 0.01 N s at 0.1 m is 1e-3 N m s, K_O times that at its peak
    assert clean.max() < 0.02 * 300.0 * 1e-3, clean
    ys, fs = _simulate_rigid(rigid, seed, None, noise=1e-4)  # the potentiometers' sigma
    R, _ = _residuals(rigid, ys, fs)
    batches = R[101:].reshape(19, 100, 2).mean(axis=1)  # batch means (the residual is correlated)
    m, se = batches.mean(axis=0), batches.std(axis=0, ddof=1) / math.sqrt(len(batches))
    assert np.all(np.abs(m) < 4.0 * se + 1e-12), (m, se)
    assert np.all(R[100:].std(axis=0) > 0.0)


@pytest.mark.parametrize(
    "seed, link, frac, s0, k_hit",
    [(5, 1, 0.55, 0.05, 700), (6, 2, 0.35, -0.02, 1100), (7, 2, 0.9, 0.03, 433), (8, 1, 0.97, -0.04, 1500)],
)
def test_steps_by_the_impulses_joint_projection(rigid, model, seed, link, frac, s0, k_hit):
    x = frac * (model.L1 if link == 1 else model.L2)
    ys, fs = _simulate_rigid(rigid, seed, (link, x, s0, k_hit))
    R, obs = _residuals(rigid, ys, fs)
    th = ys[k_hit, 2:]
    want = rigid.joint_impulse(th, link, x, s0)
    # ∫ r dt over 40 ms: 12 / K_O, and 7 time constants 1 / (2 pi 50 Hz) of the velocity filter
    seen = R[k_hit + 1 : k_hit + 41].sum(axis=0) * DT
    before = R[k_hit - 40 : k_hit + 1].sum(axis=0) * DT
    scale = float(np.abs(want).max())
    # the rest is the model error of the filtered differentiation (M(θ) and the Coriolis terms
    # evaluated on filtered angles): a few per mille of the torques
    np.testing.assert_allclose(seen, want, atol=0.03 * scale)
    assert np.abs(before).max() < 0.03 * scale
    got_link, pos, imp = obs.isolate(R[k_hit + 1 : k_hit + 21], th)
    assert got_link == link
    if link == 2:
        assert abs(pos - x) < 0.1 * x and abs(imp - s0) < 0.1 * abs(s0)
    else:
        assert math.isnan(pos) and math.isnan(imp)


def test_statistic_is_the_largest_scaled_joint_residual(rigid):
    ys, fs = _simulate_rigid(rigid, 21, (2, 0.2, 0.03, 900))
    obs = MomentumObserver(rigid, DT, scale=(0.3, 0.05))
    for k in range(len(ys)):
        out = obs.step(ys[k], None if k == 0 else fs[k])
        assert out.statistic == pytest.approx(max(abs(out.residual[0]) / 0.3, abs(out.residual[1]) / 0.05))


def test_bad_parameters_name_the_key(rigid):
    for kw, key in (
        ({"gain": 0.0}, "momentum_gain"),
        ({"velocity_bandwidth": 600.0}, "momentum_velocity_bandwidth"),
        ({"scale": (0.1,)}, "momentum_scale"),
        ({"scale": (0.1, -1.0)}, "momentum_scale"),
        ({"link2_ratio": math.nan}, "momentum_link2_ratio"),
    ):
        with pytest.raises(MomentumError, match=key):
            MomentumObserver(rigid, DT, **kw)
    for values, key in (
        ({"momentum_scale": [0.1]}, "momentum_scale"),
        ({"momentum_scale": [0.1, 0.0]}, "momentum_scale"),
        ({"momentum_velocity_bandwidth": 500.0}, "momentum_velocity_bandwidth"),
        ({"momentum_threshold": 0.0}, "momentum_threshold"),
    ):
        with pytest.raises(ParameterError) as err:
            parse_settings(values)
        assert err.value.key == key


def test_the_estimator_runs_it_where_asked_and_its_events_latch(model):
    assert build_estimator(parse_settings({})).momentum is None  # off by default: no cost
    assert build_estimator(parse_settings({"momentum_observer": True})).momentum is not None
    est = build_estimator(parse_settings({"detector": "momentum", "momentum_threshold": 3.0}))
    assert est.momentum is not None and est.monitor.method == "momentum"
    mon = CollisionMonitor(method="momentum", momentum_threshold=2.0, dt=DT, rearm_time=0.005)
    events = [mon(0.0, 1.0, s).event for s in (0.5, 2.5, 3.0, 0.1, 0.1, 0.1, 0.1, 0.1, 2.1)]
    assert events == [False, True, False, False, False, False, False, False, True]
    assert mon.threshold == 2.0 and mon(0.0, 0.0, 1.0).selected is not None

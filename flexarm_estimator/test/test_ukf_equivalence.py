# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The project's UKF equals stock filterpy (per-point fx = model.step, hx = C x, Q = Q_d, R = V).

1000 samples of the flexarm_sim Plant with torques and one collision; both
filters see the same y(k) and f(k−1); estimates and covariances agree to 1e-9
relative (‖a − b‖_max / ‖b‖_max at every sample).
"""

from __future__ import annotations

import numpy as np
import pytest
from estimator_helpers import REST, default_P0
from filterpy.kalman import JulierSigmaPoints, UnscentedKalmanFilter
from flexarm_estimator.core.ukf import FilterError, FlexArmUKF


def _record(model, K: int, seed: int = 11):
    """y(k), k = 0..K−1, and the torque applied over [t_k, t_{k+1}) of an open-loop torque profile."""
    from flexarm_sim.core.simulation import Impulse, Plant

    plant = Plant(model, seed=seed, process_noise=True, observation_noise=True)
    plant.reset(model.state(theta=REST))
    plant.schedule(Impulse(link=1, position=0.15, time=0.5, impulse=0.1))
    ys, fs = [], []
    for k in range(K):
        ys.append(plant.measure())
        t = k * model.dt
        f = np.array([0.3 * np.sin(2 * np.pi * 2.0 * t), -0.1 * np.cos(2 * np.pi * 3.0 * t)])
        fs.append(f)
        plant.step(f)
    return np.array(ys), np.array(fs)


def _stock(model, v0, P0, kappa):
    ukf = UnscentedKalmanFilter(
        dim_x=model.n_state,
        dim_z=4,
        dt=model.dt,
        hx=lambda x: model.C @ x,
        fx=lambda x, dt, f: model.step(x, f),
        points=JulierSigmaPoints(model.n_state, kappa=kappa),
    )
    ukf.x = v0.copy()
    ukf.P = P0.copy()
    ukf.Q = model.process_noise_cov()
    ukf.R = model.observation_noise_cov()
    return ukf


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize(("kappa", "K"), [(0, 1000), (1, 150)])
def test_equals_stock_filterpy_over_1000_steps_with_a_collision(model, kappa, K):
    ys, fs = _record(model, K)
    v0, P0 = model.state(theta=REST), default_P0(model)
    ours = FlexArmUKF(model, kappa=kappa, v0=v0, P0=P0)
    ref = _stock(model, v0, P0, kappa)
    worst_x = worst_P = 0.0
    nis_ours, nis_ref = [], []
    for k in range(K):
        res = ours.step(ys[k], fs[k - 1] if k else None)
        if k == 0:  # update only: filterpy's update needs the points of (v̂0, P0)
            ref.sigmas_f = ref.points_fn.sigma_points(ref.x, ref.P)
        else:
            ref.predict(f=fs[k - 1])
        ref.update(ys[k])
        worst_x = max(worst_x, _rel(res.x, ref.x))
        worst_P = max(worst_P, _rel(res.P, ref.P))
        nis_ours.append(res.nis)
        nis_ref.append(float(ref.y @ ref.SI @ ref.y))
        np.testing.assert_allclose(res.innovation, ref.y, rtol=0, atol=1e-9 * np.max(np.abs(ref.y)) + 1e-18)
    assert worst_x <= 1e-9, worst_x
    assert worst_P <= 1e-9, worst_P
    np.testing.assert_allclose(nis_ours, nis_ref, rtol=1e-6)
    if K > 505:  # the collision at 0.5 s is in the data: the filters were compared through it
        assert max(nis_ours[501:506]) > 100.0


def test_propagated_points_variant_matches_the_paper_sums(model):
    """``update_points='propagated'``: eqs. (27)-(30) summed over X_i(k|k−1) (no Q_d in P_yy)."""
    ys, fs = _record(model, 50)
    v0, P0 = model.state(theta=REST), default_P0(model)
    ukf = FlexArmUKF(model, v0=v0, P0=P0, update_points="propagated")
    ukf.step(ys[0])
    for k in range(1, 50):
        sig = ukf.sigma_points(ukf.x, ukf.P)
        Xp = np.array([model.step(s, fs[k - 1]) for s in sig])  # eq. (24), one point at a time
        W = ukf.Wm
        xm = W @ Xp
        Y = Xp @ model.C.T
        ym = W @ Y
        Pyy = (Y - ym).T @ np.diag(W) @ (Y - ym) + model.observation_noise_cov()
        Pvy = (Xp - xm).T @ np.diag(W) @ (Y - ym)
        P = (Xp - xm).T @ np.diag(W) @ (Xp - xm) + model.process_noise_cov()
        K = Pvy @ np.linalg.inv(Pyy)
        x_expected = xm + K @ (ys[k] - ym)
        P_expected = P - K @ Pyy @ K.T
        res = ukf.step(ys[k], fs[k - 1])
        assert _rel(res.x, x_expected) <= 1e-9
        assert _rel(res.P, P_expected) <= 1e-9
        np.testing.assert_allclose(res.S, Pyy, rtol=1e-9)


def test_negative_centre_weight_kappa_is_allowed_but_must_keep_n_plus_kappa_positive(model):
    ukf = FlexArmUKF(model, kappa=3 - model.n_state)
    assert ukf.Wm[0] == pytest.approx((3 - 12) / 3)  # W0 = -3, eq. (19)
    with pytest.raises(FilterError, match="kappa"):
        FlexArmUKF(model, kappa=-model.n_state)
    with pytest.raises(FilterError, match="kappa"):
        FlexArmUKF(model, kappa=0.5)


def test_weights_are_filterpys_julier_weights(model):
    ukf = FlexArmUKF(model, kappa=2)
    n = model.n_state
    assert ukf.Wm[0] == pytest.approx(2 / (n + 2))  # eq. (19)
    np.testing.assert_allclose(ukf.Wm[1:], 1 / (2 * (n + 2)))  # eqs. (21), (23)
    assert ukf.Wm.sum() == pytest.approx(1.0)

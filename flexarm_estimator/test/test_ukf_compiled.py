# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The compiled UKF (``implementation="compiled"``, numba) against stock filterpy and the Python path.

Stock filterpy: ``UnscentedKalmanFilter`` + ``JulierSigmaPoints``, per-point ``fx = model.step``,
``hx = C x``, Q = Q_d, R = V; for ``update_points="propagated"`` its predict without the final
redraw of the sigma points (its update then sums over X_i(k|k−1), the paper read literally).
Estimates and covariances agree to 1e-9 relative (‖a − b‖_max / ‖b‖_max) at every sample, over
random torques, initial states, P0, κ and N = 1, 2, 3; repair, roll-back and the counters are
those of the Python path.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from estimator_helpers import REST, default_P0, make_model
from filterpy.kalman import JulierSigmaPoints, UnscentedKalmanFilter, unscented_transform
from flexarm_estimator.core import ukf_compiled
from flexarm_estimator.core.ukf import FilterError, FlexArmUKF

TOL = 1e-9


@pytest.fixture(scope="module")
def models():
    return {1: make_model(1), 2: make_model(2), 3: make_model(3)}


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300))


def _random_case(model, K: int, seed: int):
    """Random rest pose, initial offset, SPD P0, torques (held per sample) and y(k) of a noisy plant."""
    from flexarm_sim.core.simulation import Impulse, Plant

    rng = np.random.default_rng(seed)
    n = model.n_state
    theta = np.asarray(REST) + rng.uniform(-0.5, 0.5, 2)
    v_true = model.state(theta=theta)
    plant = Plant(model, seed=seed, process_noise=True, observation_noise=True)
    plant.reset(v_true)
    plant.schedule(Impulse(link=1 + seed % 2, position=0.15, time=0.4 * K * model.dt, impulse=0.05))
    A = rng.normal(size=(n, n))
    P0 = default_P0(model) * rng.uniform(0.5, 2.0) + 1e-9 * (A @ A.T) / n
    v0 = v_true + rng.normal(size=n) * np.sqrt(np.diag(P0))
    fs = rng.normal(scale=0.3, size=(K, 2))
    ys = np.empty((K, 4))
    for k in range(K):
        ys[k] = plant.measure()
        plant.step(fs[k])
    return v0, P0, ys, fs


def _stock(model, v0, P0, kappa):
    ref = UnscentedKalmanFilter(
        dim_x=model.n_state,
        dim_z=4,
        dt=model.dt,
        hx=lambda x: model.C @ x,
        fx=lambda x, dt, f: model.step(x, f),
        points=JulierSigmaPoints(model.n_state, kappa=kappa),
    )
    ref.x, ref.P = v0.copy(), P0.copy()
    ref.Q, ref.R = model.process_noise_cov(), model.observation_noise_cov()
    return ref


def _stock_predict(ref, f, propagated: bool) -> None:
    if not propagated:
        ref.predict(f=f)  # filterpy: the update redraws points from (x̂, P)
        return
    ref.compute_process_sigmas(ref._dt, ref.fx, f=f)  # filterpy's predict without its redraw
    ref.x, ref.P = unscented_transform(ref.sigmas_f, ref.Wm, ref.Wc, ref.Q)


CASES = [  # (N, kappa, update_points, samples, seed)
    (2, 0, "redraw", 400, 1),
    (2, 0, "propagated", 200, 2),
    (2, 2, "redraw", 120, 3),
    (2, 3 - 12, "redraw", 60, 4),  # W0 = −3: the textbook κ = 3 − n
    (2, 1, "propagated", 120, 5),
    (1, 0, "redraw", 150, 6),
    (1, 3, "propagated", 100, 7),
    (3, 0, "redraw", 100, 8),
    (3, 1, "propagated", 80, 9),
]


@pytest.mark.parametrize(("N", "kappa", "points", "K", "seed"), CASES)
def test_compiled_equals_stock_filterpy(models, N, kappa, points, K, seed):
    model = models[N]
    v0, P0, ys, fs = _random_case(model, K, seed)
    ukf = FlexArmUKF(model, kappa=kappa, v0=v0, P0=P0, update_points=points, implementation="compiled")
    py = FlexArmUKF(model, kappa=kappa, v0=v0, P0=P0, update_points=points, implementation="python")
    assert ukf.implementation == "compiled" and py.implementation == "python"
    ref = _stock(model, v0, P0, kappa)
    worst = {"x": 0.0, "P": 0.0, "nu": 0.0, "S": 0.0, "nis": 0.0, "py": 0.0}
    for k in range(K):
        f = fs[k - 1] if k else None
        if k % 3 == 2:  # predict() + update() (the estimator's calls) as well as step()
            ukf.predict(f)
            res = ukf.update(ys[k])
        else:
            res = ukf.step(ys[k], f)
        res_py = py.step(ys[k], f)
        if k == 0:  # update only: filterpy's update needs the points of (v̂0, P0)
            ref.sigmas_f = ref.points_fn.sigma_points(ref.x, ref.P)
        else:
            _stock_predict(ref, f, points == "propagated")
        ref.update(ys[k])
        worst["x"] = max(worst["x"], _rel(res.x, ref.x))
        worst["P"] = max(worst["P"], _rel(res.P, ref.P))
        worst["nu"] = max(worst["nu"], _rel(res.innovation, ref.y))
        worst["S"] = max(worst["S"], _rel(res.S, ref.S))
        worst["nis"] = max(worst["nis"], abs(res.nis - ref.y @ ref.SI @ ref.y) / (ref.y @ ref.SI @ ref.y))
        for name in ("x", "P", "x_prior", "y_pred", "innovation", "S", "gain", "residual"):
            worst["py"] = max(worst["py"], _rel(getattr(res, name), getattr(res_py, name)))
        assert res.r == pytest.approx(res_py.r, rel=1e-7, abs=1e-30)
        assert res.nis == pytest.approx(res_py.nis, rel=TOL)
        assert (res.k, res.predicted) == (res_py.k, res_py.predicted) == (k, k > 0)
        np.testing.assert_allclose(res.residual, ys[k] - model.C @ res.x, rtol=0, atol=1e-12)
    assert max(worst.values()) <= TOL, worst
    assert ukf.covariance_repairs == py.covariance_repairs == 0
    assert ukf.numerical_failures == py.numerical_failures == 0


def _pair(model, **kw):
    v0 = model.state(theta=REST)
    kw.setdefault("P0", default_P0(model))
    return (FlexArmUKF(model, v0=v0, implementation=impl, **kw) for impl in ("compiled", "python"))


def _same(a: FlexArmUKF, b: FlexArmUKF) -> None:
    assert (a.k, a._has_prior, a.covariance_repairs, a.numerical_failures) == (
        b.k,
        b._has_prior,
        b.covariance_repairs,
        b.numerical_failures,
    )
    assert _rel(a.x, b.x) <= TOL and _rel(a.P, b.P) <= TOL


@pytest.mark.parametrize("use_step", [True, False])
def test_repair_of_an_indefinite_P_is_the_python_paths(model, use_step):
    ukf, py = _pair(model)
    y0 = model.observe(ukf.x)
    U, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(12, 12)))
    w = np.full(12, 1e-8)
    w[3] = -1e-10
    for u in (ukf, py):
        u.step(y0)
        u.P = (U * w) @ U.T  # one negative eigenvalue, as rounding could leave it
        if use_step:
            u.step(y0, np.array([0.1, -0.05]))
        else:
            u.predict(np.array([0.1, -0.05]))
    _same(ukf, py)
    assert ukf.covariance_repairs == 1
    assert np.linalg.eigvalsh(ukf.P).min() > 0
    for _ in range(5):  # and on from there
        ukf.step(y0, np.zeros(2))
        py.step(y0, np.zeros(2))
    _same(ukf, py)


@pytest.mark.parametrize("use_step", [True, False])
def test_non_finite_predict_is_rolled_back_and_counted(model, use_step):
    for u in _pair(model):
        y0 = model.observe(u.x)
        u.step(y0)
        x, P, k = u.x.copy(), u.P.copy(), u.k
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the numpy path overflows loudly
            with pytest.raises(FloatingPointError, match="predict"):
                if use_step:
                    u.step(y0, np.array([1e300, -1e300]))  # finite torque, overflowing RK4
                else:
                    u.predict(np.array([1e300, -1e300]))
        assert u.numerical_failures == 1 and u.k == k
        np.testing.assert_array_equal(u.x, x)
        np.testing.assert_array_equal(u.P, P)
        res = u.step(y0, np.zeros(2))  # the filter goes on from the kept estimate
        assert res.k == k + 1 and np.all(np.isfinite(res.x))


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning")  # the numpy path's NIS overflows loudly
def test_failed_updates_keep_the_prior_like_the_python_path(model):
    ukf, py = _pair(model)
    y0 = model.observe(ukf.x)
    for u in (ukf, py):
        u.step(y0)
        with pytest.raises(FloatingPointError, match="not finite|non-finite"):
            u.step(np.full(4, 1e200), np.zeros(2))  # NIS overflows: the update is rolled back
    _same(ukf, py)
    assert ukf.numerical_failures == 1 and ukf._has_prior and ukf.k == 1
    V = ukf.V
    for u in (ukf, py):
        u.V = -np.eye(4)  # P_yy not positive definite
        with pytest.raises(FloatingPointError, match="P_yy"):
            u.update(y0)
        u.V = V
    _same(ukf, py)
    for u in (ukf, py):
        with pytest.raises(FilterError):
            u.step(np.array([np.nan, 0, 0, 0]), np.zeros(2))  # predict stands, then the bad y is refused
    _same(ukf, py)
    assert ukf.k == 2 and ukf._has_prior
    r1, r2 = ukf.update(y0), py.update(y0)
    assert _rel(r1.x, r2.x) <= TOL and r1.k == r2.k == 2


def test_estimator_style_calls_and_assigned_arrays_match_the_python_path(model):
    """Several predicts per update, P re-opened, V switched, odd array layouts: as the Python path."""
    rng = np.random.default_rng(42)
    ukf, py = _pair(model, update_points="propagated")
    y = np.repeat(model.observe(ukf.x), 2)[::2]  # not contiguous
    for u in (ukf, py):
        u.update(y)
    for k in range(60):
        f = rng.normal(scale=0.2, size=2)
        yk = model.observe(ukf.x) + rng.normal(scale=1e-4, size=4)
        yk.setflags(write=False)  # as from a message buffer
        for u in (ukf, py):
            for _ in range(1 + k % 3):
                u.predict(f)
            if k == 20:
                u.P = np.asfortranarray(u.P + np.diag(np.full(12, 1e-6)))  # re-open (event covariance)
            if k == 30:
                u.V = u.V * 4.0
            u.update(yk)
        _same(ukf, py)
    assert ukf.implementation == "compiled"


def test_the_default_is_compiled_and_python_stays_selectable(model):
    assert FlexArmUKF(model).implementation == "compiled"
    assert FlexArmUKF(model, implementation="auto").implementation == "compiled"
    assert FlexArmUKF(model, implementation="python").implementation == "python"
    assert ukf_compiled.compile_seconds(2) is not None
    with pytest.raises(FilterError, match="implementation"):
        FlexArmUKF(model, implementation="fortran")


class _Wrapped:
    """A FilterModel that is not a FlexArmModel (its own step)."""

    def __init__(self, model):
        self._m = model
        self.n_state, self.dt, self.C = model.n_state, model.dt, model.C

    def step(self, v, f, dt=None):
        return self._m.step(v, f, dt)

    def process_noise_cov(self, dt=None):
        return self._m.process_noise_cov(dt)

    def observation_noise_cov(self):
        return self._m.observation_noise_cov()


def test_other_models_take_the_python_path(model):
    wrapped = _Wrapped(model)
    assert FlexArmUKF(wrapped).implementation == "python"
    with pytest.raises(FilterError, match="compiled"):
        FlexArmUKF(wrapped, implementation="compiled")


def test_a_stale_cached_kernel_is_detected_and_recompiled(model, monkeypatch):
    """A kernel that disagrees with model.step (as a stale numba cache would) is compiled again."""
    good = list(ukf_compiled._KERNELS)

    def bad_predict(x, P, Q, Wm, Wc, scale, t1, t2, h, Pc, nt, sf, xo, Po):
        st = good[0](x, P, Q, Wm, Wc, scale, t1, t2, h, Pc, nt, sf, xo, Po)
        sf += 1e-3
        return st

    def bad_step(*args):
        out = good[2](*args)
        args[15][:] += 1e-3
        return out

    ukf = FlexArmUKF(model, v0=model.state(theta=REST), P0=default_P0(model))
    Pc, nt = ukf_compiled.model_kernel(model)
    assert ukf_compiled._check(good, ukf, Pc, nt) <= 1e-12
    bad = [bad_predict, good[1], bad_step]
    assert ukf_compiled._check(bad, ukf, Pc, nt) > 1e-6
    calls = []
    monkeypatch.setattr(ukf_compiled, "_READY", {})
    monkeypatch.setattr(ukf_compiled._k, "recompile", lambda: calls.append(1))  # the real one: seconds
    try:
        ukf_compiled._KERNELS[:] = bad
        with pytest.warns(UserWarning, match="stale"):
            assert ukf_compiled.ensure_ready(ukf, Pc, nt)
        assert calls == [1]
        assert ukf_compiled._KERNELS == [
            ukf_compiled._k.predict,
            ukf_compiled._k.update,
            ukf_compiled._k.step,
        ]
        assert ukf_compiled.compile_seconds(2) is not None
    finally:
        ukf_compiled._KERNELS[:] = good

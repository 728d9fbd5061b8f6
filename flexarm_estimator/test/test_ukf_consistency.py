# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Filter consistency on a collision-free run: same model in plant and filter, paper noise levels.

* mean NIS over K samples inside the two-sided 99 % band of the mean of K
  independent χ²₄ values: [χ²_{4K}.ppf(0.005), χ²_{4K}.ppf(0.995)] / K;
* |v_i − v̂_i| ≤ 3 √P_ii for at least 99 % of the samples, for every state i.
"""

from __future__ import annotations

import numpy as np
import pytest
from estimator_helpers import REST, default_P0, run_closed_loop
from flexarm_estimator.core.ukf import FlexArmUKF
from scipy.stats import chi2

DURATION = 10.0  # s


@pytest.fixture(scope="module")
def run(model):
    return run_closed_loop(model, DURATION, seed=5)


def test_mean_nis_is_inside_the_99_percent_chi2_band(run):
    nis = run.nis[1:]  # k = 0 is update-only from the prior
    K = nis.size
    lo, hi = chi2.ppf([0.005, 0.995], 4 * K) / K
    assert lo <= nis.mean() <= hi, (lo, nis.mean(), hi)


def test_estimation_error_is_within_3_sigma_for_99_percent_of_samples(run):
    err = np.abs(run.v - run.x)
    inside = np.mean(err <= 3.0 * np.sqrt(run.Pdiag), axis=0)
    assert np.all(inside >= 0.99), inside


def test_no_covariance_repair_and_no_nan_on_a_normal_run(run):
    assert run.repairs == 0
    assert np.all(np.isfinite(run.x)) and np.all(np.isfinite(run.Pdiag))


def test_update_only_first_sample_and_predict_guard(model):
    ukf = FlexArmUKF(model, v0=model.state(theta=REST), P0=default_P0(model))
    with pytest.raises(RuntimeError):
        ukf.predict(np.zeros(2))  # k = 0 must be update-only
    y = model.observe(model.state(theta=REST))
    res = ukf.step(y)
    assert res.k == 0 and not res.predicted
    with pytest.raises(RuntimeError):
        ukf.update(y)  # a second update of the same sample
    res = ukf.step(y, np.zeros(2))
    assert res.k == 1 and res.predicted


def test_covariance_repair_clips_eigenvalues_and_counts(model):
    ukf = FlexArmUKF(model, v0=model.state(theta=REST), P0=default_P0(model))
    ukf.step(model.observe(ukf.x))
    # an indefinite P (one negative eigenvalue) as rounding could leave it
    U, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(12, 12)))
    w = np.full(12, 1e-8)
    w[3] = -1e-10
    ukf.P = (U * w) @ U.T
    ukf.predict(np.zeros(2))
    assert ukf.covariance_repairs == 1
    assert np.linalg.eigvalsh(ukf.P).min() > 0


def test_bad_measurement_is_refused_and_the_estimate_kept(model):
    from flexarm_estimator.core.ukf import FilterError

    ukf = FlexArmUKF(model, v0=model.state(theta=REST), P0=default_P0(model))
    ukf.step(model.observe(ukf.x))
    x = ukf.x.copy()
    ukf.predict(np.zeros(2))
    for bad in ([np.nan, 0, 0, 0], [0.0, 0.0, 0.0], [np.inf, 0, 0, 0]):
        with pytest.raises(FilterError):
            ukf.update(np.array(bad, dtype=float))
    assert np.all(np.isfinite(ukf.x)) and np.allclose(ukf.x, x, atol=1e-3)

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Output-error identification (flexarm_sim.core.identification): known parameters back from noisy records."""

from __future__ import annotations

import numpy as np
import pytest
from flexarm_sim.core.identification import DEFAULT_KEYS, Record, identify, noise_std
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params

SIGMA = 1e-4  # output noise (strain, rad), the arm file's observation_noise = 1e-8


def _record(truth: dict, seconds: float, seed: int, n_modes: int = 2) -> Record:
    """A PD-held arm tracking sums of sines on both joints (plant: the truth's own model), noisy outputs."""
    p = load_params(None, overrides={**truth, "n_modes": n_modes})
    m = FlexArmModel(p)
    rng = np.random.default_rng(seed)
    K = int(round(seconds / p.dt))
    t = np.arange(K + 1) * p.dt
    w = rng.uniform(1.0, 6.0, size=(2, 3))
    ref = np.stack(
        [
            0.6 + 0.25 * np.sin(w[0] * t[:, None]).sum(1) / 3,
            -0.72 + 0.3 * np.sin(w[1] * t[:, None]).sum(1) / 3,
        ],
        1,
    )
    v = m.state(theta=ref[0])
    y = np.zeros((K + 1, 4))
    f = np.zeros((K + 1, 2))
    y[0] = m.observe(v)
    for k in range(K):
        th, dth = v[m.idx_theta], v[m.idx_dtheta]
        tau = 3.0 * (ref[k] - th) - 0.4 * dth  # a stiff PD on the joints: a closed loop, as on the arm
        v = m.step(v, tau, substeps=m.stable_substeps(p.dt))
        f[k + 1] = tau
        y[k + 1] = m.observe(v)
    return Record(f"sines seed {seed}", y + rng.normal(0.0, SIGMA, y.shape), f)


def test_noise_std_measures_white_noise_on_a_smooth_signal() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(20000) * 1e-3
    y = np.stack([1e-3 * np.sin(2 * np.pi * 4.5 * t), 0.5 * np.sin(t)], 1) + rng.normal(
        0, [2e-4, 5e-5], (len(t), 2)
    )
    np.testing.assert_allclose(noise_std(y), [2e-4, 5e-5], rtol=0.05)


@pytest.mark.parametrize(
    ("deviation", "seed", "band"), [((0.06, -0.05, 0.04), 1, "none"), ((-0.08, 0.07, -0.06), 2, "auto")]
)
def test_identify_recovers_known_parameters_with_the_truth_s_own_n(
    deviation: tuple, seed: int, band: str
) -> None:
    """A plain output-error fit and the frequency-weighted one (the default) on the truth's own model."""
    nominal = load_params().as_dict()
    keys = ("youngs_modulus", "tip_mass1", "hub_inertia2")
    truth = {k: nominal[k] * (1 + d) for k, d in zip(keys, deviation, strict=True)}
    rec = _record(truth, 6.0, seed)
    res = identify(load_params(), [rec], keys=keys, n_modes=2, segment_s=0.5, band_hz=band)
    assert (res.band_hz is None) == (band == "none")
    for k in keys:
        assert res.estimate[k] == pytest.approx(truth[k], rel=0.01), (k, res.estimate[k], truth[k])
        lo, hi = res.ci95[k]
        assert lo <= truth[k] <= hi and res.identifiable[k], (k, lo, truth[k], hi)
    np.testing.assert_allclose(res.noise_std, SIGMA, rtol=0.15)
    if band == "none":  # the model explains all but the noise
        assert np.all(res.residual_rms <= 1.3 * res.noise_std)
    else:  # the band above the corner counts less: its noise is fitted less, not the motion
        assert np.all(res.residual_rms <= 2.0 * res.noise_std)
    assert np.all(res.residual_rms_nominal[:2] > res.residual_rms[:2])
    f_truth = FlexArmModel(load_params(None, overrides={**truth, "n_modes": 2})).natural_frequencies()
    np.testing.assert_allclose(res.frequencies_hz[:2], f_truth[:2], rtol=0.005)


def test_a_parameter_the_data_cannot_see_is_kept_nominal_and_said_so() -> None:
    """Kelvin-Voigt damping of ~1e-5 modal damping: invisible in 3 s of first-mode motion."""
    rec = _record({}, 3.0, 4)
    res = identify(load_params(), [rec], keys=("youngs_modulus", "kelvin_voigt_damping"), n_modes=2)
    assert res.identifiable["youngs_modulus"] and not res.identifiable["kelvin_voigt_damping"]
    assert res.estimate["kelvin_voigt_damping"] == load_params().kelvin_voigt_damping
    assert "kelvin_voigt_damping" in DEFAULT_KEYS


@pytest.mark.parametrize("key", ["dt", "observation_noise", "no_such_key"])
def test_only_physical_keys_can_be_fitted(key: str) -> None:
    with pytest.raises(ValueError, match=key):
        identify(load_params(), [_record({}, 1.2, 0)], keys=("youngs_modulus", key))

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Parameters of the ukf node: YAML defaults, validation errors that name the key."""

from __future__ import annotations

import numpy as np
import pytest
from flexarm_estimator.core.config import (
    DEFAULT_CONFIG,
    ParameterError,
    initial_covariance,
    initial_state,
    load_defaults,
    parse_settings,
)


def test_yaml_defaults_parse_to_the_documented_values():
    d = load_defaults(DEFAULT_CONFIG)
    s = parse_settings(d)
    assert s.modes == 2 and s.n_state == 12
    assert s.kappa == 0
    assert s.process_noise_intensity == 1e-5 and s.observation_noise == 1e-8
    assert s.paper_threshold == 1e-7
    assert s.nis_false_alarm_probability == pytest.approx(1 / 3.6e6)
    v0 = initial_state(s)
    assert v0.shape == (12,) and v0[-2:].tolist() == [0.60, -0.72] and not v0[:-2].any()
    P0 = initial_covariance(s)
    assert P0.shape == (12, 12) and np.all(np.diag(P0) > 0)
    assert P0[0, 0] == d["initial_covariance.modal_velocity"]
    assert P0[-1, -1] == d["initial_covariance.joint_angle"]


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("modes", 0),
        ("modes", 1.5),
        ("kappa", "abc"),
        ("kappa", -12),  # n + kappa = 0
        ("kappa", 0.5),
        ("dt", -1e-3),
        ("observation_noise", 0.0),
        ("process_noise_intensity", -1.0),
        ("detector", "glr"),
        ("update_points", "sideways"),
        ("paper_threshold", float("nan")),
        ("nis_false_alarm_probability", 1.5),
        ("rearm_time", 0),
        ("initial_state", [0.0, 1.0]),
        ("initial_covariance.joint_angle", -1.0),
        ("arm_params_file", "/nonexistent/arm.yaml"),
        ("max_gap", 0),
        ("no_such_parameter", 1.0),
    ],
)
def test_bad_parameter_names_the_key(key, value):
    d = load_defaults(DEFAULT_CONFIG)
    d[key] = value
    with pytest.raises(ParameterError) as exc:
        parse_settings(d)
    assert exc.value.key == key
    assert f"'{key}'" in str(exc.value)


def test_integer_valued_floats_are_accepted_for_float_keys():
    d = load_defaults(DEFAULT_CONFIG)
    d["rearm_time"] = 1  # a YAML integer for a float parameter
    assert parse_settings(d).rearm_time == 1.0

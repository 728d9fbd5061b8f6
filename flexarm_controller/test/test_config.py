# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Controller parameters: YAML defaults are the paper's, bad values name their key."""

import math

import pytest
from flexarm_controller.core.config import ConfigError, default_config_path, load_config, load_defaults
from flexarm_controller.core.design import DEFAULT_DELTA, DEFAULT_F, DEFAULT_Q


def test_defaults_are_section_6_1_with_the_documented_gains():
    assert default_config_path().is_file()
    cfg = load_config()
    assert cfg.q == tuple(float(x) for x in DEFAULT_Q)  # the yaml and the code agree
    assert (cfg.F, cfg.delta) == (DEFAULT_F, DEFAULT_DELTA)
    assert (cfg.trajectory_kind, cfg.D, cfg.move_time, cfg.start_time) == ("line", 0.5, 2.0, 0.0)
    assert cfg.n_modes == 2 and cfg.elbow == 1
    assert cfg.initial_theta == (0.60, -0.72)
    assert cfg.watchdog_timeout == pytest.approx(0.02)


def test_every_default_key_is_validated():
    values = load_defaults()
    assert {"q1", "q12", "F", "delta", "torque_limit", "modes", "trajectory_D", "move_time"} <= set(values)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("q3", -1.0),
        ("q10", "a lot"),
        ("F", math.nan),
        ("delta", 0.0),
        ("torque_limit", [1.0]),
        ("torque_limit", [1.0, -2.0]),
        ("modes", 0),
        ("modes", 2.5),
        ("linearization", "everywhere"),
        ("elbow", 0),
        ("trajectory_kind", "circle"),
        ("trajectory_D", -0.5),
        ("move_time", 0.0),
        ("trajectory_waypoints", [0.5, 0.0, 0.3]),
        ("segment_times", [1.0, -1.0]),
        ("resume_from", "somewhere"),
        ("suspend_on_collision", "yes"),
        ("watchdog_timeout", 0.0),
        ("collision_sync_timeout", -1.0),
        ("arm_params_file", "/nonexistent/arm.yaml"),
    ],
)
def test_bad_values_name_the_key(key, value):
    with pytest.raises(ConfigError) as err:
        load_config({key: value})
    assert err.value.key == key
    assert f"'{key}'" in str(err.value)


def test_unknown_key_is_an_error():
    with pytest.raises(ConfigError, match="unknown parameter") as err:
        load_config({"q13": 1.0})
    assert err.value.key == "q13"


def test_ints_and_inf_are_accepted():
    cfg = load_config({"q1": 50, "torque_limit": [math.inf, 3]})
    assert cfg.q[0] == 50.0 and cfg.torque_limit == (math.inf, 3.0)

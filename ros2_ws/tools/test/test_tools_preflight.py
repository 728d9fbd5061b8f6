# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Preflight of flexarm launch: every node's parameters checked as the nodes check them (no ROS)."""

from __future__ import annotations

import pytest
from flexarm_launch import preflight
from flexarm_launch.node_params import node_parameters
from flexarm_launch.preflight import PreflightError, check_parameters
from flexarm_launch.scenario import load

SCENARIO = "paper_collision"


def _params(*sets: str) -> dict:
    from flexarm_launch.node_params import resolve_scenario

    sc = load(resolve_scenario(SCENARIO), list(sets))
    return node_parameters(sc, autostart=False, min_subscribers=2), sc.data["parameters"]["recorder"]


def test_the_shipped_scenario_passes() -> None:
    params, rec = _params()
    out = check_parameters(params, rec)
    assert out["plant"].mode == "lockstep" and out["recorder"] == []
    assert out["ukf"].modes == out["smc"].n_modes


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("parameters.smc.torque_limt=5", "parameters.smc.torque_limt"),
        ("parameters.ukf.kapa=5", "parameters.ukf.kapa"),
        ("parameters.plant.typo=1", "parameters.plant.typo"),
        ("parameters.plant.dt=fast", "parameters.plant.dt"),
        ("parameters.ukf.kappa=x", "parameters.ukf.kappa"),
        ("parameters.smc.torque_limit=x", "parameters.smc.torque_limit"),
        ("parameters.recorder.depth=x", "parameters.recorder.depth"),
        ("parameters.recorder.anything=1", "parameters.recorder.anything"),
    ],
)
def test_bad_key_is_named(override: str, key: str) -> None:
    params, rec = _params(override)
    with pytest.raises(PreflightError) as exc:
        check_parameters(params, rec)
    assert str(exc.value).startswith(key + ":"), str(exc.value)


def test_unknown_arm_key_of_the_plant() -> None:
    with pytest.raises(PreflightError, match=r"^parameters\.plant\.arm\.no_such: unknown"):
        preflight.check_plant({"arm.no_such": 1.0})
    with pytest.raises(PreflightError, match=r"^parameters\.plant\.arm\."):
        preflight.check_plant({"arm.link_length1": "long"})


def test_recorder_parameters_become_options() -> None:
    assert preflight.check_recorder({"chunk_size": 4096, "flush_interval": 0.02}) == [
        "--chunk-size",
        "4096",
        "--flush-interval",
        "0.02",
    ]
    with pytest.raises(PreflightError, match="log_time"):
        preflight.check_recorder({"log_time": "wall"})

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""What produced a bag (issue #24): the scenario, the plant's parameters and the truth's draws round-trip."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from flexarm_launch.node_params import node_parameters
from flexarm_launch.scenario import validate
from flexarm_tools.bagwriter import BagWriter
from flexarm_tools.recorder import parse_args
from flexarm_tools.run_metadata import (
    read_metadata_json,
    read_run_metadata,
    run_metadata,
    write_metadata_json,
)


def _scenario(seed: int) -> object:
    raw = {
        "name": "meta",
        "duration": 0.5,
        "seed": seed,
        "collision": None,
        "truth": {"modes": 5, "perturb": {"youngs_modulus": 0.1, "hub_inertia2": 0.08}},
    }
    return validate(raw, source="test")


@pytest.mark.parametrize("seed", [3, 41])
def test_a_simulated_run_s_bag_says_its_plant_and_the_truth_s_draws(tmp_path: Path, seed: int) -> None:
    sc = _scenario(seed)
    plant = node_parameters(sc, autostart=False, min_subscribers=1)["plant"]
    entries = run_metadata(sc.data, plant)
    with BagWriter(tmp_path / "bag", custom_data=write_and_read(tmp_path, entries)):
        pass
    meta = read_run_metadata(tmp_path / "bag")
    assert meta["scenario"]["seed"] == seed and meta["scenario"]["truth"]["modes"] == 5
    assert meta["plant_parameters"] == json.loads(json.dumps(plant))
    arm = meta["arm_parameters"]
    assert arm["n_modes"] == 5 and arm["youngs_modulus"] == plant["arm.youngs_modulus"]
    dev = meta["truth"]["relative_deviation"]
    assert set(dev) == {"youngs_modulus", "hub_inertia2"} and 0 < abs(dev["youngs_modulus"]) < 0.1
    assert abs(dev["hub_inertia2"]) < 0.08
    assert arm["hub_inertia2"] == pytest.approx(0.035 * (1 + dev["hub_inertia2"]), rel=1e-12)
    assert meta["hardware"] == {"hardware": "sim", "hardware_params": ""}


def write_and_read(tmp_path: Path, entries: dict[str, str]) -> dict[str, str]:
    """Through the file the recorders' --metadata option takes."""
    return read_metadata_json(write_metadata_json(tmp_path / "m.json", entries))


def test_a_driver_s_bag_has_no_truth_and_a_bag_without_metadata_says_nothing(tmp_path: Path) -> None:
    sc = _scenario(1)
    entries = run_metadata(
        sc.data, None, hardware="my_pkg.arm:Arm", hardware_params="arm.yaml", truth_model=False
    )
    with BagWriter(tmp_path / "hw", custom_data=entries):
        pass
    meta = read_run_metadata(tmp_path / "hw")
    assert meta["arm_parameters"] is None and meta["plant_parameters"] is None and meta["truth"] is None
    assert meta["hardware"]["hardware"] == "my_pkg.arm:Arm" and meta["scenario"]["name"] == "meta"
    with BagWriter(tmp_path / "plain"):
        pass
    plain = read_run_metadata(tmp_path / "plain")
    assert all(
        plain[k] is None for k in ("scenario", "plant_parameters", "arm_parameters", "truth", "hardware")
    )
    # the MCAP file alone (metadata.yaml lost) still says it
    (tmp_path / "hw" / "metadata.yaml").unlink()
    assert read_run_metadata(tmp_path / "hw")["hardware"]["hardware"] == "my_pkg.arm:Arm"


def test_the_recorder_takes_the_metadata_file_and_refuses_a_bad_one(tmp_path: Path) -> None:
    good = write_metadata_json(tmp_path / "m.json", {"flexarm.scenario": "name: x\n"})
    cfg, _ = parse_args(["--out", str(tmp_path / "bag"), "--metadata", str(good)])
    assert cfg.metadata == {"flexarm.scenario": "name: x\n"}
    bad = tmp_path / "bad.json"
    bad.write_text('{"a": 1}')
    with pytest.raises(SystemExit):
        parse_args(["--out", str(tmp_path / "bag"), "--metadata", str(bad)])
    with pytest.raises(ValueError, match="must hold a JSON object of strings"):
        read_metadata_json(bad)

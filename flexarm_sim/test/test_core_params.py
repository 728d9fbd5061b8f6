# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Parameter file and validation of flexarm_sim.core.params (Table 1, section 6)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
import yaml
from flexarm_sim.core.params import ArmParams, ParameterError, default_params_path, load_params

SRC_YAML = Path(__file__).resolve().parents[1] / "config" / "arm_params.yaml"


def test_default_file_holds_table1_values():
    p = load_params()
    assert default_params_path().resolve() == SRC_YAML.resolve() or default_params_path().is_file()
    # Table 1 and section 6, SI units.
    assert (p.link_length1, p.link_length2) == (0.30, 0.28)
    assert p.youngs_modulus == 1.1e11
    assert (p.cross_section1, p.cross_section2) == (4e-5, 8e-6)
    assert p.density == 8.8e3
    assert p.kelvin_voigt_damping == 4.84e4
    assert (p.hub_inertia1, p.hub_inertia2, p.tip_inertia1, p.tip_inertia2) == (0.01, 0.035, 0.035, 0.002)
    assert (p.tip_mass1, p.tip_mass2, p.tip_offset1, p.tip_offset2) == (0.3, 0.02, 0.04, 0.01)
    assert (p.sensor_length, p.sensor_position) == (0.03, 0.003)
    assert (p.process_noise_intensity, p.observation_noise, p.dt, p.n_modes) == (1e-5, 1e-8, 1e-3, 2)
    assert isinstance(p.n_modes, int)
    # Derived: 1 mm strips, I = b h^3 / 12.
    assert math.isclose(p.second_moment1, 0.04 * 1e-9 / 12, rel_tol=1e-12)
    assert math.isclose(p.second_moment2, 0.008 * 1e-9 / 12, rel_tol=1e-12)
    assert math.isclose(p.rigid_length1, 0.34) and math.isclose(p.rigid_length2, 0.29)


def test_every_yaml_entry_has_a_comment_with_a_unit_or_source():
    for line in SRC_YAML.read_text().splitlines():
        if line and not line.startswith("#") and ":" in line:
            assert "#" in line, f"no comment on: {line}"


def test_overrides_apply_and_validate():
    p = load_params(overrides={"tip_mass1": 0.25})
    assert p.tip_mass1 == 0.25
    with pytest.raises(ParameterError) as e:
        load_params(overrides={"tip_mass1": -0.25})
    assert str(e.value).startswith("tip_mass1:")
    assert e.value.key == "tip_mass1"


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("youngs_modulus", "abc"),
        ("youngs_modulus", True),
        ("youngs_modulus", None),
        ("density", float("nan")),
        ("density", float("inf")),
        ("link_length1", 0.0),
        ("hub_inertia2", -1.0),
        ("dt", 0.0),
        ("n_modes", 0),
        ("n_modes", 1.5),
        ("kelvin_voigt_damping", -1.0),
    ],
)
def test_bad_value_names_the_key(key, value):
    with pytest.raises(ParameterError) as e:
        load_params(overrides={key: value})
    assert str(e.value).startswith(f"{key}:")


@pytest.mark.parametrize("key", ["kelvin_voigt_damping", "process_noise_intensity", "observation_noise"])
def test_zero_switches_damping_and_noise_off(key):
    assert getattr(load_params(overrides={key: 0.0}), key) == 0.0


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        ({"sensor_length": 0.3}, "sensor_position"),  # film beyond the end of the link
        ({"sensor_position": 0.27}, "sensor_position"),  # beyond link 2 (0.28 m)
        ({"beam_width1": 0.041}, "beam_width1"),  # b h != S
        ({"beam_width2": 0.008 * (1 + 1e-8)}, "beam_width2"),
        ({"tip_offset1": 0.31}, "tip_offset1"),  # h > l
        ({"beam_thickness2": 8e-3, "beam_width2": 1e-3}, "beam_thickness2"),  # bends the stiff way
    ],
)
def test_physically_impossible_values(overrides, key):
    with pytest.raises(ParameterError) as e:
        load_params(overrides=overrides)
    assert str(e.value).startswith(f"{key}:")


def test_area_tolerance_is_relative_1e9():
    load_params(overrides={"beam_width2": 0.008 * (1 + 1e-10)})  # within 1e-9: accepted


def test_unknown_and_missing_keys(tmp_path):
    with pytest.raises(ParameterError) as e:
        load_params(overrides={"tip_mass3": 1.0})
    assert str(e.value).startswith("tip_mass3:")
    data = yaml.safe_load(SRC_YAML.read_text())
    del data["hub_inertia1"]
    f = tmp_path / "arm.yaml"
    f.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError) as e:
        load_params(f)
    assert str(e.value).startswith("hub_inertia1:")


def test_file_errors_and_ros_parameter_layout(tmp_path):
    with pytest.raises(ParameterError) as e:
        load_params(tmp_path / "nope.yaml")
    assert str(e.value).startswith("file:")
    data = yaml.safe_load(SRC_YAML.read_text())
    f = tmp_path / "ros.yaml"
    # A ROS parameter file layout, and YAML 1.2 floats without a dot (1e-5).
    text = yaml.safe_dump({"/**": {"ros__parameters": data}}).replace("1.0e-05", "1e-5")
    f.write_text(text.replace("1.0e-5", "1e-5"))
    p = load_params(f)
    assert p.process_noise_intensity == 1e-5
    assert p == load_params()


def test_direct_construction_validates():
    p = load_params()
    with pytest.raises(ParameterError) as e:
        dataclasses.replace(p, tip_offset2=0.5)
    assert str(e.value).startswith("tip_offset2:")
    assert isinstance(dataclasses.replace(p, tip_mass2=0.03), ArmParams)

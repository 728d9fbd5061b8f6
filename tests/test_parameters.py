# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The nodes' parameter tables end to end: files, descriptors, start-up refusals, docs.

One table per node (``flexarm_sim/plant_parameters.py``, ``flexarm_estimator/core/parameters.py``,
``flexarm_controller/core/parameters.py``) holds type, default, unit, rule and description of
every key. These tests check that the commented parameter files hold the same defaults, that
the nodes declare exactly the table with its description and range in the
``ParameterDescriptor``, read-only, that a value out of the table's range ends the node naming
the key (in-process and as a process, exit 2), that the launcher's preflight and
docs/parameters.md come from the same tables.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from flexarm_sim.core.params import flatten_parameters

ROOT = Path(__file__).resolve().parents[1]
FILES = {
    "plant": ROOT / "flexarm_sim" / "config" / "plant.yaml",
    "driver": ROOT / "flexarm_sim" / "config" / "driver.yaml",
    "ukf": ROOT / "flexarm_estimator" / "config" / "ukf.yaml",
    "smc": ROOT / "flexarm_controller" / "config" / "smc.yaml",
}


def _table(node: str) -> Any:
    from flexarm_launch.params import table

    return table(node)


def _node_class(node: str) -> Any:
    if node == "plant":
        from flexarm_sim.plant_node import PlantNode

        return PlantNode
    if node == "driver":
        from flexarm_sim.driver_node import DriverNode

        return DriverNode
    if node == "ukf":
        from flexarm_estimator.ukf_node import UkfNode

        return UkfNode
    from flexarm_controller.smc_node import SmcNode

    return SmcNode


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, int | float) and isinstance(b, int | float) and math.isclose(a, b, rel_tol=1e-12)
    return a == b and type(a) is type(b)


@pytest.mark.parametrize("node", sorted(FILES))
def test_parameter_file_holds_the_tables_defaults(node: str) -> None:
    doc = yaml.safe_load(FILES[node].read_text())
    (section,) = [v for v in doc.values() if isinstance(v, dict) and "ros__parameters" in v]
    values = flatten_parameters(section["ros__parameters"])
    defaults = _table(node).defaults()
    assert list(values) == list(defaults), "same keys in the same order"
    for key, value in values.items():
        assert _same(value, defaults[key]), f"{node}.{key}: file {value!r}, table {defaults[key]!r}"


def test_recorder_table_defaults_are_the_recorders() -> None:
    from flexarm_tools.recorder import parse_args

    cfg, _ = parse_args(["--out", "/tmp/unused-flexarm-bag"])
    for p in _table("recorder"):
        assert _same(getattr(cfg, p.name), p.default), p.name


@pytest.fixture
def rclpy_context() -> Any:
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize("node", sorted(FILES))
def test_node_declares_the_table_with_descriptors_read_only(node: str, rclpy_context: Any) -> None:
    from rclpy.parameter import Parameter

    n = _node_class(node)(context=rclpy_context)
    try:
        table = _table(node)
        rclpy_own = {"use_sim_time", "start_type_description_service"}
        declared = {name for name in n._parameters if not name.startswith("arm.")} - rclpy_own
        assert declared == set(table.names)
        for p in table:
            d = n.describe_parameter(p.name)
            assert d.description.startswith(p.description), p.name
            assert d.additional_constraints == p.constraints()
            assert d.read_only
            lo, hi = p.bounds()
            if p.type == "double" and (math.isfinite(lo) or math.isfinite(hi)):
                assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (lo, hi)
            if p.type == "int" and math.isfinite(lo):
                assert d.integer_range[0].from_value == lo
        name = table.names[1]
        result = n.set_parameters([Parameter(name, value=table[name].default)])[0]
        assert not result.successful and "read-only" in result.reason
    finally:
        n.close()
        n.destroy_node()


@pytest.mark.parametrize(
    ("node", "key", "value"),
    [
        ("plant", "dt", 0.5),  # out of the descriptor's range: rclpy refuses it at declaration
        ("plant", "modes", 2.0),  # an int parameter given a double
        ("ukf", "nis_false_alarm_probability", 1.5),
        ("ukf", "detector", "glr"),
        ("smc", "torque_limit", [20.0]),
        ("smc", "delta", -1.0),
    ],
)
def test_node_refuses_a_value_outside_its_table_naming_the_key(
    node: str, key: str, value: Any, rclpy_context: Any
) -> None:
    from flexarm_sim.core.params import ParameterError
    from rclpy.parameter import Parameter

    cls = _node_class(node)
    try:
        n = cls(context=rclpy_context, parameter_overrides=[Parameter(key, value=value)])
    except ParameterError as exc:  # ukf and smc raise; run_node turns it into exit 2
        assert exc.key == key
        return
    try:  # the plant logs and ends itself (exit 2) so that its process exits cleanly
        assert n.done and n.exit_code == 2
    finally:
        n.destroy_node()


def test_typo_ends_the_process_with_exit_2_naming_the_key(tmp_path: Path) -> None:
    exe = ROOT / "ros2_ws" / "install" / "flexarm_controller" / "lib" / "flexarm_controller" / "smc"
    proc = subprocess.run(
        [str(exe), "--ros-args", "-p", "torque_limt:=[5.0, 5.0]"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert (
        "torque_limt" in proc.stderr + proc.stdout
        and "did you mean 'torque_limit'" in proc.stderr + proc.stdout
    )


def test_docs_parameters_md_is_generated_from_the_tables() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "flexarm_launch.cli", "params", "--markdown"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    assert (ROOT / "docs" / "parameters.md").read_text() == out, (
        "run: flexarm params --markdown > docs/parameters.md"
    )
    for node in FILES:
        for p in _table(node):
            assert f"| `{p.name}` |" in out


@pytest.mark.parametrize(
    ("node", "key", "value"),
    [("ukf", "kapa", 1), ("smc", "torque_limt", 5), ("plant", "seeed", 1), ("plant", "arm.tip_mas1", 0.1)],
)
def test_preflight_refuses_typos_before_any_process(node: str, key: str, value: Any) -> None:
    from flexarm_launch.preflight import PreflightError, check_parameters

    with pytest.raises(PreflightError) as err:
        check_parameters({node: {key: value}})
    assert (err.value.node, err.value.key) == (node, key)

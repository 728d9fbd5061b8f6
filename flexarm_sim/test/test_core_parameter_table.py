# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The table-driven parameter validator (flexarm_sim.core.parameter_table), without ROS."""

from __future__ import annotations

import math

import pytest
from flexarm_sim.core.parameter_table import Param, ParameterTable
from flexarm_sim.core.params import ParameterError


class NodeError(ParameterError):
    """A node's own error class: the table must raise it, with .key set."""


TABLE = ParameterTable(
    "demo",
    (
        Param("period", "double", 0.001, "sample period", "s", gt=0.0, le=0.1),
        Param("count", "int", 3, "how many", ge=1, le=10),
        Param("method", "string", "paper", "detector", one_of=("paper", "nis")),
        Param("enabled", "bool", True, "switch"),
        Param("limits", "double_array", (20.0, 20.0), "torque limits", "N m", gt=0.0, size=2, allow_inf=True),
        Param("state", "double_array", (), "initial state", sizes=(0, 4)),
        Param("branch", "int", 1, "IK branch", one_of=(1, -1)),
        Param("gain", "double", 1.0, "gain"),
    ),
    NodeError,
)


def test_defaults_and_normalised_values() -> None:
    assert TABLE.defaults() == {
        "period": 0.001,
        "count": 3,
        "method": "paper",
        "enabled": True,
        "limits": [20.0, 20.0],
        "state": [],
        "branch": 1,
        "gain": 1.0,
    }
    v = TABLE.validate({"gain": 2, "limits": [5, math.inf], "state": [1, 2, 3, 4]})
    assert v["gain"] == 2.0 and isinstance(v["gain"], float)  # an int is a double's value
    assert v["limits"] == (5.0, math.inf)
    assert v["state"] == (1.0, 2.0, 3.0, 4.0)
    assert v["count"] == 3  # missing: the default


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("period", 0.0, "> 0 s"),
        ("period", 0.2, "<= 0.1 s"),
        ("period", True, "a number"),  # a bool is never a number
        ("period", "1e-3", "a number"),
        ("period", math.nan, "finite"),
        ("period", math.inf, "finite"),  # no allow_inf
        ("count", 2.0, "an integer"),  # ROS types 2.0 as a double
        ("count", 0, ">= 1"),
        ("count", 11, "<= 10"),
        ("method", "glr", "one of paper, nis"),
        ("enabled", 1, "true or false"),
        ("limits", [1.0], "needs 2 values"),
        ("limits", [1.0, -1.0], "entries must be > 0"),
        ("limits", "20", "a list"),
        ("limits", [1.0, math.nan], "finite"),
        ("state", [1.0, 2.0], "needs 0 or 4 values"),
        ("branch", 0, "one of 1, -1"),
    ],
)
def test_bad_value_names_the_key(key: str, value: object, needle: str) -> None:
    with pytest.raises(NodeError) as err:
        TABLE.validate({key: value})
    assert err.value.key == key
    assert needle in err.value.message, err.value.message


def test_unknown_key_is_refused_with_a_close_match_or_the_known_keys() -> None:
    with pytest.raises(NodeError) as err:
        TABLE.validate({"metod": "nis"})
    assert err.value.key == "metod" and "did you mean 'method'" in err.value.message
    with pytest.raises(NodeError) as err:
        TABLE.validate({"zzz": 1})
    assert "known: period, count" in err.value.message


def test_missing_without_defaults_is_an_error() -> None:
    with pytest.raises(NodeError) as err:
        TABLE.validate({}, fill_defaults=False)
    assert err.value.key == "period"


def test_a_default_that_breaks_its_own_rule_is_a_table_bug() -> None:
    with pytest.raises(ParameterError):
        Param("x", "double", -1.0, "x", ge=0.0)
    with pytest.raises(ValueError, match="type"):
        Param("x", "float", 1.0, "x")
    with pytest.raises(ValueError, match="twice"):
        ParameterTable("t", (Param("x", "int", 1, "x"), Param("x", "int", 2, "x")))


def test_descriptor_fields_carry_description_rule_and_range() -> None:
    f = TABLE["period"].descriptor_fields()
    assert f["description"] == "sample period [s]"
    assert f["additional_constraints"] == "> 0; <= 0.1"
    assert f["floating_point_range"] == (0.0, 0.1)
    f = TABLE["count"].descriptor_fields()
    assert f["integer_range"] == (1, 10)
    assert "floating_point_range" not in TABLE["limits"].descriptor_fields()  # arrays: the table checks
    assert "range" not in " ".join(TABLE["method"].descriptor_fields())


def test_markdown_has_a_row_per_parameter() -> None:
    md = TABLE.markdown()
    rows = [r for r in md.splitlines() if r.startswith("| `")]
    assert [r.split("`")[1] for r in rows] == TABLE.names
    assert (
        "| `limits` | double_array | `[20, 20]` | N m | > 0; 2 values; .inf allowed | torque limits |" in md
    )

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Table-driven parameter declarations: type, default, unit, range and description per key, in one place.

The shape is that of ros2_control's ``generate_parameter_library`` YAML (one entry per
parameter with ``type``, ``default_value``, ``description`` and ``validation`` such as
``gt<>``, ``bounds<>``, ``one_of<>``, ``fixed_size<>``), written as Python so the pure cores
can use it without a code generator. One :class:`ParameterTable` per node (``plant``,
``ukf``, ``smc``) serves

* the node: every key is declared with its default and a ``ParameterDescriptor`` whose
  description, constraints and range come from the table (``ros_common.declare_table``);
* the pure core and the launcher's preflight: :meth:`ParameterTable.validate` checks the type
  and range of every value and refuses unknown keys, raising the node's
  :class:`~flexarm_sim.core.params.ParameterError` subclass with ``.key`` set (close matches
  are suggested for a typo); checks across keys (``duration`` a multiple of ``dt``, ...) stay
  in the node's config module, after the table's;
* the documentation: :meth:`ParameterTable.markdown` (``flexarm params``, docs/parameters.md).

Types are ROS 2 parameter types: ``bool``, ``int``, ``double``, ``string``, ``double_array``,
``int_array``, ``string_array``. An ``int`` is accepted where a ``double`` is declared (YAML
``1`` for ``1.0``); a ``bool`` is never a number. Bounds of an array apply to every entry.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from flexarm_sim.core.params import ParameterError

__all__ = ["TYPES", "Param", "ParameterTable"]

#: ROS 2 parameter types a table may declare.
TYPES = ("bool", "int", "double", "string", "double_array", "int_array", "string_array")


@dataclass(frozen=True)
class Param:
    """One declared parameter (one entry of a generate_parameter_library YAML file).

    Parameters
    ----------
    name : dotted ROS parameter name (``initial_covariance.joint_rate``).
    type : one of :data:`TYPES`.
    default : the default value (checked against the entry itself when the table is built).
    description : one line: what the value means (paper symbol and equation where there is one).
    unit : SI unit (``"s"``, ``"N m"``, ``"rad^2"``; ``""`` for a dimensionless value).
    gt, ge, lt, le : bounds (``>``, ``>=``, ``<``, ``<=``); per entry for arrays.
    one_of : the allowed values (strings or numbers).
    size : fixed number of entries of an array; ``sizes`` several allowed ones (``(0, 12)``).
    allow_inf : a ``double`` may be ``.inf`` / ``-.inf`` (``.inf`` switches a rule off).
    """

    name: str
    type: str
    default: Any
    description: str
    unit: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    one_of: tuple[Any, ...] | None = None
    size: int | None = None
    sizes: tuple[int, ...] | None = None
    allow_inf: bool = False

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: type {self.type!r} is not one of {', '.join(TYPES)}")
        self.check(self.default)  # a table whose default breaks its own rule is a bug

    # --- checks -----------------------------------------------------------------

    def _scalar(self, value: Any, kind: str, where: str = "") -> Any:
        what = f"{where}must be "
        if kind == "bool":
            if not isinstance(value, bool):
                raise ParameterError(self.name, f"{what}true or false, got {value!r}")
            return value
        if kind == "string":
            if not isinstance(value, str):
                raise ParameterError(self.name, f"{what}a string, got {value!r}")
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            noun = "an integer" if kind == "int" else "a number"
            raise ParameterError(self.name, f"{what}{noun}, got {value!r}")
        if kind == "int":  # as ROS types it: 2.0 is a double, not an integer
            if not isinstance(value, int):
                raise ParameterError(self.name, f"{what}an integer, got {value!r}")
            value = int(value)
        else:
            value = float(value)
            if math.isnan(value) or (math.isinf(value) and not self.allow_inf):
                off = " or .inf" if self.allow_inf else ""
                raise ParameterError(self.name, f"{what}a finite number{off}, got {value}")
        for bound, ok, sign in (
            (self.gt, lambda b: value > b, ">"),
            (self.ge, lambda b: value >= b, ">="),
            (self.lt, lambda b: value < b, "<"),
            (self.le, lambda b: value <= b, "<="),
        ):
            if bound is not None and not ok(bound):
                unit = f" {self.unit}" if self.unit else ""
                raise ParameterError(self.name, f"{what}{sign} {bound:g}{unit}, got {value!r}")
        return value

    def check(self, value: Any) -> Any:
        """Return ``value`` checked and normalised (int -> float for doubles, tuple for arrays)."""
        if self.type.endswith("_array"):
            kind = self.type[: -len("_array")]
            if isinstance(value, str | bytes | Mapping) or not isinstance(value, Sequence):
                raise ParameterError(self.name, f"must be a list of {kind} values, got {value!r}")
            out = tuple(self._scalar(x, kind, "entries ") for x in value)
            allowed = (self.size,) if self.size is not None else self.sizes
            if allowed is not None and len(out) not in allowed:
                n = " or ".join(str(s) for s in allowed)
                raise ParameterError(self.name, f"needs {n} values, got {len(out)}")
        else:
            out = self._scalar(value, self.type)
        if self.one_of is not None and out not in self.one_of:
            raise ParameterError(
                self.name, f"must be one of {', '.join(str(c) for c in self.one_of)}, got {value!r}"
            )
        return out

    # --- description ----------------------------------------------------------------

    def constraints(self) -> str:
        """The rule in words (``"> 0; 2 values"``), as ``additional_constraints`` and in the docs."""
        parts = []
        for bound, sign in ((self.gt, ">"), (self.ge, ">="), (self.lt, "<"), (self.le, "<=")):
            if bound is not None:
                parts.append(f"{sign} {bound:g}")
        if self.one_of is not None:
            parts.append("one of " + ", ".join(str(c) for c in self.one_of))
        if self.size is not None:
            parts.append(f"{self.size} values")
        elif self.sizes is not None:
            parts.append(" or ".join(str(s) for s in self.sizes) + " values")
        if self.allow_inf:
            parts.append(".inf allowed")
        return "; ".join(parts)

    def bounds(self) -> tuple[float, float]:
        """Closed range (from, to) for a ROS ``FloatingPointRange`` / ``IntegerRange`` (±inf if open)."""
        lo = max((b for b in (self.gt, self.ge) if b is not None), default=-math.inf)
        hi = min((b for b in (self.lt, self.le) if b is not None), default=math.inf)
        return lo, hi

    def descriptor_fields(self) -> dict[str, Any]:
        """Plain fields of this parameter's ``rcl_interfaces/ParameterDescriptor`` (no rclpy here).

        ``description`` (with the unit), ``additional_constraints`` and, for scalar numbers with a
        bound, ``floating_point_range`` / ``integer_range`` as ``(from, to)``. A strict bound
        (``gt``) is given as the closed end (ROS ranges are inclusive); the table's own check
        stays strict.
        """
        unit = f" [{self.unit}]" if self.unit else ""
        out: dict[str, Any] = {
            "description": f"{self.description}{unit}",
            "additional_constraints": self.constraints(),
        }
        lo, hi = self.bounds()
        if self.type == "double" and (math.isfinite(lo) or math.isfinite(hi)):
            out["floating_point_range"] = (lo, hi)
        if self.type == "int" and (math.isfinite(lo) or math.isfinite(hi)):
            big = 2**63 - 1
            out["integer_range"] = (
                int(lo) if math.isfinite(lo) else -big - 1,
                int(hi) if math.isfinite(hi) else big,
            )
        return out


def _yaml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_yaml_value(x) for x in v) + "]"
    if isinstance(v, float):
        return ".inf" if v == math.inf else ("-.inf" if v == -math.inf else f"{v:g}")
    return str(v)


class ParameterTable:
    """The declared parameters of one node; validation and descriptions come from here.

    Parameters
    ----------
    node : the node's name (``plant``, ``ukf``, ``smc``), used in messages.
    params : the entries, in declaration (and documentation) order.
    error : the node's ParameterError subclass raised by :meth:`validate` (``.key`` set).
    extra : a note on keys declared beside the table (the plant's ``arm.*``), for messages.
    """

    def __init__(
        self,
        node: str,
        params: Sequence[Param],
        error: type[ParameterError] = ParameterError,
        extra: str = "",
    ) -> None:
        self.node = node
        self.error = error
        self.extra = extra
        self._params: dict[str, Param] = {}
        for p in params:
            if p.name in self._params:
                raise ValueError(f"{node}: parameter {p.name} declared twice")
            self._params[p.name] = p

    def __iter__(self) -> Iterator[Param]:
        return iter(self._params.values())

    def __len__(self) -> int:
        return len(self._params)

    def __contains__(self, name: object) -> bool:
        return name in self._params

    def __getitem__(self, name: str) -> Param:
        return self._params[name]

    @property
    def names(self) -> list[str]:
        """Declared names, in order."""
        return list(self._params)

    def defaults(self) -> dict[str, Any]:
        """``{name: default}`` (lists for arrays, as a ROS parameter file holds them)."""
        return {p.name: list(p.default) if isinstance(p.default, tuple) else p.default for p in self}

    def unknown_message(self, key: str) -> str:
        """The message for an undeclared key: a close match if there is one, else the known keys."""
        close = difflib.get_close_matches(key, self.names, n=1, cutoff=0.75)
        hint = f"; did you mean '{close[0]}'?" if close else f" (known: {', '.join(self.names)}{self.extra})"
        return f"unknown parameter of node {self.node} (not declared){hint}"

    def check(self, key: str, value: Any) -> Any:
        """One value checked by its entry; the node's error class names the key."""
        if key not in self._params:
            raise self.error(key, self.unknown_message(key))
        try:
            return self._params[key].check(value)
        except ParameterError as exc:
            raise self.error(exc.key, exc.message) from None

    def validate(self, values: Mapping[str, Any], *, fill_defaults: bool = True) -> dict[str, Any]:
        """Check every value (defaults for the missing ones); unknown keys are refused.

        Returns ``{name: normalised value}`` in table order; raises the node's error class
        naming the first bad key.
        """
        for key in values:
            if key not in self._params:
                raise self.error(key, self.unknown_message(key))
        out = {}
        for p in self:
            if p.name in values:
                out[p.name] = self.check(p.name, values[p.name])
            elif fill_defaults:
                out[p.name] = p.check(p.default)
            else:
                raise self.error(p.name, "missing")
        return out

    def markdown(self) -> str:
        """A Markdown table of the parameters: name, type, default, unit, rule, description."""
        rows = [
            f"### `{self.node}`",
            "",
            "| parameter | type | default | unit | rule | description |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for p in self:
            desc = p.description.replace("|", "\\|")
            rule = p.constraints().replace("|", "\\|")
            rows.append(
                f"| `{p.name}` | {p.type} | `{_yaml_value(p.default)}` | {p.unit} | {rule} | {desc} |"
            )
        return "\n".join(rows) + "\n"

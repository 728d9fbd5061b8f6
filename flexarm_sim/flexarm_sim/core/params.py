# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Physical parameters of the flexible arm (Table 1 and section 6 of the paper), loaded and checked.

``load_params()`` reads ``flexarm_sim/config/arm_params.yaml`` (the installed
ament share copy if there is one, else the source tree), applies overrides and
validates every value. Any problem raises :class:`ParameterError` whose message
starts with the key at fault, e.g. ``"tip_offset1: 0.5 m exceeds link_length1 = 0.3 m"``.
All values are SI.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

__all__ = ["ArmParams", "ParameterError", "default_params_path", "load_params"]


class ParameterError(ValueError):
    """A parameter is missing, unknown or invalid: ``key`` names it, ``message`` says why.

    The one error class of every flexarm configuration (arm parameters here; the plant's
    ``plant_config.ConfigError``, the ukf's ``core.config.ParameterError`` and the smc's
    ``core.config.ConfigError`` derive from it), so callers read ``.key`` and ``.message``
    instead of parsing the text. ``str()`` is ``"key: message"`` (subclasses may word it).
    """

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")
        self.key = key
        self.message = message


# Keys that may be zero: 0 switches the effect off (damping, noise).
_MAY_BE_ZERO = frozenset({"kelvin_voigt_damping", "process_noise_intensity", "observation_noise"})
_INTEGER_KEYS = frozenset({"n_modes"})


@dataclass(frozen=True)
class ArmParams:
    """Physical parameters of the simplified two-link flexible arm (Fig. 2, Table 1), SI units.

    Construction validates every field (see :func:`load_params`); derived
    quantities (second moment, flexural rigidity, mass per length, rigid link
    lengths) are properties.
    """

    link_length1: float  # l1, m
    link_length2: float  # l2, m
    tip_offset1: float  # h1, m
    tip_offset2: float  # h2, m
    youngs_modulus: float  # E, Pa
    density: float  # rho, kg/m^3
    cross_section1: float  # S1, m^2
    cross_section2: float  # S2, m^2
    beam_thickness1: float  # in-plane (bending) thickness of beam 1, m
    beam_width1: float  # out-of-plane width of beam 1, m
    beam_thickness2: float  # m
    beam_width2: float  # m
    kelvin_voigt_damping: float  # c_D, Pa s
    hub_inertia1: float  # J1, kg m^2
    hub_inertia2: float  # J2, kg m^2
    tip_inertia1: float  # J3, kg m^2
    tip_inertia2: float  # J4, kg m^2
    tip_mass1: float  # m1, kg
    tip_mass2: float  # m2, kg
    sensor_position: float  # xi, m
    sensor_length: float  # b_s, m
    sensor_width: float  # m (not used by the model)
    sensor_gain1: float  # a1
    sensor_gain2: float  # a2
    sensor_gain3: float  # a3
    sensor_gain4: float  # a4
    process_noise_intensity: float  # W (diagonal), state unit^2 / s
    observation_noise: float  # V (diagonal), output unit^2
    dt: float  # Delta t, s
    n_modes: int  # N
    collision_impulse: float  # s_i0, N s
    yield_stress: float  # sigma_y, Pa: validity range of the elastic beam model (range check)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _check_value(f.name, getattr(self, f.name)))
        _check_consistency(self)

    # --- derived quantities ---
    @property
    def second_moment1(self) -> float:
        """I1 = b1 h1^3 / 12 (m^4), in-plane bending of beam 1."""
        return self.beam_width1 * self.beam_thickness1**3 / 12.0

    @property
    def second_moment2(self) -> float:
        """I2 = b2 h2^3 / 12 (m^4), in-plane bending of beam 2."""
        return self.beam_width2 * self.beam_thickness2**3 / 12.0

    @property
    def flexural_rigidity1(self) -> float:
        """E I1 (N m^2)."""
        return self.youngs_modulus * self.second_moment1

    @property
    def flexural_rigidity2(self) -> float:
        """E I2 (N m^2)."""
        return self.youngs_modulus * self.second_moment2

    @property
    def mass_per_length1(self) -> float:
        """Mass per length rho S1 (kg/m)."""
        return self.density * self.cross_section1

    @property
    def mass_per_length2(self) -> float:
        """Mass per length rho S2 (kg/m)."""
        return self.density * self.cross_section2

    @property
    def rigid_length1(self) -> float:
        """L1 = l1 + h1 (m), joint 1 to joint 2."""
        return self.link_length1 + self.tip_offset1

    @property
    def rigid_length2(self) -> float:
        """L2 = l2 + h2 (m), joint 2 to the tool point."""
        return self.link_length2 + self.tip_offset2

    def as_dict(self) -> dict[str, float | int]:
        """Return the fields as a plain dict (YAML keys)."""
        return dataclasses.asdict(self)


FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(ArmParams))


def _check_value(key: str, value: Any) -> float | int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(key, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(key, f"must be finite, got {value!r}")
    if key in _INTEGER_KEYS:
        if value != int(value):
            raise ParameterError(key, f"must be an integer, got {value!r}")
        if value < 1:
            raise ParameterError(key, f"must be >= 1, got {value!r}")
        return int(value)
    if key in _MAY_BE_ZERO:
        if value < 0:
            raise ParameterError(key, f"must be >= 0 (0 switches it off), got {value!r}")
    elif value <= 0:
        raise ParameterError(key, f"must be > 0, got {value!r}")
    return float(value)


def _check_consistency(p: ArmParams) -> None:
    for i in (1, 2):
        length = getattr(p, f"link_length{i}")
        h = getattr(p, f"tip_offset{i}")
        if h > length:
            raise ParameterError(f"tip_offset{i}", f"{h} m exceeds link_length{i} = {length} m")
        b = getattr(p, f"beam_width{i}")
        t = getattr(p, f"beam_thickness{i}")
        s = getattr(p, f"cross_section{i}")
        if abs(b * t - s) > 1e-9 * s:
            raise ParameterError(
                f"beam_width{i}",
                f"beam_width{i} * beam_thickness{i} = {b * t:.9g} m^2 differs from "
                f"cross_section{i} = {s} m^2",
            )
        if t > b:
            raise ParameterError(
                f"beam_thickness{i}",
                f"{t} m exceeds beam_width{i} = {b} m (in-plane bending uses the thin dimension)",
            )
        end = p.sensor_position + p.sensor_length
        if end > length:
            raise ParameterError(
                "sensor_position",
                f"sensor spans [{p.sensor_position}, {end:.6g}] m, beyond link_length{i} = {length} m",
            )


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-5`` (no dot) as a float, as YAML 1.2 does."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def flatten_parameters(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested parameter mappings to dotted names (``{"a": {"b": 1}}`` -> ``{"a.b": 1}``).

    The ROS 2 parameter-file convention for nested YAML keys; shared by the node
    configurations of the estimator and the controller.
    """
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten_parameters(v, key + "."))
        else:
            out[key] = v
    return out


def default_params_path() -> Path:
    """Return the default parameter file: the ament share copy if installed, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory

        shared = Path(get_package_share_directory("flexarm_sim")) / "config" / "arm_params.yaml"
        if shared.is_file():
            return shared
    except Exception:  # noqa: BLE001 - not installed / no ament index: use the source tree
        pass
    return Path(__file__).resolve().parents[2] / "config" / "arm_params.yaml"


def _unwrap(data: Mapping[str, Any]) -> Mapping[str, Any]:
    # Accept a ROS parameter file: {<node or /**>: {ros__parameters: {...}}}.
    if len(data) == 1:
        (inner,) = data.values()
        if isinstance(inner, Mapping) and "ros__parameters" in inner:
            return inner["ros__parameters"]
    return data


def load_params(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> ArmParams:
    """Load, override and validate the arm parameters.

    path : YAML file (default :func:`default_params_path`).
    overrides : values replacing those of the file, by key.
    Raises ParameterError (message starts with the key) for a missing, unknown,
    non-numeric, non-finite, non-positive or physically impossible value, and
    for an unreadable file (key ``file``).
    """
    p = Path(path) if path is not None else default_params_path()
    try:
        with open(p, encoding="utf-8") as fh:
            data = yaml.load(fh, Loader=_Loader)  # noqa: S506 - SafeLoader subclass
    except OSError as exc:
        raise ParameterError("file", f"cannot read {p}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ParameterError("file", f"{p} is not valid YAML: {exc}") from exc
    if not isinstance(data, Mapping):
        raise ParameterError("file", f"{p} must hold a mapping of parameter names to values")
    values = dict(_unwrap(data))
    if overrides:
        values.update(overrides)
    for key in values:
        if key not in FIELD_NAMES:
            raise ParameterError(str(key), f"unknown parameter (known: {', '.join(FIELD_NAMES)})")
    for key in FIELD_NAMES:
        if key not in values:
            raise ParameterError(key, f"missing from {p}")
    return ArmParams(**values)

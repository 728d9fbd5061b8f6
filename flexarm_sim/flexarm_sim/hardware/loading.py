# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Find a driver by name and configure it from a file, as ros2_control's resource manager does.

A hardware spec names a :class:`~flexarm_sim.hardware.interface.HardwareInterface` subclass:

* ``sim``: the simulator's own driver, :class:`flexarm_sim.hardware.sim_driver.SimDriver`;
* ``package.module:Class``: importable from the Python path (an installed driver package);
* ``path/to/file.py:Class``: a driver file that is not a package (e.g. ``docs/driver_skeleton.py``).

The class is instantiated without arguments (a driver that needs a bus object builds it in its
``__init__``, or ships a subclass that does). Its ``configure`` takes the mapping of a YAML
file (``hardware_params``; for ``sim`` the plant node's parameters: ``plant.yaml`` keys and
``arm.<key>``). Every failure is a :class:`HardwareLoadError` that says which spec or file and why.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from flexarm_sim.hardware.interface import HardwareInterface

__all__ = ["SHORT_NAMES", "HardwareLoadError", "is_simulator", "load_hardware", "read_hardware_params"]

#: Short names of hardware specs.
SHORT_NAMES = {"sim": "flexarm_sim.hardware.sim_driver:SimDriver"}


class HardwareLoadError(ValueError):
    """A hardware spec or its parameter file could not be used; the message names it."""


def resolve(spec: str) -> str:
    """The full ``module:Class`` (or ``file.py:Class``) of a spec (short names expanded)."""
    return SHORT_NAMES.get(spec.strip(), spec.strip())


def is_simulator(spec: str) -> bool:
    """The spec names the simulator's own driver (``sim`` or its class path)."""
    return resolve(spec) == SHORT_NAMES["sim"]


def load_hardware(spec: str) -> type[HardwareInterface]:
    """The driver class of ``spec`` (module docstring); HardwareLoadError says what is wrong."""
    path = resolve(spec)
    where, sep, name = path.rpartition(":")
    if not sep or not where or not name:
        raise HardwareLoadError(
            f"hardware: expected 'sim', package.module:Class or path/file.py:Class, got {spec!r}"
        )
    if where.endswith(".py"):
        file = Path(where).expanduser()
        if not file.is_file():
            raise HardwareLoadError(f"hardware: no driver file {file} ({spec!r})")
        mod_name = f"flexarm_driver_{abs(hash(str(file.resolve())))}"
        try:
            spec_obj = importlib.util.spec_from_file_location(mod_name, file)
            assert spec_obj is not None and spec_obj.loader is not None
            module = importlib.util.module_from_spec(spec_obj)
            sys.modules[mod_name] = module  # dataclasses and pickling look modules up by name
            spec_obj.loader.exec_module(module)
        except Exception as exc:  # noqa: BLE001 - a user's file: whatever it raises is reported
            raise HardwareLoadError(f"hardware: {file} failed to load: {type(exc).__name__}: {exc}") from exc
    else:
        try:
            module = importlib.import_module(where)
        except ImportError as exc:
            raise HardwareLoadError(f"hardware: cannot import {where!r} ({exc})") from exc
    cls = getattr(module, name, None)
    if cls is None:
        raise HardwareLoadError(f"hardware: {where} has no {name!r}")
    if not (isinstance(cls, type) and issubclass(cls, HardwareInterface)):
        raise HardwareLoadError(f"hardware: {path} is not a HardwareInterface subclass")
    return cls


def read_hardware_params(file: str | Path | None) -> dict[str, Any]:
    """The mapping of a driver's parameter YAML (``{}`` for none / an empty path or file)."""
    if file is None or str(file) == "":
        return {}
    import yaml

    p = Path(file).expanduser()
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise HardwareLoadError(f"hardware_params: cannot read {p}: {exc.strerror or exc}") from exc
    except yaml.YAMLError as exc:
        raise HardwareLoadError(f"hardware_params: {p} is not valid YAML: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise HardwareLoadError(f"hardware_params: {p} must hold a mapping, got {type(data).__name__}")
    return dict(data)

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The one place every node loads the arm parameters and builds the model (plant, ukf, smc).

``build_model(params_file, dt=, n_modes=, overrides=)`` reads ``arm_params.yaml`` (or the given
file), applies the overrides and the node's own Δt and N, validates them (``ParameterError``
naming the key: ``file`` for the file itself, ``dt``, ``n_modes`` or an arm key), and returns the
assumed-modes model of eqs. (8)-(15). The plant's truth model (more modes, perturbed parameters)
and the filter's and controller's nominal models are all built here; there is no second copy.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .model import FlexArmModel
from .params import load_params


def build_model(
    params_file: str | Path | None = None,
    *,
    dt: float | None = None,
    n_modes: int | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> FlexArmModel:
    """Load and check the arm parameters, then build the model (module docstring)."""
    ov = dict(overrides or {})
    if dt is not None:
        ov["dt"] = float(dt)
    if n_modes is not None:
        ov["n_modes"] = int(n_modes)
    params = load_params(params_file or None, overrides=ov)
    return FlexArmModel(params, n_modes=params.n_modes)

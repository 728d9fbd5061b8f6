# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""What produced a bag: the scenario, the plant's actual parameters, the truth model's draws (issue #24).

Written by ``flexarm launch --record`` into the bag's ``custom_data`` (``metadata.yaml``, and the
MCAP file's ``rosbag2`` metadata record), read back by :func:`read_run_metadata`. Keys, each a
string (rosbag2's ``custom_data`` is a string map):

* ``flexarm.scenario``: the validated scenario (YAML), as ``flexarm launch`` ran it (its
  ``--set`` overrides applied);
* ``flexarm.plant_parameters``: the plant (or driver) node's parameters (JSON), the truth
  model's draws included (``modes``, ``substeps``, ``arm.<key>``);
* ``flexarm.arm_parameters``: every ``arm_params.yaml`` value of the plant (JSON: nominal file,
  then the plant's overrides), what an identification is checked against;
* ``flexarm.truth``: the scenario's ``truth`` key (modes, substeps, perturbation fractions) and
  the drawn relative deviations per key (JSON; ``null`` without a truth model);
* ``flexarm.hardware``: the driver (``sim`` or ``module:Class``) and its parameter file.

A recording of a real arm has no ``arm_parameters`` (no truth): only what the launcher knew.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

__all__ = ["KEYS", "read_run_metadata", "run_metadata", "write_metadata_json"]

KEYS = (
    "flexarm.scenario",
    "flexarm.plant_parameters",
    "flexarm.arm_parameters",
    "flexarm.truth",
    "flexarm.hardware",
)


def _plain(value: Any) -> Any:
    """JSON/YAML-safe copy (numpy scalars, tuples, paths to plain types)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "item") and callable(value.item):
        return value.item()
    return value


def arm_parameters(plant: Mapping[str, Any]) -> dict[str, Any]:
    """Every arm parameter of a plant node's parameters (``params_file``, ``dt``, ``modes``, ``arm.*``)."""
    from flexarm_sim.core.params import load_params

    ov: dict[str, Any] = {k[4:]: v for k, v in plant.items() if k.startswith("arm.")}
    if plant.get("dt") is not None:
        ov["dt"] = float(plant["dt"])
    if plant.get("modes") is not None:
        ov["n_modes"] = int(plant["modes"])
    return _plain(load_params(plant.get("params_file") or None, overrides=ov).as_dict())


def run_metadata(
    scenario: Mapping[str, Any],
    plant: Mapping[str, Any] | None,
    *,
    hardware: str | None = None,
    hardware_params: str | None = None,
    truth_model: bool = True,
) -> dict[str, str]:
    """The ``custom_data`` entries of a run (module docstring); ``plant`` None: no plant parameters known.

    ``truth_model``: the plant is a simulation (its arm parameters are the truth); False for a
    hardware driver, whose bag then says only what the launcher started.
    """
    from flexarm_sim.core.params import load_params

    sc = _plain(dict(scenario))
    out = {"flexarm.scenario": yaml.safe_dump(sc, sort_keys=True)}
    if plant is not None:
        out["flexarm.plant_parameters"] = json.dumps(_plain(dict(plant)), sort_keys=True)
        if truth_model:
            arm = arm_parameters(plant)
            out["flexarm.arm_parameters"] = json.dumps(arm, sort_keys=True)
            tr = sc.get("truth")
            if tr:
                nominal = load_params(plant.get("params_file") or None).as_dict()
                draws = {
                    k: (arm[k] / float(nominal[k]) - 1.0) if nominal.get(k) else None
                    for k in sorted(tr.get("perturb") or {})
                }
                out["flexarm.truth"] = json.dumps({**tr, "relative_deviation": draws}, sort_keys=True)
            else:
                out["flexarm.truth"] = "null"
    out["flexarm.hardware"] = json.dumps(
        {"hardware": hardware or "sim", "hardware_params": hardware_params or ""}, sort_keys=True
    )
    return out


def write_metadata_json(path: str | os.PathLike[str], entries: Mapping[str, str]) -> Path:
    """Write ``entries`` (str -> str) as the JSON file the recorders' ``--metadata`` option reads."""
    p = Path(path)
    p.write_text(json.dumps(dict(entries), indent=1, sort_keys=True), encoding="utf-8")
    return p


def read_metadata_json(path: str | os.PathLike[str] | None) -> dict[str, str]:
    """The entries of a ``--metadata`` file (``{}`` for None); ValueError names the file at fault."""
    if path is None:
        return {}
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"--metadata: cannot read {path}: {exc}") from exc
    if not isinstance(data, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in data.items()
    ):
        raise ValueError(f"--metadata: {path} must hold a JSON object of strings")
    return data


def read_run_metadata(bag: str | os.PathLike[str]) -> dict[str, Any]:
    """What produced ``bag``, decoded from its ``custom_data``.

    Keys: ``scenario``, ``plant_parameters``, ``arm_parameters``, ``truth``, ``hardware`` (each
    None where the bag does not say) and ``custom_data`` (all of it, raw).
    """
    from flexarm_tools.bag import load_metadata

    meta = load_metadata(bag) or {}
    custom = dict(meta.get("custom_data") or {})
    if not custom:  # no metadata.yaml (a bag cut short): the MCAP file's rosbag2 record
        from flexarm_tools.bag import scan

        try:
            rec = scan(bag, keep_data=False).metadata.get("rosbag2", {})
            info = yaml.safe_load(rec.get("serialized_metadata", "")) or {}
            info = info.get("rosbag2_bagfile_information", info)
            custom = dict(info.get("custom_data") or {})
        except Exception:  # noqa: BLE001 - an unreadable file simply says nothing here
            custom = {}
    sc = custom.get("flexarm.scenario")

    def _json(key: str) -> Any:
        text = custom.get(key)
        return None if text is None else json.loads(text)

    return {
        "scenario": yaml.safe_load(sc) if sc else None,
        "plant_parameters": _json("flexarm.plant_parameters"),
        "arm_parameters": _json("flexarm.arm_parameters"),
        "truth": _json("flexarm.truth"),
        "hardware": _json("flexarm.hardware"),
        "custom_data": custom,
    }

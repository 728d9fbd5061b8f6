# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""A scenario's node parameters: find the scenario, map it onto each node's ROS parameters, write them.

One place for the whole graph: ``flexarm launch``, ``flexarm run`` (``runner.py``), the
campaigns and the preflight check all start from :func:`node_parameters`, so every way of
running a scenario gives the nodes the same parameters.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from flexarm_launch.scenario import Scenario, truth_parameters

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "config" / "scenarios"


def resolve_in(directory: Path, arg: str) -> Path:
    """``arg`` if it is a file, else the file of that name (``.yaml`` optional) in ``directory``.

    Neither: ``arg`` as it is, for its loader to report missing.
    """
    p = Path(arg)
    if p.is_file():
        return p
    for cand in (directory / arg, directory / f"{arg}.yaml"):
        if cand.is_file():
            return cand
    return p


def resolve_scenario(arg: str | None) -> Path:
    """A path, or a bare name of a file in ``ros2_ws/config/scenarios`` (``paper_collision``)."""
    return SCENARIO_DIR / "paper_collision.yaml" if arg is None else resolve_in(SCENARIO_DIR, arg)


def node_parameters(sc: Scenario, *, autostart: bool, min_subscribers: int) -> dict[str, dict[str, Any]]:
    """Map scenario keys onto the nodes' declared ROS parameters (one place for the whole graph)."""
    d = sc.data
    col = d["collision"]
    det = d["detector"]
    ob = d["obstacle"]
    plant: dict[str, Any] = {
        "mode": d["mode"],
        "dt": float(d["dt"]),
        "modes": int(d["modes"]),
        "duration": float(d["duration"]),
        "seed": int(d["seed"]),
        "initial_theta1": float(d["initial_state"]["theta1"]),
        "initial_theta2": float(d["initial_state"]["theta2"]),
        "process_noise": bool(d["noise"]["process"]),
        "observation_noise": bool(d["noise"]["observation"]),
        "collision_link": int(col["link"]) if col else 0,
        "collision_position": float(col["position"]) if col else 0.0,
        "collision_time": float(col["time"]) if col else 0.0,
        "collision_impulse": float(col["impulse"]) if col else 0.0,
        # obstacle: a post of radius 0 is "none" for the plant node
        "obstacle_x": float(ob["x"]) if ob else 0.0,
        "obstacle_y": float(ob["y"]) if ob else 0.0,
        "obstacle_radius": float(ob["radius"]) if ob else 0.0,
        "autostart": autostart,
        "min_subscribers": int(min_subscribers),
    }
    if ob:
        plant.update(obstacle_stiffness=float(ob["stiffness"]), obstacle_damping=float(ob["damping"]))
    ukf: dict[str, Any] = {
        "modes": int(d["modes"]),
        "dt": float(d["dt"]),
        "detector": det["method"],
        "nis_false_alarm_probability": float(det["false_alarm_probability"]),
        "initial_theta1": float(d["initial_state"]["theta1"]),
        "initial_theta2": float(d["initial_state"]["theta2"]),
    }
    ukf["paper_threshold"] = float(det["paper_threshold"])
    for key in ("nis_threshold", "strain_nis_threshold", "momentum_threshold"):
        if det[key] is not None:
            ukf[key] = float(det[key])
    smc: dict[str, Any] = {
        "modes": int(d["modes"]),
        "dt": float(d["dt"]),  # the scenario's sample period reaches all three nodes
        "trajectory_D": float(d["trajectory"]["D"]),
        "move_time": float(d["trajectory"]["move_time"]),
        "initial_theta1": float(d["initial_state"]["theta1"]),
        "initial_theta2": float(d["initial_state"]["theta2"]),
        "reaction": d["reaction"],
        "suspend_at": -1.0 if d["suspend_at"] is None else float(d["suspend_at"]),
    }
    if d["mode"] == "lockstep":
        # In lockstep the whole graph waits for each node in turn; a wall-clock liveness
        # watchdog of 20 ms would fire during any slow step and its zero-torque command,
        # stamped for the next sample, would replace the real one. It stays armed, but
        # longer than the plant's command timeout, so a dead node is still reported. The
        # plant's own 2 s default was measured too short for the first sample on a loaded
        # 2-core machine (no command for k = 0 within 2 s, issue #12); 8 s, and a dead node
        # is reported by the launcher as soon as its process exits anyway.
        plant["command_timeout"] = 8.0
        smc["watchdog_timeout"] = 10.0
    plant.update(truth_parameters(d))  # a plant richer than the filter (scenario key truth)
    out = {"plant": plant, "ukf": ukf, "smc": smc}
    # parameter_files (e.g. the calibration flexarm campaign --calibrate writes) over the scenario's
    # own keys, and the scenario's raw `parameters` over both
    for node, over in sc.file_parameters.items():
        out[node].update(over)
    for key in sc.explicit_thresholds:  # a threshold the scenario names wins over the files
        ukf[key] = float(det[key])
    for node, over in d["parameters"].items():
        if node in out:
            out[node].update(over)
    return out


def write_params_file(params: dict[str, dict[str, Any]], path: Path) -> Path:
    """Write a ROS 2 parameter file (``/**/<node>: ros__parameters: ...``)."""
    doc = {f"/**/{node}": {"ros__parameters": p} for node, p in params.items()}
    path.write_text(yaml.safe_dump(doc, sort_keys=True))
    return path

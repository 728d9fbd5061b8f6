# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Scenario files of ``flexarm launch``: schema, ``--set`` overrides, validation.

A scenario is a YAML mapping (see ``ros2_ws/config/scenarios/``). Everything is
checked before any process starts; an error names the key at fault with its
dotted path (``collision.link: must be 1 or 2, got 3``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from flexarm_sim.core.params import ParameterError


class ScenarioError(ParameterError):
    """A scenario is invalid; ``key`` is the dotted key at fault (or the file), ``message`` says why.

    flexarm_sim's ParameterError: ``str()`` is ``"key: message"``.
    """


_NUMBER = (int, float)

#: Default of every key. ``None`` for collision means "no collision".
DEFAULTS: dict[str, Any] = {
    "name": "scenario",
    "duration": 3.0,
    "dt": 0.001,
    "modes": 2,
    "mode": "lockstep",
    "seed": 0,
    "initial_state": {"theta1": 0.60, "theta2": -0.72},
    "trajectory": {"D": 0.5, "move_time": 2.0},
    "collision": None,
    "obstacle": None,
    "reaction": "suspend",
    # a commanded suspend at this time (s after the first sample; the set_suspend service's request
    # at that sample, smc parameter suspend_at), null: none
    "suspend_at": None,
    "truth": None,
    # per-method thresholds: switching ``method`` never inherits the other detector's threshold
    "detector": {
        "method": "paper",
        "paper_threshold": 1.0e-7,
        "nis_threshold": None,
        "false_alarm_probability": 1.0 / 3.6e6,
        # null: the ukf node's strain_nis_threshold / momentum_threshold (its table / parameter files)
        "strain_nis_threshold": None,
        "momentum_threshold": None,
    },
    "noise": {"process": True, "observation": True},
    "parameters": {"plant": {}, "ukf": {}, "smc": {}, "recorder": {}},
    "parameter_files": [],
}
#: Nodes whose sections a file of ``parameter_files`` may hold.
PARAMETER_FILE_NODES = ("plant", "ukf", "smc")
COLLISION_KEYS = {"link": 1, "position": 0.15, "time": 1.0, "impulse": 1.0}
MODES = ("lockstep", "realtime")
#: Collision reactions of the smc node (its ``reaction`` parameter).
REACTIONS = ("suspend", "retract", "compliant")
#: Keys of ``obstacle``: a fixed round post (flexarm_sim.core.contact.Obstacle); x, y are required,
#: stiffness and damping default to the core's (filled in by ``obstacle_defaults``).
OBSTACLE_KEYS = ("x", "y", "radius", "stiffness", "damping")


#: Keys of ``truth``: the plant's own model when it must be richer than the filter's. ``modes``
#: (N of the plant), ``substeps`` (RK4 sub-steps per sample; null: the stable number), ``perturb``
#: (arm_params.yaml key -> f: the plant's value is nominal x (1 + u), u ~ U(-f, f) drawn from the
#: scenario's seed). ukf and smc keep the nominal model.
TRUTH_KEYS: dict[str, Any] = {"modes": None, "substeps": None, "perturb": {}}


def truth_parameters(d: dict[str, Any]) -> dict[str, Any]:
    """Plant parameters of a validated scenario's ``truth`` (``{}`` without one): modes, substeps, arm.*.

    The perturbations are drawn once per run, reproducibly: a numpy Generator seeded with
    (seed, "truth") draws u_key ~ U(-f, f) for the keys in sorted order.
    """
    import numpy as np
    from flexarm_sim.core.params import load_params

    tr = d.get("truth")
    if not tr:
        return {}
    out: dict[str, Any] = {}
    if tr["modes"] is not None:
        out["modes"] = int(tr["modes"])
    if tr["substeps"] is not None:
        out["substeps"] = int(tr["substeps"])
    nominal = load_params().as_dict()
    rng = np.random.default_rng(np.random.SeedSequence([int(d["seed"]), 0x7472757468]))
    for key in sorted(tr["perturb"]):
        f = float(tr["perturb"][key])
        out[f"arm.{key}"] = float(nominal[key] * (1.0 + rng.uniform(-f, f)))
    return out


def obstacle_defaults() -> dict[str, Any]:
    """Defaults of ``obstacle``: x, y required (None), radius 10 mm, the core's contact law."""
    import dataclasses

    from flexarm_sim.core.contact import Obstacle

    law = {f.name: f.default for f in dataclasses.fields(Obstacle)}
    return {"x": None, "y": None, "radius": 0.01, "stiffness": law["stiffness"], "damping": law["damping"]}


METHODS = ("paper", "nis", "strain_nis", "momentum")

#: The shipped scenarios' directory (ros2_ws/config/scenarios).
SHIPPED_SCENARIOS = Path(__file__).resolve().parents[2] / "config" / "scenarios"


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; ``data`` is the full mapping with defaults filled in."""

    data: dict[str, Any]
    source: str
    #: node -> flat parameters read from ``parameter_files`` (in order; later files win)
    file_parameters: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    #: the ``detector`` thresholds the scenario (or ``--set``) names itself: they win over
    #: ``parameter_files`` (a threshold left out comes from the files, e.g. a calibration)
    explicit_thresholds: frozenset[str] = frozenset()

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    @property
    def samples(self) -> int:
        """Number of sample intervals K = duration / dt (samples k = 0..K)."""
        return int(round(self.data["duration"] / self.data["dt"]))


def _merge(base: dict[str, Any], over: dict[str, Any], path: str = "") -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        dotted = f"{path}{key}"
        if key not in base:
            if dotted == "detector.threshold":
                raise ScenarioError(
                    "detector.threshold",
                    "replaced by detector.paper_threshold (epsilon of eq. 36) and "
                    "detector.nis_threshold (null: from false_alarm_probability), one per method",
                )
            raise ScenarioError(f"{dotted}", f"unknown key (allowed: {', '.join(sorted(base))})")
        if key == "collision":
            if value is None:
                out[key] = None
            elif isinstance(value, dict):
                out[key] = _merge(COLLISION_KEYS, value, dotted + ".")
            else:
                raise ScenarioError(f"{dotted}", "must be a mapping {link, position, time, impulse} or null")
        elif key == "obstacle":
            if value is None:
                out[key] = None
            elif isinstance(value, dict):
                out[key] = _merge(obstacle_defaults(), value, dotted + ".")
            else:
                raise ScenarioError(f"{dotted}", f"must be a mapping {{{', '.join(OBSTACLE_KEYS)}}} or null")
        elif key == "truth":
            if value is None:
                out[key] = None
            elif isinstance(value, dict):
                merged = _merge(TRUTH_KEYS, {k: v for k, v in value.items() if k != "perturb"}, dotted + ".")
                pert = value.get("perturb", {})
                if not isinstance(pert, dict):
                    raise ScenarioError(f"{dotted}.perturb", "must be a mapping of arm parameter -> fraction")
                merged["perturb"] = dict(pert)
                out[key] = merged
            else:
                raise ScenarioError(f"{dotted}", "must be a mapping {modes, substeps, perturb} or null")
        elif key == "parameters":
            if not isinstance(value, dict):
                raise ScenarioError(f"{dotted}", "must be a mapping of node name -> parameters")
            for node, params in value.items():
                if node not in base[key]:
                    raise ScenarioError(f"{dotted}.{node}", f"unknown node (allowed: {', '.join(base[key])})")
                if not isinstance(params, dict):
                    raise ScenarioError(f"{dotted}.{node}", "must be a mapping of parameter -> value")
                out[key][node] = dict(params)
        elif isinstance(base[key], dict):
            if not isinstance(value, dict):
                raise ScenarioError(f"{dotted}", "must be a mapping")
            out[key] = _merge(base[key], value, dotted + ".")
        else:
            out[key] = value
    return out


def apply_set(data: dict[str, Any], assignment: str) -> dict[str, Any]:
    """Apply one ``--set a.b.c=value`` (value parsed as a YAML scalar) to a raw scenario mapping."""
    if "=" not in assignment:
        raise ScenarioError(f"--set {assignment!r}", "expected key=value")
    key, raw = assignment.split("=", 1)
    key = key.strip()
    if not key:
        raise ScenarioError(f"--set {assignment!r}", "empty key")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{key}", f"cannot parse value {raw!r}: {exc}") from None
    if isinstance(value, str):  # YAML 1.1 reads 1e-6 (no dot) as a string; a user means the number
        try:
            value = float(value) if value.strip().lower() not in ("nan", "inf", "-inf", "infinity") else value
        except ValueError:
            pass
    out = copy.deepcopy(data)
    parts = key.split(".")
    node = out
    for i, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            if part == "collision":
                child = dict(COLLISION_KEYS)
            elif part in ("obstacle", "truth"):
                child = {}
            else:
                child = {}
            node[part] = child
        if not isinstance(child, dict):
            raise ScenarioError(".".join(parts[: i + 1]), f"is not a mapping, cannot set {key}")
        node = child
    node[parts[-1]] = value
    return out


def _num(
    data: dict[str, Any], path: str, value: Any, *, positive: bool = False, minimum: float | None = None
) -> float:
    if isinstance(value, bool) or not isinstance(value, _NUMBER) or not math.isfinite(float(value)):
        raise ScenarioError(f"{path}", f"must be a finite number, got {value!r}")
    x = float(value)
    if positive and x <= 0.0:
        raise ScenarioError(f"{path}", f"must be > 0, got {value!r}")
    if minimum is not None and x < minimum:
        raise ScenarioError(f"{path}", f"must be >= {minimum}, got {value!r}")
    return x


def _int(path: str, value: Any, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{path}", f"must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ScenarioError(f"{path}", f"must be {rng}, got {value!r}")
    return value


def _bool(path: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"{path}", f"must be true or false, got {value!r}")
    return value


def link_extents() -> tuple[float, float]:
    """Return the lengths L_i = l_i + h_i (m) of the two links from the arm parameter file."""
    from flexarm_sim.core.params import load_params

    p = load_params()
    return (p.link_length1 + p.tip_offset1, p.link_length2 + p.tip_offset2)


def validate(data: dict[str, Any], source: str = "<scenario>") -> Scenario:
    """Fill defaults and check every key; raise ScenarioError naming the key at fault."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}", "a scenario must be a YAML mapping")
    d = _merge(DEFAULTS, data)
    if not isinstance(d["name"], str) or not d["name"]:
        raise ScenarioError("name", f"must be a non-empty string, got {d['name']!r}")
    duration = _num(d, "duration", d["duration"], positive=True)
    dt = _num(d, "dt", d["dt"], positive=True)
    if dt > 0.1:
        raise ScenarioError("dt", f"{dt} s is not a plausible sample period (expected ~1e-3 s)")
    if duration < dt:
        raise ScenarioError("duration", f"must be at least one sample period dt = {dt} s, got {duration}")
    ratio = duration / dt
    if abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
        raise ScenarioError("duration", f"must be a whole number of samples dt = {dt} s, got {duration}")
    _int("modes", d["modes"], 1, 12)
    if d["mode"] not in MODES:
        raise ScenarioError("mode", f"must be one of {', '.join(MODES)}, got {d['mode']!r}")
    _int("seed", d["seed"], 0)
    for k in ("theta1", "theta2"):
        _num(d, f"initial_state.{k}", d["initial_state"][k])
    D = _num(d, "trajectory.D", d["trajectory"]["D"], positive=True)
    _num(d, "trajectory.move_time", d["trajectory"]["move_time"], positive=True)
    L1, L2 = link_extents()
    if D > L1 + L2:
        raise ScenarioError("trajectory.D", f"{D} m is beyond the arm's reach L1 + L2 = {L1 + L2:.3f} m")
    c = d["collision"]
    if c is not None:
        link = _int("collision.link", c["link"], 1, 2)
        pos = _num(d, "collision.position", c["position"], positive=True)
        reach = (L1, L2)[link - 1]
        if pos > reach:
            raise ScenarioError(
                "collision.position", f"{pos} m is beyond link {link} (length l + h = {reach:.3f} m)"
            )
        t_c = _num(d, "collision.time", c["time"], minimum=0.0)
        if t_c > duration:
            raise ScenarioError(
                "collision.time", f"{t_c} s is after the end of the run (duration {duration} s)"
            )
        _num(d, "collision.impulse", c["impulse"])
    ob = d["obstacle"]
    if ob is not None:
        for k in ("x", "y"):
            if ob[k] is None:
                raise ScenarioError(f"obstacle.{k}", "the post's centre is required (m, base frame)")
            _num(d, f"obstacle.{k}", ob[k])
        _num(d, "obstacle.radius", ob["radius"], positive=True)
        _num(d, "obstacle.stiffness", ob["stiffness"], positive=True)
        _num(d, "obstacle.damping", ob["damping"], minimum=0.0)
        if math.hypot(ob["x"], ob["y"]) - ob["radius"] > L1 + L2:
            raise ScenarioError(
                "obstacle",
                f"the post at ({ob['x']}, {ob['y']}) m is out of the arm's reach L1 + L2 = {L1 + L2:.3f} m",
            )
    tr = d["truth"]
    if tr is not None:
        from flexarm_sim.core.params import FIELD_NAMES

        if tr["modes"] is not None:
            _int("truth.modes", tr["modes"], 1, 12)
        if tr["substeps"] is not None:
            _int("truth.substeps", tr["substeps"], 1, 1000)
        for key, f in tr["perturb"].items():
            if key not in FIELD_NAMES or key in ("dt", "n_modes"):
                raise ScenarioError(
                    f"truth.perturb.{key}",
                    "unknown arm parameter (arm_params.yaml keys; dt and N are "
                    "the scenario's dt and truth.modes)",
                )
            x = _num(d, f"truth.perturb.{key}", f, minimum=0.0)
            if x >= 1.0:
                raise ScenarioError(f"truth.perturb.{key}", f"a fraction in [0, 1), got {f!r}")
    if d["suspend_at"] is not None:
        at = _num(d, "suspend_at", d["suspend_at"], minimum=0.0)
        if at > duration:
            raise ScenarioError("suspend_at", f"{at} s is after the end of the run (duration {duration} s)")
    if d["reaction"] not in REACTIONS:
        raise ScenarioError("reaction", f"must be one of {', '.join(REACTIONS)}, got {d['reaction']!r}")
    det = d["detector"]
    if det["method"] not in METHODS:
        raise ScenarioError("detector.method", f"must be one of {', '.join(METHODS)}, got {det['method']!r}")
    _num(d, "detector.paper_threshold", det["paper_threshold"], positive=True)
    for key in ("nis_threshold", "strain_nis_threshold", "momentum_threshold"):
        if det[key] is not None:
            _num(d, f"detector.{key}", det[key], positive=True)
    p_fa = _num(d, "detector.false_alarm_probability", det["false_alarm_probability"], positive=True)
    if p_fa >= 1.0:
        raise ScenarioError("detector.false_alarm_probability", f"must be < 1, got {p_fa}")
    for k in ("process", "observation"):
        _bool(f"noise.{k}", d["noise"][k])
    for node, params in d["parameters"].items():
        for name, value in params.items():
            if not isinstance(name, str) or not name:
                raise ScenarioError(f"parameters.{node}", f"parameter names must be strings, got {name!r}")
            if isinstance(value, dict):
                raise ScenarioError(f"parameters.{node}.{name}", "nested mappings are not ROS parameters")
    files = d["parameter_files"]
    if not isinstance(files, list | tuple):
        raise ScenarioError("parameter_files", f"must be a list of ROS 2 parameter files, got {files!r}")
    base_dir = Path(source).parent if source and Path(source).is_file() else None
    resolved, file_params = [], {}
    for i, f in enumerate(files):
        path = _parameter_file(f"parameter_files[{i}]", f, base_dir)
        resolved.append(str(path))
        for node, params in read_parameter_file(path, f"parameter_files[{i}]").items():
            file_params.setdefault(node, {}).update(params)
    d["parameter_files"] = resolved
    named = data.get("detector") if isinstance(data.get("detector"), dict) else {}
    explicit = frozenset(k for k, v in named.items() if k.endswith("_threshold") and v is not None)
    return Scenario(data=d, source=source, file_parameters=file_params, explicit_thresholds=explicit)


def _parameter_file(key: str, f: Any, base_dir: Path | None) -> Path:
    if not isinstance(f, str) or not f:
        raise ScenarioError(f"{key}", f"must be a file name, got {f!r}")
    p = Path(f).expanduser()
    # as given (absolute, or from the working directory), then beside the scenario, then beside the
    # shipped scenarios (a shipped scenario copied elsewhere keeps its ../calibration/ files)
    rel = () if p.is_absolute() else tuple(d / p for d in (base_dir, SHIPPED_SCENARIOS) if d is not None)
    for cand in (p, *rel):
        if cand.is_file():
            return cand.resolve()
    raise ScenarioError(f"{key}", f"no such parameter file: {f}")


def read_parameter_file(path: Path, key: str = "parameter file") -> dict[str, dict[str, Any]]:
    """Flat parameters per node of a ROS 2 parameter file (``/**/ukf: ros__parameters: ...``).

    Section names are node names with any namespace (``/**/ukf``, ``/flexarm/ukf``, ``ukf``);
    only ``plant``, ``ukf`` and ``smc`` are accepted (the error names the file's key at fault).
    """
    from flexarm_sim.core.params import flatten_parameters

    try:
        doc = yaml.safe_load(Path(path).read_text()) or {}
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{key}", f"{path} is not valid YAML: {exc}") from None
    if not isinstance(doc, dict):
        raise ScenarioError(f"{key}", f"{path} must map node names to ros__parameters")
    out: dict[str, dict[str, Any]] = {}
    for section, body in doc.items():
        node = str(section).rstrip("/").rsplit("/", 1)[-1]
        if node not in PARAMETER_FILE_NODES:
            raise ScenarioError(
                f"{key}",
                f"{path}: section {section!r} is not one of the nodes {', '.join(PARAMETER_FILE_NODES)}",
            )
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
            raise ScenarioError(f"{key}", f"{path}: section {section!r} needs a ros__parameters mapping")
        out.setdefault(node, {}).update(flatten_parameters(body["ros__parameters"]))
    return out


def load(path: str | Path, sets: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Read a scenario YAML file, apply ``--set`` overrides in order, validate."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"{path}", "no such scenario file")
    try:
        raw = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}", f"not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}", "a scenario must be a YAML mapping")
    for s in sets:
        raw = apply_set(raw, s)
    return validate(raw, source=str(p))

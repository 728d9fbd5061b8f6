# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Campaign files of ``flexarm campaign``: schema, validation naming the key, the runs they expand to.

A campaign YAML (``ros2_ws/config/campaigns/``) names a ``base`` scenario and what to sample
around it; every run is a scenario of its own (``RunSpec.scenario``), reproducible from the
campaign seed and the run's id. Keys:

* ``name``; ``base``: a scenario name or file; ``duration`` (s, null: the base's);
* ``runs``: runs with one impulse hit; ``collision_free_runs``: runs without (false alarms);
* ``seed``: campaign seed (run i uses plant seed ``seed * 100003 + i`` and draws its hit from
  it); ``truth``: the scenario key ``truth`` (the plant richer than the filter) or null;
* ``hits``: ``links`` (subset of [1, 2]), ``position`` [lo, hi] as a fraction of L_i, ``time``
  [lo, hi] s, ``impulse`` [lo, hi] N s (magnitude; the sign is drawn too), or one range per
  link, ``{1: [lo, hi], 2: [lo, hi]}`` (link 2 is lighter: the same impulse bends it ~3x more);
* ``reaction``: the smc reaction; ``detector``: the detector whose events drive the reaction
  (``nis`` | ``strain_nis`` | ``paper`` | ``momentum``); ``detectors``: the detectors evaluated
  side by side from the recorded statistics (``paper``: r(k) > ε, ``nis``: NIS > its threshold,
  ``strain_nis``: the strain channels' NIS, ``momentum``: the rigid arm's generalized-momentum
  residual, joints only, run beside the UKF);
* ``detection_window`` (s, default 20 ms): a hit counts as detected when its detector's event comes
  within this long of the impact (and no false alarm came before). 20 ms, because a hit on link 1's
  tip unit shows in the strain only as the first modes rise: at the shipped, calibrated thresholds
  the strain NIS sees it 5-15 ms on (the delay is reported beside the rate);
* ``obstacles``: ``runs`` runs in which the arm runs into a fixed post instead of an impulse
  hit: the post is placed so that link ``links`` at ``position`` (fraction of L_i) meets it at
  ``time`` [lo, hi] s of the nominal motion (``campaign_obstacles.place_obstacle``);
  ``radius`` [lo, hi] m;
* ``calibration`` (``flexarm campaign --calibrate``): ``runs`` collision-free runs of the truth
  model (seeds disjoint from the evaluation's), ``false_alarms_per_hour`` (the target),
  ``strain_model_error`` (``measure``: by covariance matching, a number, or null: the base's),
  ``passes`` of the measurement (``campaign_calibrate``);
* ``parameters``: raw node parameters as in a scenario.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from flexarm_launch.node_params import resolve_in, resolve_scenario
from flexarm_launch.scenario import ScenarioError, link_extents, validate

CAMPAIGN_DIR = Path(__file__).resolve().parents[2] / "config" / "campaigns"
DETECTORS = ("paper", "nis", "strain_nis", "momentum")

DEFAULTS: dict[str, Any] = {
    "name": "campaign",
    "base": "paper_collision",
    "duration": None,
    "runs": 20,
    "collision_free_runs": 5,
    "seed": 0,
    "truth": None,
    "hits": {"links": [1, 2], "position": [0.1, 1.0], "time": [0.5, 2.0], "impulse": [0.02, 0.2]},
    "reaction": "suspend",
    "detector": "nis",
    "detectors": ["paper", "nis"],
    "detection_window": 0.02,
    "obstacles": {
        "runs": 0,
        "links": [1, 2],
        "position": [0.3, 1.0],
        "time": [0.5, 1.8],
        "radius": [0.005, 0.02],
    },
    "calibration": {"runs": 60, "false_alarms_per_hour": 1.0, "strain_model_error": "measure", "passes": 2},
    "parameters": {"plant": {}, "ukf": {}, "smc": {}},
}
SEED_STRIDE = 100003
#: Calibration run j uses plant seed ``seed * SEED_STRIDE + CALIBRATION_SEED_OFFSET + j``.
CALIBRATION_SEED_OFFSET = 90000
#: Draws of an obstacle run's placement before the campaign gives up.
OBSTACLE_DRAWS = 50


class CampaignError(ValueError):
    """A campaign file is invalid; the message starts with the dotted key at fault."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: its id, inputs, and the scenario mapping to run."""

    run_id: int
    kind: str  # "hit" or "free"
    seed: int
    link: int | None
    position_m: float | None
    time_s: float | None
    impulse_Ns: float | None
    scenario: dict[str, Any]

    def inputs(self) -> dict[str, Any]:
        """The run's inputs as JSON (results.jsonl)."""
        return {
            "run_id": self.run_id,
            "kind": self.kind,
            "seed": self.seed,
            "link": self.link,
            "position_m": self.position_m,
            "time_s": self.time_s,
            "impulse_Ns": self.impulse_Ns,
        }


def resolve_campaign(arg: str) -> Path:
    """A path, or a bare name of a file in ``ros2_ws/config/campaigns`` (``mismatch``)."""
    return resolve_in(CAMPAIGN_DIR, arg)


def _pair(key: str, v: Any, lo: float, hi: float | None = None) -> tuple[float, float]:
    if not (isinstance(v, list | tuple) and len(v) == 2):
        raise CampaignError(f"{key}: must be [lo, hi], got {v!r}")
    a, b = (float(x) if isinstance(x, int | float) and not isinstance(x, bool) else math.nan for x in v)
    if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b and (hi is None or b <= hi)):
        rng = f"{lo} <= lo <= hi" + ("" if hi is None else f" <= {hi}")
        raise CampaignError(f"{key}: must be [lo, hi] with {rng}, got {v!r}")
    return a, b


def _impulses(v: Any, links: list[int]) -> dict[int, tuple[float, float]]:
    """``hits.impulse``: one [lo, hi] for every link, or ``{link: [lo, hi]}`` for each link drawn."""
    if isinstance(v, dict):
        out: dict[int, tuple[float, float]] = {}
        for k, pair in v.items():
            link = int(k) if isinstance(k, int | str) and str(k) in ("1", "2") else None
            if link is None:
                raise CampaignError(f"hits.impulse.{k}: the key must be a link, 1 or 2")
            out[link] = _pair(f"hits.impulse.{link}", pair, 0.0)
        missing = [x for x in links if x not in out]
        if missing:
            raise CampaignError(f"hits.impulse: no range for link {missing[0]} (hits.links draws it)")
        return out
    pair = _pair("hits.impulse", v, 0.0)
    return {1: pair, 2: pair}


def _count(key: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise CampaignError(f"{key}: must be an integer >= 0, got {v!r}")
    return v


def load_campaign(path: str | Path) -> dict[str, Any]:
    """Read and validate a campaign file; unknown keys are refused, naming the key."""
    p = Path(path)
    if not p.is_file():
        raise CampaignError(f"{path}: no such campaign file")
    try:
        raw = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError as exc:
        raise CampaignError(f"{path}: not valid YAML: {exc}") from None
    return validate_campaign(raw)


def validate_campaign(raw: Any) -> dict[str, Any]:
    """Fill defaults and check every key (the base scenario and every sampled run validate too)."""
    if not isinstance(raw, dict):
        raise CampaignError("a campaign must be a YAML mapping")
    c = copy.deepcopy(DEFAULTS)
    for key, value in raw.items():
        if key not in DEFAULTS:
            raise CampaignError(f"{key}: unknown key (allowed: {', '.join(sorted(DEFAULTS))})")
        if key in ("hits", "obstacles", "calibration"):
            if not isinstance(value, dict):
                raise CampaignError(f"{key}: must be a mapping {{{', '.join(DEFAULTS[key])}}}")
            for k, v in value.items():
                if k not in DEFAULTS[key]:
                    raise CampaignError(f"{key}.{k}: unknown key (allowed: {', '.join(DEFAULTS[key])})")
                c[key][k] = v
        elif key == "parameters":
            if not isinstance(value, dict):
                raise CampaignError("parameters: must be a mapping of node -> parameters")
            for node, params in value.items():
                if node not in DEFAULTS["parameters"] or not isinstance(params, dict):
                    raise CampaignError(f"parameters.{node}: unknown node or not a mapping")
                c["parameters"][node] = dict(params)
        else:
            c[key] = value
    if not isinstance(c["name"], str) or not c["name"]:
        raise CampaignError(f"name: must be a non-empty string, got {c['name']!r}")
    c["runs"] = _count("runs", c["runs"])
    c["collision_free_runs"] = _count("collision_free_runs", c["collision_free_runs"])
    if c["runs"] + c["collision_free_runs"] == 0:
        raise CampaignError("runs: the campaign has no run (runs + collision_free_runs = 0)")
    c["seed"] = _count("seed", c["seed"])
    links = c["hits"]["links"]
    if not (
        isinstance(links, list) and links and all(x in (1, 2) and not isinstance(x, bool) for x in links)
    ):
        raise CampaignError(f"hits.links: must be a non-empty list of 1 and/or 2, got {links!r}")
    c["hits"]["position"] = _pair("hits.position", c["hits"]["position"], 1e-6, 1.0)
    c["hits"]["time"] = _pair("hits.time", c["hits"]["time"], 0.0)
    c["hits"]["impulse"] = _impulses(c["hits"]["impulse"], c["hits"]["links"])
    ob = c["obstacles"]
    ob["runs"] = _count("obstacles.runs", ob["runs"])
    if not (
        isinstance(ob["links"], list)
        and ob["links"]
        and all(x in (1, 2) and not isinstance(x, bool) for x in ob["links"])
    ):
        raise CampaignError(f"obstacles.links: must be a non-empty list of 1 and/or 2, got {ob['links']!r}")
    ob["position"] = _pair("obstacles.position", ob["position"], 1e-6, 1.0)
    ob["time"] = _pair("obstacles.time", ob["time"], 0.0)
    ob["radius"] = _pair("obstacles.radius", ob["radius"], 1e-4, 0.1)
    cal = c["calibration"]
    cal["runs"] = _count("calibration.runs", cal["runs"])
    if cal["runs"] < 10:
        raise CampaignError(f"calibration.runs: at least 10 collision-free runs, got {cal['runs']!r}")
    fa = cal["false_alarms_per_hour"]
    if isinstance(fa, bool) or not isinstance(fa, int | float) or not (0.0 < float(fa) < 1e6):
        raise CampaignError(f"calibration.false_alarms_per_hour: must be a positive number, got {fa!r}")
    sme = cal["strain_model_error"]
    if not (
        sme is None
        or sme == "measure"
        or (isinstance(sme, int | float) and not isinstance(sme, bool) and sme >= 0)
    ):
        raise CampaignError(
            f"calibration.strain_model_error: measure, a number >= 0 (rad^2) or null, got {sme!r}"
        )
    cal["passes"] = _count("calibration.passes", cal["passes"])
    if c["runs"] + c["collision_free_runs"] + ob["runs"] > CALIBRATION_SEED_OFFSET:
        raise CampaignError(f"runs: at most {CALIBRATION_SEED_OFFSET} runs in all")
    for key, allowed in (("detector", DETECTORS),):
        if c[key] not in allowed:
            raise CampaignError(f"{key}: must be one of {', '.join(allowed)}, got {c[key]!r}")
    win = c["detection_window"]
    if isinstance(win, bool) or not isinstance(win, int | float) or not (0.0 < float(win) <= 1.0):
        raise CampaignError(f"detection_window: a time in (0, 1] s, got {win!r}")
    c["detection_window"] = float(win)
    dets = c["detectors"]
    if not (isinstance(dets, list) and dets and all(d in DETECTORS for d in dets)):
        raise CampaignError(f"detectors: must be a non-empty list of {', '.join(DETECTORS)}, got {dets!r}")

    base = resolve_scenario(str(c["base"]))
    if not base.is_file():
        raise CampaignError(f"base: no scenario {c['base']!r} (a file or a name in ros2_ws/config/scenarios)")
    c["base_path"] = str(base)
    try:
        base_raw = yaml.safe_load(base.read_text()) or {}
        c["base_scenario"] = _scenario_for(c, base_raw, seed=c["seed"], collision=None)
        checked = validate(c["base_scenario"], source=str(base))
        # the base's parameter_files as absolute paths: the runs are validated away from its directory
        c["base_scenario"]["parameter_files"] = list(checked["parameter_files"])
    except ScenarioError as exc:
        raise CampaignError(f"base ({base.name}): {exc}") from None
    base_sc = validate(c["base_scenario"]).data
    t_end = float(base_sc["duration"])
    c["base_dt"] = float(base_sc["dt"])
    if c["hits"]["time"][1] >= t_end:
        raise CampaignError(f"hits.time: the hits must come before the end of the run ({t_end} s)")
    if ob["runs"] and ob["time"][1] >= t_end:
        raise CampaignError(f"obstacles.time: the contacts must come before the end of the run ({t_end} s)")
    return c


def _scenario_for(c: dict[str, Any], base_raw: dict[str, Any], seed: int, collision: Any) -> dict[str, Any]:
    sc = copy.deepcopy(base_raw)
    sc["seed"] = int(seed)
    sc["collision"] = collision
    sc["truth"] = copy.deepcopy(c["truth"])
    sc["reaction"] = c["reaction"]
    if c["duration"] is not None:
        sc["duration"] = c["duration"]
    det = dict(sc.get("detector") or {})
    det["method"] = c["detector"]  # the thresholds are per method: switching keeps each its own
    sc["detector"] = det
    params = copy.deepcopy(sc.get("parameters") or {})
    for node, over in c["parameters"].items():
        params.setdefault(node, {}).update(over)
    if "momentum" in c["detectors"] or c["detector"] == "momentum":
        params.setdefault("ukf", {})["momentum_observer"] = True  # its statistic, recorded beside the UKF's
    sc["parameters"] = params
    return sc


def expand(c: dict[str, Any]) -> list[RunSpec]:
    """The campaign's runs: ``runs`` hit runs (ids 0..runs-1), then the collision-free ones."""
    base_raw = c["base_scenario"]
    L = link_extents()
    out: list[RunSpec] = []
    n_hit = c["runs"]
    for i in range(n_hit + c["collision_free_runs"]):
        seed = c["seed"] * SEED_STRIDE + i
        if i < n_hit:
            rng = np.random.default_rng(np.random.SeedSequence([c["seed"], i, 0x6869]))
            link = int(rng.choice(c["hits"]["links"]))
            x = float(rng.uniform(*c["hits"]["position"]) * L[link - 1])
            t = float(np.round(rng.uniform(*c["hits"]["time"]), 3))
            s0 = float(rng.uniform(*c["hits"]["impulse"][link]) * rng.choice([-1.0, 1.0]))
            col = {"link": link, "position": x, "time": t, "impulse": s0}
            out.append(RunSpec(i, "hit", seed, link, x, t, s0, _scenario_for(c, base_raw, seed, col)))
        else:
            out.append(
                RunSpec(i, "free", seed, None, None, None, None, _scenario_for(c, base_raw, seed, None))
            )
    ob = c["obstacles"]
    if ob["runs"]:
        from flexarm_launch.campaign_obstacles import place_obstacle

        n0 = n_hit + c["collision_free_runs"]
        for j in range(ob["runs"]):
            i = n0 + j
            seed = c["seed"] * SEED_STRIDE + i
            rng = np.random.default_rng(np.random.SeedSequence([c["seed"], i, 0x6F62]))
            sc = _scenario_for(c, base_raw, seed, None)
            base_data = validate(sc).data
            why = ""
            for _ in range(OBSTACLE_DRAWS):  # redraw what the placement refuses (~40 %: slow, graze, ...)
                link = int(rng.choice(ob["links"]))
                frac = float(rng.uniform(*ob["position"]))
                t = float(np.round(rng.uniform(*ob["time"]), 3))
                radius = float(rng.uniform(*ob["radius"]))
                try:
                    pl = place_obstacle(base_data, link, frac, t, radius)
                    break
                except ValueError as exc:
                    why = f"link {link}, {frac:.3f} L_{link}, t = {t} s: {exc}"
            else:
                raise CampaignError(
                    f"obstacles: run {i}: no placement in {OBSTACLE_DRAWS} draws (last: {why})"
                )
            sc["obstacle"] = dict(pl.obstacle)
            out.append(RunSpec(i, "obstacle", seed, link, pl.position_m, pl.time_s, None, sc))
    return out


def calibration_specs(c: dict[str, Any]) -> list[RunSpec]:
    """The collision-free calibration runs of ``flexarm campaign --calibrate`` (seeds of their own)."""
    base_raw = c["base_scenario"]
    out = []
    for j in range(c["calibration"]["runs"]):
        seed = c["seed"] * SEED_STRIDE + CALIBRATION_SEED_OFFSET + j
        out.append(
            RunSpec(j, "calibration", seed, None, None, None, None, _scenario_for(c, base_raw, seed, None))
        )
    return out

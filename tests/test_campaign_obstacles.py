# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``campaign_obstacles.place_obstacle``: the chosen link point meets the placed post at the chosen time.

Each case places a post on the nominal motion of ``nis_collision`` (no impulse), runs the offline
runner just past the predicted contact, and checks on the plant's true state that the first
sample with contact is the predicted one (within the tracking / beam-deflection offset of the true
arm from the undeflected reference) and that the contact is the intended link at the intended
point, the post on that link's deflected centre line. No ROS graph.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from flexarm_launch.campaign_obstacles import Placement, place_obstacle
from flexarm_launch.node_params import resolve_scenario
from flexarm_launch.runner import OfflineRun, build_graph, run_scenario
from flexarm_launch.scenario import OBSTACLE_KEYS, Scenario, link_extents, load
from flexarm_sim.core.contact import ContactModel, Obstacle

BASE = "nis_collision"
#: Largest offset (m) of the true centre line from the undeflected reference along the link's normal
#: at the contact: beam 1's quasi-static deflection under the reference acceleration (measured up to
#: ~3.6 mm) and the joint tracking error (~0.2 mm). The contact time is off by that over the speed.
MAX_OFFSET = 4.0e-3
#: The post's centre is R + b_i / 2 from the centre line at first touch; the first sample with
#: contact is at most one sample (|s| dt <= 0.7 mm) into it.
SURFACE_TOL = 1.0e-3


def _scenario(time_s: float) -> Scenario:
    """The base scenario without its impulse, run until just past time_s + 0.05 s."""
    return load(resolve_scenario(BASE), ["collision=null", f"duration={round(time_s + 0.05, 3)}"])


def _with_post(sc: Scenario, obstacle: dict[str, float]) -> Scenario:
    """The scenario with the post put in as ``--set`` overrides (as the launcher validates them)."""
    sets = ["collision=null", f"duration={sc['duration']}"]
    sets += [f"obstacle.{k}={obstacle[k]!r}" for k in OBSTACLE_KEYS]
    return load(resolve_scenario(BASE), sets)


def _first_contact(run: OfflineRun) -> int:
    hits = np.flatnonzero(run.contact_force > 0.0)
    assert hits.size, "the arm never touched the post"
    return int(hits[0])


# (link, fraction of L_i, time s): both links, beam and tip unit / tool, accelerating and braking
# phases of the minimum-jerk line; none of them the shipped obstacle scenarios' values.
CASES = [
    (1, 0.3, 1.0),
    (1, 0.45, 0.85),
    (1, 1.0, 0.85),
    (1, 0.8, 1.15),
    (2, 0.45, 1.45),
    (2, 0.6, 1.3),
    (2, 0.8, 1.45),
    (2, 1.0, 1.15),
]


@pytest.mark.parametrize(("link", "fraction", "time_s"), CASES)
def test_the_link_meets_the_post_when_and_where_placed(link: int, fraction: float, time_s: float) -> None:
    sc = _scenario(time_s)
    pl = place_obstacle(sc.data, link, fraction, time_s, radius=0.01)
    assert pl.link == link and pl.time_s == time_s
    assert pl.position_m == pytest.approx(fraction * link_extents()[link - 1])
    run_sc = _with_post(sc, pl.obstacle)
    run = run_scenario(run_sc)
    assert run.stopped_by_range_check is None
    dt = float(run_sc["dt"])
    k = _first_contact(run)
    err = k * dt - time_s
    # the first sample at or after the contact; off by the true arm's offset from the reference
    assert abs(err) <= dt + MAX_OFFSET / pl.speed_m_s, (err, pl)
    assert abs(err) <= 0.010, (err, pl)
    assert not run.contact_force[:k].any()  # nothing touched the post before
    # the contact on the plant's geometry: the intended link only, at the intended point, the post
    # on its deflected centre line (distance R + b/2 less the first sample's penetration)
    core, _, _, _ = build_graph(run_sc)
    ob = Obstacle(**pl.obstacle)
    cm = ContactModel(core.model, [ob])
    contacts = cm.evaluate(run.truth[k]).contacts
    assert [c.link for c in contacts] == [link], contacts
    c = contacts[0]
    assert abs(c.x - pl.position_m) <= 5e-3, (c.x, pl.position_m)
    half = 0.5 * (core.params.beam_thickness1 if link == 1 else core.params.beam_thickness2)
    dist = math.hypot(c.point[0] - ob.x, c.point[1] - ob.y)
    assert ob.radius + half - SURFACE_TOL <= dist <= ob.radius + half, dist
    assert 0.0 < c.penetration <= pl.speed_m_s * dt + SURFACE_TOL


def test_placement_geometry_and_contact_law() -> None:
    sc = _scenario(1.3)
    before = copy.deepcopy(sc.data)
    pl = place_obstacle(sc.data, 2, 0.6, 1.3, radius=0.015)
    assert sc.data == before  # the scenario is not modified
    assert isinstance(pl, Placement)
    assert set(pl.obstacle) == set(OBSTACLE_KEYS)
    law = {f.name: f.default for f in dataclasses.fields(Obstacle)}
    assert (pl.obstacle["stiffness"], pl.obstacle["damping"]) == (law["stiffness"], law["damping"])
    assert pl.obstacle["radius"] == 0.015 and pl.speed_m_s > 0.1
    custom = place_obstacle(sc.data, 2, 0.6, 1.3, radius=0.015, stiffness=1e5, damping=0.0)
    assert (custom.obstacle["stiffness"], custom.obstacle["damping"]) == (1e5, 0.0)
    assert (custom.obstacle["x"], custom.obstacle["y"]) == (pl.obstacle["x"], pl.obstacle["y"])
    # a larger post: its centre moves out along the same normal by the difference of the radii
    big = place_obstacle(sc.data, 2, 0.6, 1.3, radius=0.025)
    shift = math.hypot(big.obstacle["x"] - pl.obstacle["x"], big.obstacle["y"] - pl.obstacle["y"])
    assert shift == pytest.approx(0.010, abs=1e-12)
    _with_post(sc, pl.obstacle)  # a valid scenario


def _base() -> dict[str, Any]:
    return _scenario(2.95).data


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"link": 3}, "link: must be 1 or 2"),
        ({"link": True}, "link: must be 1 or 2"),
        ({"fraction": 0.0}, r"fraction: must be in \(0, 1\]"),
        ({"fraction": 1.2}, r"fraction: must be in \(0, 1\]"),
        ({"fraction": math.nan}, "fraction: must be finite"),
        ({"time_s": 0.0}, r"time_s: must be in \(0, duration"),
        ({"time_s": 3.5}, r"time_s: must be in \(0, duration"),  # after the end of the run
        ({"radius": 0.0}, "radius: must be > 0"),
        ({"radius": "0.01"}, "radius: must be a number"),
        ({"stiffness": 0.0}, "stiffness: must be > 0"),
        ({"damping": -1.0}, "damping: must be >= 0"),
        ({"time_s": 0.01}, "time_s: .* mm/s normal to the link"),  # the motion has hardly started
        ({"time_s": 2.5}, "time_s: .* mm/s normal to the link"),  # the motion is over: at rest
        # link 2 lies on the post from the start; link 1 sweeps past it first; the tool slides by
        ({"link": 2, "fraction": 0.6, "time_s": 0.7}, "time_s: .* touched by link 2 already at t = 0.000 s"),
        ({"link": 2, "fraction": 0.3, "time_s": 1.0}, "time_s: .* mm from link 1 at t = "),
        ({"link": 2, "fraction": 1.0, "time_s": 0.55}, "time_s: link 2 .* only grazes"),
        ({"link": 2, "fraction": 0.3, "time_s": 0.8, "radius": 0.3}, "radius: .* covers the base joint O1"),
    ],
)
def test_errors_name_the_argument(kwargs: dict[str, Any], message: str) -> None:
    args: dict[str, Any] = {"link": 1, "fraction": 0.5, "time_s": 1.0, "radius": 0.01, **kwargs}
    with pytest.raises(ValueError, match=f"^{message}"):
        place_obstacle(_base(), **args)

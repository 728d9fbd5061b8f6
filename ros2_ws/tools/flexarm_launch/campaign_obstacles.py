# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Obstacle runs of the campaign: a fixed round post that a chosen link point runs into at a chosen time.

``place_obstacle(scenario, link, fraction, time_s, radius)`` returns the scenario's ``obstacle``
mapping (a post of ``flexarm_sim.core.contact.Obstacle``) such that, on the scenario's nominal
motion, link ``link`` meets the post at ``position_m = fraction * L_i`` from its joint at about
``time_s``. Pure Python (no rclpy): the campaign calls it wherever it samples its runs.

Reference path. The arm is taken on the controller's reference: the configuration the smc node
builds from the scenario (``node_params.node_parameters`` -> ``config.validate`` ->
``config.build_model``, ``controller.build_trajectory``), mapped to joint angles and rates by its
``TwoLinkKinematics`` (eqs. 37-40; theta1, theta2 absolute). Neither the trajectory nor the
kinematics is re-implemented here. The beams are undeflected (v_eq of section 5.1 has u = 0).
The link geometry (L1 = l1 + h1, L_i, the beam thickness b_i) is the plant's: the arm parameters
the plant node loads, with the scenario's ``arm.*`` overrides and ``truth`` perturbations.

Geometry, as the plant's contact model has it (contact.py). What touches a post is a link's
centre line, beam and rigid tip unit alike, 0 <= x <= L_i:

    link 1:  r1(x) = x e1,                 link 2:  r2(x) = L1 e1 + x e2,

e_i = (cos theta_i, sin theta_i), n_i = (-sin theta_i, cos theta_i); a post of radius R touches
link i when its centre is R + b_i / 2 from that line (the beam's surface on the post's; the tip
units count with the beam's thickness). The point P = r_i(x) moves at

    link 1:  dP/dt = x w1 n1,              link 2:  dP/dt = L1 w1 n1 + x w2 n2;

only its part normal to the link, s = dP/dt . n_i, brings the line towards a post (the part along
e_i slides the link along itself). The post centre goes at

    c = P(t) + sign(s) n_i (R + b_i / 2),

on the side the point moves to: at t the line is tangent to the post's effective circle at P and
the distance from c to the line falls at |s| (the rotation of the line about P changes it only to
second order), so the link meets the post at t at its material point x.

Checks (``ValueError`` naming the argument): link not 1 or 2; fraction not in (0, 1]; time_s not
in (0, duration]; radius or stiffness not > 0, damping < 0; the point hardly moves normal to its
link at t (|s| < 1 mm/s: ``time_s``); the reference configuration touches the post before t (either
link, rigid segments against R + b_i / 2, sampled every dt) or the other link comes within
``MIN_CLEARANCE`` of it up to t (the true arm is a few mm off the reference: ``time_s``); the link
only grazes the post (the reference never pushes it ``MIN_PENETRATION`` into the post before the
run ends, e.g. at a link end that slides away along itself: ``time_s``); a post that covers the
base joint O1 or does not make a valid scenario (``radius``).

What the run gives (nis_collision without its impulse: the line D = 0.5 m in 2 s, NIS detector,
suspend; tests/test_campaign_obstacles.py). The first sample with contact is the first t_k at or
after the true contact, which is off the prediction by the true centre line's offset along n_i
from the undeflected reference, over |s|. The offset is mostly beam 1's quasi-static deflection
under the reference acceleration (up to ~3.6 mm measured, at mid-beam and tip: the point lags
while the motion accelerates, t < ~0.9 s, and leads while it brakes), plus ~0.2 mm of joint
tracking error. So fast points (|s| >= 0.3 m/s) meet the post within -7..+8 ms of time_s, slow
ones much earlier or later (link 1 at 0.23 m, t = 1.52 s, 39 mm/s: -29 ms); the campaign should
take the true contact time from the plant (``contact_force``), not time_s. Of 60 uniform draws
(link 1 or 2, fraction 0.1-1, time 0.5-2 s) 23 are refused (7 grazes, 3 too slow, 5 already on
the link's path, 8 passing within 2 mm of the other link); the other 37 all touch the intended
link first, within 5 mm of position_m. With the suspend (or compliant) reaction beam 1 bends at
most ~13 % of l1; with no reaction (``suspend_on_collision: false``) a link-1 post bends it past
the plant's range check (deflection_limit, 30 %) 170-220 ms after the contact and the run stops
there (exit 6) - after the first contact, which is what is placed here.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from flexarm_sim.core.obstacle import finite_number

#: Below this normal speed (m/s) of the chosen point a post would be grazed, not run into.
MIN_NORMAL_SPEED = 1e-3
#: The other link must stay this far (m) from the post's surface up to time_s on the reference.
MIN_CLEARANCE = 2e-3
#: The reference must push the chosen link this deep (m) into the post before the run ends.
MIN_PENETRATION = 1e-3


@dataclass(frozen=True)
class Placement:
    """A post and what the reference path predicts for it.

    obstacle : the scenario's ``obstacle`` mapping (x, y in m, base frame; radius in m; stiffness,
    damping of the Hunt-Crossley law); link : 1 or 2; position_m : contact point along the link, m
    from that link's joint (as ``collision.position``); time_s : when the undeflected link on the
    reference path first touches the post; speed_m_s : speed of that link point normal to the link
    at time_s on the reference path.
    """

    obstacle: dict[str, float]
    link: int
    position_m: float
    time_s: float
    speed_m_s: float


@dataclass(frozen=True)
class _Reference:
    """The controller's reference motion and the plant's link geometry of one scenario."""

    angles: Callable[[float], tuple[np.ndarray, np.ndarray]]  # t -> (theta, dtheta), absolute
    L: tuple[float, float]  # L_i = l_i + h_i (m); L[0] is also where link 2 starts
    half: tuple[float, float]  # b_i / 2 (m)
    dt: float
    duration: float


def _reference(scenario: dict[str, Any]) -> _Reference:
    """The reference as the smc node builds it; the link geometry as the plant node loads it."""
    from flexarm_controller.core import config as ccfg
    from flexarm_controller.core.controller import build_trajectory
    from flexarm_controller.core.kinematics import TwoLinkKinematics
    from flexarm_sim.core.params import load_params
    from flexarm_sim.plant_config import ARM_PREFIX, check_config

    from flexarm_launch.node_params import node_parameters
    from flexarm_launch.scenario import validate

    sc = validate(copy.deepcopy(scenario), source="<placement>")
    params = node_parameters(sc, autostart=True, min_subscribers=1)
    cfg = ccfg.validate({**ccfg.load_defaults(), **params["smc"]})
    model = ccfg.build_model(cfg)
    traj = build_trajectory(cfg)
    kin = TwoLinkKinematics(model.L1, model.L2, cfg.elbow)

    def angles(t: float) -> tuple[np.ndarray, np.ndarray]:
        jr = kin.joint_reference(traj.sample(t))
        return np.asarray(jr.theta, dtype=float), np.asarray(jr.dtheta, dtype=float)

    # the plant's arm, loaded as plant_config.build_plant loads it (arm.* overrides, truth)
    plant = params["plant"]
    values = {k: v for k, v in plant.items() if not k.startswith(ARM_PREFIX)}
    arm = {k[len(ARM_PREFIX) :]: v for k, v in plant.items() if k.startswith(ARM_PREFIX)}
    pc = check_config(values, arm)
    p = load_params(pc.params_file or None, overrides={**pc.arm_overrides, "dt": pc.dt, "n_modes": pc.modes})
    return _Reference(
        angles=angles,
        L=(float(p.rigid_length1), float(p.rigid_length2)),
        half=(0.5 * float(p.beam_thickness1), 0.5 * float(p.beam_thickness2)),
        dt=float(sc["dt"]),
        duration=float(sc["duration"]),
    )


def _links(ref: _Reference, theta: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """(origin, axis e_i) of the two undeflected links at absolute angles theta."""
    e1 = np.array([math.cos(theta[0]), math.sin(theta[0])])
    e2 = np.array([math.cos(theta[1]), math.sin(theta[1])])
    return (np.zeros(2), e1), (ref.L[0] * e1, e2)


def _clearance(ref: _Reference, t: float, c: np.ndarray, R: float) -> tuple[float, float]:
    """Gap (m) between the post's surface and each undeflected link's surface at t (< 0: penetration).

    As in the contact model, the joint O2 is link 1's (its x = L1): a post nearest to link 2 at its
    hub end does not count for link 2 (gap inf).
    """
    out = []
    for i, (o, e) in enumerate(_links(ref, ref.angles(t)[0])):
        a = min(float((c - o) @ e), ref.L[i])
        if a <= 0.0 and i == 1:
            out.append(math.inf)
            continue
        a = max(a, 0.0)
        out.append(float(np.linalg.norm(c - (o + a * e))) - (R + ref.half[i]))
    return out[0], out[1]


def place_obstacle(
    scenario: dict[str, Any],
    link: int,
    fraction: float,
    time_s: float,
    radius: float,
    stiffness: float | None = None,
    damping: float | None = None,
) -> Placement:
    """Place a post that link ``link`` at ``fraction * L_i`` runs into at ``time_s`` (module docstring).

    scenario : a validated scenario mapping (``scenario.load(...).data``; not modified, the post is
    not put into it); link : 1 or 2; fraction : of L_i = l_i + h_i, in (0, 1]; time_s : s, in
    (0, duration]; radius : post radius R (m); stiffness, damping : the contact law (None:
    contact.py's defaults). Raises ValueError naming the argument at fault.
    """
    from flexarm_sim.core.contact import Obstacle

    from flexarm_launch.scenario import ScenarioError, validate

    if isinstance(link, bool) or link not in (1, 2):
        raise ValueError(f"link: must be 1 or 2, got {link!r}")
    fraction = finite_number("fraction", fraction)
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction: must be in (0, 1] (of L_{link}), got {fraction!r}")
    time_s = finite_number("time_s", time_s)
    R = finite_number("radius", radius)
    if R <= 0.0:
        raise ValueError(f"radius: must be > 0 m, got {radius!r}")
    law = {f.name: f.default for f in dataclasses.fields(Obstacle)}
    k = float(law["stiffness"]) if stiffness is None else finite_number("stiffness", stiffness)
    lam = float(law["damping"]) if damping is None else finite_number("damping", damping)
    if k <= 0.0:
        raise ValueError(f"stiffness: must be > 0, got {stiffness!r}")
    if lam < 0.0:
        raise ValueError(f"damping: must be >= 0, got {damping!r}")
    ref = _reference(scenario)
    if not 0.0 < time_s <= ref.duration:
        raise ValueError(f"time_s: must be in (0, duration = {ref.duration:g}] s, got {time_s!r}")

    i, other = link - 1, 2 - link
    x = fraction * ref.L[i]
    theta, w = ref.angles(time_s)
    (_, e1), (o2, e2) = _links(ref, theta)
    n1, n2 = np.array([-e1[1], e1[0]]), np.array([-e2[1], e2[0]])
    if link == 1:
        P, V, n = x * e1, x * w[0] * n1, n1
    else:
        P, V, n = o2 + x * e2, ref.L[0] * w[0] * n1 + x * w[1] * n2, n2
    s = float(V @ n)
    where = f"link {link} at {x:.4f} m (fraction {fraction:g})"
    if abs(s) < MIN_NORMAL_SPEED:
        raise ValueError(
            f"time_s: {where} moves at {1e3 * abs(s):.3g} mm/s normal to the link at t = {time_s:g} s on "
            f"the reference path (< {1e3 * MIN_NORMAL_SPEED:g} mm/s): a post there would not be run into"
        )
    c = P + math.copysign(1.0, s) * n * (R + ref.half[i])
    at = f"the post at ({c[0]:.4f}, {c[1]:.4f}) m"
    if math.hypot(c[0], c[1]) <= R + ref.half[0]:
        raise ValueError(f"radius: {at} of radius {R:g} m covers the base joint O1")

    # On the reference path: nothing touches the post before time_s, the other link keeps clear of
    # it up to time_s, and the link goes on into it (not a graze) before the run ends.
    steps = math.ceil(time_s / ref.dt - 1e-9)
    for kk in range(steps + 1):
        t = min(kk * ref.dt, time_s)
        gap = _clearance(ref, t, c, R)
        if t < time_s and gap[i] <= 0.0:
            raise ValueError(
                f"time_s: {at} is touched by link {link} already at t = {t:.3f} s on the reference "
                f"path, before {where} meets it at {time_s:g} s"
            )
        if gap[other] < MIN_CLEARANCE:
            raise ValueError(
                f"time_s: {at} is {1e3 * gap[other]:.2f} mm from link {other + 1} at t = {t:.3f} s on "
                f"the reference path (< {1e3 * MIN_CLEARANCE:g} mm), before {where} meets it at {time_s:g} s"
            )
    deepest = 0.0
    kk = steps
    while deepest < MIN_PENETRATION:
        kk += 1
        t = kk * ref.dt
        if t > ref.duration + 1e-9:
            raise ValueError(
                f"time_s: {where} only grazes {at} on the reference path: it is {1e3 * deepest:.3g} mm "
                f"into it at most before the run ends ({ref.duration:g} s), < {1e3 * MIN_PENETRATION:g} mm"
            )
        deepest = max(deepest, -_clearance(ref, t, c, R)[i])

    obstacle = {"x": float(c[0]), "y": float(c[1]), "radius": R, "stiffness": k, "damping": lam}
    try:
        validate({**copy.deepcopy(scenario), "obstacle": obstacle}, source="<placement>")
    except ScenarioError as exc:
        raise ValueError(f"radius: {at} does not make a valid scenario: {exc}") from None
    return Placement(obstacle=obstacle, link=link, position_m=float(x), time_s=time_s, speed_m_s=abs(s))

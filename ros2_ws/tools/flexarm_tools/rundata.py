# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The series of a run as arrays (:class:`RunData`) and the basic series maths (pure, no rclpy).

:func:`run_from_messages` turns decoded bag messages into arrays (:func:`load_run` reads a bag);
``flexarm_tools.summary`` computes the figures of merit and ``flexarm_tools.plot`` draws the
paper's figures from them. Stamps are integer ns.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from flexarm_sim.core.beam_range import DEFLECTION_WARNING

#: Paper's threshold of r(k) (section 6.2).
PAPER_EPSILON = 1e-7
#: Paper's straight line X + Y = D (eq. 56), m.
PAPER_D = 0.5
#: Hold error is measured from this long after the detection to the end (s).
HOLD_SETTLE_S = 0.5
#: False-alarm probability of the NIS threshold when the bag does not say it: the ukf node's
#: default (one false alarm per hour at 1 kHz, flexarm_estimator/config/ukf.yaml) -> 36.09.
NIS_ALPHA = 1.0 / 3.6e6
#: Stamps below this (1 day) are simulation time and are shown as they are.
SIM_TIME_LIMIT_NS = 86_400 * 1_000_000_000
#: Deflection ratio max|u_i|/l_i past which the small-deflection beam model of eqs. (1)-(2)
#: is questionable (a warning; the plant's hard limit is 30 %).
SMALL_DEFLECTION_RATIO = DEFLECTION_WARNING

CONTRACT_KEYS = (
    "strain",
    "potentiometer",
    "torque_command",
    "state_estimate",
    "collision",
    "ground_truth",
    "reference",
    "controller_status",
    "clock",
)


def _empty2() -> np.ndarray:
    return np.zeros((0, 2))


def _empty_t() -> np.ndarray:
    return np.zeros(0, dtype=np.int64)


@dataclass
class CollisionEventData:
    """A CollisionEvent: stamp (ns) and what fired."""

    t_ns: int
    method: str
    statistic: float
    threshold: float
    link: int = 0
    position: float = math.nan


@dataclass
class RunData:
    """The series of one run, as arrays (stamps in integer ns).

    The ``gt_*`` arrays have one row per ground_truth sample, the ``status_*`` ones one per
    ControllerStatus. A column whose length does not match its stamps (a hand-built RunData,
    an old bag) counts as missing: NaN, False, "" or 0.
    """

    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    gt_t: np.ndarray = field(default_factory=_empty_t)
    gt_tip: np.ndarray = field(default_factory=_empty2)
    gt_collision: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    gt_torque: np.ndarray = field(default_factory=_empty2)
    #: max_x |u_i(x)| / l_i per beam (-), (K, 2); NaN in bags older than the field
    gt_deflection: np.ndarray = field(default_factory=_empty2)
    #: surface bending stress E (h_i / 2) max |u_i''| per beam (Pa), (K, 2); NaN in old bags
    gt_stress: np.ndarray = field(default_factory=_empty2)
    #: normal force of the obstacles on the arm (N), (K,); NaN in old bags
    gt_contact: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the plant's command counters in its last ground_truth (rejected, late, missing), None without one
    gt_counters: tuple[int, int, int] | None = None
    est_t: np.ndarray = field(default_factory=_empty_t)
    est_tip: np.ndarray = field(default_factory=_empty2)
    est_r: np.ndarray = field(default_factory=lambda: np.zeros(0))
    est_nis: np.ndarray = field(default_factory=lambda: np.zeros(0))
    est_threshold: np.ndarray = field(default_factory=lambda: np.zeros(0))
    est_detector: list[str] = field(default_factory=list)
    ref_t: np.ndarray = field(default_factory=_empty_t)
    ref_xy: np.ndarray = field(default_factory=_empty2)
    events: list[CollisionEventData] = field(default_factory=list)
    status_t: np.ndarray = field(default_factory=_empty_t)
    status_mode: list[str] = field(default_factory=list)
    status_hold: np.ndarray = field(default_factory=_empty2)
    #: ControllerStatus.reaction / stop_reason / safety_stops ("" and 0 in old bags)
    status_reaction: list[str] = field(default_factory=list)
    status_stop_reason: list[str] = field(default_factory=list)
    status_safety_stops: np.ndarray = field(default_factory=_empty_t)
    cmd_t: np.ndarray = field(default_factory=_empty_t)
    cmd_torque: np.ndarray = field(default_factory=_empty2)


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def topic_key(topic: str) -> str:
    """Contract key of a topic name: its last path component (``/flexarm/strain`` -> ``strain``)."""
    return topic.rstrip("/").rsplit("/", 1)[-1]


def _pair(msg: Any, name: str) -> list[float]:
    """A float64[2] field as two floats; NaN, NaN when the message (an old bag's) lacks it."""
    v = getattr(msg, name, None)
    if v is None:
        return [math.nan, math.nan]
    vals = [float(x) for x in list(v)[:2]]
    return vals + [math.nan] * (2 - len(vals))


def run_from_messages(messages: Iterable[tuple[str, int, Any]]) -> RunData:
    """Build a :class:`RunData` from ``(contract key, log_time ns, decoded message)`` triples.

    Fields added to the messages later (ArmState deflection_ratio, bending_stress,
    contact_force; ControllerStatus reaction, stop_reason, safety_stops) are read with
    defaults (NaN, "" and 0), so bags recorded before them still load.
    """
    cols: dict[str, list[Any]] = {k: [] for k in CONTRACT_KEYS}
    run = RunData()
    lo: int | None = None
    hi: int | None = None
    for key, t_ns, msg in messages:
        run.counts[key] = run.counts.get(key, 0) + 1
        lo = t_ns if lo is None else min(lo, t_ns)
        hi = t_ns if hi is None else max(hi, t_ns)
        if key in cols:
            cols[key].append(msg)
    run.start_ns, run.end_ns = lo or 0, hi or 0
    gt = cols["ground_truth"]
    if gt:
        run.gt_t = np.array([_stamp_ns(m.header) for m in gt], dtype=np.int64)
        run.gt_tip = np.array([[m.tip.x, m.tip.y] for m in gt], dtype=float)
        run.gt_collision = np.array([bool(m.collision_applied) for m in gt])
        run.gt_torque = np.array([list(m.applied_torque)[:2] for m in gt], dtype=float)
        run.gt_deflection = np.array([_pair(m, "deflection_ratio") for m in gt], dtype=float)
        run.gt_stress = np.array([_pair(m, "bending_stress") for m in gt], dtype=float)
        run.gt_contact = np.array([float(getattr(m, "contact_force", math.nan)) for m in gt], dtype=float)
        last = max(gt, key=lambda m: _stamp_ns(m.header))
        run.gt_counters = (int(last.rejected_commands), int(last.late_commands), int(last.missing_commands))
    est = cols["state_estimate"]
    if est:
        run.est_t = np.array([_stamp_ns(m.header) for m in est], dtype=np.int64)
        run.est_tip = np.array([[m.tip.x, m.tip.y] for m in est], dtype=float)
        run.est_r = np.array([m.residual_r for m in est], dtype=float)
        run.est_nis = np.array([m.nis for m in est], dtype=float)
        run.est_threshold = np.array([m.threshold for m in est], dtype=float)
        run.est_detector = [str(m.detector) for m in est]
    ref = cols["reference"]
    if ref:
        run.ref_t = np.array([_stamp_ns(m.header) for m in ref], dtype=np.int64)
        run.ref_xy = np.array([[m.point.x, m.point.y] for m in ref], dtype=float)
    run.events = [
        CollisionEventData(
            _stamp_ns(m.header),
            str(m.method),
            float(m.statistic),
            float(m.threshold),
            int(m.link),
            float(m.position),
        )
        for m in cols["collision"]
    ]
    run.events.sort(key=lambda e: e.t_ns)
    st = cols["controller_status"]
    if st:
        run.status_t = np.array([_stamp_ns(m.header) for m in st], dtype=np.int64)
        run.status_mode = [str(m.mode) for m in st]
        run.status_hold = np.array([[m.hold_position.x, m.hold_position.y] for m in st], dtype=float)
        run.status_reaction = [str(getattr(m, "reaction", "")) for m in st]
        run.status_stop_reason = [str(getattr(m, "stop_reason", "")) for m in st]
        run.status_safety_stops = np.array([int(getattr(m, "safety_stops", 0)) for m in st], dtype=np.int64)
    cmd = cols["torque_command"]
    if cmd:
        run.cmd_t = np.array([_stamp_ns(m.header) for m in cmd], dtype=np.int64)
        run.cmd_torque = np.array([list(m.torque)[:2] for m in cmd], dtype=float)
    return run


def load_run(path: str | Path, namespace: str | None = None) -> RunData:
    """Read the contract topics of a bag (optionally only those under ``namespace``)."""
    from . import bag

    prefix = None if namespace is None else "/" + namespace.strip("/") + "/"

    def triples() -> Iterable[tuple[str, int, Any]]:
        for m, msg in bag.read_decoded(path):
            if prefix is not None and not m.topic.startswith(prefix) and m.topic != "/clock":
                continue
            yield topic_key(m.topic), m.log_time, msg

    return run_from_messages(triples())


def _sort(t: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    order = np.argsort(t, kind="stable")
    return (t[order], *(a[order] for a in arrays))


def time_origin(run: RunData) -> int:
    """Stamp (ns) shown as t = 0: 0 for simulation time, the first stamp for epoch stamps."""
    return 0 if run.start_ns < SIM_TIME_LIMIT_NS else int(run.start_ns)


def tip_series(run: RunData) -> tuple[str, np.ndarray, np.ndarray]:
    """Return ``(source, t_ns, tip)``: ground truth if the bag has it, else the estimate."""
    if len(run.gt_t):
        return ("ground_truth", *_sort(run.gt_t, run.gt_tip))
    if len(run.est_t):
        return ("state_estimate", *_sort(run.est_t, run.est_tip))
    return "none", _empty_t(), _empty2()


def tracking_error(
    t_ns: np.ndarray, tip: np.ndarray, ref_t: np.ndarray, ref_xy: np.ndarray, line_d: float = PAPER_D
) -> tuple[str, np.ndarray, np.ndarray]:
    """Return ``(reference source, t_ns, error m)`` of the tip against the reference.

    With a reference series, samples are matched by equal stamps and the error is the
    Euclidean distance; without one it is the distance to the line X + Y = ``line_d``.
    """
    if len(ref_t):
        common, i_tip, i_ref = np.intersect1d(t_ns, ref_t, assume_unique=False, return_indices=True)
        err = np.linalg.norm(tip[i_tip] - ref_xy[i_ref], axis=1)
        return "reference", common, err
    err = np.abs(tip[:, 0] + tip[:, 1] - line_d) / math.sqrt(2.0) if len(tip) else np.zeros(0)
    return "line", t_ns, err


def chi2_4_quantile(p: float) -> float:
    """Quantile of the chi-square distribution with 4 degrees of freedom (CDF 1 - e^(-x/2)(1 + x/2))."""
    lo, hi = 0.0, 1000.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        cdf = 1.0 - math.exp(-mid / 2.0) * (1.0 + mid / 2.0)
        lo, hi = (mid, hi) if cdf < p else (lo, mid)
    return 0.5 * (lo + hi)


def thresholds(
    run: RunData, epsilon: float | None = None, nis_threshold: float | None = None
) -> dict[str, Any]:
    """Return the r and NIS thresholds to draw and where each came from.

    r: ``epsilon`` if given, else ``StateEstimate.threshold`` while ``detector == 'paper'``,
    else a 'paper' CollisionEvent's threshold, else the paper's 1e-7. NIS likewise with
    ``'nis'``, else the chi-square(4) quantile at 1 - 1/3.6e6 (the ukf default).
    """

    def pick(method: str) -> tuple[float | None, str]:
        vals = [
            th
            for th, d in zip(run.est_threshold, run.est_detector, strict=False)
            if d == method and np.isfinite(th)
        ]
        if vals:
            return float(vals[0]), "state_estimate.threshold"
        ev = [e.threshold for e in run.events if e.method == method and np.isfinite(e.threshold)]
        if ev:
            return float(ev[0]), "collision.threshold"
        return None, ""

    eps, eps_src = (epsilon, "option") if epsilon is not None else pick("paper")
    if eps is None:
        eps, eps_src = PAPER_EPSILON, "paper (1e-7)"
    nis, nis_src = (nis_threshold, "option") if nis_threshold is not None else pick("nis")
    if nis is None:
        nis, nis_src = chi2_4_quantile(1.0 - NIS_ALPHA), f"chi2(4) quantile 1-{NIS_ALPHA:g}"
    return {"epsilon": eps, "epsilon_source": eps_src, "nis": nis, "nis_source": nis_src}


def hold_point(run: RunData, after_ns: int | None = None) -> np.ndarray | None:
    """Return the suspend point: the first finite ``hold_position`` (at or after ``after_ns``)."""
    if not len(run.status_t):
        return None
    t, hold = _sort(run.status_t, run.status_hold)
    ok = np.all(np.isfinite(hold), axis=1)
    if after_ns is not None:
        ok &= t >= after_ns
    idx = np.flatnonzero(ok)
    return hold[idx[0]].copy() if len(idx) else None


def tip_at(t_ns: np.ndarray, tip: np.ndarray, when_ns: int) -> np.ndarray | None:
    """Return the tip sample at ``when_ns`` (the last one at or before it), None if none."""
    if not len(t_ns):
        return None
    i = int(np.searchsorted(t_ns, when_ns, side="right")) - 1
    return tip[max(i, 0)].copy()

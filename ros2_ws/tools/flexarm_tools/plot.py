# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm plot BAG [--out DIR]``: the paper's Figures 5-7 and figures of merit (pure, no rclpy).

Outputs (in ``--out``, default ``BAG/plots``):

* ``fig5_tracking.png`` (Figure 5): tip path X-Y (ground truth, or the estimate when the
  bag has no ground truth, e.g. hardware) against the reference (``reference`` topic, or
  the straight line X + Y = D of eq. 56), and the tracking error against time.
* ``fig6_detection.png`` (Figure 6): r(t) = ``StateEstimate.residual_r`` on a log scale
  with the threshold ε (paper: 1e-7), the NIS with its threshold below, vertical
  markers at the CollisionEvent stamps (dashed) and at the true impacts (dotted).
* ``fig7_suspend.png`` (Figure 7): tip path with the collision point (the tip at the first
  CollisionEvent stamp) and the suspend point (``ControllerStatus.hold_position``).
* ``summary.json``: figures of merit (see :func:`summarize`).

Times in the summary and on the axes are seconds of the message stamps; a bag with
epoch stamps (hardware) is shown relative to its first stamp (``time_origin_ns``).
The maths works on arrays (:class:`RunData`), so it is tested without ROS.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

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
    """The series of one run, as arrays (stamps in integer ns)."""

    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    gt_t: np.ndarray = field(default_factory=_empty_t)
    gt_tip: np.ndarray = field(default_factory=_empty2)
    gt_collision: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    gt_torque: np.ndarray = field(default_factory=_empty2)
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
    cmd_t: np.ndarray = field(default_factory=_empty_t)
    cmd_torque: np.ndarray = field(default_factory=_empty2)


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def topic_key(topic: str) -> str:
    """Contract key of a topic name: its last path component (``/flexarm/strain`` -> ``strain``)."""
    return topic.rstrip("/").rsplit("/", 1)[-1]


def run_from_messages(messages: Iterable[tuple[str, int, Any]]) -> RunData:
    """Build a :class:`RunData` from ``(contract key, log_time ns, decoded message)`` triples."""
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


def _s(ns: float | None, origin: int) -> float | None:
    return None if ns is None else (float(ns) - origin) / 1e9


def _f(x: float | None) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def summarize(
    run: RunData | str | Path,
    *,
    line_d: float = PAPER_D,
    hold_settle_s: float = HOLD_SETTLE_S,
    epsilon: float | None = None,
    nis_threshold: float | None = None,
) -> dict[str, Any]:
    """Return the figures of merit of a run (JSON-ready; lengths in m, times in s, torques in N·m).

    * ``tracking``: RMS / max / final tip error against the reference over the tracking
      phase (samples stamped before the first CollisionEvent; all samples without one).
    * ``first_collision_event``: stamp, method, statistic, threshold, link of the first event.
    * ``ground_truth_collision_time_s``: first ArmState with ``collision_applied``;
      ``detection_delay_s`` = first event - that.
    * ``hold``: suspend point and max tip distance from it, from ``hold_settle_s`` after the
      detection to the end.
    * ``peak_torque_Nm``: max |τ1|, |τ2| of the torque commands (else the applied torque).
    * ``estimation_tip_error``: RMS / max of the estimated against the true tip (simulation).
    * ``plant_commands``: the simulator's counters at its last sample (rejected, late, missing:
      intervals that began without their command; in lockstep 0) and the number of intervals.

    ``run`` may also be a bag path (read with :func:`load_run`).
    """
    if not isinstance(run, RunData):
        run = load_run(run)
    origin = time_origin(run)
    source, t, tip = tip_series(run)
    ref_t, ref_xy = _sort(run.ref_t, run.ref_xy) if len(run.ref_t) else (run.ref_t, run.ref_xy)
    ref_src, et, err = tracking_error(t, tip, ref_t, ref_xy, line_d)
    first = run.events[0] if run.events else None
    phase = et < first.t_ns if first is not None else np.ones(len(et), dtype=bool)
    e_phase = err[phase]
    tracking = {
        "reference_source": ref_src,
        "samples": int(len(e_phase)),
        "end_time_s": _s(int(et[phase][-1]), origin) if len(e_phase) else None,
        "rms_m": float(np.sqrt(np.mean(e_phase**2))) if len(e_phase) else None,
        "max_m": float(np.max(e_phase)) if len(e_phase) else None,
        "final_m": float(e_phase[-1]) if len(e_phase) else None,
    }
    gt_coll = run.gt_t[run.gt_collision] if len(run.gt_t) else _empty_t()
    gt_first = int(np.min(gt_coll)) if len(gt_coll) else None
    hold: dict[str, Any] | None = None
    if first is not None:
        hp = hold_point(run, first.t_ns)
        if hp is not None:
            from_ns = first.t_ns + int(round(hold_settle_s * 1e9))
            sel = t >= from_ns
            dist = np.linalg.norm(tip[sel] - hp, axis=1)
            hold = {
                "hold_position_m": [float(hp[0]), float(hp[1])],
                "from_time_s": _s(from_ns, origin),
                "samples": int(sel.sum()),
                "max_error_m": float(np.max(dist)) if len(dist) else None,
                "final_error_m": float(dist[-1]) if len(dist) else None,
            }
    if len(run.cmd_t):
        torque, torque_src = run.cmd_torque, "torque_command"
    elif len(run.gt_t):
        torque, torque_src = run.gt_torque, "ground_truth.applied_torque"
    else:
        torque, torque_src = _empty2(), "none"
    est_err = None
    if len(run.gt_t) and len(run.est_t):
        common, i_gt, i_est = np.intersect1d(run.gt_t, run.est_t, return_indices=True)
        d = np.linalg.norm(run.gt_tip[i_gt] - run.est_tip[i_est], axis=1)
        if len(d):
            est_err = {
                "samples": int(len(d)),
                "rms_m": float(np.sqrt(np.mean(d**2))),
                "max_m": float(np.max(d)),
            }
    th = thresholds(run, epsilon, nis_threshold)
    r_valid = run.est_r[np.isfinite(run.est_r)]
    return {
        "time_origin_ns": origin,
        "duration_s": (run.end_ns - run.start_ns) / 1e9,
        "start_time_s": _s(run.start_ns, origin),
        "samples": int(len(t)),
        "tip_source": source,
        "tracking": tracking,
        "collision_events": len(run.events),
        "first_collision_event": None
        if first is None
        else {
            "time_s": _s(first.t_ns, origin),
            "method": first.method,
            "statistic": _f(first.statistic),
            "threshold": _f(first.threshold),
            "link": first.link,
            "position_m": _f(first.position),
        },
        "ground_truth_collision_time_s": _s(gt_first, origin),
        "detection_delay_s": None if first is None or gt_first is None else (first.t_ns - gt_first) / 1e9,
        "hold": hold,
        "peak_torque_Nm": [float(np.max(np.abs(torque[:, i]))) for i in range(2)] if len(torque) else None,
        "peak_torque_source": torque_src,
        "estimation_tip_error": est_err,
        "plant_commands": None
        if run.gt_counters is None
        else dict(
            zip(("rejected", "late", "missing"), run.gt_counters, strict=True),
            intervals=max(0, len(run.gt_t) - 1),
        ),
        "residual_r_max": float(np.max(r_valid)) if len(r_valid) else None,
        "thresholds": th,
        "counts": dict(sorted(run.counts.items())),
    }


# ----------------------------------------------------------------------------- figures


def _figure(nrows: int, height: float) -> tuple[Any, list[Any]]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(nrows, 1, i + 1) for i in range(nrows)]
    return fig, axes


def _ref_path(ax: Any, run: RunData, line_d: float) -> None:
    if len(run.ref_t):
        _, ref = _sort(run.ref_t, run.ref_xy)
        ax.plot(ref[:, 0], ref[:, 1], "k--", lw=1.0, label="reference")
    else:
        ax.plot([line_d, 0.0], [0.0, line_d], "k--", lw=1.0, label=f"X + Y = {line_d:g} m")


def _path_axes(ax: Any) -> None:
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def figure5(run: RunData, path: Path, *, line_d: float = PAPER_D) -> Path:
    """Figure 5: tip path against the reference, and the tracking error against time."""
    origin = time_origin(run)
    source, t, tip = tip_series(run)
    fig, (ax, ax2) = _figure(2, 8.0)
    _ref_path(ax, run, line_d)
    if len(tip):
        ax.plot(tip[:, 0], tip[:, 1], "b-", lw=1.4, label=f"tip ({source})")
    ax.set_title("Tip position (cf. paper Fig. 5)")
    _path_axes(ax)
    ref_t, ref_xy = _sort(run.ref_t, run.ref_xy) if len(run.ref_t) else (run.ref_t, run.ref_xy)
    ref_src, et, err = tracking_error(t, tip, ref_t, ref_xy, line_d)
    if len(et):
        ax2.plot((et - origin) / 1e9, err * 1e3, "b-", lw=1.0)
    for e in run.events[:1]:
        ax2.axvline((e.t_ns - origin) / 1e9, color="r", ls="--", lw=1.0, label="collision detected")
        ax2.legend(loc="best", fontsize=8)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel(f"tip error vs {ref_src} [mm]")
    ax2.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    return path


def figure6(
    run: RunData, path: Path, *, epsilon: float | None = None, nis_threshold: float | None = None
) -> Path:
    """Figure 6: r(t) on a log scale with ε, the NIS with its threshold, collision markers."""
    origin = time_origin(run)
    th = thresholds(run, epsilon, nis_threshold)
    fig, (ax, ax2) = _figure(2, 7.0)
    t, r, nis = (
        _sort(run.est_t, run.est_r, run.est_nis)
        if len(run.est_t)
        else (
            _empty_t(),
            np.zeros(0),
            np.zeros(0),
        )
    )
    ts = (t - origin) / 1e9
    rows = (
        (ax, r, th["epsilon"], "r(t)", f"ε = {th['epsilon']:.3g} ({th['epsilon_source']})"),
        (ax2, nis, th["nis"], "NIS", f"threshold {th['nis']:.3g} ({th['nis_source']})"),
    )
    for a, y, thr, name, thr_label in rows:
        ok = np.isfinite(y) & (y > 0)
        if ok.any():
            a.semilogy(ts[ok], y[ok], "b-", lw=0.9, label=name)
        else:
            a.set_yscale("log")
            a.text(0.5, 0.5, f"no {name} in bag", transform=a.transAxes, ha="center")
        a.axhline(thr, color="k", ls="-.", lw=1.0, label=thr_label)
        for i, e in enumerate(run.events):
            a.axvline(
                (e.t_ns - origin) / 1e9,
                color="r",
                ls="--",
                lw=1.0,
                label="CollisionEvent" if i == 0 else None,
            )
        coll = run.gt_t[run.gt_collision] if len(run.gt_t) else []
        for i, tc in enumerate(coll):
            a.axvline((tc - origin) / 1e9, color="g", ls=":", lw=1.2, label="true impact" if i == 0 else None)
        a.grid(True, which="both", alpha=0.3)
        a.legend(loc="best", fontsize=8)
        a.set_xlabel("t [s]")
    ax.set_ylabel("r(t) [y²]")
    ax.set_title("Collision detection function r(t) (cf. paper Fig. 6)")
    ax2.set_ylabel("NIS")
    fig.savefig(path, dpi=110)
    return path


def figure7(run: RunData, path: Path, *, line_d: float = PAPER_D) -> Path:
    """Figure 7: tip path with the collision point and the suspend point."""
    source, t, tip = tip_series(run)
    fig, (ax,) = _figure(1, 6.0)
    _ref_path(ax, run, line_d)
    if len(tip):
        ax.plot(tip[:, 0], tip[:, 1], "b-", lw=1.4, label=f"tip ({source})")
    title = "Collision and suspend (cf. paper Fig. 7)"
    if run.events:
        first = run.events[0]
        cp = tip_at(t, tip, first.t_ns)
        if cp is not None:
            ax.plot(cp[0], cp[1], "rx", ms=11, mew=2, label="collision detected")
        hp = hold_point(run, first.t_ns)
        if hp is not None:
            ax.plot(hp[0], hp[1], "o", mfc="none", mec="m", ms=12, mew=2, label="suspend point")
        if cp is not None and len(tip):
            _zoom(ax, tip, cp, hp)
    else:
        title += ": no collision event in bag"
    ax.set_title(title)
    _path_axes(ax)
    fig.savefig(path, dpi=110)
    return path


def _zoom(ax: Any, tip: np.ndarray, cp: np.ndarray, hp: np.ndarray | None) -> None:
    """Inset zoomed on the collision and suspend points (the paths after the impact are small)."""
    pts = np.vstack([cp] + ([hp] if hp is not None else []))
    centre = pts.mean(axis=0)
    half = max(0.01, float(np.max(np.abs(pts - centre))) * 3)
    sub = ax.inset_axes((0.56, 0.42, 0.4, 0.4))
    sub.plot(tip[:, 0], tip[:, 1], "b-", lw=1.0)
    sub.plot(cp[0], cp[1], "rx", ms=9, mew=2)
    if hp is not None:
        sub.plot(hp[0], hp[1], "o", mfc="none", mec="m", ms=10, mew=2)
    sub.set_xlim(centre[0] - half, centre[0] + half)
    sub.set_ylim(centre[1] - half, centre[1] + half)
    sub.set_aspect("equal")
    sub.tick_params(labelsize=7)
    sub.set_title("zoom", fontsize=8)
    sub.grid(True, alpha=0.3)


def plot_run(
    run: RunData,
    out_dir: str | Path,
    *,
    line_d: float = PAPER_D,
    epsilon: float | None = None,
    nis_threshold: float | None = None,
    hold_settle_s: float = HOLD_SETTLE_S,
) -> dict[str, Path]:
    """Write the three figures and ``summary.json`` of ``run`` to ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "fig5": figure5(run, out / "fig5_tracking.png", line_d=line_d),
        "fig6": figure6(run, out / "fig6_detection.png", epsilon=epsilon, nis_threshold=nis_threshold),
        "fig7": figure7(run, out / "fig7_suspend.png", line_d=line_d),
    }
    summary = summarize(
        run, line_d=line_d, hold_settle_s=hold_settle_s, epsilon=epsilon, nis_threshold=nis_threshold
    )
    paths["summary"] = out / "summary.json"
    paths["summary"].write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return paths


def plot_bag(bag_path: str | Path, out_dir: str | Path | None = None, **kwargs: Any) -> dict[str, Path]:
    """Read a bag and write its figures and summary (default ``out_dir``: ``BAG/plots``)."""
    namespace = kwargs.pop("namespace", None)
    bag_dir = Path(bag_path) if Path(bag_path).is_dir() else Path(bag_path).parent
    return plot_run(load_run(bag_path, namespace), out_dir or bag_dir / "plots", **kwargs)


def main(argv: Sequence[str] | None = None) -> int:
    """Plot a bag; prints the written paths and returns 0 (1 if the bag cannot be read)."""
    from . import bag

    p = argparse.ArgumentParser(
        prog="flexarm plot", description="Paper figures 5-7 and summary.json of a bag."
    )
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--out", "-o", default=None, help="output directory (default BAG/plots)")
    p.add_argument("--namespace", default=None, help="only topics under this namespace")
    p.add_argument("--line-d", type=float, default=PAPER_D, help="D of the line X + Y = D (m), default 0.5")
    p.add_argument(
        "--epsilon", type=float, default=None, help="r(t) threshold to draw (default: from the bag)"
    )
    p.add_argument("--nis-threshold", type=float, default=None, help="NIS threshold to draw (default: bag)")
    p.add_argument("--hold-settle", type=float, default=HOLD_SETTLE_S, help="s after detection (default 0.5)")
    a = p.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        paths = plot_bag(
            a.bag,
            a.out,
            namespace=a.namespace,
            line_d=a.line_d,
            epsilon=a.epsilon,
            nis_threshold=a.nis_threshold,
            hold_settle_s=a.hold_settle,
        )
    except (bag.BagError, OSError) as exc:
        print(f"flexarm plot: {exc}", file=sys.stderr)
        return 1
    for path in paths.values():
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())

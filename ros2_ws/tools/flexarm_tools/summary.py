# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Figures of merit of a run, ``summary.json`` (pure, no rclpy).

:func:`summarize` computes them from a :class:`~flexarm_tools.rundata.RunData` (or a bag path):
tracking, detection, the ground-truth impact and contact, the hold after the detection, the
excursion, the model's validity range and the controller's modes. Times are seconds of the
message stamps; a bag with epoch stamps (hardware) is shown relative to its first stamp
(``time_origin_ns``). Lengths in m, forces in N, stresses in Pa, torques in N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flexarm_tools.rundata import (
    HOLD_SETTLE_S,
    PAPER_D,
    SMALL_DEFLECTION_RATIO,
    RunData,
    _empty2,
    _sort,
    hold_point,
    load_run,
    thresholds,
    time_origin,
    tip_series,
    tracking_error,
)


@dataclass
class _Truth:
    """The ground-truth columns sorted by stamp; missing columns NaN (False for the collision flag)."""

    t: np.ndarray
    tip: np.ndarray
    collision: np.ndarray
    contact: np.ndarray
    deflection: np.ndarray
    stress: np.ndarray


def _column(a: np.ndarray, n: int, shape: tuple[int, ...], fill: float | bool = math.nan) -> np.ndarray:
    a = np.asarray(a)
    if len(a) == n:
        return a
    return np.full((n, *shape), fill, dtype=bool if isinstance(fill, bool) else float)


def _truth(run: RunData) -> _Truth:
    n = len(run.gt_t)
    t, tip, coll, contact, defl, stress = _sort(
        np.asarray(run.gt_t, dtype=np.int64),
        _column(run.gt_tip, n, (2,)).astype(float),
        _column(run.gt_collision, n, (), False).astype(bool),
        _column(run.gt_contact, n, ()).astype(float),
        _column(run.gt_deflection, n, (2,)).astype(float),
        _column(run.gt_stress, n, (2,)).astype(float),
    )
    return _Truth(t, tip, coll, contact, defl, stress)


@dataclass
class Impact:
    """The ground-truth impact: the first ArmState with ``collision_applied`` or ``contact_force > 0``."""

    t_ns: int
    #: "contact" if contact_force > 0 at that sample, else "impulse"
    kind: str
    #: ground-truth tool point (X, Y) at that sample, m
    tip: np.ndarray
    #: contact force at that sample, N (NaN in old bags)
    contact_force: float


def ground_truth_impact(run: RunData) -> Impact | None:
    """Return the ground-truth impact of ``run`` (None without ground truth or without an impact)."""
    g = _truth(run)
    in_contact = np.nan_to_num(g.contact, nan=0.0) > 0
    idx = np.flatnonzero(g.collision | in_contact)
    if not len(idx):
        return None
    i = int(idx[0])
    kind = "contact" if in_contact[i] else "impulse"
    return Impact(int(g.t[i]), kind, g.tip[i].copy(), float(g.contact[i]))


def _s(ns: float | None, origin: int) -> float | None:
    return None if ns is None else (float(ns) - origin) / 1e9


def _f(x: float | None) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


def _max(x: np.ndarray | None) -> float | None:
    """Largest finite value, None if there is none."""
    if x is None:
        return None
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.max(x)) if len(x) else None


def _last(x: np.ndarray | None) -> float | None:
    return _f(x[-1]) if x is not None and len(x) else None


def _xy(p: np.ndarray | None) -> list[float] | None:
    return None if p is None else [float(p[0]), float(p[1])]


def arm_limits(params: Any | None = None) -> tuple[float | None, float | None]:
    """Return (reach L1 + L2 in m, yield stress in Pa) of ``params`` (default: ``load_params()``).

    None for what cannot be had (no flexarm_sim, a parameter file without the key).
    """
    if params is None:
        try:
            from flexarm_sim.core.params import load_params

            params = load_params()
        except Exception:  # noqa: BLE001 (no flexarm_sim, or a stale parameter file: no limits)
            return None, None
    try:
        reach: float | None = float(params.rigid_length1 + params.rigid_length2)
    except (AttributeError, TypeError):
        reach = None
    ys = getattr(params, "yield_stress", None)
    return reach, None if ys is None else float(ys)


def _contact(g: _Truth, origin: int) -> dict[str, Any] | None:
    on = np.flatnonzero(np.nan_to_num(g.contact, nan=0.0) > 0)
    if not len(on):
        return None
    first, last = int(on[0]), int(on[-1])
    return {
        "first_time_s": _s(int(g.t[first]), origin),
        "last_time_s": _s(int(g.t[last]), origin),
        "samples": int(len(on)),
        "max_force_N": float(np.max(g.contact[on])),
        "ended": bool(last < len(g.t) - 1),
    }


def _hold(
    run: RunData,
    t: np.ndarray,
    tip: np.ndarray,
    first_ns: int,
    settle_s: float,
    impact: Impact | None,
    origin: int,
) -> dict[str, Any] | None:
    hp = hold_point(run, first_ns)
    true_tip = impact.tip if impact is not None else None
    if hp is None and true_tip is None:
        return None
    from_ns = first_ns + int(round(settle_s * 1e9))
    sel = t >= from_ns
    d_true = None if true_tip is None else np.linalg.norm(tip[sel] - true_tip, axis=1)
    d_hp = None if hp is None else np.linalg.norm(tip[sel] - hp, axis=1)
    if d_true is not None:
        d, ref_name, ref_pos = d_true, "ground_truth_impact", true_tip
    else:
        d, ref_name, ref_pos = d_hp, "hold_point", hp
    return {
        "hold_position_m": _xy(hp),
        "from_time_s": _s(from_ns, origin),
        "samples": int(sel.sum()),
        "reference_point": ref_name,
        "reference_position_m": _xy(ref_pos),
        "max_error_m": _max(d),
        "final_error_m": _last(d),
        "hold_point_max_error_m": _max(d_hp),
        "hold_point_final_error_m": _last(d_hp),
        "hold_point_offset_m": None
        if hp is None or true_tip is None
        else float(np.linalg.norm(hp - true_tip)),
    }


def _excursion(
    run: RunData,
    source: str,
    t: np.ndarray,
    tip: np.ndarray,
    first_ns: int,
    impact: Impact | None,
    reach: float | None,
    origin: int,
) -> dict[str, Any]:
    hp = hold_point(run, first_ns)
    sel = t >= first_ns
    after = tip[sel]
    base = np.linalg.norm(after, axis=1)  # the tip is in the base frame O1XY: |tip| = distance from O1
    max_base = _max(base)
    final_base = _last(base)
    return {
        "from_time_s": _s(first_ns, origin),
        "samples": int(sel.sum()),
        "tip_source": source,
        "max_from_hold_point_m": None if hp is None else _max(np.linalg.norm(after - hp, axis=1)),
        "max_from_impact_m": None if impact is None else _max(np.linalg.norm(after - impact.tip, axis=1)),
        "max_from_base_m": max_base,
        "final_from_base_m": final_base,
        "reach_m": reach,
        # 1 µm of slack: a straight arm's tool is at the reach itself, up to rounding
        "outside_reach": None if reach is None or max_base is None else bool(max_base > reach + 1e-6),
        "ended_outside_reach": None
        if reach is None or final_base is None
        else bool(final_base > reach + 1e-6),
    }


def range_warnings(
    deflection_peak: list[float | None], stress_peak: list[float | None], yield_stress: float | None
) -> list[str]:
    """Warnings of the model's validity range: a beam past 5 % deflection, a beam past yield."""
    out = []
    for i, d in enumerate(deflection_peak, start=1):
        if d is not None and d > SMALL_DEFLECTION_RATIO:
            out.append(
                f"beam {i} deflection peaked at {100 * d:.1f} % of l{i} "
                f"(> {100 * SMALL_DEFLECTION_RATIO:.0f} %: outside the small-deflection model)"
            )
    for i, s in enumerate(stress_peak, start=1):
        if s is not None and yield_stress is not None and s > yield_stress:
            out.append(
                f"beam {i} bending stress peaked at {s / 1e9:.3g} GPa > yield {yield_stress / 1e9:.2f} GPa"
            )
    return out


def _peaks(t: np.ndarray, a: np.ndarray, origin: int) -> tuple[list[float | None], list[float | None]]:
    """Per column: the largest finite value and its time (None, None for a column without one)."""
    vals: list[float | None] = []
    times: list[float | None] = []
    for i in range(a.shape[1]):
        ok = np.flatnonzero(np.isfinite(a[:, i]))
        if not len(ok):
            vals.append(None)
            times.append(None)
            continue
        k = int(ok[np.argmax(a[ok, i])])
        vals.append(float(a[k, i]))
        times.append(_s(int(t[k]), origin))
    return vals, times


def _range(g: _Truth, yield_stress: float | None, origin: int) -> dict[str, Any] | None:
    if not (np.isfinite(g.deflection).any() or np.isfinite(g.stress).any()):
        return None  # no ground truth, or a bag older than the range fields
    d_peak, d_time = _peaks(g.t, g.deflection, origin)
    s_peak, s_time = _peaks(g.t, g.stress, origin)
    return {
        "deflection_ratio_peak": d_peak,
        "deflection_peak_time_s": d_time,
        "bending_stress_peak_Pa": s_peak,
        "bending_stress_peak_time_s": s_time,
        "yield_stress_Pa": yield_stress,
        "small_deflection_ratio": SMALL_DEFLECTION_RATIO,
        "warnings": range_warnings(d_peak, s_peak, yield_stress),
    }


#: a stop has settled once the tool stays this close to where it ends (m)
STOP_SETTLE_M = 0.005


def _first_left_tracking(run: RunData) -> int | None:
    """Stamp (ns) of the first controller status not TRACKING, None if there is none."""
    n = len(run.status_t)
    if not n or len(run.status_mode) != n:
        return None
    st, mode = _sort(np.asarray(run.status_t, dtype=np.int64), np.array(list(run.status_mode), dtype=object))
    left = np.flatnonzero(mode != "TRACKING")
    return int(st[left[0]]) if len(left) else None


def _stop(run: RunData, t: np.ndarray, tip: np.ndarray, g: _Truth, origin: int) -> dict[str, Any] | None:
    """The first stop (the controller leaving TRACKING): its distance, settling time and range."""
    n = len(run.status_t)
    if not n or len(run.status_mode) != n or not len(t):
        return None
    st, mode = _sort(np.asarray(run.status_t, dtype=np.int64), np.array(list(run.status_mode), dtype=object))
    left = np.flatnonzero(mode != "TRACKING")
    if not len(left):
        return None
    t_s = int(st[left[0]])
    sel = t >= t_s
    if not sel.any():
        return None
    after, ta = tip[sel], t[sel]
    dist = np.linalg.norm(after - after[0], axis=1)
    off = np.linalg.norm(after - after[-1], axis=1)
    out_of = np.flatnonzero(off > STOP_SETTLE_M)
    settle = None
    if len(out_of) == 0:
        settle = 0.0
    elif out_of[-1] < len(off) - 1:
        settle = (int(ta[out_of[-1] + 1]) - t_s) / 1e9
    speed = None
    if len(ta) > 1 and ta[1] > ta[0]:
        speed = float(np.linalg.norm(after[1] - after[0]) / ((ta[1] - ta[0]) / 1e9))
    defl = g.deflection[g.t >= t_s] if len(g.t) else np.empty((0, 2))
    peaks = [_max(defl[:, i]) for i in range(2)] if len(defl) else [None, None]
    return {
        "start_time_s": _s(t_s, origin),
        "mode": str(mode[left[0]]),
        "tool_speed_at_start_m_s": speed,
        "distance_m": float(dist.max()),
        "settle_time_s": settle,
        "settle_radius_m": STOP_SETTLE_M,
        "deflection_ratio_peak": peaks,
        "left_range": any(p is not None and p > SMALL_DEFLECTION_RATIO for p in peaks),
    }


def _controller(run: RunData, origin: int) -> dict[str, Any] | None:
    n = len(run.status_t)
    if not n:
        return None

    def col(values: list[str]) -> np.ndarray:
        return np.array(list(values) if len(values) == n else [""] * n, dtype=object)

    stops = np.asarray(
        run.status_safety_stops if len(run.status_safety_stops) == n else np.zeros(n), dtype=np.int64
    )
    t, mode, reaction, reason, stops = _sort(
        np.asarray(run.status_t, dtype=np.int64),
        col(run.status_mode),
        col(run.status_reaction),
        col(run.status_stop_reason),
        stops,
    )
    modes: list[dict[str, Any]] = []
    for ti, m in zip(t, mode, strict=True):
        if not modes or modes[-1]["mode"] != m:
            modes.append({"mode": str(m), "time_s": _s(int(ti), origin)})
    stopped = np.flatnonzero(mode == "STOPPED")
    stop_reason = None
    if len(stopped):
        reasons = [str(r) for r in reason[stopped[0] :] if r]
        stop_reason = reasons[0] if reasons else ""
    named = [str(r) for r in reaction if r]
    return {
        "reaction": named[-1] if named else None,
        "stopped_time_s": _s(int(t[stopped[0]]), origin) if len(stopped) else None,
        "stop_reason": stop_reason,
        "safety_stops": int(np.max(stops)),
        "modes": modes,
    }


def summarize(
    run: RunData | str | Path,
    *,
    line_d: float = PAPER_D,
    hold_settle_s: float = HOLD_SETTLE_S,
    epsilon: float | None = None,
    nis_threshold: float | None = None,
    params: Any | None = None,
) -> dict[str, Any]:
    """Return the figures of merit of a run (JSON-ready; lengths in m, times in s, torques in N·m).

    * ``tracking``: RMS / max / final tip error against the reference over the tracking
      phase (samples stamped before the first CollisionEvent and before the controller's
      first status other than TRACKING, e.g. a commanded suspend; all samples without either).
    * ``first_collision_event``: stamp, method, statistic, threshold, link of the first event.
    * ``ground_truth_collision_time_s``: first ArmState with ``collision_applied``.
    * ``impact``: the ground-truth impact, the first ArmState with ``collision_applied`` or
      ``contact_force > 0``: ``time_s``, ``kind`` ("contact" if contact_force > 0 there, else
      "impulse"), ``tip_m`` (the true tool point there), ``contact_force_N``; None without one.
    * ``detection_delay_s``: first CollisionEvent - ``impact.time_s`` (negative: before it).
    * ``contact``: ``first_time_s`` / ``last_time_s`` / ``samples`` with contact_force > 0,
      ``max_force_N``, ``ended`` (the last contact sample is before the last sample); None
      without contact.
    * ``hold``: from ``hold_settle_s`` after the first event to the end, tool = ground-truth
      tip (else the estimate): ``max_error_m`` / ``final_error_m`` = distance from the true
      tip at the impact (``reference_point`` "ground_truth_impact") when the bag has one,
      else from the controller's hold point ("hold_point"); ``hold_point_max_error_m`` /
      ``hold_point_final_error_m`` against the hold point; ``hold_point_offset_m`` =
      |hold point - true tip at the impact|.
    * ``excursion``: from the first event on, the largest tool distance from the hold point,
      from the true impact tip and from the base; ``reach_m`` = L1 + L2, ``outside_reach``
      (the largest distance from the base exceeds it), ``ended_outside_reach`` (the last one).
    * ``range``: peaks over the run of the deflection ratio (-) and the bending stress (Pa)
      per beam with their times, ``yield_stress_Pa``, ``warnings`` (> 5 % deflection,
      > yield); None without the range fields (no ground truth, or an older bag).
    * ``stop``: the first stop (the controller leaving TRACKING: a suspend, a retract, a safety
      stop): ``start_time_s``, ``mode``, ``tool_speed_at_start_m_s``, ``distance_m`` (the
      farthest the tool got from where the stop began), ``settle_time_s`` (until the tool stays
      within ``settle_radius_m`` of where it ends; None if it never does), and the beams'
      ``deflection_ratio_peak`` from the stop on with ``left_range`` (past 5 %); the tool is the
      ground truth where the bag has it. None without a stop.
    * ``controller``: ``reaction``, ``stopped_time_s`` (first STOPPED) and ``stop_reason``,
      ``safety_stops``, ``modes`` (distinct consecutive modes with their start times).
    * ``peak_torque_Nm``: max |τ1|, |τ2| of the torque commands (else the applied torque).
    * ``estimation_tip_error``: RMS / max of the estimated against the true tip (simulation).
    * ``plant_commands``: the simulator's counters at its last sample (rejected, late, missing:
      intervals that began without their command; in lockstep 0) and the number of intervals.

    ``run`` may also be a bag path (read with :func:`load_run`). ``params``: the arm's
    parameters for the reach and the yield stress (default flexarm_sim's ``load_params()``).
    """
    if not isinstance(run, RunData):
        run = load_run(run)
    origin = time_origin(run)
    source, t, tip = tip_series(run)
    ref_t, ref_xy = _sort(run.ref_t, run.ref_xy) if len(run.ref_t) else (run.ref_t, run.ref_xy)
    ref_src, et, err = tracking_error(t, tip, ref_t, ref_xy, line_d)
    first = run.events[0] if run.events else None
    phase = et < first.t_ns if first is not None else np.ones(len(et), dtype=bool)
    t_left = _first_left_tracking(run)
    if t_left is not None:  # a commanded suspend (set_suspend, suspend_at) ends the tracking too
        phase &= et < t_left
    e_phase = err[phase]
    tracking = {
        "reference_source": ref_src,
        "samples": int(len(e_phase)),
        "end_time_s": _s(int(et[phase][-1]), origin) if len(e_phase) else None,
        "rms_m": float(np.sqrt(np.mean(e_phase**2))) if len(e_phase) else None,
        "max_m": float(np.max(e_phase)) if len(e_phase) else None,
        "final_m": float(e_phase[-1]) if len(e_phase) else None,
    }
    g = _truth(run)
    gt_coll = g.t[g.collision]
    gt_first = int(gt_coll[0]) if len(gt_coll) else None
    impact = ground_truth_impact(run)
    reach, yield_stress = arm_limits(params)
    hold = excursion = None
    if first is not None:
        hold = _hold(run, t, tip, first.t_ns, hold_settle_s, impact, origin)
        excursion = _excursion(run, source, t, tip, first.t_ns, impact, reach, origin)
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
        "impact": None
        if impact is None
        else {
            "time_s": _s(impact.t_ns, origin),
            "kind": impact.kind,
            "tip_m": _xy(impact.tip),
            "contact_force_N": _f(impact.contact_force),
        },
        "detection_delay_s": None if first is None or impact is None else (first.t_ns - impact.t_ns) / 1e9,
        "contact": _contact(g, origin),
        "hold": hold,
        "excursion": excursion,
        "range": _range(g, yield_stress, origin),
        "stop": _stop(run, t, tip, g, origin),
        "controller": _controller(run, origin),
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

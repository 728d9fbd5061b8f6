# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The lines ``flexarm launch`` and ``flexarm run`` print about a run, from its ``summarize()``.

Detection and its delay after the ground-truth impact, contact, tracking, the hold error against
the true impact point and against the controller's own hold point, the excursion, the model's
range with its warnings, the controller's modes and any safety stop, realtime counters.
"""

from __future__ import annotations

import math
from typing import Any


def _mm(v: Any) -> str | None:
    return f"{1e3 * v:.2f}" if isinstance(v, (int, float)) and math.isfinite(v) else None


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def summary_lines(
    summary: dict[str, Any],
    *,
    event: Any | None = None,
    scheduled_impact_s: float | None = None,
    mode: str = "lockstep",
    origin_s: float | None = None,
) -> list[str]:
    """The lines ``flexarm launch`` prints about a run (only what ``summary`` has).

    ``summary``: :func:`flexarm_tools.summary.summarize` of the bag ({} without one);
    ``event``: the first CollisionEvent the launcher saw (None: none); ``scheduled_impact_s``:
    the scenario's impulse time (the delay's reference when there is no bag); ``origin_s``: the
    stamp of the run's first sample (a driver's clock has any origin; default: the bag's
    ``time_origin_ns``, else 0), so that every time printed is from the first sample.
    """
    lines: list[str] = []
    impact = summary.get("impact") or None
    if origin_s is None:
        origin_s = float(summary.get("time_origin_ns") or 0) * 1e-9
    if event is not None:
        st = event.header.stamp  # in integer ns: a clock of origin 5e6 s leaves no -0.000 behind
        t_det = (st.sec * 1_000_000_000 + st.nanosec - round(origin_s * 1e9)) * 1e-9
        lines.append(
            f"collision detected at t = {t_det:.3f} s by '{event.method}' "
            f"(statistic {event.statistic:.3g} > threshold {event.threshold:.3g})"
        )
        delay = summary.get("detection_delay_s")
        if impact is not None and _num(delay):
            where = f"the ground-truth impact ({impact['kind']}) at t = {impact['time_s']:.3f} s"
            if delay >= 0:
                lines.append(f"detection delay: {1e3 * delay:.1f} ms after {where}")
            else:
                lines.append(f"warning: the collision event came {-1e3 * delay:.1f} ms before {where}")
        elif scheduled_impact_s is not None:
            lines.append(
                f"detection delay: {1e3 * (t_det - scheduled_impact_s):.1f} ms after the impact at "
                f"{scheduled_impact_s} s"
            )
    elif impact is not None:
        lines.append(f"no collision detected (ground-truth {impact['kind']} at t = {impact['time_s']:.3f} s)")
    elif scheduled_impact_s is not None:
        lines.append("no collision detected")
    else:
        lines.append("no collision event (none scheduled)")
    contact = summary.get("contact") or None
    if contact is not None:
        lines.append(
            f"contact: t = {contact['first_time_s']:.3f} to {contact['last_time_s']:.3f} s "
            f"({contact['samples']} samples), max force {contact['max_force_N']:.3g} N, "
            + ("ended" if contact["ended"] else "still in contact at the end")
        )
    tracking = summary.get("tracking") or {}
    end = tracking.get("end_time_s")
    for v, label in (
        (tracking.get("rms_m"), "tracking RMS" + (f" (up to t = {end:.3f} s)" if end is not None else "")),
        (tracking.get("max_m"), "tracking max"),
    ):
        if _mm(v) is not None:
            lines.append(f"{label}: {_mm(v)} mm")
    hold = summary.get("hold") or {}
    since = f" (from t = {hold['from_time_s']:.3f} s)" if _num(hold.get("from_time_s")) else ""
    main_ref = "ground-truth impact point" if hold.get("reference_point") == "ground_truth_impact" else None
    for ref, max_key, end_key in (
        (main_ref, "max_error_m", "final_error_m"),
        ("the controller's hold point", "hold_point_max_error_m", "hold_point_final_error_m"),
    ):
        if ref and _mm(hold.get(max_key)) is not None:
            end_mm = _mm(hold.get(end_key))
            end_text = f", end {end_mm} mm" if end_mm is not None else ""
            lines.append(f"hold error vs {ref}: max {_mm(hold[max_key])} mm{end_text}{since}")
    if _mm(hold.get("hold_point_offset_m")) is not None:
        lines.append(f"hold point offset from the true impact point: {_mm(hold['hold_point_offset_m'])} mm")
    exc = summary.get("excursion") or {}
    parts = [
        f"{_mm(exc.get(k))} mm from the {name}"
        for k, name in (("max_from_impact_m", "true impact point"), ("max_from_hold_point_m", "hold point"))
        if _mm(exc.get(k)) is not None
    ]
    if parts:
        lines.append("excursion after detection: max " + ", ".join(parts))
    rng = summary.get("range") or None
    if rng is not None:
        d = [f"beam {i} {100 * v:.1f} %" for i, v in enumerate(rng["deflection_ratio_peak"], 1) if _num(v)]
        s = [f"beam {i} {v / 1e6:.1f} MPa" for i, v in enumerate(rng["bending_stress_peak_Pa"], 1) if _num(v)]
        ys = rng.get("yield_stress_Pa")
        text = []
        if d:
            text.append("deflection peak: " + ", ".join(d))
        if s:
            text.append("stress peak: " + ", ".join(s) + (f" (yield {ys / 1e6:.0f} MPa)" if _num(ys) else ""))
        if text:
            lines.append("; ".join(text))
        lines.extend(f"warning: {w}" for w in rng.get("warnings") or [])
    stop = summary.get("stop") or None
    if stop is not None and _num(stop.get("distance_m")):
        settle = stop.get("settle_time_s")
        how = (
            f"settled within {1e3 * stop['settle_radius_m']:.0f} mm after {settle:.3f} s"
            if _num(settle)
            else "never settled"
        )
        speed = stop.get("tool_speed_at_start_m_s")
        at = f" at {speed:.2f} m/s" if _num(speed) else ""
        lines.append(
            f"stop ({stop['mode']}) from t = {stop['start_time_s']:.3f} s{at}: the tool went "
            f"{1e3 * stop['distance_m']:.1f} mm on, {how}"
        )
    ctl = summary.get("controller") or None
    if ctl is not None:
        modes = ctl.get("modes") or []
        seq = " -> ".join(f"{m['mode']} ({m['time_s']:.3f} s)" for m in modes[:6])
        if len(modes) > 6:
            seq += f" -> ... ({len(modes) - 6} more)"
        head = f"controller: reaction {ctl['reaction']}" if ctl.get("reaction") else "controller"
        lines.append(f"{head}; modes {seq}" if seq else head)
        if ctl.get("stopped_time_s") is not None:
            lines.append(
                f"warning: controller entered STOPPED at t = {ctl['stopped_time_s']:.3f} s: "
                f"{ctl.get('stop_reason') or '(no reason given)'}"
            )
    reach = exc.get("reach_m")
    if exc.get("ended_outside_reach"):
        lines.append(
            f"warning: the tool ended outside the arm's reach: {exc['final_from_base_m']:.3f} m from the "
            f"base > L1 + L2 = {reach:.3f} m"
        )
    elif exc.get("outside_reach"):
        lines.append(
            f"warning: the tool went outside the arm's reach: up to {exc['max_from_base_m']:.3f} m from the "
            f"base > L1 + L2 = {reach:.3f} m"
        )
    pc = summary.get("plant_commands") or {}
    if mode == "realtime" and pc.get("intervals"):
        share = pc["missing"] / pc["intervals"]
        lines.append(
            f"realtime: {pc['missing']} of {pc['intervals']} intervals began without their command "
            f"({100 * share:.1f} %), {pc['late']} commands late"
        )
        if share > 0.01:
            lines.append(
                "warning: the loop was not closed in real time on this machine (the plant held stale "
                "torques): the results above are not those of the designed 1 kHz loop; use lockstep "
                "(README: Graph speed)"
            )
    return lines

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The report of a campaign: ``summary.json``, ``report.md`` and PNGs, from ``results.jsonl`` alone.

Per detector (``summary.json``: ``{"nis": {...}, "paper": {...}, "momentum": {...}}``):

* ``runs``, ``collision_free_runs``; ``false_alarms``: crossings of the threshold before any
  impact (collision-free runs, and hit runs before the first sample that can show the hit),
  latched as the node latches them; ``false_alarms_per_hour`` over that collision-free time,
  with the exact 95 % Poisson interval ``false_alarms_per_hour_95``;
* ``detection_rate``: share of hit runs detected within the campaign's detection window and with
  no false alarm before; ``delay_ms_p50`` / ``delay_ms_p95`` over the detected runs;
* isolation (the selected detector's events; the refined fit of ``collision_isolation`` where
  there is one): ``link_accuracy``, ``position_error_m_p50``, ``impulse_error_rel_p50``;
  ``hold_error_mm_p95`` (against the true tip at the impact) and the largest excursion, for the
  selected detector (the one whose events drive the reaction). These come only from hit runs
  that stayed inside the model (no range stop: ``runs_out_of_range`` counts the others);
* ``roc``: the threshold swept offline over the recorded statistics (no re-run): detection
  probability (window maximum above it) against false alarms per run (pre-impact maximum);
* ``detection_by_impulse``: per link, the detection rate in 8 bins of |impulse| (the link's own
  range), and
  ``smallest_detectable_impulse_Ns``: per link the lower edge of the lowest bin from which on
  every bin has >= 95 % of its hits detected (None: no such bin);
* ``detection_by_position``: per link, the detection rate in 8 bins of the hit's position along
  the link (m, from the link's drawn range), and ``bins_below_target``: the bins under 95 %
  (where a blind zone shows);
* ``against_momentum`` (where ``momentum`` is evaluated too): per link this detector's smallest
  detectable impulse over the momentum observer's, ``ratio`` and ``bound`` (:func:`against_momentum`);
* ``own_isolation`` (the momentum observer): the link its theory gives at its own detections
  (``campaign._momentum_isolation``), whatever detector drove the reaction: ``link_accuracy``,
  and the position error on link 2 (the one link where joint torques give a position);
* ``price`` (with a calibration): per false-alarm rate of the calibration's tail fit, its
  threshold and the smallest detectable impulse per link at it (offline, from the recorded
  window and pre-impact maxima); ``roc_per_hour``: the same sweep, the detection rate against
  the false alarms per hour of the calibration's tail model;
* ``obstacles``: the obstacle runs (contact with a post): runs, runs with contact, detection
  rate and delays from the first true contact, link right, position error, hold error;
* ``range``: the runs' peak beam deflection (p95, max; share beyond 5 % of l_i), peak bending
  stress, range stops — the figures that say whether the runs are evidence at all — and who
  left the model, among the runs that passed 5 %: ``hits_out_of_range`` (the same run with the
  motors off from the impact or first contact passes 5 % too: a draw the model cannot carry)
  and ``reaction_out_of_range`` (it does not: the product's stop or motion took the run out),
  each with its run ids (``campaign._range_accounting``);
* ``stops``: the stops' distance (the farthest the true tool got from where the stop began) and
  settling time (within 5 mm of where it ends), p50 / p95 / max over the runs that stopped.

The hold figures are given twice: ``hold_error_mm_p95`` over the hits inside the model (neither
out of range nor range-stopped: where the model is physics) and ``hold_error_mm_p95_all_runs``
over every hit run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def _p(values: list[float], q: float) -> float | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.percentile(vals, q)) if vals else None


def poisson_interval(n: int, exposure: float, level: float = 0.95) -> tuple[float, float]:
    """Exact (Garwood) interval of a Poisson rate with n events in ``exposure`` (rate units)."""
    from scipy.stats import chi2

    a = 1.0 - level
    lo = 0.0 if n == 0 else chi2.ppf(a / 2, 2 * n) / 2.0
    hi = chi2.ppf(1 - a / 2, 2 * n + 2) / 2.0
    return float(lo / exposure), float(hi / exposure)


DETECTION_TARGET = 0.95
IMPULSE_BINS = 8
POSITION_BINS = 8


def _detected_at(r: dict[str, Any], d: str, level: float) -> bool:
    """Whether the run's hit is detected within the window at ``level`` (no false alarm before)."""
    rec = r["detectors"][d]
    pre, post = rec["pre_max"], rec.get("post_max")
    return post is not None and post > level and not (pre is not None and pre > level)


def _binned(
    values: np.ndarray, detected: list[bool], bins: int, pad: float
) -> tuple[np.ndarray, list[int], list[float | None]]:
    """Equal bins from the smallest value to the largest (+ pad): edges, hits and detection rate per bin."""
    edges = np.linspace(values.min(), values.max() + pad, bins + 1)
    det = np.array(detected, dtype=float)
    idx = np.clip(np.digitize(values, edges) - 1, 0, bins - 1)
    n = [int(np.sum(idx == b)) for b in range(bins)]
    return edges, n, [float(det[idx == b].mean()) if n[b] else None for b in range(bins)]


def detection_by_impulse(hits: list[dict[str, Any]], detected: list[bool]) -> dict[str, Any]:
    """Per link: detection rate in IMPULSE_BINS bins of |impulse| and the smallest detectable impulse.

    The bins span each link's own drawn impulses (a campaign draws one range per link).
    """
    out: dict[str, Any] = {}
    if not hits:
        return out
    imp_all = np.array([abs(r["impulse_Ns"]) for r in hits])
    for link in sorted({int(r["link"]) for r in hits}):
        sel = [i for i, r in enumerate(hits) if int(r["link"]) == link]
        edges, n, rate = _binned(imp_all[sel], [detected[i] for i in sel], IMPULSE_BINS, 1e-12)
        smallest = None
        for b in range(IMPULSE_BINS - 1, -1, -1):
            if rate[b] is None:
                continue
            if rate[b] < DETECTION_TARGET:
                break
            smallest = float(edges[b])
        out[str(link)] = {
            "edges_Ns": [float(e) for e in edges],
            "hits": n,
            "rate": rate,
            "smallest_detectable_impulse_Ns": smallest,
        }
    return out


def detection_by_position(hits: list[dict[str, Any]], detected: list[bool]) -> dict[str, Any]:
    """Per link: detection rate in POSITION_BINS bins of the hit's position (m) along the link.

    The bins span the link's drawn positions (its smallest to its largest); ``bins_below_target``
    lists the [lo, hi] (m) of the bins whose rate is below DETECTION_TARGET.
    """
    out: dict[str, Any] = {}
    for link in sorted({int(r["link"]) for r in hits}):
        sel = [i for i, r in enumerate(hits) if int(r["link"]) == link]
        pos = np.array([float(hits[i]["position_m"]) for i in sel])
        edges, n, rate = _binned(pos, [detected[i] for i in sel], POSITION_BINS, 1e-9)
        below = [
            [float(edges[b]), float(edges[b + 1])]
            for b in range(POSITION_BINS)
            if rate[b] is not None and rate[b] < DETECTION_TARGET
        ]
        out[str(link)] = {
            "edges_m": [float(e) for e in edges],
            "hits": n,
            "rate": rate,
            "bins_below_target": below,
        }
    return out


def _own_isolation(hits: list[dict[str, Any]], d: str) -> dict[str, Any] | None:
    """A detector's own isolation at its own detections (the momentum observer's theory)."""
    iso = [r["detectors"][d]["isolation"] for r in hits if r["detectors"][d].get("isolation")]
    if not iso:
        return None
    by_link = {
        str(k): sum(bool(i["link_right"]) for i, r in zip(iso, hits, strict=False) if int(r["link"]) == k)
        for k in (1, 2)
    }
    pos = [i["position_error_m"] for i in iso if i["link"] == 2 and i["position_error_m"] is not None]
    return {
        "detections": len(iso),
        "link_accuracy": sum(bool(i["link_right"]) for i in iso) / len(iso),
        "link_right_by_true_link": by_link,
        "position_error_m_p50_link2": _p(pos, 50),
    }


def _obstacles(obs: list[dict[str, Any]], d: str) -> dict[str, Any] | None:
    if not obs:
        return None
    touched = [r for r in obs if r.get("contact")]
    det = [r for r in touched if r["detectors"][d]["detected"]]
    iso = [r["isolation"] for r in touched if r.get("selected_detector") == d and r.get("isolation")]
    held = [r for r in touched if r.get("selected_detector") == d]
    return {
        "runs": len(obs),
        "runs_with_contact": len(touched),
        "detection_rate": len(det) / len(touched) if touched else None,
        "delay_ms_p50": _p([r["detectors"][d]["delay_ms"] for r in det], 50),
        "delay_ms_p95": _p([r["detectors"][d]["delay_ms"] for r in det], 95),
        "link_accuracy": (sum(bool(i["link_right"]) for i in iso) / len(iso)) if iso else None,
        "position_error_m_p50": _p([i["position_error_m"] for i in iso], 50),
        "hold_error_mm_p95": _p([r.get("hold_error_mm") for r in held], 95),
        "contact_force_N_max": max((r.get("contact_force_max_N") or 0.0 for r in touched), default=None),
    }


def _peak(x: Any) -> float | None:
    """The largest of a per-beam value (a list) or the value itself."""
    if x is None:
        return None
    vals = [float(v) for v in (x if isinstance(x, list | tuple) else [x]) if v is not None]
    return max(vals) if vals else None


def _range(ok: list[dict[str, Any]]) -> dict[str, Any]:
    defl = [p for p in (_peak(r.get("deflection_peak")) for r in ok) if p is not None]
    stress = [p for p in (_peak(r.get("stress_peak_Pa")) for r in ok) if p is not None]
    hit_out = [r["run_id"] for r in ok if r.get("hit_out_of_range")]
    reaction_out = [r["run_id"] for r in ok if r.get("reaction_out_of_range")]
    return {
        "deflection_peak_p95": _p(defl, 95),
        "deflection_peak_max": max(defl, default=None),
        "share_beyond_5_percent": (sum(x > 0.05 for x in defl) / len(defl)) if defl else None,
        "bending_stress_peak_Pa_max": max(stress, default=None),
        "range_stops": sum(1 for r in ok if r.get("stopped_by_range_check")),
        "safety_stops": sum(1 for r in ok if r.get("controller_stopped")),
        "hits_out_of_range": len(hit_out),
        "hits_out_of_range_runs": hit_out,
        "reaction_out_of_range": len(reaction_out),
        "reaction_out_of_range_runs": reaction_out,
    }


def _stops(ok: list[dict[str, Any]]) -> dict[str, Any]:
    dist = [r.get("stop_distance_mm") for r in ok if r.get("stop_distance_mm") is not None]
    settle = [r.get("stop_settle_s") for r in ok if r.get("stop_distance_mm") is not None]
    return {
        "runs": len(dist),
        "distance_mm_p50": _p(dist, 50),
        "distance_mm_p95": _p(dist, 95),
        "distance_mm_max": max(dist, default=None),
        "settle_s_p50": _p([x for x in settle if x is not None], 50),
        "settle_s_p95": _p([x for x in settle if x is not None], 95),
        "settle_s_max": max((x for x in settle if x is not None), default=None),
        "never_settled": sum(1 for x in settle if x is None),
    }


def summarize_campaign(
    results: list[dict[str, Any]], detectors: list[str], calibration: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The per-detector figures (module docstring) of the valid runs of ``results``."""
    ok = [r for r in results if not r.get("error")]
    hits = [r for r in ok if r["kind"] == "hit"]
    obs = [r for r in ok if r["kind"] == "obstacle"]
    free = [r for r in ok if r["kind"] == "free"]
    hours = sum(float(r["collision_free_time_s"]) for r in ok) / 3600.0
    out: dict[str, Any] = {}
    for d in detectors:
        fa = sum(int(r["detectors"][d]["false_alarms"]) for r in ok)
        det = [r for r in hits if r["detectors"][d]["detected"]]
        # isolation, hold and excursion from runs that stayed inside the model (the hit in range, no
        # range stop); the hold also over every hit run
        inside = [r for r in hits if not r.get("stopped_by_range_check") and not r.get("hit_out_of_range")]
        sel = [r for r in inside if r.get("selected_detector") == d and r.get("isolation")]
        iso = [r["isolation"] for r in sel]
        held = [r for r in inside if r.get("selected_detector") == d]
        lo, hi = poisson_interval(fa, hours) if hours > 0 else (math.nan, math.nan)
        pre = np.array([r["detectors"][d]["pre_max"] for r in ok if r["detectors"][d]["pre_max"] is not None])
        post = np.array([r["detectors"][d].get("post_max") or 0.0 for r in hits])
        ths = (
            np.unique(np.concatenate([pre, post, [r["detectors"][d]["threshold"] for r in ok]])) if ok else []
        )
        out[d] = {
            "runs": len(hits),
            "runs_out_of_range": len(hits) - len(inside),
            "collision_free_runs": len(free),
            "errors": len(results) - len(ok),
            "threshold": ok[0]["detectors"][d]["threshold"] if ok else None,
            "collision_free_hours": hours,
            "false_alarms": fa,
            "false_alarms_per_hour": fa / hours if hours > 0 else None,
            "false_alarms_per_hour_95": [lo, hi],
            "detection_rate": len(det) / len(hits) if hits else None,
            "delay_ms_p50": _p([r["detectors"][d]["delay_ms"] for r in det], 50),
            "delay_ms_p95": _p([r["detectors"][d]["delay_ms"] for r in det], 95),
            "link_accuracy": (sum(bool(i["link_right"]) for i in iso) / len(iso)) if iso else None,
            "position_error_m_p50": _p([i["position_error_m"] for i in iso], 50),
            "impulse_error_rel_p50": _p([i["impulse_error_rel"] for i in iso], 50),
            "hold_error_mm_p95": _p([r.get("hold_error_mm") for r in held], 95),
            "hold_error_mm_p95_all_runs": _p(
                [r.get("hold_error_mm") for r in hits if r.get("selected_detector") == d], 95
            ),
            "max_excursion_mm": max((r.get("max_excursion_mm") or 0.0 for r in held), default=None),
            "roc": {
                "threshold": [float(t) for t in ths],
                "detection_probability": [float(np.mean(post > t)) if len(post) else None for t in ths],
                "false_alarm_fraction": [float(np.mean(pre > t)) if len(pre) else None for t in ths],
            },
        }
        by_imp = detection_by_impulse(hits, [bool(r["detectors"][d]["detected"]) for r in hits])
        out[d]["detection_by_impulse"] = by_imp
        out[d]["smallest_detectable_impulse_Ns"] = {
            k: v["smallest_detectable_impulse_Ns"] for k, v in by_imp.items()
        }
        out[d]["detection_by_position"] = detection_by_position(
            hits, [bool(r["detectors"][d]["detected"]) for r in hits]
        )
        out[d]["own_isolation"] = _own_isolation(hits, d)
        out[d]["calibrated"] = calibration is not None
        if calibration is not None and d in calibration.get("price", {}):
            price = []
            for rate, level in calibration["price"][d].items():
                bi = detection_by_impulse(hits, [_detected_at(r, d, float(level)) for r in hits])
                price.append(
                    {
                        "false_alarms_per_hour": float(rate),
                        "threshold": float(level),
                        "smallest_detectable_impulse_Ns": {
                            k: v["smallest_detectable_impulse_Ns"] for k, v in bi.items()
                        },
                    }
                )
            out[d]["price"] = price
            tail = calibration["tails"].get(d) or {}
            if tail.get("u") is not None:  # ROC against the calibrated tail: false alarms per hour
                u, sc, lam = float(tail["u"]), float(tail["scale"]), float(tail["rate_u_per_hour"])
                levels = u + sc * np.log(lam / np.logspace(np.log10(lam), -3, 40))
                out[d]["roc_per_hour"] = {
                    "threshold": [float(x) for x in levels],
                    "false_alarms_per_hour": [float(lam * np.exp(-(x - u) / sc)) for x in levels],
                    "detection_probability": [
                        float(np.mean([_detected_at(r, d, float(x)) for r in hits])) if hits else None
                        for x in levels
                    ],
                }
        out[d]["obstacles"] = _obstacles(obs, d)
        out[d]["range"] = _range(ok)
        out[d]["stops"] = _stops(ok)
    if "momentum" in out:
        for d in out:
            if d != "momentum":
                out[d]["against_momentum"] = against_momentum(
                    out[d]["detection_by_impulse"], out["momentum"]["detection_by_impulse"]
                )
    return out


def against_momentum(mine: dict[str, Any], momentum: dict[str, Any]) -> dict[str, Any]:
    """Per link, a detector's smallest detectable impulse over the momentum observer's (issue #25).

    Both at their own calibrated thresholds (the same false-alarm rate where the campaign is
    calibrated). ``ratio`` is exact where both have one; ``bound`` says what it is otherwise:
    ``"<"`` where the observer detects no bin of the drawn range (its smallest is above the largest
    hit drawn, so the ratio is below mine / the range's top), ``">"`` where this detector detects none
    and the observer does, None where neither does (no ratio: draw larger hits).
    """
    out: dict[str, Any] = {}
    for link in sorted(set(mine) & set(momentum)):
        a = mine[link]["smallest_detectable_impulse_Ns"]
        b = momentum[link]["smallest_detectable_impulse_Ns"]
        top = float(momentum[link]["edges_Ns"][-1])
        if a is not None and b is not None:
            ratio, bound = a / b, "="
        elif a is not None:
            ratio, bound = a / top, "<"
        elif b is not None:
            ratio, bound = float(mine[link]["edges_Ns"][-1]) / b, ">"
        else:
            ratio, bound = None, None
        out[link] = {"smallest_Ns": a, "momentum_smallest_Ns": b, "ratio": ratio, "bound": bound}
    return out


def _figures(results: list[dict[str, Any]], summary: dict[str, Any], out: Path) -> list[Path]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    paths = []
    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    for d, s in summary.items():
        for link, b in s["detection_by_impulse"].items():
            e = np.array(b["edges_Ns"])
            rate = [np.nan if x is None else x for x in b["rate"]]
            ax1.plot(0.5 * (e[1:] + e[:-1]), rate, "o-", label=f"{d}, link {link}")
        if "roc_per_hour" in s:  # against the calibration's tail model
            roc = s["roc_per_hour"]
            ax2.plot(roc["false_alarms_per_hour"], roc["detection_probability"], "-", label=d)
        else:
            roc = s["roc"]
            ax2.plot(roc["false_alarm_fraction"], roc["detection_probability"], "-", label=d)
    ax1.axhline(DETECTION_TARGET, color="0.5", lw=0.8, ls=":")
    ax1.set(xlabel="|impulse| (N s)", ylabel="detected within the window", ylim=(-0.05, 1.05))
    if any("roc_per_hour" in s for s in summary.values()):
        ax2.set(xlabel="false alarms per hour (calibrated tail)", xscale="log")
    else:
        ax2.set(xlabel="false alarms per run (pre-impact max > threshold)", xscale="symlog", xlim=(0, 1))
    ax2.set(ylabel="hits detected in the window, no false alarm before", ylim=(-0.05, 1.05))
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # a collision-free campaign draws no curve
            ax.legend()
    fig.tight_layout()
    p = out / "detection.png"
    fig.savefig(p, dpi=100)
    paths.append(p)
    # delay distribution per detector, isolation errors and holds of the selected detector
    ok = [r for r in results if not r.get("error") and r["kind"] == "hit"]
    fig = Figure(figsize=(13, 3.8))
    FigureCanvasAgg(fig)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    bins = np.arange(0.5, 11.5, 1.0)
    for d in summary:
        delays = [r["detectors"][d]["delay_ms"] for r in ok if r["detectors"][d]["detected"]]
        if delays:
            ax1.hist(delays, bins=bins, alpha=0.6, label=d)
    ax1.set(xlabel="detection delay (ms)", ylabel="hits")
    inside = [r for r in ok if not r.get("stopped_by_range_check") and r.get("isolation")]
    pos = [
        1e3 * r["isolation"]["position_error_m"]
        for r in inside
        if r["isolation"]["position_error_m"] is not None
    ]
    imp = [
        100 * r["isolation"]["impulse_error_rel"]
        for r in inside
        if r["isolation"]["impulse_error_rel"] is not None
    ]
    if pos:
        ax2.hist(np.clip(pos, 0, 50), bins=25, alpha=0.7, label="position (mm, clipped at 50)")
    if imp:
        ax2.hist(np.clip(imp, 0, 50), bins=25, alpha=0.7, label="impulse (%, clipped at 50)")
    ax2.set(xlabel="isolation error", ylabel="hits")
    holds = [r["hold_error_mm"] for r in ok if not r.get("stopped_by_range_check") and r.get("hold_error_mm")]
    if holds:
        ax3.hist(np.clip(holds, 0, 100), bins=25, color="C2")
    ax3.set(xlabel="hold error vs the true impact point (mm, clipped at 100)", ylabel="hits")
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
    fig.tight_layout()
    p = out / "isolation.png"
    fig.savefig(p, dpi=100)
    paths.append(p)
    return paths


def _ids(ids: list[int], most: int = 12) -> str:
    if not ids:
        return ""
    more = f", ... ({len(ids) - most} more)" if len(ids) > most else ""
    return "(runs " + ", ".join(str(i) for i in ids[:most]) + more + ")"


def write_report(
    c: dict[str, Any], results: list[dict[str, Any]], out: Path, calibration: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Write summary.json, report.md and the PNGs for a campaign's results; return the summary."""
    summary = summarize_campaign(results, list(c["detectors"]), calibration)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    figs = _figures(results, summary, out)
    lines = [
        f"# Campaign {c['name']}",
        "",
        f"Base scenario `{c['base_path']}`; {c['runs']} hit runs, {c['collision_free_runs']} collision-free "
        "runs; "
        f"seed {c['seed']}; truth model {c['truth'] or 'the filter model'}; reaction {c['reaction']}; "
        f"events from `{c['detector']}`; a hit counts as detected within "
        f"{1e3 * float(c.get('detection_window', 0.02)):g} ms of the impact.",
        "",
        "| detector | threshold | detection rate | delay p50 / p95 (ms) | false alarms (per hour, 95 %) | "
        "link right | position error p50 (m) | impulse error p50 | hold error p95 (mm) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]

    def f(x: Any, spec: str = ".3g") -> str:
        return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)

    for d, s in summary.items():
        lo, hi = s["false_alarms_per_hour_95"]
        lines.append(
            f"| {d} | {f(s['threshold'])} | {f(s['detection_rate'])} | {f(s['delay_ms_p50'])} / "
            f"{f(s['delay_ms_p95'])} | {s['false_alarms']} ({f(s['false_alarms_per_hour'])}, "
            f"{f(lo)}–{f(hi)}) | {f(s['link_accuracy'])} | {f(s['position_error_m_p50'])} | "
            f"{f(s['impulse_error_rel_p50'])} | {f(s['hold_error_mm_p95'])} |"
        )
    lines += [
        "",
        "Smallest detectable impulse (>= 95 % detected within the window in its bin and every bin above):",
        "",
    ]
    for d, s in summary.items():
        sd = s["smallest_detectable_impulse_Ns"]
        lines.append(f"- {d}: " + ", ".join(f"link {k}: {f(v)} N s" for k, v in sd.items()))
    for d, s in summary.items():
        am = s.get("against_momentum")
        if am:
            lines.append(
                f"- {d} against the momentum observer (smallest detectable, ratio; goal <= 0.5): "
                + ", ".join(
                    f"link {k}: {'' if v['bound'] in ('=', None) else v['bound'] + ' '}{f(v['ratio'])}"
                    for k, v in am.items()
                )
            )
    lines += [
        "",
        "Detection by position along the link (rate in each of 8 bins, hits in brackets; a bin under "
        "95 % is a blind zone):",
        "",
    ]
    for d, s in summary.items():
        for link, b in s["detection_by_position"].items():
            e = b["edges_m"]
            cells = ", ".join(
                f"{e[i]:.3f}-{e[i + 1]:.3f} m: {f(b['rate'][i], '.2f')} ({b['hits'][i]})"
                for i in range(len(b["hits"]))
            )
            lines.append(f"- {d}, link {link}: {cells}")
    for d, s in summary.items():
        oi = s.get("own_isolation")
        if oi:
            lines.append(
                f"- {d}'s own isolation (its theory, at its {oi['detections']} detections): link right "
                f"{f(oi['link_accuracy'])}, position error p50 on link 2 "
                f"{f(oi['position_error_m_p50_link2'])} m"
            )
    if calibration is not None:
        p = calibration["parameters"]
        lines += [
            "",
            f"## Calibration ({calibration['runs']} collision-free runs, "
            f"{60 * calibration['hours']:.1f} min of "
            "motion of the truth model, seeds of their own)",
            "",
            "Written to `calibration.yaml` (ukf parameters): "
            + ", ".join(f"`{k}` = {f(v, '.4g')}" for k, v in p.items())
            + ". Events at these thresholds in the calibration runs themselves: "
            + ", ".join(f"{k} {v}" for k, v in calibration["events_at_threshold_in_calibration_runs"].items())
            + ".",
            "",
            "The price (threshold of the tail fit per false-alarm rate, and the smallest detectable "
            "impulse per "
            "link at it, offline from the recorded maxima):",
            "",
            "| detector | false alarms per hour | threshold | smallest detectable impulse (N s) |",
            "| --- | --- | --- | --- |",
        ]
        for d, s in summary.items():
            for row in s.get("price", []):
                sd = ", ".join(f"link {k}: {f(v)}" for k, v in row["smallest_detectable_impulse_Ns"].items())
                lines.append(f"| {d} | {f(row['false_alarms_per_hour'])} | {f(row['threshold'])} | {sd} |")
    first = next(iter(summary.values()), None)
    if first is not None and first.get("obstacles"):
        lines += [
            "",
            "## Obstacle runs (contact with a post)",
            "",
            "| detector | runs (with contact) | detection rate | delay p50 / p95 (ms) | link right | "
            "position error p50 (m) | hold error p95 (mm) | max contact force (N) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for d, s in summary.items():
            o = s["obstacles"]
            lines.append(
                f"| {d} | {o['runs']} ({o['runs_with_contact']}) | {f(o['detection_rate'])} | "
                f"{f(o['delay_ms_p50'])} / {f(o['delay_ms_p95'])} | {f(o['link_accuracy'])} | "
                f"{f(o['position_error_m_p50'])} | {f(o['hold_error_mm_p95'])} | "
                f"{f(o['contact_force_N_max'])} |"
            )
    if first is not None:
        rg = first["range"]  # the range figures are per run, the same under every detector
        chosen = summary.get(c["detector"], first)  # the hold belongs to the detector that reacted
        lines += [
            "",
            "## Range of the model",
            "",
            f"Peak beam deflection over the runs: p95 {f(rg['deflection_peak_p95'])}, max "
            f"{f(rg['deflection_peak_max'])} of l_i ({f(rg['share_beyond_5_percent'])} of the runs "
            "beyond 5 %); "
            f"peak bending stress {f(rg['bending_stress_peak_Pa_max'])} Pa; range stops {rg['range_stops']}, "
            f"safety stops {rg['safety_stops']}.",
            "",
            f"Hits (or contacts) out of range by themselves: {rg['hits_out_of_range']} "
            f"{_ids(rg['hits_out_of_range_runs'])}; runs the reaction took out of range: "
            f"{rg['reaction_out_of_range']} {_ids(rg['reaction_out_of_range_runs'])}. "
            f"Hold error p95 ({c['detector']}'s reactions) over the hits inside the model "
            f"{f(chosen['hold_error_mm_p95'])} mm, over all hit runs "
            f"{f(chosen['hold_error_mm_p95_all_runs'])} mm.",
        ]
        st = first["stops"]
        if st["runs"]:
            lines += [
                "",
                f"Stops ({st['runs']} runs): distance p50 / p95 / max {f(st['distance_mm_p50'])} / "
                f"{f(st['distance_mm_p95'])} / {f(st['distance_mm_max'])} mm, settled within 5 mm after "
                f"{f(st['settle_s_p50'])} / {f(st['settle_s_p95'])} / {f(st['settle_s_max'])} s "
                f"(never: {st['never_settled']}).",
            ]
    lines += ["", *[f"![{p.stem}]({p.name})" for p in figs], ""]
    (out / "report.md").write_text("\n".join(lines))
    return summary

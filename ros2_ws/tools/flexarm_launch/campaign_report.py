# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The report of a campaign: ``summary.json``, ``report.md`` and PNGs, from ``results.jsonl`` alone.

Per detector (``summary.json``: ``{"nis": {...}, "paper": {...}}``):

* ``runs``, ``collision_free_runs``; ``false_alarms``: crossings of the threshold before any
  impact (collision-free runs, and hit runs before the first sample that can show the hit),
  latched as the node latches them; ``false_alarms_per_hour`` over that collision-free time,
  with the exact 95 % Poisson interval ``false_alarms_per_hour_95``;
* ``detection_rate``: share of hit runs detected within the detection window (5 ms) and with
  no false alarm before; ``delay_ms_p50`` / ``delay_ms_p95`` over the detected runs;
* isolation (the selected detector's events): ``link_accuracy``, ``position_error_m_p50``,
  ``impulse_error_rel_p50``; ``hold_error_mm_p95`` (against the true tip at the impact) and the
  largest excursion, for the selected detector (the one whose events drive the reaction);
* ``roc``: the threshold swept offline over the recorded statistics (no re-run): detection
  probability (window maximum above it) against false alarms per run (pre-impact maximum).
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


def summarize_campaign(results: list[dict[str, Any]], detectors: list[str]) -> dict[str, Any]:
    """The per-detector figures (module docstring) of the valid runs of ``results``."""
    ok = [r for r in results if not r.get("error")]
    hits = [r for r in ok if r["kind"] == "hit"]
    free = [r for r in ok if r["kind"] == "free"]
    hours = sum(float(r["collision_free_time_s"]) for r in ok) / 3600.0
    out: dict[str, Any] = {}
    for d in detectors:
        fa = sum(int(r["detectors"][d]["false_alarms"]) for r in ok)
        det = [r for r in hits if r["detectors"][d]["detected"]]
        sel = [r for r in hits if r.get("selected_detector") == d and r.get("isolation")]
        iso = [r["isolation"] for r in sel]
        held = [r for r in hits if r.get("selected_detector") == d]
        lo, hi = poisson_interval(fa, hours) if hours > 0 else (math.nan, math.nan)
        pre = np.array([r["detectors"][d]["pre_max"] for r in ok if r["detectors"][d]["pre_max"] is not None])
        post = np.array([r["detectors"][d].get("post_max") or 0.0 for r in hits])
        ths = (
            np.unique(np.concatenate([pre, post, [r["detectors"][d]["threshold"] for r in ok]])) if ok else []
        )
        out[d] = {
            "runs": len(hits),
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
            "max_excursion_mm": max((r.get("max_excursion_mm") or 0.0 for r in held), default=None),
            "roc": {
                "threshold": [float(t) for t in ths],
                "detection_probability": [float(np.mean(post > t)) if len(post) else None for t in ths],
                "false_alarm_fraction": [float(np.mean(pre > t)) if len(pre) else None for t in ths],
            },
        }
    return out


def _figures(results: list[dict[str, Any]], summary: dict[str, Any], out: Path) -> list[Path]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    hits = [r for r in results if not r.get("error") and r["kind"] == "hit"]
    paths = []
    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    for d, s in summary.items():
        imp = np.array([abs(r["impulse_Ns"]) for r in hits])
        det = np.array([r["detectors"][d]["detected"] for r in hits], dtype=float)
        if len(imp):
            edges = np.linspace(imp.min(), imp.max() + 1e-12, 6)
            idx = np.clip(np.digitize(imp, edges) - 1, 0, 4)
            rate = [det[idx == i].mean() if np.any(idx == i) else np.nan for i in range(5)]
            ax1.plot(0.5 * (edges[1:] + edges[:-1]), rate, "o-", label=d)
        roc = s["roc"]
        ax2.plot(roc["false_alarm_fraction"], roc["detection_probability"], "-", label=d)
    ax1.set(xlabel="|impulse| (N s)", ylabel="detected within the window", ylim=(-0.05, 1.05))
    ax2.set(xlabel="false alarms per run (pre-impact max > threshold)", ylabel="detection probability")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.tight_layout()
    p = out / "detection.png"
    fig.savefig(p, dpi=100)
    paths.append(p)
    return paths


def write_report(c: dict[str, Any], results: list[dict[str, Any]], out: Path) -> dict[str, Any]:
    """Write summary.json, report.md and the PNGs for a campaign's results; return the summary."""
    summary = summarize_campaign(results, list(c["detectors"]))
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    figs = _figures(results, summary, out)
    lines = [
        f"# Campaign {c['name']}",
        "",
        f"Base scenario `{c['base_path']}`; {c['runs']} hit runs, {c['collision_free_runs']} collision-free "
        "runs; "
        f"seed {c['seed']}; truth model {c['truth'] or 'the filter model'}; reaction {c['reaction']}; "
        f"events from `{c['detector']}`.",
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
    lines += ["", *[f"![{p.stem}]({p.name})" for p in figs], ""]
    (out / "report.md").write_text("\n".join(lines))
    return summary

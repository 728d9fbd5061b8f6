# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm plot BAG [--out DIR]``: the paper's Figures 5-7 and figures of merit (pure, no rclpy).

Outputs (in ``--out``, default ``BAG/plots``):

* ``fig5_tracking.png`` (Figure 5): tip path X-Y (ground truth, or the estimate when the
  bag has no ground truth, e.g. hardware) against the reference (``reference`` topic, or
  the straight line X + Y = D of eq. 56), and the tracking error against time.
* ``fig6_detection.png`` (Figure 6): r(t) = ``StateEstimate.residual_r`` on a log scale
  with the threshold ε (paper: 1e-7), the NIS with its threshold below, vertical
  markers at the CollisionEvent stamps (dashed) and where true collisions begin (dotted).
* ``fig7_suspend.png`` (Figure 7): tip path with the ground-truth collision point (the true
  tip at the first ArmState with ``collision_applied`` or ``contact_force > 0``), the tip at
  detection (at the first CollisionEvent stamp) and the suspend point
  (``ControllerStatus.hold_position``).
* ``summary.json``: figures of merit (see :func:`flexarm_tools.summary.summarize`).

Times in the summary and on the axes are seconds of the message stamps; a bag with
epoch stamps (hardware) is shown relative to its first stamp (``time_origin_ns``).
The maths works on arrays (:class:`RunData`, in :mod:`flexarm_tools.summary`, re-exported
here), so it is tested without ROS.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from flexarm_tools.rundata import (
    CONTRACT_KEYS,
    HOLD_SETTLE_S,
    NIS_ALPHA,
    PAPER_D,
    PAPER_EPSILON,
    SIM_TIME_LIMIT_NS,
    CollisionEventData,
    RunData,
    _empty_t,
    _sort,
    chi2_4_quantile,
    hold_point,
    load_run,
    run_from_messages,
    thresholds,
    time_origin,
    tip_at,
    tip_series,
    topic_key,
    tracking_error,
)
from flexarm_tools.summary import (
    Impact,
    _truth,
    ground_truth_impact,
    summarize,
)

#: Re-exported from :mod:`flexarm_tools.summary` (``flexarm_tools.plot.summarize`` and the
#: data model stay importable from here).
__all__ = [
    "CONTRACT_KEYS",
    "HOLD_SETTLE_S",
    "NIS_ALPHA",
    "PAPER_D",
    "PAPER_EPSILON",
    "SIM_TIME_LIMIT_NS",
    "CollisionEventData",
    "Impact",
    "RunData",
    "chi2_4_quantile",
    "figure5",
    "figure6",
    "figure7",
    "ground_truth_impact",
    "hold_point",
    "load_run",
    "main",
    "plot_bag",
    "plot_run",
    "run_from_messages",
    "summarize",
    "thresholds",
    "time_origin",
    "tip_at",
    "tip_series",
    "topic_key",
    "tracking_error",
]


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


def impact_starts(run: RunData) -> np.ndarray:
    """Stamps (ns) where a true collision begins: rising edges of collision_applied or contact_force > 0.

    A contact sets the flag for as long as it lasts; one marker per episode, not per sample.
    """
    g = _truth(run)
    on = g.collision | (np.nan_to_num(g.contact, nan=0.0) > 0)
    rising = on & ~np.concatenate(([False], on[:-1]))
    return g.t[rising]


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
    coll = impact_starts(run)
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
    """Figure 7: tip path with the true collision point, the tip at detection and the suspend point."""
    fig = _figure7(run, line_d)
    fig.savefig(path, dpi=110)
    return path


#: Marker styles and legend labels of Figure 7.
FIG7_COLLISION = {"marker": "x", "color": "r", "ls": "none", "ms": 11, "mew": 2.5}
FIG7_DETECTION = {"marker": "^", "mfc": "none", "mec": "darkorange", "ls": "none", "ms": 10, "mew": 2}
FIG7_SUSPEND = {"marker": "o", "mfc": "none", "mec": "m", "ls": "none", "ms": 12, "mew": 2}
FIG7_LABELS = ("collision point (ground truth)", "tip at detection", "suspend point (hold_position)")


def _figure7(run: RunData, line_d: float) -> Any:
    """The Figure 7 matplotlib figure (axes 0: the path; its inset: the zoom on the three points)."""
    origin = time_origin(run)
    source, t, tip = tip_series(run)
    fig, (ax,) = _figure(1, 6.0)
    _ref_path(ax, run, line_d)
    if len(tip):
        ax.plot(tip[:, 0], tip[:, 1], "b-", lw=1.4, label=f"tip ({source})")
    impact = ground_truth_impact(run)
    points: list[tuple[np.ndarray, dict[str, Any]]] = []
    parts = []
    if impact is not None:
        points.append((impact.tip, FIG7_COLLISION))
        ax.plot(*impact.tip, **FIG7_COLLISION, label=FIG7_LABELS[0])
        parts.append(f"true {impact.kind} at t = {(impact.t_ns - origin) / 1e9:.3f} s")
    if run.events:
        first = run.events[0]
        dp = tip_at(t, tip, first.t_ns)
        if dp is not None:
            points.append((dp, FIG7_DETECTION))
            ax.plot(*dp, **FIG7_DETECTION, label=f"{FIG7_LABELS[1]} ({source})")
        parts.append(f"detected at t = {(first.t_ns - origin) / 1e9:.3f} s")
        hp = hold_point(run, first.t_ns)
        if hp is not None:
            points.append((hp, FIG7_SUSPEND))
            ax.plot(*hp, **FIG7_SUSPEND, label=FIG7_LABELS[2])
    else:
        parts.append("no collision event in bag")
    if points and len(tip):
        _zoom(ax, tip, points)
    ax.set_title("Collision and suspend (cf. paper Fig. 7)\n" + "; ".join(parts), fontsize=10)
    _path_axes(ax)
    # below the axes: inside, the legend (5 entries) would cover the zoom inset
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8)
    return fig


def _zoom(ax: Any, tip: np.ndarray, points: list[tuple[np.ndarray, dict[str, Any]]]) -> Any:
    """Inset zoomed on the marked points (the paths after the impact are small); returns it."""
    pts = np.vstack([p for p, _ in points])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if not len(pts):
        return None
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    half = max(0.01, float(np.max(np.abs(pts - centre))) * 3)
    sub = ax.inset_axes((0.56, 0.42, 0.4, 0.4))
    sub.plot(tip[:, 0], tip[:, 1], "b-", lw=1.0)
    for p, style in points:
        sub.plot(*p, **{**style, "ms": style["ms"] - 2})
    sub.set_xlim(centre[0] - half, centre[0] + half)
    sub.set_ylim(centre[1] - half, centre[1] + half)
    sub.set_aspect("equal")
    sub.tick_params(labelsize=7)
    sub.set_title("zoom", fontsize=8)
    sub.grid(True, alpha=0.3)
    return sub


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

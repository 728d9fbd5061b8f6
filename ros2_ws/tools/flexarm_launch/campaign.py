# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm campaign CAMPAIGN --out DIR [--scheduler ADDRESS] [--workers N] [--resume]``.

Many offline runs (``flexarm run``'s runner: the graph's cores without middleware) on Dask
distributed: an embedded ``LocalCluster`` (one single-threaded worker process per core, on
127.0.0.1, no dashboard) or an existing cluster by scheduler address (``dask scheduler`` /
``dask worker``, dask-jobqueue, Kubernetes). No home-made scheduler.

Each finished run is appended to ``DIR/results.jsonl`` at once (one JSON object per run, its
inputs and outcomes, flushed and fsynced), so ``--resume`` after Ctrl-C, a SIGKILL or a lost
worker finishes the campaign with no run lost or counted twice (a torn last line is dropped
and that run done again). ``DIR/summary.json``, ``DIR/report.md`` and PNGs are written at the
end (:mod:`flexarm_launch.campaign_report`).
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from flexarm_tools.rundata import SMALL_DEFLECTION_RATIO as RANGE_LIMIT  # the model's range: 5 % of l_i

from flexarm_launch.campaign_spec import CampaignError, RunSpec, expand, load_campaign, resolve_campaign
from flexarm_sim import exit_codes

RESULTS = "results.jsonl"


def _first_crossings(stat: np.ndarray, threshold: float, rearm: int) -> list[int]:
    """Samples at which the ukf node's latched detector (its own LatchedThreshold) raises an event."""
    from flexarm_estimator.core.detectors import LatchedThreshold

    det = LatchedThreshold(threshold, rearm)
    return [k for k, s in enumerate(stat) if det(s).event]


def _isolation(ev: dict[str, Any] | None, spec: RunSpec) -> dict[str, Any] | None:
    if ev is None:
        return None
    pos, imp = ev["position"], ev.get("impulse", math.nan)
    return {
        "link": ev["link"],
        "link_right": ev["link"] == spec.link,
        "position_error_m": abs(pos - spec.position_m) if math.isfinite(pos) else None,
        "impulse_error_rel": abs(imp - spec.impulse_Ns) / abs(spec.impulse_Ns)
        if spec.impulse_Ns and math.isfinite(imp)
        else None,
    }


#: the momentum observer's isolation window after its event (s): its residual's impulse settles in
#: a few 1/K_O and velocity-filter time constants (momentum.py)
MOMENTUM_ISOLATION_S = 0.02


def _momentum_isolation(run: Any, k_d: int, dt: float, spec: RunSpec) -> dict[str, Any]:
    """The momentum observer's own link (and, on link 2, position and impulse) from its theory."""
    w = max(1, round(MOMENTUM_ISOLATION_S / dt))
    link, pos, imp = run.momentum_observer.isolate(
        run.momentum_residual[k_d : k_d + w], run.theta_measured[k_d]
    )
    return _isolation({"link": link, "position": pos, "impulse": imp}, spec)


#: how long after the impact the counterfactual (the collision without any reaction) is run (s):
#: the collision's own deflection peaks within a quarter period of the first modes (3-10 Hz)
COUNTERFACTUAL_S = 0.4


def collision_alone_peak(spec: RunSpec, dt: float) -> list[float]:
    """Peak deflection ratio per beam of the collision alone: the same run, motors off from it on.

    The same scenario, seed and truth, with the plant given zero torque from the impact (a hit)
    or the first contact (an obstacle run) on: no reaction can do less than that, so what the
    beams do there is the collision's own doing (the arm's momentum against the post, the
    impulse), not a stop's. Run for ``COUNTERFACTUAL_S`` after the impact.
    """
    from flexarm_launch.runner import run_scenario
    from flexarm_launch.scenario import validate

    sc = copy.deepcopy(spec.scenario)
    sc["suspend_at"] = None
    t_end = float(validate(sc).data["duration"])
    if spec.time_s is not None:
        t_end = min(t_end, float(spec.time_s) + COUNTERFACTUAL_S)
    sc["duration"] = round(t_end / dt) * dt
    start: int | str = round(spec.time_s / dt) if spec.kind == "hit" else "contact"
    run = run_scenario(validate(sc, source=f"run {spec.run_id}, the collision alone"), passive_from=start)
    k0 = round(spec.time_s / dt) if spec.kind == "hit" else int(np.argmax(run.contact_force > 0.0))
    return [float(x) for x in np.max(run.deflection[k0:], axis=0)]


def _range_accounting(spec: RunSpec, out: dict[str, Any], run: Any, k_c: int | None, dt: float) -> None:
    """``hit_out_of_range`` / ``reaction_out_of_range`` of one run (campaign_report, issue #23).

    A run whose beams stay within 5 % is inside the model: evidence, whatever the hit was. A run
    that passes 5 % (or that the plant's range check stopped) is then asked why, by the
    counterfactual ``collision_alone_peak`` (the same run, motors off from the impact or first
    contact on): if that passes 5 % too, the hit or contact is out of range by itself (a draw the
    model cannot carry, ``hit_out_of_range``); if it does not, the product's own reaction took
    the run out (``reaction_out_of_range``). The counterfactual is run only for runs that left.
    Why the outcome comes first: motors off is not the least any reaction can do against a post
    (the arm's momentum carries it on into the post, and a stop that brakes does less), so a
    contact that would leave with motors off but stays in under the product's stop is evidence.
    Collision-free runs: the product's own motion (and the stop of a false alarm) is the reaction.
    """
    peak = float(np.max(run.deflection)) if len(run.deflection) else 0.0
    left = peak > RANGE_LIMIT or bool(run.stopped_by_range_check)
    out["collision_alone_deflection_peak"] = None
    out["hit_out_of_range"] = False
    if left and spec.kind in ("hit", "obstacle") and k_c is not None:
        alone = collision_alone_peak(spec, dt)
        out["collision_alone_deflection_peak"] = alone
        out["hit_out_of_range"] = max(alone) > RANGE_LIMIT
    out["reaction_out_of_range"] = left and not out["hit_out_of_range"]


def evaluate_run(spec: RunSpec, detectors: list[str], window_s: float) -> dict[str, Any]:
    """Run one campaign run offline and measure it against the plant's truth (a Dask task).

    Hits: the impact is between samples k_c and k_c + 1 (k_c = round(t_c / Δt)), y(k_c + 1) is
    the first sample to show it. Obstacle runs: the first sample with a true contact force is
    k_c + 1 (the contact began in that interval); a run whose arm never touched the post counts
    as collision-free (``contact: false``). A detection counts within ``window_s`` of k_c and
    only without a false alarm before it. Isolation is the refined fit (``collision_isolation``)
    when there is one, else the event's own estimate (both are kept).
    """
    t0 = time.perf_counter()
    out: dict[str, Any] = spec.inputs()
    try:
        from flexarm_tools.summary import summarize

        from flexarm_launch.runner import run_scenario
        from flexarm_launch.scenario import validate

        sc = validate(spec.scenario, source=f"run {spec.run_id}")
        run = run_scenario(sc)
        dt = float(sc["dt"])
        det = sc["detector"]
        stats = {"paper": run.r, "nis": run.nis, "strain_nis": run.strain_nis, "momentum": run.momentum}
        rearm = max(1, round(0.2 / dt))
        n = len(run.t_ns)
        k_c: int | None = None
        if spec.kind == "hit":
            k_c = round(spec.time_s / dt)
        elif spec.kind == "obstacle":
            on = np.flatnonzero(run.contact_force > 0.0)
            out["contact"] = bool(len(on))
            if len(on):
                k_c = int(on[0]) - 1
                out["contact_time_s"] = float(on[0] * dt)
                out["contact_force_max_N"] = float(run.contact_force.max())
        first_visible = n if k_c is None else min(n, k_c + 1)  # y(k_c + 1) is the first to show it
        win = max(1, round(window_s / dt))
        out["duration_s"] = (n - 1) * dt
        out["collision_free_time_s"] = first_visible * dt
        out["detectors"] = {}
        for d in detectors:
            s, th = np.asarray(stats[d]), float(run.thresholds[d])
            cross = _first_crossings(s, th, rearm)
            pre = [k for k in cross if k < first_visible]
            post = [k for k in cross if k >= first_visible]
            rec: dict[str, Any] = {
                "threshold": th,
                "false_alarms": len(pre),
                "pre_max": float(np.nanmax(s[:first_visible])) if first_visible else None,
            }
            if k_c is not None:
                rec["post_max"] = (
                    float(np.nanmax(s[first_visible : first_visible + win])) if first_visible < n else None
                )
                k_d = post[0] if post and not pre else None
                rec["detected"] = k_d is not None and (k_d - k_c) <= win
                rec["delay_ms"] = None if k_d is None else 1e3 * (k_d - k_c) * dt
                if d == "momentum" and rec["detected"] and run.momentum_observer is not None:
                    rec["isolation"] = _momentum_isolation(run, k_d, dt, spec)
            out["detectors"][d] = rec
        summary = summarize(run.run_data())
        out["selected_detector"] = det["method"]
        ev = run.events[0] if run.events else None
        if ev is not None and k_c is not None and ev["k"] >= first_visible:
            out["isolation_event"] = _isolation(ev, spec)
            out["isolation"] = _isolation(ev.get("refined"), spec) or out["isolation_event"]
            out["isolation_refined"] = ev.get("refined") is not None
            # the event's onset (CollisionEvent.estimated_time) against the truth's first sample
            out["onset_error_ms"] = 1e3 * (ev["onset_ns"] * 1e-9 - first_visible * dt)
            out["onset_before_event_ms"] = 1e3 * (ev["t_ns"] - ev["onset_ns"]) * 1e-9
        hold = summary.get("hold") or {}
        exc = summary.get("excursion") or {}
        rng = summary.get("range") or {}
        out["hold_error_mm"] = None if hold.get("max_error_m") is None else 1e3 * hold["max_error_m"]
        out["max_excursion_mm"] = (
            None if exc.get("max_from_impact_m") is None else 1e3 * exc["max_from_impact_m"]
        )
        out["deflection_peak"] = rng.get("deflection_ratio_peak")
        out["stress_peak_Pa"] = rng.get("bending_stress_peak_Pa")
        out["stopped_by_range_check"] = run.stopped_by_range_check
        out["controller_stopped"] = bool((summary.get("controller") or {}).get("stopped_time_s") is not None)
        stop = summary.get("stop") or {}
        out["stop_distance_mm"] = None if stop.get("distance_m") is None else 1e3 * stop["distance_m"]
        out["stop_settle_s"] = stop.get("settle_time_s")
        out["stop_speed_m_s"] = stop.get("tool_speed_at_start_m_s")
        _range_accounting(spec, out, run, k_c, dt)
    except Exception as exc:  # noqa: BLE001 - one bad run is recorded, not the campaign lost
        out["error"] = f"{type(exc).__name__}: {exc}"
    out["wall_s"] = time.perf_counter() - t0
    return out


def _range_warning(res: dict[str, Any]) -> str:
    """A line for a run that left the model (campaign progress), "" for one that did not."""
    peak = res.get("deflection_peak")
    p = max((x for x in (peak or []) if x is not None), default=None)
    if res.get("hit_out_of_range"):
        alone = res.get("collision_alone_deflection_peak")
        what = f"{100 * max(alone):.1f} %" if alone else "past 5 %"
        what_hit = "hit" if res["kind"] == "hit" else "contact"
        return (
            f"warning: run {res['run_id']} ({res['kind']}): the {what_hit} itself bends a beam by "
            f"{what}: outside the model (counted in hits_out_of_range)"
        )
    if res.get("reaction_out_of_range"):
        return (
            f"warning: run {res['run_id']} ({res['kind']}): the reaction took a beam to "
            f"{100 * (p or 0.0):.1f} % (counted in reaction_out_of_range)"
        )
    return ""


def read_results(path: Path) -> list[dict[str, Any]]:
    """The valid lines of results.jsonl, first occurrence of each run id (a torn last line is dropped)."""
    if not path.is_file():
        return []
    seen: dict[int, dict[str, Any]] = {}
    for line in path.read_text().splitlines():
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(obj, dict) and isinstance(obj.get("run_id"), int):
            seen.setdefault(obj["run_id"], obj)
    return [seen[k] for k in sorted(seen)]


def _append(fh: Any, obj: dict[str, Any]) -> None:
    fh.write(json.dumps(obj, default=float) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


class _Progress:
    def __init__(self, total: int, done: int, stream: Any = sys.stderr) -> None:
        self.total, self.done, self.stream, self.t0, self.start = total, done, stream, time.monotonic(), done

    def update(self, n: int = 1) -> None:
        self.done += n
        el = time.monotonic() - self.t0
        rate = (self.done - self.start) / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        bar = "#" * int(30 * self.done / max(self.total, 1))
        eta_s = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        self.stream.write(f"\r[{bar:<30}] {self.done}/{self.total} runs  {el:.0f} s  ETA {eta_s}   ")
        self.stream.flush()


def run_campaign(
    c: dict[str, Any],
    out_dir: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    window_s: float | None = None,
    calibrate: bool = False,
) -> list[dict[str, Any]]:
    """Run every run of the campaign not yet in ``out_dir/results.jsonl``; return all results.

    ``calibrate``: first run the calibration (``campaign_calibrate``) unless ``out_dir`` already
    holds one; an existing ``calibration.yaml`` in ``out_dir`` is applied to every run (so a
    resumed campaign runs as it started). ``window_s``: the detection window (default: the
    campaign's ``detection_window``).
    """
    if window_s is None:
        window_s = float(c["detection_window"])
    from dask.distributed import Client, LocalCluster, as_completed

    from flexarm_launch.campaign_calibrate import CALIBRATION_YAML, load_calibration
    from flexarm_launch.campaign_calibrate import calibrate as run_calibration

    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / RESULTS
    done = read_results(path)
    if done and not resume:
        raise CampaignError(f"{path} holds {len(done)} runs: use --resume to finish it, or another --out")
    cal_file = out_dir / CALIBRATION_YAML
    if calibrate and done and not cal_file.is_file():
        raise CampaignError(f"{path} holds runs made without a calibration: --calibrate needs a new --out")
    tmp = path.with_suffix(".tmp")  # rewrite without torn or repeated lines, atomically
    tmp.write_text("".join(json.dumps(r, default=float) + "\n" for r in done))
    os.replace(tmp, path)
    c = copy.deepcopy(c)
    if cal_file.is_file():
        c["parameters"]["ukf"].update(load_calibration(cal_file))
    specs = expand(c)
    have = {r["run_id"] for r in done}
    todo = [s for s in specs if s.run_id not in have]
    if not todo and not (calibrate and not cal_file.is_file()):
        return read_results(path)
    cluster = None
    if scheduler is None:
        n = int(workers or os.cpu_count() or 1)
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            # CRITICAL, not ERROR: at the cluster's close a worker's heartbeat can meet the closed
            # scheduler and log a traceback for nothing (seen after a 29-min run); a run's own
            # error still comes back through its future
            silence_logs=logging.CRITICAL,
        )
    client = Client(cluster if cluster is not None else scheduler)
    try:
        if calibrate and not cal_file.is_file():
            cal = run_calibration(c, out_dir, client, log=lambda m, end="\n": sys.stderr.write(m + end))
            c["parameters"]["ukf"].update(cal["parameters"])
            specs = expand(c)
            todo = [s for s in specs if s.run_id not in have]
            sys.stderr.write(
                "calibration: "
                + ", ".join(f"{k} = {v:.4g}" for k, v in cal["parameters"].items())
                + f" -> {cal_file}\n"
            )
        prog = _Progress(len(specs), len(have))  # after the calibration: the ETA is of the runs
        futures = [
            client.submit(
                evaluate_run, s, list(c["detectors"]), window_s, key=f"flexarm-run-{c['name']}-{s.run_id}"
            )
            for s in todo
        ]
        with open(path, "a", encoding="utf-8") as fh:
            for fut in as_completed(futures):
                res = fut.result()
                _append(fh, res)
                prog.update()
                warn = _range_warning(res)
                if warn:
                    sys.stderr.write(f"\n{warn}\n")
        sys.stderr.write("\n")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return read_results(path)


def run(args: argparse.Namespace) -> int:
    """``flexarm campaign``: run (or finish) a campaign and write its report."""
    from flexarm_launch.campaign_report import write_report

    try:
        c = load_campaign(resolve_campaign(args.campaign))
    except CampaignError as exc:
        print(f"flexarm campaign: invalid campaign: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    out = Path(args.out)
    where = args.scheduler or f"LocalCluster, {args.workers or os.cpu_count()} workers on 127.0.0.1"
    n_ob = c["obstacles"]["runs"]
    n = c["runs"] + c["collision_free_runs"] + n_ob
    kinds = f"{c['runs']} hits, {c['collision_free_runs']} collision-free, {n_ob} obstacle"
    head = f"flexarm campaign: {c['name']}: {n} runs ({kinds})"
    print(f"{head} of {c['base_path']} on {where}", file=sys.stderr)
    try:
        results = run_campaign(
            c,
            out,
            scheduler=args.scheduler,
            workers=args.workers,
            resume=args.resume,
            calibrate=args.calibrate,
        )
    except CampaignError as exc:
        print(f"flexarm campaign: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    except KeyboardInterrupt:
        print(f"\nflexarm campaign: interrupted; finish it with --resume --out {out}", file=sys.stderr)
        return exit_codes.INTERRUPTED
    from flexarm_launch.campaign_calibrate import CALIBRATION_JSON

    cal_json = out / CALIBRATION_JSON
    calibration = json.loads(cal_json.read_text()) if cal_json.is_file() else None
    summary = write_report(c, results, out, calibration)
    for d in c["detectors"]:
        s = summary[d]
        print(
            f"{d}: detection {s['detection_rate']}, delay p50 {s['delay_ms_p50']} ms, false alarms "
            f"{s['false_alarms']} ({s['false_alarms_per_hour']:.3g}/h)"
        )
    print(f"report: {out / 'report.md'}")
    errors = [r for r in results if r.get("error")]
    if errors:
        print(f"flexarm campaign: {len(errors)} runs failed (see results.jsonl 'error')", file=sys.stderr)
    return 0


def add_parser(sub: Any) -> None:
    """Register ``flexarm campaign``."""
    p = sub.add_parser("campaign", help="many offline runs on Dask; results.jsonl, summary.json, report.md")
    p.add_argument("campaign", help="campaign YAML or name in ros2_ws/config/campaigns")
    p.add_argument("--out", required=True, metavar="DIR", help="results.jsonl, summary.json, report.md, PNGs")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (tcp://host:port)")
    p.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: cores)")
    p.add_argument("--resume", action="store_true", help="finish the campaign in --out (no run twice)")
    p.add_argument(
        "--calibrate",
        action="store_true",
        help="first set the detector thresholds (and the strain model error) from collision-free runs of the "
        "truth model; writes DIR/calibration.yaml (ukf parameters) and applies it to every run",
    )
    p.set_defaults(func=run)

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm run``: the launched graph without middleware — one process, no DDS, no rclpy.

The same scenario YAML, the same node parameters (``node_params.node_parameters``, the nodes' own
YAML defaults) and the same cores as ``flexarm launch`` in lockstep:

* plant: ``flexarm_sim.plant_config.build_plant`` (what the plant node drives), range stop;
* ukf: ``flexarm_estimator.core.config.build_estimator`` fed the ``ReadySample`` the ukf
  node's assembler releases in lockstep (y(k), the torque the plant reports as applied over
  [t_{k-1}, t_k), the first sample update-only);
* smc: ``flexarm_controller.core.controller.TipController`` with the smc node's configuration;
  a collision event reaches it before the estimate of its sample, as the smc node orders them
  (``collision_sync_timeout``), with the onset the ukf node puts in ``estimated_time``.

So for a scenario and seed it gives, sample for sample, what the graph gives (a test compares
them to 1e-9), much faster than real time. The result converts to the bag's
:class:`~flexarm_tools.rundata.RunData`, so ``summarize`` and the plots work on it unchanged.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from flexarm_launch.scenario import Scenario
from flexarm_sim import exit_codes


@dataclass
class OfflineRun:
    """Per-sample records of one offline run (k = 0..K, or up to a range stop); stamps in ns."""

    t_ns: np.ndarray
    truth: np.ndarray  # true state v(k) of the plant's model (its own N)
    tip: np.ndarray  # true tool position (m)
    applied: np.ndarray  # torque applied over [t_{k-1}, t_k) (N m)
    collision_applied: np.ndarray
    contact_force: np.ndarray  # N
    deflection: np.ndarray  # max |u_i| / l_i per beam
    stress: np.ndarray  # Pa per beam
    estimate: np.ndarray  # v̂(k|k) of the filter's model
    est_tip: np.ndarray
    r: np.ndarray
    nis: np.ndarray
    innovation: np.ndarray  # ν(k) = y(k) − ŷ(k|k−1) (4 outputs; NaN without an estimate)
    innovation_var: np.ndarray  # diagonal of P_yy(k|k−1), eq. (29)
    strain_nis: np.ndarray  # the NIS of the strain channels alone
    momentum: np.ndarray  # the momentum observer's statistic (NaN while it is off)
    momentum_residual: np.ndarray  # its residual r (N m) on (theta1, theta2)
    theta_measured: np.ndarray  # the potentiometers' (theta1, theta2) of y(k), rad
    threshold: float
    detector: str
    thresholds: dict[str, float]  # every detector's threshold in this run ("paper", "nis", "momentum")
    torque: np.ndarray  # command f(k) (N m)
    reference: np.ndarray  # m
    mode: list[str]
    hold: np.ndarray  # hold position (NaN while none), m
    reaction: str
    stop_reason: list[str]
    events: list[dict[str, Any]] = field(default_factory=list)
    stopped_by_range_check: str | None = None
    wall_s: float = 0.0
    momentum_observer: Any = None  # the estimator's MomentumObserver (its isolation), None when off

    @property
    def detection_sample(self) -> int | None:
        """Sample index of the first collision event (None: none)."""
        return int(self.events[0]["k"]) if self.events else None

    def run_data(self) -> Any:
        """The run as :class:`flexarm_tools.rundata.RunData` (as if read from its bag)."""
        from flexarm_tools.rundata import CollisionEventData, RunData

        n = len(self.t_ns)
        t = self.t_ns
        return RunData(
            counts={"ground_truth": n, "state_estimate": n, "torque_command": n},
            start_ns=int(t[0]) if n else 0,
            end_ns=int(t[-1]) if n else 0,
            gt_t=t,
            gt_tip=self.tip,
            gt_collision=self.collision_applied,
            gt_torque=self.applied,
            gt_deflection=self.deflection,
            gt_stress=self.stress,
            gt_contact=self.contact_force,
            gt_counters=(0, 0, 0),
            est_t=t,
            est_tip=self.est_tip,
            est_r=self.r,
            est_nis=self.nis,
            est_threshold=np.full(n, self.threshold),
            est_detector=[self.detector] * n,
            ref_t=t,
            ref_xy=self.reference,
            events=[
                CollisionEventData(
                    e["t_ns"], e["method"], e["statistic"], e["threshold"], e["link"], e["position"]
                )
                for e in self.events
            ],
            status_t=t,
            status_mode=list(self.mode),
            status_hold=self.hold,
            status_reaction=[self.reaction] * n,
            status_stop_reason=list(self.stop_reason),
            status_safety_stops=np.array([int(bool(s)) for s in self.stop_reason]),
            cmd_t=t,
            cmd_torque=self.torque,
        )


def build_graph(sc: Scenario) -> tuple[Any, Any, Any, Any]:
    """(plant core, estimator, controller, plant config) of a scenario, as the three nodes build them.

    Every parameter is checked first, as ``flexarm launch`` checks it (``preflight``): a bad key
    raises ``PreflightError`` naming ``parameters.<node>.<key>``.
    """
    from flexarm_launch.preflight import build_cores

    return build_cores(sc)


def run_scenario(sc: Scenario, progress: Any = None, passive_from: int | str | None = None) -> OfflineRun:
    """Run a lockstep scenario offline (module docstring); ``progress(sim_s)`` is called now and then.

    ``passive_from``: a counterfactual for campaigns: from this sample on (``"contact"``: from the
    first sample with a contact force) the plant gets zero torque whatever the controller says --
    the collision alone, with no reaction at all (``campaign.collision_alone_peak``).
    """
    from flexarm_estimator.core.assembler import ReadySample

    if sc["mode"] != "lockstep":
        raise ValueError("mode: the offline runner is the lockstep graph (realtime needs the middleware)")
    core, est, ctrl, plant_cfg = build_graph(sc)
    plant, model, br = core.plant, core.model, core.beam_range
    limit = plant_cfg.deflection_limit
    K = sc.samples
    dt_ns = int(round(float(sc["dt"]) * 1e9))
    n_t, n_e = model.n_state, est.ukf.model.n_state
    rec = {
        "truth": np.zeros((K + 1, n_t)),
        "tip": np.zeros((K + 1, 2)),
        "applied": np.zeros((K + 1, 2)),
        "collision_applied": np.zeros(K + 1, dtype=bool),
        "contact_force": np.zeros(K + 1),
        "deflection": np.zeros((K + 1, 2)),
        "stress": np.zeros((K + 1, 2)),
        "estimate": np.full((K + 1, n_e), np.nan),
        "est_tip": np.full((K + 1, 2), np.nan),
        "r": np.full(K + 1, np.nan),
        "nis": np.full(K + 1, np.nan),
        "innovation": np.full((K + 1, 4), np.nan),
        "innovation_var": np.full((K + 1, 4), np.nan),
        "strain_nis": np.full(K + 1, np.nan),
        "momentum": np.full(K + 1, np.nan),
        "momentum_residual": np.full((K + 1, 2), np.nan),
        "theta_measured": np.zeros((K + 1, 2)),
        "torque": np.zeros((K + 1, 2)),
        "reference": np.full((K + 1, 2), np.nan),
        "hold": np.full((K + 1, 2), np.nan),
    }
    modes: list[str] = []
    stops: list[str] = []
    events: list[dict[str, Any]] = []
    applied = np.zeros(2)
    acted = False
    stopped = None
    t0 = time.perf_counter()
    last = K
    for k in range(K + 1):
        t_ns = k * dt_ns
        v = plant.state
        y = plant.measure()
        ratio, stress = br(v)
        rec["truth"][k], rec["tip"][k] = v, model.tip_position(v)
        rec["applied"][k], rec["collision_applied"][k] = applied, acted
        rec["contact_force"][k], rec["deflection"][k], rec["stress"][k] = plant.contact_force, ratio, stress
        rec["theta_measured"][k] = y[2:4]
        torques = () if k == 0 else (applied,)
        e = est.process(ReadySample(t_ns, y, torques, ("effort",) * len(torques), k == 0))
        if e is not None:
            res = e.result
            rec["estimate"][k], rec["est_tip"][k], rec["r"][k], rec["nis"][k] = res.x, e.tip, res.r, res.nis
            rec["innovation"][k], rec["innovation_var"][k] = res.innovation, res.S.diagonal()
            rec["strain_nis"][k] = e.monitor.strain_nis.statistic
            if e.momentum is not None:
                rec["momentum"][k], rec["momentum_residual"][k] = e.momentum.statistic, e.momentum.residual
            if e.monitor.event:
                sel, iso = e.monitor.selected, e.isolation
                # CollisionEvent.estimated_time (ns): the estimator's onset (core/onset.py)
                onset = e.onset_ns if e.onset_ns is not None else (iso.onset if iso is not None else t_ns)
                events.append(
                    {
                        "k": k,
                        "t_ns": t_ns,
                        "method": e.monitor.method,
                        "statistic": float(sel.statistic),
                        "threshold": float(sel.threshold),
                        "link": int(iso.link) if iso is not None else 0,
                        "position": float(iso.position) if iso is not None else float("nan"),
                        "impulse": float(iso.impulse) if iso is not None else float("nan"),
                        "onset_ns": int(onset),
                    }
                )
                # the smc node: t_onset = estimated_time when earlier than the stamp, else unknown
                ctrl.notify_collision(t_ns * 1e-9, onset * 1e-9 if 0 < onset < t_ns else None)
            ref = e.refined_isolation
            if ref is not None and events:  # what the ukf node publishes on collision_isolation
                events[-1]["refined"] = {
                    "k": k,
                    "link": int(ref.link),
                    "position": float(ref.position),
                    "impulse": float(ref.impulse),
                    "onset_ns": int(ref.onset - round((1.0 - ref.onset_fraction) * dt_ns)),  # t_c
                }
            out = ctrl.step(t_ns * 1e-9, res.x, nis=float(res.nis))
            rec["torque"][k], rec["reference"][k] = out.f, out.reference
            hp = ctrl.hold_position
            if hp is not None:
                rec["hold"][k] = hp
            modes.append(str(out.mode))
            stops.append(ctrl.stop_reason)
        else:  # no estimate: the graph publishes nothing, the plant would wait; not in lockstep data
            raise RuntimeError(f"the estimator produced no estimate at k = {k}")
        if ratio.max() > limit:
            i = int(np.argmax(ratio))
            stopped = (
                f"out of range: beam {i + 1} deflection {100 * ratio[i]:.1f} % of l{i + 1} > "
                f"deflection_limit {100 * limit:.0f} % at t = {t_ns * 1e-9:.3f} s (k = {k})"
            )
            last = k
            break
        if passive_from == "contact" and plant.contact_force > 0.0:
            passive_from = k
        if k < K:
            f = np.asarray(out.f, dtype=float)
            if isinstance(passive_from, int) and k >= passive_from:
                f = np.zeros(2)
            try:
                acted = bool(plant.step(f))
            except FloatingPointError as exc:
                stopped, last = f"out of range: state not finite in the step from k = {k} ({exc})", k
                break
            applied = f
        if progress is not None and k % 100 == 0:
            progress(k * dt_ns * 1e-9)
    n = last + 1
    cut = {key: val[:n] for key, val in rec.items()}
    return OfflineRun(
        t_ns=np.arange(n, dtype=np.int64) * dt_ns,
        **cut,
        threshold=float(est.monitor.threshold),
        detector=est.monitor.method,
        thresholds={d: float(x.threshold) for d, x in est.monitor.detectors.items()},
        mode=modes[:n],
        reaction=ctrl.cfg.reaction,
        stop_reason=stops[:n],
        events=events,
        stopped_by_range_check=stopped,
        wall_s=time.perf_counter() - t0,
        momentum_observer=est.momentum,
    )


def run(args: argparse.Namespace) -> int:
    """``flexarm run``: print the launcher's summary of the offline run; exit 6 on a range stop."""
    from flexarm_tools.summary import summarize

    from flexarm_launch.node_params import resolve_scenario
    from flexarm_launch.report_lines import summary_lines
    from flexarm_launch.scenario import ScenarioError, load

    try:
        sc = load(resolve_scenario(args.scenario), args.set or [])
        if sc["mode"] != "lockstep":
            raise ScenarioError("mode", "flexarm run is the lockstep graph without middleware (use lockstep)")
    except ScenarioError as exc:
        print(f"flexarm run: invalid scenario: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    from flexarm_launch.preflight import PreflightError

    print(f"flexarm run: {sc['name']} ({sc.source}), lockstep, {sc['duration']} s, offline", file=sys.stderr)
    try:
        res = run_scenario(sc)
    except PreflightError as exc:
        print(f"flexarm run: invalid parameter: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    summary = summarize(res.run_data())
    sim_s = (len(res.t_ns) - 1) * float(sc["dt"])
    rtf = sim_s / res.wall_s
    lines = [f"simulated {sim_s:.3f} s in {res.wall_s:.2f} s wall (real-time factor {rtf:.2f})"]
    ev = None
    if res.events:
        e = res.events[0]
        stamp = SimpleNamespace(sec=e["t_ns"] // 1_000_000_000, nanosec=e["t_ns"] % 1_000_000_000)
        fields = {k: e[k] for k in ("method", "statistic", "threshold")}
        ev = SimpleNamespace(header=SimpleNamespace(stamp=stamp), **fields)
    col = sc["collision"]
    lines += summary_lines(summary, event=ev, scheduled_impact_s=col["time"] if col else None)
    if res.stopped_by_range_check:
        summary["stopped_by_range_check"] = res.stopped_by_range_check
        why = res.stopped_by_range_check
        print(f"flexarm run: run stopped by the plant's range check: {why}", file=sys.stderr)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
        lines.append(f"summary: {out / 'summary.json'}")
    print("\n".join(x for x in lines if x))
    return exit_codes.RANGE_STOP if res.stopped_by_range_check else exit_codes.OK


def add_parser(sub: Any) -> None:
    """Register ``flexarm run``."""
    p = sub.add_parser("run", help="run a lockstep scenario offline: the graph's cores without middleware")
    p.add_argument("scenario", nargs="?", help="scenario YAML or name in ros2_ws/config/scenarios")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    p.add_argument("--out", metavar="DIR", help="write summary.json there")
    p.set_defaults(func=run)

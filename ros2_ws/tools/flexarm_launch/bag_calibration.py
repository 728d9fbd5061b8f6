# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm calibrate BAG [BAG ...] --out calibration.yaml``: detector thresholds from recordings.

What ``flexarm campaign --calibrate`` computes on simulated runs of a truth model
(``campaign_calibrate``), computed from recorded collision-free runs instead: a real arm has
recordings and no truth model. For each bag:

1. **Read** its sensor data (``strain``, ``potentiometer``; ``torque_command`` for drivers that
   leave ``effort`` empty) with :mod:`flexarm_tools.bag` (no ROS needed). Stamps may have any
   clock origin (a hardware clock: 5e15 ns is fine): only their differences are used.
2. **Refuse** it (:class:`CalibrationError`, naming the bag and why) when it holds a collision
   event, when its ground truth (simulated runs only) shows contact (``contact_force`` > 0 or
   ``collision_applied``), when it has no sensor data, or when its sample spacing is not the
   filter's ``dt``.
3. **Filter** it offline as the ``ukf`` node would in lockstep: the node's own
   ``SampleAssembler`` pairs the halves by stamp and supplies the torque applied over
   [t_{k-1}, t_k) (the recorded ``effort``, else the ``torque_command`` stamped t_{k-1}); a
   driver restart or a gap past ``max_gap`` re-initialises the filter (and starts a new run for
   the statistics, as a run of its own); the estimator is the node's (``build_estimator`` of the
   ukf parameters the scenario, ``--params-file`` and ``--arm-params`` give), both detectors
   disarmed (``DISARMED``) so that no reaction changes what follows.

The statistics of every run then go through the campaign's own pure functions
(``run_statistics``, ``model_error_pass``, ``thresholds_from_statistics``): the same model error
(covariance matching, ``--passes`` times, the filter re-run on the recorded data with the updated
``strain_model_error`` each pass, as the campaign re-runs its simulations), the same tail fit and
thresholds. The ukf parameters must be the same for every bag (one filter is being calibrated).

Output: the ROS 2 parameter file of the ukf node (``--out``, the campaign's format) and a JSON
beside it (same name, ``.json``); printed: the hours of data, the threshold per detector, the
strain model error and the 95 % (Garwood, exact Poisson) interval of the false-alarm rate the data
itself supports at those thresholds, with a plain statement when the data is too short to show
the target rate (showing <= r per hour at 95 % needs >= -ln(0.05) / r = 3.0 / r hours without an
event; shorter data leaves the thresholds to the tail fit's extrapolation).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from flexarm_tools.sensor_bag import _POT, _STRAIN, BagDataError, BagSensorData, read_bag

from flexarm_launch.campaign_calibrate import (
    DISARMED_DETECTORS,
    calibration_values,
    model_error_pass,
    run_statistics,
    thresholds_from_statistics,
    write_parameter_file,
)
from flexarm_launch.campaign_spec import DEFAULTS as CAMPAIGN_DEFAULTS
from flexarm_sim import exit_codes

#: The scenario when neither ``--scenario`` nor the bag names one.
DEFAULT_SCENARIO = "nis_collision"
#: Two-sided confidence of the printed false-alarm interval (and one-sided for "shows the target").
CONFIDENCE = 0.95


class CalibrationError(BagDataError):
    """A bag, option or parameter is unusable; the message names it and says why."""


@dataclass
class BagRun:
    """The filter's statistics of one bag with one strain_model_error: one entry per run (segment)."""

    stats: list[dict[str, Any]]
    samples: int
    counters: dict[str, int]
    no_estimate: int


def _fail(path: Path | str, why: str) -> CalibrationError:
    return CalibrationError(f"{path}: {why}")


# ----------------------------------------------------------------------------- the filter's settings
def ukf_parameters(
    scenario: str | None,
    recorded: dict[str, Any] | None,
    params_files: Sequence[str | Path] = (),
    arm_params: str | Path | None = None,
    where: str = "",
) -> tuple[dict[str, Any], str]:
    """The ukf node's parameters (as ``flexarm launch`` would pass them) and the scenario's name.

    ``scenario``: a scenario name or file (``--scenario``); else ``recorded`` (the scenario a bag
    recorded, ``run_metadata``), else :data:`DEFAULT_SCENARIO`. ``params_files`` are appended to
    the scenario's ``parameter_files`` (later files win; the scenario's raw ``parameters`` still
    win over them, as for ``flexarm launch``); ``arm_params``: the filter model's
    ``arm_params.yaml`` (the ukf parameter ``arm_params_file``), over everything.
    """
    from flexarm_launch.node_params import node_parameters, resolve_scenario
    from flexarm_launch.scenario import ScenarioError, validate

    if scenario is not None:
        path = resolve_scenario(scenario)
        if not path.is_file():
            raise CalibrationError(f"--scenario {scenario}: no such scenario file or name")
        try:
            raw = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as exc:
            raise CalibrationError(f"--scenario {scenario}: {path} is not valid YAML: {exc}") from None
        source, what = str(path), f"--scenario {scenario}"
    elif recorded is not None:
        raw, source, what = dict(recorded), "<the bag's recorded scenario>", f"{where}: its recorded scenario"
    else:
        path = resolve_scenario(DEFAULT_SCENARIO)
        raw, source, what = yaml.safe_load(path.read_text()) or {}, str(path), f"scenario {DEFAULT_SCENARIO}"
    if not isinstance(raw, dict):
        raise CalibrationError(f"{what}: a scenario must be a YAML mapping")
    extra = []
    for f in params_files:
        fp = Path(f).expanduser()
        if not fp.is_file():
            raise CalibrationError(f"--params-file {f}: no such file")
        extra.append(str(fp.resolve()))
    raw = dict(raw)
    raw["parameter_files"] = [*list(raw.get("parameter_files") or []), *extra]
    try:
        sc = validate(raw, source=source)
    except ScenarioError as exc:
        hint = " (give --scenario NAME|FILE)" if scenario is None and recorded is not None else ""
        raise CalibrationError(f"{what}: {exc}{hint}") from None
    params = dict(node_parameters(sc, autostart=True, min_subscribers=1)["ukf"])
    if arm_params is not None:
        ap = Path(arm_params).expanduser()
        if not ap.is_file():
            raise CalibrationError(f"--arm-params {arm_params}: no such file")
        params["arm_params_file"] = str(ap.resolve())
    # the momentum observer runs beside the filter: it needs only the potentiometers and the commands
    params.update(DISARMED_DETECTORS)
    return params, str(sc["name"])


def check_settings(params: dict[str, Any]) -> Any:
    """The ukf's validated settings; CalibrationError names ``parameters.ukf.<key>``."""
    from flexarm_launch.preflight import PreflightError, check_ukf

    try:
        return check_ukf(params)
    except PreflightError as exc:
        raise CalibrationError(f"invalid ukf parameter: {exc}") from None


# ----------------------------------------------------------------------------- the filter on a bag
def filter_bag(data: BagSensorData, params: dict[str, Any], strain_model_error: float) -> BagRun:
    """Run the ukf node's estimator over one bag's sensor data (detectors disarmed): per-run statistics.

    The messages go through the node's ``SampleAssembler`` in bag order; every released sample is
    filtered as the node filters it (``driver_restart`` / ``gap_reset``: the filter re-initialised,
    and a new run starts). Each run of at least two samples gives one :func:`run_statistics`.
    """
    from flexarm_estimator.core.assembler import SampleAssembler
    from flexarm_estimator.core.config import build_estimator

    p = dict(params)
    p["strain_model_error"] = float(strain_model_error)
    s = check_settings(p)
    est = build_estimator(s)
    dt = float(est.ukf.model.dt)
    asm = SampleAssembler(int(round(dt * 1e9)), max_gap=s.max_gap)
    runs: list[dict[str, list[Any]]] = []
    cur: dict[str, list[Any]] | None = None
    no_estimate = 0
    samples = 0

    def take(ready: list[Any]) -> None:
        nonlocal cur, no_estimate, samples
        for sample in ready:
            if sample.driver_restart or sample.gap_reset:
                est.reset()  # the node: v̂0, P0, detectors re-armed
            if cur is None or sample.first:
                cur = {
                    "innovation": [],
                    "innovation_var": [],
                    "nis": [],
                    "r": [],
                    "momentum": [],
                    "strain_nis": [],
                }
                runs.append(cur)
            e = est.process(sample)
            if e is None:  # the node publishes nothing for it
                no_estimate += 1
                continue
            res = e.result
            cur["innovation"].append(np.asarray(res.innovation, dtype=float))
            cur["innovation_var"].append(np.asarray(res.S.diagonal(), dtype=float))
            cur["nis"].append(float(res.nis))
            cur["r"].append(float(res.r))
            cur["momentum"].append(math.nan if e.momentum is None else e.momentum.statistic)
            cur["strain_nis"].append(float(e.monitor.strain_nis.statistic))
            samples += 1

    for kind, i in zip(data.seq_kind.tolist(), data.seq_index.tolist(), strict=True):
        if kind == _STRAIN:
            take(asm.add_strain(int(data.strain_t[i]), data.strain[i]))
        elif kind == _POT:
            eff = data.effort[i]
            take(asm.add_potentiometer(int(data.pot_t[i]), data.theta[i], None if np.isnan(eff[0]) else eff))
        else:
            take(asm.add_torque_command(int(data.cmd_t[i]), data.cmd[i], safe_stop=bool(data.cmd_safe[i])))
    stats = []
    for r in runs:
        if len(r["nis"]) < 2:
            continue
        stats.append(
            run_statistics(
                np.array(r["innovation"]),
                np.array(r["innovation_var"]),
                np.array(r["nis"]),
                np.array(r["r"]),
                dt,
                float(s.strain_model_error),
                np.array(r["momentum"]),
                np.array(r["strain_nis"]),
            )
        )
    return BagRun(stats, samples, asdict(asm.counters), no_estimate)


# ----------------------------------------------------------------------------- the rate the data shows
def poisson_interval(events: int, hours: float, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Exact (Garwood) two-sided ``confidence`` interval of a Poisson rate per hour: n events in h hours.

    [χ²_{α/2}(2n) / 2h, χ²_{1−α/2}(2n + 2) / 2h], the lower end 0 for n = 0 (0 events: [0, 3.69 / h]).
    """
    from scipy.stats import chi2

    a = 1.0 - confidence
    lo = 0.0 if events == 0 else float(chi2.ppf(a / 2.0, 2 * events)) / 2.0 / hours
    hi = float(chi2.ppf(1.0 - a / 2.0, 2 * events + 2)) / 2.0 / hours
    return lo, hi


def rate_shown(events: int, hours: float, target: float, confidence: float = CONFIDENCE) -> dict[str, Any]:
    """What the data alone shows of the false-alarm rate at a threshold (events observed at it).

    ``interval``: :func:`poisson_interval`; ``upper_one_sided``: the one-sided ``confidence`` upper
    bound χ²_c(2n + 2) / 2h; ``shows_target``: that bound is at most ``target``;
    ``hours_needed``: the hours without an event that show ``target`` (−ln(1 − c) / target).
    """
    from scipy.stats import chi2

    lo, hi = poisson_interval(events, hours, confidence)
    upper = float(chi2.ppf(confidence, 2 * events + 2)) / 2.0 / hours
    return {
        "events": int(events),
        "hours": hours,
        "interval_per_hour": [lo, hi],
        "confidence": confidence,
        "upper_one_sided_per_hour": upper,
        "shows_target": upper <= target,
        "hours_needed_without_event": -math.log(1.0 - confidence) / target,
    }


# ----------------------------------------------------------------------------- the calibration
def _parse_model_error(v: str | float | None) -> str | float | None:
    if v is None or (isinstance(v, str) and v.lower() in ("none", "null")):
        return None
    if isinstance(v, str) and v.lower() == "measure":
        return "measure"
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise CalibrationError(
            f"--strain-model-error: measure, a number >= 0 (rad^2) or none, got {v!r}"
        ) from None
    if not (math.isfinite(x) and x >= 0.0):
        raise CalibrationError(f"--strain-model-error: must be >= 0 (rad^2), got {v!r}")
    return x


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def calibrate_bags(
    bags: Sequence[str | Path],
    *,
    scenario: str | None = None,
    params_files: Sequence[str | Path] = (),
    arm_params: str | Path | None = None,
    false_alarms_per_hour: float | None = None,
    strain_model_error: str | float | None = "measure",
    passes: int | None = None,
    namespace: str | None = None,
    log: Callable[[str], None] = _stderr,
) -> dict[str, Any]:
    """The calibration of ``bags`` (module docstring): the summary that ``calibration.json`` holds.

    Defaults are the campaign's (``campaign_spec.DEFAULTS['calibration']``). Raises
    CalibrationError (naming the bag or option) for anything it refuses.
    """
    from flexarm_sim.hardware.interface import GRID_TOLERANCE_NS

    cal_defaults = CAMPAIGN_DEFAULTS["calibration"]
    target = float(
        cal_defaults["false_alarms_per_hour"] if false_alarms_per_hour is None else false_alarms_per_hour
    )
    if not (math.isfinite(target) and target > 0.0):
        raise CalibrationError(f"--false-alarms-per-hour: must be a positive number, got {target!r}")
    n_passes = int(cal_defaults["passes"] if passes is None else passes)
    if n_passes < 0:
        raise CalibrationError(f"--passes: must be >= 0, got {n_passes}")
    sme = _parse_model_error(strain_model_error)
    if not bags:
        raise CalibrationError("no bag given")
    datas: list[BagSensorData] = []
    params: dict[str, Any] | None = None
    name = ""
    first_bag = ""
    for j, b in enumerate(bags, 1):
        t0 = time.monotonic()
        try:
            d = read_bag(b, namespace)
        except CalibrationError:
            raise
        except BagDataError as exc:  # the reader's refusal, as this command's
            raise CalibrationError(str(exc)) from None
        p, nm = ukf_parameters(scenario, d.scenario, params_files, arm_params, where=str(d.path))
        if params is None:
            params, name, first_bag = p, nm, str(d.path)
            settings = check_settings(params)
            dt_ns = int(round(float(settings.dt) * 1e9))
        elif p != params:
            key = sorted(k for k in set(p) | set(params) if p.get(k) != params.get(k))[0]
            raise CalibrationError(
                f"{d.path}: its ukf parameters differ from those of {first_bag} ({key}: "
                f"{p.get(key)!r} vs {params.get(key)!r}); one filter is calibrated at a time: "
                "give --scenario NAME|FILE (and --params-file) for all bags"
            )
        period = d.sample_period_ns()
        if period == 0:
            raise _fail(d.path, "fewer than two samples")
        if abs(period - dt_ns) > GRID_TOLERANCE_NS:
            raise _fail(
                d.path,
                f"samples every {period * 1e-6:.6g} ms, but the filter's dt is {dt_ns * 1e-6:.6g} ms "
                "(the ukf parameter dt: the scenario's dt, or a --params-file)",
            )
        datas.append(d)
        span = (int(d.strain_t.max()) - int(d.strain_t.min())) * 1e-9
        log(
            f"flexarm calibrate: bag {j}/{len(bags)} {d.path}: {len(d.strain_t)} samples, {span:.3f} s"
            f" (clock from {int(d.strain_t.min()) * 1e-9:.6f} s), read in {time.monotonic() - t0:.1f} s"
        )
    assert params is not None
    settings = check_settings(params)

    def all_bags(sigma: float, what: str) -> list[BagRun]:
        out = []
        for j, d in enumerate(datas, 1):
            t0 = time.monotonic()
            br = filter_bag(d, params, sigma)
            if not br.stats:
                raise _fail(d.path, "no run of at least two filtered samples")
            out.append(br)
            log(
                f"flexarm calibrate: {what}: bag {j}/{len(datas)}: {br.samples} samples filtered "
                f"in {time.monotonic() - t0:.1f} s"
            )
        return out

    passes_out: list[dict[str, Any]] = []
    sigma: float | None
    if sme == "measure":
        sigma = 0.0
        for k in range(n_passes):
            runs = all_bags(sigma, f"model error pass {k + 1}/{n_passes} (strain_model_error {sigma:.4g})")
            passes_out.append(model_error_pass([s for r in runs for s in r.stats], sigma))
            sigma = passes_out[-1]["estimate"]
    else:
        sigma = sme  # a number, or None: the configured value, not written
    used = float(settings.strain_model_error) if sigma is None else float(sigma)
    runs = all_bags(used, f"thresholds (strain_model_error {used:.4g})")
    stats = [s for r in runs for s in r.stats]
    th = thresholds_from_statistics(stats, float(settings.dt), target)
    values = calibration_values(th["thresholds"], sigma)
    shown = {d: rate_shown(th["events"][d], th["hours"], target) for d in th["thresholds"]}
    ukf_used = {k: v for k, v in params.items() if not k.endswith("_threshold")}
    ukf_used["strain_model_error"] = used
    return {
        "source": "bags",
        "bags": [
            {
                "path": str(d.path),
                "runs": len(r.stats),
                "samples": r.samples,
                "duration_s": sum(s["duration_s"] for s in r.stats),
                "clock_first_stamp_ns": int(d.strain_t.min()),
                "assembler_counters": r.counters,
                "no_estimate": r.no_estimate,
                "rejected_messages": d.rejected,
            }
            for d, r in zip(datas, runs, strict=True)
        ],
        "runs": len(stats),
        "hours": th["hours"],
        "dt": float(settings.dt),
        "scenario": name,
        "false_alarms_per_hour_target": target,
        "parameters": values,
        "thresholds": th["thresholds"],
        "strain_model_error": {
            "value": used,
            "how": (
                f"covariance matching, {n_passes} pass(es)"
                if sme == "measure"
                else ("given" if sigma is not None else "not calibrated: the ukf configuration's")
            ),
        },
        "model_error_passes": passes_out,
        "tails": th["tails"],
        "events_at_threshold_in_calibration_runs": th["events"],
        "false_alarm_rate_shown": shown,
        "price": th["price"],
        "ukf_parameters": ukf_used,
    }


def parameter_file_head(summary: dict[str, Any], json_name: str) -> str:
    """The comment lines of the calibration file: where it comes from."""
    n = len(summary["bags"])
    how = summary["strain_model_error"]["how"]
    return (
        f"# flexarm calibrate: {n} recorded collision-free bag(s) ({summary['runs']} run(s), "
        f"{summary['hours']:.4g} h = {summary['hours'] * 60:.1f} min of data),\n"
        f"# filter of scenario {summary['scenario']}; thresholds for "
        f"{summary['false_alarms_per_hour_target']:g} false alarm(s) per hour:\n"
        + "".join(f"#   {d}: {summary['tails'][d]['method']}\n" for d in summary["tails"])
        + f"# strain_model_error: {how}.\n"
        "# Use: ros2 run flexarm_estimator ukf --ros-args --params-file THIS, or the scenario key\n"
        f"# parameter_files: [THIS] (flexarm launch / run / campaign). Details: {json_name}\n"
    )


def write_outputs(summary: dict[str, Any], out: Path) -> tuple[Path, Path]:
    """Write the parameter file ``out`` and the JSON beside it; return both paths."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    js = out.with_suffix(".json")
    js.write_text(json.dumps(summary, indent=2))
    write_parameter_file(out, summary["parameters"], summary, head=parameter_file_head(summary, js.name))
    return out, js


def report_lines(summary: dict[str, Any]) -> list[str]:
    """What ``flexarm calibrate`` prints: hours, thresholds, model error, the rate the data shows."""
    h = summary["hours"]
    target = summary["false_alarms_per_hour_target"]
    lines = [
        f"data: {len(summary['bags'])} bag(s), {summary['runs']} run(s), {h * 3600:.1f} s = {h:.4g} h "
        f"(dt {summary['dt'] * 1e3:g} ms, filter of scenario {summary['scenario']})",
        f"strain_model_error: {summary['strain_model_error']['value']:.4g} rad^2 "
        f"({summary['strain_model_error']['how']}"
        + (
            ": " + " -> ".join(f"{p['estimate']:.4g}" for p in summary["model_error_passes"])
            if summary["model_error_passes"]
            else ""
        )
        + ")",
        f"thresholds for {target:g} false alarm(s) per hour:",
    ]
    short = []
    for d in summary["thresholds"]:
        thr = summary["thresholds"][d]
        tail = summary["tails"][d]
        s = summary["false_alarm_rate_shown"][d]
        lo, hi = s["interval_per_hour"]
        lines.append(
            f"  {d:8s} {d}_threshold = {thr:.6g}  ({tail['method']}; {tail['clusters']} clusters)\n"
            f"        {s['events']} event(s) at it in {h:.4g} h of data: false alarms per hour "
            f"{lo:.3g} to {hi:.3g} (95 % exact Poisson interval)"
        )
        if not s["shows_target"]:
            short.append(d)
    if short:
        need = summary["false_alarm_rate_shown"][short[0]]["hours_needed_without_event"]
        rests = [
            f"{d}: "
            + (
                "the tail fit's extrapolation"
                if summary["tails"][d]["u"] is not None
                else "1.5 x the largest peak seen (too few clusters for a tail fit: record more)"
            )
            for d in short
        ]
        lines.append(
            f"the data is too short to show {target:g} false alarm(s) per hour ({', '.join(short)}): "
            f"at 95 % that needs >= {need:.3g} h of recordings without an event at the threshold, "
            f"this is {h:.4g} h; the threshold rests on " + "; ".join(rests)
        )
    else:
        lines.append(f"the data shows <= {target:g} false alarm(s) per hour at 95 % for both detectors")
    return lines


def run(args: argparse.Namespace) -> int:
    """``flexarm calibrate``: exit 0, 2 for a refused bag/option/parameter, 1 for a failed computation."""
    t0 = time.monotonic()
    out = Path(args.out)
    if out.suffix not in (".yaml", ".yml"):
        print(f"flexarm calibrate: --out {out}: must be a .yaml file (the JSON beside it)", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    try:
        summary = calibrate_bags(
            args.bags,
            scenario=args.scenario,
            params_files=args.params_file or [],
            arm_params=args.arm_params,
            false_alarms_per_hour=args.false_alarms_per_hour,
            strain_model_error=args.strain_model_error,
            passes=args.passes,
            namespace=args.namespace,
        )
    except CalibrationError as exc:
        print(f"flexarm calibrate: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    except (FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
        print(f"flexarm calibrate: the computation failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return exit_codes.FAILURE
    yml, js = write_outputs(summary, out)
    print("\n".join(report_lines(summary)))
    print(f"wrote {yml} (ukf parameters) and {js} ({time.monotonic() - t0:.1f} s)")
    return exit_codes.OK


def add_parser(sub: Any) -> None:
    """Register ``flexarm calibrate``."""
    cal = CAMPAIGN_DEFAULTS["calibration"]
    p = sub.add_parser(
        "calibrate",
        help="detector thresholds and strain model error from recorded collision-free bags",
        description=(
            "Calibrate the ukf node's detectors from recorded collision-free runs: the filter is re-run "
            "on each bag's sensor data as the node would (detectors disarmed), the strain model error is "
            "measured by covariance matching and the thresholds for a false-alarm rate are fitted to "
            "the tail of the declustered statistics (what 'flexarm campaign --calibrate' does on "
            "simulated runs). Bags with a collision event or contact are refused."
        ),
    )
    p.add_argument("bags", nargs="+", metavar="BAG", help="rosbag2 directory or .mcap file (collision-free)")
    p.add_argument("--out", required=True, metavar="FILE.yaml", help="ukf parameter file to write (+ .json)")
    p.add_argument(
        "--scenario",
        metavar="NAME|FILE",
        help=f"the ukf's configuration (default: each bag's recorded scenario, else {DEFAULT_SCENARIO})",
    )
    p.add_argument(
        "--params-file",
        action="append",
        metavar="FILE",
        help="ROS 2 parameter file appended to the scenario's parameter_files (repeatable; later wins)",
    )
    p.add_argument(
        "--arm-params", metavar="FILE", help="arm_params.yaml of the filter's model (ukf arm_params_file)"
    )
    p.add_argument(
        "--false-alarms-per-hour",
        type=float,
        metavar="R",
        help=f"target false-alarm rate per detector (default {cal['false_alarms_per_hour']:g})",
    )
    p.add_argument(
        "--strain-model-error",
        default="measure",
        metavar="measure|VALUE|none",
        help="measure (covariance matching, default), a value in rad^2, or none (the configured one)",
    )
    p.add_argument(
        "--passes",
        type=int,
        metavar="N",
        help=f"passes of the model-error measurement (default {cal['passes']})",
    )
    p.add_argument("--namespace", metavar="NS", help="read the contract topics under NS only (default: any)")
    p.set_defaults(func=run)

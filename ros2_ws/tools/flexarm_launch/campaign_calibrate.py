# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm campaign --calibrate``: detector thresholds and model error from the truth model.

The detectors' stated false-alarm rates hold only for a plant that *is* the filter's model
(issue #11: the NIS test calibrated for one false alarm per hour fires within 0.15 s on a
plant of N = 6). Calibration measures, on collision-free runs of the campaign's truth model
(seeds disjoint from the evaluation's), what the filter sees there, and writes it where the
nodes read it — a ROS 2 parameter file of the ``ukf`` node (``DIR/calibration.yaml``, usable
as ``ros2 run flexarm_estimator ukf --ros-args --params-file DIR/calibration.yaml`` or as the
scenario key ``parameter_files``):

1. **Model error of the strain channels** (``strain_model_error``, when the campaign's
   ``calibration.strain_model_error`` is ``measure``): covariance matching on the innovations
   (Mehra 1972: R̂ = Ĉ_ν − C P⁻ Cᵀ, here E[ν_c²] − E[P_yy,cc] + V_cc − v per strain channel
   c). The truncation error of free motion is bursty (it follows the accelerations), so the
   mean is taken over the worst 20 ms window of each run, and the 90th percentile of those over
   the runs; it is iterated ``passes`` times (the filter's gain, and so its innovations,
   depend on V).
2. **Thresholds** (``nis_threshold``, ``paper_threshold``, and ``momentum_threshold`` where the
   campaign evaluates the momentum observer) for ``false_alarms_per_hour``: the
   statistic of every sample is recorded with the detectors disarmed (a false alarm would
   start a reaction that changes what follows), exceedances are declustered as the ukf
   node's latched detector counts them (one event per cluster, re-armed after 0.2 s), and the
   tail of the cluster peaks is fitted (peaks over threshold, Coles 2001, ch. 4; exponential
   excesses, the generalized Pareto law with ξ = 0 of light-tailed statistics: ``fit_tail``),
   which extrapolates the exceedance rate to levels the calibration runs are too short to see
   (one per hour = 1200 runs of 3 s), with a 90 % upper bound on the tail's scale so that the
   rate holds with that confidence. Where the target rate is within the data, the empirical
   level is used.

The same fit gives the thresholds of other rates: ``price`` in ``calibration.json`` (the
report turns it into the smallest detectable impulse per false-alarm rate).

The computation is split so that ``flexarm calibrate BAG ...`` (``bag_calibration``: recorded
runs of a real arm, no truth model) shares it: a run (simulated here, the filter re-run on a
bag's sensor data there) goes through :func:`run_statistics` (pure: innovations -> model-error
moments, the NIS and r(k) series), a pass of covariance matching is :func:`model_error_pass` and
the thresholds, tails and price table are :func:`thresholds_from_statistics`, both pure functions
of the list of per-run statistics; :func:`calibrate` is only the Dask batching around them.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from flexarm_launch.campaign_spec import RunSpec, calibration_specs

CALIBRATION_YAML = "calibration.yaml"
CALIBRATION_JSON = "calibration.json"
#: False-alarm rates (per hour) of the price table.
PRICE_RATES = (1000.0, 100.0, 10.0, 1.0, 0.1)
WINDOW_S = 0.02
DISARMED = 1e300  # a threshold no statistic reaches: collision-free runs without any reaction
#: the ukf parameters of a calibration run: every detector disarmed, the momentum observer on
#: (calibrated too; ``flexarm calibrate`` from bags uses the same)
DISARMED_DETECTORS: dict[str, float | bool] = {
    "nis_threshold": DISARMED,
    "paper_threshold": DISARMED,
    "strain_nis_threshold": DISARMED,
    "momentum_threshold": DISARMED,
    "momentum_observer": True,
}


def calibration_scenario(spec: RunSpec, strain_model_error: float | None) -> tuple[Any, float]:
    """The validated scenario of a calibration run (detectors disarmed) and the strain_model_error it uses."""
    from flexarm_launch.scenario import validate

    raw = dict(spec.scenario)
    params = {k: dict(v) for k, v in (raw.get("parameters") or {}).items()}
    ukf = params.setdefault("ukf", {})
    # every detector is calibrated, the momentum observer too (as ``flexarm calibrate`` from bags does)
    ukf.update(DISARMED_DETECTORS)
    if strain_model_error is not None:
        ukf["strain_model_error"] = float(strain_model_error)
    raw["parameters"] = params  # the raw node parameters win over the scenario's detector keys
    sc = validate(raw, source=f"calibration run {spec.run_id}")
    sigma = float(
        ukf.get("strain_model_error", sc.file_parameters.get("ukf", {}).get("strain_model_error", 0.0))
    )
    return sc, sigma


def run_statistics(
    innovation: np.ndarray,
    innovation_var: np.ndarray,
    nis: np.ndarray,
    r: np.ndarray,
    dt: float,
    strain_model_error: float,
    momentum: np.ndarray | None = None,
    strain_nis: np.ndarray | None = None,
) -> dict[str, Any]:
    """What the calibration keeps of one collision-free run of the filter with its detectors disarmed.

    Pure: per-sample innovation ν(k) (K+1, 4), its variance diag P_yy(k|k−1) (K+1, 4), NIS(k) and the
    paper's r(k) of samples k = 0..K (the first, update-only, is left out of the moments), the sample
    period ``dt`` (s) and the ``strain_model_error`` v_s (rad²) the filter ran with. Returns the run's
    length ``duration_s`` = K dt, the model-error moments of the strain channels (per sample
    ν_c² − P_yy,cc + v_s: its mean and the largest mean over a ``WINDOW_S`` window of either channel)
    and the statistics as float32 lists (``nis``, ``paper``, and ``momentum`` when given: the momentum
    observer's statistic of the same samples) for the tail fit.
    """
    e = innovation[1:, :2] ** 2 - innovation_var[1:, :2] + strain_model_error  # per-sample R̂ − v, strain
    w = max(1, round(WINDOW_S / dt))
    ker = np.ones(w) / w
    peak = max(float(np.convolve(e[:, c], ker, "valid").max()) for c in range(2)) if len(e) >= w else 0.0
    out = {
        "duration_s": (len(nis) - 1) * dt,
        "strain_model_error_used": strain_model_error,
        "strain_model_error_mean": float(np.nanmean(e)),
        "strain_model_error_peak": peak,
        "nis": np.asarray(nis).astype(np.float32).tolist(),
        "paper": np.asarray(r).astype(np.float32).tolist(),
    }
    if strain_nis is not None:
        out["strain_nis"] = np.asarray(strain_nis).astype(np.float32).tolist()
    if momentum is not None and np.any(np.isfinite(momentum)):
        out["momentum"] = np.asarray(momentum).astype(np.float32).tolist()
    return out


def calibration_run(spec: RunSpec, strain_model_error: float | None) -> dict[str, Any]:
    """One collision-free run with the detectors disarmed (a Dask task): statistics and moments."""
    from flexarm_launch.runner import run_scenario

    t0 = time.perf_counter()
    sc, sigma = calibration_scenario(spec, strain_model_error)
    run = run_scenario(sc)
    stats = run_statistics(
        run.innovation,
        run.innovation_var,
        run.nis,
        run.r,
        float(sc["dt"]),
        sigma,
        run.momentum,
        run.strain_nis,
    )
    return {
        "run_id": spec.run_id,
        "seed": spec.seed,
        "duration_s": stats.pop("duration_s"),
        "stopped_by_range_check": run.stopped_by_range_check,
        **stats,
        "wall_s": time.perf_counter() - t0,
    }


def model_error_pass(stats: list[dict[str, Any]], used: float) -> dict[str, Any]:
    """One pass of covariance matching (pure): the 90th percentile over the runs of their peak moment.

    ``stats``: :func:`run_statistics` of runs made with strain_model_error ``used``; returns the
    pass as ``calibration.json`` lists it (``used``, ``estimate`` >= 0, ``mean`` of the run means).
    """
    est = float(np.quantile([r["strain_model_error_peak"] for r in stats], 0.9))
    return {
        "used": used,
        "estimate": max(0.0, est),
        "mean": float(np.mean([r["strain_model_error_mean"] for r in stats])),
    }


def cluster_peaks(stat: np.ndarray, level: float, rearm: int) -> list[float]:
    """Peaks of the clusters above ``level``, counted as the ukf node's latched detector counts events.

    A cluster starts at a sample above ``level`` while armed and lasts until ``rearm`` samples in a
    row are at or below it (NaN counts as above, as in ``LatchedThreshold``).
    """
    peaks: list[float] = []
    armed, quiet, peak = True, 0, -math.inf
    for s in np.asarray(stat, dtype=float):
        above = not (s <= level)
        if armed:
            if above:
                armed, quiet, peak = False, 0, (math.inf if math.isnan(s) else s)
        elif above:
            quiet, peak = 0, max(peak, math.inf if math.isnan(s) else s)
        else:
            quiet += 1
            if quiet >= rearm:
                armed = True
                peaks.append(peak)
    if not armed:
        peaks.append(peak)
    return peaks


def fit_tail(
    stats: list[np.ndarray], hours: float, rates: tuple[float, ...], rearm: int, confidence: float = 0.9
) -> dict[str, Any]:
    """Levels with ``rates`` (per hour) of latched events, from the exponential tail of the cluster peaks.

    Peaks over threshold (Coles 2001, ch. 4): the m = min(200, clusters / 4) largest cluster peaks
    above u (the (m+1)-th) are exceedances at rate λ_u = m / hours. Both statistics are quadratic
    forms of (nearly) Gaussian innovations, light-tailed, in the Gumbel domain of attraction: the
    generalized Pareto shape ξ is 0 and the excesses are exponential with mean σ. A free ξ fitted
    to a few hundred points only adds variance when extrapolating 10-100x beyond the data (tested:
    ±15 % against ±5 %); it is reported as ``xi_free``. The level of rate r is
    u + σ_c ln(λ_u / r), with σ_c the one-sided ``confidence`` upper bound of σ (2mσ̂/σ ~ χ²_2m),
    so that the rate holds with that confidence; where r is within the data (r ≥ λ_u / 4) the
    empirical level is used.
    """
    from scipy.stats import chi2, genpareto

    pooled = np.concatenate([np.asarray(s, float)[np.isfinite(s)] for s in stats])
    for q in (0.995, 0.99, 0.98, 0.95, 0.9):  # a slow statistic (r(k)) clusters: lower the base level
        base = float(np.quantile(pooled, q))
        peaks = np.sort(np.concatenate([cluster_peaks(s, base, rearm) for s in stats]))[::-1]
        if len(peaks) >= 80:
            break
    out: dict[str, Any] = {
        "hours": hours,
        "base_level": base,
        "base_quantile": q,
        "clusters": int(len(peaks)),
    }
    m = int(min(200, len(peaks) // 4))
    if m < 20:
        top = float(peaks[0]) if len(peaks) else base
        out.update(method="empirical x 1.5 (too few clusters for a tail fit)", u=None, scale=None)
        out["levels"] = {str(r): 1.5 * top for r in rates}
        return out
    u = float(peaks[m])
    exc = peaks[:m] - u
    sigma = float(np.mean(exc))
    sigma_c = 2.0 * m * sigma / float(chi2.ppf(1.0 - confidence, 2 * m))
    xi_free, _, _ = genpareto.fit(exc, floc=0.0)
    rate_u = m / hours
    levels = {}
    for r in rates:
        if r >= rate_u / 4.0:  # within the data: the level exceeded by r * hours clusters
            levels[str(r)] = float(peaks[min(len(peaks) - 1, max(0, round(r * hours) - 1))])
        else:
            levels[str(r)] = u + sigma_c * math.log(rate_u / r)
    out.update(
        method=f"exponential tail of cluster peaks (upper {confidence:.0%} bound of its scale)",
        u=u,
        scale=sigma,
        scale_upper=sigma_c,
        exceedances=m,
        rate_u_per_hour=rate_u,
        xi_free=float(xi_free),
        top_peaks=[float(x) for x in peaks[:5]],
        levels=levels,
    )
    return out


def thresholds_from_statistics(
    stats: list[dict[str, Any]], dt: float, false_alarms_per_hour: float
) -> dict[str, Any]:
    """Thresholds for ``false_alarms_per_hour`` from per-run statistics (pure; :func:`run_statistics`).

    Returns ``hours`` (of data: the runs' ``duration_s``), ``rearm`` (samples: the ukf node's 0.2 s),
    ``tails`` (:func:`fit_tail` per detector), ``thresholds`` (per detector), ``events`` (latched
    events at that threshold in the data itself) and ``price`` (the level of every rate of
    ``PRICE_RATES`` and the target, per detector).
    """
    rearm = max(1, round(0.2 / dt))
    hours = sum(r["duration_s"] for r in stats) / 3600.0
    target = float(false_alarms_per_hour)
    rates = tuple(sorted({target, *PRICE_RATES}, reverse=True))
    present = [d for d in ("nis", "paper", "strain_nis", "momentum") if all(d in r for r in stats)]
    tails = {d: fit_tail([np.asarray(r[d], float) for r in stats], hours, rates, rearm) for d in present}
    thr = {d: float(tails[d]["levels"][str(target)]) for d in tails}
    observed = {
        d: sum(sum(1 for _ in cluster_peaks(np.asarray(r[d], float), thr[d], rearm)) for r in stats)
        for d in tails
    }
    return {
        "hours": hours,
        "rearm": rearm,
        "tails": tails,
        "thresholds": thr,
        "events": observed,
        "price": {d: {str(r): tails[d]["levels"][str(r)] for r in rates} for d in tails},
    }


def calibration_values(thresholds: dict[str, float], strain_model_error: float | None) -> dict[str, Any]:
    """The ukf parameters of a calibration: each detector's threshold, strain_model_error when calibrated."""
    values: dict[str, Any] = {f"{d}_threshold": float(x) for d, x in thresholds.items()}
    if strain_model_error is not None:
        values["strain_model_error"] = float(strain_model_error)
    return values


def calibrate(c: dict[str, Any], out_dir: Path, client: Any, log: Any = print) -> dict[str, Any]:
    """Run the calibration of a campaign on a Dask client; write calibration.yaml/json; return the values."""
    cal = c["calibration"]
    specs = calibration_specs(c)
    measure = cal["strain_model_error"] == "measure"
    sigma: float | None = (
        None if measure or cal["strain_model_error"] is None else float(cal["strain_model_error"])
    )
    passes: list[dict[str, Any]] = []

    def batch(sub: list[RunSpec], s: float | None, what: str) -> list[dict[str, Any]]:
        from dask.distributed import as_completed

        t0 = time.monotonic()
        futs = [
            client.submit(calibration_run, sp, s, key=f"flexarm-cal-{c['name']}-{what}-{sp.run_id}")
            for sp in sub
        ]
        res = []
        for i, f in enumerate(as_completed(futs), 1):
            res.append(f.result())
            log(f"\rcalibration {what}: {i}/{len(sub)} runs  {time.monotonic() - t0:.0f} s   ", end="")
        log("")
        return sorted(res, key=lambda r: r["run_id"])

    if measure:
        sigma = 0.0
        n_meas = min(len(specs), 20)
        for p in range(int(cal["passes"])):
            res = batch(specs[:n_meas], sigma, f"model error pass {p + 1}")
            passes.append(model_error_pass(res, sigma))
            sigma = passes[-1]["estimate"]
    res = batch(specs, sigma, "thresholds")
    th = thresholds_from_statistics(res, float(c["base_dt"]), float(cal["false_alarms_per_hour"]))
    values = calibration_values(th["thresholds"], sigma)
    summary = {
        "campaign": c["name"],
        "runs": len(res),
        "hours": th["hours"],
        "seeds": [r["seed"] for r in res],
        "false_alarms_per_hour_target": float(cal["false_alarms_per_hour"]),
        "parameters": values,
        "model_error_passes": passes,
        "tails": th["tails"],
        "events_at_threshold_in_calibration_runs": th["events"],
        "price": th["price"],
        "range_stops": sum(1 for r in res if r["stopped_by_range_check"]),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / CALIBRATION_JSON).write_text(json.dumps(summary, indent=2))
    write_parameter_file(out_dir / CALIBRATION_YAML, values, summary)
    return summary


def write_parameter_file(
    path: Path, values: dict[str, Any], summary: dict[str, Any], head: str | None = None
) -> None:
    """The calibration as a ROS 2 parameter file of the ukf node, with where it comes from.

    ``head``: the comment lines saying where it comes from (default: the campaign's, from ``summary``).
    """
    if head is None:
        head = (
            f"# flexarm campaign --calibrate: campaign {summary['campaign']}, "
            f"{summary['runs']} collision-free runs\n"
            f"# ({summary['hours'] * 60:.1f} min of motion) of its truth model; thresholds for "
            f"{summary['false_alarms_per_hour_target']:g} false alarm(s) per hour\n"
            "# (exponential tail of the declustered peaks), strain_model_error by covariance matching.\n"
            "# Use: ros2 run flexarm_estimator ukf --ros-args --params-file THIS, or the scenario key\n"
            "# parameter_files: [THIS] (flexarm launch / run / campaign). Details: calibration.json\n"
        )
    doc = {"/**/ukf": {"ros__parameters": {k: float(v) for k, v in values.items()}}}
    path.write_text(head + yaml.safe_dump(doc, sort_keys=True))


def load_calibration(path: Path) -> dict[str, Any]:
    """The ukf parameters of a calibration file written by ``write_parameter_file``."""
    doc = yaml.safe_load(Path(path).read_text())
    return dict(doc["/**/ukf"]["ros__parameters"])

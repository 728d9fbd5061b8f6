# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The false-alarm rate shown, not assumed (issue #25): hours of collision-free motion of the mismatch family.

Runs the shipped ``mismatch`` campaign's family (plant N = 6, E ±10 %, tip masses ±15 %, hub
inertias ±10 %; ``ros2_ws/config/campaigns/mismatch.yaml``) as collision-free runs only: first its
calibration (``--calibrate``: thresholds for one false alarm per hour), then ``--hours`` of
collision-free runs of 3 s on seeds of their own, every detector side by side. Prints per detector
the false alarms, the rate per hour with its exact 95 % interval (two-sided Garwood, as the
campaign report gives it) and the one-sided 95 % upper bound, and the wall time.

Zero events in h hours bound the rate at 3.69 / h per hour (two-sided 95 %) and 3.00 / h
(one-sided): 3.7 h (the default) is what "≤ 1 per hour at 95 %" needs with no event. Takes 29 min
on 2 cores (measured: 1731 s with the calibration): ``make bench-false-alarms`` or
``python bench/bench_false_alarms.py [--hours H] [--workers N] [--out DIR]``; an interrupted run is
finished with ``--out DIR --resume``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml
from scipy.stats import chi2

ROOT = Path(__file__).resolve().parents[1]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
CAMPAIGN = ROOT / "ros2_ws" / "config" / "campaigns" / "mismatch.yaml"


def main() -> int:
    """Run the collision-free campaign and print the rates; exit with the campaign's exit code."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=3.7, help="hours of collision-free runs (default 3.7)")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores)")
    ap.add_argument("--out", type=Path, default=None, help="campaign directory (default: a temporary one)")
    ap.add_argument("--resume", action="store_true", help="finish an interrupted run in --out")
    args = ap.parse_args()
    c = yaml.safe_load(CAMPAIGN.read_text())
    duration = 3.0
    free = max(1, math.ceil(args.hours * 3600.0 / duration))
    c.update(name="false-alarms", runs=0, collision_free_runs=free, duration=duration)
    c["obstacles"] = dict(c.get("obstacles") or {}, runs=0)
    tmp = Path(tempfile.mkdtemp(prefix="flexarm-bench-false-alarms-"))
    out = args.out or tmp / "out"
    spec = tmp / "campaign.yaml"
    spec.write_text(yaml.safe_dump(c, sort_keys=False))
    cmd = [sys.executable, str(FLEXARM), "campaign", str(spec), "--out", str(out), "--calibrate"]
    if args.workers:
        cmd += ["--workers", str(args.workers)]
    if args.resume:
        cmd.append("--resume")
    print(f"campaign: {free} collision-free runs of {duration:g} s ({free * duration / 3600:.2f} h) -> {out}")
    t0 = time.monotonic()
    rc = subprocess.call(cmd, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    wall = time.monotonic() - t0
    if rc != 0 or not (out / "summary.json").is_file():
        print(f"flexarm campaign exited {rc}", file=sys.stderr)
        return rc
    cal = json.loads((out / "calibration.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    print(f"calibration: {cal['runs']} runs ({60 * cal['hours']:.1f} min), parameters {cal['parameters']}")
    print(f"wall time: {wall:.0f} s (calibration included), {(free * duration) / wall:.2f} x real time")
    for d, s in summary.items():
        n, h = int(s["false_alarms"]), float(s["collision_free_hours"])
        lo, hi = s["false_alarms_per_hour_95"]
        one_sided = float(chi2.ppf(0.95, 2 * n + 2) / 2.0) / h
        shows = "shows" if hi <= 1.0 else "does not show"
        print(
            f"{d:10s} threshold {s['threshold']:.6g}: {n} false alarm(s) in {h:.3f} h -> "
            f"{n / h:.3g} per hour, 95 % interval {lo:.3g}-{hi:.3g} (one-sided upper {one_sided:.3g}); "
            f"{shows} <= 1 per hour at 95 %"
        )
    print(f"report: {out / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Campaign throughput (issue #11 target: >= 1000 runs of 3 s in <= 15 min on 2 cores, embedded cluster).

Runs the shipped ``mismatch`` campaign (plant N = 6, E ±5 %, tip masses ±10 %) with ``--runs``
hit runs and a tenth as many collision-free runs (default 1000 in all) on the LocalCluster,
with ``--calibrate`` unless ``--no-calibrate``, and prints the wall time, runs per minute, the
per-run wall-time distribution and the campaign's headline figures. Not part of ``make bench``
by default (it takes ~15 min): ``python bench/bench_campaign.py [--runs N] [--out DIR]``, or
``make bench-campaign``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
CAMPAIGN = ROOT / "ros2_ws" / "config" / "campaigns" / "mismatch.yaml"


def main() -> int:
    """Run the campaign and print its figures; exit with the campaign's exit code."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="runs in all (hit runs + a tenth collision-free)")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: cores)")
    ap.add_argument("--out", type=Path, default=None, help="campaign directory (default: a temporary one)")
    ap.add_argument("--no-calibrate", action="store_true", help="skip the calibration")
    args = ap.parse_args()
    free = max(1, args.runs // 11)
    c = yaml.safe_load(CAMPAIGN.read_text())
    c.update(name=f"bench-{args.runs}", runs=args.runs - free, collision_free_runs=free)
    tmp = Path(tempfile.mkdtemp(prefix="flexarm-bench-campaign-"))
    out = args.out or tmp / "out"
    spec = tmp / "campaign.yaml"
    spec.write_text(yaml.safe_dump(c, sort_keys=False))
    cmd = [sys.executable, str(FLEXARM), "campaign", str(spec), "--out", str(out)]
    if args.workers:
        cmd += ["--workers", str(args.workers)]
    if not args.no_calibrate:
        cmd.append("--calibrate")
    hits = args.runs - free
    print(f"campaign: {args.runs} runs ({hits} hits, {free} collision-free) of mismatch.yaml -> {out}")
    t0 = time.monotonic()
    rc = subprocess.call(cmd, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    wall = time.monotonic() - t0
    res = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()] if rc == 0 else []
    if (out / "calibration.json").is_file():
        cal = json.loads((out / "calibration.json").read_text())
        print(f"calibration: {cal['runs']} runs, parameters {cal['parameters']}")
    if res:
        w = np.array([r["wall_s"] for r in res])
        sim_s = sum(r.get("duration_s", 0.0) for r in res)
        print(f"wall time: {wall:.0f} s in all ({len(res)} runs, {60 * len(res) / wall:.0f} runs/min)")
        print(f"per run (one worker): p50 {np.median(w):.2f} s, p95 {np.percentile(w, 95):.2f} s")
        print(f"simulated {sim_s:.0f} s: {sim_s / w.sum():.2f} x real time per core")
        summary = json.loads((out / "summary.json").read_text())
        for d, s in summary.items():
            keys = ("detection_rate", "false_alarms_per_hour", "link_accuracy", "position_error_m_p50")
            keys += ("impulse_error_rel_p50", "hold_error_mm_p95", "smallest_detectable_impulse_Ns")
            print(f"{d}: " + ", ".join(f"{k} {s[k]}" for k in keys))
    print(f"report: {out / 'report.md'} (the wall time includes the calibration)")
    return rc


if __name__ == "__main__":
    sys.exit(main())

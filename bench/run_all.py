# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""`make bench`: run every benchmark script in turn and print their figures.

``python bench/run_all.py --json FILE`` also writes the figures the scripts report (their
``BENCH_JSON {...}`` lines) to FILE as one JSON object, among them the keys of issue #13:
``ukf_step_us_median``, ``ukf_speedup_vs_filterpy``, ``ring_floor_us``, ``lockstep_separate_rtf``,
``lockstep_container_rtf``, ``realtime_container_on_time_pct``, ``realtime_container_latency_us_p99``,
``realtime_separate_on_time_pct``, ``bare_thread_late_pct``, ``bare_thread_on_time_pct``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ORDER = ["bench_sim.py", "bench_ukf.py", "bench_controller.py", "bench_graph.py", "bench_container.py"]
MARK = "BENCH_JSON "


def main() -> int:
    """Run the benchmarks; return non-zero if any script failed to run."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="FILE", help="also write the figures to FILE (JSON)")
    ap.add_argument("--only", nargs="+", metavar="SCRIPT", help="run only these scripts")
    a = ap.parse_args()
    figures: dict[str, float] = {"cpu_count": float(os.cpu_count() or 0)}
    failed = []
    for name in a.only or ORDER:
        script = HERE / name
        print(f"\n===== {name} =====", flush=True)
        if not script.exists():
            print(f"(missing: {script})")
            failed.append(name)
            continue
        t0 = time.monotonic()
        proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        for line in proc.stdout:  # print as it comes; keep the figures
            if line.startswith(MARK):
                figures.update(json.loads(line[len(MARK) :]))
            else:
                print(line, end="", flush=True)
        rc = proc.wait()
        print(f"----- {name}: exit {rc}, {time.monotonic() - t0:.1f} s", flush=True)
        if rc != 0:
            failed.append(name)
    if failed:
        print(f"\nbenchmarks that failed to run: {', '.join(failed)}")
    if a.json:
        Path(a.json).write_text(json.dumps(figures, indent=2, sort_keys=True) + "\n")
        print(f"\nfigures: {a.json}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

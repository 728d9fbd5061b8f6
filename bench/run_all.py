# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""`make bench`: run every benchmark script in turn and print their figures."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ORDER = ["bench_sim.py", "bench_ukf.py", "bench_controller.py", "bench_graph.py"]


def main() -> int:
    """Run the benchmarks; return non-zero if any script failed to run."""
    failed = []
    for name in ORDER:
        script = HERE / name
        print(f"\n===== {name} =====", flush=True)
        if not script.exists():
            print(f"(missing: {script})")
            failed.append(name)
            continue
        t0 = time.monotonic()
        rc = subprocess.call([sys.executable, str(script)])
        print(f"----- {name}: exit {rc}, {time.monotonic() - t0:.1f} s", flush=True)
        if rc != 0:
            failed.append(name)
    if failed:
        print(f"\nbenchmarks that failed to run: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

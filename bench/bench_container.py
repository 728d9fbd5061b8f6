# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Loop-container benchmark (issue #13): lockstep real-time factor and realtime timeliness, recorded.

Runs ``flexarm launch paper_collision --container --record`` in lockstep and in realtime mode and
prints, from the launcher's summary (its ``loop:`` line is the container's own figures):

- lockstep: the launcher's real-time factor (plant start to the container's exit, the telemetry
  process's publishing and recording to the end included) and the loop's own (cycles back to back
  while the telemetry process records beside);
- realtime: the share of periods whose torque was written within the period, the read -> write
  latency p99, the wake-up lateness p99;
- the floor, in the same run, right after the realtime run: a bare thread on the container's
  schedule (``loop_timing.bare_thread_floor``) that does nothing, its share of wake-ups more than
  0.5 ms late, and its share of periods in which it would have served its sample in time (woken
  early enough for the container's median read -> write latency to end inside the period).

This machine's timer is noisy from day to day: compare the container with the floor of the same run.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "ros2_ws" / "tools"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_graph import emit, run  # noqa: E402 - the same launch runner and figure lines


def launch(extra: list[str], bag: Path) -> dict[str, float]:
    """Run one container launch (bench_graph's runner); return the launcher's and the loop's figures."""
    launcher_rtf, out = run(["--container", *extra], bag)
    loop = next((ln for ln in out.splitlines() if ln.startswith("loop: ")), "")

    def num(pattern: str, text: str) -> float:
        m = re.search(pattern, text)
        return float(m.group(1)) if m else float("nan")

    return {
        "launcher_rtf": launcher_rtf,
        "loop_rtf": num(r"real-time factor ([0-9.]+)\)", loop),
        "p50": num(r"latency p50 ([0-9.]+) us", loop),
        "p99": num(r"p99 ([0-9.]+) us, max", loop),
        "on_time": num(r"\(([0-9.]+) % on time\)", loop),
        "wake_p99": num(r"wake-up lateness p99 ([0-9.]+) us", loop),
        "line": loop,  # type: ignore[dict-item]
    }


def main() -> int:
    """Print the figures."""
    from flexarm_launch.loop_timing import bare_thread_floor

    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        lock = launch([], Path(tmp) / "lockstep")
        print(
            f"{'lockstep, container, recorded':34s} real-time factor {lock['launcher_rtf']:.2f} "
            f"(launcher: start to exit, telemetry included), loop alone {lock['loop_rtf']:.2f}  (target >= 2)"
        )
        print(f"{'':34s} {lock['line']}")
        emit(lockstep_container_rtf=lock["launcher_rtf"], lockstep_container_loop_rtf=lock["loop_rtf"])
        rt = launch(["--mode", "realtime"], Path(tmp) / "realtime")
    floor = bare_thread_floor(1_000_000, 3000, work_ns=int(rt["p50"] * 1e3) if rt["p50"] == rt["p50"] else 0)
    print(
        f"{'realtime, container, recorded':34s} {rt['on_time']:.2f} % of periods written in time, "
        f"read->write p99 {rt['p99']:.0f} us, wake-up lateness p99 {rt['wake_p99']:.0f} us  "
        f"(target >= 99 %, p99 <= 500 us; within 1 point of the floor where the floor is < 99 %)"
    )
    print(f"{'':34s} {rt['line']}")
    print(
        f"{'floor: bare thread, same schedule':34s} {floor['late_pct']:.2f} % of wake-ups > 0.5 ms late, "
        f"{floor['on_time_pct']:.2f} % of periods it would have served in time "
        f"(with the container's median latency {rt['p50']:.0f} us)"
    )
    emit(
        realtime_container_on_time_pct=rt["on_time"],
        realtime_container_latency_us_p99=rt["p99"],
        bare_thread_late_pct=floor["late_pct"],
        bare_thread_on_time_pct=floor["on_time_pct"],
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

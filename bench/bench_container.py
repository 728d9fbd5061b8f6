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
  schedule (``loop_timing.bare_thread_floor``, on the same CPU alone and waiting the same way as
  the container's loop) that does nothing, its share of wake-ups more than
  0.5 ms late, and its share of periods in which it would have served its sample in time (woken
  early enough for the container's median read -> write latency to end inside the period).

This machine's timer is noisy from day to day: compare the container with the floor of the same run.
Each mode runs ``FLEXARM_BENCH_RUNS`` times (default 3); the figures are the medians, with the range.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import time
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


#: Runs of each mode: this machine's speed changes from minute to minute (a virtual machine on a
#: shared host: the same run took 1.44 s and 2.44 s ten minutes apart), so one run proves little;
#: the figures are the median of the runs, printed with their range.
RUNS = int(os.environ.get("FLEXARM_BENCH_RUNS", "3"))


def _median(xs: list[float]) -> float:
    s = sorted(xs)
    return s[len(s) // 2] if len(s) % 2 else 0.5 * (s[len(s) // 2 - 1] + s[len(s) // 2])


def _spread(runs: list[dict[str, float]], key: str, fmt: str = ".2f") -> str:
    xs = [r[key] for r in runs]
    return f"{_median(xs):{fmt}} (runs {min(xs):{fmt}}-{max(xs):{fmt}})"


def speed_probe() -> float:
    """Time in ms of a fixed pure-Python loop (best of 5): how fast this machine runs Python now.

    The container's loop is Python, so its figures follow this VM's speed, which changes from
    hour to hour; printed before and after the runs so that runs of different hours compare.
    """
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        acc = 0
        for i in range(200_000):
            acc += i * i % 7
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def main() -> int:
    """Print the figures (median of RUNS runs per mode, with the range)."""
    from flexarm_launch.loop_timing import bare_thread_floor
    from flexarm_sim.realtime import plan_loop_cpu

    placement = plan_loop_cpu("auto")  # what `flexarm launch --container --mode realtime` plans

    probe = speed_probe()
    print(
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}, {RUNS} runs per mode; "
        f"speed probe {probe:.1f} ms (a fixed Python loop: lower is faster)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        locks = [launch([], Path(tmp) / f"lockstep{i}") for i in range(RUNS)]
        print(
            f"{'lockstep, container, recorded':34s} real-time factor {_spread(locks, 'launcher_rtf')} "
            f"(launcher: start to exit, telemetry included), loop alone {_spread(locks, 'loop_rtf')}"
            "  (target >= 2)"
        )
        print(f"{'':34s} {locks[-1]['line']}")
        emit(
            lockstep_container_rtf=_median([r["launcher_rtf"] for r in locks]),
            lockstep_container_loop_rtf=_median([r["loop_rtf"] for r in locks]),
        )
        rts, floors = [], []
        for i in range(RUNS):  # each realtime run with its floor right after it
            rt = launch(["--mode", "realtime"], Path(tmp) / f"realtime{i}")
            work = int(rt["p50"] * 1e3) if rt["p50"] == rt["p50"] else 0
            rts.append(rt)
            # the floor as the container's loop: the same CPU alone, the same waiting, no SCHED_FIFO
            # where the container had none (prepare_loop_thread decides both the same way)
            floors.append(bare_thread_floor(1_000_000, 3000, work_ns=work, priority=50, placement=placement))
    print(
        f"{'realtime, container, recorded':34s} {_spread(rts, 'on_time')} % of periods written in time, "
        f"read->write p99 {_spread(rts, 'p99', '.0f')} us, wake-up lateness p99 "
        f"{_spread(rts, 'wake_p99', '.0f')} us  "
        f"(target >= 99 %, p99 <= 500 us; within 1 point of the floor where the floor is < 99 %)"
    )
    print(f"{'':34s} {rts[-1]['line']}")
    print(f"{'':34s} floor's loop thread: {floors[-1]['setup']}")
    print(
        f"{'floor: bare thread, same schedule':34s} {_spread(floors, 'late_pct')} % of wake-ups > 0.5 ms "
        f"late, {_spread(floors, 'on_time_pct')} % of periods it would have served in time "
        f"(with each run's median latency, {_spread(rts, 'p50', '.0f')} us)"
    )
    probe_end = speed_probe()
    print(f"{'speed probe after the runs':34s} {probe_end:.1f} ms")
    emit(
        speed_probe_ms=_median([probe, probe_end]),
        realtime_container_on_time_pct=_median([r["on_time"] for r in rts]),
        realtime_container_latency_us_p99=_median([r["p99"] for r in rts]),
        bare_thread_late_pct=_median([f["late_pct"] for f in floors]),
        bare_thread_on_time_pct=_median([f["on_time_pct"] for f in floors]),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

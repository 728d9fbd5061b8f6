# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Graph benchmark (issue #6): real-time factor of `paper_collision` and realtime-mode timeliness.

Prints, for the 3 s paper_collision scenario recorded to a bag:
- lockstep as separate processes and with --compose: wall time of the run and the
  real-time factor (simulated s / wall s, measured between plant start and plant end
  by the launcher);
- realtime mode: the share of samples whose torque command arrived before the
  next sample (1 - missing / intervals, from the plant's counters in the last
  ground_truth message);
- the same separate run without the CPU wake-up latency request (``--cpu-latency-us none``);
- the separate run's CPU time per sample of each process (plant, ukf, smc, recorder) and the
  bound that sets on the wall time per sample (their sum over the cores);
- the floor of any lockstep loop across three processes on this machine: a ring of
  empty callbacks (``ring_floor.py``), and the same with 50 us of work per node
  (about what plant, ukf and smc compute per sample); and the wake-up lateness of a bare
  Python thread on 1 ms deadlines. The ring floors are measured under the CPU wake-up latency
  request (0 us) the launcher holds for its separate runs, so both sides see the same CPUs.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
SCEN = ROOT / "ros2_ws" / "config" / "scenarios" / "paper_collision.yaml"


def emit(**figures: float) -> None:
    """One ``BENCH_JSON {...}`` line: what ``bench/run_all.py --json`` collects."""
    import json

    print("BENCH_JSON " + json.dumps(figures), flush=True)


def run(
    extra: list[str], bag: Path, ok: tuple[int, ...] = (0,), env_extra: dict[str, str] | None = None
) -> tuple[float, str]:
    """Run one launch; return its real-time factor and output (exit codes ``ok`` accepted)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="45", **(env_extra or {}))
    res = subprocess.run(
        [sys.executable, str(FLEXARM), "launch", str(SCEN), "--record", str(bag), *extra],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    if res.returncode not in ok:
        raise SystemExit(f"launch {extra} failed ({res.returncode}):\n{res.stdout}\n{res.stderr}")
    m = re.search(r"real-time factor ([0-9.]+)", res.stdout)
    return (float(m.group(1)) if m else float("nan")), res.stdout + "\n" + res.stderr


def last_counters(bag: Path) -> tuple[int, int, int]:
    """(samples, late, missing) from the last ground_truth message."""
    from rosbags.highlevel import AnyReader

    last = None
    n = 0
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic.endswith("/ground_truth")]
        for conn, _, raw in reader.messages(connections=conns):
            last = reader.deserialize(raw, conn.msgtype)
            n += 1
    return n, int(last.late_commands), int(last.missing_commands)


def cpu_bound(cpu_dir: Path, samples: int) -> None:
    """Print each process's CPU time per sample of the separate run and the bound it sets.

    However well the processes overlap, a sample cannot take less wall time than their CPU
    time per sample summed, divided by the cores: that is the lower bound printed, against the
    issue's target (1.5x the ring floor).
    """
    per: dict[str, float] = {}
    for f in sorted(cpu_dir.glob("*.cpu")):
        user, system, _wall = (float(x) for x in f.read_text().split())
        per[f.name.split(".")[0].removeprefix("flexarm_")] = 1e6 * (user + system) / samples
    if not per:
        print(f"{'':32s} (no CPU times were written)")
        return
    cores = os.cpu_count() or 1
    total = sum(per.values())
    parts = ", ".join(f"{k} {v:.0f}" for k, v in per.items())
    print(
        f"{'':32s} CPU per sample (us): {parts}; sum {total:.0f} us / {cores} cores = at least "
        f"{total / cores:.0f} us per sample, whatever the overlap"
    )
    emit(lockstep_separate_cpu_us_per_sample=total, lockstep_separate_cpu_bound_us=total / cores)


def main() -> int:
    """Print the figures."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from flexarm_sim.realtime import CpuLatencyRequest
    from ring_floor import measure, timer_floor

    # the floors under the request the launcher holds for its separate runs (--cpu-latency-us auto)
    with CpuLatencyRequest(0) as wakeup:
        print(f"{'floors and separate runs':32s} {wakeup.note}")
        floor = measure()
        floor_busy = measure(busy_us=50.0)
    emit(ring_floor_us=float(floor), ring_floor_busy_us=float(floor_busy))
    print(
        f"{'floor: 3-process ring':32s} {floor:.0f} us per loop with empty callbacks (real-time factor "
        f"<= {1000.0 / floor:.2f} at 1 ms), {floor_busy:.0f} us with 50 us of work per node "
        f"(<= {1000.0 / floor_busy:.2f})"
    )
    med, p99, share = timer_floor()
    print(
        f"{'floor: bare 1 kHz thread':32s} wake-up lateness median {med:.0f} us, p99 {p99:.0f} us, "
        f"{100 * share:.1f} % more than 0.5 ms late (a realtime loop cannot be more punctual)"
    )
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cpu_dir = tmp / "cpu"
        runs = (
            ("lockstep, separate processes", []),
            ("lockstep, separate, no latency", ["--cpu-latency-us", "none"]),
            ("lockstep, --compose", ["--compose"]),
        )
        for label, extra in runs:
            # the separate run also writes each process's CPU time of its spin (FLEXARM_PROFILE=cpu:
            # os.times around it, no profiler), for the bound below
            env_extra = {} if extra else {"FLEXARM_PROFILE_DIR": str(cpu_dir), "FLEXARM_PROFILE": "cpu"}
            rtf, _ = run(extra, tmp / label.replace(" ", "_").replace(",", ""), env_extra=env_extra)
            if extra[:1] == ["--cpu-latency-us"]:  # the same graph without the launcher's wake-up request
                print(f"{label:32s} real-time factor {rtf:.2f}  (--cpu-latency-us none: idle CPUs halt)")
                emit(lockstep_separate_rtf_no_latency_request=rtf)
                continue
            print(f"{label:32s} real-time factor {rtf:.2f}  (target >= 1 for separate processes)")
            emit(**{"lockstep_separate_rtf" if not extra else "lockstep_compose_rtf": rtf})
            if not extra:  # per sample against the ring floor (issue #13: within 1.5x of it)
                per_sample = 1000.0 / rtf if rtf > 0 else float("nan")
                print(f"{'':32s} {per_sample:.0f} us per sample = {per_sample / floor:.2f} x the ring floor")
                emit(
                    lockstep_separate_us_per_sample=per_sample,
                    lockstep_separate_vs_ring_floor=per_sample / floor,
                )
                cpu_bound(cpu_dir, samples=3001)  # paper_collision: 3 s at 1 kHz, k = 0..3000
        bag = tmp / "realtime"
        # the separate graph does not close the loop in real time here: the plant holds stale
        # torques, the arm is thrown and the range check may stop the run (exit 4); the figure
        # is the share of the samples up to there
        from flexarm_sim import exit_codes

        rtf, out = run(["--mode", "realtime"], bag, ok=(0, exit_codes.RANGE_STOP))
        if "stopped by the plant's range check" in out:
            print(f"{'':32s} (the range check stopped the run: the arm was thrown)")
        n, late, missing = last_counters(bag)
        # a sample interval whose new command had not arrived at its deadline is "missing" (the plant
        # held the previous torque); "late" counts commands that arrived after their interval began
        on_time = 1.0 - missing / max(1, n - 1)
        emit(realtime_separate_on_time_pct=100.0 * on_time)
        print(
            f"{'realtime, separate processes':32s} samples {n}, late {late}, missing {missing}, "
            f"on time {100 * on_time:.2f} %  (target >= 99 %)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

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
- the floor of any lockstep loop across three processes on this machine: a ring of
  empty callbacks (``ring_floor.py``), and the same with 50 us of work per node
  (about what plant, ukf and smc compute per sample); and the wake-up lateness of a bare
  Python thread on 1 ms deadlines.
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


def run(extra: list[str], bag: Path, ok: tuple[int, ...] = (0,)) -> tuple[float, str]:
    """Run one launch; return its real-time factor and output (exit codes ``ok`` accepted)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="45")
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


def main() -> int:
    """Print the figures."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from ring_floor import measure, timer_floor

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
        for label, extra in (("lockstep, separate processes", []), ("lockstep, --compose", ["--compose"])):
            rtf, _ = run(extra, tmp / label.replace(" ", "_").replace(",", ""))
            print(f"{label:32s} real-time factor {rtf:.2f}  (target >= 1 for separate processes)")
            emit(**{"lockstep_separate_rtf" if not extra else "lockstep_compose_rtf": rtf})
            if not extra:  # per sample against the ring floor (issue #13: within 1.5x of it)
                per_sample = 1000.0 / rtf if rtf > 0 else float("nan")
                print(f"{'':32s} {per_sample:.0f} us per sample = {per_sample / floor:.2f} x the ring floor")
                emit(
                    lockstep_separate_us_per_sample=per_sample,
                    lockstep_separate_vs_ring_floor=per_sample / floor,
                )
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

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Lockstep and realtime scheduling (flexarm_sim.scheduler) of a fake driver; the command rules.

Off-grid stamps, stale transient-local history of an earlier run, old and future stamps,
safe_stop, the command timeout, the end of a run, driver faults; realtime holds, late and
missing commands. No ROS.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from flexarm_sim.hardware import GRID_TOLERANCE_NS, OutOfRange, Sample
from flexarm_sim.hardware.fake import FakeDriver
from flexarm_sim.scheduler import LockstepScheduler, RealtimeScheduler, SchedulerHooks

DT = 1_000_000


class Host:
    """The node's part: keeps what the scheduler hands out, warns and reports."""

    def __init__(self) -> None:
        self.samples: list[Sample] = []
        self.warnings: list[tuple[str, str]] = []
        self.faults: list[Exception] = []
        self.summary: str | None = None
        self.answer: Any = None  # called with each sample (realtime tests answer from the loop)

    def publish(self, s: Sample) -> None:
        self.samples.append(s)
        if self.answer is not None:
            self.answer(s)

    def hooks(self) -> SchedulerHooks:
        return SchedulerHooks(
            publish=self.publish,
            warn=lambda key, text: self.warnings.append((key, text)),
            fault=self.faults.append,
            finished=lambda text: setattr(self, "summary", text),
        )

    def keys(self) -> list[str]:
        return [k for k, _ in self.warnings]


def driver(t0_ns: int = 0, dt_ns: int = DT, **kw: Any) -> FakeDriver:
    d = FakeDriver(**kw)
    d.configure({"dt_ns": dt_ns, "t0_ns": t0_ns})
    return d


def lockstep(
    last_k: int = 5, t0_ns: int = 0, timeout: float = 5.0, **kw: Any
) -> tuple[Any, FakeDriver, Host]:
    d, h = driver(t0_ns, **kw), Host()
    return LockstepScheduler(d, last_k, timeout, h.hooks()), d, h


def f(k: int) -> np.ndarray:
    return np.array([0.01 * (k + 1), -0.01 * (k + 1)])


# --- lockstep ---------------------------------------------------------------------------------


def test_lockstep_writes_each_samples_command_and_finishes() -> None:
    s, d, h = lockstep(last_k=5)
    s.start()
    s.start()  # once
    for k in range(6):
        assert [x.stamp_ns for x in h.samples] == [j * DT for j in range(k + 1)]
        s.on_command(k * DT, f(k))
    # samples 0..5 out, commands 0..4 written; the answer to the last sample ends the run
    assert [w[0] for w in d.writes] == [k * DT for k in range(5)]
    assert all(np.array_equal(h.samples[k + 1].torque, f(k)) for k in range(5))
    assert s.done and h.summary is not None
    assert "commands rejected 0, late 0, missing 0, safe_stop 0" in h.summary
    s.on_command(5 * DT, f(5))  # after the end: ignored, nothing counted
    assert s.counters.rejected == 0 and h.warnings == []


def test_lockstep_any_clock_origin() -> None:
    t0 = 10**15  # a driver clock at 10^6 s
    s, d, h = lockstep(last_k=3, t0_ns=t0)
    s.start()
    for k in range(3):
        s.on_command(t0 + k * DT, f(k))
    assert [w[0] for w in d.writes] == [t0 + k * DT for k in range(3)] and s.counters.rejected == 0
    s.on_command(t0 - DT, f(0))  # before the driver's first sample: stale
    assert s.counters.reasons == {"stale": 1}


def test_lockstep_off_grid_stamps_are_rejected_near_grid_ones_taken() -> None:
    s, d, h = lockstep()
    s.start()
    s.on_command(GRID_TOLERANCE_NS + 1, f(0))  # 1.001 µs after t_0
    s.on_command(DT // 2, f(0))
    assert s.counters.reasons == {"off_grid": 2} and d.writes == []
    assert h.keys() == ["off_grid", "off_grid"] and "not on the sample grid" in h.warnings[0][1]
    s.on_command(GRID_TOLERANCE_NS, f(0))  # within the tolerance: the command of sample 0
    assert [w[0] for w in d.writes] == [0]  # written with the sample's own stamp
    assert s.counters.rejected == 2 and len(h.samples) == 2


def test_lockstep_old_future_nonfinite_and_then_the_real_command() -> None:
    s, d, h = lockstep(last_k=20)
    s.start()
    for k in range(10):
        s.on_command(k * DT, f(k))
    s.reject("nonfinite", "torque_command: non-finite")  # (the node checks the payload)
    s.reject("malformed", "torque_command: malformed")
    s.on_command(9 * DT, f(9))  # old: sample 9 has its command
    s.on_command(11 * DT, f(11))  # future: sample 11 not published
    s.on_command(10 * DT, f(10))
    assert s.counters.reasons == {"nonfinite": 1, "malformed": 1, "old": 1, "stale": 1}
    assert s.counters.rejected == 4 and len(d.writes) == 11
    assert "waiting for t_k = 0.010000000 s (k = 10)" in h.warnings[2][1]
    assert "not published yet" in h.warnings[3][1] and "(rejected 4 so far)" in h.warnings[3][1]


def test_late_joining_driver_ignores_an_earlier_runs_history() -> None:
    """Transient local, keep last 1000: a new driver gets up to 1 s of an earlier run's commands."""
    history = [(k * DT, np.full(2, 9.9)) for k in range(1000)]  # from a run that used the same clock
    s, d, h = lockstep(last_k=50)
    for stamp, tq in history[:400]:  # delivered before the first sample: none of them is an answer
        s.on_command(stamp, tq)
    assert s.counters.reasons == {"stale": 400} and not s.started
    s.start()
    for stamp, tq in history[401:]:  # the rest delivered after sample 0: stamped for samples not out
        s.on_command(stamp, tq)
    assert s.counters.reasons == {"stale": 999} and d.writes == []
    for k in range(50):  # then the controller answers this run's samples
        s.on_command(k * DT, f(k))
    assert [w[0] for w in d.writes] == [k * DT for k in range(50)]
    assert all(np.array_equal(w[1], f(k)) for k, w in enumerate(d.writes))  # never 9.9
    assert h.keys() == ["stale"] * 999  # (the node throttles them per reason)
    assert "received before the first sample" in h.warnings[0][1]


def test_lockstep_safe_stop_is_never_a_samples_command() -> None:
    s, d, h = lockstep()
    s.on_command(0, np.zeros(2), safe_stop=True)  # before the first sample: stale like any other
    s.start()
    s.on_command(0, np.zeros(2), safe_stop=True)
    s.on_command(7 * DT, np.zeros(2), safe_stop=True)  # its stamp is no sample's
    assert s.counters.safe_stops == 2 and s.counters.reasons == {"stale": 1} and d.writes == []
    s.on_command(0, f(0))
    assert len(d.writes) == 1 and "safe_stop 2" in s.summary()


def test_lockstep_command_timeout_and_the_grace_after_the_last_sample() -> None:
    s, d, h = lockstep(last_k=2, timeout=0.05)
    assert s.poll() is None  # not started
    s.start()
    assert s.poll() is None
    time.sleep(0.06)
    text = s.poll()
    assert text is not None and "command_timeout = 0.05 s" in text and "k = 0" in text
    s2, d2, h2 = lockstep(last_k=2, timeout=0.05)
    s2.start()
    s2.on_command(0, f(0))
    s2.on_command(DT, f(1))  # the last sample is out; its answer never comes
    assert s2.finishing and not s2.done
    time.sleep(0.06)
    assert s2.poll() is None and s2.done and h2.summary and "done: samples 0..2" in h2.summary


def test_lockstep_driver_fault_halts() -> None:
    s, d, h = lockstep(fail_at=(2, OutOfRange("state not finite in the step from k = 2")))
    s.start()
    for k in range(4):
        s.on_command(k * DT, f(k))
    assert len(h.samples) == 3 and s.halted and isinstance(h.faults[0], OutOfRange)
    assert len(h.faults) == 1 and s.counters.rejected == 0  # commands after the halt: ignored


# --- realtime ---------------------------------------------------------------------------------

RT_DT = 4_000_000  # 4 ms: room for a loaded test machine


def realtime(last_k: int, answer: Any) -> tuple[RealtimeScheduler, FakeDriver, Host]:
    d, h = driver(dt_ns=RT_DT), Host()
    s = RealtimeScheduler(d, last_k, h.hooks(), linger=0.0)
    h.answer = lambda sample: answer(s, sample)
    return s, d, h


def run(s: RealtimeScheduler, h: Host, timeout: float = 10.0) -> None:
    s.start()
    end = time.monotonic() + timeout
    while not s.done and not h.faults and time.monotonic() < end:
        time.sleep(0.01)
    s.stop()
    assert s.done, h.faults


def test_realtime_answer_in_time_applies_from_the_next_step() -> None:
    def answer(s: RealtimeScheduler, sample: Sample) -> None:
        k = sample.stamp_ns // RT_DT
        s.on_command(sample.stamp_ns, f(k))  # at once: before the next deadline

    s, d, h = realtime(30, answer)
    run(s, h)
    assert [x.stamp_ns for x in h.samples] == [k * RT_DT for k in range(31)]
    # the command from y(j) acts over step j+1: written at t_{j+1} with the sample's stamp
    assert [w[0] for w in d.writes] == [k * RT_DT for k in range(30)]
    assert np.array_equal(d.writes[0][1], [0.0, 0.0])
    assert all(np.array_equal(d.writes[k][1], f(k - 1)) for k in range(1, 30))
    c = s.counters
    assert (c.rejected, c.late, c.missing) == (0, 0, 0), h.warnings
    assert h.summary and "wake-up lateness" in h.summary
    assert s.lateness.shape == (31,) and s.lateness.min() >= 0.0


def test_realtime_late_commands_are_counted_and_the_newest_is_held() -> None:
    def answer(s: RealtimeScheduler, sample: Sample) -> None:
        k = sample.stamp_ns // RT_DT
        if k >= 1:  # answer sample k-1 only when sample k is out: its step k has begun
            s.on_command((k - 1) * RT_DT, f(k - 1))

    s, d, h = realtime(20, answer)
    run(s, h)
    c = s.counters
    # steps 1..19 all began without their command: missing; commands 0..18 arrived late
    assert (c.late, c.missing, c.rejected) == (19, 19, 0)
    assert "late" in h.keys()
    # zero-order hold: step k runs on command k-2 (the newest there is)
    assert all(np.array_equal(d.writes[k][1], f(k - 2)) for k in range(2, 20))


def test_realtime_rules_safe_stop_held_stale_and_off_grid() -> None:
    def answer(s: RealtimeScheduler, sample: Sample) -> None:
        k = sample.stamp_ns // RT_DT
        if k == 3:
            s.on_command(3 * RT_DT + RT_DT // 3, f(3))  # off the grid
            s.on_command(5 * RT_DT, f(5))  # not published yet
            s.on_command(3 * RT_DT, np.array([7.0, 7.0]), safe_stop=True)
        elif k < 3 or k > 6:
            s.on_command(sample.stamp_ns, f(k))

    s, d, h = realtime(10, answer)
    s.on_command(0, f(0))  # before the first sample: stale
    run(s, h)
    c = s.counters
    assert c.reasons == {"stale": 2, "off_grid": 1} and c.safe_stops == 1
    # the safe stop is held from step 4 on until a real command (from y(7)) replaces it at step 8
    held = [k for k, w in enumerate(d.writes) if np.array_equal(w[1], [7.0, 7.0])]
    assert held == [4, 5, 6, 7]
    assert c.missing == 4  # steps 4..7 began without a real command of their sample


@pytest.mark.parametrize("kind", ["lockstep", "realtime"])
def test_a_scheduler_needs_a_configured_driver(kind: str) -> None:
    cls = LockstepScheduler if kind == "lockstep" else RealtimeScheduler
    args = (FakeDriver(), 3, 1.0, Host().hooks()) if kind == "lockstep" else (FakeDriver(), 3, Host().hooks())
    with pytest.raises(ValueError, match="configure"):
        cls(*args)  # type: ignore[arg-type]


# --- realtime, a driver that paces the loop (hardware) ------------------------------------------


def _skeleton_driver(dt_s: float) -> Any:
    """docs/driver_skeleton.py's LoopbackArmDriver (wall-clock bus, origin 5e15 ns), as the node loads it."""
    from pathlib import Path

    from flexarm_sim.hardware.loading import load_hardware

    skeleton = Path(__file__).resolve().parents[2] / "docs" / "driver_skeleton.py"
    d = load_hardware(f"{skeleton}:LoopbackArmDriver")()
    d.configure({"dt": dt_s})
    return d


def test_realtime_a_hardware_clock_paces_the_loop_and_skipped_samples_have_no_step() -> None:
    """read() blocks on the bus; a host that stalls makes the loop skip samples, not count them missing."""
    d, h = _skeleton_driver(RT_DT * 1e-9), Host()
    s = RealtimeScheduler(d, 40, h.hooks(), linger=0.0)

    def answer(sample: Sample) -> None:
        k = s.grid.index(sample.stamp_ns) if s.grid else 0
        s.on_command(sample.stamp_ns, f(k))  # at once: the command of this very sample
        if k == 10:
            time.sleep(3.5 * RT_DT * 1e-9)  # the host stalls: the bus goes on without the loop

    h.answer = answer
    run(s, h)
    assert not h.faults
    t0 = h.samples[0].stamp_ns
    ks = [(x.stamp_ns - t0) // RT_DT for x in h.samples]
    assert all((x.stamp_ns - t0) % RT_DT == 0 for x in h.samples)  # on the bus's grid, its origin
    assert ks[:11] == list(range(11)) or d.counters.skipped_samples > 0
    assert ks == sorted(set(ks)) and ks[-1] == 40  # the run ends at the grid index, not a count
    gaps = sum(b - a - 1 for a, b in zip(ks, ks[1:], strict=False))
    assert gaps == d.counters.skipped_samples >= 2  # the stall cost samples: the bus's own count
    c = s.counters
    assert (c.rejected, c.late, c.missing) == (0, 0, 0), h.warnings  # each step had its command
    # each step applied the command of the sample before it (skipped samples had no step);
    # sent[0] is configure's zero torque, sent[1] step 0's (no command yet)
    writes = d.bus.sent[1:]
    assert len(writes) == len(ks) - 1 and np.allclose(writes[0], 0.0)
    assert all(np.allclose(w, f(k)) for w, k in zip(writes[1:], ks, strict=False))
    assert h.summary and "read lateness" in h.summary and f"samples skipped {gaps}" in h.summary
    # a stall shows as skipped samples: the loop takes the newest, late by less than a period
    assert (s.lateness[ks] >= 0).all() and np.count_nonzero(s.lateness) > 0

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The loop container's timing core (flexarm_launch.loop_timing), without ROS."""

from __future__ import annotations

import math
import time

import pytest
from flexarm_launch.loop_timing import LoopStats, Schedule, bare_thread_floor, realtime_scheduling


def test_window_figures_and_run_figures() -> None:
    st = LoopStats(window=4)
    done = [st.add(lat * 1000, wake_late_ns=10_000) for lat in (100, 200, 300, 400)]
    assert done == [False, False, False, True]
    f = st.window_figures()
    assert f["latency_p50_us"] == pytest.approx(250.0) and f["latency_max_us"] == pytest.approx(400.0)
    assert f["wake_late_p99_us"] == pytest.approx(10.0)
    assert st.pending == 0
    st.add(1_000_000, overrun=True)
    assert st.pending == 1
    run = st.run_figures()
    assert run["samples"] == 5 and run["overruns"] == 1
    assert run["on_time_pct"] == pytest.approx(80.0)
    assert math.isnan(LoopStats().window_figures()["latency_p50_us"])  # empty window


def test_lost_periods_count_as_overruns_of_the_periods() -> None:
    st = LoopStats()
    for _ in range(8):
        st.add(100_000)
    st.lose(2)  # a stall swallowed two whole periods: no cycle ran in them
    run = st.run_figures()
    assert run["periods_lost"] == 2 and run["overruns"] == 2
    assert run["on_time_pct"] == pytest.approx(80.0)  # 8 of 10 periods


def test_schedule_deadlines_are_absolute() -> None:
    sch = Schedule(2_000_000, t0_ns=time.monotonic_ns())
    assert sch.due(3) - sch.due(0) == 6_000_000
    late = sch.sleep_until(sch.due(1))
    now = time.monotonic_ns()
    assert now >= sch.due(1) and late >= 0
    assert sch.sleep_until(now - 5_000_000) == pytest.approx(5_000_000, abs=2_000_000)  # past: no sleep


def test_realtime_scheduling_never_raises_and_says_what_it_got() -> None:
    granted, note = realtime_scheduling(0)
    assert granted is False and "normal scheduling" in note
    import threading

    out: dict = {}
    t = threading.Thread(target=lambda: out.update(r=realtime_scheduling(10)))
    t.start()
    t.join()
    granted, note = out["r"]
    assert ("SCHED_FIFO priority 10" in note) == granted
    assert granted or "refused" in note


def test_bare_thread_floor_reports_both_shares() -> None:
    f = bare_thread_floor(2_000_000, 50, work_ns=0)
    assert 0.0 <= f["late_pct"] <= 100.0 and 0.0 <= f["on_time_pct"] <= 100.0
    # a thread that must also work longer than the period is never in time
    assert bare_thread_floor(1_000_000, 20, work_ns=2_000_000)["on_time_pct"] == 0.0


def test_spinning_the_last_part_of_a_wait_never_wakes_early() -> None:
    sch = Schedule(1_000_000, spin_ns=300_000)
    lates = [sch.sleep_until(sch.due(k)) for k in range(1, 30)]
    assert min(lates) >= 0
    assert time.monotonic_ns() >= sch.due(29)


def test_a_pinned_loop_waits_busily_and_keeps_off_fifo_where_the_kernel_throttles() -> None:
    import os
    import threading

    from flexarm_launch.loop_timing import prepare_loop_thread
    from flexarm_sim.realtime import LoopCpu, move_process, plan_loop_cpu, rt_runtime_limited

    before = set(os.sched_getaffinity(0))
    out: dict = {}

    def loop(placement: LoopCpu, spin: int | None, key: str) -> None:
        out[key] = prepare_loop_thread(placement, 10, 1_000_000, spin)

    runs = [
        (LoopCpu(None, frozenset(before)), None, "free"),
        (LoopCpu(None, frozenset(before)), 200_000, "part"),
    ]
    pinned = plan_loop_cpu("auto")
    if pinned.pinned:
        runs.append((pinned, None, "pinned"))
    for placement, spin, key in runs:
        t = threading.Thread(target=loop, args=(placement, spin, key))
        t.start()
        t.join()
    move_process(os.getpid(), before)
    assert out["free"].spin_ns == 0 and "sleeps" in out["free"].note and "not pinned" in out["free"].note
    assert out["part"].spin_ns == 200_000 and "the last 200 us busily" in out["part"].note
    if pinned.pinned:
        got = out["pinned"]
        assert got.spin_ns == 1_000_000 and "waits busily" in got.note
        assert f"alone on CPU {pinned.cpu}" in got.note
        # a thread that never sleeps: no SCHED_FIFO (stopped 50 ms/s where the kernel throttles)
        assert got.fifo is False and "SCHED_FIFO 10 not asked for" in got.note
        assert ("sched_rt_runtime_us" in got.note) == rt_runtime_limited()


def test_the_floor_puts_the_process_threads_back() -> None:
    import os

    from flexarm_sim.realtime import plan_loop_cpu

    before = set(os.sched_getaffinity(0))
    f = bare_thread_floor(1_000_000, 30, placement=plan_loop_cpu("auto"))
    assert os.sched_getaffinity(0) == before
    assert 0.0 <= f["on_time_pct"] <= 100.0 and "setup" in f

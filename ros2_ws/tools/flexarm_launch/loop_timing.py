# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Timing of the loop container (pure: no rclpy): the wall-clock schedule, latency figures, the floor.

* :class:`Schedule`: sample k of a realtime loop is due at T0 + k·dt of the monotonic clock;
  the loop sleeps to that instant (absolute deadlines: an overrun never shifts the later ones),
  and its write is in time when it comes before T0 + (k+1)·dt.
* :class:`LoopStats`: read -> write latency and wake-up lateness per cycle, overruns; the
  window figures (p50, p99, max) that ``loop_status`` carries and the summary prints.
* :func:`bare_thread_floor`: a thread that wakes on the same schedule and does nothing, run
  in the same benchmark: what this machine's timer allows at all (``bench/bench_container.py``).
* :func:`realtime_scheduling`: SCHED_FIFO and a 1 µs timer slack for the loop thread where the
  OS permits, silently normal scheduling where it does not (the caller logs which).
* :func:`prepare_loop_thread`: all of it for the calling thread: its CPU (alone, where there are
  two or more: ``flexarm_sim.realtime.plan_loop_cpu``), how it waits (busily on a CPU of its own,
  sleeping otherwise) and its scheduling; the container's loop and the floor use the same.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from flexarm_sim.realtime import (
    LoopCpu,
    allowed_cpus,
    move_process,
    pin_loop_thread,
    realtime_scheduling,
    rt_runtime_limited,
)

__all__ = [
    "LoopSetup",
    "LoopStats",
    "Schedule",
    "bare_thread_floor",
    "prepare_loop_thread",
    "realtime_scheduling",
]


class Schedule:
    """Absolute wall-clock deadlines T0 + k·dt (``time.monotonic_ns``) of a realtime loop."""

    def __init__(self, dt_ns: int, t0_ns: int | None = None, spin_ns: int = 0) -> None:
        """``spin_ns``: the last this many ns before a deadline are waited for busily, not slept.

        A sleeping CPU of a virtual machine wakes late and cold (its caches, its frequency): the
        loop then both starts late and runs slower. Spinning the last part keeps it awake at the
        price of that share of a core.
        """
        self.dt_ns = int(dt_ns)
        self.t0_ns = time.monotonic_ns() if t0_ns is None else int(t0_ns)
        self.spin_ns = max(0, int(spin_ns))

    def due(self, k: int) -> int:
        """Monotonic time (ns) at which sample k is due."""
        return self.t0_ns + int(k) * self.dt_ns

    def sleep_until(self, t_ns: int) -> int:
        """Wait until monotonic time ``t_ns`` (no-op if past); return the wake-up lateness (ns, >= 0)."""
        now = time.monotonic_ns()
        if t_ns - now > self.spin_ns:
            time.sleep((t_ns - now - self.spin_ns) * 1e-9)
            now = time.monotonic_ns()
        while now < t_ns:  # the last spin_ns: busily
            now = time.monotonic_ns()
        return max(0, now - t_ns)


@dataclass
class LoopStats:
    """Per-cycle timing of the loop: figures over a window, counters since the start.

    ``window``: cycles per window (the ``loop_status`` period). Latency is read -> write
    (the control chain); lateness is how late the loop woke for its sample (realtime).
    """

    window: int = 100
    samples: int = 0
    overruns: int = 0  # cycles whose write came after their period, plus the periods lost
    periods_lost: int = 0  # realtime: whole periods slept through (a stall): no cycle ran in them
    latencies_ns: list[int] = field(default_factory=list)  # every cycle of the run (the summary)
    wake_late_ns: list[int] = field(default_factory=list)
    _start: int = 0  # index of the current window's first cycle

    @property
    def pending(self) -> int:
        """Cycles recorded since the last window's figures were taken."""
        return self.samples - self._start

    def lose(self, periods: int) -> None:
        """``periods`` whole periods passed without a cycle (the loop woke after them): overruns."""
        self.periods_lost += int(periods)
        self.overruns += int(periods)

    def add(self, latency_ns: int, wake_late_ns: int = 0, overrun: bool = False) -> bool:
        """Record one cycle; True when a window is complete (time to publish ``loop_status``)."""
        self.samples += 1
        self.overruns += int(overrun)
        self.latencies_ns.append(int(latency_ns))
        self.wake_late_ns.append(int(wake_late_ns))
        return self.samples - self._start >= self.window

    def window_figures(self) -> dict[str, float]:
        """p50, p99, max latency and p99 lateness (µs) over the current window; starts the next one."""
        lat = np.asarray(self.latencies_ns[self._start :], dtype=float) * 1e-3
        late = np.asarray(self.wake_late_ns[self._start :], dtype=float) * 1e-3
        self._start = self.samples
        return _figures(lat, late)

    def run_figures(self) -> dict[str, float]:
        """The same over the whole run, plus the share of periods whose write was on time (%).

        Periods = cycles + periods lost: a stall that swallows periods counts each as missed.
        """
        lat = np.asarray(self.latencies_ns, dtype=float) * 1e-3
        late = np.asarray(self.wake_late_ns, dtype=float) * 1e-3
        out = _figures(lat, late)
        periods = self.samples + self.periods_lost
        out["on_time_pct"] = 100.0 * (1.0 - self.overruns / periods) if periods else float("nan")
        out["samples"] = float(self.samples)
        out["overruns"] = float(self.overruns)
        out["periods_lost"] = float(self.periods_lost)
        return out


def _figures(lat_us: np.ndarray, late_us: np.ndarray) -> dict[str, float]:
    if lat_us.size == 0:
        nan = float("nan")
        return {"latency_p50_us": nan, "latency_p99_us": nan, "latency_max_us": nan, "wake_late_p99_us": nan}
    p50, p99 = np.percentile(lat_us, (50, 99))  # one sort (a window's figures are taken in the loop)
    return {
        "latency_p50_us": float(p50),
        "latency_p99_us": float(p99),
        "latency_max_us": float(lat_us.max()),
        "wake_late_p99_us": float(np.percentile(late_us, 99)) if late_us.size else 0.0,
    }


@dataclass(frozen=True)
class LoopSetup:
    """What :func:`prepare_loop_thread` got: SCHED_FIFO or not, the busy part of each wait, a log line."""

    fifo: bool
    spin_ns: int
    note: str


def prepare_loop_thread(
    placement: LoopCpu, priority: int, dt_ns: int, spin_ns: int | None = None
) -> LoopSetup:
    """CPU, waiting and scheduling of the calling thread, a realtime loop of period ``dt_ns``.

    * ``placement.pinned``: the thread alone on its CPU (this process's other threads moved off);
      it waits the whole period busily (``spin_ns`` None), since a CPU that halts in a sleep comes
      back cold (a cycle ~2x slower here). A thread that never sleeps keeps normal scheduling
      (alone on its CPU it needs no priority): SCHED_FIFO would be stopped 50 ms in every second
      where the kernel throttles real-time threads
      (:func:`~flexarm_sim.realtime.rt_runtime_limited`), and would starve that CPU's kernel
      threads where it does not.
    * not pinned: it sleeps to each deadline (``spin_ns`` None: 0) at SCHED_FIFO ``priority``.

    ``spin_ns`` given: the last that many ns of each wait are busy, whatever the placement.
    """
    notes = [pin_loop_thread(placement)]
    spin = (int(dt_ns) if placement.pinned else 0) if spin_ns is None else max(0, int(spin_ns))
    if spin >= dt_ns and priority > 0:  # never sleeps: no SCHED_FIFO (it has its CPU alone anyway)
        why = (
            "the kernel throttles real-time threads (sched_rt_runtime_us)"
            if rt_runtime_limited()
            else "it would starve its CPU's kernel threads"
        )
        notes.append(f"SCHED_FIFO {priority} not asked for: the loop waits busily, never sleeps, and {why}")
        priority = 0
    fifo, note = realtime_scheduling(priority)
    notes.append(note)
    if spin >= dt_ns:
        notes.append("waits busily")
    else:
        notes.append(f"sleeps, the last {spin // 1000} us busily" if spin else "sleeps")
    return LoopSetup(fifo, spin, "; ".join(notes))


def bare_thread_floor(
    dt_ns: int,
    samples: int,
    work_ns: int = 0,
    priority: int = 0,
    placement: LoopCpu | None = None,
    spin_ns: int | None = None,
) -> dict[str, float]:
    """A thread on the container's schedule that does nothing: how late this machine wakes it.

    Runs ``samples`` periods of ``dt_ns`` in a new thread (as the container's loop, with the
    same :func:`prepare_loop_thread`: ``placement``, ``priority``, ``spin_ns``) and returns the
    share of wake-ups more than 0.5 ms late (``late_pct``) and the share of periods in which it
    would have served its sample in time (``on_time_pct``: woken early enough that ``work_ns``,
    e.g. the container's median read -> write latency, still ends inside the period).
    """
    out: dict[str, float] = {}

    def run() -> None:
        setup = prepare_loop_thread(placement or LoopCpu(None, frozenset()), priority, dt_ns, spin_ns)
        out["setup"] = setup.note  # type: ignore[assignment]
        sched = Schedule(dt_ns, spin_ns=setup.spin_ns)
        lates = np.empty(samples, dtype=np.int64)
        for k in range(samples):
            lates[k] = sched.sleep_until(sched.due(k))
        out["late_pct"] = 100.0 * float(np.mean(lates > 500_000))
        out["on_time_pct"] = 100.0 * float(np.mean(lates + int(work_ns) < int(dt_ns)))
        out["wake_late_p99_us"] = float(np.percentile(lates, 99)) * 1e-3

    before = allowed_cpus()
    t = threading.Thread(target=run, name="bare-floor")
    t.start()
    t.join()
    if placement is not None and placement.pinned:  # the process's threads back where they were
        move_process(os.getpid(), before)
    return out

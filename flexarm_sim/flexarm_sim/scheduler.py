# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The loop around a driver: lockstep and realtime scheduling of any ``HardwareInterface`` (pure, no rclpy).

What ros2_control's controller manager is to its hardware components: the scheduler reads a
sample, hands it to the host (the plant node publishes it), takes the torque commands the
host receives, and writes one per sample. The node only wires it to DDS.

* :class:`LockstepScheduler`: read y(k), wait for the command stamped t_k, write it (the
  simulator integrates to t_{k+1}), read y(k+1), ... Deterministic for a seed; as fast as the
  graph answers; ``poll()`` reports a command timeout.
* :class:`RealtimeScheduler`: a thread on an absolute 1/dt wall-clock schedule
  (``time.monotonic_ns`` deadlines, no drift); at deadline k it reads y(k), hands it out and
  writes the newest valid command (zero-order hold). A driver with a clock of its own
  (hardware) paces the thread instead: its ``read()`` blocks until the next sample, the step
  is the sample's grid index (samples the loop was too slow for are skipped, counted by the
  driver), the lateness is the hardware clock at the read minus the sample's stamp. The
  command stamped t_j belongs to the step [t_{j+1}, t_{j+2}); it is *late* if it arrives
  after that step began, and a step that begins without it counts as *missing*.

Command rules, both schedulers (the driver contract, docs/design.md):

* **off grid**: a stamp farther than ``GRID_TOLERANCE_NS`` (1 µs) from every sample time
  t0 + k·dt of the driver is rejected (``off_grid``); an on-grid stamp stands for its sample k.
* **stale**: a command received before the driver's first sample was handed out, stamped
  before that first sample, or stamped for a sample not handed out yet, is never the command
  of a sample (``stale``). Those are what a late-joining driver gets from the transient-local
  history (keep last 1000: up to 1 s) of a controller that served an earlier run.
* **old** (lockstep): stamped for a sample that already has its command (``old``).
* ``safe_stop`` (the smc watchdog's zero torque): never the command of a sample. Lockstep
  ignores it (counted ``safe_stops``); realtime holds its torque from the next step on until
  a real command replaces it. (Before the first sample it is stale like any other.)

Every refused command counts in ``counters.rejected`` (``ArmState.rejected_commands``), by
reason in ``counters.reasons``, with one throttled warning per reason.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flexarm_sim.hardware.interface import DriverError, HardwareInterface, Sample, SampleGrid
from flexarm_sim.realtime import realtime_scheduling

__all__ = ["CommandCounters", "LockstepScheduler", "RealtimeScheduler", "SchedulerHooks"]

#: Reasons a command is refused (``CommandCounters.reasons``).
REASONS = ("malformed", "nonfinite", "off_grid", "stale", "old")


def _ignore(*_args: object) -> None:
    return None


@dataclass
class SchedulerHooks:
    """What the scheduler calls on its host (the node); all but ``publish`` default to doing nothing.

    publish(sample) : hand sample k out (the node publishes strain, potentiometer, ground truth, /clock).
    warn(key, text) : a warning, throttled per key by the host. info(text) : a log line.
    fault(exc) : the driver (or the loop) failed: ``OutOfRange`` is a range stop, any other
        ``DriverError`` a failed run; its text is the whole story (log it as it is).
    finished(summary) : the run is over (after the last sample and its answer or a grace period).
    alive() : False once the host is shutting down (the realtime loop then ends quietly).
    """

    publish: Callable[[Sample], None]
    warn: Callable[[str, str], None] = _ignore
    info: Callable[[str], None] = _ignore
    fault: Callable[[DriverError], None] = _ignore
    finished: Callable[[str], None] = _ignore
    alive: Callable[[], bool] = lambda: True


@dataclass
class CommandCounters:
    """Torque commands refused, late or missing, and safe stops received, since start."""

    rejected: int = 0  # every refused command (the sum of ``reasons``)
    late: int = 0  # realtime: arrived after its step began
    missing: int = 0  # realtime: a step began without its command (zero-order hold)
    safe_stops: int = 0  # safe_stop commands of the controller watchdog
    reasons: dict[str, int] = field(default_factory=dict)


class _Scheduler:
    """What both schedulers share: the driver, the grid of its samples, the command rules."""

    def __init__(self, driver: HardwareInterface, last_k: int, hooks: SchedulerHooks) -> None:
        if not driver.configured:
            raise ValueError("driver: configure() it before scheduling it")
        self.driver = driver
        self.dt_ns = driver.dt_ns
        self.last_k = int(last_k)
        self.hooks = hooks
        self.counters = CommandCounters()
        self.grid: SampleGrid | None = None  # t0 = the first sample's stamp
        self.started = False
        self.halted = False  # no more steps (range stop, shutdown)
        self.done = False
        self.k = -1  # index of the last sample handed out (-1: none yet)
        self.t_start = 0.0
        self.t_last = 0.0

    def reject(self, reason: str, text: str) -> None:
        """Count a refused command under ``reason`` and warn (throttled per reason)."""
        c = self.counters
        c.rejected += 1
        c.reasons[reason] = c.reasons.get(reason, 0) + 1
        self.hooks.warn(reason, f"{text} (rejected {c.rejected} so far)")

    def halt(self) -> None:
        """Stop stepping: nothing is read or written any more."""
        self.halted = True

    def _hand_out(self, sample: Sample) -> None:
        if self.grid is None:
            self.grid = SampleGrid(self.dt_ns, sample.stamp_ns)
        if self.k >= self.last_k:
            self.t_last = time.monotonic()
        self.hooks.publish(sample)

    def _sample_index(self, stamp_ns: int) -> int | None:
        """Sample index of a command stamp, or None after rejecting it (off grid or stale)."""
        t = f"{stamp_ns * 1e-9:.9f}"
        grid = self.grid
        if grid is None:
            self.reject("stale", f"torque_command stamped {t} s ignored: received before the first sample")
            return None
        j = grid.index(stamp_ns)
        if j is None:
            self.reject(
                "off_grid",
                f"torque_command stamped {t} s rejected: not on the sample grid t0 + k dt "
                f"(t0 = {grid.t0_ns * 1e-9:.9f} s, dt = {self.dt_ns} ns, tolerance {grid.tolerance_ns} ns)",
            )
            return None
        if j < 0:
            self.reject("stale", f"torque_command stamped {t} s ignored: before the first sample (stale)")
            return None
        return j

    def _stale_future(self, stamp_ns: int, j: int, published: int) -> None:
        self.reject(
            "stale",
            f"torque_command stamped {stamp_ns * 1e-9:.9f} s ignored: sample k = {j} not published yet "
            f"(last k = {published}; stale history of an earlier run?)",
        )

    def summary(self) -> str:
        """The closing line: samples, wall time, command counters (and refusals by reason)."""
        wall = max(self.t_last - self.t_start, 1e-9)
        c = self.counters
        text = (
            f"done: samples 0..{self.last_k} in {wall:.3f} s wall ({self.last_k / wall:.0f} samples/s); "
            f"commands rejected {c.rejected}, late {c.late}, missing {c.missing}, safe_stop {c.safe_stops}"
        )
        if c.reasons:
            text += " (" + ", ".join(f"{r} {n}" for r, n in sorted(c.reasons.items())) + ")"
        return text

    def _finish(self) -> None:
        if self.done:
            return
        self.done = True
        self.hooks.finished(self.summary())


class LockstepScheduler(_Scheduler):
    """y(k) out, wait for the command stamped t_k, write it, y(k+1) out (deterministic)."""

    def __init__(
        self, driver: HardwareInterface, last_k: int, command_timeout: float, hooks: SchedulerHooks
    ) -> None:
        super().__init__(driver, last_k, hooks)
        self.command_timeout = float(command_timeout)
        self.finishing = False  # the last sample is out; its answer (or the grace) ends the run
        self.wait_since = 0.0

    def start(self) -> None:
        """Hand out sample 0 and wait for its command."""
        if self.started or self.done:
            return
        self.started = True
        self.t_start = time.monotonic()
        self._next(self.driver.read())

    def _next(self, sample: Sample) -> None:
        self.k += 1
        self._hand_out(sample)
        self.wait_since = time.monotonic()
        if self.k >= self.last_k:
            self.finishing = True  # no answer within min(1 s, command_timeout) is fine now
            self.wait_since = time.monotonic() - max(0.0, self.command_timeout - 1.0)

    def on_command(self, stamp_ns: int, torque: NDArray[np.float64], safe_stop: bool = False) -> None:
        """A torque command (2 finite N m) stamped ``stamp_ns``: the one of sample k is written."""
        if self.done or self.halted:
            return
        if safe_stop and self.grid is not None:
            self.counters.safe_stops += 1
            self.hooks.warn(
                "safe_stop",
                f"safe_stop torque_command stamped {stamp_ns * 1e-9:.9f} s ignored (lockstep waits for "
                f"the real command) ({self.counters.safe_stops} so far)",
            )
            return
        j = self._sample_index(stamp_ns)
        if j is None:
            return
        assert self.grid is not None
        if j > self.k:
            self._stale_future(stamp_ns, j, self.k)
            return
        if j < self.k:
            self.reject(
                "old",
                f"torque_command stamped {stamp_ns * 1e-9:.9f} s rejected: waiting for "
                f"t_k = {self.grid.stamp(self.k) * 1e-9:.9f} s (k = {self.k})",
            )
            return
        if self.finishing:  # the graph answered the last sample
            self._finish()
            return
        try:
            last = self.driver.last_sample
            assert last is not None
            self.driver.write(
                last.stamp_ns, torque
            )  # the sample's own stamp (the command's is within tolerance)
            sample = self.driver.read()
        except DriverError as exc:
            self.halted = True
            self.hooks.fault(exc)
            return
        self._next(sample)

    def poll(self) -> str | None:
        """Check the command timeout (call it periodically): the error text when it passed, else None."""
        if not self.started or self.done or self.halted:
            return None
        if time.monotonic() - self.wait_since <= self.command_timeout:
            return None
        if self.finishing:  # the graph never answered the last sample: that is fine
            self._finish()
            return None
        assert self.grid is not None
        return (
            f"no torque_command stamped t_k = {self.grid.stamp(self.k) * 1e-9:.6f} s (k = {self.k}) within "
            f"command_timeout = {self.command_timeout} s; is the controller running? "
            f"(rejected {self.counters.rejected} commands so far)"
        )


class RealtimeScheduler(_Scheduler):
    """A thread on absolute 1/dt deadlines: read y(k), hand it out, write the newest command (ZOH).

    priority : SCHED_FIFO priority of the loop thread (0: leave the scheduling as it is).
    linger : s the loop waits after the last sample before it reports the end (slow subscribers).
    """

    def __init__(
        self,
        driver: HardwareInterface,
        last_k: int,
        hooks: SchedulerHooks,
        priority: int = 0,
        linger: float = 0.25,
    ) -> None:
        super().__init__(driver, last_k, hooks)
        self.priority = int(priority)
        self.linger = float(linger)
        self.lateness = np.zeros(self.last_k + 1)  # wake-up lateness per deadline (s)
        self._stepped = np.zeros(self.last_k + 1, dtype=bool)  # samples that had a step (not skipped)
        self._lock = threading.Lock()  # command bookkeeping, shared with the host's callbacks
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._latest = np.zeros(2)  # newest valid command (zero-order hold)
        self._latest_index = -1  # its sample index j
        self._current_step = -1  # index of the step the loop began last

    def start(self) -> None:
        """Start the loop thread; sample 0 goes out one period later."""
        if self.started or self.done:
            return
        self.started = True
        self.t_start = time.monotonic()
        # The loop thread must get the GIL back quickly after its sleep: the default switch
        # interval (5 ms) would show up as 5 ms wake-up jitter whenever a callback runs.
        sys.setswitchinterval(2e-4)
        self._thread = threading.Thread(target=self._loop, name="plant_realtime", daemon=True)
        self._thread.start()

    def halt(self) -> None:
        """Stop the loop after the current step (it hands nothing out any more)."""
        self.halted = True
        self._stop.set()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the loop thread and wait for it (from any other thread)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout)

    def on_command(self, stamp_ns: int, torque: NDArray[np.float64], safe_stop: bool = False) -> None:
        """A torque command (2 finite N m): the newest valid one is applied from the next deadline on."""
        if self.done or self.halted:
            return
        if safe_stop and self.grid is not None:
            self.counters.safe_stops += 1
            with self._lock:
                self._latest = torque  # the held torque; _latest_index stays: the step still counts missing
            self.hooks.warn(
                "safe_stop",
                f"safe_stop torque_command stamped {stamp_ns * 1e-9:.9f} s held "
                f"({self.counters.safe_stops} so far)",
            )
            return
        j = self._sample_index(stamp_ns)
        if j is None:
            return
        with self._lock:
            published = self.k
            future = j > published
            late = False
            if not future:
                late = self._current_step >= j + 1  # its step [t_{j+1}, t_{j+2}) has begun without it
                if late:
                    self.counters.late += 1
                if j > self._latest_index:
                    self._latest = torque
                    self._latest_index = j
        if future:
            self._stale_future(stamp_ns, j, published)
        elif late:
            self.hooks.warn(
                "late",
                f"late torque_command for t_{j} (step {j + 1} began without it; "
                f"{self.counters.late} late so far)",
            )

    def _loop(self) -> None:
        period = self.dt_ns
        self._raise_priority()
        # A driver with a clock of its own (hardware, ``clock_ns()`` not None) paces the loop: its
        # read() blocks until the next sample exists (interface T2), so the loop keeps no schedule
        # of its own (a second one would only beat against the hardware's), steps by the sample's
        # grid index (a loop that fell behind finds the newest sample: the skipped ones never had
        # a step) and measures its lateness on the hardware clock (clock at the read - the stamp).
        # A simulator advances only when written: the loop's own deadlines are its clock.
        paced = self.driver.clock_ns() is not None
        t0 = time.monotonic_ns() + period  # the first deadline one period ahead: the thread is running
        k = 0
        k_prev = -1  # index of the sample handed out last
        try:
            while not self._stop.is_set():
                if paced:
                    sample = self.driver.read()
                    clock = self.driver.clock_ns()
                    if self.grid is None:
                        self.grid = SampleGrid(self.dt_ns, sample.stamp_ns)
                    k = min(self.grid.nearest(sample.stamp_ns)[0], self.last_k)
                    self.lateness[k] = max(0, int(clock or 0) - sample.stamp_ns) * 1e-9
                else:
                    deadline = t0 + k * period  # absolute schedule: lateness never accumulates
                    now = time.monotonic_ns()
                    if deadline > now:
                        time.sleep((deadline - now) * 1e-9)
                        now = time.monotonic_ns()
                    self.lateness[k] = (now - deadline) * 1e-9
                    sample = self.driver.read()
                self._stepped[k] = True
                last = k >= self.last_k
                with self._lock:
                    # The torque of step k is chosen at its deadline, before y(k) goes out: a command
                    # computed from y(k) acts from t_{k+1} on (causal, as on hardware).
                    if not last:
                        self._current_step = k
                        if k_prev >= 0 and self._latest_index != k_prev:
                            self.counters.missing += 1
                        f = self._latest
                    self.k = k
                    if self.grid is None:
                        self.grid = SampleGrid(self.dt_ns, sample.stamp_ns)
                self._hand_out(sample)
                k_prev = k
                if last:
                    break
                if self._stop.is_set():
                    return
                self.driver.write(sample.stamp_ns, f)
                k += 1
            else:
                return
            self._stop.wait(self.linger)  # linger a moment: the last samples reach slow subscribers
            if not self._stop.is_set():
                self._finish()
        except DriverError as exc:
            self.halted = True
            self.hooks.fault(exc)
        except Exception as exc:  # noqa: BLE001 - host shut down under us (SIGINT) or a real bug
            if self._stop.is_set() or not self.hooks.alive():
                return
            self.halted = True
            self.hooks.fault(DriverError(f"realtime loop failed at k = {k}: {exc!r}"))

    def _raise_priority(self) -> None:
        """SCHED_FIFO at ``priority`` (0: normal scheduling) and 1 ns timer slack, where the OS permits."""
        _, note = realtime_scheduling(self.priority)  # (the calling thread: the loop's)
        self.hooks.info(f"realtime loop thread: {note}")

    def summary(self) -> str:
        """The closing line with the loop's wake-up lateness."""
        lat = self.lateness[self._stepped] * 1e6 if self._stepped.any() else np.zeros(1)
        paced = self.driver.clock_ns() is not None  # hardware: lateness of the read on its clock
        skipped = self.driver.counters.skipped_samples
        return super().summary() + (
            (f"; samples skipped {skipped}, read lateness mean" if paced else "; wake-up lateness mean")
            + f" {lat.mean():.0f} us, p99 {np.percentile(lat, 99):.0f} us, "
            f"max {lat.max():.0f} us, overruns {int(np.sum(lat > self.dt_ns * 1e-3))}"
        )

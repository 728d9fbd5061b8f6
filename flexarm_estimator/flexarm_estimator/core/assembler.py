# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Sample assembly of the lockstep protocol (docs/design.md), free of ROS.

A sample k is the pair strain(k) + potentiometer(k) with identical stamps t_k
(integer nanoseconds). The torque of the prediction k−1 → k is the torque
actually applied over [t_{k−1}, t_k):

1. ``potentiometer.effort`` of sample k when it is not empty (the plant reports it);
2. else the ``torque_command`` stamped t_{k−1} (commands are buffered by stamp);
3. else, once a newer sample is complete (the command is not coming), the last
   applied torque (zero-order hold), counted in ``torque_fallbacks``.

Samples are released in stamp order. Halves whose stamp is not newer than the
last released sample (stale or repeated) and second copies of a half are
rejected and counted; a sample that still misses a half when a newer sample is
complete is dropped and counted. Across such a gap the prediction runs one
step per missing interval, with buffered commands where known, else the hold.

Clock of the driver (docs/design.md, "Driver clock"):

* a gap of more than ``max_gap`` intervals (forward jump) releases the sample as a
  first (update-only) sample, counted in ``gap_resets``; the intervals are never
  enumerated, so a stamp near 2**31 s costs as little as any other;
* a driver restart (its clock went back): a *complete* sample (both halves) stamped
  before the last released one and not one of the recently released stamps (that
  is a repeat, counted ``stale``). The assembler forgets everything (pending
  halves, commands, the last stamp), releases that sample as a first sample with
  ``driver_restart`` set (the node re-initialises the filter and re-arms the
  detectors) and counts it in ``driver_restarts``. A lone late half of an old
  sample is never taken for a restart (it is counted ``stale``).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass

import numpy as np
from flexarm_sim.hardware.interface import GRID_TOLERANCE_NS

#: Torque sources of a prediction interval (``ReadySample.sources``).
SOURCE_EFFORT = "effort"
SOURCE_COMMAND = "command"
SOURCE_HOLD = "hold"


@dataclass(frozen=True)
class ReadySample:
    """A complete sample k ready for the filter.

    Attributes
    ----------
    t_ns : stamp t_k (ns).
    y : observation y(k) = [y1, y2, θ1, θ2] (eq. 13).
    torques : one torque (N·m, shape (2,)) per prediction interval from the previous
        released sample to this one, oldest first; empty for the first sample.
    sources : where each torque came from (``effort``, ``command`` or ``hold``).
    first : True for the first sample after start or reset (update-only).
    driver_restart : the driver's clock went back at this sample (the assembler was cleared).
    gap_reset : the sample came more than ``max_gap`` intervals after the last one.

    """

    t_ns: int
    y: np.ndarray
    torques: tuple[np.ndarray, ...]
    sources: tuple[str, ...]
    first: bool
    driver_restart: bool = False
    gap_reset: bool = False


@dataclass
class _Pending:
    strain: np.ndarray | None = None
    theta: np.ndarray | None = None
    effort: np.ndarray | None = None


@dataclass
class AssemblerCounters:
    """What the assembler rejected or patched since start."""

    stale: int = 0  # halves with a stamp not newer than the last released sample
    duplicate: int = 0  # second copy of a half of a pending sample
    incomplete: int = 0  # samples dropped because a half never came
    stale_commands: int = 0  # torque commands older than the last released sample
    torque_fallbacks: int = 0  # intervals predicted with the held torque (no effort, no command)
    gap_intervals: int = 0  # sample intervals bridged without a measurement
    overflow: int = 0  # pending entries dropped because the buffer was full
    gap_resets: int = 0  # samples more than max_gap intervals after the last (released as first)
    driver_restarts: int = 0  # complete samples stamped before the last released one (clock went back)
    off_grid: int = 0  # halves and commands stamped off the sample grid (more than 1 µs from t0 + k Δt)


class SampleAssembler:
    """Pairs strain and potentiometer halves by identical stamp and supplies the applied torque.

    Parameters
    ----------
    dt_ns : sample period Δt in integer nanoseconds.
    max_pending : bound of the pending-sample and command buffers.
    max_gap : most sample intervals predicted across; a longer gap releases a first sample.
    recent : how many released stamps are remembered to tell a repeat from a restart.

    """

    def __init__(self, dt_ns: int, max_pending: int = 256, max_gap: int = 100, recent: int = 16) -> None:
        if int(dt_ns) <= 0:
            raise ValueError(f"dt_ns: must be positive, got {dt_ns}")
        if int(max_gap) < 1:
            raise ValueError(f"max_gap: must be >= 1, got {max_gap}")
        self.dt_ns = int(dt_ns)
        self.max_pending = int(max_pending)
        self.max_gap = int(max_gap)
        self.counters = AssemblerCounters()
        self._pending: dict[int, _Pending] = {}
        self._commands: dict[int, np.ndarray] = {}
        self._old: dict[int, _Pending] = {}  # halves stamped before last_t_ns (restart candidates)
        self._recent: deque[int] = deque(maxlen=max(1, int(recent)))  # stamps released lately
        self.last_t_ns: int | None = None  # stamp of the last released sample
        self.t0_ns: int | None = None  # stamp of the first sample of the driver's clock (the grid's origin)
        self.last_torque = np.zeros(2)  # torque of the last predicted interval (for the hold)
        self._first = True

    def restart(self) -> None:
        """Make the next released sample a first (update-only) sample; keeps stamp order."""
        self._first = True

    def forget_clock(self) -> None:
        """``ukf/reset``: next sample is a first sample and any stamp is accepted (the last one is forgotten).

        Pending halves and buffered commands stay (in lockstep the other half of the
        current sample may still be on its way; dropping it would stall the loop).
        """
        self._first = True
        self.last_t_ns = None
        self._recent.clear()
        self._old.clear()
        self.last_torque = np.zeros(2)

    def _clear(self) -> None:
        """Forget everything (driver restart)."""
        self._pending.clear()
        self._commands.clear()
        self._old.clear()
        self._recent.clear()
        self.last_t_ns = None
        self.last_torque = np.zeros(2)
        self._first = True

    # ---------------------------------------------------------------- input
    def _off_grid(self, t_ns: int) -> bool:
        """A stamp after the last released one that is not on the grid t0 + k Δt (within 1 µs).

        The plant's rule (``flexarm_sim.hardware.SampleGrid``, docs/design.md "Sample grid"): the
        stamp is refused and counted, never rounded to a neighbouring sample.
        """
        if self.last_t_ns is None or self.t0_ns is None or t_ns <= self.last_t_ns:
            return False
        off = (t_ns - self.t0_ns) % self.dt_ns
        return min(off, self.dt_ns - off) > GRID_TOLERANCE_NS

    def _slot(self, t_ns: int) -> _Pending | None:
        if self._off_grid(t_ns):
            self.counters.off_grid += 1
            return None
        if self.last_t_ns is not None and t_ns <= self.last_t_ns:
            if t_ns == self.last_t_ns or t_ns in self._recent:
                self.counters.stale += 1  # a repeat of a released sample
                return None
            # older than the last released sample: a late half, or the driver restarted
            # (the restart shows when both halves of such a sample are in, see _restart_ready)
            slot = self._old.get(t_ns)
            if slot is None:
                if len(self._old) >= 4:  # lone late halves: keep a few candidates only
                    self.counters.stale += 1
                    del self._old[min(self._old)]
                slot = self._old[t_ns] = _Pending()
            return slot
        slot = self._pending.get(t_ns)
        if slot is None:
            if len(self._pending) >= self.max_pending:
                oldest = min(self._pending)
                del self._pending[oldest]
                self.counters.overflow += 1
            slot = self._pending[t_ns] = _Pending()
        return slot

    def add_strain(self, t_ns: int, strain: np.ndarray) -> list[ReadySample]:
        """Add the strain half [y1, y2] of sample t_ns; return the samples that became ready."""
        slot = self._slot(int(t_ns))
        if slot is None:
            return []
        if slot.strain is not None:
            self.counters.duplicate += 1
            return []
        slot.strain = np.asarray(strain, dtype=float)
        return self._restart_ready(int(t_ns)) or self._release()

    def add_potentiometer(self, t_ns: int, theta: np.ndarray, effort: np.ndarray | None) -> list[ReadySample]:
        """Add the potentiometer half [θ1, θ2] (and the applied torque, None if unknown)."""
        slot = self._slot(int(t_ns))
        if slot is None:
            return []
        if slot.theta is not None:
            self.counters.duplicate += 1
            return []
        slot.theta = np.asarray(theta, dtype=float)
        slot.effort = None if effort is None else np.asarray(effort, dtype=float)
        return self._restart_ready(int(t_ns)) or self._release()

    def add_torque_command(self, t_ns: int, torque: np.ndarray, safe_stop: bool = False) -> list[ReadySample]:
        """Buffer the torque command stamped t_ns (applied over [t_ns, t_ns + Δt)).

        ``safe_stop``: the controller watchdog's command (TorqueCommand.safe_stop); it never
        replaces a real command of the same stamp, and a real one replaces it.
        """
        t_ns = int(t_ns)
        if self.last_t_ns is not None and t_ns < self.last_t_ns:
            self.counters.stale_commands += 1
            return []
        if self._off_grid(t_ns):
            self.counters.off_grid += 1
            return []
        if safe_stop and t_ns in self._commands:
            return []
        if len(self._commands) >= self.max_pending:
            del self._commands[min(self._commands)]
            self.counters.overflow += 1
        self._commands[t_ns] = np.asarray(torque, dtype=float)
        return self._release()

    def _restart_ready(self, t_ns: int) -> list[ReadySample]:
        """Both halves of a sample older than the last released one are in: the driver restarted."""
        slot = self._old.get(t_ns)
        if slot is None or slot.strain is None or slot.theta is None:
            return []
        self._clear()
        self.counters.driver_restarts += 1
        return [dataclasses.replace(self._build(t_ns, slot), driver_restart=True)]

    # -------------------------------------------------------------- release
    def _n_intervals(self, t_ns: int) -> int:
        """Number of sample intervals from the last released sample to t_ns (>= 1)."""
        assert self.last_t_ns is not None
        return max(1, int(round((t_ns - self.last_t_ns) / self.dt_ns)))

    def _intervals(self, t_ns: int) -> list[int]:
        """Start stamps of the prediction intervals from the last released sample to t_ns (<= max_gap)."""
        assert self.last_t_ns is not None
        n = self._n_intervals(t_ns)
        return [self.last_t_ns + j * self.dt_ns for j in range(n)]

    def _gap_too_long(self, t_ns: int) -> bool:
        return self.last_t_ns is not None and self._n_intervals(t_ns) > self.max_gap

    def _torques_known(self, slot: _Pending, t_ns: int) -> bool:
        if self._first or self.last_t_ns is None or self._gap_too_long(t_ns):
            return True
        if slot.effort is not None:
            return True
        return self.last_t_ns + (self._n_intervals(t_ns) - 1) * self.dt_ns in self._commands

    def _build(self, t_ns: int, slot: _Pending) -> ReadySample:
        y = np.concatenate([slot.strain, slot.theta])
        torques: list[np.ndarray] = []
        sources: list[str] = []
        gap_reset = not self._first and self._gap_too_long(t_ns)
        if gap_reset:
            self.counters.gap_resets += 1
        first = self._first or self.last_t_ns is None or gap_reset
        if not first:
            starts = self._intervals(t_ns)
            self.counters.gap_intervals += len(starts) - 1
            for j, start in enumerate(starts):
                last = j == len(starts) - 1
                if last and slot.effort is not None:
                    f, src = slot.effort, SOURCE_EFFORT
                elif start in self._commands:
                    f, src = self._commands[start], SOURCE_COMMAND
                else:
                    f, src = self.last_torque, SOURCE_HOLD
                    self.counters.torque_fallbacks += 1
                torques.append(f)
                sources.append(src)
                self.last_torque = f
        if self.last_t_ns is None:  # the first sample of this clock: the grid's origin t0
            self.t0_ns = t_ns
        self._first = False
        self.last_t_ns = t_ns
        self._recent.append(t_ns)
        if self._old:  # lone late halves of old samples: never completed, dropped
            self.counters.stale += len(self._old)
            self._old.clear()
        for s in [s for s in self._commands if s < t_ns]:
            del self._commands[s]
        return ReadySample(
            t_ns=t_ns, y=y, torques=tuple(torques), sources=tuple(sources), first=first, gap_reset=gap_reset
        )

    def _release(self) -> list[ReadySample]:
        out: list[ReadySample] = []
        while self._pending:
            complete = sorted(
                t for t, s in self._pending.items() if s.strain is not None and s.theta is not None
            )
            if not complete:
                break
            t_ns = complete[0]
            # older samples that still miss a half will never be used: drop them
            for t in [t for t in self._pending if t < t_ns]:
                del self._pending[t]
                self.counters.incomplete += 1
            slot = self._pending[t_ns]
            if not self._torques_known(slot, t_ns):
                if len(complete) < 2:
                    break  # wait for the torque command stamped t_{k-1}
                # a newer sample is complete: the command is not coming, hold the torque
            del self._pending[t_ns]
            out.append(self._build(t_ns, slot))
        return out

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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

    """

    t_ns: int
    y: np.ndarray
    torques: tuple[np.ndarray, ...]
    sources: tuple[str, ...]
    first: bool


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


class SampleAssembler:
    """Pairs strain and potentiometer halves by identical stamp and supplies the applied torque.

    Parameters
    ----------
    dt_ns : sample period Δt in integer nanoseconds.
    max_pending : bound of the pending-sample and command buffers.

    """

    def __init__(self, dt_ns: int, max_pending: int = 256) -> None:
        if int(dt_ns) <= 0:
            raise ValueError(f"dt_ns: must be positive, got {dt_ns}")
        self.dt_ns = int(dt_ns)
        self.max_pending = int(max_pending)
        self.counters = AssemblerCounters()
        self._pending: dict[int, _Pending] = {}
        self._commands: dict[int, np.ndarray] = {}
        self.last_t_ns: int | None = None  # stamp of the last released sample
        self.last_torque = np.zeros(2)  # torque of the last predicted interval (for the hold)
        self._first = True

    def restart(self) -> None:
        """Make the next released sample a first (update-only) sample; keeps stamp order."""
        self._first = True

    # ---------------------------------------------------------------- input
    def _slot(self, t_ns: int) -> _Pending | None:
        if self.last_t_ns is not None and t_ns <= self.last_t_ns:
            self.counters.stale += 1
            return None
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
        return self._release()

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
        return self._release()

    def add_torque_command(self, t_ns: int, torque: np.ndarray) -> list[ReadySample]:
        """Buffer the torque command stamped t_ns (applied over [t_ns, t_ns + Δt))."""
        t_ns = int(t_ns)
        if self.last_t_ns is not None and t_ns < self.last_t_ns:
            self.counters.stale_commands += 1
            return []
        if len(self._commands) >= self.max_pending:
            del self._commands[min(self._commands)]
            self.counters.overflow += 1
        self._commands[t_ns] = np.asarray(torque, dtype=float)
        return self._release()

    # -------------------------------------------------------------- release
    def _intervals(self, t_ns: int) -> list[int]:
        """Start stamps of the prediction intervals from the last released sample to t_ns."""
        assert self.last_t_ns is not None
        n = max(1, int(round((t_ns - self.last_t_ns) / self.dt_ns)))
        return [self.last_t_ns + j * self.dt_ns for j in range(n)]

    def _torques_known(self, slot: _Pending, t_ns: int) -> bool:
        if self._first or self.last_t_ns is None:
            return True
        if slot.effort is not None:
            return True
        return self._intervals(t_ns)[-1] in self._commands

    def _build(self, t_ns: int, slot: _Pending) -> ReadySample:
        y = np.concatenate([slot.strain, slot.theta])
        torques: list[np.ndarray] = []
        sources: list[str] = []
        first = self._first or self.last_t_ns is None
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
        self._first = False
        self.last_t_ns = t_ns
        for s in [s for s in self._commands if s < t_ns]:
            del self._commands[s]
        return ReadySample(t_ns=t_ns, y=y, torques=tuple(torques), sources=tuple(sources), first=first)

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

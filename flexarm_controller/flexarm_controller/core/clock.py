# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Clock origin of the controller (docs/design.md, "Driver clock"), free of ROS.

The driver stamps its samples with its own clock: any origin is allowed. The
controller's time is relative to the first sample it acts on, t = t_k − t0
(t0 = stamp of that sample), so the reference of eq. (56) starts at
``start_time`` after the first sample whatever the driver's clock says, and every
relative time of the controller (sample indices k = round(t / Δt), the hold point,
the suspend reference (55), the safety timers) runs on the same origin.

A stamp equal to the last one is a repeat (rejected). A stamp older than the last
one means the driver restarted (its clock went back): the clock re-bases t0 on that
stamp and the caller resets the controller's state.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from flexarm_sim.hardware.interface import GRID_TOLERANCE_NS


class StampKind(Enum):
    """What a new stamp is relative to the ones before it."""

    FIRST = "first"  # the first stamp: t0 is set on it
    NEXT = "next"  # newer than the last one
    REPEAT = "repeat"  # equal to the last one (rejected)
    RESTART = "restart"  # older than the last one: the driver restarted, t0 re-based on it
    OFF_GRID = "off_grid"  # newer, but not on the grid t0 + k Δt (more than 1 µs off): rejected


@dataclass(frozen=True)
class Stamp:
    """Classification of one stamp and its time relative to t0."""

    kind: StampKind
    t_ns: int  # the stamp (ns, the driver's clock)
    rel_ns: int  # t_ns − t0 (ns)

    @property
    def t(self) -> float:
        """Relative time t = t_k − t0 in s (the controller's time)."""
        return self.rel_ns * 1e-9


class SampleClock:
    """t0 and the last stamp of a stream of sample stamps (integer ns)."""

    def __init__(self, dt_ns: int | None = None) -> None:
        """``dt_ns``: the sample period; with it a newer stamp off the grid t0 + k Δt is OFF_GRID."""
        self.dt_ns = None if dt_ns is None else int(dt_ns)
        self.t0_ns: int | None = None
        self.last_ns: int | None = None
        self.restarts = 0

    def classify(self, t_ns: int) -> Stamp:
        """Classify ``t_ns`` without changing the clock."""
        t_ns = int(t_ns)
        if self.t0_ns is None or self.last_ns is None:
            return Stamp(StampKind.FIRST, t_ns, 0)
        if t_ns == self.last_ns:
            return Stamp(StampKind.REPEAT, t_ns, t_ns - self.t0_ns)
        if t_ns < self.last_ns:
            return Stamp(StampKind.RESTART, t_ns, 0)
        rel = t_ns - self.t0_ns
        if self.dt_ns is not None:  # the plant's and the ukf's rule (flexarm_sim.hardware.SampleGrid)
            off = rel % self.dt_ns
            if min(off, self.dt_ns - off) > GRID_TOLERANCE_NS:
                return Stamp(StampKind.OFF_GRID, t_ns, rel)
        return Stamp(StampKind.NEXT, t_ns, rel)

    def accept(self, stamp: Stamp) -> None:
        """Take a FIRST, NEXT or RESTART stamp as the last one processed (RESTART: t0 := its stamp)."""
        if stamp.kind in (StampKind.REPEAT, StampKind.OFF_GRID):
            raise ValueError(f"a {stamp.kind.value} stamp is not accepted")
        if stamp.kind in (StampKind.FIRST, StampKind.RESTART):
            self.t0_ns = stamp.t_ns
            if stamp.kind is StampKind.RESTART:
                self.restarts += 1
        self.last_ns = stamp.t_ns

    def relative_ns(self, t_ns: int) -> int | None:
        """t_ns − t0 (None before the first stamp)."""
        return None if self.t0_ns is None else int(t_ns) - self.t0_ns

    def reset(self) -> None:
        """Forget t0 and the last stamp (the next stamp is a FIRST one)."""
        self.t0_ns = self.last_ns = None

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""A fake driver, as ros2_control's test hardware components (``mock_components``): scripted samples.

Two kinds, as the timing rules distinguish them (:mod:`flexarm_sim.hardware.interface`):

* ``free_running=False`` (default): like a simulator, no clock of its own; sample k+1 exists
  once sample k was written.
* ``free_running=True``: like hardware, a clock (``now_ns``, moved by the test with
  :meth:`FakeDriver.advance`); ``read()`` returns the newest sample at ``now_ns`` (and, as a
  blocking read would, moves the clock to the next sample when that is not there yet), so a
  slow loop skips samples and a late write is counted.

Sample k (stamp t0 + k·dt): strain (1e-6 k, -1e-6 k), theta (1e-3 k, -1e-3 k), torque = the
torque last written (zeros at first). ``fail_at = (k, exc)`` raises ``exc`` in the write of sample k.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexarm_sim.hardware.interface import DriverError, HardwareInterface, Sample

__all__ = ["FakeDriver"]


class FakeDriver(HardwareInterface):
    """Test hardware behind the interface; ``configure`` takes ``dt_ns`` and ``t0_ns`` (both optional).

    writes : (stamp_ns, torque, clock at the write or None) of every write, in order.
    """

    def __init__(self, free_running: bool = False, fail_at: tuple[int, DriverError] | None = None) -> None:
        super().__init__()
        self.free_running = free_running
        self.fail_at = fail_at
        self.t0_ns = 0
        self.now_ns = 0
        self.writes: list[tuple[int, NDArray[np.float64], int | None]] = []
        self.applied = np.zeros(2)
        self.closed_calls = 0
        self._k = 0  # next sample (not free-running)
        self._k_read = -1

    def on_configure(self, params: Mapping[str, Any]) -> int:
        """``dt_ns`` (default 1 ms) and ``t0_ns`` (default 0, the driver's clock origin)."""
        self.t0_ns = int(params.get("t0_ns", 0))
        self.now_ns = self.t0_ns
        return int(params.get("dt_ns", 1_000_000))

    def sample(self, k: int) -> Sample:
        """The scripted sample k."""
        return Sample(
            self.t0_ns + k * self.dt_ns, (1e-6 * k, -1e-6 * k), (1e-3 * k, -1e-3 * k), self.applied.copy()
        )

    def on_read(self) -> Sample:
        """Sample k: the one after the last written, or (free-running) the newest at ``now_ns``."""
        if self.free_running:
            k = max(self._k_read + 1, (self.now_ns - self.t0_ns) // self.dt_ns)
            self.now_ns = max(self.now_ns, self.t0_ns + k * self.dt_ns)  # a blocking read waits for it
        else:
            k = self._k
        self._k_read = k
        return self.sample(k)

    def on_write(self, stamp_ns: int, torque: NDArray[np.float64]) -> None:
        """Keep the write; fail as ``fail_at`` says; advance to the next sample (not free-running)."""
        k = (stamp_ns - self.t0_ns) // self.dt_ns
        if self.fail_at is not None and self.fail_at[0] == k:
            raise self.fail_at[1]
        self.writes.append((stamp_ns, np.array(torque), self.clock_ns()))
        self.applied = np.array(torque)
        if not self.free_running:
            self._k = k + 1

    def clock_ns(self) -> int | None:
        """``now_ns`` when free-running, else None (no clock of its own)."""
        return self.now_ns if self.free_running else None

    def advance(self, ns: int) -> None:
        """Move the fake clock on by ``ns``."""
        self.now_ns += int(ns)

    def on_close(self) -> None:
        """Zero torque, counted."""
        self.applied = np.zeros(2)
        self.closed_calls += 1

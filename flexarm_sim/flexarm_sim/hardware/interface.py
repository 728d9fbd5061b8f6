# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The hardware interface of the two-link flexible arm, after ros2_control's ``SystemInterface``.

A driver is a class derived from :class:`HardwareInterface` that implements three hooks,
``on_configure``, ``on_read`` and ``on_write`` (and, for hardware with its own clock,
``clock_ns``); the base class's public ``configure`` / ``read`` / ``write`` check the timing
rules below around them and count what they allow to go wrong. Plain numpy and floats,
stamps in integer nanoseconds, no ROS types: the same driver object serves the plant
node's schedulers (:mod:`flexarm_sim.scheduler`), an in-process loop
(read -> ukf step -> smc step -> write in one thread) and the tests' fake drivers.

One cycle, sample k (stamp t_k)::

    sample = driver.read()              # y(k) = strain y1, y2 and potentiometer θ1, θ2 (eq. 13),
                                        # and the torque applied over [t_{k-1}, t_k)
    f = controller(sample)              # the command computed from y(k)
    driver.write(sample.stamp_ns, f)    # f acts from now until the next write (zero-order hold)

Timing rules (what the base class checks):

T1. ``configure(params)`` once, before anything else; the driver then reports its sample
    period ``dt_ns``. ``read`` / ``write`` before it raise :class:`TimingError`.
T2. ``read()`` returns the driver's next sample. Stamps are the driver's clock, any origin
    t0 (the first sample's stamp), on its grid t0 + k·dt (within :data:`GRID_TOLERANCE_NS`)
    and strictly increasing; a driver may skip samples (counted ``skipped_samples``). A
    sample that breaks this is a driver fault: :class:`TimingError`.
T3. ``write(stamp_ns, torque)`` once per read, ``stamp_ns`` = the stamp of the sample last
    read (the sample the command was computed from), ``torque`` = two finite values in N m.
    The torque acts from the write until the next one, nominally over [t_k, t_{k+1}).
    Another stamp or a second write for the same sample raises :class:`TimingError`; a
    non-finite torque raises ``ValueError``; nothing is applied then.
T4. The write of sample k is due before t_{k+1}. A driver with a clock of its own (hardware:
    ``clock_ns()`` is not None, same time base as its stamps) counts a write that comes at
    or after t_{k+1} in ``late_writes`` and applies it all the same (nothing better is left
    to do: the command is the newest there is). A driver without one (a simulator, whose
    time advances only when it is written) is never late.
T5. A free-running driver may be read again before the last sample was written (the loop
    missed a cycle): counted in ``missed_writes``, the hardware keeps the last torque. A
    simulator cannot: its next sample needs the write (:class:`TimingError`).

Faults of the hardware itself (or the simulation) are :class:`DriverError`; a state outside
the safe / modelled range is its subclass :class:`OutOfRange`. ``close()`` leaves the arm
safe (zero torque) and is idempotent.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GRID_TOLERANCE_NS",
    "DriverError",
    "HardwareInterface",
    "InterfaceCounters",
    "OutOfRange",
    "Sample",
    "SampleGrid",
    "TimingError",
]

#: Largest distance (ns) of a stamp from its grid point t0 + k·dt that still counts as on the grid.
#: 1 µs: more than a stamp that went through float seconds can be off (a double carries about
#: 16 digits: ~0.25 µs at 2**31 s), far less than any sample period.
GRID_TOLERANCE_NS = 1_000


class TimingError(RuntimeError):
    """A timing rule of the interface (T1-T5) was broken: by the caller, or by the driver's samples."""


class DriverError(RuntimeError):
    """The hardware (or the simulation) failed; the loop must stop."""


class OutOfRange(DriverError):
    """The arm's state left the range where it is safe (hardware) or where the model is physics."""


def _pair(name: str, values: ArrayLike) -> NDArray[np.float64]:
    """Two finite floats as a read-only array (a copy); ValueError names ``name``."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.shape == (2,):
        # what drivers pass every sample: no reshape, no temporaries
        if math.isfinite(values.item(0)) and math.isfinite(values.item(1)):
            a = values.copy()
            a.setflags(write=False)
            return a
        raise ValueError(f"{name}: expected 2 finite numbers, got {values!r}")
    try:
        a = np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected 2 finite numbers, got {values!r}") from None
    if a.shape != (2,) or not np.isfinite(a).all():
        raise ValueError(f"{name}: expected 2 finite numbers, got {values!r}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Sample:
    """One sample k of the arm, as a driver reads it.

    stamp_ns : t_k, the driver's clock (integer ns, any origin).
    strain : y1, y2, the strain-gauge outputs (eq. 6).
    theta : θ1, θ2 (rad), the potentiometers (eq. 7).
    torque : τ1, τ2 (N m) applied over [t_{k-1}, t_k) (zeros at the first sample), None if the
        driver cannot tell (the estimator then assumes the command it saw was applied).
    """

    stamp_ns: int
    strain: NDArray[np.float64]
    theta: NDArray[np.float64]
    torque: NDArray[np.float64] | None

    def __post_init__(self) -> None:
        if isinstance(self.stamp_ns, bool) or not isinstance(self.stamp_ns, int | np.integer):
            raise ValueError(f"stamp_ns: expected integer nanoseconds, got {self.stamp_ns!r}")
        object.__setattr__(self, "stamp_ns", int(self.stamp_ns))
        object.__setattr__(self, "strain", _pair("strain", self.strain))
        object.__setattr__(self, "theta", _pair("theta", self.theta))
        if self.torque is not None:
            object.__setattr__(self, "torque", _pair("torque", self.torque))

    @property
    def y(self) -> NDArray[np.float64]:
        """The observation of eq. (13): [y1, y2, θ1, θ2]."""
        return np.concatenate([self.strain, self.theta])


class SampleGrid:
    """The sample times t0 + k·dt of a driver, k = 0, 1, ...; what is "on the grid".

    A stamp is on the grid when it lies within ``tolerance_ns`` of a grid point; it then
    stands for that sample k. Plant, estimator and controller apply the same rule
    (docs/design.md, "Driver clock").
    """

    def __init__(self, dt_ns: int, t0_ns: int = 0, tolerance_ns: int = GRID_TOLERANCE_NS) -> None:
        self.dt_ns = int(dt_ns)
        if self.dt_ns <= 0:
            raise ValueError(f"dt_ns: must be positive, got {dt_ns}")
        self.t0_ns = int(t0_ns)
        self.tolerance_ns = int(tolerance_ns)
        if not 0 <= 2 * self.tolerance_ns < self.dt_ns:
            raise ValueError(f"tolerance_ns: must be in [0, dt/2), got {tolerance_ns} for dt = {dt_ns} ns")

    def nearest(self, t_ns: int) -> tuple[int, int]:
        """(k, t_ns − (t0 + k·dt)) for the grid point nearest t_ns (k may be negative)."""
        rel = int(t_ns) - self.t0_ns
        k = (rel + self.dt_ns // 2) // self.dt_ns
        return k, rel - k * self.dt_ns

    def index(self, t_ns: int) -> int | None:
        """Sample index k of an on-grid stamp, None when the stamp is off the grid."""
        k, off = self.nearest(t_ns)
        return k if abs(off) <= self.tolerance_ns else None

    def stamp(self, k: int) -> int:
        """Stamp t0 + k·dt of sample k (ns)."""
        return self.t0_ns + int(k) * self.dt_ns


@dataclass
class InterfaceCounters:
    """What the timing rules let through and counted (T2, T4, T5)."""

    reads: int = 0
    writes: int = 0
    late_writes: int = 0  # T4: the write of sample k at or after t_{k+1} (driver clock)
    missed_writes: int = 0  # T5: read again before the last sample was written (free-running only)
    skipped_samples: int = 0  # T2: grid points between two consecutive reads


class HardwareInterface(ABC):
    """Base of every arm driver: configure, read, write (and close), with timing rules T1-T5.

    Subclasses implement ``on_configure`` (returns the sample period in ns), ``on_read``
    (the next sample) and ``on_write`` (apply the torque); free-running hardware also
    ``clock_ns``. See the module docstring for the rules.
    """

    def __init__(self) -> None:
        self.dt_ns = 0
        self.counters = InterfaceCounters()
        self.grid: SampleGrid | None = None  # set by the first read (t0 = its stamp)
        self._configured = False
        self._closed = False
        self._last: Sample | None = None
        self._written = True  # the last read sample has been written (True before the first read)

    # ---------------------------------------------------------------- hooks
    @abstractmethod
    def on_configure(self, params: Mapping[str, Any]) -> int:
        """Set the driver up from ``params``; return its sample period dt in integer ns."""

    @abstractmethod
    def on_read(self) -> Sample:
        """Return the next sample (blocking until it exists, on hardware)."""

    @abstractmethod
    def on_write(self, stamp_ns: int, torque: NDArray[np.float64]) -> None:
        """Apply ``torque`` (2 finite N m, read-only) as the command of the sample stamped ``stamp_ns``."""

    def clock_ns(self) -> int | None:
        """The driver's clock now, in the time base of its stamps; None: no clock of its own (a simulator)."""
        return None

    def on_close(self) -> None:
        """Leave the arm safe (zero torque, brakes) and release the hardware."""
        return None

    # ---------------------------------------------------------------- API
    @property
    def configured(self) -> bool:
        """``configure`` has succeeded."""
        return self._configured

    @property
    def last_sample(self) -> Sample | None:
        """The sample last returned by ``read`` (None before the first)."""
        return self._last

    @property
    def awaiting_write(self) -> bool:
        """A sample has been read and not written yet."""
        return not self._written

    def configure(self, params: Mapping[str, Any]) -> None:
        """T1: set the driver up once; afterwards ``dt_ns`` is its sample period."""
        if self._configured:
            raise TimingError("configure: the driver is configured already")
        dt_ns = self.on_configure(params)
        if isinstance(dt_ns, bool) or not isinstance(dt_ns, int | np.integer) or dt_ns <= 0:
            raise DriverError(f"on_configure: must return the sample period in ns (> 0), got {dt_ns!r}")
        self.dt_ns = int(dt_ns)
        self._configured = True

    def _require(self, what: str) -> None:
        if not self._configured:
            raise TimingError(f"{what}: configure() first (T1)")
        if self._closed:
            raise TimingError(f"{what}: the driver is closed")

    def read(self) -> Sample:
        """T2: the driver's next sample (on its grid, newer than the last one)."""
        self._require("read")
        if not self._written:
            if self.clock_ns() is None:
                assert self._last is not None
                raise TimingError(
                    f"read: the sample stamped {self._last.stamp_ns} ns has not been written; a driver "
                    "without a clock of its own advances only when written (T5)"
                )
            self.counters.missed_writes += 1
        sample = self.on_read()
        if not isinstance(sample, Sample):
            raise DriverError(f"on_read: must return a Sample, got {type(sample).__name__}")
        if self.grid is None:
            self.grid = SampleGrid(self.dt_ns, sample.stamp_ns)
        else:
            assert self._last is not None
            k, off = self.grid.nearest(sample.stamp_ns)
            k_last = self.grid.index(self._last.stamp_ns)
            assert k_last is not None
            if abs(off) > self.grid.tolerance_ns or k <= k_last:
                raise TimingError(
                    f"read: sample stamped {sample.stamp_ns} ns is "
                    + ("off the driver's grid" if abs(off) > self.grid.tolerance_ns else "not newer")
                    + f" (last {self._last.stamp_ns} ns, t0 {self.grid.t0_ns} ns, dt {self.dt_ns} ns) (T2)"
                )
            self.counters.skipped_samples += k - k_last - 1
        self.counters.reads += 1
        self._last = sample
        self._written = False
        return sample

    def write(self, stamp_ns: int, torque: ArrayLike) -> bool:
        """T3/T4: apply ``torque`` as the command of the sample stamped ``stamp_ns``; False if it was late.

        The torque acts from now until the next write (zero-order hold). A late write
        (at or after t_{k+1} by the driver's clock) is applied and counted in ``late_writes``.
        """
        self._require("write")
        f = _pair("torque", torque)
        last = self._last
        if last is None or int(stamp_ns) != last.stamp_ns:
            raise TimingError(
                f"write: stamp {stamp_ns} ns is not the last sample read "
                f"({'none yet' if last is None else f'{last.stamp_ns} ns'}) (T3)"
            )
        if self._written:
            raise TimingError(f"write: the sample stamped {stamp_ns} ns has been written already (T3)")
        now = self.clock_ns()
        late = now is not None and int(now) >= last.stamp_ns + self.dt_ns
        self.on_write(last.stamp_ns, f)
        self._written = True
        self.counters.writes += 1
        if late:
            self.counters.late_writes += 1
        return not late

    def close(self) -> None:
        """Leave the arm safe and release it (idempotent); no read or write afterwards."""
        if self._closed:
            return
        self._closed = True
        self.on_close()

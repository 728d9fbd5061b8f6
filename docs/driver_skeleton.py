# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Skeleton of a driver for a real two-link flexible arm behind flexarm's hardware interface.

No vendor code: :class:`ArmBus` stands for whatever reaches the amplifiers and the ADCs
(EtherCAT, CAN, a DAQ card, a microcontroller on a serial line). Implement its five methods
for your hardware; :class:`RealArmDriver` is complete and keeps the timing rules of
:mod:`flexarm_sim.hardware.interface` (T1-T5). :class:`LoopbackBus` is a stand-in bus with a
virtual clock, so this file runs and is tested (flexarm_sim/test/test_hardware_interface.py)
without hardware.

The shape and the timing rules, in short:

* ``configure(params)`` once: open the bus, start sampling every ``dt`` on the hardware's
  clock, zero torque; returns nothing (the base class keeps ``dt_ns``).
* ``read()`` blocks until the next sample exists and returns it: stamp = the hardware clock
  at the sample (integer ns, any origin, on the grid t0 + k·dt), strain y1, y2, potentiometer
  θ1, θ2, and the torque actually applied over [t_{k-1}, t_k) (what was sent, after limits).
* ``write(t_k, f)`` sends f at once; it holds until the next write (zero-order hold). It is
  due before t_{k+1}; a later one is still sent and counted (``counters.late_writes``).
* ``close()`` zero torque, brakes on, bus closed.

Two ways to put it in the graph (README, "Replacing the simulator"):

1. **Driver node** (separate process, the topic contract): the generic node loads this class by
   name, ``ros2 run flexarm_sim driver --ros-args -p hardware:=docs/driver_skeleton.py:LoopbackArmDriver
   -p hardware_params:=P.yaml`` or ``flexarm launch SCENARIO --hardware ... --hardware-params P.yaml``,
   and runs ``flexarm_sim.scheduler``'s schedulers around it (with a clock of its own, as here, the
   driver's blocking ``read()`` paces the realtime loop); the scheduler applies the stale,
   off-grid, late and ``safe_stop`` rules of the driver contract.
2. **Driver interface** (in the container): the loop calls the driver directly,
   ``sample = driver.read(); f = smc(ukf(sample)); driver.write(sample.stamp_ns, f)`` in one
   thread; the topics are telemetry only.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from flexarm_sim.hardware import DriverError, HardwareInterface, OutOfRange, Sample, SampleGrid
from numpy.typing import NDArray

__all__ = ["ArmBus", "Calibration", "LoopbackArmDriver", "LoopbackBus", "RealArmDriver"]


class ArmBus(Protocol):
    """The hardware, as the driver needs it (replace with your vendor's API)."""

    def open(self, device: str, dt_ns: int) -> None:
        """Connect; sample every ``dt_ns`` on the hardware's clock (amplifiers on, zero torque)."""

    def wait_frame(self, after_ns: int, timeout_s: float) -> tuple[int, NDArray[np.float64]]:
        """Block until a sample stamped after ``after_ns`` exists; (stamp ns, 4 raw channels, V).

        Channels: strain gauge 1, 2 (bridge amplifier outputs), potentiometer 1, 2.
        Return the newest sample if several are waiting (a slow loop skips samples).
        """
        ...

    def set_torque(self, command: NDArray[np.float64]) -> None:
        """Send the two amplifier commands (A or V, see :class:`Calibration`) at once."""

    def now_ns(self) -> int:
        """The hardware clock now, the time base of the stamps."""
        ...

    def close(self) -> None:
        """Zero the amplifiers, apply the brakes, disconnect."""


@dataclass(frozen=True)
class Calibration:
    """Raw channels to SI, SI torque to amplifier commands (per joint / channel, from the data sheets)."""

    strain_gain: tuple[float, float] = (1.0e-3, 1.0e-3)  # strain per V (y of eq. 6 per V)
    strain_offset: tuple[float, float] = (0.0, 0.0)  # V at zero strain
    pot_gain: tuple[float, float] = (0.5, 0.5)  # rad per V
    pot_offset: tuple[float, float] = (2.5, 2.5)  # V at θ = 0
    amps_per_newton_metre: tuple[float, float] = (1.0, 1.0)  # 1 / (gear ratio · motor torque constant)
    torque_limit: tuple[float, float] = (20.0, 20.0)  # N m, the motors' (README: 20 N m)
    theta_limit: tuple[float, float] = (3.0, 3.0)  # rad, |θ| beyond it is out of the safe range


class RealArmDriver(HardwareInterface):
    """A real arm behind the hardware interface (see the module docstring for the rules it keeps).

    ``configure`` params: ``dt`` (s), ``device`` (bus address), ``timeout`` (s a read waits, default 10 dt).
    """

    def __init__(self, bus: ArmBus, calibration: Calibration | None = None) -> None:
        super().__init__()
        self.bus = bus
        self.cal = calibration or Calibration()
        self._applied = np.zeros(2)  # torque sent last, N m (after limits)
        self._grid: SampleGrid | None = None
        self._last_ns: int | None = None
        self._timeout_s = 0.0

    def on_configure(self, params: Mapping[str, Any]) -> int:
        """Open the bus at the sample period ``dt``; zero torque."""
        dt_ns = int(round(float(params["dt"]) * 1e9))
        self._timeout_s = float(params.get("timeout", 10 * dt_ns * 1e-9))
        self.bus.open(str(params.get("device", "")), dt_ns)
        self.bus.set_torque(np.zeros(2))
        return dt_ns

    def on_read(self) -> Sample:
        """The next sample: stamped by the hardware clock, snapped to its grid (T2), in SI units."""
        after = -(2**63) if self._last_ns is None else self._last_ns
        try:
            stamp, raw = self.bus.wait_frame(after, self._timeout_s)
        except TimeoutError as exc:
            raise DriverError(f"no sample within {self._timeout_s} s: {exc}") from None
        if self._grid is None:
            self._grid = SampleGrid(self.dt_ns, stamp)
        k, _off = self._grid.nearest(stamp)
        stamp = self._grid.stamp(k)  # a stamp jittered by the bus still names its sample
        c = self.cal
        raw = np.asarray(raw, dtype=float)
        if raw.shape != (4,) or not np.isfinite(raw).all():
            raise DriverError(f"sensor fault at {stamp} ns: channels {raw!r}")
        strain = np.multiply(c.strain_gain, raw[:2] - np.asarray(c.strain_offset))
        theta = np.multiply(c.pot_gain, raw[2:] - np.asarray(c.pot_offset))
        if np.any(np.abs(theta) > np.asarray(c.theta_limit)):
            self.bus.set_torque(np.zeros(2))
            self._applied = np.zeros(2)
            raise OutOfRange(f"joint angle {theta} rad beyond the safe range ±{c.theta_limit} rad")
        self._last_ns = stamp
        return Sample(stamp, strain, theta, self._applied)

    def on_write(self, stamp_ns: int, torque: NDArray[np.float64]) -> None:
        """Send the command at once (zero-order hold until the next); report what was sent."""
        limit = np.asarray(self.cal.torque_limit)
        tau = np.clip(torque, -limit, limit)
        self.bus.set_torque(tau * np.asarray(self.cal.amps_per_newton_metre))
        self._applied = tau

    def clock_ns(self) -> int | None:
        """The hardware clock: the base class counts writes after t_{k+1} as late (T4)."""
        return self.bus.now_ns()

    def on_close(self) -> None:
        """Zero torque, brakes, disconnect."""
        self.bus.set_torque(np.zeros(2))
        self.bus.close()


class LoopbackBus:
    """A stand-in bus with a virtual clock (``advance``): each frame is the next sample after the clock.

    The "arm" is two undamped unit inertias (θ'' = command), enough to see torque go in and
    angles come out; strain stays at zero volts above the offset. ``wall_clock``: the clock is
    wall time instead (``time.monotonic_ns`` from ``t0_ns`` on), and ``wait_frame`` blocks until
    the frame exists, as hardware does: a loop that is late finds the newest frame and skips.
    """

    def __init__(self, t0_ns: int = 5 * 10**15, wall_clock: bool = False) -> None:
        self.wall_clock = wall_clock
        self._m0 = time.monotonic_ns()
        self.t_ns = t0_ns  # any origin: a hardware clock
        self.t0_ns = t0_ns
        self.dt_ns = 0
        self.command = np.zeros(2)
        self.sent: list[NDArray[np.float64]] = []
        self.theta = np.zeros(2)
        self.rate = np.zeros(2)
        self.is_open = False

    def open(self, device: str, dt_ns: int) -> None:  # noqa: D102 - see ArmBus
        self.dt_ns, self.is_open = dt_ns, True

    def wait_frame(self, after_ns: int, timeout_s: float) -> tuple[int, NDArray[np.float64]]:  # noqa: D102
        k_after = -1 if after_ns < self.t0_ns else (after_ns - self.t0_ns) // self.dt_ns
        if self.wall_clock:  # block until the next frame exists on the wall clock
            due = self.t0_ns + (k_after + 1) * self.dt_ns
            if due - self.now_ns() > timeout_s * 1e9:
                raise TimeoutError(f"no frame within {timeout_s} s")
            while self.now_ns() < due:
                time.sleep(max(0.0, (due - self.now_ns()) * 1e-9 - 50e-6))
            self.t_ns = self.now_ns()
        k = max(k_after + 1, (self.t_ns - self.t0_ns) // self.dt_ns)
        for _ in range(k - max(k_after, 0)):  # the arm moved on while we waited
            self.rate = self.rate + self.command * self.dt_ns * 1e-9
            self.theta = self.theta + self.rate * self.dt_ns * 1e-9
        self.t_ns = max(self.t_ns, self.t0_ns + k * self.dt_ns)
        cal = Calibration()
        raw = np.concatenate(
            [np.asarray(cal.strain_offset), self.theta / cal.pot_gain[0] + cal.pot_offset[0]]
        )
        return self.t0_ns + k * self.dt_ns, raw

    def set_torque(self, command: NDArray[np.float64]) -> None:  # noqa: D102
        self.command = np.array(command, dtype=float)
        self.sent.append(self.command)

    def now_ns(self) -> int:  # noqa: D102
        if self.wall_clock:
            return self.t0_ns + time.monotonic_ns() - self._m0
        return self.t_ns

    def advance(self, ns: int) -> None:
        """Move the virtual clock on."""
        self.t_ns += int(ns)

    def close(self) -> None:  # noqa: D102
        self.is_open = False


class LoopbackArmDriver(RealArmDriver):
    """The skeleton on a wall-clock loopback bus: a driver to try the graph with, no hardware needed.

    ``flexarm launch paper_tracking --hardware docs/driver_skeleton.py:LoopbackArmDriver
    --hardware-params PARAMS --mode realtime`` (PARAMS: ``dt: 0.001``; ``clock: virtual`` for a
    deterministic lockstep run) or ``ros2 run flexarm_sim
    driver --ros-args -p hardware:=docs/driver_skeleton.py:LoopbackArmDriver ...``. Its samples
    come on the bus's wall clock (origin 5e15 ns): late writes are counted by the base class.
    """

    def __init__(self) -> None:
        super().__init__(LoopbackBus(wall_clock=True))

    def on_configure(self, params: Mapping[str, Any]) -> int:
        """The skeleton's parameters, and ``clock``: ``wall`` or ``virtual``.

        ``wall`` (default): frames come every dt of wall time, as on hardware; ``virtual``: the
        next frame at once, a clock that moves by the samples read (a deterministic bus for
        lockstep runs and tests).
        """
        clock = str(params.get("clock", "wall"))
        if clock not in ("wall", "virtual"):
            raise ValueError(f"clock: expected wall or virtual, got {clock!r}")
        self.bus.wall_clock = clock == "wall"
        return super().on_configure({k: v for k, v in params.items() if k != "clock"})


if __name__ == "__main__":  # a few cycles on the loopback bus
    drv = RealArmDriver(LoopbackBus())
    drv.configure({"dt": 0.001})
    for _ in range(5):
        s = drv.read()
        drv.write(s.stamp_ns, (0.5, -0.5))
    drv.close()
    print(f"{drv.counters}; last sample {s}")

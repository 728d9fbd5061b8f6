# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The hardware interface (flexarm_sim.hardware) against a fake driver: timing rules T1-T5, late writes.

Also the simulator as a driver (SimDriver): the same samples as the core Plant stepped by hand.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from flexarm_sim.core.simulation import Impulse
from flexarm_sim.hardware import (
    GRID_TOLERANCE_NS,
    DriverError,
    OutOfRange,
    Sample,
    SampleGrid,
    TimingError,
)
from flexarm_sim.hardware.fake import FakeDriver
from flexarm_sim.hardware.sim_driver import SimDriver, config_from_parameters
from flexarm_sim.plant_config import ConfigError, build_plant

DT = 1_000_000


def configured(free_running: bool = False, t0_ns: int = 0, **kw: object) -> FakeDriver:
    d = FakeDriver(free_running=free_running, **kw)
    d.configure({"dt_ns": DT, "t0_ns": t0_ns})
    return d


# --- T1: configure first, once --------------------------------------------------------


def test_configure_first_and_once() -> None:
    d = FakeDriver()
    assert not d.configured
    with pytest.raises(TimingError, match="configure"):
        d.read()
    with pytest.raises(TimingError, match="configure"):
        d.write(0, (0.0, 0.0))
    d.configure({"dt_ns": 2_000_000})
    assert d.configured and d.dt_ns == 2_000_000
    with pytest.raises(TimingError, match="configured already"):
        d.configure({})


def test_a_driver_must_report_its_period() -> None:
    class NoPeriod(FakeDriver):
        def on_configure(self, params: object) -> int:
            return 0

    with pytest.raises(DriverError, match="sample period"):
        NoPeriod().configure({})


# --- T2/T3: read and write alternate, stamps on the grid ---------------------------------


def test_read_write_cycle_any_clock_origin() -> None:
    d = configured(t0_ns=10**15)  # a driver clock at 10^6 s
    for k in range(5):
        s = d.read()
        assert s.stamp_ns == 10**15 + k * DT
        assert np.array_equal(s.torque, [0.1 * (k - 1), 0.0] if k else [0.0, 0.0])  # over [t_{k-1}, t_k)
        assert d.write(s.stamp_ns, (0.1 * k, 0.0)) is True
    assert d.grid is not None and d.grid.t0_ns == 10**15
    c = d.counters
    assert (c.reads, c.writes, c.late_writes, c.missed_writes, c.skipped_samples) == (5, 5, 0, 0, 0)
    assert [w[0] for w in d.writes] == [10**15 + k * DT for k in range(5)]


def test_write_needs_the_last_read_stamp_once_and_finite_torque() -> None:
    d = configured()
    with pytest.raises(TimingError, match="none yet"):
        d.write(0, (0.0, 0.0))  # nothing read
    s = d.read()
    with pytest.raises(TimingError, match="not the last sample read"):
        d.write(s.stamp_ns + DT, (0.0, 0.0))  # a sample not read
    with pytest.raises(TimingError, match="not the last sample read"):
        d.write(s.stamp_ns + 1, (0.0, 0.0))  # the interface wants the exact stamp
    for bad in ((np.nan, 0.0), (0.0, np.inf), (1.0,), (1.0, 2.0, 3.0), "ab"):
        with pytest.raises(ValueError, match="torque"):
            d.write(s.stamp_ns, bad)
    assert d.writes == [] and d.awaiting_write  # nothing applied
    assert d.write(s.stamp_ns, (0.5, -0.5))
    with pytest.raises(TimingError, match="written already"):
        d.write(s.stamp_ns, (0.5, -0.5))
    assert len(d.writes) == 1 and not d.awaiting_write


def test_a_simulator_cannot_be_read_twice_without_a_write() -> None:
    d = configured()
    d.read()
    with pytest.raises(TimingError, match="advances only when written"):
        d.read()


def test_driver_samples_off_the_grid_or_not_newer_are_a_fault() -> None:
    class Bad(FakeDriver):
        stamps: list[int] = []

        def on_read(self) -> Sample:
            s = super().on_read()
            return Sample(self.stamps.pop(0), s.strain, s.theta, s.torque)

    d = Bad()
    d.configure({"dt_ns": DT})
    d.stamps = [0, DT + GRID_TOLERANCE_NS + 1]
    d.write(d.read().stamp_ns, (0.0, 0.0))
    with pytest.raises(TimingError, match="off the driver's grid"):
        d.read()
    d2 = Bad()
    d2.configure({"dt_ns": DT})
    d2.stamps = [5 * DT, 5 * DT]
    d2.write(d2.read().stamp_ns, (0.0, 0.0))
    with pytest.raises(TimingError, match="not newer"):
        d2.read()

    class NotASample(FakeDriver):
        def on_read(self) -> Sample:
            return (0, 0.0)  # type: ignore[return-value]

    d3 = NotASample()
    d3.configure({})
    with pytest.raises(DriverError, match="must return a Sample"):
        d3.read()


# --- T4/T5: a free-running driver counts late writes, missed writes, skipped samples -------


def test_a_late_write_is_applied_and_counted() -> None:
    d = configured(free_running=True)
    s0 = d.read()
    d.advance(DT - 1)  # just before t_1: on time
    assert d.write(s0.stamp_ns, (1.0, 0.0)) is True
    s1 = d.read()  # the blocking read waits for t_1
    assert s1.stamp_ns == DT and d.clock_ns() == DT
    d.advance(DT)  # exactly t_2: late
    assert d.write(s1.stamp_ns, (2.0, 0.0)) is False
    assert d.counters.late_writes == 1 and d.counters.writes == 2
    assert np.array_equal(d.applied, [2.0, 0.0])  # applied all the same: it is the newest command
    assert [w[2] for w in d.writes] == [DT - 1, 2 * DT]  # the driver's clock at each write
    # the late write cost a sample: the next read is t_2 (its time has come), not a skipped one
    s2 = d.read()
    assert s2.stamp_ns == 2 * DT and d.counters.skipped_samples == 0


def test_a_slow_loop_skips_samples_and_missed_writes_are_counted() -> None:
    d = configured(free_running=True)
    d.write(d.read().stamp_ns, (0.0, 0.0))
    d.advance(int(3.5 * DT))  # the loop slept through t_1 and t_2
    s = d.read()
    assert s.stamp_ns == 3 * DT and d.counters.skipped_samples == 2
    d.advance(DT)
    s = d.read()  # no write for t_3: the hardware holds the last torque
    assert s.stamp_ns == 4 * DT and d.counters.missed_writes == 1
    assert d.write(s.stamp_ns, (0.0, 1.0)) is True


# --- close ----------------------------------------------------------------------------


def test_close_is_idempotent_and_final() -> None:
    d = configured()
    d.write(d.read().stamp_ns, (1.0, 1.0))
    d.close()
    d.close()
    assert d.closed_calls == 1 and np.array_equal(d.applied, [0.0, 0.0])
    with pytest.raises(TimingError, match="closed"):
        d.read()


# --- Sample and SampleGrid --------------------------------------------------------------


def test_sample_is_checked_and_read_only() -> None:
    s = Sample(7, [1e-6, 2e-6], (0.6, -0.72), None)
    assert s.torque is None and np.array_equal(s.y, [1e-6, 2e-6, 0.6, -0.72])
    with pytest.raises(ValueError):
        s.strain[0] = 1.0
    for bad in (dict(strain=(np.nan, 0.0)), dict(theta=(0.0,)), dict(torque=(0.0, np.inf))):
        args = dict(stamp_ns=0, strain=(0.0, 0.0), theta=(0.0, 0.0), torque=(0.0, 0.0)) | bad
        with pytest.raises(ValueError, match=next(iter(bad))):
            Sample(**args)
    with pytest.raises(ValueError, match="stamp_ns"):
        Sample(0.5, (0.0, 0.0), (0.0, 0.0), None)  # type: ignore[arg-type]


def test_grid_tolerance_and_origin() -> None:
    g = SampleGrid(DT, t0_ns=10**15)
    assert g.index(10**15) == 0 and g.index(10**15 + 7 * DT) == 7
    assert g.index(10**15 + 7 * DT + GRID_TOLERANCE_NS) == 7
    assert g.index(10**15 + 7 * DT - GRID_TOLERANCE_NS) == 7
    assert g.index(10**15 + 7 * DT + GRID_TOLERANCE_NS + 1) is None
    assert g.index(10**15 + DT // 2) is None
    assert g.index(10**15 - 3 * DT) == -3  # before t0: on the grid, negative index
    assert g.stamp(3) == 10**15 + 3 * DT
    # a stamp that went through float seconds stays on the grid, even near 2**31 s
    k = 2**31 * 1000 - 1
    t_float = int(round((k * 1e-3) * 1e9))
    assert t_float != k * DT and SampleGrid(DT).index(t_float) == k
    with pytest.raises(ValueError, match="tolerance"):
        SampleGrid(DT, tolerance_ns=DT // 2)
    with pytest.raises(ValueError, match="dt_ns"):
        SampleGrid(0)


# --- purity -----------------------------------------------------------------------------


def test_hardware_and_scheduler_do_not_import_rclpy() -> None:
    code = (
        "import sys\n"
        "import flexarm_sim.hardware, flexarm_sim.hardware.sim_driver, flexarm_sim.hardware.fake\n"
        "import flexarm_sim.scheduler\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py'))\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# --- the simulator as a driver -----------------------------------------------------------

PARAMS = {
    "duration": 0.05,
    "seed": 5,
    "collision_link": 1,
    "collision_position": 0.15,
    "collision_time": 0.02,
}


def test_sim_driver_is_the_core_plant_sample_for_sample() -> None:
    cfg = config_from_parameters(PARAMS)
    ref = build_plant(cfg, warmup=False).plant
    d = SimDriver(warmup=False)
    d.configure(PARAMS)
    assert d.dt_ns == 1_000_000 and d.last_k == 50
    applied = np.zeros(2)
    for k in range(d.last_k + 1):
        s = d.read()
        y = ref.measure()
        assert s.stamp_ns == k * d.dt_ns
        assert np.array_equal(s.strain, y[:2]) and np.array_equal(s.theta, y[2:4])
        assert np.array_equal(s.torque, applied)
        truth = d.truth()
        assert np.array_equal(truth.state, ref.state)
        if k == d.last_k:
            break
        f = np.array([0.01 * (k % 5), -0.02])
        d.write(s.stamp_ns, f)
        event = ref.step(f)
        assert d.truth().collision_applied == event == (k + 1 == 20)
        applied = f
    assert d.counters.late_writes == 0 and d.counters.writes == d.last_k


def test_sim_driver_configuration_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match="^dt:"):
        SimDriver(warmup=False).configure({"dt": -1.0})
    with pytest.raises(ConfigError, match="arm.tip_mass1"):
        SimDriver(warmup=False).configure({"arm.tip_mass1": -0.3})


def test_sim_driver_inject_and_faults() -> None:
    d = SimDriver(warmup=False)
    d.configure({"duration": 0.05})
    d.write(d.read().stamp_ns, (0.0, 0.0))
    ok, text = d.inject(2, 0.2, 0.01, 0.0)
    assert ok and "sample 2" in text
    assert not d.inject(1, 0.2, 0.01, 0.001)[0]  # not after the current time t_1
    assert not d.inject(1, 0.2, 0.01, 1.0)[0]  # after the end of the run
    assert not d.inject(3, 0.2, 0.01, 0.0)[0]
    assert isinstance(d.core.plant.events[0], Impulse)  # type: ignore[union-attr]
    s = d.read()

    def fail(exc: Exception) -> None:
        def step(f: object) -> bool:
            raise exc

        d.core.plant.step = step  # type: ignore[union-attr, method-assign]

    fail(FloatingPointError("state is not finite"))
    with pytest.raises(OutOfRange, match="state not finite in the step from k = 1"):
        d.write(s.stamp_ns, (0.0, 0.0))
    fail(ValueError("boom"))
    with pytest.raises(DriverError, match="simulation failed in the step from k = 1: boom"):
        d.write(s.stamp_ns, (0.0, 0.0))


# --- the driver skeleton of docs/ keeps working -------------------------------------------------


def _skeleton() -> Any:
    path = Path(__file__).resolve().parents[2] / "docs" / "driver_skeleton.py"
    spec = importlib.util.spec_from_file_location("flexarm_driver_skeleton", path)
    assert spec and spec.loader, path
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_driver_skeleton_on_the_loopback_bus() -> None:
    sk = _skeleton()
    bus = sk.LoopbackBus()
    d = sk.RealArmDriver(bus)
    d.configure({"dt": 0.001})
    assert bus.is_open and d.dt_ns == DT
    for _ in range(5):
        s = d.read()
        assert d.write(s.stamp_ns, (50.0, -0.5))  # on time: the virtual clock stands still
    s = d.read()
    assert s.stamp_ns == bus.t0_ns + 5 * DT  # the hardware's clock origin
    assert np.array_equal(s.torque, [20.0, -0.5])  # what was sent: clipped to the motor limit
    assert s.theta[0] > 0 > s.theta[1]  # the loopback arm turned
    bus.advance(int(2.5 * DT))  # the loop was slow: the write comes after t_6 (and t_7)
    assert d.write(s.stamp_ns, (0.0, 0.0)) is False
    assert d.counters.late_writes == 1 and np.array_equal(bus.sent[-1], [0.0, 0.0])
    s = d.read()  # and the newest sample is t_7: t_6 was skipped
    assert s.stamp_ns == bus.t0_ns + 7 * DT and d.counters.skipped_samples == 1
    bus.theta = np.array([4.0, 0.0])
    d.write(s.stamp_ns, (1.0, 1.0))
    with pytest.raises(OutOfRange, match="safe range"):
        d.read()
    assert np.array_equal(bus.sent[-1], [0.0, 0.0])
    d.close()
    assert not bus.is_open

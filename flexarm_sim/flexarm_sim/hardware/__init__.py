# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Hardware interface of the arm (ros2_control's SystemInterface shape) and the simulator behind it.

Pure Python: plain numpy and floats, stamps in integer nanoseconds, no rclpy import
(a test keeps it so). :mod:`.interface` is the contract a driver implements,
:mod:`.sim_driver` the simulated arm that implements it; the timing of the loop around
a driver lives in :mod:`flexarm_sim.scheduler`.
"""

from flexarm_sim.hardware.interface import (
    GRID_TOLERANCE_NS,
    DriverError,
    HardwareInterface,
    InterfaceCounters,
    OutOfRange,
    Sample,
    SampleGrid,
    TimingError,
)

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

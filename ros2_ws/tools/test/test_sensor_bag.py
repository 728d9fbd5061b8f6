# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The per-sample pairing of a bag's sensor halves (flexarm_tools.sensor_bag), any clock origin."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from flexarm_tools.sensor_bag import BagSensorData

T0 = 5 * 10**15  # a hardware clock's origin
DT = 1_000_000


def _data(effort: np.ndarray, cmd_t: list[int], cmd: list[list[float]], safe: list[bool]) -> BagSensorData:
    n = len(effort)
    t = T0 + DT * np.arange(n)
    return BagSensorData(
        path=Path("x"),
        strain_t=t,
        strain=np.arange(2 * n, dtype=float).reshape(n, 2),
        pot_t=t[::-1].copy(),  # out of order: pairing is by stamp
        theta=(10 + np.arange(2 * n, dtype=float).reshape(n, 2))[::-1].copy(),
        effort=effort[::-1].copy(),
        cmd_t=np.array(cmd_t, dtype=np.int64),
        cmd=np.array(cmd, dtype=float).reshape(-1, 2),
        cmd_safe=np.array(safe, dtype=bool),
        seq_kind=np.zeros(0, dtype=np.int8),
        seq_index=np.zeros(0, dtype=np.int64),
    )


def test_samples_pair_by_stamp_and_take_the_effort() -> None:
    eff = np.array([[0.0, 0.0], [1.0, -1.0], [2.0, -2.0]])
    t, y, applied = _data(eff, [], [], []).samples()
    assert list(t) == [T0, T0 + DT, T0 + 2 * DT]
    np.testing.assert_array_equal(y[1], [2.0, 3.0, 12.0, 13.0])  # strain and theta of the same stamp
    np.testing.assert_array_equal(applied, eff)


@pytest.mark.parametrize("origin", [0, T0])
def test_a_driver_without_effort_gets_the_command_of_the_sample_before(origin: int) -> None:
    eff = np.full((4, 2), np.nan)
    shift = origin - T0
    cmd_t = [T0 + shift + 0 * DT, T0 + shift + 1 * DT, T0 + shift + 1 * DT + 10, T0 + shift + 2 * DT]
    d = _data(eff, cmd_t, [[1, 1], [2, 2], [9, 9], [3, 3]], [False, False, True, False])
    d.strain_t = d.strain_t + shift
    d.pot_t = d.pot_t + shift
    _, _, applied = d.samples()
    # row k: the command stamped t_{k-1} (a safe_stop never counts), row 0: nothing before
    np.testing.assert_array_equal(applied, [[0, 0], [1, 1], [2, 2], [3, 3]])

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Lockstep sample assembly: pairing by stamp, applied torque, stale/duplicate/incomplete samples."""

from __future__ import annotations

import numpy as np
from flexarm_estimator.core.assembler import SampleAssembler

DT = 1_000_000  # 1 ms in ns


def _sample(a, k, effort=None):
    out = a.add_strain(k * DT, np.array([k, -k], float))
    out += a.add_potentiometer(k * DT, np.array([0.6, -0.72]), effort)
    return out


def test_first_sample_is_update_only_and_pairs_by_stamp():
    a = SampleAssembler(DT)
    assert a.add_strain(0, np.array([1.0, 2.0])) == []
    out = a.add_potentiometer(0, np.array([0.6, -0.72]), np.zeros(2))
    assert len(out) == 1
    s = out[0]
    assert s.first and s.torques == () and s.t_ns == 0
    np.testing.assert_array_equal(s.y, [1.0, 2.0, 0.6, -0.72])


def test_effort_is_the_applied_torque():
    a = SampleAssembler(DT)
    _sample(a, 0, np.zeros(2))
    # a command for the interval exists, but the plant's report wins
    a.add_torque_command(0, np.array([9.0, 9.0]))
    (s,) = _sample(a, 1, np.array([0.1, 0.2]))
    assert s.sources == ("effort",)
    np.testing.assert_array_equal(s.torques[0], [0.1, 0.2])


def test_without_effort_waits_for_the_command_stamped_previous_sample():
    a = SampleAssembler(DT)
    _sample(a, 0)
    assert _sample(a, 1) == []  # torque over [t0, t1) unknown yet
    a.add_torque_command(5 * DT, np.array([7.0, 7.0]))  # unrelated stamp: still waiting
    assert a.counters.torque_fallbacks == 0
    (s,) = a.add_torque_command(0, np.array([0.3, -0.1]))
    assert s.t_ns == DT and s.sources == ("command",)
    np.testing.assert_array_equal(s.torques[0], [0.3, -0.1])


def test_hold_when_a_newer_sample_completes_without_command():
    a = SampleAssembler(DT)
    _sample(a, 0)
    a.add_torque_command(0, np.array([0.5, 0.5]))
    _sample(a, 1)
    assert _sample(a, 2) == []
    out = _sample(a, 3)  # sample 3 complete: command stamped t1 is not coming
    assert [s.t_ns for s in out] == [2 * DT]
    assert out[0].sources == ("hold",)
    np.testing.assert_array_equal(out[0].torques[0], [0.5, 0.5])
    assert a.counters.torque_fallbacks == 1


def test_stale_repeated_and_duplicate_halves_are_rejected():
    a = SampleAssembler(DT)
    _sample(a, 0, np.zeros(2))
    _sample(a, 1, np.zeros(2))
    assert _sample(a, 1, np.zeros(2)) == []  # repeated stamp
    assert _sample(a, 0, np.zeros(2)) == []  # goes backwards
    assert a.counters.stale == 4
    a.add_strain(2 * DT, np.zeros(2))
    a.add_strain(2 * DT, np.ones(2))  # second copy of the same half
    assert a.counters.duplicate == 1
    (s,) = a.add_potentiometer(2 * DT, np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(s.y[:2], [0.0, 0.0])  # the first copy was kept


def test_incomplete_sample_is_dropped_and_the_gap_predicted_across():
    a = SampleAssembler(DT)
    _sample(a, 0, np.zeros(2))
    a.add_torque_command(0, np.array([1.0, 1.0]))
    a.add_torque_command(DT, np.array([2.0, 2.0]))
    a.add_strain(DT, np.zeros(2))  # sample 1 loses its potentiometer half
    (s,) = _sample(a, 2, np.array([3.0, 3.0]))
    assert s.t_ns == 2 * DT
    assert a.counters.incomplete == 1 and a.counters.gap_intervals == 1
    assert s.sources == ("command", "effort")
    np.testing.assert_array_equal(np.array(s.torques), [[1.0, 1.0], [3.0, 3.0]])


def test_restart_makes_the_next_sample_update_only():
    a = SampleAssembler(DT)
    _sample(a, 0, np.zeros(2))
    a.restart()
    (s,) = _sample(a, 1, np.zeros(2))
    assert s.first and s.torques == ()


# ------------------------------------------------------------ driver clock (issue #12)


def test_backward_jump_of_a_complete_sample_is_a_driver_restart():
    a = SampleAssembler(DT)
    for k in range(100, 140):
        _sample(a, k, np.zeros(2))
    a.add_torque_command(139 * DT, np.ones(2))
    a.add_strain(140 * DT, np.zeros(2))  # a half of the old clock still pending
    # the driver restarts at t = 0: the first half alone is not a restart yet
    assert a.add_strain(0, np.array([7.0, 8.0])) == []
    assert a.counters.driver_restarts == 0
    (s,) = a.add_potentiometer(0, np.array([0.6, -0.72]), np.zeros(2))
    assert s.driver_restart and s.first and s.torques == () and s.t_ns == 0
    np.testing.assert_array_equal(s.y, [7.0, 8.0, 0.6, -0.72])
    assert a.counters.driver_restarts == 1 and a.last_t_ns == 0
    # the new clock runs on normally: one interval per sample, no stale rejections
    stale = a.counters.stale
    for k in range(1, 10):
        (s,) = _sample(a, k, np.full(2, k))
        assert s.t_ns == k * DT and not s.first and not s.driver_restart and len(s.torques) == 1
    assert a.counters.stale == stale and a.counters.driver_restarts == 1
    # the old pending half and command are gone: nothing is released at their stamps
    assert a.add_potentiometer(140 * DT, np.zeros(2), np.zeros(2)) == []


def test_a_lone_late_half_or_a_recent_repeat_is_not_a_restart():
    a = SampleAssembler(DT)
    _sample(a, 0, np.zeros(2))
    a.add_strain(DT, np.zeros(2))  # sample 1 loses its potentiometer half ...
    _sample(a, 2, np.zeros(2))
    assert a.add_potentiometer(DT, np.zeros(2), np.zeros(2)) == []  # ... which comes late
    _sample(a, 3, np.zeros(2))
    for k in range(4, 30):
        _sample(a, k, np.zeros(2))
    assert _sample(a, 25, np.zeros(2)) == []  # both halves of a recent sample again: a repeat
    assert a.counters.driver_restarts == 0 and a.counters.stale >= 3
    (s,) = _sample(a, 30, np.zeros(2))
    assert not s.first and len(s.torques) == 1


def test_forward_gap_beyond_max_gap_is_a_first_sample_without_enumerating_it():
    import time

    a = SampleAssembler(DT, max_gap=100)
    _sample(a, 0, np.zeros(2))
    (s,) = _sample(a, 100, np.zeros(2))  # exactly max_gap intervals: predicted across
    assert not s.first and len(s.torques) == 100
    t0 = time.perf_counter()
    far = 2**31 - 1  # s: the largest stamp of builtin_interfaces/Time
    out = a.add_strain(far * 1_000_000_000, np.zeros(2))
    out += a.add_potentiometer(far * 1_000_000_000, np.zeros(2), None)
    assert time.perf_counter() - t0 < 0.05  # (2e12 intervals would never finish)
    (s,) = out
    assert s.first and s.gap_reset and s.torques == ()
    assert a.counters.gap_resets == 1
    # then back to the normal clock: a driver restart, not a hang or a stale rejection forever
    (s,) = _sample(a, 101, np.zeros(2))
    assert s.driver_restart and a.counters.driver_restarts == 1


def test_forget_clock_accepts_any_next_stamp_and_keeps_the_pending_half():
    a = SampleAssembler(DT)
    for k in range(50):
        _sample(a, k, np.zeros(2))
    a.add_strain(50 * DT, np.ones(2))  # the current sample's first half is in when the reset comes
    a.forget_clock()
    (s,) = a.add_potentiometer(50 * DT, np.zeros(2), np.zeros(2))
    assert s.first and s.t_ns == 50 * DT  # the pending half was kept: lockstep does not stall
    a.forget_clock()
    (s,) = _sample(a, 3, np.zeros(2))  # older than the last stamp: accepted, no restart counted
    assert s.first and not s.driver_restart and a.counters.driver_restarts == 0


def test_safe_stop_command_never_replaces_a_real_one():
    a = SampleAssembler(DT)
    _sample(a, 0)
    a.add_torque_command(0, np.array([0.4, 0.1]))
    a.add_torque_command(0, np.zeros(2), safe_stop=True)  # the watchdog's, after the real one
    (s,) = _sample(a, 1)
    np.testing.assert_array_equal(s.torques[0], [0.4, 0.1])
    a.add_torque_command(DT, np.zeros(2), safe_stop=True)  # before the real one: replaced by it
    a.add_torque_command(DT, np.array([0.2, 0.3]))
    (s,) = _sample(a, 2)
    np.testing.assert_array_equal(s.torques[0], [0.2, 0.3])


def test_off_grid_halves_and_commands_are_refused_and_counted():
    """The plant's rule: more than 1 µs from t0 + k dt is off grid (here t0 = 7.3e5 s, any origin)."""
    t0 = 730_000 * 1_000_000_000 + 123
    a = SampleAssembler(DT)
    assert len(a.add_strain(t0, np.ones(2)) + a.add_potentiometer(t0, np.ones(2), np.zeros(2))) == 1
    off = t0 + DT + 2_000  # 2 µs late: off the grid, never rounded to sample 1
    assert a.add_strain(off, np.ones(2)) == [] and a.add_potentiometer(off, np.ones(2), np.zeros(2)) == []
    assert a.add_torque_command(t0 + DT // 2, np.ones(2)) == []
    assert a.counters.off_grid == 3
    near = t0 + 2 * DT + 800  # 0.8 µs: on the grid, sample 2
    out = a.add_strain(near, np.ones(2)) + a.add_potentiometer(near, np.ones(2), np.zeros(2))
    assert len(out) == 1 and out[0].t_ns == near and len(out[0].torques) == 2
    assert a.counters.off_grid == 3
    a.forget_clock()  # ukf/reset: a new origin, any stamp
    s = a.add_strain(5, np.ones(2)) + a.add_potentiometer(5, np.ones(2), None)
    assert len(s) == 1 and a.t0_ns == 5

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Suspend mode machine (eqs. 54-55): transitions, repeats, resume without a reference jump."""

import numpy as np
import pytest
from flexarm_controller.core.kinematics import TwoLinkKinematics
from flexarm_controller.core.supervisor import Mode, SuspendSupervisor
from flexarm_controller.core.trajectory import straight_line

KIN = TwoLinkKinematics(0.34, 0.29)
DT = 1e-3


def make(resume_from="reference"):
    return SuspendSupervisor(straight_line(0.5, 2.0), KIN, resume_from=resume_from, min_replan_time=0.5)


def test_tracking_then_suspend_holds_the_tip():
    sup = make()
    assert sup.mode is Mode.TRACKING and sup.hold_position is None
    tip = np.array([0.3, 0.2012])
    ok, msg = sup.suspend(1.0, tip, reason="collision")
    assert ok and "collision" in msg and sup.mode is Mode.SUSPENDED
    np.testing.assert_allclose(sup.hold_position, tip)
    for t in (1.0, 1.5, 2.0, 10.0):  # eq. (55): fixed at (X_c, Y_c), zero velocity
        r = sup.reference(t)
        np.testing.assert_allclose(r.p, tip)
        np.testing.assert_allclose(r.dp, 0.0)


def test_repeated_requests_answer_false_and_change_nothing():
    sup = make()
    ok, msg = sup.resume(0.5)
    assert not ok and "tracking" in msg and sup.mode is Mode.TRACKING
    assert sup.suspend(1.0, [0.3, 0.2])[0]
    ok, msg = sup.suspend(1.2, [0.1, 0.4])
    assert not ok and "already suspended" in msg
    np.testing.assert_allclose(sup.hold_position, [0.3, 0.2])  # the first hold point stays
    assert sup.resume(1.5)[0]
    ok, msg = sup.resume(1.6)
    assert not ok and sup.mode is Mode.TRACKING
    assert sup.suspend_count == 1 and sup.resume_count == 1


def test_resume_has_no_reference_jump_and_reaches_the_goal():
    sup = make()
    line = straight_line(0.5, 2.0)
    hold = line.sample(1.0).p + np.array([0.002, -0.001])  # tip a little off the line
    sup.suspend(1.0, hold)
    t_r = 1.7
    before = sup.reference(t_r)
    ok, msg = sup.resume(t_r)
    assert ok, msg
    after = sup.reference(t_r)
    np.testing.assert_allclose(after.p, before.p, atol=1e-15)
    np.testing.assert_allclose(after.dp, 0.0, atol=1e-15)
    # continuous: one sample later the reference moved by much less than a millimetre
    assert np.linalg.norm(sup.reference(t_r + DT).p - before.p) < 1e-6
    end = sup.trajectory.end_time
    np.testing.assert_allclose(sup.reference(end + 0.1).p, [0.0, 0.5], atol=1e-14)
    # the rest of the path takes no harder an acceleration than the line: half the line left ->
    # 2 s x sqrt(1/2) (trajectory.remaining)
    assert end - t_r == pytest.approx(2.0 * np.sqrt(0.5), abs=0.02)
    # joint references are continuous too (IK of continuous points)
    j0 = KIN.joint_reference(before)
    j1 = KIN.joint_reference(sup.reference(t_r + DT))
    assert np.max(np.abs(j1.theta - j0.theta)) < 1e-5


def test_resume_from_tip_starts_at_the_tip():
    sup = make(resume_from="tip")
    sup.suspend(1.0, [0.25, 0.25])
    ok, _ = sup.resume(2.0)
    assert not ok  # needs the tip
    ok, _ = sup.resume(2.0, tip=[0.252, 0.249])
    assert ok
    np.testing.assert_allclose(sup.reference(2.0).p, [0.252, 0.249])


def test_suspend_again_after_resume_and_bad_tips_never_raise():
    sup = make()
    assert sup.suspend(0.5, [0.45, 0.05])[0]
    assert sup.resume(0.6)[0]
    ok, msg = sup.suspend(0.8, [np.nan, 0.1])
    assert not ok and "finite" in msg and sup.mode is Mode.TRACKING
    # a tip estimate outside the workspace (deflected arm stretched out) is held inside it
    ok, msg = sup.suspend(0.9, [0.7, 0.0])
    assert ok and "outside" in msg
    assert np.linalg.norm(sup.hold_position) <= KIN.reach_max
    assert sup.suspend_count == 2


def test_bad_construction():
    with pytest.raises(ValueError, match="resume_from"):
        SuspendSupervisor(straight_line(), KIN, resume_from="there")
    with pytest.raises(ValueError, match="outside"):
        SuspendSupervisor(straight_line(0.7), KIN)

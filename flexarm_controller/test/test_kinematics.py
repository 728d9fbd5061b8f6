# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Rigid inverse kinematics of eqs. (37)-(40) and its analytic derivatives."""

import math

import numpy as np
import pytest
from flexarm_controller.core.kinematics import TwoLinkKinematics
from flexarm_controller.core.trajectory import TipReference, straight_line

L1, L2 = 0.34, 0.29  # l1 + h1, l2 + h2 of Table 1 (the model's values are checked in test_design)


def test_paper_initial_angles():
    th = TwoLinkKinematics(L1, L2).inverse([0.5, 0.0])
    assert th[0] == pytest.approx(0.60, abs=0.01) and th[1] == pytest.approx(-0.72, abs=0.01)
    th_m = TwoLinkKinematics(L1, L2, elbow=-1).inverse([0.5, 0.0])
    np.testing.assert_allclose(th_m, -th)  # mirrored branch about the X axis


@pytest.mark.parametrize("elbow", [1, -1])
def test_forward_of_inverse_is_identity(elbow):
    kin = TwoLinkKinematics(L1, L2, elbow)
    rng = np.random.default_rng(3)
    for _ in range(200):
        L = rng.uniform(abs(L1 - L2) + 1e-3, L1 + L2 - 1e-3)
        a = rng.uniform(-math.pi, math.pi)
        p = np.array([L * math.cos(a), L * math.sin(a)])
        np.testing.assert_allclose(kin.forward(kin.inverse(p)), p, atol=1e-12)
    # quadrant-correct psi at the goal (0, D): X = 0
    np.testing.assert_allclose(kin.forward(kin.inverse([0.0, 0.5])), [0.0, 0.5], atol=1e-12)


def test_joint_rates_match_finite_differences_along_the_line():
    kin = TwoLinkKinematics(L1, L2)
    tr = straight_line(0.5, 2.0)
    h = 1e-6
    for t in np.linspace(0.1, 1.9, 10):
        jr = kin.joint_reference(tr.sample(t))
        th_p = kin.inverse(tr.sample(t + h).p)
        th_m = kin.inverse(tr.sample(t - h).p)
        np.testing.assert_allclose(jr.dtheta, (th_p - th_m) / (2 * h), rtol=1e-6, atol=1e-9)
        d_p = kin.joint_reference(tr.sample(t + h)).dtheta
        d_m = kin.joint_reference(tr.sample(t - h)).dtheta
        np.testing.assert_allclose(jr.ddtheta, (d_p - d_m) / (2 * h), rtol=1e-5, atol=1e-7)
        # J theta_dot = p_dot
        np.testing.assert_allclose(kin.jacobian(jr.theta) @ jr.dtheta, tr.sample(t).dp, atol=1e-14)


def test_unreachable_points_name_the_point_and_the_reach():
    kin = TwoLinkKinematics(L1, L2)
    with pytest.raises(ValueError, match=r"\(0\.7, 0\.1\).*0\.05.*0\.63"):
        kin.inverse([0.7, 0.1])
    with pytest.raises(ValueError, match=r"\(0\.01, 0\.02\)"):
        kin.inverse([0.01, 0.02])
    with pytest.raises(ValueError, match="outside"):
        kin.check_reachable([0.0, 0.64])
    kin.check_reachable([0.0, 0.62])
    # a segment whose ends are reachable but that passes through the inner hole
    with pytest.raises(ValueError, match="outside"):
        kin.check_path(np.array([[0.2, -0.01], [-0.2, 0.01]]))
    kin.check_path(straight_line(0.5).points)
    # the paper's line with D > L1 + L2 is refused
    with pytest.raises(ValueError, match="0.63"):
        kin.check_path(straight_line(0.65).points)


def test_singular_configuration_with_motion_is_refused():
    kin = TwoLinkKinematics(L1, L2)
    at_rest = TipReference(np.array([L1 + L2, 0.0]), np.zeros(2), np.zeros(2))
    jr = kin.joint_reference(at_rest)
    np.testing.assert_allclose(jr.theta, [0.0, 0.0], atol=1e-7)
    moving = TipReference(np.array([L1 + L2, 0.0]), np.array([0.0, 0.1]), np.zeros(2))
    with pytest.raises(ValueError, match="singular"):
        kin.joint_reference(moving)


def test_bad_construction():
    with pytest.raises(ValueError):
        TwoLinkKinematics(0.0, 0.29)
    with pytest.raises(ValueError, match="elbow"):
        TwoLinkKinematics(L1, L2, elbow=0)

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Reference trajectories: quintic law, straight line of eq. (56), waypoints, re-planning."""

import numpy as np
import pytest
from flexarm_controller.core.trajectory import (
    FixedPoint,
    WaypointTrajectory,
    quintic,
    straight_line,
)


def _num_deriv(fun, t, h=1e-6):
    return (fun(t + h) - fun(t - h)) / (2 * h)


def test_quintic_boundary_conditions_and_derivatives():
    assert quintic(0.0) == (0.0, 0.0, 0.0)
    assert quintic(1.0) == (1.0, 0.0, 0.0)
    assert quintic(-0.3) == (0.0, 0.0, 0.0) and quintic(1.7) == (1.0, 0.0, 0.0)
    assert quintic(0.5)[0] == pytest.approx(0.5)
    for tau in np.linspace(0.05, 0.95, 19):
        s, ds, dds = quintic(tau)
        assert ds == pytest.approx(_num_deriv(lambda x: quintic(x)[0], tau), rel=1e-6, abs=1e-8)
        assert dds == pytest.approx(_num_deriv(lambda x: quintic(x)[1], tau), rel=1e-6, abs=1e-7)
    # continuity of velocity and acceleration at the ends (they vanish there)
    assert abs(quintic(1e-4)[1]) < 1e-6 and abs(quintic(1e-4)[2]) < 1e-2
    assert abs(quintic(1 - 1e-4)[1]) < 1e-6 and abs(quintic(1 - 1e-4)[2]) < 1e-2


def test_straight_line_follows_eq_56():
    D, T = 0.5, 2.0
    tr = straight_line(D, T, start_time=0.0)
    ts = np.linspace(-0.5, 3.0, 351)
    pts = np.array([tr.sample(t).p for t in ts])
    np.testing.assert_allclose(pts.sum(axis=1), D, atol=1e-15)  # X + Y = D
    np.testing.assert_allclose(tr.sample(0.0).p, [D, 0.0])
    np.testing.assert_allclose(tr.sample(-1.0).p, [D, 0.0])
    np.testing.assert_allclose(tr.sample(T).p, [0.0, D], atol=1e-15)
    np.testing.assert_allclose(tr.sample(2.7).p, [0.0, D], atol=1e-15)
    for t in (0.0, T, 2.5):
        np.testing.assert_allclose(tr.sample(t).dp, 0.0, atol=1e-15)
        np.testing.assert_allclose(tr.sample(t).ddp, 0.0, atol=1e-15)
    # X decreases monotonically: the tip moves from (D, 0) to (0, D)
    assert np.all(np.diff(pts[:, 0]) <= 0.0)
    for t in (0.3, 1.0, 1.7):
        np.testing.assert_allclose(tr.sample(t).dp, _num_deriv(lambda x: tr.sample(x).p, t), rtol=1e-6)
        np.testing.assert_allclose(
            tr.sample(t).ddp, _num_deriv(lambda x: tr.sample(x).dp, t), rtol=1e-5, atol=1e-8
        )


def test_start_time_shifts_the_motion():
    a = straight_line(0.5, 2.0, start_time=0.0)
    b = straight_line(0.5, 2.0, start_time=0.4)
    for t in (0.2, 0.9, 1.5):
        np.testing.assert_allclose(b.sample(t + 0.4).p, a.sample(t).p)
    np.testing.assert_allclose(b.sample(0.3).p, [0.5, 0.0])
    assert b.end_time == pytest.approx(2.4)


def test_waypoints_stop_at_each_waypoint():
    wp = [[0.5, 0.0], [0.4, 0.3], [0.0, 0.45]]
    tr = WaypointTrajectory(wp, [1.0, 0.8], start_time=0.2)
    for t, p in ((0.2, wp[0]), (1.2, wp[1]), (2.0, wp[2]), (5.0, wp[2])):
        r = tr.sample(t)
        np.testing.assert_allclose(r.p, p, atol=1e-14)
        np.testing.assert_allclose(r.dp, 0.0, atol=1e-14)
    # inside segment 2, the point is on the segment wp[1] -> wp[2]
    r = tr.sample(1.6)
    d = np.subtract(wp[2], wp[1])
    rel = r.p - np.asarray(wp[1])
    assert abs(rel[0] * d[1] - rel[1] * d[0]) < 1e-14
    assert 0.0 < rel @ d / (d @ d) < 1.0


def test_remaining_replans_the_rest_from_a_new_start():
    tr = straight_line(0.5, 2.0)
    start = np.array([0.26, 0.243])
    rest = tr.remaining(1.0, start, t_start=1.8)
    np.testing.assert_allclose(rest.sample(1.8).p, start)
    np.testing.assert_allclose(rest.sample(1.8).dp, 0.0)
    np.testing.assert_allclose(rest.sample(rest.end_time).p, [0.0, 0.5], atol=1e-14)
    # no harder than the original segment: the quintic's peak acceleration 5.77 d / T^2 of the
    # distance left is the segment's own, T = T_seg sqrt(d_left / d_seg) (issue #23: a resume
    # within the deflection budget the motion kept)
    left = np.linalg.norm(np.array([0.0, 0.5]) - start)
    seg = 0.5 * np.sqrt(2.0)
    T = rest.end_time - 1.8
    assert T == pytest.approx(2.0 * np.sqrt(left / seg))
    a_rest = max(np.linalg.norm(rest.sample(1.8 + x * T).ddp) for x in np.linspace(0, 1, 201))
    a_line = max(np.linalg.norm(tr.sample(x * 2.0).ddp) for x in np.linspace(0, 1, 201))
    assert a_rest <= a_line * (1 + 1e-9)
    # scaling T with the distance left (the rule before) would have asked far more of the arm
    T_old = 2.0 * left / seg
    assert 5.77 * left / T_old**2 > 1.5 * a_line
    # the cut in the middle of a multi-segment path keeps the later waypoints
    wp = WaypointTrajectory([[0.5, 0.0], [0.4, 0.3], [0.0, 0.45]], [1.0, 0.8])
    rest = wp.remaining(0.5, [0.45, 0.16], t_start=3.0)
    np.testing.assert_allclose(rest.points, [[0.45, 0.16], [0.4, 0.3], [0.0, 0.45]])
    np.testing.assert_allclose(rest.durations[1], 0.8)
    # near the goal, the re-planned segment is not shorter than min_segment_time
    rest = tr.remaining(5.0, [0.001, 0.499], t_start=5.0)
    assert rest.end_time - 5.0 == pytest.approx(0.5)


def test_fixed_point_and_its_remaining_move():
    fp = FixedPoint([0.3, 0.2], min_move_time=0.6)
    for t in (-1.0, 0.0, 10.0):
        r = fp.sample(t)
        np.testing.assert_allclose(r.p, [0.3, 0.2])
        np.testing.assert_allclose(r.dp, 0.0)
    back = fp.remaining(1.0, [0.31, 0.2], t_start=2.0)
    np.testing.assert_allclose(back.sample(2.0).p, [0.31, 0.2])
    np.testing.assert_allclose(back.sample(2.6).p, [0.3, 0.2])


@pytest.mark.parametrize(
    ("waypoints", "durations"),
    [
        ([[0.5, 0.0]], []),
        ([[0.5, 0.0], [0.0, 0.5]], [0.0]),
        ([[0.5, 0.0], [0.0, 0.5]], [1.0, 1.0]),
        ([[0.5, np.nan], [0.0, 0.5]], [1.0]),
    ],
)
def test_invalid_waypoints_raise(waypoints, durations):
    with pytest.raises(ValueError):
        WaypointTrajectory(waypoints, durations)


def test_invalid_line_raises():
    with pytest.raises(ValueError, match="D"):
        straight_line(-0.5, 2.0)
    with pytest.raises(ValueError, match="move_time"):
        straight_line(0.5, 0.0)

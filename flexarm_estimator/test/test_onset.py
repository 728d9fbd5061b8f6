# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The event's onset from a hinge fit of the strain innovations (core/onset.py): a contact's first touch.

The hinge fit and the tracker on synthetic innovations; then the estimator (shipped thresholds)
on flexarm_sim's Plant: beam 1 turned slowly into a post (a force that grows from zero: the event
comes many samples after the first touch, the onset nearer it), and impulses on either link
(the onset at the impact, never before it).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from flexarm_estimator.core import config as ecfg
from flexarm_estimator.core.assembler import ReadySample
from flexarm_estimator.core.onset import OnsetTracker, hinge_onset, whitened
from flexarm_sim.core import simulation as sim
from flexarm_sim.core.contact import Obstacle
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params

THETA0 = (0.60, -0.72)
MS = 1_000_000
CALIBRATION = Path(__file__).resolve().parents[2] / "ros2_ws" / "config" / "calibration" / "mismatch.yaml"


def test_the_hinge_fit_finds_where_a_ramp_leaves_a_biased_level():
    rng = np.random.default_rng(1)
    n, j0 = 120, 70
    i = np.arange(n)
    # a level the filter's model error biases (not zero), then a ramp on both channels
    z = np.c_[1.5 + 0.2 * rng.standard_normal(n), -0.8 + 0.2 * rng.standard_normal(n)]
    z += np.maximum(0, i - j0)[:, None] * np.array([0.3, -0.2])
    assert abs(hinge_onset(z) - j0) <= 2
    jump = np.zeros((n, 2))
    jump[-2:] = (9.0, -4.0)  # an impulse: a jump at its first sample, no ramp
    assert hinge_onset(jump) == n - 3  # the hinge through the last level sample and the jump


def test_the_search_extends_where_the_ramp_began_before_its_first_window():
    tr = OnsetTracker(search=40, lookback=200)
    for k in range(200):
        tr.update(k * MS, (max(0, k - 90) * 0.05, 0.0))  # a slow ramp from k = 90 (110 samples)
    assert abs(tr.onset() // MS - 90) <= 2
    short = OnsetTracker(search=40, lookback=40)  # no second search: the onset stays in the window
    for k in range(200):
        short.update(k * MS, (max(0, k - 90) * 0.05, 0.0))
    assert short.onset() // MS >= 160
    tr.update(200 * MS, None)  # a sample that cannot be whitened breaks the run
    assert tr.onset() is None
    off = OnsetTracker(0, lookback=5)
    off.update(0, (9.0, 9.0))
    assert off.onset() is None
    with pytest.raises(ValueError, match="onset_search"):
        OnsetTracker(2, 10)
    with pytest.raises(ValueError, match="onset_lookback"):
        OnsetTracker(60, 30)


def test_whitening_of_two_channels():
    S = np.array([[4.0, 1.0, 0.3], [1.0, 2.0, 0.0], [0.3, 0.0, 9.0]])
    nu = np.array([1.0, -2.0, 3.0])
    w = np.array(whitened(nu, S, (0, 2)))
    B = S[np.ix_([0, 2], [0, 2])]
    assert w @ w == pytest.approx(nu[[0, 2]] @ np.linalg.solve(B, nu[[0, 2]]))
    assert np.allclose(np.linalg.cholesky(B) @ w, nu[[0, 2]])
    assert whitened(nu, np.diag([1.0, -1.0, 1.0]), (0, 1)) is None


@pytest.fixture(scope="module")
def model() -> FlexArmModel:
    return FlexArmModel(load_params(), n_modes=2)


def _estimator(model, **over):
    """The estimator with the shipped calibration's thresholds and strain model error (conservative here)."""
    values = ecfg.load_defaults()
    cal = yaml.safe_load(CALIBRATION.read_text())["/**/ukf"]["ros__parameters"]
    values.update(cal)
    values.update(detector="strain_nis", process_noise_states="rates", **over)
    return ecfg.build_estimator(ecfg.parse_settings(values), model=model)


def _drive(model, est, torque, samples, obstacle=None, impulse=None, seed=0, until_event=True):
    """Open loop under torque(k): (first event's Estimate, its sample, first contact sample, events)."""
    plant = sim.Plant(
        model, seed=seed, process_noise_states="rates", obstacles=(obstacle,) if obstacle else ()
    )
    plant.reset(model.state(theta=THETA0))
    if impulse is not None:
        plant.schedule(impulse)
    f = np.zeros(2)
    first, k_touch, events = (None, None), None, 0
    for k in range(samples):
        torques = (f,) if k else ()
        e = est.process(ReadySample(k * MS, plant.measure(), torques, ("command",) * len(torques), k == 0))
        if k_touch is None and plant.contact_force > 0.0:
            k_touch = k
        if e.monitor.event:
            events += 1
            first = first if first[0] is not None else (e, k)
            if until_event:
                break
        f = np.asarray(torque(k), dtype=float)
        plant.step(f)
    return first[0], first[1], k_touch, events


def _first_event(model, est, torque, samples, obstacle=None, impulse=None, seed=0):
    e, k_d, k_touch, _ = _drive(model, est, torque, samples, obstacle, impulse, seed)
    assert e is not None, "no event"
    return e, k_d, k_touch


@pytest.mark.parametrize("x, torque", [(0.15, 0.3), (0.15, 0.15), (0.25, 0.1), (0.28, 0.15)])
def test_a_growing_contact_gets_an_onset_nearer_the_first_touch(model, x, torque):
    """The event comes 7-20 samples after the touch; the onset earlier than the isolator's, not before it."""
    a = THETA0[0] + 0.08
    post = Obstacle(x=x * math.cos(a), y=x * math.sin(a), radius=0.01)
    e, k_d, k_touch = _first_event(model, _estimator(model), lambda k: (torque, 0.0), 900, post)
    e_off, k_d_off, _ = _first_event(
        model, _estimator(model, onset_search=0.0), lambda k: (torque, 0.0), 900, post
    )
    assert k_touch is not None and k_d == k_d_off  # the tracker changes the onset, not the detection
    assert e_off.onset_ns == e_off.isolation.onset  # off: the isolator's
    iso_k, onset_k = e.isolation.onset // MS, e.onset_ns // MS
    assert k_d - k_touch >= 6, (k_d, k_touch)  # late: beyond the isolator's reach (3 samples)
    # the first measurement that can show the touch is k_touch + 1 (the force acts in (k, k+1])
    assert k_touch + 1 <= onset_k <= iso_k - 2, (k_touch, onset_k, iso_k, k_d)


@pytest.mark.parametrize(
    "link, x, s0, k_c",
    [
        (1, 0.2, 0.06, 300),
        (2, 0.15, 0.015, 337),
        (1, 0.29, 0.05, 374),
        (1, 0.1, 0.04, 411),
        (2, 0.25, 0.012, 263),
    ],
)
def test_an_impulse_keeps_the_isolators_onset(model, link, x, s0, k_c):
    """An impulse on either link, anywhere, at any sample: the onset is at the impact or the isolator's."""
    hit = sim.Impulse(link=link, position=x, time=k_c * model.dt - 0.4 * model.dt, impulse=s0)
    e, k_d, _ = _first_event(model, _estimator(model), lambda k: (0.0, 0.0), 600, impulse=hit, seed=k_c)
    assert k_c <= k_d <= k_c + 15
    # never before the impact (the first sample holding the jump is k_c), never after the isolator's
    assert k_c - 1 <= e.onset_ns // MS <= e.isolation.onset // MS, (e.onset_ns, e.isolation.onset, k_c, k_d)


def _run_on(model, est, torque, samples, obstacle=None, impulse=None, seed=0):
    return est, _drive(model, est, torque, samples, obstacle, impulse, seed, until_event=False)[3]


def test_a_contact_is_reopened_while_it_lasts_an_impulse_is_not(model):
    """contact_onset_time: an event whose onset lies long before it re-opens P while the contact pushes."""
    a = THETA0[0] + 0.08
    post = Obstacle(x=0.15 * math.cos(a), y=0.15 * math.sin(a), radius=0.01)
    push = lambda k: (0.15, 0.0)  # noqa: E731  # detected ~13 samples after the touch, onset ~3 after it
    est, n = _run_on(model, _estimator(model, contact_onset_time=0.006), push, 400, post)
    assert n >= 1 and est.reopened_samples > 0
    off, n = _run_on(model, _estimator(model), push, 400, post)
    assert n >= 1 and off.reopened_samples == 0  # the defaults: reopen_while_detected off, 0 here
    hit = sim.Impulse(link=1, position=0.2, time=0.2996, impulse=0.06)
    imp, n = _run_on(
        model, _estimator(model, contact_onset_time=0.006), lambda k: (0.0, 0.0), 600, impulse=hit
    )
    assert n >= 1 and imp.reopened_samples == 0

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The model's range figures: deflection ratio and bending stress of both beams (beam_range)."""

from __future__ import annotations

import numpy as np
import pytest
from flexarm_sim.core.beam_range import DEFLECTION_WARNING, BeamRange
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params


@pytest.fixture(scope="module")
def model() -> FlexArmModel:
    return FlexArmModel(load_params(), n_modes=2)


def _deflection(model: FlexArmModel, link: int, u: np.ndarray, x: np.ndarray) -> np.ndarray:
    return model.modes[link - 1].phi(x) @ u


def test_zero_state_is_in_range(model):
    ratio, stress = BeamRange(model)(model.state(theta=(0.3, -0.2)))
    assert np.all(ratio == 0.0) and np.all(stress == 0.0)


@pytest.mark.parametrize("link", [1, 2])
def test_figures_match_an_independent_computation(model, link):
    """A mixed-mode shape: the peak |u|/l and E h/2 |u''| by a fine grid and finite differences."""
    p = model.params
    u = np.array([4e-3, -1.5e-3]) if link == 1 else np.array([-2e-3, 0.8e-3])
    modal = np.zeros(4)
    modal[(link - 1) * 2 : link * 2] = u
    v = model.state(theta=(0.6, -0.7), u=modal)
    ratio, stress = BeamRange(model, points=65)(v)
    length = (p.link_length1, p.link_length2)[link - 1]
    thick = (p.beam_thickness1, p.beam_thickness2)[link - 1]
    x = np.linspace(0.0, length, 20001)
    w = _deflection(model, link, u, x)
    h = x[1] - x[0]
    curv = np.gradient(np.gradient(w, h), h)[5:-5]  # interior: one-sided ends are less accurate
    assert ratio[link - 1] == pytest.approx(np.max(np.abs(w)) / length, rel=2e-3)
    # the ends are where clamped-guided curvature peaks; the interior FD max is within a few % of it
    expected = p.youngs_modulus * thick / 2.0 * np.max(np.abs(curv))
    assert stress[link - 1] == pytest.approx(expected, rel=2e-2)
    other = 2 - link
    assert ratio[other] == 0.0 and stress[other] == 0.0


def test_paper_impulse_leaves_the_range_and_a_small_one_does_not(model):
    """0.5 N s at 0.15 m of link 1 (paper_collision) bends beam 1 ~19 % (> 5 %), past yield; 0.03 N s not."""
    br = BeamRange(model)
    peaks = {}
    for s0 in (0.03, 0.5):
        v = model.apply_impulse(model.state(theta=(0.6, -0.72)), 1, 0.15, s0)
        rmax, smax = np.zeros(2), np.zeros(2)
        for _ in range(250):
            v = model.step(v, np.zeros(2))
            r, s = br(v)
            rmax, smax = np.maximum(rmax, r), np.maximum(smax, s)
        peaks[s0] = (rmax, smax)
    small, big = peaks[0.03], peaks[0.5]
    assert small[0][0] < DEFLECTION_WARNING and small[1][0] < model.params.yield_stress
    assert 0.15 < big[0][0] < 0.25, big
    assert big[1][0] > 2 * model.params.yield_stress
    # linear in the impulse to first order: 0.5 / 0.03 = 16.7
    assert big[0][0] / small[0][0] == pytest.approx(0.5 / 0.03, rel=0.1)


def test_bad_grid_is_refused(model):
    with pytest.raises(ValueError, match="points"):
        BeamRange(model, points=1)

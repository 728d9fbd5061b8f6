# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Beyond the paper: isolating link, position and impulse of a detected impact (GLR on innovations).

Runs the core pipeline the node runs (SampleAssembler → CollisionEstimator with
the NIS detector and the isolator) on Plant data; the event is published at
the detection sample, so the fit has only the innovations up to it.
"""

from __future__ import annotations

import numpy as np
import pytest
from estimator_helpers import PD, REST, default_P0
from flexarm_estimator.core.assembler import SampleAssembler
from flexarm_estimator.core.detectors import CollisionMonitor
from flexarm_estimator.core.estimator import CollisionEstimator
from flexarm_estimator.core.isolation import ImpactIsolator
from flexarm_estimator.core.ukf import FlexArmUKF
from flexarm_sim.core.simulation import Impulse, Plant

DT_NS = 1_000_000


def test_unit_jumps_equal_apply_impulse(model):
    iso = ImpactIsolator(model, positions=4)
    v = model.state(theta=(0.3, -0.4)) + 1e-3
    E = iso.unit_jumps(v)
    for h, (link, x) in enumerate(iso.grid):
        np.testing.assert_allclose(E[h], model.apply_impulse(v, link, x, 1.0) - v, rtol=1e-10, atol=1e-12)


def _events(model, link: float, position: float, seed: int):
    plant = Plant(model, seed=seed)
    v0 = model.state(theta=REST)
    plant.reset(v0)
    plant.schedule(Impulse(link=link, position=position, time=1.0, impulse=0.1))
    est = CollisionEstimator(
        FlexArmUKF(model, v0=v0, P0=default_P0(model)),
        CollisionMonitor(method="nis", dt=model.dt),
        isolator=ImpactIsolator(model),
    )
    asm = SampleAssembler(DT_NS)
    pd = PD()
    f = np.zeros(2)
    events = []
    for k in range(1010):
        y = plant.measure()
        asm.add_strain(k * DT_NS, y[:2])
        (sample,) = asm.add_potentiometer(k * DT_NS, y[2:], f)  # effort = torque applied over [t_{k-1}, t_k)
        e = est.process(sample)
        if e.monitor.event:
            events.append((k, e.isolation))
        f = pd(e.result.x)
        plant.step(f)
    return events


@pytest.mark.parametrize(("link", "position"), [(1, 0.15), (2, 0.10)])
@pytest.mark.parametrize("seed", [0, 1])
def test_isolation_finds_the_link_and_roughly_the_place_and_size(model, link, position, seed):
    events = _events(model, link, position, seed)
    assert len(events) == 1
    k, iso = events[0]
    assert k == 1001
    assert iso is not None
    assert iso.link == link
    assert iso.onset == 1000 * DT_NS  # the impact at t_c = 1 s is in v(1000)
    assert abs(iso.position - position) <= 0.1, iso
    assert 0.05 <= abs(iso.impulse) <= 0.2, iso
    assert iso.llr > iso.llr_other_link

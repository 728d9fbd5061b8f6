# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Beyond the paper: isolating link, position and impulse of a detected impact (GLR on innovations).

Runs the core pipeline the node runs (SampleAssembler → CollisionEstimator with
the NIS detector and the isolator) on Plant data; the event is published at
the detection sample, so the fit has only the innovations up to it. The refined
fit (``refine``, published ``isolation_window`` later) is checked on the filter's
own model and on a plant of more modes and other parameters than the filter.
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


def _Q(model, noise: str) -> np.ndarray:
    """Q_d = W Δt on every state (the paper's) or on the rates only (ukf.yaml process_noise_states)."""
    q = np.full(model.n_state, 1e-5 * model.dt)
    if noise == "rates":
        N2 = 2 * model.n_modes
        q[N2 : 2 * N2] = 0.0
        q[-2:] = 0.0
    return np.diag(q)


def test_unit_jumps_equal_apply_impulse(model):
    iso = ImpactIsolator(model, positions=4)
    v = model.state(theta=(0.3, -0.4)) + 1e-3
    E = iso.unit_jumps(v)
    for h, (link, x) in enumerate(iso.grid):
        np.testing.assert_allclose(E[h], model.apply_impulse(v, link, x, 1.0) - v, rtol=1e-10, atol=1e-12)


def _events(
    model,
    link: float,
    position: float,
    seed: int,
    *,
    impulse: float = 0.1,
    t_c: float = 1.0,
    truth=None,
    window: int = 0,
    V=None,
    V_event=None,
    samples: int = 1010,
    noise: str = "all",
):
    """(k, isolation) of every event, and (k, refined isolation) of every refinement.

    ``noise``: the states the process noise W drives, in the plant and in the filter's Q_d.
    """
    truth = model if truth is None else truth
    plant = Plant(truth, seed=seed, process_noise_states=noise, substeps=None if truth is not model else 1)
    plant.reset(truth.state(theta=REST))
    plant.schedule(Impulse(link=link, position=position, time=t_c, impulse=impulse))
    v0 = model.state(theta=REST)
    est = CollisionEstimator(
        FlexArmUKF(model, v0=v0, P0=default_P0(model), V=V, Q=_Q(model, noise)),
        CollisionMonitor(method="nis", dt=model.dt),
        isolator=ImpactIsolator(model, window=window, V=V),
        event_covariance=np.r_[np.full(4, 1e-2), np.zeros(4), 1.0, 1.0, 0.0, 0.0] if window else None,
        event_observation_covariance=V_event,
    )
    asm = SampleAssembler(DT_NS)
    pd = PD()
    f = np.zeros(2)
    events, refined = [], []
    for k in range(samples):
        y = plant.measure()
        asm.add_strain(k * DT_NS, y[:2])
        (sample,) = asm.add_potentiometer(k * DT_NS, y[2:], f)  # effort = torque applied over [t_{k-1}, t_k)
        e = est.process(sample)
        if e.monitor.event:
            events.append((k, e.isolation))
        if e.refined_isolation is not None:
            refined.append((k, e.refined_isolation))
        f = pd(e.result.x)
        plant.step(f)
    return (events, refined) if window else events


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


# Cases no scenario names: both links, positions along the whole link, either sign, onsets off the
# round second (t_c inside a sample interval).
CASES = [
    (1, 0.062, 0.07, 0.8127),
    (1, 0.241, -0.12, 1.3003),
    (2, 0.047, 0.05, 0.6551),
    (2, 0.233, -0.16, 1.1),
]
WINDOW = 30


def _refined(model, case, **kw):
    link, x, s, t_c = case
    events, refined = _events(
        model,
        link,
        x,
        seed=3,
        impulse=s,
        t_c=t_c,
        window=WINDOW,
        samples=round(t_c * 1000) + WINDOW + 10,
        noise="rates",
        **kw,
    )
    assert len(events) == 1 and len(refined) == 1, (events, refined)
    (k_d, _), (k_r, iso) = events[0], refined[0]
    assert k_r == k_d + WINDOW and iso.refined and iso.window == WINDOW
    return k_d, iso


@pytest.mark.parametrize("case", CASES)
def test_refined_isolation_on_the_filter_model(model, case):
    link, x, s, t_c = case
    k_d, iso = _refined(model, case)
    assert iso.link == link
    assert abs(iso.position - x) <= 0.01, iso  # grid of 32 per link + parabola
    assert abs(iso.impulse - s) <= 0.05 * abs(s), iso
    k_a = int(np.ceil(t_c * 1000 - 1e-9))  # v(k_a) first holds the jump: t_c in (t_{k_a - 1}, t_{k_a}]
    t_est = (k_a - 1 + iso.onset_fraction) * 1e-3
    assert iso.onset == k_a * DT_NS and abs(t_est - t_c) <= 2e-4, (iso, t_c)
    assert iso.llr > iso.llr_other_link


@pytest.fixture(scope="module")
def rich_plant():
    """A truth richer than the filter: N = 6, E + 4 %, tip masses - 8 % / + 9 %."""
    from flexarm_sim.core.model import FlexArmModel
    from flexarm_sim.core.params import load_params

    p = load_params()
    over = {
        "youngs_modulus": p.youngs_modulus * 1.04,
        "tip_mass1": p.tip_mass1 * 0.92,
        "tip_mass2": p.tip_mass2 * 1.09,
    }
    return FlexArmModel(load_params(overrides=over), n_modes=6)


@pytest.mark.parametrize("case", CASES)
def test_refined_isolation_on_a_richer_plant(model, rich_plant, case):
    # the fit weighted with the filter's V, strain model error included (1e-6 rad^2 after the event)
    link, x, s, _ = case
    V = np.diag([1e-8 + 5e-8, 1e-8 + 5e-8, 1e-8, 1e-8])
    V_event = np.diag([1e-8 + 1e-6, 1e-8 + 1e-6, 1e-8, 1e-8])
    _, iso = _refined(model, case, truth=rich_plant, V=V, V_event=V_event)
    assert iso.link == link
    assert abs(iso.position - x) <= 0.015, iso  # measured: <= 6.4 mm
    assert abs(iso.impulse - s) <= 0.2 * abs(s), iso  # measured: <= 14 %


def test_refine_needs_its_history(model):
    iso = ImpactIsolator(model, window=5)
    assert iso.refine(123) is None  # nothing recorded
    assert iso._hist.maxlen >= 5 + iso.max_onset_lag + 2

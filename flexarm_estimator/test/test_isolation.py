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


def _history(model, samples: int = 60) -> ImpactIsolator:
    """An isolator holding the updates and torques of a run just after an impact (link 2, 0.2 m)."""
    keep: list = []
    _events(model, 2, 0.2, seed=4, t_c=0.0405, samples=samples, window=30, noise="rates", keep=keep)
    return keep[0].isolator


def test_glr_signatures_by_transition_matrices_equal_the_difference_along_each_jump(model):
    # isolate(): G_h = C Φ (I - K C) ... Φ g_h with one Φ per sample (n + 1 states through the
    # RK4 step); the reference is the finite difference along every hypothesis's own jump
    iso = _history(model)
    recs = list(iso._hist)[-4:]
    E = iso.unit_jumps(recs[0][1].x)
    G = iso._signatures(recs, E)
    ref, Er = [], E.copy()
    for j in range(len(recs) - 1):
        x, f = recs[j][1].x, recs[j][2]
        scale = 1e-6 / np.max(np.abs(Er), axis=1, keepdims=True)
        pts = model.step(np.vstack([x[None, :], x + scale * Er]), f)
        Er = (pts[1:] - pts[0]) / scale
        Gr = Er @ iso.C.T
        ref.append(Gr)
        Er = Er - Gr @ recs[j + 1][1].gain.T
    ref = np.array(ref)
    assert G.shape == ref.shape == (3, len(iso.grid), 4)
    np.testing.assert_allclose(G, ref, rtol=1e-5, atol=1e-6 * np.abs(ref).max())


def test_refine_sensitivities_equal_the_open_loop_difference_along_each_jump(model):
    # refine(): G_h(m) = C ∂x₀(m)/∂v̇ g_h, from one run per rate axis and onset (refinement.py)
    from flexarm_estimator.core.refinement import Refinement

    iso = _history(model)
    hist = list(iso._hist)
    a0, onsets = 3, 3
    M = len(hist) - a0
    r = Refinement(iso, hist[a0 - 1], onsets - 1, M)
    for j in range(a0, len(hist)):
        assert not r.complete
        r.add(hist[j - 1], hist[j])
    assert r.complete and r.n_onsets == onsets
    xs, Y = r.xs, r.Y
    assert Y.shape == (onsets, len(iso._vel), M, 4)
    grid = iso.refine_grid[::7]
    for p in range(onsets):
        a = a0 + p
        E = iso.unit_jumps(xs[p], grid)
        G = np.einsum("hv,vmo->hmo", E[:, iso._vel], Y[p])
        assert not np.any(G[:, :p])  # nothing before the onset
        s = 1e-6 / np.max(np.abs(E), axis=1, keepdims=True)
        X = xs[p] + s * E
        for j in range(a, len(hist)):
            X = model.step(X, hist[j - 1][2])
            ref = ((X - xs[j - a0 + 1]) / s) @ iso.C.T
            np.testing.assert_allclose(G[:, j - a0], ref, rtol=1e-4, atol=1e-5 * np.abs(ref).max())
    with pytest.raises(ValueError, match="more samples than its window"):
        r.add(hist[-2], hist[-1])


def test_refinement_sample_by_sample_equals_the_fit_at_once(model):
    # what the estimator does (begin_refinement, record feeds it, finish_refinement) gives the very
    # numbers refine() gives from the recorded history; events 1-3 samples into the history: 2, 3
    # and 4 onsets (the earliest onset k_d - max_onset_lag clipped at the history's start)
    iso = _history(model, samples=80)
    hist = list(iso._hist)
    V = np.diag([2e-8, 3e-8, 1e-8, 1.5e-8])
    assert len(hist) == 3 + 1 + iso.window
    for i_d in (1, 2, 3):
        # the estimator's order: set_torque (applied after the previous sample), then record
        twin = ImpactIsolator(model, window=iso.window)
        for k, (key, res, _) in enumerate(hist[: i_d + 1]):
            if k:
                twin.set_torque(hist[k - 1][2])
            twin.record(key, res)
        twin.begin_refinement(hist[i_d][0])
        assert twin.finish_refinement(V) is None  # nothing after the event yet
        twin.begin_refinement(hist[i_d][0])
        for k in range(i_d + 1, i_d + 1 + iso.window):
            twin.set_torque(hist[k - 1][2])
            twin.record(hist[k][0], hist[k][1])
        whole = ImpactIsolator(model, window=iso.window)
        for key, res, f in hist[: i_d + 1 + iso.window]:
            whole.record(key, res, f)
        assert twin.finish_refinement(V) == whole.refine(hist[i_d][0], V)
        assert twin.finish_refinement(V) is None  # dropped once fitted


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
    keep: list | None = None,
):
    """(k, isolation) of every event, and (k, refined isolation) of every refinement.

    ``noise``: the states the process noise W drives, in the plant and in the filter's Q_d.
    ``keep``: a list the estimator is appended to (its isolator's history, after the run).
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
    if keep is not None:
        keep.append(est)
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

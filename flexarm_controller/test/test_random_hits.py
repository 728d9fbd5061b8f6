# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The general case of issue #10: hits no scenario names, on both links, held where they hit.

Twelve impulses drawn from a fixed seed: link 1 or 2, any position in (0.05 L_i, L_i], any time
of the motion, either sign, each scaled so that the hit by itself bends the arm by ~4 % (inside
the small-deflection model). Closed loop plant -> the ukf node's estimator (NIS detector, process
noise on the rates as nis_collision runs it) -> TipController with its defaults. Every hit must
be detected at the first sample that can show it and the true tool must stay within 5 mm of the
TRUE tip at the impact from t_d + 0.5 s (measured: 0.1-1.6 mm; with the paper's W on every
state the NIS misses 5 of the 12).
"""

from __future__ import annotations

import numpy as np
import pytest
from flexarm_controller.core.config import load_config
from flexarm_controller.core.controller import TipController

sim = pytest.importorskip("flexarm_sim.core.simulation")
br_mod = pytest.importorskip("flexarm_sim.core.beam_range")

ESTIMATOR = {"process_noise_states": "rates"}  # as nis_collision.yaml
THETA0 = (0.60, -0.72)


def _cases(model, n=12, seed=7):
    rng = np.random.default_rng(seed)
    br = br_mod.BeamRange(model)
    out = []
    for _ in range(n):
        link = int(rng.integers(1, 3))
        reach = (model.L1, model.L2)[link - 1]
        x = float(rng.uniform(0.05, 1.0) * reach)
        t_c = float(np.round(rng.uniform(0.3, 2.4), 3))  # a hold window of >= 0.1 s after t_d + 0.5 s
        v = model.apply_impulse(model.state(theta=THETA0), link, x, 0.01)
        peak = 0.0
        for _ in range(200):  # the deflection of a 0.01 N s hit on the arm at rest (linear in the impulse)
            v = model.step(v, np.zeros(2))
            peak = max(peak, float(br(v)[0].max()))
        out.append((link, x, t_c, float(0.01 * 0.04 / peak * rng.choice([-1.0, 1.0]))))
    return out


def test_random_small_hits_are_detected_and_held_at_the_true_impact(arm_model, run_loop):
    m = arm_model
    failures = []
    for link, x, t_c, s0 in _cases(m):
        ctrl = TipController(m, load_config())
        ev = sim.Impulse(link=link, position=x, time=t_c, impulse=s0)
        run = run_loop(m, ctrl, duration=3.0, events=(ev,), estimator=ESTIMATOR)
        k_c = round(t_c / m.dt)  # the impulse acts in the step ending at k_c; tip(v(k_c)) = tip at the impact
        case = f"link {link}, x = {x:.3f} m, t_c = {t_c} s, {s0:+.4f} N s"
        if not run.detections:
            failures.append(f"{case}: not detected")
            continue
        k_d = run.k_det
        err = np.linalg.norm(run.tip[k_d + 500 :] - run.tip[k_c], axis=1)
        if k_d != k_c + 1 or err.max() > 5e-3:
            failures.append(f"{case}: detected at k_c + {k_d - k_c}, hold {1e3 * err.max():.2f} mm")
    assert not failures, "\n".join(failures)


def test_random_small_hits_on_a_plant_richer_than_the_filter(arm_model):
    """Truth N = 6, E +5 %, tip masses -10 % / +10 %; filter and controller keep N = 2.

    Detection survives the mismatch: every hit is seen within 5 samples (measured: 1-4). The hold
    does not always: a third of the holds drift until the safety envelope's divergence rule stops
    the arm (measured 13-30 mm, the rest within 1.4 mm) — so this asserts the safety contract only:
    the true tool stays within the envelope (0.15 m) of the true impact point and inside the reach.
    """
    model_mod = pytest.importorskip("flexarm_sim.core.model")
    params_mod = pytest.importorskip("flexarm_sim.core.params")
    ecfg = pytest.importorskip("flexarm_estimator.core.config")
    from flexarm_estimator.core.assembler import ReadySample

    m = arm_model
    truth = model_mod.FlexArmModel(
        params_mod.load_params(overrides={"youngs_modulus": 1.155e11, "tip_mass1": 0.27, "tip_mass2": 0.022}),
        n_modes=6,
    )
    failures = []
    for link, x, t_c, s0 in _cases(m)[:8]:
        plant = sim.Plant(truth, seed=0, process_noise_states="rates", substeps=truth.stable_substeps())
        plant.reset(truth.state(theta=THETA0))
        plant.schedule(sim.Impulse(link=link, position=x, time=t_c, impulse=s0))
        est = ecfg.build_estimator(
            ecfg.parse_settings({**ecfg.load_defaults(), "detector": "nis", **ESTIMATOR}), m
        )
        ctrl = TipController(m, load_config())
        k_c, k_d, f, tips = round(t_c / m.dt), None, np.zeros(2), []
        for k in range(3001):
            torques = (f,) if k else ()
            e = est.process(
                ReadySample(k * 1_000_000, plant.measure(), torques, ("command",) * len(torques), k == 0)
            )
            if e.monitor.event and k_d is None:
                k_d = k
                ctrl.notify_collision(k * m.dt, e.isolation.onset * 1e-9 if e.isolation else k * m.dt)
            f = np.asarray(ctrl.step(k * m.dt, e.result.x, nis=e.result.nis).f, dtype=float)
            tips.append(truth.tip_position(plant.state))
            if k < 3000:
                plant.step(f)
        tips = np.array(tips)
        case = f"link {link}, x = {x:.3f} m, t_c = {t_c} s, {s0:+.4f} N s"
        if k_d is None or not k_c < k_d <= k_c + 5:
            failures.append(f"{case}: detected at {k_d} (impact in the step to {k_c})")
            continue
        excursion = np.linalg.norm(tips[k_d:] - tips[k_c], axis=1).max()
        if excursion >= 0.15 or np.linalg.norm(tips, axis=1).max() > m.L1 + m.L2:
            failures.append(f"{case}: excursion {1e3 * excursion:.1f} mm")
    assert not failures, "\n".join(failures)

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Shared closed-loop helpers of the reaction / hold-point / safety tests.

The loop is the graph's pipeline without ROS: plant (``flexarm_sim`` Plant, process noise on
the rates as the scenarios run it, or a plant with a wall) -> the ukf node's estimator
(``flexarm_estimator.core.config.build_estimator`` of its default parameters: UKF, both
detectors, GLR isolation for the onset, event covariance) -> ``TipController``. A collision
event goes to ``notify_collision(t_d, onset)`` as the smc node passes CollisionEvent
``estimated_time``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

THETA0 = (0.60, -0.72)  # rad, section 6.1


@pytest.fixture(scope="session")
def arm_model() -> Any:
    """The N = 2 model of the shipped parameters."""
    model_mod = pytest.importorskip("flexarm_sim.core.model")
    params_mod = pytest.importorskip("flexarm_sim.core.params")
    return model_mod.FlexArmModel(params_mod.load_params(), n_modes=2)


def deflection_ratio(model: Any, V: np.ndarray, nx: int = 61) -> np.ndarray:
    """max_x |u_i(x)| / l_i per beam i = 1, 2 (eq. 8 with the model's modes), for states V (..., n)."""
    V = np.atleast_2d(V)
    N = model.n_modes
    u = V[:, model.idx_u]
    out = []
    for i in range(2):
        ms = model.modes[i]
        Phi = np.asarray(ms.phi(np.linspace(0.0, ms.length, nx)))  # (nx, N)
        w = u[:, i * N : (i + 1) * N] @ Phi.T
        out.append(np.abs(w).max(axis=1) / ms.length)
    return np.stack(out, axis=1)


class WallPlant:
    """The arm against a fixed frictionless wall (test device; the plant has no obstacle model).

    The wall is the line through ``w0`` with normal ``nrm`` (pointing into the wall); the tool
    point (eqs. 57-58) penetrating it by p feels F = max(0, k p + c dp/dt) along -nrm, applied
    as its transverse component on link 2 at x = L2 (ContactForce convention: + along the link
    normal). The contact is integrated in ``sub`` RK4 sub-steps per sample with the force
    re-evaluated at each (stable for k = 2e4 N/m); process noise on the rates, V = 1e-8 I.
    """

    def __init__(self, model: Any, w0: np.ndarray, nrm: np.ndarray, k: float = 2e4, c: float = 5.0) -> None:
        self.m, self.w0, self.nrm, self.k, self.c, self.sub = model, np.asarray(w0), np.asarray(nrm), k, c, 10
        self.rng = np.random.default_rng(0)
        self.v = model.state(theta=THETA0)
        n2 = 2 * model.n_modes
        self.w_scale = math.sqrt(model.params.process_noise_intensity * model.dt) * np.ones(model.n_state)
        self.w_scale[n2 : 2 * n2] = 0.0
        self.w_scale[-2:] = 0.0
        self.force = 0.0  # largest contact force over the last step, N

    @property
    def state(self) -> np.ndarray:
        return self.v.copy()

    def _contact(self, v: np.ndarray) -> tuple[float, list | None]:
        m = self.m
        p = m.tip_position(v)
        pen = float((p - self.w0) @ self.nrm)
        if pen <= 0.0:
            return 0.0, None
        h = 1e-7  # tool velocity along nrm: tip map along the rates
        dq = np.zeros(m.n_state)
        dq[m.idx_u], dq[m.idx_theta] = h * v[m.idx_du], h * v[m.idx_dtheta]
        pen_rate = float((m.tip_position(v + dq) - p) @ self.nrm) / h
        F = max(0.0, self.k * pen + self.c * pen_rate)
        th2 = v[m.idx_theta][1]
        n2 = np.array([-math.sin(th2), math.cos(th2)])
        return F, [(2, m.L2, -F * float(self.nrm @ n2))]

    def measure(self) -> np.ndarray:
        return self.m.observe(self.v) + 1e-4 * self.rng.standard_normal(4)

    def step(self, f: np.ndarray) -> None:
        self.force = 0.0
        for _ in range(self.sub):
            F, ext = self._contact(self.v)
            self.force = max(self.force, F)
            self.v = self.m.step(self.v, f, dt=self.m.dt / self.sub, external=ext)
        self.v = self.v + self.w_scale * self.rng.standard_normal(self.m.n_state)


@dataclass
class LoopRun:
    """Per-sample records of one closed-loop run (true state v, estimate vh, ...)."""

    v: np.ndarray
    vh: np.ndarray
    tip: np.ndarray
    est_tip: np.ndarray
    ref: np.ndarray
    f: np.ndarray
    nis: np.ndarray
    force: np.ndarray
    mode: list
    detections: list = field(default_factory=list)  # (k_d, onset time s)
    ctrl: Any = None

    @property
    def k_det(self) -> int:
        return self.detections[0][0]


def _run_loop(
    model: Any,
    ctrl: Any,
    *,
    duration: float,
    events: tuple = (),
    seed: int = 0,
    detector: str = "nis",
    oracle: tuple[int, float] | None = None,
    plant: Any = None,
    estimator: dict[str, Any] | None = None,
) -> LoopRun:
    """Closed loop plant -> estimator -> controller for ``duration`` s (module docstring).

    ``estimator``: ukf node parameters over its defaults (ukf.yaml).
    ``oracle``: (k_d, onset s): report the collision at sample k_d whatever the detector says
    (for hits the detector does not see), adding the event covariance as the estimator would.
    """
    sim = pytest.importorskip("flexarm_sim.core.simulation")
    ecfg = pytest.importorskip("flexarm_estimator.core.config")
    from flexarm_estimator.core.assembler import ReadySample

    values = ecfg.load_defaults()
    values["detector"] = detector
    values.update(estimator or {})  # ukf node parameters, e.g. process_noise_states
    est = ecfg.build_estimator(ecfg.parse_settings(values), model=model)
    if plant is None:
        plant = sim.Plant(
            model, seed=seed, process_noise=True, observation_noise=True, process_noise_states="rates"
        )
        plant.reset(model.state(theta=THETA0))
        for ev in events:
            plant.schedule(ev)
    K = round(duration / model.dt)
    n = model.n_state
    run = LoopRun(
        *(np.zeros((K + 1, n)) for _ in range(2)),
        *(np.zeros((K + 1, 2)) for _ in range(4)),
        np.zeros(K + 1),
        np.zeros(K + 1),
        [],
        ctrl=ctrl,
    )
    f_prev = np.zeros(2)
    for k in range(K + 1):
        t = k * model.dt
        torques = () if k == 0 else (f_prev,)
        e = est.process(
            ReadySample(k * 1_000_000, plant.measure(), torques, ("command",) * len(torques), k == 0)
        )
        if oracle is None and e.monitor.event:
            onset = e.isolation.onset * 1e-9 if e.isolation is not None else t
            run.detections.append((k, onset))
            ctrl.notify_collision(t, onset)
        elif oracle is not None and k == oracle[0]:
            run.detections.append(oracle)
            if not e.monitor.event:
                est.ukf.P = est.ukf.P + np.diag(est.event_covariance)
            ctrl.notify_collision(t, oracle[1])
        out = ctrl.step(t, e.result.x, nis=e.result.nis)
        v = plant.state
        run.v[k], run.vh[k] = v, e.result.x
        run.tip[k], run.est_tip[k] = model.tip_position(v), model.tip_position(e.result.x)
        run.ref[k], run.f[k], run.nis[k] = out.reference, out.f, e.result.nis
        run.force[k] = getattr(plant, "force", 0.0)
        run.mode.append(out.mode)
        if k < K:
            plant.step(out.f)
            f_prev = np.array(out.f, dtype=float)
    return run


@pytest.fixture(scope="session")
def run_loop():
    """The closed-loop runner ``run_loop(model, ctrl, duration=..., ...)`` (see ``_run_loop``)."""
    return _run_loop


@pytest.fixture(scope="session")
def beam_deflection():
    """``beam_deflection(model, V)``: max_x |u_i(x)| / l_i per beam (see ``deflection_ratio``)."""
    return deflection_ratio


@pytest.fixture(scope="session")
def wall_plant():
    """The ``WallPlant`` class (an arm against a wall)."""
    return WallPlant

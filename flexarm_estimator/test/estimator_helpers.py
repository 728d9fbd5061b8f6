# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Helpers of the estimator tests: the flexarm_sim model, a PD holding the rest pose, closed-loop runs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from flexarm_estimator.core.detectors import CollisionMonitor
from flexarm_estimator.core.ukf import FlexArmUKF

REST = (0.60, -0.72)  # rad, section 6.1


def make_model(n_modes: int = 2):
    """The collision-free model of flexarm_sim with the default arm parameters."""
    from flexarm_sim.core.model import FlexArmModel
    from flexarm_sim.core.params import load_params

    return FlexArmModel(load_params(), n_modes=n_modes)


def default_P0(model) -> np.ndarray:
    """P0 of config/ukf.yaml (diagonal per state group of eq. 11)."""
    N = model.n_modes
    return np.diag(np.r_[np.full(2 * N, 1e-6), np.full(2 * N, 1e-8), 1e-6, 1e-6, 1e-6, 1e-6])


class PD:
    """Joint PD on the estimate that holds the rest pose (no controller package needed)."""

    def __init__(self, theta_ref=REST, kp: float = 2.0, kd: float = 0.2) -> None:
        self.theta_ref = np.asarray(theta_ref, float)
        self.kp, self.kd = kp, kd

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.kp * (self.theta_ref - x[-2:]) - self.kd * x[-4:-2]


@dataclass
class Run:
    """Per-sample record of a plant + UKF run."""

    t: np.ndarray
    v: np.ndarray  # true state v(k)
    x: np.ndarray  # v̂(k|k)
    Pdiag: np.ndarray
    r: np.ndarray
    nis: np.ndarray
    paper_events: list[int]
    nis_events: list[int]
    repairs: int


def run_closed_loop(model, duration: float, seed: int, events=(), controller=None, monitor=None) -> Run:
    """Plant (flexarm_sim) with noise, UKF in the loop, torque = controller(v̂(k|k)); ``events`` scheduled."""
    from flexarm_sim.core.simulation import Plant

    controller = PD() if controller is None else controller
    v0 = model.state(theta=REST)
    plant = Plant(model, seed=seed, process_noise=True, observation_noise=True)
    plant.reset(v0)
    for ev in events:
        plant.schedule(ev)
    ukf = FlexArmUKF(model, v0=v0, P0=default_P0(model))
    mon = CollisionMonitor(method="paper") if monitor is None else monitor
    K = int(round(duration / model.dt)) + 1
    n = model.n_state
    out = Run(
        t=np.arange(K) * model.dt,
        v=np.empty((K, n)),
        x=np.empty((K, n)),
        Pdiag=np.empty((K, n)),
        r=np.empty(K),
        nis=np.empty(K),
        paper_events=[],
        nis_events=[],
        repairs=0,
    )
    f = None
    for k in range(K):
        out.v[k] = plant.state
        res = ukf.step(plant.measure(), f)
        d = mon(res.r, res.nis)
        out.x[k], out.Pdiag[k], out.r[k], out.nis[k] = res.x, np.diagonal(res.P), res.r, res.nis
        if d.paper.event:
            out.paper_events.append(k)
        if d.nis.event:
            out.nis_events.append(k)
        if k < K - 1:
            f = controller(res.x)
            plant.step(f)
    out.repairs = ukf.covariance_repairs
    return out

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Tip-hold LQR for the SUSPENDED mode (beyond the paper's eq. 55 + law 53).

The paper holds the suspend point (X_c, Y_c) of eq. (54) with the tracking law
(53) on the frozen reference (55). After a hard hit that law saturates and its
hyperplane, designed for joint-space tracking, has no notion of the tool point:
the tip rings with the first beam mode for seconds. Here the suspended arm is
held by a discrete LQR on the RK4 step of the shared model (python-control
``dlqr``), with a cost on the *tool point*:

    J = sum_k  q_p |J_p v_e|^2 + q_v |J_v v_e|^2 + q_h |du_high|^2 + q_s |v_e|^2 + r |f|^2

J_p = d(X, Y)/dv (eqs. 57-58 linearised), J_v the same rows applied to the rates
(tip velocity), du_high the rates of the beam modes j >= 2 of both links. The
command is scaled as a vector at the torque limit (direction kept), as the
recovery hyperplane of the SMC did.

Why the second-mode rate weight: a 1 N s hit at mid-link 1 puts ~6 mm of tip
amplitude into the second coupled mode (42.4 Hz), whose structural damping is
~1e-4 (Kelvin-Voigt c_D of Table 1). Its modal input from the hub torques is
small (``second_mode_decay_bound``): with 2 x 20 N m at best 3.1 mm/s of
amplitude, so a hold needs every bit of it from the first samples on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import control
import numpy as np

from .smc import LawOutput


def tip_jacobian(model: Any, v0: np.ndarray) -> np.ndarray:
    """d(X, Y)/dv at v0 (2, n): eqs. (57)-(58) differentiated by complex step (exact to rounding)."""
    n = int(model.n_state)
    h = 1e-30
    V = np.asarray(v0, dtype=float).reshape(n) + 1j * h * np.eye(n)
    return np.ascontiguousarray((np.asarray(model.tip_position(V)).imag / h).T)


def tip_velocity_jacobian(model: Any, v0: np.ndarray, Jp: np.ndarray | None = None) -> np.ndarray:
    """Tip velocity (dX/dt, dY/dt) = J_p(q) q_dot as rows on the rate states of v (2, n), at rest.

    ``Jp``: ``tip_jacobian(model, v0)`` if the caller has it already.
    """
    if Jp is None:
        Jp = tip_jacobian(model, v0)
    Jv = np.zeros_like(Jp)
    Jv[:, model.idx_du] = Jp[:, model.idx_u]
    Jv[:, model.idx_dtheta] = Jp[:, model.idx_theta]
    return Jv


def higher_mode_rate_indices(model: Any) -> list[int]:
    """Indices in v of the modal rates du_ij with j >= 2 (both links)."""
    N = int(model.n_modes)
    du = np.arange(model.n_state)[model.idx_du]
    return [int(du[i * N + j]) for i in range(2) for j in range(1, N)]


class TipHoldLQR:
    """f(k) = -K v_e(k), K from the discrete Riccati equation of the tool-point cost (module doc).

    ``v0``: linearisation point (rest, zero deflection); ``torque_limit`` (N m per
    joint, > 0, inf allowed); ``S``: an optional hyperplane (2, n) whose sigma = S v_e
    is reported in the output for the status (the law does not use it).
    """

    def __init__(
        self,
        model: Any,
        v0: np.ndarray,
        *,
        tip_position_weight: float,
        tip_velocity_weight: float,
        higher_mode_rate_weight: float,
        state_weight: float,
        torque_weight: float,
        torque_limit: Sequence[float] = (math.inf, math.inf),
        S: np.ndarray | None = None,
    ) -> None:
        n = int(model.n_state)
        for name, w in (
            ("hold_tip_position_weight", tip_position_weight),
            ("hold_tip_velocity_weight", tip_velocity_weight),
            ("hold_higher_mode_rate_weight", higher_mode_rate_weight),
        ):
            if not (math.isfinite(w) and w >= 0.0):
                raise ValueError(f"{name}: must be >= 0 and finite, got {w}")
        if not (math.isfinite(state_weight) and state_weight > 0.0):
            raise ValueError(f"hold_state_weight: must be > 0 (Q positive definite), got {state_weight}")
        if not (math.isfinite(torque_weight) and torque_weight > 0.0):
            raise ValueError(f"hold_torque_weight: must be > 0, got {torque_weight}")
        lim = np.asarray(torque_limit, dtype=float).reshape(-1)
        if lim.shape != (2,) or np.any(np.isnan(lim)) or np.any(lim <= 0.0):
            raise ValueError(f"torque_limit: need two positive limits in N m (inf allowed), got {lim}")
        v0 = np.asarray(v0, dtype=float).reshape(n)
        Ad, Bd = model.linearize(v0, discrete=True)  # one RK4 step of model.dt, ZOH torque
        Jp = tip_jacobian(model, v0)
        Jv = tip_velocity_jacobian(model, v0, Jp)
        Q = tip_position_weight * Jp.T @ Jp + tip_velocity_weight * Jv.T @ Jv + state_weight * np.eye(n)
        hi = higher_mode_rate_indices(model)
        Q[hi, hi] += higher_mode_rate_weight
        Q = 0.5 * (Q + Q.T)
        R = torque_weight * np.eye(2)
        try:
            K, P, poles = control.dlqr(Ad, Bd, Q, R)
        except Exception as exc:  # python-control raises several types
            raise ValueError(f"hold: discrete Riccati equation has no stabilising solution: {exc}") from exc
        self.K = np.ascontiguousarray(np.asarray(K, dtype=float))
        self.P = np.asarray(P, dtype=float)
        self.closed_loop_poles = np.asarray(poles)  # z-plane
        self.A, self.B, self.Q, self.R = Ad, Bd, Q, R
        self.v0 = v0
        self.torque_limit = lim
        self._S = None if S is None else np.ascontiguousarray(np.asarray(S, dtype=float).reshape(2, n))

    @property
    def spectral_radius(self) -> float:
        """Largest |z| of A - B K (< 1: the linear hold loop is stable)."""
        return float(np.max(np.abs(self.closed_loop_poles)))

    def __call__(self, v_e: np.ndarray) -> LawOutput:
        """Torque for the error state v_e = v_hat - v_eq (eq. 41), scaled to the limit as a vector."""
        f_raw = -self.K.dot(v_e)
        r = float((np.abs(f_raw) / self.torque_limit).max())
        f = f_raw / r if r > 1.0 else f_raw
        sigma = self._S.dot(v_e) if self._S is not None else np.zeros(2)
        return LawOutput(
            f=f, f_raw=f_raw, sigma=sigma, sigma_norm=math.sqrt(float(sigma @ sigma)), saturated=r > 1.0
        )


def second_mode_decay_bound(
    model: Any, v0: np.ndarray, v: np.ndarray, torque_limit: Sequence[float], freq_hz: float
) -> tuple[float, float]:
    """Physical bound for one lightly damped mode: (tip amplitude now, m; fastest decay, m/s).

    Linearises the arm at rest at v0 (continuous), takes the mode nearest ``freq_hz``
    with left eigenvector w, and bounds d|z|/dt for z = w (v - v0) under |f_j| <=
    limit_j: any torque reduces |z| by at most sum_j limit_j |w B_j| (averaged over a
    cycle: 2/pi of that). Both are scaled to tool-point amplitude 2 |J_p psi| |z|.
    """
    A, B = model.linearize(v0)
    lam, Psi = np.linalg.eig(A)
    W = np.linalg.inv(Psi)
    i = int(np.argmin(np.abs(np.abs(lam.imag) / (2 * math.pi) - freq_hz) + (lam.imag < 0)))
    Jp = tip_jacobian(model, v0)
    gain = float(np.linalg.norm(2.0 * np.abs(Jp @ Psi[:, i])))
    z = complex(W[i] @ (np.asarray(v, dtype=float) - v0))
    rate = (2.0 / math.pi) * float(np.sum(np.asarray(torque_limit, dtype=float) * np.abs(W[i] @ B)))
    return abs(z) * gain, rate * gain

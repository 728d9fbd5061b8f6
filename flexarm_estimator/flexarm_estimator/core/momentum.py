# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The generalized-momentum observer on the rigid two-link arm: the industrial baseline (beyond the paper).

De Luca & Mattone (2005); Haddadin, De Luca, Albu-Schäffer, "Robot collisions: a survey on
detection, isolation and identification", IEEE T-RO 2017, sec. IV-B. With the joint
momentum p = M(θ) θ̇ of the rigid links, Lagrange's equations give

    ṗ = Q τ + ∂T/∂θ + τ_ext,        ∂T/∂θ = ½ θ̇ᵀ (∂M/∂θ) θ̇  (= Cᵀ(θ, θ̇) θ̇),

so the residual r = K_O [p(t) − p(0) − ∫ (Q τ + ∂T/∂θ + r) ds] obeys ṙ = K_O (τ_ext − r): a
first-order low pass of the external joint torque, with no joint acceleration and no inverse
inertia. It uses what an industrial arm has, the joint angles and the motor torques; here the
potentiometers (θ1, θ2, eq. 7) and the commanded torques, **not** the strain sensors.

The rigid model is the shared one of ``flexarm_sim`` with the beams held straight (u = 0):
links, hubs J1, J2 and the tip units m1, m2, J3, J4, with θ2 absolute and Q τ = (τ1 − τ2, τ2)
(eqs. 3-4); no gravity (horizontal plane) and no joint friction, as the model has none. Its
joint block is M(Δ) = A0 + A1 cos Δ + A2 sin Δ with Δ = θ2 − θ1; the three matrices are read
from ``FlexArmModel.mass_matrix`` at three angles and checked at a fourth (no second copy of
the dynamics). The beams' vibration is what this model does not know: it reaches the joints
(the arm's coupled modes, 4.5-50 Hz) and is the observer's model error, against which its
threshold is calibrated as the UKF's are.

Decisions (design.md, "momentum observer"):

* **Velocity.** The potentiometers give angles (σ = 1e-4 rad at 1 kHz); θ̇ comes from a
  second-order state-variable filter (critically damped, ``velocity_bandwidth`` Hz), the usual
  filtered differentiator. The torque term goes through the same filter, so that the residual
  stays a low pass of τ_ext (filtered once more by the same H(s)) rather than picking up the
  filter's lag in every acceleration.
* **Discrete observer.** r_k = β r_{k−1} + (1 − β) d_k, β = exp(−K_O Δt), with the per-sample
  disturbance d_k = (p_k − p_{k−1}) / Δt − Q τ_f − ∂T/∂θ: the exact discretisation of ṙ = K_O (d − r)
  for d held over the sample.
* **Statistic.** s = max_i |r_i| / σ_i: one threshold per joint in units of its own scale
  σ_i (N m), as industrial arms set them (a Franka has one per joint). Calibrated like the
  UKF's statistics (``campaign --calibrate``, ``flexarm calibrate``).
* **Isolation by its theory.** A transverse impulse s0 at x on link 1 moves only θ1's
  momentum (the point's Jacobian is (x, 0)); on link 2 at x it moves both, by
  (L1 cos(θ2 − θ1), x) s0 (``FlexArmModel.contact_jacobian`` at u = 0). So the link is 2 when
  the θ2 part of the residual's impulse (∫ r dt over a short window after the event) is more
  than ``link2_ratio`` of the θ1 part, and for link 2 the position and the impulse follow
  (x̂ = L1 cos Δ · ι2 / ι1, ŝ0 = ι1 / (L1 cos Δ)); on link 1 only the moment x·s0 is
  observable (one equation, two unknowns): position and impulse are not given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import expm

#: Defaults (config/ukf.yaml documents them).
DEFAULT_GAIN = 300.0  # K_O, 1/s
DEFAULT_VELOCITY_BANDWIDTH = 50.0  # Hz
DEFAULT_SCALE = (0.1, 0.02)  # σ_i, N m
DEFAULT_LINK2_RATIO = 0.1


class MomentumError(ValueError):
    """A bad momentum-observer parameter (names it)."""


@dataclass(frozen=True)
class RigidArm:
    """The rigid two-link arm of a ``FlexArmModel`` (beams straight): M(Δ) = A0 + A1 cos Δ + A2 sin Δ.

    ``Qf``: generalized motor forces f @ Qf = (τ1 − τ2, τ2) (eqs. 3-4); ``L1`` (m): O1 to O2;
    ``gains``: the potentiometers' a3, a4 (eq. 7).
    """

    A0: np.ndarray
    A1: np.ndarray
    A2: np.ndarray
    Qf: np.ndarray
    L1: float
    gains: tuple[float, float]

    @classmethod
    def from_model(cls, model: Any) -> RigidArm:
        """Read M's joint block at u = 0 from the shared model (three angles, checked at a fourth)."""
        n = int(model.n_state)
        jt = slice(model.n_q - 2, model.n_q)

        def joint_block(delta: float) -> np.ndarray:
            v = np.zeros(n)
            v[-1] = delta  # θ1 = 0, θ2 = Δ: M depends on θ2 − θ1 only
            return np.asarray(model.mass_matrix(v))[jt, jt]

        m0, m90, m180 = joint_block(0.0), joint_block(math.pi / 2), joint_block(math.pi)
        A0 = 0.5 * (m0 + m180)
        A1 = 0.5 * (m0 - m180)
        A2 = m90 - A0
        probe = 0.7
        want = A0 + A1 * math.cos(probe) + A2 * math.sin(probe)
        got = joint_block(probe)
        if not np.allclose(got, want, rtol=1e-9, atol=1e-12 * float(np.abs(A0).max())):
            raise MomentumError(
                "model: its rigid joint block is not A0 + A1 cos(th2 - th1) + A2 sin(th2 - th1)"
            )
        p = model.params
        return cls(
            A0=A0,
            A1=A1,
            A2=A2,
            Qf=np.array([[1.0, 0.0], [-1.0, 1.0]]),
            L1=float(model.L1),
            gains=(float(p.sensor_gain3), float(p.sensor_gain4)),
        )

    def mass(self, theta: np.ndarray) -> np.ndarray:
        """M(θ) (kg m²), 2 × 2."""
        d = float(theta[1] - theta[0])
        return self.A0 + self.A1 * math.cos(d) + self.A2 * math.sin(d)

    def momentum(self, theta: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """The joint momentum p = M(θ) θ̇ (N m s)."""
        return self.mass(theta) @ rate

    def dT_dtheta(self, theta: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """∂T/∂θ = ½ θ̇ᵀ ∂M/∂θ θ̇ (N m); ∂/∂θ1 = −∂/∂θ2 since M depends on θ2 − θ1."""
        d = float(theta[1] - theta[0])
        dM = -self.A1 * math.sin(d) + self.A2 * math.cos(d)
        g2 = 0.5 * float(rate @ dM @ rate)
        return np.array([-g2, g2])

    def joint_impulse(self, theta: np.ndarray, link: int, x: float, s0: float) -> np.ndarray:
        """Joint part of Jᵀ s0 for a transverse impulse s0 (N s) at x (m) on a straight link (N m s)."""
        if link == 1:
            return np.array([x * s0, 0.0])
        if link == 2:
            return np.array([self.L1 * math.cos(float(theta[1] - theta[0])) * s0, x * s0])
        raise MomentumError(f"link: must be 1 or 2, got {link!r}")


def _svf(bandwidth_hz: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation of ẍ = ω² (u − x) − 2ω ẋ (critically damped): (Φ 2×2, Γ 2)."""
    w = 2.0 * math.pi * bandwidth_hz
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
    B = np.array([0.0, w * w])
    E = expm(np.block([[A, B[:, None]], [np.zeros((1, 3))]]) * dt)
    return E[:2, :2], E[:2, 2]


@dataclass(slots=True)
class MomentumSample:
    """One sample of the observer: residual r (N m, 2), statistic s = max |r_i| / σ_i."""

    residual: np.ndarray
    statistic: float


class MomentumObserver:
    """Generalized-momentum residual of the rigid arm from the potentiometers and the torques.

    Parameters
    ----------
    rigid : the rigid arm (``RigidArm.from_model``).
    dt : sample period Δt (s).
    gain : K_O (1/s), the residual's bandwidth.
    velocity_bandwidth : cut-off of the velocity filter (Hz).
    scale : σ_i (N m) per joint of the statistic.
    link2_ratio : isolation: link 2 when |ι2| > link2_ratio · |ι1| (module docstring).

    """

    def __init__(
        self,
        rigid: RigidArm,
        dt: float,
        gain: float = DEFAULT_GAIN,
        velocity_bandwidth: float = DEFAULT_VELOCITY_BANDWIDTH,
        scale: tuple[float, float] = DEFAULT_SCALE,
        link2_ratio: float = DEFAULT_LINK2_RATIO,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise MomentumError(f"dt: must be positive, got {dt}")
        if not (math.isfinite(gain) and gain > 0.0):
            raise MomentumError(f"momentum_gain: must be positive, got {gain}")
        if not (math.isfinite(velocity_bandwidth) and 0.0 < velocity_bandwidth < 0.5 / dt):
            raise MomentumError(
                f"momentum_velocity_bandwidth: must be in (0, {0.5 / dt:g}) Hz (Nyquist), "
                f"got {velocity_bandwidth}"
            )
        sc = np.asarray(scale, dtype=float).reshape(-1)
        if sc.shape != (2,) or not np.all(np.isfinite(sc) & (sc > 0.0)):
            raise MomentumError(f"momentum_scale: two positive values (N m), got {scale!r}")
        if not (math.isfinite(link2_ratio) and link2_ratio > 0.0):
            raise MomentumError(f"momentum_link2_ratio: must be positive, got {link2_ratio}")
        self.rigid = rigid
        self.dt = float(dt)
        self.gain = float(gain)
        self.beta = math.exp(-self.gain * self.dt)
        self.inv_scale = 1.0 / sc
        self.link2_ratio = float(link2_ratio)
        self._Phi, self._Gam = _svf(float(velocity_bandwidth), self.dt)
        self._gain_inv = np.array([1.0 / g for g in rigid.gains])
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next sample starts the filters (at rest) and gives r = 0."""
        self.started = False
        self.residual = np.zeros(2)
        self._z = np.zeros((2, 2))  # per joint (θ_f, θ̇_f)
        self._tau = np.zeros((2, 2))  # per generalized force (Qτ_f, its rate)
        self._p = np.zeros(2)

    def step(self, y: np.ndarray, torque: np.ndarray | None) -> MomentumSample:
        """One sample of y (4, eq. 13; the potentiometers are y[2:4]) and of the torque f (N m, 2).

        ``torque``: the command applied over the interval that ends at this sample (None: the first
        sample, or the first after a gap: the filters start again at rest).
        """
        theta = np.asarray(y, dtype=float)[2:4] * self._gain_inv
        if not self.started or torque is None:
            self.reset()
            self.started = True
            self._z[:, 0] = theta
            q = np.zeros(2) if torque is None else np.asarray(torque, float) @ self.rigid.Qf
            self._tau[:, 0] = q
            self._p = self.rigid.momentum(theta, np.zeros(2))
            return MomentumSample(self.residual.copy(), 0.0)
        q = np.asarray(torque, dtype=float) @ self.rigid.Qf
        # the same filter H(s) on θ (its rate output is θ̇_f) and on Q τ (eq. 3-4 forces)
        self._z = self._z @ self._Phi.T + np.outer(theta, self._Gam)
        self._tau = self._tau @ self._Phi.T + np.outer(q, self._Gam)
        th_f, rate_f = self._z[:, 0], self._z[:, 1]
        p = self.rigid.momentum(th_f, rate_f)
        d = (p - self._p) / self.dt - self._tau[:, 0] - self.rigid.dT_dtheta(th_f, rate_f)
        self._p = p
        self.residual = self.beta * self.residual + (1.0 - self.beta) * d
        s = float(np.max(np.abs(self.residual) * self.inv_scale))
        return MomentumSample(self.residual.copy(), s if math.isfinite(s) else math.inf)

    def isolate(self, residuals: np.ndarray, theta: np.ndarray) -> tuple[int, float, float]:
        """(link, position m, impulse N s) from the residuals r (M, 2) of a window after an event.

        ι = Σ r Δt is the joint impulse the observer saw (its low pass integrates to the impulse);
        link 2 when |ι2| > link2_ratio |ι1|. Position and impulse for link 2 only (NaN on link 1).
        """
        iota = np.asarray(residuals, dtype=float).reshape(-1, 2).sum(axis=0) * self.dt
        if not np.all(np.isfinite(iota)) or abs(iota[1]) <= self.link2_ratio * abs(iota[0]):
            return 1, math.nan, math.nan
        c = self.rigid.L1 * math.cos(float(theta[1] - theta[0]))
        if abs(iota[0]) < 1e-12 or abs(c) < 1e-9:
            return 2, math.nan, math.nan
        return 2, c * float(iota[1] / iota[0]), float(iota[0] / c)


__all__ = [
    "DEFAULT_GAIN",
    "DEFAULT_LINK2_RATIO",
    "DEFAULT_SCALE",
    "DEFAULT_VELOCITY_BANDWIDTH",
    "MomentumError",
    "MomentumObserver",
    "MomentumSample",
    "RigidArm",
]

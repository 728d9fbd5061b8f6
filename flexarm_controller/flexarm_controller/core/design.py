# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Design of the sliding-mode controller of section 5.2 (eqs. 43-51).

* A_e, B_e (eq. 44): Jacobians of the flexible model at a linearisation point
  v0 (``FlexArmModel.linearize``). The paper writes A(0), B(0); with absolute
  angles that is the arm stretched straight (theta1 = theta2 = 0). The model
  depends on the angles only through theta2 - theta1, so "the configuration of
  the trajectory" is one relative angle; see ``linearization_state``.
* Q (eqs. 48-49): Q = diag{Theta1, Theta3, Theta2, Theta4, q9, q11, q10, q12}.
  With the state order of eq. (11), [du1, du2, u1, u2, dtheta1, dtheta2,
  theta1, theta2], the blocks land on: Theta1 = q1 I + q3 Psi1 -> du1 (link-1
  modal velocities: q1 weighs du1^2, q3 du1''^2), Theta3 = q5 I + q7 Psi2 ->
  du2, Theta2 = q2 I + q4 Psi1 -> u1, Theta4 = q6 I + q8 Psi2 -> u2,
  q9 -> de1, q11 -> de2, q10 -> e1, q12 -> e2. The printed ordering is thus
  consistent with eq. (11) and with the cost functional (48).
  Psi_i = int phi_i'' phi_i''^T dx (eq. 49) comes from the model
  (``modes[i].psi``, 1/m^3). The identity blocks are used as printed
  (q I_N). With the project's mode normalisation (1/l) int phi^2 dx = 1 the
  integral int du^2 dx of (48) equals l * sum du_k^2, i.e. the literal
  functional would carry an extra factor l_i (0.3 m) on q1, q2, q5, q6; the
  weights are design choices and the printed Q is kept.
* P from the Riccati equation (47) with R = I (47 has no R), through
  python-control (``control.care``); S = B_e^T P (eq. 46).
* Why the paper's numbers fail here, and the defaults: with the modes
  normalised to (1/l) int phi^2 dx = 1, Psi_i = l diag(beta^4) is
  diag(1.2e3, 3.4e4) (link 1) and diag(1.4e3, 4.2e4) (link 2) 1/m^3, so
  q3 Psi1, q7 Psi2 (up to 2e7 on the second modal rates) and q4 Psi1, q8 Psi2
  dominate Q; the sliding surface sigma = 0 is then mostly beam deflection,
  on it the joint errors decay at 2.8 1/s, and the tip lags the line by up to
  70 mm (37 mm RMS, no noise). Independently, F / delta = 2 puts the linear
  reaching dynamics sigma' = -(F / delta) S B_e sigma at 4.9e3 and 1.2e4 1/s,
  beyond the 1 kHz sampling: the sampled loop f(k) of (53) with zero-order
  hold has spectral radius 11.6 (``sampled_loop_radius``) and chatters. The
  defaults keep the method (Q of 48-49, S = B_e^T P, law 53) and change the
  weights: curvature weights x 1e-3, joint-angle weights x 100, F / delta = 1
  (reaching rates 195 and 378 1/s, radius 0.9985). Because the angle columns
  of A_e are zero, (S B_e)^-1 S A_e v_e holds no angle feedback; the switching
  term F sigma / (||sigma|| + delta) is the only restoring torque and is capped
  at F. With the paper's F = 1 N m a large error (the stop after a collision)
  is pulled back by at most 1 N m; the default F = delta = 100 keeps F / delta
  = 1 (same small-signal loop) and moves the cap out of the way.
* Condition (51) on F: S B_e = B_e^T P B_e is a symmetric 2x2 matrix;
  "S B_e > 0" is read as positive definite (then F > 0 is required),
  "S B_e < 0" as negative definite (F < 0). An indefinite S B_e cannot satisfy
  (51) and is rejected.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import scipy.linalg

#: Paper's weights q1..q12, F and delta of section 6.1.
PAPER_Q: tuple[float, ...] = (50, 1000, 500, 10, 500, 1000, 500, 10, 10, 5000, 10, 5000)
PAPER_F = 1.0
PAPER_DELTA = 0.5

#: Project defaults (config/smc.yaml): the paper's weights with the curvature weights q3, q4, q7, q8
#: scaled by 1e-3, the joint-angle weights q10, q12 by 100, F / delta = 1, F = 100 N m (module docstring).
DEFAULT_Q: tuple[float, ...] = (50, 1000, 0.5, 0.01, 500, 1000, 0.5, 0.01, 10, 5e5, 10, 5e5)
DEFAULT_F = 100.0
DEFAULT_DELTA = 100.0

#: Linearisation choices (see ``linearization_state``).
LINEARIZATIONS = ("zero", "start", "angles")


def weight_matrix(q: Sequence[float], psi1: np.ndarray, psi2: np.ndarray) -> np.ndarray:
    """Q of eqs. (48)-(49) in the state order of eq. (11), shape (4N+4, 4N+4).

    ``q`` holds q1..q12 (q[0] = q1); ``psi1``, ``psi2`` are Psi_1, Psi_2 (N x N).
    """
    q = np.asarray(q, dtype=float).reshape(-1)
    if q.shape != (12,):
        raise ValueError(f"q: need the 12 weights q1..q12, got {q.shape[0]}")
    if not np.all(np.isfinite(q)) or np.any(q < 0.0):
        raise ValueError("q: weights must be finite and non-negative (Q is non-negative, eq. 48)")
    psi1 = np.asarray(psi1, dtype=float)
    psi2 = np.asarray(psi2, dtype=float)
    n = psi1.shape[0]
    eye = np.eye(n)
    q1, q2, q3, q4, q5, q6, q7, q8, q9, q10, q11, q12 = q
    theta1 = q1 * eye + q3 * psi1  # du1 block
    theta2 = q2 * eye + q4 * psi1  # u1 block
    theta3 = q5 * eye + q7 * psi2  # du2 block
    theta4 = q6 * eye + q8 * psi2  # u2 block
    Q = scipy.linalg.block_diag(theta1, theta3, theta2, theta4, np.diag([q9, q11, q10, q12]))
    return 0.5 * (Q + Q.T)  # Psi_i is symmetric up to quadrature rounding


def linearization_state(
    model: Any, kind: str, start_angles: Sequence[float], angles: Sequence[float] | None = None
) -> np.ndarray:
    """Linearisation point v0 of eq. (44), at rest (zero rates, zero deflection).

    ``kind``: "zero" -- v0 = 0, the paper's literal A(0), B(0) (arm stretched,
    theta2 - theta1 = 0); "start" -- the reference configuration at the start of
    the trajectory (``start_angles``; for section 6.1 theta = (0.594, -0.719)
    rad); "angles" -- the given ``angles`` (rad).
    """
    if kind == "zero":
        return np.zeros(model.n_state)
    if kind == "start":
        th = start_angles
    elif kind == "angles":
        if angles is None:
            raise ValueError("linearization 'angles' needs linearization_angles")
        th = angles
    else:
        raise ValueError(f"linearization: unknown kind {kind!r} (use one of {', '.join(LINEARIZATIONS)})")
    th = np.asarray(th, dtype=float).reshape(2)
    return np.asarray(model.state(theta=(float(th[0]), float(th[1]))), dtype=float)


@dataclass(frozen=True)
class SMCDesign:
    """Matrices of the sliding-mode design (eqs. 44-47) and the equivalent-control gain."""

    A: np.ndarray  # A_e, eq. (44)
    B: np.ndarray  # B_e, eq. (44)
    Q: np.ndarray  # eq. (48)
    P: np.ndarray  # Riccati solution, eq. (47)
    S: np.ndarray  # hyperplane S = B_e^T P, eq. (46), shape (2, n)
    SB: np.ndarray  # S B_e, shape (2, 2)
    K_eq: np.ndarray  # (S B_e)^-1 S A_e, shape (2, n): equivalent-control gain of eq. (53)
    v0: np.ndarray  # linearisation point
    sign: int  # +1 if S B_e is positive definite, -1 if negative definite (condition 51)
    closed_loop_poles: np.ndarray  # eigenvalues of A_e - B_e S (LQR loop, R = I)

    def riccati_residual(self) -> float:
        """Relative residual of eq. (47), Frobenius norms: ||res|| / (2 ||P A|| + ||P B B^T P|| + ||Q||)."""
        P, A, B, Q = self.P, self.A, self.B, self.Q
        r = P @ A + A.T @ P - P @ B @ B.T @ P + Q
        scale = 2.0 * np.linalg.norm(P @ A) + np.linalg.norm(P @ B @ B.T @ P) + np.linalg.norm(Q)
        return float(np.linalg.norm(r) / scale)


def design_smc(A: np.ndarray, B: np.ndarray, Q: np.ndarray, v0: np.ndarray | None = None) -> SMCDesign:
    """Solve eq. (47) with python-control, form S (46), S B_e and check the sign condition (51).

    Raises ValueError if the Riccati equation has no stabilising solution or
    S B_e is singular or indefinite.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    Q = np.asarray(Q, dtype=float)
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or Q.shape != (n, n):
        raise ValueError(f"design: shapes A {A.shape}, B {B.shape}, Q {Q.shape} do not match")
    try:
        # A^T P + P A - P B R^-1 B^T P + Q = 0 with R = I (eq. 47 has no R).
        P, poles, _G = control.care(A, B, Q, np.eye(B.shape[1]))
    except Exception as exc:  # python-control raises several types (ControlArgument, LinAlgError, ...)
        raise ValueError(f"design: Riccati equation (47) has no stabilising solution: {exc}") from exc
    P = np.asarray(P, dtype=float)
    P = 0.5 * (P + P.T)
    S = B.T @ P  # eq. (46)
    SB = S @ B
    SB = 0.5 * (SB + SB.T)  # B^T P B is symmetric
    eig = np.linalg.eigvalsh(SB)
    if np.all(eig > 0.0):
        sign = 1
    elif np.all(eig < 0.0):
        sign = -1
    else:
        raise ValueError(f"design: S B_e has eigenvalues {eig}: neither definite, condition (51) cannot hold")
    K_eq = np.linalg.solve(SB, S @ A)
    return SMCDesign(
        A=A,
        B=B,
        Q=Q,
        P=P,
        S=S,
        SB=SB,
        K_eq=K_eq,
        v0=np.zeros(n) if v0 is None else np.asarray(v0, dtype=float),
        sign=sign,
        closed_loop_poles=np.asarray(poles),
    )


def sampled_loop_radius(design: SMCDesign, F: float, delta: float, dt: float) -> float:
    """Spectral radius of the sampled loop: plant (43) with zero-order hold over dt (s), f(k) of (53).

    Law (53) linearised about sigma = 0 is f = -(K_eq + (F / delta) S) v_e; the plant
    A_e, B_e is discretised exactly (matrix exponential). Below 1: the sampled
    linear loop is stable.
    """
    A, B = design.A, design.B
    n, m = B.shape
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    Phi, Gam = M[:n, :n], M[:n, n:]
    K = design.K_eq + (F / delta) * design.S
    return float(np.max(np.abs(np.linalg.eigvals(Phi - Gam @ K))))


def design_for_model(
    model: Any,
    q: Sequence[float] = PAPER_Q,
    linearization: str = "start",
    start_angles: Sequence[float] = (0.0, 0.0),
    angles: Sequence[float] | None = None,
) -> SMCDesign:
    """Full design for a ``FlexArmModel``: A_e, B_e at the chosen point (44), Q (48-49), P, S (46-47)."""
    v0 = linearization_state(model, linearization, start_angles, angles)
    A, B = model.linearize(v0)
    Q = weight_matrix(q, model.modes[0].psi, model.modes[1].psi)
    return design_smc(np.asarray(A), np.asarray(B), Q, v0)

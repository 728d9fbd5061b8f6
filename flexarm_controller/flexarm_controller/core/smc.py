# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Discrete sliding-mode control law of eqs. (52)-(53), with torque saturation."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .design import SMCDesign

#: saturation modes of ``SlidingModeLaw``: per-joint clipping, or scaling of the torque vector
SATURATIONS = ("clip", "scale")


@dataclass(frozen=True)
class LawOutput:
    """One evaluation of eq. (53): torque (N m), before and after saturation, and sigma (eq. 52)."""

    f: np.ndarray  # applied torque [tau1, tau2], N m, within the limits
    f_raw: np.ndarray  # eq. (53) before saturation, N m
    sigma: np.ndarray  # sigma(k) = S v_e(k), eq. (52)
    sigma_norm: float
    saturated: bool


class SlidingModeLaw:
    """f(k) = -(S B_e)^-1 S A_e v_e(k) - F sigma(k) / (||sigma(k)|| + delta), eq. (53).

    ``F`` (N m) is the nonlinear gain, ``delta`` (> 0, units of sigma) the
    boundary-layer constant; ``torque_limit`` (N m, per joint, > 0 or inf)
    limits the command. ``saturation`` says how: ``"clip"`` clips each
    component (the default), ``"scale"`` scales the whole vector down until
    every component is within its limit, which keeps the direction of the
    coupled command (beyond the paper, which gives no limit; used by the
    recovery hyperplane of the suspend control, see ``TipController``).
    F must satisfy condition (51) for the design's
    S B_e: F > 0 for S B_e positive definite, F < 0 for negative definite
    (F = 0 is allowed: equivalent control only).
    """

    def __init__(
        self,
        design: SMCDesign,
        F: float = 1.0,
        delta: float = 0.5,
        torque_limit: Sequence[float] = (math.inf, math.inf),
        saturation: str = "clip",
    ) -> None:
        if not math.isfinite(F):
            raise ValueError(f"F: must be finite, got {F}")
        if F * design.sign < 0.0:
            raise ValueError(
                f"F: condition (51) needs sign(F) = sign(S B_e) = {design.sign:+d}, got F = {F} "
                f"(S B_e eigenvalues {np.linalg.eigvalsh(design.SB)})"
            )
        if not (math.isfinite(delta) and delta > 0.0):
            raise ValueError(f"delta: must be a positive constant, got {delta}")
        lim = np.asarray(torque_limit, dtype=float).reshape(-1)
        if lim.shape != (2,) or np.any(np.isnan(lim)) or np.any(lim <= 0.0):
            raise ValueError(
                f"torque_limit: need two positive limits in N m (inf allowed), got {torque_limit}"
            )
        if saturation not in SATURATIONS:
            raise ValueError(f"saturation: must be one of {SATURATIONS}, got {saturation!r}")
        self.saturation = saturation
        self.design = design
        self.F = float(F)
        self.delta = float(delta)
        self.torque_limit = lim
        self._K = np.ascontiguousarray(design.K_eq)
        self._S = np.ascontiguousarray(design.S)

    def __call__(self, v_e: np.ndarray) -> LawOutput:
        """Evaluate eq. (53) for the error state v_e = v_hat - v_eq (eq. 41)."""
        sigma = self._S.dot(v_e)  # eq. (52)
        nrm = math.sqrt(float(sigma.dot(sigma)))
        f_raw = -self._K.dot(v_e) - (self.F / (nrm + self.delta)) * sigma  # eq. (53)
        if self.saturation == "scale":
            r = float((np.abs(f_raw) / self.torque_limit).max())
            f = f_raw / r if r > 1.0 else f_raw
        else:
            f = np.minimum(np.maximum(f_raw, -self.torque_limit), self.torque_limit)
        saturated = bool((f != f_raw).any())
        return LawOutput(f=f, f_raw=f_raw, sigma=sigma, sigma_norm=nrm, saturated=saturated)

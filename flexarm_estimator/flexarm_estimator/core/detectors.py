# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Collision detectors: two on the UKF innovation (section 4, eqs. 34-36, NIS), one on the joints.

Four statistics are computed for every sample:

* ``paper``: r(k) = μᵀμ with μ(k) = y(k) − C v̂(k|k) (eqs. 34, 36), against a fixed
  ε (the paper's 1e-7, units of y²).
* ``nis``: the normalised innovation squared ν(k)ᵀ P_yy⁻¹ ν(k), ν = y(k) − ŷ(k|k−1)
  (eqs. 28-29). Without a collision it is χ² with m = 4 degrees of freedom, so
  its threshold follows from a false-alarm probability per sample:
  χ²_m.isf(p); the default p = 1/3.6e6 (one false alarm per hour at 1 kHz)
  gives 36.09.
* ``strain_nis``: the NIS of the two strain channels alone, ν_sᵀ P_yy,ss⁻¹ ν_s (χ² with 2 degrees
  of freedom for a consistent filter; its default threshold χ²₂.isf(p), 30.2 at one per hour).
  Beyond the paper: on a plant whose hub inertias and tip masses differ from the filter's, the
  joint channels' innovations carry that model error in free motion, and they set the calibrated
  NIS threshold (measured, ``mismatch`` family: the largest collision-free NIS came from the
  joints, 46 of 47), while a hit shows in the strain first; a hit on link 1's tip unit (a 0.3 kg
  mass: it moves more than it bends the beam) stays under the full NIS's threshold for 12-20 ms
  and crosses the strain NIS's in 5-12 ms (design.md, "blind zone").
* ``momentum``: the generalized-momentum residual of the rigid arm from the potentiometers and
  the commanded torques (``momentum.py``; the industrial baseline, no strain sensors),
  s = max_i |r_i| / σ_i against a calibrated threshold.

A parameter selects which one raises collision events. Events latch: one event
per collision; the detector re-arms after its statistic has stayed at or below
the threshold for ``rearm_time`` seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

#: Detector names (the ``detector`` parameter of the node).
METHODS = ("paper", "nis", "strain_nis", "momentum")

#: The strain channels of y (eq. 13): the block of ``strain_nis``.
STRAIN_CHANNELS = (0, 1)

#: The paper's ε of section 6.2 (units of y², i.e. rad² for the potentiometers).
DEFAULT_PAPER_THRESHOLD = 1e-7

#: Threshold of the momentum statistic max |r_i| / σ_i (dimensionless; config/ukf.yaml says where
#: the shipped value comes from).
DEFAULT_MOMENTUM_THRESHOLD = 10.0

#: One false alarm per hour at 1 kHz.
DEFAULT_FALSE_ALARM_PROBABILITY = 1.0 / 3.6e6

#: Quiet time before a latched detector re-arms (s).
DEFAULT_REARM_TIME = 0.2


class DetectorError(ValueError):
    """A bad detector parameter (names the parameter)."""


def block_nis(innovation: np.ndarray, S: np.ndarray, channels: tuple[int, int] = STRAIN_CHANNELS) -> float:
    """NIS of two channels of y: ν_bᵀ S_bb⁻¹ ν_b with the 2 × 2 block of P_yy (closed-form inverse)."""
    i, j = channels
    a, b, d = float(S[i, i]), float(S[i, j]), float(S[j, j])
    x, y = float(innovation[i]), float(innovation[j])
    det = a * d - b * b
    if not det > 0.0:
        return math.inf
    return (d * x * x - 2.0 * b * x * y + a * y * y) / det


def nis_threshold(false_alarm_probability: float, dof: int = 4) -> float:
    """χ²_dof quantile with upper-tail probability ``false_alarm_probability`` per sample."""
    p = float(false_alarm_probability)
    if not (0.0 < p < 1.0):
        raise DetectorError(f"nis_false_alarm_probability: must be in (0, 1), got {false_alarm_probability}")
    if int(dof) != dof or dof < 1:
        raise DetectorError(f"dof: must be a positive integer, got {dof}")
    return float(chi2.isf(p, int(dof)))


@dataclass(slots=True)  # not frozen: 4x cheaper to build, once per sample
class Decision:
    """One detector's verdict for one sample.

    ``above``: the statistic exceeds the threshold now; ``event``: a new (latched)
    collision event starts at this sample.
    """

    statistic: float
    threshold: float
    above: bool
    event: bool


class LatchedThreshold:
    """Threshold test that latches on the first exceedance and re-arms after a quiet time.

    ``rearm_samples``: number of consecutive samples with statistic ≤ threshold
    after which a latched detector accepts a new event.
    """

    def __init__(self, threshold: float, rearm_samples: int) -> None:
        if not (math.isfinite(threshold) and threshold > 0.0):
            raise DetectorError(f"threshold: must be positive and finite, got {threshold}")
        if int(rearm_samples) != rearm_samples or rearm_samples < 1:
            raise DetectorError(f"rearm_samples: must be a positive integer, got {rearm_samples}")
        self.threshold = float(threshold)
        self.rearm_samples = int(rearm_samples)
        self.reset()

    def reset(self) -> None:
        """Arm the detector and forget the event count."""
        self.armed = True
        self.quiet = 0
        self.events = 0

    def __call__(self, statistic: float) -> Decision:
        """Decide for one sample; a non-finite statistic counts as above the threshold."""
        s = float(statistic)
        above = not (s <= self.threshold)  # NaN counts as above
        event = False
        if self.armed:
            if above:
                event = True
                self.events += 1
                self.armed = False
                self.quiet = 0
        elif above:
            self.quiet = 0
        else:
            self.quiet += 1
            if self.quiet >= self.rearm_samples:
                self.armed = True
        return Decision(statistic=s, threshold=self.threshold, above=above, event=event)


@dataclass(slots=True)  # not frozen: 4x cheaper to build, once per sample
class MonitorOutput:
    """Every detector's decision for one sample and which one is selected."""

    method: str
    paper: Decision
    nis: Decision
    momentum: Decision
    strain_nis: Decision

    @property
    def selected(self) -> Decision:
        """Decision of the detector chosen by ``method``."""
        return getattr(self, self.method)

    @property
    def event(self) -> bool:
        """A new collision event of the selected detector at this sample."""
        return self.selected.event


class CollisionMonitor:
    """Runs the ``paper``, ``nis`` and ``momentum`` detectors side by side; ``method`` picks the one acted on.

    Parameters
    ----------
    method : one of :data:`METHODS`.
    paper_threshold : ε of section 6.2 (units of y²).
    nis_false_alarm_probability : target false-alarm probability per sample of the NIS test.
    momentum_threshold : threshold of max_i |r_i| / σ_i of the momentum observer.
    strain_nis_threshold : threshold of the strain NIS (None: χ²₂ at ``nis_false_alarm_probability``).
    rearm_time : quiet time (s) before a latched detector re-arms.
    dt : sample period (s).
    dof : number of observations m (4).

    """

    def __init__(
        self,
        method: str = "nis",
        paper_threshold: float = DEFAULT_PAPER_THRESHOLD,
        nis_false_alarm_probability: float = DEFAULT_FALSE_ALARM_PROBABILITY,
        rearm_time: float = DEFAULT_REARM_TIME,
        momentum_threshold: float = DEFAULT_MOMENTUM_THRESHOLD,
        dt: float = 1e-3,
        dof: int = 4,
        strain_nis_threshold: float | None = None,
    ) -> None:
        if method not in METHODS:
            raise DetectorError(f"detector: expected one of {METHODS}, got {method!r}")
        if not (math.isfinite(paper_threshold) and paper_threshold > 0.0):
            raise DetectorError(f"paper_threshold: must be positive and finite, got {paper_threshold}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise DetectorError(f"dt: must be positive, got {dt}")
        if not (math.isfinite(rearm_time) and rearm_time > 0.0):
            raise DetectorError(f"rearm_time: must be positive and finite, got {rearm_time}")
        self.method = method
        rearm_samples = max(1, int(round(rearm_time / dt)))
        self.paper = LatchedThreshold(float(paper_threshold), rearm_samples)
        self.nis = LatchedThreshold(nis_threshold(nis_false_alarm_probability, dof), rearm_samples)
        if not (math.isfinite(momentum_threshold) and momentum_threshold > 0.0):
            raise DetectorError(f"momentum_threshold: must be positive and finite, got {momentum_threshold}")
        self.momentum = LatchedThreshold(float(momentum_threshold), rearm_samples)
        if strain_nis_threshold is None:
            strain_nis_threshold = nis_threshold(nis_false_alarm_probability, len(STRAIN_CHANNELS))
        self.strain_nis = LatchedThreshold(float(strain_nis_threshold), rearm_samples)

    @property
    def detectors(self) -> dict[str, LatchedThreshold]:
        """Every detector by name."""
        return {
            "paper": self.paper,
            "nis": self.nis,
            "strain_nis": self.strain_nis,
            "momentum": self.momentum,
        }

    @property
    def threshold(self) -> float:
        """Threshold of the selected detector."""
        return getattr(self, self.method).threshold

    @property
    def selected_armed(self) -> bool:
        """The selected detector is armed (no collision episode latched)."""
        return getattr(self, self.method).armed

    def reset(self) -> None:
        """Re-arm every detector."""
        self.paper.reset()
        self.nis.reset()
        self.momentum.reset()
        self.strain_nis.reset()

    def __call__(self, r: float, nis: float, momentum: float = 0.0, strain_nis: float = 0.0) -> MonitorOutput:
        """Run the detectors on r(k) (eq. 36), NIS(k), the momentum statistic and the strain NIS."""
        return MonitorOutput(
            method=self.method,
            paper=self.paper(r),
            nis=self.nis(nis),
            momentum=self.momentum(momentum),
            strain_nis=self.strain_nis(strain_nis),
        )

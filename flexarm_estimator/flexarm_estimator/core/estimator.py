# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""One sample of the estimator: UKF predict/update (eqs. 18-33), the momentum observer and the detectors.

Free of ROS: the ``ukf`` node feeds it ``ReadySample`` objects from the
``SampleAssembler`` and publishes what it returns.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .assembler import ReadySample
from .detectors import STRAIN_CHANNELS, CollisionMonitor, MonitorOutput, block_nis
from .isolation import ImpactIsolator, Isolation
from .momentum import MomentumObserver, MomentumSample
from .onset import OnsetTracker, whitened
from .ukf import FlexArmUKF, UpdateResult


@dataclass(frozen=True)
class Estimate:
    """Everything the node publishes for one sample.

    Attributes
    ----------
    t_ns : stamp t_k (ns) of y(k).
    result : the UKF update (v̂(k|k), P(k|k), ν, μ, r, NIS).
    monitor : every detector's decisions.
    tip : estimated tip position (X, Y) of eqs. (57)-(58), m.
    step_time_us : wall time of predict + update + detectors, µs.
    restarted : the filter was re-initialised at this sample (first sample, reset, long gap, numerics).
    isolation : link, position, impulse and onset of a collision event (None otherwise or when off).
    refined_isolation : the output-error fit over the isolator's window, at the sample that completes
        the window after an event (None otherwise).
    momentum : the momentum observer's residual and statistic (None when it is off).
    onset_ns : at a collision event, its estimated onset (ns; CollisionEvent.estimated_time): the
        earlier of the isolator's and the hinge fit of the strain innovations before the event
        (``onset.py``); the event's own stamp when neither gives one. None otherwise.

    """

    t_ns: int
    result: UpdateResult
    monitor: MonitorOutput
    tip: np.ndarray
    step_time_us: float
    restarted: bool
    isolation: Isolation | None = None
    refined_isolation: Isolation | None = None
    momentum: MomentumSample | None = None
    onset_ns: int | None = None


class CollisionEstimator:
    """UKF plus collision monitor, with the runtime statistics of ``StateEstimate``.

    Parameters
    ----------
    ukf : the filter.
    monitor : the detectors.
    max_gap : longest run of sample intervals (without a measurement) the filter predicts
        across; a longer gap re-initialises the filter from v̂0, P0.
    deadline_s : a step slower than this counts as a deadline miss (default: the model's Δt).
    isolator : optional GLR isolation run on each collision event (its time counts in the step).
    event_covariance : variances (state units²) added to the diagonal of P(k|k) when a collision
        event fires (None or zeros: off). Beyond the paper: the collision-free filter (14) sees the
        impact's velocity jump only through W Δt per sample and would take hundreds of ms to follow
        it; re-opening the rate covariance lets the next few position/strain samples re-estimate
        the rates (the reaction "covariance reset" of jump-tolerant Kalman filters).
    reopen_while_detected : beyond the event sample, add ``event_covariance`` to P(k|k) on every
        sample of a re-opening episode. An episode starts at the event, and again on any sample
        of the same collision (until the detector re-arms) whose statistic exceeds
        ``reopen_factor`` times the threshold; it ends after ``reopen_quiet`` samples in a row
        without a sample above the threshold (re-opened, the statistic drops at once, so "above
        the threshold" alone would end it after one sample). A sustained contact (an obstacle)
        is an unknown, persisting input that the collision-free model (14) cannot explain: with
        P re-opened the filter follows the (precise) measurements instead of a prediction that
        knows no contact, so its estimate stays usable for the reaction while the contact lasts
        (an adaptive reading of Q, cf. covariance matching, Mehra 1972); a contact that keeps
        pushing drives the statistic far past the threshold again within a few samples and
        re-opens it. The high re-trigger level and the short quiet time keep a filter that is
        not the plant (more modes, other parameters: its NIS exceeds the threshold now and then
        after a hit) from re-opening for the whole hold, which keeps the rate estimates noisy
        and lets the hold drift (measured on the obstacle scenarios, plant N = 6, E +5 %, tip
        masses -10/+10 %, suspend: link 2 held within 0.7 mm and link 1 within 11 mm with the
        defaults; re-opened until the detector re-arms 30 / 12 mm; re-trigger at 10 x the
        threshold 272 / 46 mm and a safety stop).
    reopen_quiet : samples (>= 1), reopen_factor : (>= 1) of the rule above.
    event_observation_covariance : V of eq. (29) from the first collision event on, until a reset
        (None: V stays). Beyond the paper: an impact excites every mode of the beams, the ones the
        filter leaves out (eq. 8 truncated) too, and with their small structural damping
        (Kelvin-Voigt: ζ ≈ 1.6e-4 at 113 Hz, a ring-down time of ~9 s) they ring for the rest
        of the run in the root strain. The filter takes that as measurement error of the
        strain channels from then on (``config.observation_covariance``); before it, free
        motion excites them little, and the smaller V keeps the detector sensitive.
    momentum : the generalized-momentum observer (``momentum.py``) run on the same samples (None:
        off, its statistic is 0). It restarts where the filter does and after a gap (its filters
        need consecutive samples).
    onset : the hinge onset of the strain innovations at an event (``onset.py``; None: off, the
        onset is the isolator's). It restarts with the filter and across gaps.
    contact_onset_s : an event whose onset lies this long (s) or more before it is a contact (a
        force that grew from zero, not an impulse: ``onset.py``): its episode re-opens P as
        ``reopen_while_detected`` does, until the detector re-arms (None or 0: never).
    """

    def __init__(
        self,
        ukf: FlexArmUKF,
        monitor: CollisionMonitor,
        max_gap: int = 100,
        deadline_s: float | None = None,
        isolator: ImpactIsolator | None = None,
        event_covariance: np.ndarray | None = None,
        reopen_while_detected: bool = False,
        reopen_quiet: int = 20,
        reopen_factor: float = 100.0,
        event_observation_covariance: np.ndarray | None = None,
        momentum: MomentumObserver | None = None,
        onset: OnsetTracker | None = None,
        contact_onset_s: float | None = None,
    ) -> None:
        self.ukf = ukf
        self.momentum = momentum
        self.onset = onset
        self._V_nominal = np.array(ukf.V, dtype=float)
        self._V_event = (
            None if event_observation_covariance is None else np.asarray(event_observation_covariance, float)
        )
        self.event_covariance = (
            None
            if event_covariance is None or not np.any(event_covariance)
            else np.asarray(event_covariance, dtype=float).reshape(ukf.model.n_state)
        )
        self.monitor = monitor
        self.reopen_while_detected = bool(reopen_while_detected)
        self._episode = False  # P is re-opened on every sample of an episode
        self._latched = False  # a collision event was raised and the detector has not re-armed
        self._contact = False  # the latched collision's onset lay contact_onset_ns before its event
        self.contact_onset_ns = (
            None if contact_onset_s is None or contact_onset_s <= 0 else round(1e9 * contact_onset_s)
        )
        self._quiet = 0
        self.reopen_quiet = max(1, int(reopen_quiet))
        self.reopen_factor = float(reopen_factor)
        self.reopened_samples = 0
        self.isolator = isolator
        self.max_gap = int(max_gap)
        self.deadline_us = 1e6 * float(ukf.model.dt if deadline_s is None else deadline_s)
        self.samples_processed = 0
        self.numerical_resets = 0
        self.gap_resets = 0
        self.deadline_misses = 0
        self.step_time_max_us = 0.0

    @property
    def covariance_repairs(self) -> int:
        """Eigenvalue-clipping repairs of P since start."""
        return self.ukf.covariance_repairs

    def reset(self) -> None:
        """Re-initialise v̂, P (to v̂0, P0) and re-arm the detectors; the next sample is update-only."""
        self.ukf.reset()
        self.ukf.V = self._V_nominal.copy()
        self.monitor.reset()
        if self.momentum is not None:
            self.momentum.reset()
        if self.onset is not None:
            self.onset.reset()
        self._episode = self._latched = self._contact = False
        if self.isolator is not None:
            self.isolator.reset()

    def _filter(self, sample: ReadySample) -> tuple[UpdateResult, bool]:
        ukf = self.ukf
        restarted = sample.first or not ukf.initialized
        if not restarted and len(sample.torques) > self.max_gap:
            self.gap_resets += 1
            restarted = True
        if restarted:
            ukf.reset()
            return ukf.update(sample.y), True
        if len(sample.torques) == 1:  # eqs. (18)-(36): predict and update in one call (compiled)
            return ukf.step(sample.y, sample.torques[0]), False
        for f in sample.torques:  # eq. (24) with the torque applied in each interval
            ukf.predict(f)
        return ukf.update(sample.y), False

    def process(self, sample: ReadySample) -> Estimate | None:
        """Filter one sample and run the detectors; None if the filter could not produce a finite estimate."""
        t0 = time.perf_counter_ns()
        try:
            result, restarted = self._filter(sample)
        except FloatingPointError:
            # the filter kept its last finite estimate; start again from v̂0, P0 on this sample
            self.numerical_resets += 1
            try:
                self.ukf.reset()
                result, restarted = self.ukf.update(sample.y), True
            except FloatingPointError:
                self.ukf.reset()
                return None
        mom = None
        if self.momentum is not None:
            consecutive = not restarted and len(sample.torques) == 1
            mom = self.momentum.step(sample.y, sample.torques[0] if consecutive else None)
        s_nis = block_nis(result.innovation, result.S)
        mon = self.monitor(result.r, result.nis, 0.0 if mom is None else mom.statistic, s_nis)
        iso = refined = None
        if self.isolator is not None:
            if restarted or len(sample.torques) != 1:
                self.isolator.reset()  # the signature recursion needs consecutive samples
            else:
                self.isolator.set_torque(sample.torques[0])
            self.isolator.record(sample.t_ns, result)  # a pending refinement's runs take this sample
            if self.isolator.refinement_complete:  # its window (isolation_window samples) is in
                refined = self.isolator.finish_refinement(self.ukf.V)
            if mon.event:
                iso = self.isolator.isolate()
                if self.isolator.window > 0:
                    self.isolator.begin_refinement(sample.t_ns)
        sel = mon.selected
        onset_ns = None
        if self.onset is not None:
            if restarted or len(sample.torques) != 1:
                self.onset.reset()
            self.onset.update(sample.t_ns, whitened(result.innovation, result.S, STRAIN_CHANNELS))
        if mon.event:
            # the earlier of the isolator's onset and the hinge fit's (onset.py)
            cands = [t for t in (None if iso is None else iso.onset, self._hinge_onset()) if t is not None]
            onset_ns = int(min(cands)) if cands else int(sample.t_ns)
            # a ramp that began long before the event: a contact, re-opened while it lasts
            self._contact = (
                self.contact_onset_ns is not None and sample.t_ns - onset_ns >= self.contact_onset_ns
            )
            self._episode, self._quiet, self._latched = True, 0, True
            if self._V_event is not None:
                self.ukf.V = self._V_event.copy()  # the left-out modes ring from now on
        elif self._latched and self.monitor.selected_armed:
            self._latched = self._contact = False  # the detector re-armed: the collision is over
        if not mon.event and self._latched and sel.statistic > self.reopen_factor * sel.threshold:
            self._episode, self._quiet = True, 0  # the contact still pushes: re-open again
        elif not mon.event and self._episode:
            # re-opened, the statistic drops at once: the episode ends after reopen_quiet samples
            # in a row without a sample above the threshold
            self._quiet = 0 if sel.above else self._quiet + 1
            if self._quiet >= self.reopen_quiet:
                self._episode = False
        if self.event_covariance is not None and (
            mon.event or ((self.reopen_while_detected or self._contact) and self._episode)
        ):
            self.ukf.P = self.ukf.P + np.diag(self.event_covariance)  # re-open P(k|k) after the jump
            if not mon.event:
                self.reopened_samples += 1
        dt_us = 1e-3 * (time.perf_counter_ns() - t0)
        self.samples_processed += 1
        if dt_us > self.step_time_max_us:
            self.step_time_max_us = dt_us
        if dt_us > self.deadline_us:
            self.deadline_misses += 1
        tip = np.asarray(self.ukf.model.tip_position(result.x), dtype=float).reshape(-1)
        return Estimate(
            t_ns=sample.t_ns,
            result=result,
            monitor=mon,
            tip=tip,
            step_time_us=dt_us,
            restarted=restarted,
            isolation=iso,
            refined_isolation=refined,
            momentum=mom,
            onset_ns=onset_ns,
        )

    def _hinge_onset(self) -> int | None:
        return None if self.onset is None else self.onset.onset()

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Tip controller of section 5: reference (56), IK (37-40), error state (41), SMC law (53), suspend (54-55).

``TipController.step(t, v_hat, nis)`` is the whole per-sample computation; the ROS
node only moves messages. Time is the sample time t_k of the estimate (s).
Beyond the paper: the hold point from the last estimate before the impact
(core/hold_point.py), the reactions suspend / retract / compliant (core/reaction.py),
the safety envelope with its latched damped stop, mode STOPPED (core/safety.py), and
every stop braking within a beam-deflection budget (core/stop.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import ConfigError, ControllerConfig
from .design import SMCDesign, design_for_model, sampled_loop_radius
from .hold import TipHoldLQR
from .hold_point import EstimateHistory
from .kinematics import JointReference, TwoLinkKinematics
from .reaction import JointDamping, retract_reference
from .safety import SafetyLimits, SafetyMonitor
from .smc import LawOutput, SlidingModeLaw
from .stop import BudgetedStop, StopPlan, StopSettings, relative_angles_of
from .supervisor import Mode, SuspendSupervisor
from .trajectory import FixedPoint, TipReference, Trajectory, WaypointTrajectory, straight_line

#: s, the quintic from where a budgeted stop's reference ends to its target (a few mm at most)
HANDOVER_TIME = 0.2


def _fmt_point(p: np.ndarray) -> str:
    return f"({p[0]:.4f}, {p[1]:.4f}) m"


@dataclass
class _StopJob:
    """A budgeted stop in progress (sample indices): ``TipController._request_plan``."""

    why: str
    target: np.ndarray | None  # tool point (m), None: to rest
    k_start: int
    coast_until: int  # the tracking law on the interrupted path before this sample
    k_end: int  # no new plan from here on (the last one runs out its horizon)
    next_plan: int
    start: Trajectory  # the reference the arm followed when the stop began (its first plan starts on it)
    coast_torque: np.ndarray  # N m, the command while coasting (the last one before the stop)
    usual: Trajectory | None = None  # the retract's own quintic, taken if it keeps the budget
    plans: int = 0


#: parameter that defines the path of each trajectory kind (named in errors)
TRAJECTORY_KEYS = {"line": "trajectory_D", "point": "trajectory_point", "waypoints": "trajectory_waypoints"}


def build_trajectory(cfg: ControllerConfig) -> Trajectory:
    """Reference trajectory of the configuration (kind line / point / waypoints)."""
    if cfg.trajectory_kind == "line":
        return straight_line(cfg.D, cfg.move_time, cfg.start_time)
    if cfg.trajectory_kind == "point":
        return FixedPoint(cfg.point, cfg.min_replan_time)
    return WaypointTrajectory(cfg.waypoints, cfg.segment_times, cfg.start_time, cfg.min_replan_time)


@dataclass(frozen=True)
class ControlOutput:
    """Result of one controller sample."""

    f: np.ndarray  # torque command [tau1, tau2], N m (saturated)
    f_raw: np.ndarray  # eq. (53) before saturation, N m
    saturated: bool
    sigma: np.ndarray  # eq. (52)
    sigma_norm: float
    reference: np.ndarray  # reference tip (X, Y), m
    v_eq: np.ndarray  # equilibrium state of section 5.1
    v_e: np.ndarray  # error state, eq. (41)
    mode: Mode


class TipController:
    """Sliding-mode tip controller with suspend control, for one ``FlexArmModel``.

    ``model`` provides ``L1``, ``L2``, ``n_state``, ``dt``, ``linearize``,
    ``modes[i].psi``, ``state`` and ``tip_position`` (flexarm_sim core API).
    """

    def __init__(self, model: Any, cfg: ControllerConfig, trajectory: Trajectory | None = None) -> None:
        self.model = model
        self.cfg = cfg
        self.n = int(model.n_state)
        self.N = (self.n - 4) // 4
        self.dt = float(model.dt)
        self.kin = TwoLinkKinematics(model.L1, model.L2, cfg.elbow)
        try:
            traj = trajectory if trajectory is not None else build_trajectory(cfg)
            self._trajectory = traj  # the reference of a (re)start, kept for reset()
            self.supervisor = self._supervisor()
        except ValueError as exc:
            raise ConfigError(TRAJECTORY_KEYS[cfg.trajectory_kind], str(exc)) from exc
        start = traj.points[0]
        try:
            self.design: SMCDesign = design_for_model(
                model,
                cfg.q,
                cfg.linearization,
                start_angles=self.kin.inverse(start),
                angles=cfg.linearization_angles,
            )
        except ValueError as exc:
            raise ConfigError("linearization", str(exc)) from exc
        try:
            self.law = SlidingModeLaw(self.design, cfg.F, cfg.delta, cfg.torque_limit)
        except ValueError as exc:
            raise ConfigError(str(exc).split(":")[0], str(exc)) from exc
        # Beyond the paper: in SUSPENDED the same law (46)-(53) runs on a hyperplane designed with
        # heavier beam-rate weights (suspend_q1, suspend_q5 for q1, q5 of eq. 48), which damps the
        # first (3-4 Hz) beam mode that the stop of eq. (55) excites; tracking keeps its own S.
        q_susp = list(cfg.q)
        q_susp[0], q_susp[4] = cfg.suspend_q1, cfg.suspend_q5  # q1, q5
        q_susp = tuple(q_susp)
        # Only suspend_law "smc" runs these SMC suspend laws; "lqr" (below) needs neither design.
        smc_suspend = cfg.suspend_law == "smc"
        if q_susp == tuple(cfg.q) or not smc_suspend:
            self.suspend_design, self.suspend_law = self.design, self.law
        else:
            self.suspend_design = design_for_model(
                model,
                q_susp,
                cfg.linearization,
                start_angles=self.kin.inverse(start),
                angles=cfg.linearization_angles,
            )
            self.suspend_law = SlidingModeLaw(self.suspend_design, cfg.F, cfg.delta, cfg.torque_limit)
        # Beyond the paper: recovery hyperplane for a hard hit. After a 1 N s impulse the post-impact
        # state puts ||sigma|| of the suspend hyperplane in the thousands; its law (53) then asks for
        # ~1e3 N m, the per-joint clip at torque_limit turns the coupled command and the loop diverges
        # (tip thrown 0.2-0.9 m). While ||S_susp v_e|| > suspend_recovery_sigma[0] (until it falls
        # below [1]) the same law (46)-(53) runs on a hyperplane designed with suspend_recovery_q
        # (heavy joint-rate weights q9, q11: slow joints, no centrifugal pumping of the beams), with
        # the torque vector scaled instead of clipped. sigma_on = 0 switches it off. It bounds the
        # hold error of a 1 N s hit (~27 mm instead of 0.9 m) but does not reach 5 mm (smc.yaml).
        self.recovery_on, self.recovery_off = cfg.suspend_recovery_sigma
        self.recovery_design: SMCDesign | None = None
        self.recovery_law: SlidingModeLaw | None = None
        if self.recovery_on > 0.0 and smc_suspend:
            self.recovery_design = design_for_model(
                model,
                cfg.suspend_recovery_q,
                cfg.linearization,
                start_angles=self.kin.inverse(start),
                angles=cfg.linearization_angles,
            )
            self.recovery_law = SlidingModeLaw(
                self.recovery_design, cfg.F, cfg.delta, cfg.torque_limit, saturation="scale"
            )
        # Beyond the paper (default suspend_law "lqr"): the suspended arm is held by a tool-point LQR
        # (core/hold.py) instead of law (53): 0.5 N s hit held within 3.6-4.3 mm from t_d + 0.5 s
        # (SMC suspend + recovery: 90-120 mm), 1 N s within 8.0-8.4 mm (SMC: 14-27 mm), 0.1 N s
        # within 0.65 mm (SMC: 1.8 mm). Linearised where the SMC design is (cfg.linearization), so it is
        # computed once here and a suspension costs nothing at run time.
        # linearization "zero" (arm stretched) is a singular point of the tip map (57)-(58): there
        # the hold law is linearised at the trajectory's start instead.
        self.hold_law: TipHoldLQR | None = None
        if cfg.suspend_law == "lqr" or cfg.stop_method == "budget":
            v_hold = self.design.v0
            if cfg.linearization == "zero":
                v_hold = model.state(theta=tuple(float(a) for a in self.kin.inverse(start)))
            try:
                hold_lqr = TipHoldLQR(
                    model,
                    v_hold,
                    tip_position_weight=cfg.hold_tip_position_weight,
                    tip_velocity_weight=cfg.hold_tip_velocity_weight,
                    higher_mode_rate_weight=cfg.hold_higher_mode_rate_weight,
                    state_weight=cfg.hold_state_weight,
                    torque_weight=cfg.hold_torque_weight,
                    torque_limit=cfg.torque_limit,
                    S=self.design.S,
                )
            except ValueError as exc:
                key = str(exc).split(":")[0]
                raise ConfigError(
                    key if key.startswith(("hold_", "torque_")) else "linearization", str(exc)
                ) from exc
            if cfg.suspend_law == "lqr":
                self.hold_law = hold_lqr
            self.stop_tracking_law = hold_lqr  # tracks a budgeted stop's reference (core/stop.py)
        # Beyond the paper (issue #23): every stop brakes within the deflection budget by a
        # deflection-constrained optimal stop (core/stop.py), followed with the hold LQR's gain.
        # Its programmes are built now for the relative angles the trajectory passes through.
        self.stop_planner: BudgetedStop | None = None
        if cfg.stop_method == "budget":
            settings = StopSettings(
                cfg.deflection_budget,
                cfg.stop_model_margin,
                cfg.stop_horizon,
                cfg.stop_block,
                cfg.torque_limit,
            )
            try:
                self.stop_planner = BudgetedStop(
                    model, settings, self.stop_tracking_law.K, relative_angles_of(traj, self.kin)
                )
            except ValueError as exc:
                raise ConfigError(str(exc).split(":")[0], str(exc)) from exc
        self.stops_planned = 0  # stops that got a plan
        self.stops_out_of_range = 0  # stops that found the arm out of range (the usual law instead)
        self.stops_unplanned = 0  # stops no plan could be made for (a singular arm): the usual law
        self.stops_by_law = 0  # retracts whose own quintic was predicted to keep the budget (no plan)
        self._usual: Trajectory | None = None
        self.stop_plans = 0  # plans solved (replans included)
        self._in_step = False
        self.recovering = False  # the recovery law is active (SUSPENDED only)
        self.recovery_samples = 0
        #: spectral radius of the linearised sampled loop (>= 1: the gains are too high for dt)
        self.sampled_radius = sampled_loop_radius(self.design, cfg.F, cfg.delta, self.dt)
        self.compliant_law = JointDamping(cfg.compliant_damping, cfg.torque_limit, model.idx_dtheta)
        self.stop_law = JointDamping(cfg.stop_damping, cfg.torque_limit, model.idx_dtheta)
        # the damped stop of a lost estimate (rule d) with stop_method budget: gentle, within the budget
        self.lost_law = (
            JointDamping(cfg.lost_estimate_damping, cfg.torque_limit, model.idx_dtheta)
            if cfg.stop_method == "budget"
            else self.stop_law
        )
        self._limits = SafetyLimits(
            cfg.envelope_radius,
            cfg.divergence_time,
            cfg.divergence_margin,
            cfg.saturation_time,
            cfg.nis_bound,
            cfg.nis_time,
        )
        self.commands = 0
        self.saturated_commands = 0
        self.collisions_ignored = 0
        self.resets = 0
        self._init_state()

    def _supervisor(self) -> SuspendSupervisor:
        """A new suspend mode machine on the original reference (start-up and reset)."""
        cfg = self.cfg
        # the budgeted stop brakes by its own plan: the suspend reference is eq. (55) itself
        brake = cfg.suspend_brake_time if cfg.stop_method == "torque_limit" else 0.0
        return SuspendSupervisor(
            self._trajectory, self.kin, cfg.resume_from, cfg.min_replan_time, brake_time=brake
        )

    def _init_state(self) -> None:
        """The per-run state: tracking from the trajectory's start, empty history, safety disarmed."""
        self.history = EstimateHistory(self.model)  # v_hat(k|k) and f(k) by sample index (hold point)
        self.safety = SafetyMonitor(self._limits, self.dt)
        self.compliant = False  # the compliant reaction is active (SUSPENDED only)
        self.recovering = False
        self._pending_collision: tuple[int, float | None] | None = None  # (k_d, onset time)
        self.last_k: int | None = None
        self.last_tip: np.ndarray | None = None
        self.last_message = ""
        #: the planned stop being followed (core/stop.py), and a stop to plan at the next sample:
        #: (why, target tool point or None = to rest)
        self.stop_plan: StopPlan | None = None
        self._stop: _StopJob | None = None
        self._handover: Trajectory | None = None  # the stop's reference to its target at its end
        self._last_f = np.zeros(2)  # the command of the last sample (N m)
        self._suspend_at_done = False
        self.stop_note = ""  # what the last planned stop predicts (the node logs it once)

    def warmup(self) -> bool:
        """Compile (or load from numba's cache) the model kernels now; True if the compiled path is on.

        Only the reaction steps the model (the hold point's RK4 prediction, eqs. 15-17, in
        ``EstimateHistory``), so without this the first collision paid numba's start-up in its
        own sample: 0.3-0.6 s measured in a separate smc process, the plant holding its torque.
        """
        warm = getattr(self.model, "warmup", None)
        return bool(warm()) if callable(warm) else False

    def reset(self) -> None:
        """Start the run again (driver restart): TRACKING on the original reference from t = 0.

        Everything that depends on time is cleared: the suspension and its hold point, the
        estimate history, a pending collision, the safety monitor (a latched stop too: the
        restarted driver is a new run). The designs are kept (no re-computation); the
        counters ``commands``, ``saturated_commands``, ``collisions_ignored`` keep counting
        and ``safety_stops`` keeps the stops of earlier runs.
        """
        stops = self.safety.stops
        self.supervisor = self._supervisor()
        self._init_state()
        self.safety.stops = stops
        self.resets += 1

    # -- reference -----------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        """TRACKING, SUSPENDED or STOPPED (latched by the safety monitor)."""
        return Mode.STOPPED if self.safety.stopped else self.supervisor.mode

    @property
    def stop_reason(self) -> str:
        """Why the controller stopped ("" while not stopped)."""
        return self.safety.reason

    @property
    def safety_stops(self) -> int:
        """Damped stops since start (0 or 1: the stop latches)."""
        return self.safety.stops

    @property
    def hold_position(self) -> np.ndarray | None:
        """Last suspend point (X_c, Y_c) in m (eq. 54), None if never suspended."""
        return self.supervisor.hold_position

    def _tracked(self, t: float) -> TipReference:
        """The tip reference the controller follows at t: a budgeted stop's while it runs."""
        plan = self.stop_plan
        if plan is not None and plan.active(self.sample_index(t)):
            return plan.sample(t)
        job = self._stop
        if job is not None and self.sample_index(t) < job.coast_until:
            return (self.supervisor.interrupted or self.supervisor.trajectory).sample(t)
        hand = self._handover
        if hand is not None:
            if t < hand.end_time and self.mode is not Mode.TRACKING:
                return hand.sample(t)
            self._handover = None
        return self.supervisor.reference(t)

    def reference(self, t: float) -> tuple[TipReference, JointReference, np.ndarray]:
        """Tip reference, joint reference and v_eq (section 5.1) at time t (s)."""
        ref = self._tracked(t)
        jr = self.kin.joint_reference(ref)
        v_eq = np.zeros(self.n)  # [0_{1x4N}, dtheta~1, dtheta~2, theta~1, theta~2]
        v_eq[4 * self.N : 4 * self.N + 2] = jr.dtheta
        v_eq[4 * self.N + 2 :] = jr.theta
        return ref, jr, v_eq

    # -- per sample ----------------------------------------------------------------
    def sample_index(self, t: float) -> int:
        """Integer sample index k = round(t / dt)."""
        return int(round(t / self.dt))

    def step(self, t: float, v_hat: np.ndarray, nis: float | None = None) -> ControlOutput:
        """Torque f(k) for the estimate v_hat(k|k) at sample time t_k (s); ``nis``: its NIS (optional).

        TRACKING: eq. (53). SUSPENDED: the reaction (suspend / retract: the suspend law on the
        suspend reference; compliant: joint damping), watched by the safety monitor, which
        latches STOPPED (damped stop) on its first rule. A non-finite v_hat is recorded
        nowhere; after a detection it stops the arm (rule d), before one it gets zero torque.
        """
        self._in_step = True
        try:
            return self._step(t, v_hat, nis)
        finally:
            self._in_step = False

    def _step(self, t: float, v_hat: np.ndarray, nis: float | None) -> ControlOutput:
        """``step`` (``_in_step`` set: a stop requested from here starts at this sample)."""
        v_hat = np.asarray(v_hat, dtype=float).reshape(self.n)
        k = self.sample_index(t)
        finite = bool(np.isfinite(v_hat).all())
        tip = np.asarray(self.model.tip_position(v_hat), dtype=float).reshape(2)
        if finite:
            self.history.record(k, v_hat)
            self.last_tip = tip
        self.last_k = k
        if self._pending_collision is not None and k >= self._pending_collision[0]:
            k_d, t_on = self._pending_collision
            self._pending_collision = None
            self.last_message = self._react(k_d * self.dt, t_on)
        at = self.cfg.suspend_at
        if at >= 0.0 and not self._suspend_at_done and finite and k >= int(round(at / self.dt)):
            self._suspend_at_done = True  # the set_suspend request of the scenario, at its sample
            if self.mode is Mode.TRACKING:
                self.last_message = self.set_suspend(True, t)[1]
        coasting = self._stop is not None and k < self._stop.coast_until
        if self.safety.armed and self.mode is Mode.SUSPENDED and (not coasting or not finite):
            # not while coasting after a collision: the estimate of those samples carries the
            # impact (measured: the estimated tool 0.23 m from the hold point 4 ms after a hit
            # whose true tool was 1 mm from it); a non-finite estimate stops the arm at once
            self._check(self.safety.check(t, tip, nis, finite))
        self._plan_stop(k, v_hat, finite)
        ref, _jr, v_eq = self.reference(t)
        v_e = v_hat - v_eq  # eq. (41)
        out = self._law(k, v_hat, v_e)
        if self.safety.armed and self.mode is Mode.SUSPENDED:
            if self._check(self.safety.check_saturation(t, out.saturated)):
                self._plan_stop(k, v_hat, finite)
                ref, _jr, v_eq = self.reference(t)
                v_e = v_hat - v_eq
                out = self._law(k, v_hat, v_e)  # the damped stop from this sample on
        if not finite and not self.safety.stopped:
            out = self.stop_law(v_hat)  # zero torque: nothing to feed back
        reference = ref.p
        self.history.record_torque(k, out.f)
        self._last_f = out.f
        self.commands += 1
        if out.saturated:
            self.saturated_commands += 1
        return ControlOutput(
            f=out.f,
            f_raw=out.f_raw,
            saturated=out.saturated,
            sigma=out.sigma,
            sigma_norm=out.sigma_norm,
            reference=reference,
            v_eq=v_eq,
            v_e=v_e,
            mode=self.mode,
        )

    def _request_plan(
        self, why: str, target: np.ndarray | None, coast: bool = False, coast_torque: np.ndarray | None = None
    ) -> None:
        """Start a budgeted stop (core/stop.py) to ``target`` (tool point, m; None: to rest).

        It is planned from the estimate of the next sample and the reference the arm was
        following, and planned again every ``stop_replan_period`` (receding horizon: each plan
        starts from the estimate, so the error of the filter's model does not accumulate) until
        ``stop_horizon`` has passed, then the usual law. ``coast`` (a collision): the arm first
        coasts for ``stop_coast_time`` on ``coast_torque`` (the reaction passes zero: motors off,
        open loop; the command of the last samples may already react to the impact -- the
        tracking law fed with the true state after a hit asks for the torque limit -- and the
        line's own command is below 1.3 N m): an estimate just after an impact carries the
        impact in its beam states for
        20-30 ms (measured on an N = 6 truth: 2.7 m/s of estimated tip rate 10 ms after a 0.1 N s
        hit where the beam had 0.4). A stop planned from it, or the tracking law (53) fed with it
        (±20 N m measured), bends the beams by more than the hit did (3 of 140 in-range hits past
        5 % in a campaign with the tracking law while coasting, none with the held command).
        """
        if self.stop_planner is None:
            return
        k = (self.last_k if self.last_k is not None else 0) + (0 if self._in_step else 1)
        coast_n = int(round(self.cfg.stop_coast_time / self.dt)) if coast else 0
        tgt = None if target is None else np.asarray(target, dtype=float).copy()
        horizon = int(round(self.cfg.stop_horizon / self.dt))
        if self._stop is not None and self._stop.k_start == k:
            start = self._stop.start  # the same sample's stop re-requested (a reaction's own)
        elif self.stop_plan is not None and self.stop_plan.active(k):
            start = self.stop_plan  # a stop during a stop (the safety stop): from its reference
        elif (
            self.mode is Mode.SUSPENDED
            and self.supervisor.interrupted is not None
            and not self.safety.stopped
        ):
            start = self.supervisor.interrupted  # a suspend: from the motion it interrupts
        else:
            start = self.supervisor.trajectory
        held = self._last_f if coast_torque is None else np.asarray(coast_torque, dtype=float)
        self._stop = _StopJob(
            why, tgt, k, k + coast_n, k + coast_n + horizon, k + coast_n, start, held.copy(), self._usual
        )
        self.stop_plan = None

    def _plan_stop(self, k: int, v_hat: np.ndarray, finite: bool) -> None:
        """(Re)plan the active stop from v̂(k|k) when it is due (``_request_plan``)."""
        job = self._stop
        if job is None or self.stop_planner is None:
            return
        plan = self.stop_plan
        if k >= job.k_end:
            # over: the usual law from here on. The plan's reference rests at its target within
            # the plan's weights (~1-2 mm); a short quintic closes the rest instead of a step.
            target = job.target if job.target is not None else (plan.end_point if plan is not None else None)
            if plan is not None and target is not None:
                gap = float(np.linalg.norm(plan.sample(k * self.dt).p - target))
                if gap > 1e-6:
                    self._handover = WaypointTrajectory(
                        [plan.sample(k * self.dt).p, target], [HANDOVER_TIME], k * self.dt
                    )
            self._stop = self.stop_plan = None
            return
        if not finite or k < job.coast_until or k < job.next_plan or k >= job.k_end:
            return
        t = k * self.dt
        first = plan is None
        ref = job.start.sample(t) if first else plan.sample(t)
        if first and job.usual is not None and self._usual_keeps_budget(k, v_hat, job):
            return
        try:
            plan = self.stop_planner.plan(k, v_hat, ref, job.target, end=job.k_end)
        except ValueError as exc:  # StopUnavailable (a singular arm), or the QP found no solution
            # No plan to follow: the usual law stops the arm from here (as stop_method torque_limit);
            # counted, and said once, never a crash of the control step.
            self._stop = self.stop_plan = None
            self.stops_unplanned += 1
            self.stop_note = (
                f"{job.why}: no budgeted stop at t = {t:.3f} s ({exc}); the usual law stops the arm"
            )
            return
        self.stop_plan = plan
        period = int(round(self.cfg.stop_replan_period / self.dt))
        job.next_plan = k + period if period > 0 else job.k_end
        job.plans += 1
        self.stops_planned += int(first)
        self.stop_plans += 1
        if not first:
            return
        peak = float(plan.predicted_peak.max())
        if peak > self.cfg.deflection_budget:
            # Out of the model's range already (a hit the model cannot carry): no stop keeps the
            # budget, and past ~5 % eqs. (1)-(2) are no longer the physics the plan relies on. The
            # stop is the usual law at once (the paper's suspend, the damped stop), as with
            # stop_method torque_limit; campaigns count such runs as hits out of range.
            self._stop = self.stop_plan = None
            self.stops_out_of_range += 1
            self.stop_note = (
                f"{job.why}: the arm is out of the model's range at t = {t:.3f} s (no stop keeps "
                f"{100 * self.cfg.deflection_budget:.0f} % deflection: the plan's peak is "
                f"{100 * peak:.1f} %); the usual law stops it (as stop_method torque_limit)"
            )
            return
        b = 100.0 * self.stop_planner.settings.plan_budget
        over = "" if plan.slack[0] <= 1e-6 else f", past the plan's budget by {100 * plan.slack[0]:.0f} %"
        target = job.target
        self.stop_note = (
            f"{job.why}: stop within {b:.1f} % deflection planned at t = {t:.3f} s "
            f"({'to ' + _fmt_point(target) if target is not None else 'to rest'}): predicted peak "
            f"{100 * plan.predicted_peak[0]:.2f} / {100 * plan.predicted_peak[1]:.2f} %, tool travel "
            f"{1e3 * plan.predicted_travel:.1f} mm{over} (QP {plan.solve_ms:.2f} ms)"
        )

    def _usual_keeps_budget(self, k: int, v_hat: np.ndarray, job: _StopJob) -> bool:
        """Take the retract's own reference (stop_method torque_limit's) where it keeps the budget.

        A retract exists to release a contact. Its plan starts on the interrupted motion and must
        first brake the reference (~10 mm further into the post from 0.33 m/s at the plan's
        acceleration bound) before it can back off; a beam that rebounds off the post then
        touches it again (obstacle_link2: three re-contacts, the last 120 ms after the detection).
        The retract's own quintic starts at the hold point (eq. 55) and pulls back at once; where
        the arm is blocked by the post that costs little deflection. So the first plan's sample
        predicts the quintic on the plans' linear closed loop (``BudgetedStop.predict``) and takes
        it if its peak is within ``deflection_budget`` and its torque within the limit (the
        prediction is linear: a saturating law is not what it predicts). A plan rides its bound,
        so it keeps ``stop_model_margin``; a law's peak does not, so the check takes the whole
        budget. Measured (obstacle_link2, retract): released in 16 ms on the filter's model and
        20 ms on an N = 6 truth, peaks 3.7 / 1.8 % and 3.4 / 2.8 %; a retract after an impulse at
        line speed predicts > 20 % and is planned.
        """
        assert self.stop_planner is not None and job.usual is not None
        peak, torque = self.stop_planner.predict(k, v_hat, job.usual)
        b = self.cfg.deflection_budget
        if float(peak.max()) > b or torque > 1.0:
            return False
        self.supervisor.trajectory = job.usual
        self._stop = self.stop_plan = None
        self.stops_by_law += 1
        self.stop_note = (
            f"{job.why}: the retract's own reference keeps the budget at t = {k * self.dt:.3f} s "
            f"(predicted peak {100 * peak[0]:.2f} / {100 * peak[1]:.2f} % <= {100 * b:.1f} %, torque "
            f"{100 * torque:.0f} % of the limit): no plan needed"
        )
        return True

    def _law(self, k: int, v_hat: np.ndarray, v_e: np.ndarray) -> LawOutput:
        """The law of the current mode for one sample."""
        job, plan = self._stop, self.stop_plan
        if job is not None and k < job.coast_until and not self.safety.stopped:
            f = job.coast_torque.copy()  # coasting: the torque the arm had (zero-order hold, open loop)
            return LawOutput(f=f, f_raw=f.copy(), sigma=np.zeros(2), sigma_norm=0.0, saturated=False)
        if plan is not None:
            if plan.active(k):
                return self.stop_tracking_law(v_e)  # the hold LQR on the stop's reference
            self.stop_plan = None  # over: the usual law from here on
        if self.safety.stopped:
            lost = self.safety.rule == "inconsistent estimate"
            return self.lost_law(v_hat) if lost else self.stop_law(v_hat)
        if self.mode is Mode.TRACKING:
            self.recovering = False
            return self.law(v_e)
        if self.compliant:
            return self.compliant_law(v_hat)
        if self.hold_law is not None:
            return self.hold_law(v_e)
        out = self.suspend_law(v_e)
        if self.recovery_law is not None:
            if out.sigma_norm > self.recovery_on:
                self.recovering = True
            elif out.sigma_norm < self.recovery_off:
                self.recovering = False
            if self.recovering:
                out = self.recovery_law(v_e)
                self.recovery_samples += 1
        return out

    def _check(self, reason: str | None) -> bool:
        """Latch the damped stop if a safety rule fired.

        With the budgeted stop the arm is first brought to rest within the deflection budget
        (a plan to rest, core/stop.py), then damped; when the estimate is lost (rule d) no
        plan can be trusted and the damped stop acts alone (its gains keep the budget).
        """
        if reason is None:
            return False
        damped = f"damped stop (stop_damping {list(self.cfg.stop_damping)} N m s/rad)"
        if self.stop_planner is not None and self.safety.rule != "inconsistent estimate":
            self._request_plan("safety stop", None)
            damped = f"stop to rest within the deflection budget, then {damped}"
        else:
            self.stop_plan = self._stop = None
            if self.lost_law is not self.stop_law and self.safety.rule == "inconsistent estimate":
                damped = (
                    f"damped stop (lost_estimate_damping {list(self.cfg.lost_estimate_damping)} N m s/rad)"
                )
        self.last_message = f"STOPPED: {reason}; {damped}"
        return True

    # -- events and requests -------------------------------------------------------
    def _suspend(
        self, t: float, hold: np.ndarray, reason: str, reference: Trajectory | None = None
    ) -> tuple[bool, str]:
        ok, msg = self.supervisor.suspend(t, hold, reason=reason, reference=reference)
        if ok:
            self.safety.arm(t, self.supervisor.hold_position)
            # the budgeted stop to where the suspend reference rests (hold point or retract point)
            self._request_plan(reason, self.supervisor.trajectory.points[-1])
        return ok, msg

    def _react(self, t_d: float, t_onset: float | None) -> str:
        """Suspend for a collision detected at t_d (s), onset t_onset (s or None); start the reaction."""
        hp = self.history.hold_point(self.sample_index(t_d), t_onset)
        if hp is None:
            self.collisions_ignored += 1
            return "collision: no state estimate yet, nothing to hold"
        reaction, reference, note = self.cfg.reaction, None, ""
        if reaction == "retract":
            path = self.supervisor.trajectory
            reference, note = retract_reference(
                path,
                hp.t_point,
                hp.point,
                t_d,
                self.cfg.retract_distance,
                self.cfg.retract_time,
                self.kin,
                self.cfg.min_replan_time,
            )
            if reference is not None and self.stop_planner is not None:
                # the budgeted stop moves the tool there; the reference rests at the point (eq. 55)
                self._usual = reference
                reference = FixedPoint(reference.points[-1], self.cfg.min_replan_time)
                note = note.split(" by t = ")[0] + " (the budgeted stop's plan sets the timing)"
        ok, msg = self._suspend(t_d, hp.point, "collision", reference)
        if not ok:
            self._usual = None
            self.collisions_ignored += 1
            return msg
        self.compliant = reaction == "compliant"
        # a contact (the estimator's onset well before the detection: a force that grew from zero)
        # is stopped at once: coasting presses the arm on into the post (design.md)
        lead = None if t_onset is None else t_d - float(t_onset)
        contact = (
            self.cfg.contact_onset_time > 0.0 and lead is not None and lead >= self.cfg.contact_onset_time
        )
        if contact:
            note = (
                note + "; " if note else ""
            ) + f"a contact (onset {1e3 * lead:.0f} ms before): no coasting"
        if self._stop is not None:
            # coast first (the estimate settles); compliant: to rest within the budget, then yield
            target = None if self.compliant else self._stop.target
            self._request_plan("collision", target, coast=not contact, coast_torque=np.zeros(2))
        self._usual = None
        return f"{msg}; {hp.describe()}; reaction {reaction}" + (f": {note}" if note else "")

    def notify_collision(self, t_detect: float, t_onset: float | None = None) -> tuple[bool, str]:
        """A collision was detected at sample time ``t_detect`` (s), impact onset ``t_onset`` (s, optional).

        The hold point (eq. 54) is the tip of the last estimate before the onset, predicted to
        it (core/hold_point.py; ``t_onset`` is CollisionEvent.estimated_time, None or
        ``t_detect`` when unknown). If the estimate of the detection sample has been processed,
        the reaction acts from the next sample; if not, it is armed and acts when that estimate
        arrives (before its torque is computed). Ignored (False) when suspend-on-collision is
        off, while suspended and while stopped.
        """
        if not self.cfg.suspend_on_collision:
            self.collisions_ignored += 1
            return False, "collision ignored (suspend.on_collision is false)"
        if self.mode is Mode.STOPPED:
            self.collisions_ignored += 1
            return False, f"collision while stopped: {self.stop_reason}"
        if self.mode is Mode.SUSPENDED:
            self.collisions_ignored += 1
            return False, f"collision while suspended: still holding {self.hold_position}"
        k_d = self.sample_index(t_detect)
        if self.last_k is None or k_d > self.last_k:
            self._pending_collision = (k_d, t_onset)
            return True, f"collision at t = {t_detect:.3f} s armed: suspends when its estimate arrives"
        msg = self._react(t_detect, t_onset)
        self.last_message = msg
        return self.mode is Mode.SUSPENDED, msg

    def set_suspend(self, suspend: bool, t: float | None = None) -> tuple[bool, str]:
        """Suspend (hold the last estimated tip) or resume tracking; (False, why) when it does not apply."""
        t_now = t if t is not None else (self.last_k * self.dt if self.last_k is not None else 0.0)
        if self.mode is Mode.STOPPED:
            return False, f"stopped (latched, restart the controller): {self.stop_reason}"
        if suspend:
            if self.mode is Mode.SUSPENDED:
                return self.supervisor.suspend(t_now, self.hold_position)  # answers "already suspended"
            if self.last_tip is None:
                return False, "no state estimate yet: nothing to hold"
            self._pending_collision = None
            return self._suspend(t_now, self.last_tip, "request")
        job, hand = self._stop, self._handover
        if job is not None:
            return False, f"still stopping: the planned stop runs until t = {job.k_end * self.dt:.3f} s"
        if hand is not None and t_now < hand.end_time:
            return False, f"still stopping: the stop settles on its target until t = {hand.end_time:.3f} s"
        ok, msg = self.supervisor.resume(t_now, self.last_tip, from_tip=self.compliant)
        if ok:
            self.safety.disarm()
            self.compliant = False
        return ok, msg

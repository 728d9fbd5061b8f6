# Parameters of the sliding-mode controller node `smc` (flexarm_controller),
# section 5 of Sawada, Kondo, Watanabe; defaults = the paper's section 6.1.
# ROS 2 parameter-file format: usable with --ros-args --params-file.
/**:
  ros__parameters:
    # Weights of the cost functional (48): Q = diag{Theta1, Theta3, Theta2, Theta4, q9, q11, q10, q12}
    # Theta1 = q1 I + q3 Psi1 (du1), Theta2 = q2 I + q4 Psi1 (u1),
    # Theta3 = q5 I + q7 Psi2 (du2), Theta4 = q6 I + q8 Psi2 (u2); q9/q11 joint-rate errors, q10/q12 angle errors.
    # Paper (section 6.1): q1..q12 = 50, 1000, 500, 10, 500, 1000, 500, 10, 10, 5000, 10, 5000, F = 1, delta = 0.5.
    # Those values do not track here (37 mm RMS without noise; the sampled loop is unstable, spectral radius 11.6):
    # with the modes normalised to (1/l) int phi^2 = 1, Psi_i = l diag(beta^4) reaches 4e4 1/m^3, so the
    # curvature terms dominate Q and the sliding surface (joint errors decay at 2.8 1/s on it), and F/delta = 2
    # puts the reaching dynamics sigma' = -(F/delta) S B_e sigma at 5e3..1.2e4 1/s, beyond 1/dt. Defaults below
    # (issue #5 report): curvature weights q3, q4, q7, q8 x 1e-3, angle weights q10, q12 x 100, F/delta = 1
    # (reaching rates 195 and 378 1/s), F = delta = 100 (see F). Set the paper's values back to reproduce
    # the failure.
    q1: 50.0
    q2: 1000.0
    q3: 0.5
    q4: 0.01
    q5: 500.0
    q6: 1000.0
    q7: 0.5
    q8: 0.01
    q9: 10.0
    q10: 500000.0
    q11: 10.0
    q12: 500000.0
    # F: nonlinear gain of eq. (53), N m; its sign must match S B_e (eq. 51): S B_e > 0 -> F > 0 (paper: 1).
    # F / delta sets the small-signal gain; F caps the switching term. A_e has no angle columns (no
    # stiffness on theta), so (S B_e)^-1 S A_e v_e carries no angle feedback and the switching term is the
    # only restoring torque: with F = 1 N m a large error (the stop after a collision) is pulled back by at
    # most 1 N m and the arm drifts for seconds. F = delta = 100 keeps F / delta = 1 and that cap out of reach.
    F: 100.0
    delta: 100.0           # boundary-layer constant delta > 0 of eq. (53), units of sigma (paper: 0.5)
    # |tau1|, |tau2| limits in N m; commands are clipped per joint and counted. The paper gives none.
    # Tracking needs < 1.3 N m; the limit only binds after a collision: without one, the 1 N s default
    # impulse drives this high-gain design to ~1e7 N m and the plant's RK4 diverges; with 5 N m the
    # stop after a 0.1 N s impulse stays saturated and the arm wanders off (issue #5 report).
    torque_limit: [20.0, 20.0]
    modes: 2               # N, modes per link of the model the design uses (must match the estimator)
    dt: 1.0e-3             # Delta t, s: the model's sample period (eq. 15); the same as plant and ukf (flexarm launch passes the scenario's)
    arm_params_file: ""    # arm parameter YAML for flexarm_sim.load_params ("" = flexarm_sim's default)
    # Linearisation point of A_e, B_e (eq. 44): "zero" (paper's literal A(0): arm stretched),
    # "start" (reference configuration at the trajectory's start), "angles" (linearization_angles, rad)
    linearization: "start"
    linearization_angles: [0.0, 0.0]
    elbow: 1               # IK branch of eqs. (37)-(38): +1 as printed (theta(0.5, 0) = (0.594, -0.719) rad), -1 mirrored
    initial_theta1: 0.60   # rad, expected initial arm angles (section 6.1): only checked against the
    initial_theta2: -0.72  # trajectory's start (a warning if the rigid tip is more than 5 mm from it)
    trajectory_kind: "line"    # "line" (eq. 56), "point" (fixed reference), "waypoints"
    trajectory_D: 0.5      # m, line X + Y = D from (D, 0) to (0, D) (eq. 56)
    move_time: 2.0         # s, duration of the line (quintic minimum-jerk time law)
    start_time: 0.0        # s, sample time at which the motion starts (reference held before)
    trajectory_point: [0.5, 0.0]   # m, reference of kind "point"
    trajectory_waypoints: [0.5, 0.0, 0.3, 0.3, 0.0, 0.5]   # m, flat X0, Y0, X1, Y1, ... of kind "waypoints"
    segment_times: [1.0, 1.0]      # s, one per waypoint segment
    suspend_on_collision: true     # suspend on a collision event (section 5.3)
    resume_from: "reference"       # "reference": re-plan from the held point (continuous); "tip": from the estimated tip
    # Suspend reference (section 5.3): 0 = eq. (55) literally, frozen at (X_c, Y_c) at once (a step of the
    # reference velocity); > 0 = brake from the path's reference state to rest at (X_c, Y_c) in this
    # many s (quintic, continuous v_eq), then eq. (55). Beyond the paper; see BrakeToPoint.
    suspend_brake_time: 0.0
    # suspend_law "smc" only: hyperplane used while SUSPENDED (beyond the paper): q1, q5 of eq. (48) (beam-rate weights of
    # links 1 and 2) for a design that damps the first beam mode the stop excites. = q1, q5: one design.
    suspend_q1: 100000.0
    suspend_q5: 500.0
    # suspend_law "smc" only: recovery hyperplane for a hard hit (beyond the paper; TipController): while
    # ||sigma|| of the suspend hyperplane exceeds suspend_recovery_sigma[0] (until it drops below [1])
    # law (53) runs on a hyperplane from these q1..q12 (heavy joint-rate weights q9, q11 = 1e5,
    # angle weights q10, q12 = 5e6, q1 = q5 = 1e4), torque vector scaled, not clipped, at
    # torque_limit. Without it a 1 N s hit on link 1 (paper_collision) saturates the clipped suspend
    # law and the tip is thrown 0.2-0.9 m; with it (true state / UKF + NIS, offline) the tip stays
    # within ~27 mm (+1 N s) / ~14 mm (-1 N s) of (X_c, Y_c) from t_d + 0.5 s and is ~4 mm off at
    # 3 s (suspend_law smc only; the default hold LQR: ~8 mm). The error left is beam-1 vibration (first mode, ~85 mm of tip
    # deflection free), damped by a torque that stays saturated; a higher torque_limit does not
    # help (50 N m: ~100 mm, 100 N m: ~130 mm; the faster joint motion excites the beams more).
    # A 0.1 N s hit never reaches sigma_on (unchanged, 2.9 mm).
    # sigma_on = 0 switches the recovery off.
    suspend_recovery_q: [1.0e+4, 1000.0, 0.5, 0.01, 1.0e+4, 1000.0, 0.5, 0.01, 1.0e+5, 5.0e+6, 1.0e+5, 5.0e+6]
    suspend_recovery_sigma: [500.0, 100.0]
    # Law that holds (X_c, Y_c) while SUSPENDED (beyond the paper): "lqr" = tool-point LQR of
    # flexarm_controller/core/hold.py (python-control dlqr on the model's RK4 step, linearised at
    # `linearization`), "smc" = the paper's law (53) on the suspend hyperplane (suspend_q1, suspend_q5)
    # with the recovery hyperplane above. Measured offline, UKF in the loop, max tip distance from
    # (X_c, Y_c) from t_d + 0.5 s, link 1 at 0.15 m: 0.1 N s 0.65 mm (smc 1.8), 0.5 N s 3.6-4.3 mm
    # (smc 90-120), 1.0 N s 8.0-8.4 mm (smc 14-27). What is left at 1 N s is the second beam mode
    # (42.4 Hz, ~6 mm tip amplitude after the hit): 2 x 20 N m can take at most 3.1 mm/s off it
    # (hold.second_mode_decay_bound), so no law holds a 1 N s hit within 5 mm by t_d + 0.5 s.
    suspend_law: "lqr"
    # Cost of the hold LQR: sum q_p |tip error|^2 + q_v |tip velocity|^2 + q_h |du_ij, j >= 2|^2
    # + q_s |v_e|^2 + r |f|^2 (SI units: 1/m^2, s^2/m^2, s^2/m^2, 1, 1/(N m)^2).
    hold_tip_position_weight: 1.0e+6
    hold_tip_velocity_weight: 1000.0
    hold_higher_mode_rate_weight: 100.0
    hold_state_weight: 1.0e-3
    hold_torque_weight: 10.0
    min_replan_time: 0.5   # s, shortest duration of a re-planned segment after resume
    watchdog_timeout: 0.02 # s of wall time without a valid estimate before the safe state (zero torque)
    collision_sync_timeout: 0.005  # s of wall time an estimate whose detector just fired waits for its collision event
    # --- collision reaction (beyond the paper; core/reaction.py) ---
    # What a collision event does (suspend_on_collision: false still ignores it; a set_suspend request
    # always holds the last tip): "suspend" = eq. (55), hold the hold point with suspend_law;
    # "retract" = back the tool off along the interrupted path by retract_distance (from the path point
    # nearest the hold point; along the line for eq. 56), quintic move in retract_time, then hold there
    # with suspend_law (a reflex that releases a sustained contact, Haddadin et al. 2017);
    # "compliant" = joint damping only, tau1 = -d1 dtheta1, tau2 = -d2 (dtheta2 - dtheta1) (eqs. 3-4:
    # motor 2 damps the relative rate, so the power is <= 0), vector scaled at torque_limit.
    # suspend_brake_time applies to suspend only. Hold point (all reactions, core/hold_point.py): the tip
    # of the last estimate before the impact's onset (CollisionEvent estimated_time), predicted to the
    # onset by one RK4 step, not the firing sample's estimate (measured, UKF in the loop: 0.1-0.2 mm
    # from the true tip at the impact instead of 10.8 mm on paper_collision and 49 mm for 0.5 N s on link 2).
    reaction: "suspend"
    # 30 mm: well clear of a contact's penetration and of the hold error (< 5 mm), small enough to stay
    # inside the envelope. 0.2 s: measured on the obstacle scenarios (plant contact, UKF in the loop),
    # the contact force is 0 from 33-72 ms after the detection on (< 100 ms) with 0.1 s and with 0.2 s
    # alike, but reversing in 0.1 s whips beam 1 to 16-30 % of l1 (0.2 s: 10-14 %, link 2 3.7 % vs 9 %);
    # peak reference acceleration 5.77 d / T^2 = 4.3 m/s^2.
    retract_distance: 0.03     # m of path behind the hold point (< envelope_radius)
    retract_time: 0.2          # s, duration of the quintic retract move (< divergence_time)
    # (d1, d2) N m s/rad of the compliant reaction (>= 0). The arm may be moving at 0.66 m/s when hit:
    # with (2, 0.5) it coasts 75-105 mm and stops inside the envelope (measured; (1, 0.2): 130-170 mm,
    # the divergence rule stops it); time constants J/d ~ 45 ms (joint 1), 80 ms (joint 2).
    compliant_damping: [2.0, 0.5]
    # --- safety envelope after a suspension (any reaction or a request; core/safety.py) ---
    # The first rule that fires switches to the latched damped stop (mode STOPPED: joint damping with
    # stop_damping, a resume or suspend request is refused; the node logs the reason once at error
    # level). .inf switches a rule off. Measured on the held cases (hold LQR, UKF in the loop): the
    # impact's transient peaks 90-140 ms after the hit at <= 102 mm (0.5 N s on link 1), the command
    # saturates for <= 26 ms at a time, NIS stays above 36 for <= 36 ms.
    envelope_radius: 0.15      # m: (a) estimated tool point this far from the hold point
    divergence_time: 0.3       # s: (b) window of the impact's own transient after the suspension ...
    divergence_margin: 0.01    # m: ... fires when a later excursion exceeds that window's maximum by this
    saturation_time: 0.1       # s: (c) torque at the limit on every sample for longer than this
    # (d) is for an estimator that has lost the arm, not for the collision itself: while a contact
    # lasts the NIS of the collision-free filter is expected above the detection threshold (36.1), so
    # the bound is far above it (measured: a filter that lost track runs to 1e4-1e5 within 50 ms).
    nis_bound: 1.0e+4          # -: (d) NIS of the estimate above this ...
    nis_time: 0.1              # s: ... on every sample for longer than this (or the estimate not finite)
    # (d1, d2) N m s/rad of the damped stop (> 0), vector scaled at torque_limit: time constants
    # J/d ~ 20 ms (joint 1, ~0.1 kg m^2 about O1) and ~40 ms (joint 2, ~0.04 kg m^2 about O2); measured on
    # the link-2 0.5 N s hit: the tool ends 0.22 m from the hit inside the reach (2, 0.4): 0.26 m).
    # With stop_method budget the damped stop follows a planned stop to rest (within the budget) and holds
    # the resting arm; it acts alone only on an arm already out of range (a hit the model cannot carry).
    stop_damping: [5.0, 1.0]
    # stop_method budget: the damped stop of a lost estimate (safety rule d), the one stop no plan can be
    # trusted for. Measured from full line speed (t = 1.0 s, N = 6 truth, E +-6 %, tip masses +-10 %):
    # (5, 1) bends beam 1 by 8.9 % (the tool coasts 48 mm), (2, 0.5) 6.9 % (77 mm), (1, 0.25) 5.2 % (156 mm),
    # (0.5, 0.12) 3.4 % (325 mm): (0.7, 0.18) keeps 5 % at the price of ~0.25 m of coasting.
    lost_estimate_damping: [0.7, 0.18]
    # --- stops within a deflection budget (beyond the paper; core/stop.py, issue #23) ---
    # "budget": the suspend (collision or request), the retract, the compliant reaction and the safety
    # stop brake by a deflection-constrained optimal stop: a tool reference for the hold LQR, planned by one
    # QP on the closed loop linearised at the arm's configuration (the reference's acceleration in blocks
    # over stop_horizon, tool error to the target as objective, |u_i(l_i)| <= (1 - stop_model_margin) x
    # deflection_budget x l_i and the torque limit as constraints), then the usual law. "torque_limit": the law at once (the hold LQR or the damped stop brake at the
    # torque limit; before issue #23): a suspend from full line speed bends beam 1 by 12-16 %.
    stop_method: "budget"
    # max |u_i| / l_i of both beams (the small-deflection range of eqs. 1-2 is ~5 %, design.md)
    deflection_budget: 0.05
    # the plan uses (1 - margin) of the budget; the rest is for the modes the filter's model lacks and its
    # parameter error (measured: a 4 % plan is 4.0-4.1 % on the filter's own model, up to 4.8 % on an N = 6
    # truth with E +-6 % and tip masses +-10 %)
    stop_model_margin: 0.25
    stop_horizon: 0.6          # s: the plan's length (from full line speed the tool is back within 2 mm by ~0.3 s)
    stop_block: 0.02           # s: the reference's acceleration is constant over blocks this long (30 blocks: 60 QP variables)
    # After a collision the estimate's beam states carry the impact for 20-30 ms (measured on an N = 6
    # truth: 2.7 m/s of estimated tip rate 10 ms after a 0.1 N s hit on link 1 where the beam had 0.4): the
    # arm coasts this long (s) with zero torque (motors off, open loop) before its stop is planned from the
    # settled estimate. A plan from the unsettled estimate, or the tracking law fed with it (+-20 N m),
    # bent the beams past 5 % after hits that alone stay at 3-4 % (measured; 10 and 20 ms: too short); the
    # command held instead of zero can already be the law's answer to the hit (up to the torque limit).
    # A sustained contact is different (the arm coasts on into the post): the obstacle scenarios set 0.
    stop_coast_time: 0.03
    # a collision whose estimated onset (CollisionEvent.estimated_time) lies this long (s) or more before
    # its detection is a contact, a force that grew from zero (flexarm_estimator core/onset.py): no
    # coasting, its stop is planned at once; 0: every collision coasts
    contact_onset_time: 0.0
    # receding horizon: the stop is planned again from the estimate this often (s) until stop_horizon has
    # passed (each plan starts from the estimate, so the filter model's error does not accumulate); 0: once
    stop_replan_period: 0.02
    # A commanded suspend at this time after the first sample (s; < 0: never): the set_suspend service's
    # request at that sample, deterministic in lockstep (scenario key suspend_at).
    suspend_at: -1.0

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

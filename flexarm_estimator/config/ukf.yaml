# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
#
# Default parameters of the `ukf` node (UKF of Sawada et al. section 3, detectors of
# section 4). The node reads its defaults from this file and declares every key;
# override them with a parameter file or -p key:=value. SI units. The namespace
# (default /flexarm) is set by ROS remapping: --ros-args -r __ns:=/other.
/**/ukf:
  ros__parameters:
    # --- model (flexarm_sim) ---
    modes: 2                      # N, assumed modes per link (eq. 8); state size 4N + 4 (eq. 11)
    dt: 1.0e-3                    # Delta t, s: sample period of the RK4 discretisation (eq. 15)
    arm_params_file: ""           # physical parameters; "" = flexarm_sim's config/arm_params.yaml

    # --- UKF (eqs. 18-33) ---
    kappa: 0                      # integer kappa of eq. (19); 0: W0 = 0, all weights >= 0 (3 - n = -9 gives W0 = -3)
    update_points: redraw         # eqs. (27)-(30) on sigma points redrawn from (v(k+1|k), P(k+1|k)) as filterpy does,
                                  # or "propagated" (X_i(k+1|k), the paper read literally: GWG^T left out of P_yy)
    process_noise_intensity: 1.0e-5   # W, state-unit^2/s: Q_d = W dt I_{4N+4} added in eq. (26) (G = I, design.md)
    # where W enters Q_d: all (every state, G = I: the paper's W, needed by its r(k) > 1e-7 of eq. 36) |
    # rates (u_dot, theta_dot only: gamma of eq. 12 are forces; the plant's default noise). With rates the
    # filter is consistent (NIS mean ~4, so the chi-square NIS threshold means what it says), a contact
    # force shows in the NIS within 2-4 samples (with all: ~15-25), and a closed loop on the estimate stays
    # stable on a plant with N = 6 modes and perturbed E, tip masses (with all it diverges) (design.md)
    process_noise_states: all
    observation_noise: 1.0e-8     # V = v I_4 of eq. (29), output-unit^2 per sample (E = I)
    # rad^2 added to V on the two strain channels: the strain of the modes the filter leaves out
    # (beyond the paper; 0 = a plant with exactly N modes). `flexarm campaign --calibrate` measures it
    # from collision-free runs of a richer plant (covariance matching) and writes it with the thresholds
    strain_model_error: 0.0
    # rad^2, the same from the first collision event on (until ukf/reset): an impact rings the left-out
    # modes, whose structural damping is tiny (ring-down ~9 s), so from then on they dominate the strain
    # innovations. Measured, plant N = 6, E +-5 %, tip masses +-10 %, 20 random hits (suspend): 0 -> 10..13
    # of 20 holds end in a safety stop (hold p50 2-15 mm); 3e-7 -> 8; 1e-6 -> 2 (p50 1.0 mm); 3e-6 -> 1
    strain_model_error_after_event: 0.0
    initial_theta1: 0.60          # rad: initial estimate, arm at rest (section 6.1)
    initial_theta2: -0.72         # rad
    initial_state: []             # full v0 in the order of eq. (11) (4N + 4 values); [] = at rest at the thetas above
    initial_covariance:           # P0 = diag(...) per state group of eq. (11)
      modal_velocity: 1.0e-6      # (m/s)^2
      modal_displacement: 1.0e-8  # m^2
      joint_rate: 1.0e-6          # (rad/s)^2
      joint_angle: 1.0e-6         # rad^2

    # --- collision detection (section 4) ---
    detector: paper               # which detector raises collision events: paper (r > epsilon, eq. 36), nis or momentum
    paper_threshold: 1.0e-7       # epsilon of eq. (36), output-unit^2 (section 6.2)
    nis_false_alarm_probability: 2.777777777777778e-07   # per sample; 1/3.6e6 = one per hour at 1 kHz -> 36.09
    nis_threshold: 0.0            # > 0 overrides the chi-square(4) quantile of the probability above
    strain_nis_threshold: 0.0     # the strain channels' NIS (2 dof); 0: the chi-square(2) quantile (30.2 at one per hour)
    # the generalized-momentum observer of the rigid arm (joints only: potentiometers and torques;
    # momentum.py, design.md "momentum observer"): the industrial baseline beside the UKF's detectors
    momentum_observer: false      # run it beside the UKF (always on when detector is momentum)
    momentum_threshold: 10.0      # on max_i |r_i| / momentum_scale_i
    momentum_gain: 300.0          # 1/s: K_O, the residual's bandwidth
    momentum_velocity_bandwidth: 50.0   # Hz: the filter that differentiates the potentiometers (and filters the torques)
    momentum_scale: [0.1, 0.02]   # N m: sigma_i per joint (theta1, theta2) of the statistic
    momentum_link2_ratio: 0.1     # isolation by its theory: link 2 when |iota2| > this x |iota1|
    rearm_time: 0.2               # s: a latched detector re-arms after its statistic stayed below threshold this long
    event_covariance:             # added to P(k|k) when a collision event fires (beyond the paper; 0 = off):
      modal_velocity: 1.0e-2      # (m/s)^2   lets the filter re-estimate the rates after the impact's jump
      joint_rate: 1.0             # (rad/s)^2 within a few samples instead of hundreds of ms
    # true: keep adding event_covariance every sample while the detector's statistic stays above its
    # threshold after an event (a sustained contact is a persisting unmodelled input: the filter then
    # follows the measurements, not its biased prediction, until the contact is released; beyond the paper)
    reopen_while_detected: false
    # the re-opening ends after this long without a sample above the threshold, and starts again while the
    # collision lasts when the statistic passes reopen_factor x the threshold (a contact that keeps pushing).
    # Measured, plant N = 6 with perturbed E and tip masses: re-opening until the detector re-arms keeps
    # the rate estimates noisy for the whole hold, and the hold drifts off (core/estimator.py)
    reopen_quiet_time: 0.02       # s
    reopen_factor: 100.0          # -, >= 1
    # the event's onset (CollisionEvent.estimated_time, where the hold point of eq. 54 is read): the
    # earlier of the isolator's and a hinge fit (a level, then a ramp) of the whitened strain innovations
    # before the event. A contact's force grows from zero and is detected 5-120 ms after the first touch
    # (core/onset.py; 0 = off)
    onset_search: 0.06            # s: the first search; where the ramp began before it, up to onset_lookback
    onset_lookback: 0.2           # s
    # an event whose onset lies this long (s) or more before it is a contact: its P is re-opened while it
    # lasts, as reopen_while_detected does for every event (0: off)
    contact_onset_time: 0.0       # s
    isolation: true               # GLR fit of link, position, impulse on each event (beyond the paper; ~ms per event)
    # s: an output-error fit over this window after the event refines link, position and impulse
    # (published on collision_isolation; 0 = off). Weighted with V above (core/isolation.py)
    isolation_window: 0.03

    # --- robustness ---
    max_gap: 100                  # most missing sample intervals predicted across; a longer gap re-initialises
    log_throttle_period: 1.0      # s: at most one log line per kind of bad input per period

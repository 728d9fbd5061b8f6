# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
#
# Parameters of the `plant` node (flexarm_sim/plant_node.py), with their defaults.
#   ros2 run flexarm_sim plant --ros-args --params-file plant.yaml
# A test keeps this file equal to plant_node.DEFAULTS. Arm parameters
# (flexarm_sim/config/arm_params.yaml) are overridden one by one as arm.<key>,
# e.g. `-p arm.tip_mass1:=0.25`; dt and modes below set the arm's dt and n_modes.
/**/plant:
  ros__parameters:
    mode: lockstep            # lockstep (deterministic, waits for each command) | realtime (1/dt wall clock)
    dt: 0.001                 # Delta t, s: sample period (section 6)
    modes: 2                  # N: assumed modes per link (eq. 8; section 6)
    duration: 3.0             # s of simulated time; samples k = 0..K, K = round(duration / dt); then exit 0
    initial_theta1: 0.60      # theta1(0), rad (section 6.1)
    initial_theta2: -0.72     # theta2(0), rad (section 6.1)
    seed: 0                   # seed of the process and observation noise
    process_noise: true       # w(k) ~ N(0, W dt) per sample (design.md)
    process_noise_states: rates   # where w enters: rates (u_dot, theta_dot: gamma of eq. 12 are forces)
                              # | all (every state: the UKF's own Q_d of eq. 26, for consistency tests)
    observation_noise: true   # eta(k) ~ N(0, V) on y (eq. 13)
    params_file: ""           # arm parameter YAML; "" = the package's config/arm_params.yaml
    # scenario collision, eq. (5): impulse s_i0 delta(t - t_c) at x_ci on link i (0 = none)
    collision_link: 0         # i: 0 (none), 1 or 2
    collision_position: 0.15  # x_ci, m from the link's hub, in (0, L_i]
    collision_time: 1.0       # t_c, s (applied in the step (t_k, t_k+1] that contains it; 0 = the first step)
    collision_impulse: 0.5    # s_i0, N s (as paper_collision; hard_collision: 1.0, design.md)
    # optional sustained contact: transverse force on [contact_start, contact_end) (0 = none)
    contact_link: 0
    contact_position: 0.15    # m from the link's hub, in (0, L_i]
    contact_start: 1.0        # s
    contact_end: 1.2          # s
    contact_force: 2.0        # N
    # obstacle: a fixed round post in the arm's plane that any point of either deflected link or the
    # tool can run into (flexarm_sim/core/contact.py); Hunt-Crossley normal force
    # F = k d^1.5 + lambda d^1.5 d_dot >= 0 on the penetration d of (radius + half the beam thickness)
    obstacle_x: 0.0           # m, centre X in the base frame O1XY
    obstacle_y: 0.0           # m, centre Y
    obstacle_radius: 0.0      # m (0 = no obstacle)
    obstacle_stiffness: 200000.0   # k, N/m^1.5: a soft rubber sleeve (E* ~ 1.5 MPa on a 1 cm post; 6 N at 1 mm)
    obstacle_damping: 300000.0     # lambda, N s/m^2.5: lambda / k = 1.5 s/m, restitution ~0.7 at 0.3 m/s
    # range of the model: when a beam deflects past this ratio of its length (or the state is not
    # finite) the plant publishes the sample, logs "out of range: ..." and exits 4 (design.md)
    deflection_limit: 0.3
    command_timeout: 2.0      # s (lockstep): no torque_command for t_k in this time -> error, exit 3
    autostart: true           # true: start once torque_command has a publisher and strain has
                              # min_subscribers subscribers; false: wait for the plant/start service
    min_subscribers: 1
    substeps: 1               # RK4 sub-steps per sample period
    realtime_priority: 50     # realtime: SCHED_FIFO priority of the loop thread (1-99; 0 = normal
                              # scheduling; where the OS refuses it: normal, and the log says so)

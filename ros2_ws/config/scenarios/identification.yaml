# Identification excitation (issue #24): what a user runs on the arm, with its driver, recorded, and
# hands to `flexarm identify` (and `flexarm calibrate`). 48 s of collision-free point-to-point motion:
# a tour of seven points of the workspace, four times, each move a quintic (minimum jerk) with its
# peak acceleration capped at 1.5 m/s^2 (T = sqrt(5.77 d / 1.5), d the move's length), each followed
# by a 0.6 s dwell in which both beams ring down. The moves turn both joints both ways and stop
# sharply enough to excite both beams' first coupled modes (4.5 and 6.7 Hz on the nominal model); the
# dwells show their frequencies and damping; the accelerations the hub and tip inertias.
# Inside the model's range: measured with `flexarm run` on the filter's model and on an N = 6 truth
# with E +-10 %, tip masses +-12 %, hub inertias +-8 % (seeds 1-3): beam 1 peaks at 2.2 %, beam 2 at
# 0.5 % of its length, 23-25 MPa (yield 400 MPa); tracking RMS 2.2-2.3 mm. A faster tour (2 m/s^2:
# 3.0 %) is inside too; moves of 2-4 m/s^2 drove the N = 6 truth unstable (spillover of the N = 2
# controller), so do not shorten the segment times on an arm whose model is not identified yet.
# Collision detection is disarmed (thresholds 1e300) and the reaction off (suspend_on_collision):
# the model is not identified yet, its detector would raise false alarms, and a bag with a
# collision event is refused by identify and calibrate. The workspace must be clear; the smc's
# safety envelope and the plant's range check still stop the arm.
# The ukf's process noise on the rate states only (as the nis scenarios): with N = 6 truths the
# default (all states) leaves a poorly matched filter whose estimate the smc tracks worse.
name: identification
duration: 48.09
dt: 0.001
modes: 2
mode: lockstep
seed: 0
initial_state: {theta1: 0.60, theta2: -0.72}   # tool at (0.5, 0) m, the tour's first point
trajectory: {D: 0.5, move_time: 2.0}           # (unused: parameters.smc.trajectory_kind is waypoints)
collision: null
detector: {method: nis}
noise: {process: true, observation: true}
parameters:
  ukf: {nis_threshold: 1.0e+300, paper_threshold: 1.0e+300, process_noise_states: rates}
  smc:
    suspend_on_collision: false
    trajectory_kind: waypoints
    trajectory_waypoints: [0.5, 0.0, 0.38, 0.22, 0.38, 0.22, 0.2, 0.42, 0.2, 0.42, 0.45, 0.15, 0.45, 0.15, 0.3, 0.05, 0.3, 0.05, 0.1, 0.5, 0.1, 0.5, 0.42, 0.3, 0.42, 0.3, 0.5, 0.0, 0.5, 0.0, 0.38, 0.22, 0.38, 0.22, 0.2, 0.42, 0.2, 0.42, 0.45, 0.15, 0.45, 0.15, 0.3, 0.05, 0.3, 0.05, 0.1, 0.5, 0.1, 0.5, 0.42, 0.3, 0.42, 0.3, 0.5, 0.0, 0.5, 0.0, 0.38, 0.22, 0.38, 0.22, 0.2, 0.42, 0.2, 0.42, 0.45, 0.15, 0.45, 0.15, 0.3, 0.05, 0.3, 0.05, 0.1, 0.5, 0.1, 0.5, 0.42, 0.3, 0.42, 0.3, 0.5, 0.0, 0.5, 0.0, 0.38, 0.22, 0.38, 0.22, 0.2, 0.42, 0.2, 0.42, 0.45, 0.15, 0.45, 0.15, 0.3, 0.05, 0.3, 0.05, 0.1, 0.5, 0.1, 0.5, 0.42, 0.3, 0.42, 0.3, 0.5, 0.0, 0.5, 0.0]   # X0, Y0, X1, Y1, ... (m)
    segment_times: [0.982, 0.6, 1.018, 0.6, 1.19, 0.6, 0.833, 0.6, 1.377, 0.6, 1.205, 0.6, 1.093, 0.6, 0.982, 0.6, 1.018, 0.6, 1.19, 0.6, 0.833, 0.6, 1.377, 0.6, 1.205, 0.6, 1.093, 0.6, 0.982, 0.6, 1.018, 0.6, 1.19, 0.6, 0.833, 0.6, 1.377, 0.6, 1.205, 0.6, 1.093, 0.6, 0.982, 0.6, 1.018, 0.6, 1.19, 0.6, 0.833, 0.6, 1.377, 0.6, 1.205, 0.6, 1.093, 0.6]   # s: move, dwell, move, dwell, ...

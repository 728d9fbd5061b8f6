# Beyond the paper: a real contact instead of the impulse of eq. (5). A fixed post (radius 10 mm,
# rubber-covered: Hunt-Crossley contact of flexarm_sim.core.contact) stands on the paper's
# straight-line motion (eq. 56) where beam 1 of link 1 sweeps into it at x1 ~ 0.22 m, t ~ 1.33 s
# (link 1 turns at ~0.8 rad/s there). Link 2 and the tool never reach it (0.22 m from the base).
# Mid-motion (t ~ 0.9 s, 1.8 rad/s) the stop alone would bend beam 1 by ~15 % of l1, outside the
# small-deflection model: here it stays below 5 %. The NIS detector fires on the first samples of the
# contact; the reaction (suspend by default; --set reaction=retract backs the tool off along its
# path and releases the contact) holds the tool where it was at the first contact.
name: obstacle_link1
duration: 3.0
dt: 0.001
modes: 2
mode: lockstep
seed: 0
initial_state: {theta1: 0.60, theta2: -0.72}
trajectory: {D: 0.5, move_time: 2.0}
collision: null
obstacle: {x: -0.11938, y: 0.18479, radius: 0.01}   # m: 0.22 m from O1
reaction: suspend
# the strain channels' NIS, with the thresholds and the strain model error calibrated on the mismatch
# family (../calibration/mismatch.yaml; nis_collision.yaml says why)
detector: {method: strain_nis}
parameter_files: [../calibration/mismatch.yaml]
noise: {process: true, observation: true}
# ukf (ukf.yaml): process noise on the rate states only, as the plant's (process_noise_states): a
# consistent filter whose NIS sees the contact force within 2-4 samples (with "all": ~25 ms); and the
# covariance kept open while the contact lasts (reopen_while_detected), so the estimate follows the
# measurements instead of a prediction that knows no contact (without it the NIS runs to 1e4 and the
# safety envelope stops the arm).
# smc: no coasting before the budgeted stop (smc.yaml stop_coast_time): with the covariance kept open
# the estimate follows the contact from its first sample, and a coasting arm keeps pressing into the
# post (measured here: beam 1 7.6 % with 30 ms of coasting, 1.6 % without; obstacle_link2: beam 2 5.8 / 4.6 %)
parameters: {ukf: {process_noise_states: rates, reopen_while_detected: true}, smc: {stop_coast_time: 0.0}}

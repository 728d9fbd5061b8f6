# Beyond the paper: a 5x weaker hit than paper_collision, detected by the normalized innovation
# squared of the strain channels (strain_nis; the full NIS, r(k) and the momentum observer run
# beside it). The thresholds (one false alarm per hour) and the strain model error come from
# ../calibration/mismatch.yaml: calibrated on the family of arms the mismatch campaign draws (N = 6,
# E +-10 %, tip masses +-15 %, hub inertias +-10 %), not on the filter's own model, so that an arm
# that is not the model does not false-alarm (on that family, make bench-false-alarms: 2 false
# alarms of strain_nis in 3.7 h of collision-free motion, 0.54 per hour, 95 % interval 0.07-1.95;
# README, "Detection").
# On the filter's own model they are conservative. Why the strain NIS: design.md, "blind zone".
name: nis_collision
duration: 3.0
dt: 0.001
modes: 2
mode: lockstep
seed: 0
initial_state: {theta1: 0.60, theta2: -0.72}
trajectory: {D: 0.5, move_time: 2.0}
collision: {link: 1, position: 0.15, time: 1.0, impulse: 0.1}  # N*s: a 5x weaker hit than paper_collision, which the paper detector misses
detector: {method: strain_nis}
parameter_files: [../calibration/mismatch.yaml]
noise: {process: true, observation: true}
# ukf: process noise on the rate states as the plant's (a consistent filter: the chi-square threshold means
# what it says; measured on 12 random hits of ~4 % deflection on either link: all detected at the first
# sample, 5 of them missed with the paper's W on every state). Not reopen_while_detected: an impulse is
# over at once, and on a plant richer than the filter the re-opened filter holds worse (README)
# strain_model_error_after_event: an impact rings the beam modes the filter leaves out (a real arm's, or
# truth.modes > 2) for seconds; from the first event on the filter takes them as strain measurement
# error (ukf.yaml; measured on a plant of N = 6, E +-5 %, tip masses +-10 %: 13 of 20 holds end in a
# safety stop without it, 2 with it; on the filter's own model the hold is unchanged, 0.65 vs 0.70 mm)
parameters: {ukf: {process_noise_states: rates, strain_model_error_after_event: 1.0e-6}}

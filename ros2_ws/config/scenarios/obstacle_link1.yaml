# Beyond the paper: a real contact instead of the impulse of eq. (5). A fixed post (radius 10 mm,
# rubber-covered: Hunt-Crossley contact of flexarm_sim.core.contact) stands on the paper's
# straight-line motion (eq. 56) where beam 1 of link 1 sweeps into it at x1 ~ 0.15 m, t ~ 0.9 s
# (link 1 turns at ~1.8 rad/s there: ~0.27 m/s at the contact point). Link 2 and the tool never
# reach it (it is 0.15 m from the base). The NIS detector fires on the first samples of the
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
obstacle: {x: 0.00762, y: 0.14981, radius: 0.01}   # m: 0.15 m from O1 at 1.52 rad
reaction: suspend
detector: {method: nis, threshold: null, false_alarm_probability: 2.777777777777778e-07}
noise: {process: true, observation: true}
# The filter's process noise on the rate states only, as the plant's (ukf.yaml process_noise_states): a
# consistent filter whose NIS sees the contact force within a few samples (with "all": ~25 ms).
parameters: {ukf: {process_noise_states: rates}}

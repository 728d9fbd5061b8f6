# A hard hit: paper_collision with s_10 = 1.0 N s (e.g. 1 kg at 1 m/s) on link 1 at 0.15 m, t_c = 1 s.
# Detected at the first sample by the paper's r(k) (r(1001) ~ 6.6e-7). The hit puts ~6 mm of tip
# amplitude into the second beam mode (42.4 Hz), which 2 x 20 N m can reduce by at most 3.1 mm/s
# (flexarm_controller.core.hold.second_mode_decay_bound): the hold LQR keeps the tip within ~8 mm
# of (X_c, Y_c) from t_d + 0.5 s, not 5 mm.
# OUT OF THE MODEL'S RANGE: 1.0 N s bends beam 1 by ~38 % of l1 (2-3 GPa surface stress), past the
# plant's deflection_limit (30 %): the plant stops the run at the range check with its message and the
# launcher exits 6. To look at the (unphysical) run anyway: --set parameters.plant.deflection_limit=0.5.
name: hard_collision
duration: 3.0          # s, simulated
dt: 0.001              # s, sample period (Delta t of section 6)
modes: 2               # N, modes per link (eq. 11)
mode: lockstep         # lockstep (deterministic) | realtime (1 kHz wall clock)
seed: 0                # plant noise seed
initial_state: {theta1: 0.60, theta2: -0.72}   # rad, section 6.1
trajectory: {D: 0.5, move_time: 2.0}           # m, s (eq. 56)
collision: {link: 1, position: 0.15, time: 1.0, impulse: 1.0}   # -, m, s, N*s (eq. 5)
detector: {method: paper, paper_threshold: 1.0e-7}    # eq. (36)
noise: {process: true, observation: true}       # W = 1e-5 I, V = 1e-8 I

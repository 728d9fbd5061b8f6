# Paper section 6.2: collision detection and suspend control.
# Straight-line tracking (eq. 56, D = 0.5 m in 2 s) with an impulse on link 1 at
# x_c1 = 0.15 m, t_c = 1 s; the paper's detector r(k) = mu^T mu > epsilon = 1e-7
# (eq. 36) fires the suspend control of eqs. (54)-(55).
name: paper_collision
duration: 3.0          # s, simulated
dt: 0.001              # s, sample period (Delta t of section 6)
modes: 2               # N, modes per link (eq. 11)
mode: lockstep         # lockstep (deterministic) | realtime (1 kHz wall clock)
seed: 0                # plant noise seed
initial_state: {theta1: 0.60, theta2: -0.72}   # rad, section 6.1
trajectory: {D: 0.5, move_time: 2.0}           # m, s (eq. 56)
collision: {link: 1, position: 0.15, time: 1.0, impulse: 1.0}   # -, m, s, N*s (eq. 5)
detector: {method: paper, threshold: 1.0e-7}    # eq. (36)
noise: {process: true, observation: true}       # W = 1e-5 I, V = 1e-8 I

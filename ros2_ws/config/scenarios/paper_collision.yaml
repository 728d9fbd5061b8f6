# Paper section 6.2: collision detection and suspend control.
# Straight-line tracking (eq. 56, D = 0.5 m in 2 s) with an impulse on link 1 at
# x_c1 = 0.15 m, t_c = 1 s; the paper's detector r(k) = mu^T mu > epsilon = 1e-7
# (eq. 36) fires the suspend control of eqs. (54)-(55).
# The paper gives no impulse s_10. 0.5 N s is the smallest round hit its r(k) > 1e-7 sees at
# the first sample (r(1001) = 1.6-1.8e-7, before the hit <= 4e-8, 6 of 6 seeds). A 1.0 N s hit
# (hard_collision.yaml) cannot be held within 5 mm by t_d + 0.5 s with 20 N m motors (design.md).
# OUT OF THE MODEL'S RANGE, on purpose: the paper's r(k) needs this impulse, and it bends beam 1 by
# ~19 % of l1 at ~1.0 GPa surface stress (yield 0.4 GPa, arm_params.yaml), far past the small-deflection
# Euler-Bernoulli model of eqs. (1)-(2). The run reproduces Figs. 5-7; the launch summary warns about the
# range (peaks in summary.json "range"). Physical hits: nis_collision (0.1 N s), obstacle_link1/2 (contact).
# With the stop that follows (the suspend reaction at full line speed), beam 1 peaks at ~36-42 % of l1, past
# the plant's default deflection_limit (30 %), which would end the run: raised here to 0.6 so that the
# paper's figures can be reproduced; the summary still reports and warns.
name: paper_collision
duration: 3.0          # s, simulated
dt: 0.001              # s, sample period (Delta t of section 6)
modes: 2               # N, modes per link (eq. 11)
mode: lockstep         # lockstep (deterministic) | realtime (1 kHz wall clock)
seed: 0                # plant noise seed
initial_state: {theta1: 0.60, theta2: -0.72}   # rad, section 6.1
trajectory: {D: 0.5, move_time: 2.0}           # m, s (eq. 56)
collision: {link: 1, position: 0.15, time: 1.0, impulse: 0.5}   # -, m, s, N*s (eq. 5)
detector: {method: paper, paper_threshold: 1.0e-7}    # eq. (36)
noise: {process: true, observation: true}       # W = 1e-5 I, V = 1e-8 I
parameters: {plant: {deflection_limit: 0.6}}   # out of the model's range on purpose (above)

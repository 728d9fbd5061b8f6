# Paper section 6.1: tracking control of the tip along X + Y = D (eq. 56),
# D = 0.5 m reached at t = 2 s, no collision, 3 s simulated.
name: paper_tracking
duration: 3.0
dt: 0.001
modes: 2
mode: lockstep
seed: 0
initial_state: {theta1: 0.60, theta2: -0.72}
trajectory: {D: 0.5, move_time: 2.0}
collision: null
detector: {method: paper, paper_threshold: 1.0e-7}
noise: {process: true, observation: true}

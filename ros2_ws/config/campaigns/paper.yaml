# The paper's setting: the plant is the filter's model (N = 2, nominal parameters). Impulse hits on
# either link, any position and time of the straight-line motion, 0.02-0.2 N s (a few % of deflection
# up to past the small-deflection range); the NIS detector drives the suspend reaction, the paper's
# r(k) > 1e-7 is evaluated beside it from the same runs.
name: paper
base: nis_collision
runs: 40
collision_free_runs: 10
seed: 0
truth: null
hits: {links: [1, 2], position: [0.1, 1.0], time: [0.5, 2.0], impulse: [0.02, 0.2]}
reaction: suspend
detector: nis
detectors: [paper, nis]

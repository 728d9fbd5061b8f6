# A plant richer than the filter: N = 6 modes, E +-5 %, tip masses +-10 % (drawn per run from the
# seed); ukf and smc keep the nominal N = 2 model. Otherwise as paper.yaml.
name: mismatch
base: nis_collision
runs: 40
collision_free_runs: 10
seed: 0
truth: {modes: 6, perturb: {youngs_modulus: 0.05, tip_mass1: 0.1, tip_mass2: 0.1}}
hits: {links: [1, 2], position: [0.1, 1.0], time: [0.5, 2.0], impulse: [0.02, 0.2]}
reaction: suspend
detector: nis
detectors: [paper, nis]

# A plant richer than the filter: N = 6 modes, E +-5 %, tip masses +-10 % (drawn per run from the
# seed); ukf and smc keep the nominal N = 2 model. Otherwise as paper.yaml.
#
# flexarm campaign mismatch --calibrate --out DIR first sets the thresholds for one false alarm per
# hour (and measures the free-motion strain model error) on collision-free runs of this truth model,
# writes them to DIR/calibration.yaml and runs the campaign with them.
name: mismatch
base: nis_collision
runs: 40
collision_free_runs: 10
seed: 0
truth: {modes: 6, perturb: {youngs_modulus: 0.05, tip_mass1: 0.1, tip_mass2: 0.1}}
hits: {links: [1, 2], position: [0.1, 1.0], time: [0.5, 2.0], impulse: [0.02, 0.2]}
obstacles: {runs: 0, links: [1, 2], position: [0.3, 1.0], time: [0.5, 1.8], radius: [0.005, 0.02]}
reaction: suspend
detector: nis
detectors: [paper, nis]
calibration: {runs: 60, false_alarms_per_hour: 1.0, strain_model_error: measure, passes: 2}
# the base's ukf keeps strain_model_error_after_event = 1e-6 (nis_collision.yaml): after an impact the
# modes the filter leaves out ring for seconds in the root strain

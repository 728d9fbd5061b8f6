# The strain sensors and the UKF against the collision-handling industry's standard detector, the
# generalized-momentum observer (De Luca & Mattone 2005; issue #25): the smallest impulse each
# detector sees (>= 95 % within 20 ms in its impulse bin and every bin above) at the same, shipped
# thresholds (config/calibration/mismatch.yaml: one false alarm per hour on this truth family).
#
#     flexarm campaign momentum --out DIR     (DIR/summary.json: against_momentum, per link)
#
# The impulse ranges reach far past the model's range on purpose (link 1 up to 0.6 N s, link 2 up
# to 0.3 N s: beam 1 bends ~27 % at 0.5 N s mid-link, beam 2 past 30 % above ~0.12 N s): the
# observer sees nothing smaller (its rigid model takes the beams' own momentum, up to 2 N m of free
# motion residual, as model error). The report counts the runs out of range; the detection figures
# take every run, the hold figures only those inside the model.
name: momentum
base: nis_collision
runs: 80
collision_free_runs: 0
seed: 11
truth: {modes: 6, perturb: {youngs_modulus: 0.1, tip_mass1: 0.15, tip_mass2: 0.15, hub_inertia1: 0.1, hub_inertia2: 0.1}}
hits: {links: [1, 2], position: [0.1, 1.0], time: [0.5, 2.0], impulse: {1: [0.02, 0.6], 2: [0.005, 0.3]}}
reaction: suspend
detector: strain_nis
detectors: [paper, nis, strain_nis, momentum]
detection_window: 0.02

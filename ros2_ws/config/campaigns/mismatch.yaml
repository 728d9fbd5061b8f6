# A plant richer than the filter: N = 6 modes, E +-10 %, tip masses +-15 %, hub inertias +-10 %
# (drawn per run from the seed, uniformly); ukf and smc keep the nominal N = 2 model. Otherwise as
# paper.yaml. The family the shipped NIS and momentum defaults are calibrated on (issue #25).
#
# flexarm campaign mismatch --calibrate --out DIR first sets the thresholds for one false alarm per
# hour (and measures the free-motion strain model error) on collision-free runs of this truth model,
# writes them to DIR/calibration.yaml and runs the campaign with them.
#
# Collisions the model can carry (issue #23): a hit is evidence only while the small-deflection
# model of eqs. (1)-(2) is the physics (beam deflection <= 5 % of l_i). Link 2 is ~5x lighter than
# link 1 and the same impulse bends it ~3x more, so each link has its own range: link 1 0.04-0.08
# N s, link 2 0.008-0.018 N s. Measured on this truth (shipped campaign, 140 hits): every link-1 draw
# and link-2 draws below ~0.016 N s stay inside by themselves (the hit alone, motors off from the
# impact, peaks below 5 %); the top of the link-2 range crosses 5 % at some places and times and is
# kept on purpose, so that the campaign shows the boundary (6 of the 140 hits).
# A draw outside the model is still run, warned about and counted apart (summary.json range:
# hits_out_of_range; reaction_out_of_range counts what the product's own stop took out of it).
# 70 of the 230 runs (30 %) are obstacle runs: the arm runs into a post (a sustained contact).
name: mismatch
base: nis_collision
runs: 140
collision_free_runs: 20
seed: 0
truth: {modes: 6, perturb: {youngs_modulus: 0.1, tip_mass1: 0.15, tip_mass2: 0.15, hub_inertia1: 0.1, hub_inertia2: 0.1}}
hits: {links: [1, 2], position: [0.1, 1.0], time: [0.5, 2.0], impulse: {1: [0.04, 0.08], 2: [0.008, 0.018]}}
obstacles: {runs: 70, links: [1, 2], position: [0.3, 1.0], time: [0.5, 1.8], radius: [0.005, 0.02]}
reaction: suspend
# the reaction acts on the strain channels' NIS: the full NIS's calibrated threshold is set by the
# joint channels' model error (hub inertias, tip masses), and a hit on link 1's tip unit stays
# under it (design.md, "blind zone"); every detector is evaluated side by side
detector: strain_nis
detectors: [paper, nis, strain_nis, momentum]
# a hit on link 1's tip unit (a 0.3 kg mass) shows in the strain 5-12 ms after the impact: the
# positions do not jump, and the beam bends as the first modes rise
detection_window: 0.02
calibration: {runs: 60, false_alarms_per_hour: 1.0, strain_model_error: measure, passes: 2}
# the base's ukf keeps strain_model_error_after_event = 1e-6 (nis_collision.yaml): after an impact the
# modes the filter leaves out ring for seconds in the root strain

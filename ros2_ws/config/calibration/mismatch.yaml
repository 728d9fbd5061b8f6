# The shipped calibration of the NIS scenarios (issue #25): the detectors' thresholds for one false
# alarm per hour and the strain channels' model error, calibrated on the family of arms the
# `mismatch` campaign draws (ros2_ws/config/campaigns/mismatch.yaml: plant N = 6, E +-10 %, tip
# masses +-15 %, hub inertias +-10 %, the filter and the controller at the nominal N = 2), not on the
# filter's own model. Written by
#     flexarm campaign mismatch --calibrate --out DIR      (DIR/calibration.yaml, copied here)
# from 60 collision-free runs (3.0 min of motion; seeds of their own), thresholds from
# the exponential tail of the declustered peaks (upper 90 % bound of its scale), strain_model_error
# by covariance matching (2 passes). Events at these thresholds in the calibration runs: {'nis': 0, 'paper': 0, 'strain_nis': 0, 'momentum': 0}.
# What they give there (bench/bench_false_alarms.py, make bench-false-alarms: 4440 collision-free
# runs, 3.7 h): strain_nis 2 false alarms (0.54 per hour, 95 % interval 0.07-1.95), nis 0 (0-1.0),
# momentum 1 (0.27, 0.01-1.5), paper 5 (1.35, 0.44-3.2); README, "Detection".
# Used by nis_collision, obstacle_link1 and obstacle_link2 (scenario key parameter_files, first:
# a later file, e.g. your `flexarm calibrate` output, wins; to change one value of a scenario use
# --set parameters.ukf.KEY=VALUE, which wins over parameter files).
/**/ukf:
  ros__parameters:
    momentum_threshold: 25.7478
    nis_threshold: 90.437
    paper_threshold: 5.37945e-06
    strain_model_error: 3.60843e-07
    strain_nis_threshold: 15.5862

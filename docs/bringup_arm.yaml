# A simulated arm the filter does not know, standing in for a real one in README "Bringing up a
# real arm" (`--hardware sim --hardware-params docs/bringup_arm.yaml`: plant parameters on top of
# the scenario's). N = 6 modes per link (the filter has 2) and five physical parameters off the
# nominal arm_params.yaml by 6-12 %; nothing else in the repository names these values.
modes: 6
arm.youngs_modulus: 1.188e+11    # +8 %
arm.tip_mass1: 0.27              # -10 %
arm.tip_mass2: 0.0224            # +12 %
arm.hub_inertia1: 0.0106         # +6 %
arm.hub_inertia2: 0.03255        # -7 %

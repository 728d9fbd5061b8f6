# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
#
# Parameters of the generic `driver` node (flexarm_sim/driver_node.py), with their defaults:
# any HardwareInterface behind the plant's topic contract (README, "Replacing the simulator").
#   ros2 run flexarm_sim driver --ros-args --params-file driver.yaml -p hardware:=my_arm.driver:MyArm
# A test keeps this file equal to the node's table (flexarm_sim/driver_config.py).
/**/driver:
  ros__parameters:
    # which driver: sim (the simulator's own, flexarm_sim.hardware.sim_driver:SimDriver),
    # package.module:Class (an installed driver), or path/file.py:Class (e.g. docs/driver_skeleton.py:
    # LoopbackArmDriver); built without arguments
    hardware: sim
    # YAML mapping for the driver's configure(): for sim, the plant node's parameters (plant.yaml keys
    # and arm.<key>); for the skeleton, dt (s), device, timeout; empty: {}
    hardware_params: ""
    mode: lockstep            # lockstep (a driver without a clock: each sample waits for its command)
                              # | realtime (paced at 1/dt of wall time, zero-order hold of the newest command)
    duration: 0.0             # s of samples, then exit 0; 0: the driver's own end (sim: its duration) or until stopped
    deflection_limit: 0.3     # drivers with ground truth (sim): a beam past this ratio of l_i ends the run, exit 4
    command_timeout: 2.0      # s, lockstep: no torque_command for t_k in this much wall time -> exit 3
    autostart: true           # start once torque_command has a publisher and strain min_subscribers readers
                              # (false: wait for the plant/start service, as flexarm launch does)
    min_subscribers: 1        # strain subscribers awaited before the start
    realtime_priority: 50     # realtime: SCHED_FIFO priority of the loop thread; 0: normal scheduling

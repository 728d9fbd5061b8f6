# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Issue #12 (d): the three executables started as ``ros2 run`` would, no launcher, lockstep.

The scenario's own parameters (the launcher's parameter file) but the default timing
parameters: the launcher's lockstep overrides (plant ``command_timeout`` 8 s, smc
``watchdog_timeout`` 10 s) are dropped, so the smc watchdog runs at its default 20 ms
and its safe-stop commands must never be taken by the lockstep plant. The run must end
normally with the detection at the same sample as ``flexarm launch``.
"""

from __future__ import annotations

import re

import faultlib
import pytest
from faultlib import (
    detection_t,
    node_argv,
    wait_log,
    write_params,
)

# fixtures of faultlib (ros_domain_id overrides tests/conftest.py's for this module)
ros_domain_id, reference_run, work = faultlib.ros_domain_id, faultlib.reference_run, faultlib.work
pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_plain_ros2_run_in_lockstep_matches_the_launcher(spawn, work, reference_run):
    params = reference_run["params"]
    plant = {k: v for k, v in params["plant"].items() if k not in ("command_timeout",)}
    plant.update(autostart=True, min_subscribers=1)
    smc = {k: v for k, v in params["smc"].items() if k != "watchdog_timeout"}
    assert plant["mode"] == "lockstep"
    pfile = write_params(work / "params.yaml", {"plant": plant, "ukf": params["ukf"], "smc": smc})
    ukf = spawn(node_argv("ukf", pfile))
    smc_p = spawn(node_argv("smc", pfile))
    wait_log(ukf, "detector=", 60)
    wait_log(smc_p, "smc ready", 60)
    plant_p = spawn(node_argv("plant", pfile))
    rc = plant_p.wait(120)
    assert rc == 0, plant_p.output()[-3000:]
    done = re.search(r"commands rejected (\d+), late \d+, missing \d+, safe_stop (\d+)", plant_p.output())
    assert done, plant_p.output()[-3000:]
    assert int(done.group(1)) == 0  # every sample got its real command
    assert detection_t(ukf.output()) == detection_t(reference_run["stdout"])

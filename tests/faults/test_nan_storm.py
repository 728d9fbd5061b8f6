# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Issue #12 (c): every strain sample NaN for 1 s while the graph runs.

A synthetic driver: the reference run's sensor topics with the strain of 1000 samples
replaced by NaN, written as a bag and replayed at half speed (no lockstep: during the
storm there are no estimates to pace it) into ukf + smc with their default timing
parameters (smc watchdog 20 ms: it trips during the storm and must recover).
"""

from __future__ import annotations

import math
from pathlib import Path

import faultlib
import numpy as np
import pytest
from faultlib import (
    NS,
    all_finite,
    finish_recorder,
    k_of,
    node_argv,
    read_bag,
    recorder_argv,
    replay_argv,
    wait_file,
    wait_log,
    wait_matched,
    write_params,
)

# fixtures of faultlib (ros_domain_id overrides tests/conftest.py's for this module)
ros_domain_id, reference_run, work = faultlib.ros_domain_id, faultlib.reference_run, faultlib.work
pytestmark = [pytest.mark.ros, pytest.mark.slow]

STORM = (150, 1150)  # samples k with NaN strain: 1 s


def _nan_bag(src: Path, dst: Path) -> Path:
    from flexarm_tools import bag
    from flexarm_tools.bagwriter import BagWriter
    from rclpy.serialization import deserialize_message, serialize_message

    from flexarm_msgs.msg import Strain

    topics = {f"{NS}/strain": "flexarm_msgs/msg/Strain", f"{NS}/potentiometer": "sensor_msgs/msg/JointState"}
    with BagWriter(dst) as w:
        for name, typ in topics.items():
            w.add_topic(name, typ)
        for m in bag.read_messages(src, list(topics)):
            data = m.data
            if m.topic.endswith("/strain") and STORM[0] <= round(m.log_time / 1e6) < STORM[1]:
                msg = deserialize_message(bytes(data), Strain)
                msg.strain = np.array([math.nan, math.nan])
                data = serialize_message(msg)
            w.write(m.topic, data, m.log_time, m.publish_time, m.sequence)
    return dst


def test_nan_storm_publishes_no_nan_and_the_estimator_resumes(spawn, work, reference_run):
    nan_bag = _nan_bag(reference_run["bag"], work / "nan_bag")
    params = reference_run["params"]
    smc = {k: v for k, v in params["smc"].items() if k != "watchdog_timeout"}  # the default 20 ms
    pfile = write_params(work / "params.yaml", {"ukf": params["ukf"], "smc": smc})
    out, ready = work / "bag", work / "rec.ready"
    rec = spawn(recorder_argv(out, ready))
    wait_file(ready, [rec])
    ukf = spawn(node_argv("ukf", pfile))
    smc_p = spawn(node_argv("smc", pfile))
    wait_log(ukf, "detector=", 60)
    wait_log(smc_p, "smc ready", 60)
    wait_matched(ready, ["state_estimate", "torque_command", "controller_status"], [rec, ukf, smc_p])
    rp = spawn(replay_argv(nan_bag, "--rate", 0.5, "--wait-for-subscribers", 2))
    assert rp.wait(120) == 0, rp.output()
    finish_recorder(rec)
    assert ukf.proc.poll() is None and smc_p.proc.poll() is None
    msgs = read_bag(out)
    est = msgs[f"{NS}/state_estimate"]
    ks = [k_of(m) for m in est]
    assert not [k for k in ks if STORM[0] <= k < STORM[1]]  # nothing estimated from NaN
    after = [k for k in ks if k >= STORM[1]]
    assert after and after[0] - STORM[1] < 50, after[:5]  # resumed within 50 samples
    last_k = max(ks)
    assert len(after) >= 0.9 * (last_k - STORM[1] + 1)  # and keeps estimating
    for m in est:
        assert all_finite(m.state) and all_finite(m.covariance_diagonal), k_of(m)
        assert all_finite([m.tip.x, m.tip.y, m.residual_r, m.nis, m.threshold]), k_of(m)
    cmds = msgs[f"{NS}/torque_command"]
    assert cmds and all(all_finite(c.torque) for c in cmds)
    assert any(c.safe_stop for c in cmds)  # the watchdog held the safe state during the storm
    assert any(not c.safe_stop and k_of(c) >= STORM[1] for c in cmds)  # and control came back
    assert all(all_finite([r.point.x, r.point.y]) for r in msgs[f"{NS}/reference"])
    status = msgs[f"{NS}/controller_status"]
    # hold_position is NaN by contract while never suspended; every other number is finite
    assert all(math.isfinite(s.sigma_norm) for s in status)
    # the watchdog tripped in the storm and control recovered after it (the replay's end trips it again)
    back = [s for s in status if k_of(s) >= STORM[1] and not s.watchdog_active]
    assert back and back[0].watchdog_trips >= 1
    assert "rejected strain" in ukf.output()

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Issue #12 (a), (b): a recorded run replayed into ukf + smc only, under another clock and restarted.

The reference run is ``flexarm launch paper_collision`` (1.3 s, recorded). Its sensor topics
are replayed (``flexarm replay --lockstep torque_command``) into the ukf and smc executables
started with the parameters the launcher gave them. ``potentiometer.effort`` carries the
recorded torque, so the ukf sees exactly the original inputs: its estimates, its detection
and the smc's commands must be the original ones, sample for sample relative to t0.
"""

from __future__ import annotations

from pathlib import Path

import faultlib
import numpy as np
import pytest
from faultlib import (
    NS,
    finish_recorder,
    k_of,
    node_argv,
    read_bag,
    recorder_argv,
    replay_argv,
    split_runs,
    stamp_ns,
    wait_file,
    wait_log,
    wait_matched,
    write_params,
)

# fixtures of faultlib (ros_domain_id overrides tests/conftest.py's for this module)
ros_domain_id, reference_run, work = faultlib.ros_domain_id, faultlib.reference_run, faultlib.work
pytestmark = [pytest.mark.ros, pytest.mark.slow]

OFFSET_NS = 1_000_000 * 1_000_000_000  # 10^6 s
OUTPUTS = ["state_estimate", "collision", "torque_command", "controller_status"]  # of ukf and smc


def _graph(spawn, work: Path, params: dict) -> tuple:
    """Recorder, ukf and smc (no plant), all up and matched; returns (recorder, ukf, smc, bag dir)."""
    pfile = write_params(work / "params.yaml", {"ukf": params["ukf"], "smc": params["smc"]})
    out, ready = work / "bag", work / "rec.ready"
    rec = spawn(recorder_argv(out, ready))
    wait_file(ready, [rec])
    ukf = spawn(node_argv("ukf", pfile))
    smc = spawn(node_argv("smc", pfile))
    wait_log(ukf, "detector=", 60)
    wait_log(smc, "smc ready", 60)
    wait_matched(ready, OUTPUTS, [rec, ukf, smc])  # the bag keeps the arrival order from k = 0
    return rec, ukf, smc, out


def _replay(spawn, bag: Path, *extra) -> None:
    rp = spawn(
        replay_argv(bag, "--rate", 0, "--lockstep", "torque_command", "--wait-for-subscribers", 2, *extra)
    )
    assert rp.wait(120) == 0, rp.output()


def _original(reference_run) -> dict:
    msgs = read_bag(reference_run["bag"])
    return {
        "cmd": {k_of(m): np.asarray(m.torque) for m in msgs[f"{NS}/torque_command"]},
        "est": {k_of(m): np.asarray(m.state) for m in msgs[f"{NS}/state_estimate"]},
        "col": [k_of(m) for m in msgs[f"{NS}/collision"]],
    }


def test_time_offset_replay_detects_at_the_same_sample_without_saturation(spawn, work, reference_run):
    orig = _original(reference_run)
    assert orig["col"] == [1001]  # the paper detector sees the 0.5 N s hit at the first sample
    rec, ukf, smc, out = _graph(spawn, work, reference_run["params"])
    _replay(spawn, reference_run["bag"], "--time-offset", 1_000_000)
    finish_recorder(rec)
    msgs = read_bag(out)
    strain = msgs[f"{NS}/strain"]
    t0 = stamp_ns(strain[0])
    assert t0 == OFFSET_NS  # the replay shifted the driver's clock
    cols = msgs[f"{NS}/collision"]
    assert [k_of(m, t0) for m in cols] == orig["col"], [stamp_ns(m) for m in cols]
    cmds = [m for m in msgs[f"{NS}/torque_command"] if not m.safe_stop]  # real ones (see below)
    ks = [k_of(m, t0) for m in cmds]
    assert ks == sorted(ks) and ks[0] == 0
    limit = float(np.max(reference_run["params"]["smc"].get("torque_limit", [20.0, 20.0])))
    first = [np.asarray(m.torque) for m in cmds[:100]]
    assert all(np.all(np.abs(f) < 0.5 * limit) for f in first)  # no end-of-line reference at the start
    # the same commands as the original run, sample for sample relative to t0, up to the detection
    for m in cmds:
        k = k_of(m, t0)
        if k <= orig["col"][0]:
            np.testing.assert_allclose(m.torque, orig["cmd"][k], rtol=0, atol=1e-9, err_msg=f"k = {k}")
    status = [s for s in msgs[f"{NS}/controller_status"] if k_of(s, t0) < orig["col"][0]]
    assert status and status[-1].saturated_commands == 0 and status[-1].driver_restarts == 0
    assert "driver restart" not in ukf.output() + smc.output()


def test_driver_restart_resumes_at_once_and_is_counted(spawn, work, reference_run):
    orig = _original(reference_run)
    rec, ukf, smc, out = _graph(spawn, work, reference_run["params"])
    _replay(spawn, reference_run["bag"])  # the driver's first run ...
    _replay(spawn, reference_run["bag"])  # ... and it restarts: stamps from 0 again
    finish_recorder(rec)
    assert ukf.proc.poll() is None and smc.proc.poll() is None  # no crash
    msgs = read_bag(out)
    est_runs = split_runs(msgs[f"{NS}/state_estimate"])
    # the smc's watchdog commands zero torque (safe_stop, stamped t_last + k dt) while the
    # driver is away between the two runs, and again whenever a loaded machine stalls the
    # estimates for 20 ms: they are not the controller's commands of those samples (no plant
    # takes them as such) and they interleave with the restarted stream, so the runs are
    # split on the real commands; the safe ones must be zero torque
    cmds = msgs[f"{NS}/torque_command"]
    safe = [m for m in cmds if m.safe_stop]
    assert all(np.all(np.asarray(m.torque) == 0.0) for m in safe)
    cmd_runs = split_runs([m for m in cmds if not m.safe_stop])
    assert len(est_runs) == 2 and len(cmd_runs) == 2, [len(r) for r in cmd_runs]
    n = len(orig["est"])
    for run in est_runs:
        assert [k_of(m) for m in run] == list(range(n))  # never jammed: every sample estimated
    # resumed within 10 samples of the restart (here: at its first sample)
    assert k_of(cmd_runs[1][0]) < 10 and [k_of(m) for m in cmd_runs[1]] == list(range(n))
    # a clean reset: the second run is the first one again (filter from v0, P0, detectors re-armed)
    for a, b in zip(est_runs[0], est_runs[1], strict=True):
        np.testing.assert_allclose(b.state, a.state, rtol=0, atol=1e-12)
    for a, b in zip(cmd_runs[0], cmd_runs[1], strict=True):
        np.testing.assert_allclose(b.torque, a.torque, rtol=0, atol=1e-9)
    assert [k_of(m) for m in msgs[f"{NS}/collision"]] == orig["col"] * 2
    status = msgs[f"{NS}/controller_status"]
    assert status[-1].driver_restarts == 1
    assert ukf.output().count("driver restart:") == 1, ukf.output()[-3000:]
    assert smc.output().count("driver restart:") == 1, smc.output()[-3000:]

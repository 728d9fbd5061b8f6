# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""README "Bringing up a real arm" end to end (issue #24), on an arm the filter does not know.

``scripts/bringup_demo.sh`` as a user runs it, shortened (12 s of excitation, 3 collision-free
runs): the simulator behind the generic driver node with ``docs/bringup_arm.yaml`` (N = 6, five
parameters off nominal), recorded → ``flexarm identify`` → recorded on that model →
``flexarm calibrate`` → ``nis_collision`` with both. Against the truth: the identified first
frequencies, the hit detected at its sample and the tool held at the true impact point, where the
nominal model false-alarms before the hit.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from test_graph import _env, _kill_group, read_bag, stamp_s

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]


def test_record_identify_calibrate_run_on_an_arm_the_filter_does_not_know(tmp_path: Path) -> None:
    out = tmp_path / "bringup"
    env = _env(130) | {"EXCITATION_S": "12", "CAL_RUNS": "3", "MODES": "2"}
    env["PATH"] = f"{ROOT / 'ros2_ws' / 'bin'}{os.pathsep}{env['PATH']}"
    proc = subprocess.Popen(
        ["bash", str(ROOT / "scripts" / "bringup_demo.sh"), str(out)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        log, _ = proc.communicate(timeout=900)
    finally:
        _kill_group(proc)
    assert proc.returncode == 0, log[-6000:]
    # the model: the truth's first two coupled frequencies (N = 6) within 1.5 % from 12 s
    report = json.loads((out / "model" / "arm_params.json").read_text())
    from flexarm_sim.core.model import FlexArmModel
    from flexarm_sim.core.params import load_params

    arm = yaml.safe_load((ROOT / "docs" / "bringup_arm.yaml").read_text())
    values = {k[4:]: v for k, v in arm.items() if k.startswith("arm.")}
    truth = load_params(None, overrides=values | {"n_modes": int(arm["modes"])})
    f_truth = FlexArmModel(truth).natural_frequencies()[:2]
    f_id = np.array(report["frequencies_hz"][:2])
    assert np.all(np.abs(f_id / f_truth - 1) <= 0.015), (f_id, f_truth)
    assert report["truth"] is not None  # the excitation bag said what produced it
    # the calibration: from the 3 recordings, for the identified filter
    cal = yaml.safe_load((out / "model" / "calibration.yaml").read_text())["/**/ukf"]["ros__parameters"]
    assert {"nis_threshold", "paper_threshold", "strain_model_error"} <= set(cal)
    # the run: the 0.1 N·s hit of nis_collision (t = 1 s) detected within 5 ms, nothing before it,
    # the tool held within 5 mm of the true impact point
    msgs = read_bag(out / "run")
    events = [stamp_s(m) for _, m in msgs.get("/flexarm/collision", [])]
    assert events and 1.000 <= events[0] <= 1.005, events
    t_imp = 1.0
    gt = [(stamp_s(m), m.tip.x, m.tip.y) for _, m in msgs["/flexarm/ground_truth"]]
    impact = min(gt, key=lambda r: abs(r[0] - t_imp))
    late = np.array([(x, y) for t, x, y in gt if t >= events[0] + 0.5])
    err = np.linalg.norm(late - np.array(impact[1:]), axis=1)
    assert err.max() <= 5e-3, err.max()

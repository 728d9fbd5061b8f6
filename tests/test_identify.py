# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm identify`` on bags as a user records them (issue #24): known parameters back, collisions refused.

The excitation scenario is recorded by the loop container (``flexarm launch identification
--container --record``) on a truth the filter does not know (N = 3, E, a tip mass and a hub
inertia drawn off nominal, their values in the bag's metadata); ``flexarm identify`` fits the
model of the truth's own N to its first 10 s and must land within the issue's tolerances.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from test_graph import SCEN, launch

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
TRUTH = "truth={modes: 3, perturb: {youngs_modulus: 0.1, tip_mass1: 0.12, hub_inertia2: 0.08}}"
_domain = iter(range(126, 130))  # domains no other test file uses


def identify(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(FLEXARM), "identify", *args], capture_output=True, text=True, timeout=600
    )


@pytest.fixture(scope="module")
def excitation(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("ident") / "bag"
    res = launch(
        [str(SCEN / "identification.yaml"), "--container", "--set", "duration=10.5", "--set", "seed=3"]
        + ["--set", TRUTH, "--record", str(bag)],
        next(_domain),
    )
    assert res.returncode == 0, res.stdout + res.stderr
    return bag


def test_identify_recovers_the_truth_with_its_own_n(excitation: Path, tmp_path: Path) -> None:
    out = tmp_path / "model" / "arm_params.yaml"
    keys = "youngs_modulus,tip_mass1,hub_inertia2"
    res = identify(str(excitation), "--out", str(out), "--modes", "3", "--params", keys)
    assert res.returncode == 0, res.stdout + res.stderr
    report = json.loads(out.with_suffix(".json").read_text())
    truth, est = report["truth"], report["estimate"]
    tol = {"youngs_modulus": 0.01, "tip_mass1": 0.03, "hub_inertia2": 0.05}
    for k, rel in tol.items():
        assert abs(est[k] / truth[k] - 1) <= rel, (k, est[k], truth[k])
        assert truth[k] != pytest.approx(report["nominal"][k], rel=0.005)  # the truth is off nominal
    # the written file is a complete arm file the nodes take, with the estimates in it
    from flexarm_sim.core.params import load_params

    arm = load_params(out)
    assert arm.youngs_modulus == pytest.approx(est["youngs_modulus"], rel=1e-9) and arm.n_modes == 3
    nodes = yaml.safe_load(out.with_name("arm_params.nodes.yaml").read_text())
    assert nodes["/**/ukf"]["ros__parameters"]["arm_params_file"] == str(out.resolve())
    assert out.with_suffix(".png").is_file()
    # printed: the intervals, the residuals against the noise, the frequencies before and after
    for needle in ("95 % interval", "x noise", "coupled modal frequencies", "truth (its N = 3)"):
        assert needle in res.stdout, res.stdout


def test_identify_refuses_a_bag_with_a_collision_naming_it(excitation: Path, tmp_path: Path) -> None:
    hit = tmp_path / "hit"
    res = launch(
        [str(SCEN / "nis_collision.yaml"), "--container", "--set", "duration=1.1", "--record", str(hit)],
        next(_domain),
    )
    assert res.returncode == 0, res.stdout + res.stderr
    out = identify(str(excitation), str(hit), "--out", str(tmp_path / "a.yaml"))
    assert out.returncode == 2, out.stdout + out.stderr
    assert f"{hit}:" in out.stderr and "collision event" in out.stderr and "Traceback" not in out.stderr
    assert str(excitation) + ":" not in out.stderr  # only the bad one is named
    bad = identify(str(excitation), "--out", str(tmp_path / "b.yaml"), "--params", "youngs_modulus,dt")
    assert bad.returncode == 2 and "dt not fittable" in bad.stderr

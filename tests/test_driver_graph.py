# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Graph-level tests of the generic driver node (issue #24): ``flexarm launch … --hardware SPEC``.

The separate graph (driver, ukf, smc, recorder) as a user runs it, with the simulator's driver
(it must be the plant node's run, message for message) and with the driver skeleton of
``docs/`` on its loopback bus: lockstep on the bus's virtual clock, realtime on its wall
clock (origin 5e15 ns, no ground truth, the driver's counters in the summary).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from test_graph import SCEN, launch, read_bag, stamp_s

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
SKELETON = f"{ROOT / 'docs' / 'driver_skeleton.py'}:LoopbackArmDriver"
_domain = iter(range(120, 126))  # domains no other test file uses


def _arrays(msgs: dict, topic: str, field: str) -> np.ndarray:
    return np.array([list(getattr(m, field)) for _, m in msgs[topic]])


def test_the_simulator_s_driver_runs_the_plant_s_graph(tmp_path: Path) -> None:
    """nis_collision to 1.1 s: the driver node with hardware sim = the plant node, bag for bag."""
    runs = {}
    for name, extra in (("plant", []), ("driver", ["--hardware", "sim"])):
        bag = tmp_path / name
        res = launch(
            [str(SCEN / "nis_collision.yaml"), "--set", "duration=1.1", "--record", str(bag), *extra],
            next(_domain),
        )
        assert res.returncode == 0, res.stdout + res.stderr
        runs[name] = (res, read_bag(bag))
    (_, plant), (res, driver) = runs["plant"], runs["driver"]
    assert (tmp_path / "driver.logs" / "driver.log").is_file() and not (
        tmp_path / "driver.logs" / "plant.log"
    ).exists()
    for topic, field in (
        ("/flexarm/strain", "strain"),
        ("/flexarm/potentiometer", "position"),
        ("/flexarm/state_estimate", "state"),
        ("/flexarm/torque_command", "torque"),
        ("/flexarm/ground_truth", "state"),
    ):
        assert len(driver[topic]) == len(plant[topic]) == 1101, topic
        np.testing.assert_array_equal(
            _arrays(driver, topic, field), _arrays(plant, topic, field), err_msg=topic
        )
    ev_d, ev_p = driver["/flexarm/collision"][0][1], plant["/flexarm/collision"][0][1]
    assert stamp_s(ev_d) == stamp_s(ev_p) and 1.000 <= stamp_s(ev_d) <= 1.005
    assert "collision detected at t = 1.00" in res.stdout
    # both bags say what produced them: the same plant, run by a different node
    from flexarm_tools.run_metadata import read_run_metadata

    meta = {name: read_run_metadata(tmp_path / name) for name in runs}
    assert meta["driver"]["arm_parameters"] == meta["plant"]["arm_parameters"] is not None
    assert meta["driver"]["scenario"] == meta["plant"]["scenario"]
    assert meta["driver"]["hardware"]["hardware"] == "sim" and meta["driver"]["truth"] is None


def test_the_skeleton_driver_in_lockstep_on_its_virtual_clock(tmp_path: Path) -> None:
    """A driver with no ground truth and a clock of origin 5e15 ns: every sample, every command."""
    hw = tmp_path / "loopback.yaml"
    hw.write_text("dt: 0.001\nclock: virtual\n")
    bag = tmp_path / "bag"
    args = [str(SCEN / "paper_tracking.yaml"), "--hardware", SKELETON, "--hardware-params", str(hw)]
    res = launch([*args, "--set", "duration=0.4", "--record", str(bag)], next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    msgs = read_bag(bag)
    t = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs["/flexarm/strain"]]
    assert t[0] >= 5 * 10**15 and t == [t[0] + k * 1_000_000 for k in range(401)]
    assert "/flexarm/ground_truth" not in msgs  # hardware has none
    from flexarm_tools.run_metadata import read_run_metadata

    meta = read_run_metadata(bag)
    assert meta["arm_parameters"] is None and meta["hardware"] == {
        "hardware": SKELETON,
        "hardware_params": str(hw),
    }
    assert len(msgs["/flexarm/state_estimate"]) == len(msgs["/flexarm/torque_command"]) == 401
    # the potentiometer's effort is the torque the bus was sent over [t_{k-1}, t_k): the command of y(k-1)
    eff = _arrays(msgs, "/flexarm/potentiometer", "effort")
    cmd = {stamp_s(m): list(m.torque) for _, m in msgs["/flexarm/torque_command"]}
    stamps = [stamp_s(m) for _, m in msgs["/flexarm/potentiometer"]]
    np.testing.assert_allclose(eff[1:], [np.clip(cmd[s], -20, 20) for s in stamps[:-1]], rtol=0, atol=1e-9)
    assert "driver: done: samples 0..400" in res.stdout and "late 0, missing 0" in res.stdout


def test_the_skeleton_driver_in_realtime_on_its_wall_clock(tmp_path: Path) -> None:
    """Realtime: the bus paces the loop; the summary reports the driver's late / missing commands."""
    hw = tmp_path / "loopback.yaml"
    hw.write_text("dt: 0.001\n")
    bag = tmp_path / "bag"
    args = [str(SCEN / "paper_tracking.yaml"), "--hardware", SKELETON, "--hardware-params", str(hw)]
    res = launch([*args, "--mode", "realtime", "--set", "duration=0.5", "--record", str(bag)], next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    m = re.search(
        r"driver: done: samples 0\.\.500 .*late (\d+), missing (\d+).*samples skipped (\d+)", res.stdout
    )
    assert m, res.stdout
    msgs = read_bag(bag)
    t = [x.header.stamp.sec * 10**9 + x.header.stamp.nanosec for _, x in msgs["/flexarm/strain"]]
    ks = [(s - t[0]) // 1_000_000 for s in t]
    assert all((s - t[0]) % 1_000_000 == 0 for s in t) and ks[-1] == 500  # the bus's grid, to its end
    assert len(ks) == 501 - int(m[3])  # every sample the loop stepped was published; skipped ones were not
    assert "/flexarm/ground_truth" not in msgs
    if int(m[2]) > 5:  # a loaded machine: the warning says the loop was not closed in real time
        assert "intervals began without their command" in res.stdout

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Process tests of the generic ``driver`` node (issue #24): any HardwareInterface behind the contract.

The node runs as its own process (``ros2 run flexarm_sim driver``); the test process plays the
rest of the graph with the plant node tests' responder (``test_plant_node.Graph``). With the
simulator's own driver it must be the plant node sample for sample; with a driver that has no
ground truth (the fake driver, on a clock of its own origin) it publishes what hardware has;
a driver that cannot be found, built or configured ends it with exit 2 naming the key.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def _load(name: str, path: Path) -> Any:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


_pt = _load("flexarm_plant_node_tests", HERE / "test_plant_node.py")
ros_domain_id = _pt.ros_domain_id
ros_env = _pt.ros_env
spawn = _pt.spawn
graph = _pt.graph
Graph = _pt.Graph
DT_NS = _pt.DT_NS


def driver_exe() -> str:
    """The driver executable where ``ros2 run flexarm_sim driver`` finds it."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix("flexarm_sim")) / "lib" / "flexarm_sim" / "driver"
    assert path.is_file(), f"{path} missing: run scripts/setup.sh"
    return str(path)


def driver_argv(ns: str, **params: Any) -> list[str]:
    argv = [driver_exe(), "--ros-args", "-r", f"__ns:={ns}", "--log-level", "info"]
    for k, v in params.items():
        val = ("true" if v else "false") if isinstance(v, bool) else str(v)
        argv += ["-p", f"{k}:={val}"]
    return argv


def _truth_rows(g: Any) -> list[list[float]]:
    return [
        [
            *m.state,
            m.tip.x,
            m.tip.y,
            *m.deflection_ratio,
            *m.bending_stress,
            m.contact_force,
            m.collision_applied,
        ]
        for m in g.truth
    ]


@pytest.mark.ros
def test_the_driver_node_with_the_simulator_is_the_plant_node(spawn: Any, graph: Any, tmp_path: Path) -> None:
    """hardware: sim with the plant's parameters as hardware_params: every topic, sample for sample."""
    plant = {"duration": 0.3, "seed": 5, "collision_link": 2, "collision_position": 0.2}
    plant |= {"collision_time": 0.15, "collision_impulse": 0.01, "arm.tip_mass1": 0.27}
    hw = tmp_path / "sim.yaml"
    hw.write_text(yaml.safe_dump(plant))
    answer = lambda k: [[0.02 * np.sin(0.05 * k), -0.01 * (k % 5)]]  # noqa: E731 - the same commands to both
    runs = {}
    K = 300
    # one after the other: /clock is a global topic, both runs on one domain would share it
    for name, argv in (
        ("plant", _pt.plant_argv(ns := _pt.unique_ns(), **plant)),
        ("driver", driver_argv(ns2 := _pt.unique_ns(), hardware="sim", hardware_params=str(hw))),
    ):
        g = graph(ns if name == "plant" else ns2, answer=answer)
        child = spawn(argv)
        assert _pt.wait_exit(child, 60.0) == 0, child.output()
        g.drain(K + 1)
        runs[name] = (g, child, list(g.clock))  # the copy: the next run's /clock reaches g too
    (gp, _, clock_p), (gd, child, clock_d) = runs["plant"], runs["driver"]
    assert [t for t, _, _ in gd.strain] == [t for t, _, _ in gp.strain] == [k * DT_NS for k in range(K + 1)]
    np.testing.assert_allclose(
        [list(m.strain) for _, _, m in gd.strain],
        [list(m.strain) for _, _, m in gp.strain],
        rtol=0,
        atol=1e-9,
    )
    np.testing.assert_allclose(
        [list(j.position) + list(j.effort) for j in gd.joint],
        [list(j.position) + list(j.effort) for j in gp.joint],
        rtol=0,
        atol=1e-9,
    )
    np.testing.assert_allclose(_truth_rows(gd), _truth_rows(gp), rtol=1e-12, atol=1e-9)
    assert clock_d == clock_p == [k * DT_NS for k in range(K + 1)]
    hit = [k for k, m in enumerate(gd.truth) if m.collision_applied]
    assert hit == [150], hit  # the scenario's impulse, in the step ending at t = 0.15 s
    assert gd.truth[0].modes == 2 and "hardware sim" in child.output()


@pytest.mark.ros
def test_a_driver_without_ground_truth_on_its_own_clock(
    spawn: Any, ros_domain_id: int, tmp_path: Path
) -> None:
    """The fake driver (origin 5000 s, 2 ms samples): strain and potentiometer only, its stamps, its end."""
    hw = tmp_path / "fake.yaml"
    hw.write_text("dt_ns: 2000000\nt0_ns: 5000000000000\n")
    ns = _pt.unique_ns()
    sent: dict[int, list[float]] = {}

    class Responder(Graph):
        def _on_strain(self, msg: Any) -> None:  # answer with the stamp of the sample, whatever its origin
            t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self.strain.append((t_ns, 0.0, msg))
            cmd = self.TorqueCommand()
            cmd.header.stamp = msg.header.stamp
            k = (t_ns - 5_000_000_000_000) // 2_000_000
            cmd.torque = np.array([0.001 * k, -0.5])
            sent[k] = list(cmd.torque)
            self.pub.publish(cmd)

    g = Responder(ros_domain_id, ns)
    child = spawn(
        driver_argv(
            ns, hardware="flexarm_sim.hardware.fake:FakeDriver", hardware_params=str(hw), duration=0.1
        )
    )
    try:
        assert _pt.wait_exit(child, 60.0) == 0, child.output()
        g.drain(51)
        t0 = 5_000_000_000_000
        assert [t for t, _, _ in g.strain] == [t0 + k * 2_000_000 for k in range(51)]
        assert np.allclose([list(m.strain) for _, _, m in g.strain][7], [7e-6, -7e-6])
        assert np.allclose(list(g.joint[10].position), [0.010, -0.010])
        assert np.allclose(list(g.joint[10].effort), sent[9])  # the torque applied over [t_9, t_10)
        assert g.truth == [] and g.clock == []  # hardware has no ground truth and no /clock
        out = child.output()
        assert "hardware flexarm_sim.hardware.fake:FakeDriver" in out and "K = 50 samples" in out
    finally:
        g.close()


@pytest.mark.parametrize(
    ("params", "needle"),
    [
        ({"hardware": "no_such_package.driver:Driver"}, "hardware: cannot import"),
        ({"hardware": "flexarm_sim.hardware.interface:Sample"}, "is not a HardwareInterface subclass"),
        ({"hardware": "flexarm_sim.hardware.fake"}, "hardware: expected"),
        ({"hardware": "/nowhere/driver.py:Driver"}, "hardware: no driver file"),
        ({"hardware_params": "/nowhere/params.yaml"}, "hardware_params: cannot read"),
        ({"duration": -1.0}, "duration:"),
        ({"hardwre": "sim"}, "hardwre:"),
    ],
)
def test_a_driver_that_cannot_run_ends_with_exit_2_naming_it(spawn: Any, params: dict, needle: str) -> None:
    child = spawn(driver_argv(_pt.unique_ns(), **params))
    rc = _pt.wait_exit(child, 30.0)
    out = child.output()
    assert rc == 2, out
    assert needle in out and "Traceback" not in out, out


def test_the_simulator_s_bad_parameters_name_their_key(spawn: Any, tmp_path: Path) -> None:
    """hardware: sim hands hardware_params to the simulator's own check: the key is named."""
    hw = tmp_path / "sim.yaml"
    hw.write_text("collision_link: 1\ncollision_position: 0.9\n")
    child = spawn(driver_argv(_pt.unique_ns(), hardware="sim", hardware_params=str(hw)))
    assert _pt.wait_exit(child, 30.0) == 2
    assert "hardware_params: collision_position:" in child.output(), child.output()

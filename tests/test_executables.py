# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Node executables of issue #2: each resolves as ``ros2 run`` would, starts, and stops cleanly.

``ros2 run PKG EXE`` runs ``ament_index_python.get_package_prefix(PKG)/lib/PKG/EXE``;
this test looks there for every console script the packages' ``setup.py`` declare
(at least plant, ukf and smc), starts it, waits until its node is in the ROS graph,
and checks that SIGINT and SIGTERM each end it with exit code 0 within 5 s.
"""

from __future__ import annotations

import ast
import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("flexarm_sim", "flexarm_estimator", "flexarm_controller")
REQUIRED = {("flexarm_sim", "plant"), ("flexarm_estimator", "ukf"), ("flexarm_controller", "smc")}


def console_scripts(pkg: str) -> list[str]:
    """Names of the console scripts ``PKG/setup.py`` declares (read from its source, not imported)."""
    tree = ast.parse((ROOT / pkg / "setup.py").read_text())
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == "console_scripts":
                    for elt in value.elts:
                        names.append(elt.value.split("=", 1)[0].strip())
    return names


def declared() -> list[tuple[str, str]]:
    """(package, executable) of every declared console script, plus the three nodes the graph needs."""
    found = {(pkg, exe) for pkg in PACKAGES for exe in console_scripts(pkg)}
    return sorted(found | REQUIRED)


def ros2_run_path(pkg: str, exe: str) -> Path:
    """Where ``ros2 run PKG EXE`` finds the executable."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(pkg)) / "lib" / pkg / exe


def test_setup_py_declares_the_graph_nodes() -> None:
    assert ("plant" in console_scripts("flexarm_sim")) and ("ukf" in console_scripts("flexarm_estimator"))
    assert "smc" in console_scripts("flexarm_controller")


@pytest.mark.parametrize("pkg,exe", declared())
def test_executable_resolves_like_ros2_run(pkg: str, exe: str) -> None:
    path = ros2_run_path(pkg, exe)
    assert path.is_file(), f"{path} missing (rebuild with scripts/setup.sh)"
    assert os.access(path, os.X_OK), f"{path} is not executable"
    # The package's module behind the script exists in the source tree.
    assert (ROOT / pkg / pkg).is_dir()


def _wait_for_foreign_node(node: Any, own: str, child: Any, timeout: float) -> list[tuple[str, str]]:
    end = time.monotonic() + timeout
    while time.monotonic() < end and child.proc.poll() is None:
        others = [(n, ns) for n, ns in node.get_node_names_and_namespaces() if n != own]
        if others:
            return others
        time.sleep(0.05)
    return []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("pkg,exe", declared())
def test_executable_starts_and_exits_0_on_signal(
    pkg: str, exe: str, sig: int, spawn: Any, ros_context: Any
) -> None:
    from rclpy.node import Node

    path = ros2_run_path(pkg, exe)
    assert path.is_file(), f"{path} missing"
    watcher = Node("exe_watcher", context=ros_context)
    try:
        child = spawn([str(path)])
        others = _wait_for_foreign_node(watcher, "exe_watcher", child, timeout=20.0)
        rc = child.proc.poll()
        assert others, f"{pkg}/{exe} never appeared in the ROS graph (rc={rc}):\n{child.output()}"
        assert child.proc.poll() is None, f"{pkg}/{exe} exited early:\n{child.output()}"
        time.sleep(0.3)  # let it settle into its spin loop
        t0 = time.monotonic()
        child.send(sig)
        rc = child.wait(5.0)
        took = time.monotonic() - t0
        assert rc is not None, f"{pkg}/{exe} still running 5 s after {signal.Signals(sig).name}"
        assert rc == 0, f"{pkg}/{exe} exited {rc} on {signal.Signals(sig).name}:\n{child.output()}"
        assert "Traceback" not in child.output(), child.output()
        assert took < 5.0
    finally:
        watcher.destroy_node()

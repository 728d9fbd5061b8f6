# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Node executables of issue #2: each resolves as ``ros2 run`` would, starts, and stops cleanly.

``ros2 run PKG EXE`` runs ``ament_index_python.get_package_prefix(PKG)/lib/PKG/EXE``;
this test looks there for every console script the packages' ``setup.py`` declare
(at least plant, ukf and smc), starts it, waits until its node is in the ROS graph
and the process is idle (constructed, spinning), and checks that SIGINT and SIGTERM
each end it with exit code 0 within 5 s and without a traceback.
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


def _wait_for_nodes(node: Any, namespaces: set[str], children: list[Any], timeout: float) -> set[str]:
    """Wait until a node shows up in each of ``namespaces``; return the namespaces seen."""
    end = time.monotonic() + timeout
    seen: set[str] = set()
    while time.monotonic() < end and all(c.proc.poll() is None for c in children):
        seen = {ns for _, ns in node.get_node_names_and_namespaces()} & namespaces
        if seen == namespaces:
            break
        time.sleep(0.05)
    return seen


def _wait_idle(pid: int, timeout: float, window: float = 0.5, busy: float = 0.1) -> bool:
    """Wait until process ``pid`` used less than ``busy`` of a CPU over ``window`` s (done constructing)."""
    import psutil

    proc = psutil.Process(pid)
    end = time.monotonic() + timeout
    last = sum(proc.cpu_times()[:2])
    while time.monotonic() < end:
        time.sleep(window)
        now = sum(proc.cpu_times()[:2])
        if now - last < busy * window:
            return True
        last = now
    return False


@pytest.mark.parametrize("pkg,exe", declared())
def test_executable_starts_and_exits_0_on_sigint_and_sigterm(
    pkg: str, exe: str, spawn: Any, ros_context: Any
) -> None:
    """Three instances (own namespaces) start together: SIGINT, SIGTERM, and SIGINT twice.

    The third is a launcher's child when the launcher is SIGKILLed: the kernel's parent-death
    SIGINT, and another while the first is handled (measured: tracebacks, and an abort in a C++
    destructor, until SIGINT stopped raising KeyboardInterrupt; node_process.init_with_stop_handlers).
    """
    import uuid

    from rclpy.node import Node

    path = ros2_run_path(pkg, exe)
    assert path.is_file(), f"{path} missing"
    tag = uuid.uuid4().hex[:6]
    sigs = {
        f"/exe_{tag}_int": (signal.SIGINT,),
        f"/exe_{tag}_term": (signal.SIGTERM,),
        f"/exe_{tag}_twice": (signal.SIGINT, signal.SIGINT),
    }
    watcher = Node("exe_watcher", namespace=f"/exe_{tag}_watch", context=ros_context)
    try:
        children = {ns: spawn([str(path), "--ros-args", "-r", f"__ns:={ns}"]) for ns in sigs}
        seen = _wait_for_nodes(watcher, set(sigs), list(children.values()), timeout=30.0)
        for ns, child in children.items():
            rc = child.proc.poll()
            assert ns in seen, f"{pkg}/{exe} never appeared in the ROS graph (rc={rc}):\n{child.output()}"
            assert rc is None, f"{pkg}/{exe} exited early ({rc}):\n{child.output()}"
        # "Started": in the graph and idle in its spin loop (a node may compute for a while after
        # its rcl node exists, e.g. a controller design).
        for child in children.values():
            assert _wait_idle(child.pid, 30.0), f"{pkg}/{exe} never went idle:\n{child.output()}"
        t0 = time.monotonic()
        for ns, child in children.items():
            child.send(sigs[ns][0])
        time.sleep(0.05)  # the first is being handled: the nodes are stopping
        for ns, child in children.items():
            for sig in sigs[ns][1:]:
                child.send(sig)
        for ns, child in children.items():
            name = " + ".join(signal.Signals(s).name for s in sigs[ns])
            rc = child.wait(max(0.1, 5.0 - (time.monotonic() - t0)))
            out = child.output()
            assert rc is not None, f"{pkg}/{exe} still running 5 s after {name}"
            assert rc == 0, f"{pkg}/{exe} exited {rc} on {name}:\n{out}"
            assert "Traceback" not in out, out
    finally:
        watcher.destroy_node()

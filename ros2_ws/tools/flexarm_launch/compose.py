# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Run several flexarm nodes in one process on one executor (``flexarm launch --compose``).

Usage: ``python -m flexarm_launch.compose plant,ukf,smc --ros-args --params-file F -r __ns:=/flexarm``.
The node objects are the same classes the separate executables run; only the
process boundary goes away (no DDS hop between processes, one executor). A node that refuses
a parameter (its ParameterError / ConfigError names the key) ends the process with exit code 2
and that message, not a traceback (``flexarm launch`` checks the parameters before it starts
anything anyway, :mod:`flexarm_launch.preflight`).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any

from flexarm_sim.node_process import run_nodes

from flexarm_sim import exit_codes

#: node name -> (module, class) of the node object each executable runs.
NODE_CLASSES = {
    "plant": ("flexarm_sim.plant_node", "PlantNode"),
    "ukf": ("flexarm_estimator.ukf_node", "UkfNode"),
    "smc": ("flexarm_controller.smc_node", "SmcNode"),
}


def factory(name: str) -> Callable[[], Any]:
    """Return a zero-argument constructor of the node ``name``."""
    if name not in NODE_CLASSES:
        raise SystemExit(f"compose: unknown node {name!r} (known: {', '.join(NODE_CLASSES)})")
    module, cls = NODE_CLASSES[name]
    return getattr(importlib.import_module(module), cls)


def main(argv: list[str] | None = None) -> int:
    """Entry point: first argument is a comma-separated node list, the rest go to rclpy."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0].startswith("-"):
        print("usage: python -m flexarm_launch.compose plant,ukf,smc [--ros-args ...]", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    names = [n for n in argv[0].split(",") if n]
    try:
        return run_nodes([factory(n) for n in names], args=argv[1:])
    except ValueError as exc:  # ParameterError / ConfigError of a node: the message names the key
        if getattr(exc, "key", None) is None:
            raise
        print(f"compose: bad parameter: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER


if __name__ == "__main__":
    sys.exit(main())

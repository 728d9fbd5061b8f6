# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm`` command line: every subcommand (launch, run, campaign, identify, calibrate, params, ...)."""

from __future__ import annotations

import argparse
import sys

from flexarm_launch import bag_calibration, campaign, identify, launch, params, runner
from flexarm_sim import exit_codes


def _forward(module: str, argv: list[str]) -> int:
    import importlib

    return int(importlib.import_module(module).main(argv) or 0)


FORWARDED = {
    "replay": ("flexarm_tools.replay", "publish a recorded bag's messages with their timing"),
    "plot": ("flexarm_tools.plot", "write the paper's Figures 5-7 and summary.json from a bag"),
    "info": ("flexarm_tools.info", "topics, types, counts and duration of a bag"),
    "record": ("flexarm_tools.recorder", "record the contract topics to a rosbag2 MCAP bag"),
    "container": (
        "flexarm_launch.container",
        "the loop container: read -> ukf -> smc -> write in one thread",
    ),
}


def main(argv: list[str] | None = None) -> int:
    """Dispatch a subcommand; return its exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in FORWARDED:
        return _forward(FORWARDED[argv[0]][0], argv[1:])
    parser = argparse.ArgumentParser(prog="flexarm", description="flexarm: flexible two-link arm node graph")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    launch.add_parser(sub)
    runner.add_parser(sub)
    campaign.add_parser(sub)
    params.add_parser(sub)
    identify.add_parser(sub)
    bag_calibration.add_parser(sub)
    for name, (_, helptext) in FORWARDED.items():
        sub.add_parser(name, help=helptext, add_help=False)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return exit_codes.BAD_PARAMETER
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Process exit codes of every flexarm executable (nodes, launcher, tools), named once.

| code | name | who, when |
| --- | --- | --- |
| 0 | ``OK`` | a clean end (the run completed, or SIGINT/SIGTERM to a node) |
| 1 | ``FAILURE`` | a node or tool failed (simulation error, unreadable input) |
| 2 | ``BAD_PARAMETER`` | a parameter, scenario/campaign key or argument refused (named); nothing ran |
| 3 | ``PLANT_COMMAND_TIMEOUT`` | plant, lockstep: no ``torque_command`` within ``command_timeout`` |
| 4 | ``PLANT_OUT_OF_RANGE`` | plant: its range check stopped the run (``deflection_limit``, non-finite) |
| 3 | ``LAUNCH_NODE_DIED`` | ``flexarm launch``: a node died during the run |
| 4 | ``LAUNCH_GRAPH_NOT_READY`` | ``flexarm launch``: the graph did not match, or the plant did not start |
| 5 | ``LAUNCH_SHUTDOWN_ERROR`` | ``flexarm launch``: a node exited non-zero at shutdown |
| 6 | ``RANGE_STOP`` | ``flexarm launch`` / ``run``: the plant's range check ended the run |
| 130 | ``INTERRUPTED`` | launcher and tools: SIGINT (128 + 2), after a clean stop |
| 143 | ``TERMINATED`` | launcher: SIGTERM (128 + 15), after a clean stop |

The plant's 3 and 4 and the launcher's are distinct executables' codes (the launcher turns the
plant's 4 into its 6).
"""

from __future__ import annotations

OK = 0
FAILURE = 1
BAD_PARAMETER = 2
PLANT_COMMAND_TIMEOUT = 3
PLANT_OUT_OF_RANGE = 4
LAUNCH_NODE_DIED = 3
LAUNCH_GRAPH_NOT_READY = 4
LAUNCH_SHUTDOWN_ERROR = 5
RANGE_STOP = 6
INTERRUPTED = 130
TERMINATED = 143


def of_signal(signum: int) -> int:
    """Exit code after a clean stop on signal ``signum`` (128 + the signal, the shell's convention)."""
    return 128 + int(signum)

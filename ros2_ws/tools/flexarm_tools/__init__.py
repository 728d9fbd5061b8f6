# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Tools of the flexarm launcher: MCAP bag recorder, reader, info, plots and replay.

Pure modules (no rclpy import at module level): :mod:`flexarm_tools.msgdefs`,
:mod:`flexarm_tools.bagwriter`, :mod:`flexarm_tools.bag`, :mod:`flexarm_tools.info`,
:mod:`flexarm_tools.plot`, :mod:`flexarm_tools.contract`. ROS adapters:
:mod:`flexarm_tools.recorder`, :mod:`flexarm_tools.replay`.
"""

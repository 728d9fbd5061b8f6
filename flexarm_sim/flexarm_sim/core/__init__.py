# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Pure core of flexarm_sim: plain numpy/scipy, no rclpy import."""

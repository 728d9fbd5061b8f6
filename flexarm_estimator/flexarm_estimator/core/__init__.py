# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Pure core of flexarm_estimator: plain numpy/scipy, no rclpy import."""

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""UKF state estimator and collision detectors for the flexible two-link arm."""

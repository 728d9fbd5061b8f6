# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Sliding-mode tip controller, reference trajectory and suspend control."""

# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Plant model (assumed-modes flexible two-link arm) and the simulator node."""

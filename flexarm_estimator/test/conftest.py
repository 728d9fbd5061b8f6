# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Fixtures of the estimator tests."""

from __future__ import annotations

import pytest
from estimator_helpers import make_model


@pytest.fixture(scope="session")
def model():
    """FlexArmModel of flexarm_sim with N = 2 (n = 12)."""
    return make_model(2)

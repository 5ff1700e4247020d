"""Shared inputs for the estimation tests: the synthetic pass of synthetic_pass.py (simulated passes: the
session's ``sim`` fixture, test/conftest.py)."""

from __future__ import annotations

import pytest
from support.synthetic_pass import make_synthetic


@pytest.fixture(scope="session")
def synthetic():
    return make_synthetic()

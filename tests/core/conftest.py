"""Fixtures of the core tests: governed systems with real invariant sets, computed once."""

from __future__ import annotations

import pytest
from core_governed_systems import GovernedSystem, linear_system_data, quadratic_system_data


@pytest.fixture(scope="session")
def quadratic_system() -> GovernedSystem:
    """Degree-2 lift of z = [x0, x1, v] under x0 * x1 <= 1 and a box (see core_governed_systems)."""
    return quadratic_system_data()


@pytest.fixture(scope="session")
def linear_system() -> GovernedSystem:
    """Degree-1 lift of z = [x0, x1, v] under box constraints."""
    return linear_system_data()

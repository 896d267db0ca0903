"""Shared flights of the plant tests: short governed paper-b and paper-c on the built-in plants."""

from __future__ import annotations

import pytest
from plants_helpers import fly_short

from refgov.flight.simulation import SimulationResult


@pytest.fixture(scope="session")
def short_flights(default_design) -> dict[tuple[str, str], SimulationResult]:  # noqa: ANN001
    """Governed paper-b and paper-c, 3 s, on the design and nonlinear plants (RotorPy separately)."""
    return {
        (plant, sc): fly_short(plant, sc, default_design)
        for plant in ("design", "nonlinear")
        for sc in ("paper-b", "paper-c")
    }

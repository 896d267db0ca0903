"""A campaign flight is checked like ``refgov simulate``'s before it flies, and a flight whose
state stops being finite is an error row, never a row of no violations."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from refgov.jobs.campaign import CampaignSpec
from refgov.jobs.campaign.flight import flight_row


def _flight(**case_changes: object):  # noqa: ANN202
    spec = CampaignSpec.from_mapping({"count": 1, "seed": 3, "duration_s": 1.0, "designs": ["none"]})
    flight = spec.flights()[0]
    return dataclasses.replace(flight, case=dataclasses.replace(flight.case, **case_changes))


def test_a_start_beyond_the_physical_limits_is_an_error_row() -> None:
    row = flight_row(_flight(offset=(1e308, 0.0)), None)
    assert row["error"].startswith("ConfigError: 'scenario.start_offset' x = 1e+308 m"), row["error"]
    assert math.isnan(row["max_excess"]) and math.isnan(row["samples"])


def test_a_start_just_inside_flies() -> None:
    row = flight_row(_flight(offset=(5.0, 0.0)), None)
    assert row["error"] == "" and row["samples"] == 100


def test_a_state_that_stops_being_finite_is_an_error_row(monkeypatch: pytest.MonkeyPatch) -> None:
    from refgov.flight import compiled as fast

    real = fast.fly_design

    def broken(*args: object, **kwargs: object):  # noqa: ANN202
        result = real(*args, **kwargs)
        result.s[40:] = np.nan  # as an overflow would leave it
        return result

    monkeypatch.setattr(fast, "fly_design", broken)
    row = flight_row(_flight(), None)
    assert row["error"] == "RefgovError: The flight's state stopped being finite at t = 0.4 s."
    assert math.isnan(row["max_excess"])

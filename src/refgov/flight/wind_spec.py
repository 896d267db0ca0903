"""The wind spec strings, re-exported from :mod:`refgov.quadrotor.wind_spec`.

The parser and its checks live in the quadrotor layer since issue 22, so that the wind a flight
flies and the wind a robust design is computed for (:class:`refgov.quadrotor.disturbance.DisturbanceSpec`)
are one :class:`WindSpec`; this module keeps every ``refgov.flight.wind_spec`` import working.
"""

from __future__ import annotations

from refgov.quadrotor.wind_spec import (
    DRYDEN_DEFAULT_AIRSPEED_MPS,
    DRYDEN_DEFAULT_ALTITUDE_M,
    ROTORPY_NATIVE_KINDS,
    STEP_HOLD_RANGE_S,
    VALID_WIND_FORMS,
    WIND_KINDS,
    WindSpec,
)

__all__ = [
    "WIND_KINDS",
    "ROTORPY_NATIVE_KINDS",
    "VALID_WIND_FORMS",
    "WindSpec",
    "DRYDEN_DEFAULT_ALTITUDE_M",
    "DRYDEN_DEFAULT_AIRSPEED_MPS",
    "STEP_HOLD_RANGE_S",
]

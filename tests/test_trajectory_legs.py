"""Waypoints flown leg by leg at rest at every waypoint (refgov.quadrotor.legs.RestToRestPath)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.quadrotor.legs import (
    PEAK_ACCELERATION_FACTOR,
    PEAK_SPEED_FACTOR,
    RestToRestPath,
    rest_to_rest_durations,
)
from refgov.quadrotor.paths import MinimumSnapPath
from refgov.quadrotor.trajectory_config import trajectory_from_mapping

SQUARE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]])
ZIGZAG = np.array([[0.0, 0.0], [3.0, 1.0], [1.0, 2.5], [5.0, 6.0]])


def test_the_peak_factors_are_the_polynomials_own() -> None:
    """max s' and max |s''| of s = 126 u^5 - ... + 70 u^9, sampled on [0, 1] (rtol 1e-9)."""
    path = RestToRestPath([[0.0, 0.0], [1.0, 0.0]], [0.0, 1.0])
    u = np.linspace(0.0, 1.0, 2_000_001)
    f = path.flat(u[:-1])
    assert f.d1[:, 0].max() == pytest.approx(PEAK_SPEED_FACTOR, rel=1e-9)
    assert np.abs(f.d2[:, 0]).max() == pytest.approx(PEAK_ACCELERATION_FACTOR, rel=1e-9)
    assert PEAK_ACCELERATION_FACTOR == pytest.approx(9.372, abs=5e-4)


def test_one_leg_is_the_minimum_snap_path_of_two_points() -> None:
    """A single rest-to-rest segment: the same polynomial as the minimum-snap solve."""
    a, b = [0.5, -1.0], [3.0, 2.0]
    legs, snap = RestToRestPath([a, b], [1.0, 4.0]), MinimumSnapPath([a, b], [1.0, 4.0])
    t = np.linspace(0.0, 5.0, 1001)
    for k in range(5):
        np.testing.assert_allclose(legs.flat(t).derivative(k), snap.flat(t).derivative(k),
                                   rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("points", [SQUARE, ZIGZAG], ids=["square", "zigzag"])
def test_rest_at_every_waypoint_and_straight_legs(points: np.ndarray) -> None:
    path = RestToRestPath.from_limits(points, 2.0, 1.5)
    at = path.flat(path.times)
    np.testing.assert_allclose(at.pos, points, rtol=0, atol=1e-12)
    for k in range(1, 5):  # at rest: every derivative 0 at each waypoint
        np.testing.assert_allclose(at.derivative(k), 0.0, rtol=0, atol=1e-9)
    # each sample lies on its leg's segment
    t = np.linspace(path.times[0], path.end_time, 20001)
    pos = path.flat(t).pos
    seg = np.clip(np.searchsorted(path.times, t, side="right") - 1, 0, len(points) - 2)
    a, b = points[seg], points[seg + 1]
    d = b - a
    along = np.sum((pos - a) * d, axis=1) / np.sum(d * d, axis=1)
    assert along.min() >= -1e-12 and along.max() <= 1.0 + 1e-12
    off = np.abs(d[:, 0] * (pos - a)[:, 1] - d[:, 1] * (pos - a)[:, 0]) / np.hypot(*d.T)
    assert off.max() <= 1e-12
    # held at the ends
    np.testing.assert_allclose(path.flat([-1.0, path.end_time + 5.0]).pos, points[[0, -1]], rtol=0, atol=0)


def test_the_timing_keeps_the_speed_and_the_acceleration_and_reaches_one() -> None:
    """T = max(315/128 L / v, sqrt(9.372 L / a)): long legs are set by v, short ones by a."""
    points = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 0.5], [10.0, 3.0]])
    v, a = 2.0, 1.0
    L = np.array([10.0, 0.5, 2.5])
    T = rest_to_rest_durations(points, v, a)
    np.testing.assert_allclose(T, np.maximum(315 / 128 * L / v, np.sqrt(PEAK_ACCELERATION_FACTOR * L / a)),
                               rtol=1e-15, atol=0.0)
    path = RestToRestPath.from_limits(points, v, a)
    for i in range(3):
        t = np.linspace(path.times[i], path.times[i + 1], 200001)[:-1]
        f = path.flat(t)
        speed, accel = np.hypot(*f.d1.T).max(), np.hypot(*f.d2.T).max()
        assert speed <= v * (1 + 1e-9) and accel <= a * (1 + 1e-9)
        assert max(speed / v, accel / a) == pytest.approx(1.0, rel=1e-6)  # one of them is reached
    assert rest_to_rest_durations(points, v, None) == pytest.approx(315 / 128 * L / v, rel=1e-15)


@pytest.mark.parametrize(("speed", "accel", "match"), [
    (0.0, None, "cruise_speed_mps"), (-1.0, None, "cruise_speed_mps"), (math.nan, None, "cruise_speed_mps"),
    (1.0, 0.0, "accel_max_mps2"), (1.0, math.inf, "accel_max_mps2"), (1.0, "x", "accel_max_mps2"),
])
def test_bad_limits_are_refused(speed: float, accel: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        RestToRestPath.from_limits(SQUARE, speed, accel)  # type: ignore[arg-type]


def test_the_config_table_builds_each_path() -> None:
    base = {"kind": "waypoints", "points": SQUARE.tolist()}
    stop = trajectory_from_mapping({**base, "stop_at_waypoints": True, "cruise_speed_mps": 2.0,
                                    "accel_max_mps2": 2.0})
    assert isinstance(stop, RestToRestPath)
    np.testing.assert_allclose(stop.durations, 315 / 128 * 4.0 / 2.0, rtol=1e-15)  # v binds: 4.92 s
    timed = trajectory_from_mapping({**base, "stop_at_waypoints": True, "times": [0, 3, 6, 9, 12]})
    assert isinstance(timed, RestToRestPath) and timed.end_time == 12.0
    old = trajectory_from_mapping({**base, "speed": 2.0})
    new = trajectory_from_mapping({**base, "cruise_speed_mps": 2.0, "stop_at_waypoints": False})
    assert isinstance(old, MinimumSnapPath) and isinstance(new, MinimumSnapPath)
    np.testing.assert_array_equal(old.times, new.times)
    # the minimum-snap path through the corners leaves the square; the legs do not
    t = np.linspace(0.0, old.end_time, 5001)
    assert old.flat(t).pos.max() > 4.5 and old.flat(t).pos.min() < -0.5
    t = np.linspace(0.0, stop.end_time, 5001)
    assert stop.flat(t).pos.max() <= 4.0 + 1e-12 and stop.flat(t).pos.min() >= -1e-12

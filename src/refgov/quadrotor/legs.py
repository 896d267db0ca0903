"""Waypoints flown leg by leg, at rest at every waypoint: :class:`RestToRestPath`.

A :class:`~refgov.quadrotor.paths.MinimumSnapPath` flies through its waypoints without stopping,
so between corners it rounds them off and overshoots (the corners of a square flown at fixed
times make a loop well outside the square). Here every leg is the straight line from ``P_i`` to
``P_(i+1)``, flown rest to rest:

``p(t) = P_i + (P_(i+1) - P_i) s(tau)``, ``tau = (t - t_i) / T_i`` in [0, 1],

with ``s(tau) = 126 tau^5 - 420 tau^6 + 540 tau^7 - 315 tau^8 + 70 tau^9``, the degree-9
polynomial from 0 to 1 whose 1st to 4th derivatives are 0 at both ends (so the path is four times
continuously differentiable, as the feedforward of Eqs. (22), (30) needs; it is also the
minimum-snap path of one segment at rest at both ends, :class:`MinimumSnapPath` with two
points). The path stays on the segments: it never leaves the waypoints' convex hull.

**Times from limits** (:func:`rest_to_rest_durations`). On a leg of length ``L`` flown in ``T``
the speed is ``L s'(tau) / T`` and the acceleration ``L s''(tau) / T^2``, with the peaks
``max s' = s'(1/2) = 315/128`` and ``max |s''| = 2520 (3/14)^3 / sqrt(7) = 9.372`` (at
``tau (1 - tau) = 3/14``). The shortest leg that keeps both a cruise speed ``v`` and an
acceleration limit ``a`` takes

``T = max(315/128 L / v, sqrt(9.372 L / a))``

(without ``a``, the first term alone). The reference then never exceeds ``v`` nor ``a``, and
reaches one of them on every leg.

With spatial points ``[x, y, z]`` the legs are straight lines in space, ``L`` their length in
space, and ``v``, ``a`` bound the speed and the acceleration in space; ``flat(t)`` is the
planar part and ``vertical(t)`` the altitude.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.flat_output import FlatOutput, _finite, _SpatialPath, segment_lengths
from refgov.quadrotor.paths import _hold_outside, as_waypoint_times, as_waypoints

__all__ = ["RestToRestPath", "rest_to_rest_durations", "PEAK_SPEED_FACTOR", "PEAK_ACCELERATION_FACTOR"]

#: Coefficients of ``s(tau)`` in powers ``tau^0 .. tau^9``.
_S = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0])
#: ``max s'(tau) = s'(1/2) = 630 / 2^8``: the peak speed of a leg is this times ``L / T``.
PEAK_SPEED_FACTOR: float = 315.0 / 128.0
#: ``max |s''(tau)|``, at ``tau (1 - tau) = 3/14``: the peak acceleration is this times ``L / T^2``.
PEAK_ACCELERATION_FACTOR: float = 2520.0 * (3.0 / 14.0) ** 3 / math.sqrt(7.0)


def rest_to_rest_durations(points: np.ndarray, cruise_speed: float,
                           accel_max: float | None = None) -> np.ndarray:
    """Leg durations that keep a cruise speed and an acceleration limit (module docstring).

    Parameters
    ----------
    points : ndarray, shape (n, 2) or (n, 3)
        Waypoints, m.
    cruise_speed : float
        The largest speed of the reference on every leg, m/s (> 0).
    accel_max : float, optional
        The largest acceleration of the reference, m/s^2 (> 0); None: the speed alone sets the
        times.

    Returns
    -------
    ndarray, shape (n - 1,)
        ``T_i = max(PEAK_SPEED_FACTOR L_i / v, sqrt(PEAK_ACCELERATION_FACTOR L_i / a))``, s.

    Raises
    ------
    ConfigError
        When a limit is not a positive finite number.
    """
    v = _finite("cruise_speed_mps", cruise_speed)
    if v <= 0.0:
        raise ConfigError(f"'cruise_speed_mps' must be positive, got {v!r} m/s.")
    lengths = segment_lengths(points)
    durations = PEAK_SPEED_FACTOR * lengths / v
    if accel_max is not None:
        a = _finite("accel_max_mps2", accel_max)
        if a <= 0.0:
            raise ConfigError(f"'accel_max_mps2' must be positive, got {a!r} m/s^2.")
        durations = np.maximum(durations, np.sqrt(PEAK_ACCELERATION_FACTOR * lengths / a))
    return durations


@dataclasses.dataclass(frozen=True, eq=False)
class RestToRestPath(_SpatialPath):
    """Straight legs between waypoints, at rest at each one (module docstring).

    Parameters
    ----------
    points : array_like, shape (M + 1, 2) or (M + 1, 3)
        Waypoints ``[x, y]`` or ``[x, y, z]``, m; at least 2, no two consecutive ones equal.
    times : array_like, shape (M + 1,)
        When each waypoint is reached (and the drone is at rest there), s: strictly increasing,
        the first >= 0 (the drone waits at ``P_0`` until ``times[0]``).

    See Also
    --------
    from_limits : the times from a cruise speed and an acceleration limit.
    """

    points: np.ndarray
    times: np.ndarray

    def __post_init__(self) -> None:
        points = as_waypoints(self.points, "points")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "times", as_waypoint_times(self.times, points.shape[0], "times"))
        object.__setattr__(self, "_columns", points.shape[1])

    @classmethod
    def from_limits(cls, points: object, cruise_speed: float, accel_max: float | None = None,
                    start_time: float = 0.0) -> RestToRestPath:
        """The path through ``points`` timed by :func:`rest_to_rest_durations`.

        ``start_time`` (s, >= 0) is when the drone leaves the first point.
        """
        pts = as_waypoints(points, "points")
        start = _finite("start_time", start_time)
        durations = rest_to_rest_durations(pts, cruise_speed, accel_max)
        return cls(pts, start + np.concatenate([[0.0], np.cumsum(durations)]))

    @property
    def durations(self) -> np.ndarray:
        """Leg durations ``T_i``, s, shape (M,)."""
        return np.diff(self.times)

    @property
    def end_time(self) -> float:
        """``t_M``, when the path reaches its last point, s."""
        return float(self.times[-1])

    def _full(self, t: np.ndarray) -> FlatOutput:
        """Every axis (2 or 3) at ``t`` (s)."""
        tf = t.reshape(-1)
        M = self.durations.size
        seg = np.clip(np.searchsorted(self.times, tf, side="right") - 1, 0, M - 1)
        T = self.durations[seg]
        tau = np.clip((tf - self.times[seg]) / T, 0.0, 1.0)
        legs = np.diff(self.points, axis=0)[seg]  # (n, axes)
        coef = _S
        values = []
        for k in range(5):
            s_k = np.polynomial.polynomial.polyval(tau, coef)
            values.append((self.points[seg] if k == 0 else 0.0) + legs * (s_k / T**k)[:, None])
            coef = np.polynomial.polynomial.polyder(coef)
        return _hold_outside(t, float(self.times[0]), self.end_time, self.points[0],
                             self.points[-1], values)

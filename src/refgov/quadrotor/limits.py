"""Physical limits on where and how fast a flight may start, derived from the vehicle.

A config file may put the drone anywhere (``[scenario] start_offset``) at any speed
(``start_velocity``). Numbers that parse are not always numbers that mean something: a start
1e308 m away overflows the controller's arithmetic, and a start at 10 km/s is no state a
quadrotor can be in. :func:`check_start` refuses both, and a reference that is not finite,
before anything flies (docs/input-limits.md gives the limits with the default vehicle's values).

**Top speed.** Holding its altitude, the drone's rotors give a horizontal acceleration of at most

    a_h = sqrt((4 T_max)^2 - (m g)^2) / m                            (all four rotors at T_max)

and the rotor drag of Eqs. (4)-(5) decelerates axis ``i`` by ``d_i (v_i - w_i)`` (``w`` the wind).
Along axis ``i`` the speed therefore obeys ``v_i' = a_i - d_i (v_i - w_i)`` with ``|a_i| <= a_h``,
and the interval ``|v_i| <= V_i = a_h / d_i + w_max`` is invariant: at ``v_i = V_i``,
``v_i' <= a_h - d_i (V_i - w_max) = 0`` (and symmetrically at ``-V_i``). A flight that starts
inside never leaves it, and one that starts outside starts faster than the vehicle can fly:
:func:`start_speed_limits` refuses it. Without drag on an axis (``d_i = 0``) nothing in the model
bounds the speed, and the limit is :data:`SPEED_CEILING_MPS`, the speed of sound, which no
rotorcraft approaches (its advancing blade tips would be supersonic long before).

**Reach.** From a start inside those speeds, the drone moves at most ``V_i T`` along axis ``i``
in a flight of ``T`` seconds, and the reference moves at most ``E_i = max_t |r_i(t) - r_i(0)|``.
A start offset ``|e_i| > V_i T + E_i`` is one from which the drone cannot reach its reference
before the flight ends, even flat out: :func:`start_offset_limits` refuses it (the flight would
be a dash at full tilt, and far enough out the controller's numbers overflow).

**The wind** may reach at most :data:`WIND_CEILING_MPS` along an axis (:func:`check_wind`): the
strongest gust measured at the Earth's surface.

**The reference.** It must be finite wherever it has not failed on purpose (a
:class:`~refgov.quadrotor.trajectories.FailingReference`), no faster than :data:`SPEED_CEILING_MPS` (no
rotorcraft follows it), and within :data:`MAX_POSITION_M` of the origin, where a double still
resolves positions to nanometres (its spacing at 1e7 m is 1.9e-9 m); a path 1e300 m out would
leave the controller subtracting numbers that agree in every digit.

These are checks of physical sense on the inputs, true of the paper's translational model with
the rotor limit; the linear design model itself does not saturate the tilt, so an ungoverned flight
on it may still exceed them later (that is what the governor is for).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.control import reference_feedforward
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = [
    "MAX_POSITION_M",
    "SPEED_CEILING_MPS",
    "WIND_CEILING_MPS",
    "check_wind",
    "check_start",
    "level_flight_acceleration",
    "reference_excursion",
    "start_offset_limits",
    "start_speed_limits",
]

#: Speed limit along an axis without rotor drag, and of any reference, m/s: the speed of sound
#: in air at 20 deg C.
SPEED_CEILING_MPS: float = 343.0
#: Farthest a reference may be from the origin, m (10,000 km: a quarter of the way round the Earth).
MAX_POSITION_M: float = 1e7
#: Strongest wind a flight may meet along an axis, m/s: the strongest gust measured at the Earth's
#: surface (113 m/s, Barrow Island, 1996, the WMO record).
WIND_CEILING_MPS: float = 113.0

_AXES = ("x", "y")


def level_flight_acceleration(params: QuadrotorParameters) -> float:
    """Largest horizontal acceleration with the altitude held, ``sqrt((4 T_max)^2 - (m g)^2) / m``, m/s^2.

    The thrust of four rotors at ``T_max``, its vertical part holding the weight ``m g``
    (``T_max > m g / 4`` is a parameter invariant, so the root is real and positive).
    """
    total = 4.0 * params.T_max
    weight = params.m * params.g
    return math.sqrt(total * total - weight * weight) / params.m


def start_speed_limits(params: QuadrotorParameters, wind_max: float = 0.0) -> tuple[float, float]:
    """Largest start speed ``(V_x, V_y)`` along each axis, m/s: ``a_h / d_i + wind_max``, at most
    :data:`SPEED_CEILING_MPS` + ``wind_max`` (see the module docstring)."""
    a_h = level_flight_acceleration(params)
    out = []
    for d in (params.d_x, params.d_y):
        top = a_h / d if d > 0.0 else math.inf
        out.append(min(top, SPEED_CEILING_MPS) + float(wind_max))
    return out[0], out[1]


def reference_excursion(reference_xy: np.ndarray) -> tuple[float, float]:
    """``E_i = max_k |r_i(t_k) - r_i(t_0)|`` over the finite samples of a reference ``(N, 2)``, m."""
    r = np.asarray(reference_xy, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):  # non-finite samples are left out below
        d = np.abs(r - r[0])
    d = np.where(np.isfinite(d), d, 0.0)
    return float(d[:, 0].max(initial=0.0)), float(d[:, 1].max(initial=0.0))


def start_offset_limits(
    params: QuadrotorParameters, reference_xy: np.ndarray, duration: float, wind_max: float = 0.0
) -> tuple[float, float]:
    """Largest start offset ``(L_x, L_y)`` from the reference, m: ``V_i T + E_i`` (module docstring)."""
    speeds = start_speed_limits(params, wind_max)
    excursion = reference_excursion(reference_xy)
    return (speeds[0] * duration + excursion[0], speeds[1] * duration + excursion[1])


def _fmt(value: float) -> str:
    return f"{value:.4g}"


def check_wind(wind_max: float, spec: str) -> float:
    """Refuse a wind whose largest speed along an axis (m/s) is not finite or exceeds
    :data:`WIND_CEILING_MPS`; return it.

    Raises
    ------
    ConfigError
        Naming the spec and the limit.
    """
    if not wind_max <= WIND_CEILING_MPS:  # also NaN
        raise ConfigError(f"The wind {spec!r} reaches {_fmt(wind_max)} m/s, beyond the "
                          f"{WIND_CEILING_MPS:g} m/s of the strongest gust ever measured "
                          "(docs/input-limits.md).")
    return wind_max


def check_start(
    params: QuadrotorParameters,
    trajectory: Any,
    s0: np.ndarray,
    duration: float,
    *,
    wind_max: float = 0.0,
    flat: Any = None,
) -> None:
    """Refuse a start that makes no physical sense, or a reference that is not finite.

    Parameters
    ----------
    params
        The vehicle.
    trajectory
        The reference (:class:`refgov.quadrotor.trajectories.Trajectory`); one that fails on purpose
        (a ``failure_time``) need only be finite before it fails.
    s0
        The start state ``[x, y, v_x, theta, q, v_y, phi, p]``.
    duration
        The flight's length, s.
    wind_max
        Largest wind speed along either axis during the flight, m/s.
    flat
        ``trajectory.flat(t)`` at the flight's samples ``t = k Ts``, when the caller has it
        (a campaign flight samples its trajectory once for this check and its loop).

    Raises
    ------
    ConfigError
        Naming ``scenario.start_velocity`` or ``scenario.start_offset`` and the limit it breaks,
        or the time at which the reference (or the nominal reference at the start) is not finite.
    """
    t = np.arange(max(int(round(duration / params.Ts)), 1)) * params.Ts
    # Huge trajectory parameters overflow here; the values are checked for finiteness below,
    # which is the one error the user sees.
    with np.errstate(over="ignore", invalid="ignore"):
        if flat is None or np.shape(flat.pos) != (t.size, 2):
            flat = trajectory.flat(t)
        ff = reference_feedforward(params, flat)
        pos = np.asarray(flat.pos, dtype=float)
        speed = np.hypot(*np.moveaxis(np.asarray(flat.d1, dtype=float), -1, 0))
        distance = np.hypot(pos[:, 0], pos[:, 1])
    fails = getattr(trajectory, "failure_time", None)
    live = t < fails if fails is not None else np.ones(t.shape, dtype=bool)
    finite = np.all(np.isfinite(pos), axis=-1) & np.all(np.isfinite(ff), axis=-1) & np.isfinite(speed)
    bad = np.flatnonzero(live & ~finite)
    if bad.size:
        raise ConfigError(f"The reference is not finite at t = {t[bad[0]]:.6g} s (its numbers are "
                          "too large to compute with); nothing can fly it.")
    far = np.flatnonzero(live & (distance > MAX_POSITION_M))
    if far.size:
        raise ConfigError(f"The reference is {_fmt(distance[far[0]])} m from the origin at t = "
                          f"{t[far[0]]:.6g} s, beyond the {MAX_POSITION_M:.0e} m within which refgov "
                          "computes positions (docs/input-limits.md).")
    fast = np.flatnonzero(live & (speed > SPEED_CEILING_MPS))
    if fast.size:
        raise ConfigError(f"The reference moves at {_fmt(speed[fast[0]])} m/s at t = "
                          f"{t[fast[0]]:.6g} s, faster than sound ({SPEED_CEILING_MPS:g} m/s): no "
                          "rotorcraft can follow it (docs/input-limits.md).")
    speeds = start_speed_limits(params, wind_max)
    for axis, v, limit in zip(_AXES, (s0[2], s0[5]), speeds):
        if not abs(v) <= limit:
            raise ConfigError(
                f"'scenario.start_velocity' v_{axis} = {_fmt(v)} m/s is faster than the "
                f"{_fmt(limit)} m/s the vehicle can fly along {axis} (its top speed from 4 T_max, "
                f"m and d_{axis}; docs/input-limits.md).")
    offsets = start_offset_limits(params, pos[live], duration, wind_max)
    for i, (axis, limit) in enumerate(zip(_AXES, offsets)):
        e = float(s0[i] - pos[0, i])
        if not abs(e) <= limit:
            raise ConfigError(
                f"'scenario.start_offset' {axis} = {_fmt(e)} m is farther from the reference than "
                f"the {_fmt(limit)} m the vehicle can cover along {axis} in the {_fmt(duration)} s "
                f"flight at its top speed (docs/input-limits.md).")

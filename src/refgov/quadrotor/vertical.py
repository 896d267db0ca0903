"""References that climb and descend: the vertical channel beside the planar reference.

A 3-D reference is a planar trajectory (``flat(t)``, what the planar design and the governor
use) plus an altitude ``z_c(t)`` with its derivatives (``vertical(t)``, a
:class:`~refgov.quadrotor.flat_output.VerticalOutput`), and says ``dimension = 3``. Here:

- :class:`ClimbSchedule`: an altitude whose climb rate changes smoothly between constant values;
- :class:`WithAltitude`: any planar trajectory flown with such a profile;
- :func:`helix`: the circle (or the ramped circle) climbing at a constant rate.

Waypoints and samples with a ``z`` (:mod:`refgov.quadrotor.paths`, :mod:`refgov.quadrotor.legs`)
are 3-D references too.

**What the thrust allows** (:func:`vertical_acceleration_limits`, :func:`check_vertical`). The
rigid body's vertical dynamics are ``m v_z' = (sum_i T_i) cos(tilt) - m g - m (R D R^T v)_z``;
the rotor drag ``D = diag(d_x, d_y, 0)`` acts in the rotor plane, so a steady climb or descent at
any rate needs the hover thrust: the climb *rate* costs nothing. Its *changes* do. With every
rotor thrust in the envelope ``[T_floor, T_max]`` (``T_floor = 0``, :data:`THRUST_FLOOR_N`), level
(``cos(tilt) = 1``, the most the rotors can give upward) and without torques, the vertical
acceleration is bounded by

    a_up   = n T_max / m - g            (every rotor at T_max)
    a_down = n T_floor / m - g = -g     (every rotor at the floor: free fall)

for ``n = 4`` rotors. A reference whose ``a_z(t)`` leaves ``[a_down, a_up]`` asks for more than any
controller can give: a climb rate reached faster than ``T_max`` can lift, or a descent entered
(or a climb stopped) faster than gravity pulls, which no thrust floor can hold back.
:func:`check_vertical` refuses it. It is a necessary condition only: tilt, torques and the
horizontal acceleration need thrust too, so a reference inside it may still break the envelope
(the vertical channel is not governed yet; docs/three-dimensions.md).

A change of climb rate by ``dv`` over ``T`` s (:class:`ClimbSchedule`) follows the rest-to-rest
polynomial ``s`` of :mod:`refgov.quadrotor.legs`, so its acceleration peaks at
``PEAK_SPEED_FACTOR |dv| / T`` (315/128 |dv| / T, at mid-change): the schedule's bounds are exact.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.flat_output import FlatOutput, Trajectory, VerticalOutput, _finite, is_spatial
from refgov.quadrotor.legs import _S, PEAK_SPEED_FACTOR
from refgov.quadrotor.limits import MAX_POSITION_M, SPEED_CEILING_MPS
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.trajectories import Circle, RampedCircle

__all__ = [
    "ClimbSchedule",
    "WithAltitude",
    "helix",
    "THRUST_FLOOR_N",
    "ROTORS",
    "vertical_acceleration_limits",
    "check_vertical",
]

#: The lower bound of every rotor's thrust in the envelope ``[0, T_max]``, N.
THRUST_FLOOR_N: float = 0.0
#: Rotors of the vehicle (Eq. 33's mixer).
ROTORS: int = 4
#: Points per sample interval at which a reference without closed-form bounds is checked.
CHECK_POINTS_PER_SAMPLE: int = 4

#: ``s`` (rest to rest from 0 to 1) and its integral and derivatives, powers ``u^0 ..``.
_S_INT = np.polynomial.polynomial.polyint(_S)
_S_DERIVS = tuple(np.polynomial.polynomial.polyder(_S, k) for k in range(4))  # s, s', s'', s'''


@dataclasses.dataclass(frozen=True)
class ClimbSchedule:
    """An altitude whose climb rate changes smoothly between constant rates.

    The climb rate is 0 before the first change; change ``i`` starts at ``times[i]`` and takes
    it from the rate before (0 for the first) to ``rates[i]`` over ``ramp`` s along the
    rest-to-rest polynomial ``s`` of :mod:`refgov.quadrotor.legs`:

    ``v_z(t) = sum_i (r_i - r_(i-1)) s(u_i)``, ``u_i = clip((t - t_i) / ramp, 0, 1)``,
    ``z_c(t) = z0 + sum_i (r_i - r_(i-1)) ramp S(u_i) (+ (t - t_i - ramp) past the change)``,

    with ``S`` the integral of ``s`` (``S(1) = 1/2``). ``s`` has zero 1st to 4th derivatives at
    both ends, so ``v_z`` is four times and ``z_c`` five times continuously differentiable. With
    ``ramp = 0`` every change is a step (``v_z`` jumps, ``a_z`` and above are 0).

    Parameters
    ----------
    z0 : float
        Altitude before the first change, m.
    times : sequence of float
        When each change starts, s; at least one, each at least ``ramp`` after the one before
        (the changes do not overlap), the first >= 0.
    rates : sequence of float
        The climb rate each change reaches, m/s (negative: descending).
    ramp : float
        Duration of every change, s (>= 0).
    """

    z0: float
    times: tuple[float, ...]
    rates: tuple[float, ...]
    ramp: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "z0", _finite("z0", self.z0))
        object.__setattr__(self, "ramp", _finite("ramp_duration", self.ramp))
        times = tuple(_finite(f"times[{i}]", t) for i, t in enumerate(self.times))
        rates = tuple(_finite(f"rates[{i}]", r) for i, r in enumerate(self.rates))
        if not times or len(times) != len(rates):
            raise ConfigError(f"A climb schedule needs one rate per change time, got {len(times)} "
                              f"times and {len(rates)} rates.")
        if self.ramp < 0.0:
            raise ConfigError(f"Trajectory parameter 'ramp_duration' must be >= 0, got {self.ramp!r}.")
        if times[0] < 0.0:
            raise ConfigError(f"A climb schedule's first change must start at t >= 0, got {times[0]!r}.")
        for i in range(1, len(times)):
            if times[i] < times[i - 1] + self.ramp or times[i] <= times[i - 1]:
                raise ConfigError(f"Climb-rate change {i} starts at t = {times[i]:g} s, before change "
                                  f"{i - 1} ends (t = {times[i - 1] + self.ramp:g} s).")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "rates", rates)

    @property
    def changes(self) -> np.ndarray:
        """``r_i - r_(i-1)`` of every change (``r_(-1) = 0``), m/s."""
        return np.diff(np.concatenate([[0.0], self.rates]))

    def vertical(self, t: float | np.ndarray) -> VerticalOutput:
        """``z_c`` and its four derivatives at ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        P = np.polynomial.polynomial.polyval
        T = self.ramp
        out = [np.full(t.shape, self.z0), np.zeros(t.shape), np.zeros(t.shape),
               np.zeros(t.shape), np.zeros(t.shape)]
        for t_i, dv in zip(self.times, self.changes):
            if T == 0.0:  # a step at t_i
                out[0] = out[0] + dv * np.maximum(t - t_i, 0.0)
                out[1] = out[1] + dv * (t >= t_i)
                continue
            u = np.clip((t - t_i) / T, 0.0, 1.0)
            inside = (t >= t_i) & (t < t_i + T)  # the one-sided (right) values at the ends
            out[0] = out[0] + dv * (T * P(u, _S_INT) + np.maximum(t - t_i - T, 0.0))
            out[1] = out[1] + dv * P(u, _S_DERIVS[0])
            for k in (1, 2, 3):
                out[k + 1] = out[k + 1] + np.where(inside, dv * P(u, _S_DERIVS[k]) / T**k, 0.0)
        return VerticalOutput(*out)

    def acceleration_range(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The exact extremes of ``a_z``: ``((a_min, t_min), (a_max, t_max))``, m/s^2 and s.

        A change by ``dv`` over ``ramp`` peaks at ``PEAK_SPEED_FACTOR dv / ramp`` at its middle;
        outside the changes ``a_z = 0``. With ``ramp = 0`` a nonzero change is a step: an infinite
        acceleration (``inf``) at its time.
        """
        lo, hi = (0.0, 0.0), (0.0, 0.0)
        for t_i, dv in zip(self.times, self.changes):
            if dv == 0.0:
                continue
            if self.ramp == 0.0:
                peak, at = math.copysign(math.inf, dv), t_i
            else:
                peak, at = PEAK_SPEED_FACTOR * dv / self.ramp, t_i + self.ramp / 2.0
            if peak > hi[0]:
                hi = (peak, at)
            if peak < lo[0]:
                lo = (peak, at)
        return lo, hi

    def change_at(self, t: float) -> str:
        """Which change is under way at ``t``, in words (for an error message)."""
        rates = (0.0, *self.rates)
        for i, t_i in enumerate(self.times):
            if t_i <= t <= t_i + self.ramp:
                return (f"the climb rate going from {rates[i]:g} to {rates[i + 1]:g} m/s in "
                        f"{self.ramp:g} s from t = {t_i:g} s")
        return "a change of climb rate"


@dataclasses.dataclass(frozen=True, eq=False)
class WithAltitude:
    """A planar trajectory flown with an altitude profile: a 3-D reference.

    Parameters
    ----------
    planar : Trajectory
        ``(x_c, y_c)``, what the planar design governs.
    profile : ClimbSchedule
        Or any object with ``vertical(t) -> VerticalOutput``: ``z_c``.
    """

    planar: Trajectory
    profile: Any

    dimension = 3

    def __post_init__(self) -> None:
        if not callable(getattr(self.planar, "flat", None)):
            raise ConfigError(f"WithAltitude needs a planar trajectory with flat(t), got {self.planar!r}.")
        if not callable(getattr(self.profile, "vertical", None)):
            raise ConfigError(f"WithAltitude needs a profile with vertical(t), got {self.profile!r}.")

    @property
    def center(self) -> tuple[float, float]:
        """The planar trajectory's ``center`` (the origin if it has none), m."""
        return tuple(getattr(self.planar, "center", (0.0, 0.0)))  # type: ignore[return-value]

    def flat(self, t: float | np.ndarray) -> FlatOutput:
        """The planar part at ``t`` (s); see :class:`~refgov.quadrotor.flat_output.Trajectory`."""
        return self.planar.flat(t)

    def vertical(self, t: float | np.ndarray) -> VerticalOutput:
        """``z_c`` and its derivatives at ``t`` (s)."""
        return self.profile.vertical(t)

    def acceleration_range(self) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The profile's exact ``a_z`` extremes, when it knows them (:meth:`ClimbSchedule.acceleration_range`)."""
        exact = getattr(self.profile, "acceleration_range", None)
        return exact() if callable(exact) else None

    def change_at(self, t: float) -> str:
        """What the profile does at ``t``, in words."""
        words = getattr(self.profile, "change_at", None)
        return words(t) if callable(words) else "the altitude profile"


def helix(radius: float, rate: float, climb_rate: float, center: tuple[float, float] = (0.0, 0.0),
          z0: float = 0.0, phase: float = 0.0, ramp_duration: float | None = None) -> WithAltitude:
    """The circle climbing at a constant rate: ``c + R [cos psi, sin psi]``, ``z0 + c_z t``.

    Without ``ramp_duration`` the angular rate and the climb rate hold from t = 0 (like
    :class:`~refgov.quadrotor.trajectories.Circle`: a start at rest steps onto them). With it,
    the angular rate ramps linearly from 0 to ``rate`` (:class:`RampedCircle`) and the climb rate
    smoothly from 0 to ``climb_rate`` (:class:`ClimbSchedule`, peak ``a_z = 315/128 c_z / T_r``)
    over ``ramp_duration`` s.

    Parameters
    ----------
    radius : float
        R, m (positive).
    rate : float
        Angular rate, rad/s.
    climb_rate : float
        ``c_z``, m/s (negative: a descending spiral).
    center : (float, float)
        m.
    z0 : float
        Altitude at t = 0, m.
    phase : float
        Angle at t = 0, rad.
    ramp_duration : float, optional
        T_r, s (positive).

    Returns
    -------
    WithAltitude
    """
    if ramp_duration is None:
        planar: Trajectory = Circle(radius, rate, center, phase)
        ramp = 0.0
    else:
        planar = RampedCircle(radius, 0.0, rate, ramp_duration, center, phase)
        ramp = planar.ramp_duration
    return WithAltitude(planar, ClimbSchedule(z0, (0.0,), (climb_rate,), ramp))


def vertical_acceleration_limits(params: QuadrotorParameters) -> tuple[float, float]:
    """``(a_down, a_up) = (n T_floor / m - g, n T_max / m - g)``, m/s^2 (module docstring)."""
    return (ROTORS * THRUST_FLOOR_N / params.m - params.g, ROTORS * params.T_max / params.m - params.g)


def check_vertical(params: QuadrotorParameters, trajectory: Any, duration: float) -> None:
    """Refuse a 3-D reference whose vertical acceleration no thrust in the envelope can give.

    Nothing is checked for a planar trajectory. The extremes of ``a_z`` over ``[0, duration]``
    are the profile's own (exact, :meth:`ClimbSchedule.acceleration_range`) or else sampled at
    :data:`CHECK_POINTS_PER_SAMPLE` points per ``Ts`` (waypoints, samples).

    Parameters
    ----------
    params : QuadrotorParameters
    trajectory : Trajectory
    duration : float
        The flight's length, s.

    Raises
    ------
    ConfigError
        One sentence naming the acceleration, when it is reached and the bound it passes
        (:func:`vertical_acceleration_limits`); or an altitude beyond
        :data:`refgov.quadrotor.limits.MAX_POSITION_M`, a climb rate beyond
        :data:`refgov.quadrotor.limits.SPEED_CEILING_MPS` (no physical reference).
    """
    if not is_spatial(trajectory):
        return
    n = max(2, int(math.ceil(duration / params.Ts * CHECK_POINTS_PER_SAMPLE)) + 1)
    t = np.linspace(0.0, duration, n)
    with np.errstate(over="ignore", invalid="ignore"):
        sampled = trajectory.vertical(t)
    # The physical sense of the altitude, as refgov.quadrotor.limits does for the planar path
    # (a failed stream is NaN on purpose and skipped).
    for values, ceiling, what, unit in ((sampled.pos, MAX_POSITION_M, "altitude", "m"),
                                        (sampled.d1, SPEED_CEILING_MPS, "climb rate", "m/s")):
        values = np.abs(np.asarray(values, dtype=float))
        beyond = np.flatnonzero(np.isinf(values) | (values > ceiling))
        if beyond.size:
            k = int(beyond[0])
            raise ConfigError(f"The reference's {what} reaches {values[k]:.4g} {unit} at t = {t[k]:.4g} s, "
                              f"beyond the {ceiling:g} {unit} refgov flies (docs/input-limits.md).")
    a_down, a_up = vertical_acceleration_limits(params)
    exact = getattr(trajectory, "acceleration_range", None)
    extremes = exact() if callable(exact) else None
    if extremes is not None:
        (lo, t_lo), (hi, t_hi) = extremes
        if t_lo > duration:
            lo = 0.0
        if t_hi > duration:
            hi = 0.0
    else:
        a = np.asarray(sampled.d2, dtype=float)
        finite = np.isfinite(a)  # a failed stream is NaN on purpose
        if not finite.any():
            return
        a = np.where(finite, a, 0.0)
        i_lo, i_hi = int(np.argmin(a)), int(np.argmax(a))
        (lo, t_lo), (hi, t_hi) = (float(a[i_lo]), float(t[i_lo])), (float(a[i_hi]), float(t[i_hi]))
    words = getattr(trajectory, "change_at", None)

    def what(at: float) -> str:
        return f" ({words(at)})" if callable(words) else ""

    if hi > a_up:
        raise ConfigError(
            f"The reference climbs harder than T_max can lift: a_z = {hi:.4g} m/s^2 at t = {t_hi:.4g} s"
            f"{what(t_hi)}, beyond the {a_up:.4g} m/s^2 of every rotor at T_max "
            f"({ROTORS} T_max / m - g, T_max = {params.T_max:g} N, m = {params.m:g} kg).")
    if lo < a_down:
        raise ConfigError(
            f"The reference descends faster than the thrust floor can hold: a_z = {lo:.4g} m/s^2 at "
            f"t = {t_lo:.4g} s{what(t_lo)}, below the {a_down:.4g} m/s^2 of every rotor at its floor "
            f"({ROTORS} T_floor / m - g, T_floor = {THRUST_FLOOR_N:g} N: faster than free fall).")

"""Planar reference trajectories with exact derivatives up to the 4th (snap).

The tracking references r2 (Eq. 22) and r1 (Eq. 30) need ``x_c, y_c`` and their first four time
derivatives; every trajectory here gives them in closed form (no finite differences).

A trajectory is any object with ``flat(t) -> FlatOutput`` (:class:`Trajectory`). Closed curves
(:class:`Circle`, :class:`RampedCircle`, :class:`Lemniscate`) and open paths that start and end at
rest: :class:`MinimumSnapPath` through waypoints and :class:`SplinePath` through samples.
:class:`FailingReference` wraps any of them in a stream that fails (NaN) from a given time.

What a trajectory is (:class:`FlatOutput`, :class:`Trajectory`) is :mod:`refgov.quadrotor.flat_output`
and the open paths are :mod:`refgov.quadrotor.paths` and :mod:`refgov.quadrotor.legs`; their public
names are importable from here too.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.flat_output import FlatOutput, Trajectory, VerticalOutput, _finite
from refgov.quadrotor.legs import RestToRestPath
from refgov.quadrotor.paths import (
    MinimumSnapPath,
    SplinePath,
    as_waypoint_times,
    as_waypoints,
    speed_durations,
)

__all__ = [
    "FlatOutput",
    "Trajectory",
    "Circle",
    "RampedCircle",
    "Lemniscate",
    "MinimumSnapPath",
    "RestToRestPath",
    "SplinePath",
    "FailingReference",
    "as_waypoints",
    "as_waypoint_times",
    "speed_durations",
]


def _center(value: tuple[float, float]) -> tuple[float, float]:
    try:
        cx, cy = value
    except (TypeError, ValueError):
        raise ConfigError(f"Trajectory 'center' must be a pair (x, y), got {value!r}.") from None
    return (_finite("center[0]", cx), _finite("center[1]", cy))


def _circle_from_phase(
    radius: float, center: tuple[float, float], psi: tuple[np.ndarray, ...]
) -> FlatOutput:
    """Derivatives of ``c + R [cos psi, sin psi]`` from ``psi`` and its first four derivatives.

    With ``w = R exp(i psi)`` and ``f = i psi``, ``w^(k) = B_k(f', ..., f^(k)) w`` (complete Bell
    polynomials).
    """
    p0, p1, p2, p3, p4 = psi
    f1, f2, f3, f4 = 1j * p1, 1j * p2, 1j * p3, 1j * p4
    w = radius * np.exp(1j * p0)
    bell = (
        np.ones_like(w),
        f1,
        f2 + f1**2,
        f3 + 3 * f1 * f2 + f1**3,
        f4 + 4 * f1 * f3 + 3 * f2**2 + 6 * f1**2 * f2 + f1**4,
    )
    out = []
    for k, b in enumerate(bell):
        wk = b * w
        arr = np.stack([wk.real, wk.imag], axis=-1)
        if k == 0:
            arr = arr + np.asarray(center)
        out.append(arr)
    return FlatOutput(*out)


@dataclasses.dataclass(frozen=True)
class Circle:
    """Circle at constant angular rate: ``c + R [cos(w t + phase), sin(w t + phase)]``.

    Parameters
    ----------
    radius : float
        R, m (positive).
    rate : float
        Angular rate w, rad/s (any sign; 0 is a fixed point).
    center : (float, float)
        m.
    phase : float
        Angle at t = 0, rad.
    """

    radius: float
    rate: float
    center: tuple[float, float] = (0.0, 0.0)
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _finite("radius", self.radius))
        object.__setattr__(self, "rate", _finite("rate", self.rate))
        object.__setattr__(self, "phase", _finite("phase", self.phase))
        object.__setattr__(self, "center", _center(self.center))
        if self.radius <= 0.0:
            raise ConfigError(f"Trajectory 'radius' must be positive, got {self.radius!r}.")

    def flat(self, t: float | np.ndarray) -> FlatOutput:
        """Sample at ``t`` (s); see :class:`Trajectory`."""
        t = np.asarray(t, dtype=float)
        zero = np.zeros_like(t)
        psi = (self.phase + self.rate * t, zero + self.rate, zero, zero, zero)
        return _circle_from_phase(self.radius, self.center, psi)


@dataclasses.dataclass(frozen=True)
class RampedCircle:
    """Circle whose angular rate ramps linearly from ``rate_start`` to ``rate_end``.

    The rate is ``w(t) = w0`` for ``t < 0``, ``w0 + (w1 - w0) t / T_r`` for ``0 <= t < T_r`` and
    ``w1`` for ``t >= T_r``; the phase is its integral plus ``phase``. Position and derivatives
    are exact. At ``t = 0`` and ``t = T_r`` the rate's derivative jumps (by ``(w1 - w0)/T_r``), so
    ``d2`` jumps there (by ``R (w1 - w0)/T_r``, tangentially) and ``d3``, ``d4`` are the one-sided
    values (the right-hand limit: the ramp covers ``[0, T_r)``). Position and ``d1`` are continuous.

    Parameters
    ----------
    radius : float
        R, m.
    rate_start, rate_end : float
        w0, w1, rad/s.
    ramp_duration : float
        T_r, s (positive).
    center : (float, float)
        m.
    phase : float
        Angle at t = 0, rad.
    """

    radius: float
    rate_start: float
    rate_end: float
    ramp_duration: float
    center: tuple[float, float] = (0.0, 0.0)
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("radius", "rate_start", "rate_end", "ramp_duration", "phase"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        object.__setattr__(self, "center", _center(self.center))
        if self.radius <= 0.0:
            raise ConfigError(f"Trajectory 'radius' must be positive, got {self.radius!r}.")
        if self.ramp_duration <= 0.0:
            raise ConfigError(f"Trajectory 'ramp_duration' must be positive, got {self.ramp_duration!r}.")

    @property
    def acceleration(self) -> float:
        """Angular acceleration during the ramp, rad/s^2."""
        return (self.rate_end - self.rate_start) / self.ramp_duration

    def rate(self, t: float | np.ndarray) -> np.ndarray:
        """Angular rate ``w(t)``, rad/s."""
        t = np.asarray(t, dtype=float)
        return self.rate_start + self.acceleration * np.clip(t, 0.0, self.ramp_duration)

    def flat(self, t: float | np.ndarray) -> FlatOutput:
        """Sample at ``t`` (s); see :class:`Trajectory`."""
        t = np.asarray(t, dtype=float)
        w0, w1, Tr, alpha = self.rate_start, self.rate_end, self.ramp_duration, self.acceleration
        tc = np.clip(t, 0.0, Tr)
        # Phase = integral of the rate: w0 t before 0, w0 tc + alpha tc^2 / 2 on the ramp, then w1.
        psi0 = self.phase + w0 * np.minimum(t, 0.0) + w0 * tc + 0.5 * alpha * tc**2 + w1 * np.maximum(t - Tr, 0.0)
        psi1 = w0 + alpha * tc
        psi2 = np.where((t >= 0.0) & (t < Tr), alpha, 0.0)
        zero = np.zeros_like(t)
        return _circle_from_phase(self.radius, self.center, (psi0, psi1, psi2, zero, zero))


@dataclasses.dataclass(frozen=True)
class Lemniscate:
    """Lemniscate of Gerono (a figure eight) at constant rate.

    ``x_c = c_x + a cos(psi)``, ``y_c = c_y + (a / 2) sin(2 psi)``, ``psi = w t + phase``: the
    eight spans ``2 a`` along x and ``a`` along y; each lobe is flown in ``pi / w`` s.

    Parameters
    ----------
    scale : float
        a, m (positive).
    rate : float
        w, rad/s.
    center : (float, float)
        m.
    phase : float
        rad.
    """

    scale: float
    rate: float
    center: tuple[float, float] = (0.0, 0.0)
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("scale", "rate", "phase"):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        object.__setattr__(self, "center", _center(self.center))
        if self.scale <= 0.0:
            raise ConfigError(f"Trajectory 'scale' must be positive, got {self.scale!r}.")

    def flat(self, t: float | np.ndarray) -> FlatOutput:
        """Sample at ``t`` (s); see :class:`Trajectory`."""
        t = np.asarray(t, dtype=float)
        a, w = self.scale, self.rate
        psi = w * t + self.phase
        out = []
        for k in range(5):
            # d^k/dt^k cos(w t + c) = w^k cos(w t + c + k pi / 2); likewise for sin.
            x = a * w**k * np.cos(psi + k * math.pi / 2)
            y = 0.5 * a * (2 * w) ** k * np.sin(2 * psi + k * math.pi / 2)
            if k == 0:
                x, y = x + self.center[0], y + self.center[1]
            out.append(np.stack([x, y], axis=-1))
        return FlatOutput(*out)


# ---------------------------------------------------------------------- a failing reference stream
@dataclasses.dataclass(frozen=True, eq=False)
class FailingReference:
    """A reference stream that fails at ``fail_at``: every flat output is NaN from then on.

    Models a lost link or a failed planner: up to ``fail_at`` the flat outputs are those of
    ``trajectory``; at and after ``fail_at`` the position and all four derivatives are NaN, so the
    nominal reference ``v_nom = [r2, r1] / k1`` (Eqs. 22, 30) the engine computes from them is NaN
    too. A reference governor treats that as a missing reference (``kappa = 0``, the fallback
    ``v+ = beta v``); the nominal policy holds its last finite reference
    (:class:`refgov.flight.simulation.NominalPolicy`).

    Parameters
    ----------
    trajectory : Trajectory
        The path flown until the failure.
    fail_at : float
        Time of the failure, s; positive (the flight starts from a finite reference).

    Attributes
    ----------
    failure_time : float
        ``fail_at``, s: what :func:`refgov.flight.metrics.stop_metrics` measures the stop from.
    """

    trajectory: Trajectory
    fail_at: float

    def __post_init__(self) -> None:
        if not callable(getattr(self.trajectory, "flat", None)):
            raise ConfigError(f"FailingReference needs a trajectory with flat(t), got {self.trajectory!r}.")
        fail_at = _finite("fail_at", self.fail_at)
        if fail_at <= 0.0:
            raise ConfigError(f"Trajectory parameter 'fail_at' must be positive (s), got {fail_at!r}.")
        object.__setattr__(self, "fail_at", fail_at)

    @property
    def failure_time(self) -> float:
        """When the stream fails, s."""
        return self.fail_at

    @property
    def center(self) -> tuple[float, float]:
        """The wrapped trajectory's ``center`` (the origin if it has none), m."""
        return tuple(getattr(self.trajectory, "center", (0.0, 0.0)))  # type: ignore[return-value]

    @property
    def dimension(self) -> int:
        """The wrapped trajectory's: 3 when it also climbs or descends."""
        return int(getattr(self.trajectory, "dimension", 2))

    def vertical(self, t: float | np.ndarray) -> VerticalOutput:
        """The wrapped 3-D trajectory's altitude at ``t`` (s); NaN at and after :attr:`failure_time`."""
        t = np.asarray(t, dtype=float)
        out = []
        for arr in self.trajectory.vertical(t).as_array():  # type: ignore[attr-defined]
            arr = np.array(arr, dtype=float)
            arr[t >= self.fail_at] = np.nan
            out.append(arr)
        return VerticalOutput(*out)

    def flat(self, t: float | np.ndarray) -> FlatOutput:
        """Sample at ``t`` (s); NaN at and after :attr:`failure_time`. See :class:`Trajectory`."""
        t = np.asarray(t, dtype=float)
        failed = t >= self.fail_at
        out = []
        for arr in self.trajectory.flat(t).as_array():
            arr = np.array(arr, dtype=float)
            arr[failed] = np.nan
            out.append(arr)
        return FlatOutput(*out)

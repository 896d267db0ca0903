"""Planar reference trajectories with exact derivatives up to the 4th (snap).

The tracking references r2 (Eq. 22) and r1 (Eq. 30) need ``x_c, y_c`` and their first four time
derivatives; every trajectory here gives them in closed form (no finite differences).

A trajectory is any object with ``flat(t) -> FlatOutput`` (:class:`Trajectory`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol, runtime_checkable

import numpy as np

from refgov.errors import ConfigError

__all__ = ["FlatOutput", "Trajectory", "Circle", "RampedCircle", "Lemniscate"]


@dataclasses.dataclass(frozen=True)
class FlatOutput:
    """A trajectory sampled at time(s) ``t``: position and derivatives, each of shape ``(..., 2)``.

    Attributes
    ----------
    pos : ndarray
        ``[x_c, y_c]``, m.
    d1, d2, d3, d4 : ndarray
        First to fourth time derivatives, m/s, m/s^2, m/s^3, m/s^4.
    """

    pos: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    d3: np.ndarray
    d4: np.ndarray

    def derivative(self, order: int) -> np.ndarray:
        """Return the derivative of the given order (0 = position), shape ``(..., 2)``."""
        if order not in (0, 1, 2, 3, 4):
            raise ValueError(f"derivative order must be 0..4, got {order!r}")
        return (self.pos, self.d1, self.d2, self.d3, self.d4)[order]

    def as_array(self) -> np.ndarray:
        """All five as one array of shape ``(5, ..., 2)`` (order 0 to 4)."""
        return np.stack([self.pos, self.d1, self.d2, self.d3, self.d4])


@runtime_checkable
class Trajectory(Protocol):
    """A planar reference ``(x_c(t), y_c(t))`` with exact derivatives to the 4th.

    Implementations provide ``flat(t)``, where ``t`` (s) is a scalar or an array of any shape;
    every field of the returned :class:`FlatOutput` then has shape ``t.shape + (2,)``.
    They may also provide ``center`` (m, shape (2,)), the point about which
    :meth:`refgov.simulation.SimulationResult.summary_metrics` measures the mean radius.
    """

    def flat(self, t: float | np.ndarray) -> FlatOutput:
        """Sample the trajectory and its derivatives at ``t`` (s)."""
        ...


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"Trajectory parameter '{name}' must be a number, got {value!r}.")
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(f"Trajectory parameter '{name}' must be finite, got {out!r}.")
    return out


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

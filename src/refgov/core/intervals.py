"""Interval arithmetic with outward rounding: rigorous enclosures of expressions over boxes.

An :class:`Interval` holds arrays ``lo <= hi`` (any shape, elementwise). Every operation returns
an interval that contains the exact result of the operation applied to every point of its
operands, also in floating point: each computed end is moved outward by one unit in the last
place (``numpy.nextafter``), which covers the rounding of a correctly rounded operation (numpy's
``+ - * /`` are; ``sin``, ``cos``, ``tan`` are within one ulp in every libm refgov runs on, and
they get two). The enclosure may be wider than the exact range (the *dependency problem*: an
expression that uses a variable twice treats the uses as independent); subdividing the box
tightens it. Used by :mod:`refgov.quadrotor.mismatch` to bound what the rigid body leaves out of
the design model, which is a rigorous bound, not an estimate from samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Union

import numpy as np
from numpy.typing import NDArray

from refgov.base.errors import ConfigError

__all__ = ["Interval", "as_interval", "subdivide"]

_NEG = -np.inf
_POS = np.inf


def _down(x: NDArray[np.float64], ulps: int = 1) -> NDArray[np.float64]:
    for _ in range(ulps):
        x = np.nextafter(x, _NEG)
    return x


def _up(x: NDArray[np.float64], ulps: int = 1) -> NDArray[np.float64]:
    for _ in range(ulps):
        x = np.nextafter(x, _POS)
    return x


@dataclass(frozen=True)
class Interval:
    """The box ``[lo, hi]`` (elementwise; arrays of one shape, or scalars).

    Parameters
    ----------
    lo, hi : array_like or float
        The lower and upper ends, of one shape (broadcast); ``lo <= hi`` elementwise.
    """

    lo: NDArray[np.float64]
    hi: NDArray[np.float64]

    def __post_init__(self) -> None:
        lo = np.asarray(self.lo, dtype=np.float64)
        hi = np.asarray(self.hi, dtype=np.float64)
        lo, hi = np.broadcast_arrays(lo, hi)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
            raise ConfigError("an interval needs lo <= hi (and no NaN)")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def point(cls, x: Any) -> Interval:
        """The degenerate interval ``[x, x]``.

        Parameters
        ----------
        x : array_like or float
            The point, the interval's both ends.
        """
        a = np.asarray(x, dtype=np.float64)
        return cls(a, a)

    @classmethod
    def symmetric(cls, radius: Any) -> Interval:
        """``[-radius, radius]``.

        Parameters
        ----------
        radius : array_like or float
            The half-width, ``>= 0``.
        """
        r = np.asarray(radius, dtype=np.float64)
        return cls(-r, r)

    # -- queries -----------------------------------------------------------------------------
    def magnitude(self) -> NDArray[np.float64]:
        """``max |x|`` over the interval (elementwise)."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def contains(self, x: Any) -> NDArray[np.bool_]:
        """Whether ``x`` lies in the interval (elementwise).

        Parameters
        ----------
        x : array_like or float
            The point(s), broadcast against the interval.
        """
        a = np.asarray(x, dtype=np.float64)
        return (self.lo <= a) & (a <= self.hi)

    def hull(self) -> tuple[float, float]:
        """``(min lo, max hi)`` over all elements."""
        return float(np.min(self.lo)), float(np.max(self.hi))

    # -- arithmetic --------------------------------------------------------------------------
    def __add__(self, other: Operand) -> Interval:
        if _foreign(other):
            return NotImplemented
        o = as_interval(other)
        return Interval(_down(self.lo + o.lo), _up(self.hi + o.hi))

    __radd__ = __add__

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __sub__(self, other: Operand) -> Interval:
        if _foreign(other):
            return NotImplemented
        o = as_interval(other)
        return Interval(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __rsub__(self, other: Operand) -> Interval:
        return as_interval(other) - self

    def __mul__(self, other: Operand) -> Interval:
        if _foreign(other):
            return NotImplemented
        o = as_interval(other)
        products = np.stack(np.broadcast_arrays(self.lo * o.lo, self.lo * o.hi,
                                                self.hi * o.lo, self.hi * o.hi))
        return Interval(_down(products.min(axis=0)), _up(products.max(axis=0)))

    __rmul__ = __mul__

    def __truediv__(self, other: Operand) -> Interval:
        if _foreign(other):
            return NotImplemented
        o = as_interval(other)
        if np.any((o.lo <= 0.0) & (o.hi >= 0.0)):
            raise ConfigError("interval division by an interval that contains 0")
        recip = Interval(_down(1.0 / o.hi), _up(1.0 / o.lo))
        return self * recip

    def __rtruediv__(self, other: Operand) -> Interval:
        return as_interval(other) / self

    def square(self) -> Interval:
        """``x^2`` (tighter than ``x * x``: one variable, not two)."""
        a, b = self.lo * self.lo, self.hi * self.hi
        lo = np.where((self.lo <= 0.0) & (self.hi >= 0.0), 0.0, np.minimum(a, b))
        return Interval(np.maximum(_down(lo), 0.0), _up(np.maximum(a, b)))

    def abs(self) -> Interval:
        """``|x|``."""
        lo = np.where((self.lo <= 0.0) & (self.hi >= 0.0), 0.0,
                      np.minimum(np.abs(self.lo), np.abs(self.hi)))
        return Interval(lo, self.magnitude())

    # -- elementary functions on (-pi/2, pi/2) ------------------------------------------------
    def _check_half_pi(self, what: str) -> None:
        if np.any(self.lo <= -math.pi / 2) or np.any(self.hi >= math.pi / 2):
            raise ConfigError(f"interval {what} is implemented on (-pi/2, pi/2) only")

    def sin(self) -> Interval:
        """``sin x`` for ``x`` in (-pi/2, pi/2) (increasing there)."""
        self._check_half_pi("sin")
        return Interval(np.maximum(_down(np.sin(self.lo), 2), -1.0), np.minimum(_up(np.sin(self.hi), 2), 1.0))

    def cos(self) -> Interval:
        """``cos x`` for ``x`` in (-pi/2, pi/2) (increasing to 0, then decreasing)."""
        self._check_half_pi("cos")
        ca, cb = np.cos(self.lo), np.cos(self.hi)
        hi = np.where((self.lo <= 0.0) & (self.hi >= 0.0), 1.0, np.maximum(ca, cb))
        return Interval(np.maximum(_down(np.minimum(ca, cb), 2), 0.0), np.minimum(_up(hi, 2), 1.0))

    def tan(self) -> Interval:
        """``tan x`` for ``x`` in (-pi/2, pi/2) (increasing there)."""
        self._check_half_pi("tan")
        return Interval(_down(np.tan(self.lo), 2), _up(np.tan(self.hi), 2))


Operand = Union[Interval, float, int, np.ndarray]


def _foreign(x: object) -> bool:
    """An operand that is neither an interval nor a number or array (e.g. a
    :class:`refgov.core.interval_jets.Jet`): the interval defers to its reflected operation."""
    return not isinstance(x, (Interval, int, float, np.ndarray, np.generic, list, tuple))


def as_interval(x: Operand) -> Interval:
    """An :class:`Interval` as it is, a number or an array as a degenerate interval.

    Parameters
    ----------
    x : Interval, float or array_like
        The operand.
    """
    return x if isinstance(x, Interval) else Interval.point(x)


def subdivide(lo: float, hi: float, pieces: int) -> Interval:
    """``[lo, hi]`` cut into ``pieces`` equal sub-intervals (an interval of shape (pieces,)).

    Parameters
    ----------
    lo, hi : float
        The ends of the interval to cut, ``lo <= hi``.
    pieces : int
        Number of sub-intervals, ``>= 1``.
    """
    if pieces < 1 or not lo <= hi:
        raise ConfigError(f"subdivide needs lo <= hi and pieces >= 1, got {lo!r}, {hi!r}, {pieces!r}")
    edges = np.linspace(lo, hi, pieces + 1)
    return Interval(edges[:-1], edges[1:])

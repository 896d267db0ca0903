"""First-order jets over intervals: rigorous enclosures of an expression *and* of its rate.

A :class:`Jet` is a pair of :class:`refgov.core.intervals.Interval`\\ s ``(value, rate)``: the
value of a quantity over a box and an enclosure of its time derivative along every trajectory
through the box. Arithmetic follows the chain rule (``(a b)' = a' b + a b'``, ``(a / b)' = (a' -
(a / b) b') / b``, ``(sin a)' = cos(a) a'``), each factor replaced by its enclosure, so the rate
of the result encloses the true derivative at every point of the box: at a point every factor
lies in its interval, and interval arithmetic contains the exact result of the operation on any
points of its operands. Used to bound how fast a bound's argument moves
(:func:`refgov.quadrotor.tilt_mismatch.held_jerk_rate`). Hand-written because no kept library
does interval Taylor arithmetic; it is forward-mode differentiation with :class:`Interval`
numbers, nothing more.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from refgov.core.intervals import Interval, as_interval

__all__ = ["Jet", "as_jet"]


@dataclass(frozen=True)
class Jet:
    """A quantity's enclosure ``value`` and its time derivative's enclosure ``rate``.

    Parameters
    ----------
    value, rate : Interval
        Of one shape (broadcast).
    """

    value: Interval
    rate: Interval

    @classmethod
    def constant(cls, x: Union[Interval, float, np.ndarray]) -> Jet:
        """A quantity that does not move (rate 0).

        Parameters
        ----------
        x : Interval, float or array_like
        """
        v = as_interval(x)
        return cls(v, Interval.point(np.zeros_like(v.lo)))

    def magnitude(self) -> np.ndarray:
        """``max |x|`` over the value's interval (elementwise)."""
        return self.value.magnitude()

    def __add__(self, other: Operand) -> Jet:
        o = as_jet(other)
        return Jet(self.value + o.value, self.rate + o.rate)

    __radd__ = __add__

    def __neg__(self) -> Jet:
        return Jet(-self.value, -self.rate)

    def __sub__(self, other: Operand) -> Jet:
        o = as_jet(other)
        return Jet(self.value - o.value, self.rate - o.rate)

    def __rsub__(self, other: Operand) -> Jet:
        return as_jet(other) - self

    def __mul__(self, other: Operand) -> Jet:
        o = as_jet(other)
        return Jet(self.value * o.value, self.rate * o.value + self.value * o.rate)

    __rmul__ = __mul__

    def __truediv__(self, other: Operand) -> Jet:
        o = as_jet(other)
        q = self.value / o.value
        return Jet(q, (self.rate - q * o.rate) / o.value)

    def __rtruediv__(self, other: Operand) -> Jet:
        return as_jet(other) / self

    def square(self) -> Jet:
        """``x^2``, rate ``2 x x'``."""
        return Jet(self.value.square(), 2.0 * (self.value * self.rate))

    def sin(self) -> Jet:
        """``sin x``, rate ``cos(x) x'`` (``x`` in (-pi/2, pi/2))."""
        return Jet(self.value.sin(), self.value.cos() * self.rate)

    def cos(self) -> Jet:
        """``cos x``, rate ``-sin(x) x'`` (``x`` in (-pi/2, pi/2))."""
        return Jet(self.value.cos(), -(self.value.sin() * self.rate))


Operand = Union[Jet, Interval, float, int, np.ndarray]


def as_jet(x: Operand) -> Jet:
    """A :class:`Jet` as it is; an interval, number or array as a constant jet.

    Parameters
    ----------
    x : Jet, Interval, float or array_like
    """
    return x if isinstance(x, Jet) else Jet.constant(x)

"""Interval arithmetic: every result encloses the exact values, also after rounding."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.core.intervals import Interval, as_interval, subdivide


def _random_interval(rng: np.random.Generator, size: int, scale: float = 3.0) -> Interval:
    a = rng.uniform(-scale, scale, size)
    b = a + rng.uniform(0.0, scale, size)
    return Interval(a, b)


def _samples(iv: Interval, rng: np.random.Generator, count: int) -> np.ndarray:
    """Points of each element's interval, its two ends included: shape (count + 2, size)."""
    t = rng.uniform(0.0, 1.0, (count, iv.lo.size))
    inner = iv.lo + t * (iv.hi - iv.lo)
    return np.vstack([iv.lo, iv.hi, inner])


@pytest.mark.parametrize("op", ["add", "sub", "mul", "div", "square", "abs"])
def test_arithmetic_encloses_brute_force(op: str) -> None:
    rng = np.random.default_rng(7)
    x = _random_interval(rng, 400)
    y = _random_interval(rng, 400)
    if op == "div":  # a divisor without 0
        y = Interval(np.abs(y.lo) + 0.1, np.abs(y.lo) + 0.1 + (y.hi - y.lo))
    X, Y = _samples(x, rng, 50), _samples(y, rng, 50)
    fn = {
        "add": (lambda a, b: a + b, lambda: x + y),
        "sub": (lambda a, b: a - b, lambda: x - y),
        "mul": (lambda a, b: a * b, lambda: x * y),
        "div": (lambda a, b: a / b, lambda: x / y),
        "square": (lambda a, b: a * a, lambda: x.square()),
        "abs": (lambda a, b: np.abs(a), lambda: x.abs()),
    }[op]
    out = fn[1]()
    # Every combination of sampled points (rows are paired at random to mix the two operands).
    for shift in range(0, 52, 7):
        values = fn[0](X, np.roll(Y, shift, axis=0))
        assert np.all(out.contains(values)), op


@pytest.mark.parametrize("name", ["sin", "cos", "tan"])
def test_functions_enclose_brute_force(name: str) -> None:
    rng = np.random.default_rng(11)
    a = rng.uniform(-1.5, 1.4, 500)
    x = Interval(a, np.minimum(a + rng.uniform(0.0, 0.8, 500), 1.55))
    values = getattr(np, name)(_samples(x, rng, 200))
    assert np.all(getattr(x, name)().contains(values))
    # Tight: the exact range is attained at the ends or at 0 (cos), to within a few ulps.
    out = getattr(x, name)()
    ends = getattr(np, name)(np.vstack([x.lo, x.hi, np.clip(0.0, x.lo, x.hi)]))
    np.testing.assert_allclose(out.hi, ends.max(axis=0), rtol=1e-14, atol=1e-15)
    if name != "cos":
        np.testing.assert_allclose(out.lo, ends.min(axis=0), rtol=1e-14, atol=1e-15)


def test_rounding_is_outward_against_exact_rationals() -> None:
    """``0.1 + 0.2`` and ``0.1 * 3`` in floating point are not the exact sums of the doubles;
    the intervals must still hold the exact rational results."""
    for a, b in [(0.1, 0.2), (1e16, 1.0), (1 / 3, 2 / 3)]:
        s = Interval.point(a) + b
        exact = Fraction(a) + Fraction(b)
        assert Fraction(float(s.lo)) <= exact <= Fraction(float(s.hi))
        p = Interval.point(a) * b
        exact = Fraction(a) * Fraction(b)
        assert Fraction(float(p.lo)) <= exact <= Fraction(float(p.hi))


def test_dependency_problem_is_conservative_and_subdivision_tightens() -> None:
    """``x - x`` is not 0 as an interval (the two uses are independent) but encloses 0, and
    subdividing the box shrinks the enclosure of ``x (1 - x)`` towards its exact range."""
    x = Interval.point(0.0) + Interval(0.0, 1.0)
    d = x - x
    assert d.lo <= 0.0 <= d.hi and d.hi >= 1.0
    widths = []
    for pieces in (1, 4, 16, 64):
        cells = subdivide(0.0, 1.0, pieces)
        hi = float(np.max((cells * (1.0 - cells)).hi))
        widths.append(hi)
        assert hi >= 0.25  # the true maximum
    assert widths == sorted(widths, reverse=True) and widths[-1] < 0.27


def test_bad_intervals_are_refused() -> None:
    with pytest.raises(ConfigError):
        Interval(1.0, 0.0)
    with pytest.raises(ConfigError):
        Interval(np.nan, 1.0)
    with pytest.raises(ConfigError):
        Interval(1.0, 2.0) / Interval(-1.0, 1.0)
    with pytest.raises(ConfigError):
        Interval(0.0, 2.0).tan()
    with pytest.raises(ConfigError):
        subdivide(0.0, 1.0, 0)


def test_helpers() -> None:
    iv = as_interval(np.array([1.0, -2.0]))
    assert np.all(iv.lo == iv.hi)
    assert as_interval(iv) is iv
    assert Interval.symmetric(2.0).hull() == (-2.0, 2.0)
    np.testing.assert_array_equal(Interval(np.array([-3.0, 1.0]), np.array([2.0, 4.0])).magnitude(), [3.0, 4.0])
    cells = subdivide(-1.0, 1.0, 4)
    np.testing.assert_allclose(cells.lo, [-1.0, -0.5, 0.0, 0.5], rtol=0, atol=1e-15)
    assert math.isclose(float(cells.hi[-1]), 1.0)

"""First-order interval jets (refgov.core.interval_jets): the rate's enclosure holds the true
derivative along every path through the box, for each operation and a composite."""

from __future__ import annotations

import math

import numpy as np
import pytest

from refgov.core.interval_jets import Jet, as_jet
from refgov.core.intervals import Interval


def _composite(x, y):  # noqa: ANN001, ANN202 - numbers, intervals or jets alike
    return (x.sin() * y.square() - 2.0 * x) / (1.5 + y.cos()) + x * y - 0.5


def test_the_rate_encloses_the_derivative_along_random_paths_and_is_not_loose() -> None:
    rng = np.random.default_rng(3)
    x_box, y_box = Interval(0.1, 0.4), Interval(-0.5, 0.2)
    x_rate, y_rate = Interval(-2.0, 3.0), Interval(-1.0, 1.0)
    out = _composite(Jet(x_box, x_rate), Jet(y_box, y_rate))
    worst = 0.0
    for _ in range(2000):
        x0, y0 = rng.uniform(0.1, 0.4), rng.uniform(-0.5, 0.2)
        vx, vy = rng.uniform(-2.0, 3.0), rng.uniform(-1.0, 1.0)

        def f(t: float) -> float:
            x, y = x0 + t * vx, y0 + t * vy
            return (math.sin(x) * y * y - 2.0 * x) / (1.5 + math.cos(y)) + x * y - 0.5

        eps = 1e-6
        d = (f(eps) - f(-eps)) / (2 * eps)
        assert out.value.contains(f(0.0))
        assert out.rate.lo - 1e-7 <= d <= out.rate.hi + 1e-7
        worst = max(worst, abs(d))
    assert worst >= 0.4 * float(out.rate.magnitude())  # enclosure within a few times the truth


def test_constants_have_no_rate_and_intervals_defer_to_jets() -> None:
    c = as_jet(2.0)
    assert float(c.rate.magnitude()) == 0.0
    x = Jet(Interval(1.0, 2.0), Interval.point(1.0))
    for expr in (Interval(1.0, 1.0) + x, Interval(3.0, 3.0) - x, Interval(2.0, 2.0) * x, Interval(1.0, 1.0) / x):
        assert isinstance(expr, Jet)
    np.testing.assert_allclose((1.0 / x).rate.hull(), (-1.0, -0.25), rtol=1e-12)
    np.testing.assert_allclose(x.square().rate.hull(), (2.0, 4.0), rtol=1e-12)


def test_a_jet_through_zero_is_refused_in_a_division() -> None:
    from refgov.base.errors import ConfigError

    with pytest.raises(ConfigError):
        _ = 1.0 / Jet(Interval(-1.0, 1.0), Interval.point(0.0))

"""Bounds of lifted coordinates over a box: exact per monomial, and the rows built from them."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.core.lifting import box_constraint_rows, monomial_basis, monomial_bounds


def test_interval_product_by_hand() -> None:
    basis = monomial_basis(2, 2)  # x0, x1, x0^2, x0 x1, x1^2
    lo, hi = monomial_bounds(basis, [-1.0, -3.0], [2.0, 0.5])
    np.testing.assert_allclose(hi, [2.0, 0.5, 4.0, 3.0, 9.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(lo, [-1.0, -3.0, 0.0, -6.0, 0.0], rtol=0, atol=1e-15)


@pytest.mark.parametrize("degree", [2, 3])
def test_bounds_contain_and_are_attained(degree: int) -> None:
    rng = np.random.default_rng(degree)
    lower = -rng.uniform(0.2, 2.0, size=3)
    upper = rng.uniform(0.2, 2.0, size=3)
    basis = monomial_basis(3, degree)
    lo, hi = monomial_bounds(basis, lower, upper)
    z = rng.uniform(lower, upper, size=(20_000, 3))
    values = basis.lift(z)
    assert np.all(values >= lo - 1e-12) and np.all(values <= hi + 1e-12)
    # Tight: attained on the grid of corners and 0 (where the extremes of powers lie).
    grid = np.array(np.meshgrid(*[[lower[i], 0.0, upper[i]] for i in range(3)])).reshape(3, -1).T
    corner_values = basis.lift(grid)
    np.testing.assert_allclose(corner_values.min(axis=0), lo, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(corner_values.max(axis=0), hi, rtol=1e-12, atol=1e-12)


def test_box_rows_leave_out_zero_sides() -> None:
    basis = monomial_basis(2, 2)
    H, h, lo, hi = box_constraint_rows(basis, [-1.0, -3.0], [2.0, 0.5])
    assert np.all(h > 0)  # the origin is in the interior of the lifted box
    assert np.isneginf(lo[2]) and np.isneginf(lo[4])  # squares: lower side dropped
    assert H.shape == (5 + 3, 5)
    z = np.array([[0.5, -1.0], [-0.9, 0.4]])
    assert np.all(basis.lift(z) @ H.T <= h)


def test_bad_box() -> None:
    basis = monomial_basis(2, 2)
    with pytest.raises(ConfigError):
        monomial_bounds(basis, [1.0, 0.0], [0.0, 1.0])
    with pytest.raises(ConfigError):
        monomial_bounds(basis, [0.0], [1.0])

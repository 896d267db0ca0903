"""The float32 bound of refgov.export.rounding, piece by piece, against brute force."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from refgov.export import rounding

U = rounding.UNIT_ROUNDOFF


@pytest.mark.parametrize("value", [0.1, -0.1, 1.0, 3.0e-39, -7.25e12, 0.98, 1e-45, 2.0**-24])
def test_round_down_and_up_are_the_nearest_float32_on_each_side(value: float) -> None:
    exact = Fraction(value) + Fraction(1, 10**30)  # not a float32: both roundings are strict
    down, up = rounding.round_down_f32(exact), rounding.round_up_f32(exact)
    assert Fraction(float(down)) < exact < Fraction(float(up))
    assert np.nextafter(down, np.float32(np.inf), dtype=np.float32) == up


def test_rounding_a_float32_returns_it() -> None:
    for value in np.float32([0.0, 1.5, -2.75, 3.4e38, 1e-40]):
        assert rounding.round_down_f32(Fraction(float(value))) == value
        assert rounding.round_up_f32(Fraction(float(value))) == value


def test_gamma_is_the_definition_and_refuses_nu_at_least_one() -> None:
    assert rounding.gamma(10) == Fraction(10, 2**24) / (1 - Fraction(10, 2**24))
    with pytest.raises(ValueError):
        rounding.gamma(2**24)


def test_outward_box_contains_the_box_and_is_the_tightest() -> None:
    lower, upper = np.array([-0.1, -9.25336159, 0.0]), np.array([0.3, 9.25336159, 1.0])
    lo, hi = rounding.outward_box_f32(lower, upper)
    for a, b, x, y in zip(lo, hi, lower, upper):
        assert Fraction(float(a)) <= Fraction(x) and Fraction(float(b)) >= Fraction(y)
        assert np.nextafter(a, np.float32(np.inf), dtype=np.float32) > x or a == x
        assert np.nextafter(b, np.float32(-np.inf), dtype=np.float32) < y or b == y


def test_monomial_magnitudes_are_the_maxima_over_the_box_corners() -> None:
    lo, hi = np.float32([-2.0, -0.5, 1.0]), np.float32([1.0, 3.0, 4.0])
    exponents = np.array([[1, 0, 0], [2, 0, 0], [1, 1, 0], [0, 1, 1], [0, 0, 2], [0, 0, 0]])
    corners = np.array(np.meshgrid(*[[a, b] for a, b in zip(lo, hi)])).reshape(3, -1).T
    brute = np.abs(np.prod(corners[:, None, :] ** exponents[None], axis=2)).max(axis=0)
    np.testing.assert_allclose([float(m) for m in rounding.monomial_magnitudes(exponents, lo, hi)],
                               brute, rtol=0.0, atol=0.0)


def _float32_row_value(weights: np.ndarray, z: np.ndarray, factors: list[tuple[int, ...]]) -> np.float32:
    """The C code's evaluation in float32: the lift's products, then the dot product in order."""
    total = None
    for w, f in zip(weights, factors):
        lifted = np.float32(z[f[0]]) if len(f) == 1 else np.float32(np.float32(z[f[0]]) * np.float32(z[f[1]]))
        term = np.float32(np.float32(w) * lifted)
        total = term if total is None else np.float32(total + term)
    return total


def test_row_error_bound_covers_the_float32_evaluation_on_adversarial_points() -> None:
    """Rows of random weights over a degree-2 lift, points at box corners and inside it."""
    rng = np.random.default_rng(3)
    n = 3
    factors = [(0,), (1,), (2,), (0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
    exponents = np.zeros((len(factors), n), dtype=int)
    for j, f in enumerate(factors):
        for i in f:
            exponents[j, i] += 1
    degrees = exponents.sum(axis=1)
    lo, hi = rounding.outward_box_f32(np.array([-9.3, -0.44, -17.8]), np.array([9.3, 0.44, 17.8]))
    magnitudes = rounding.monomial_magnitudes(exponents, lo, hi)
    H = rng.normal(size=(40, len(factors)))
    H /= np.linalg.norm(H, axis=1, keepdims=True)
    H32 = H.astype(np.float32)
    columns = [list(range(len(factors)))] * len(H)
    bounds = rounding.row_error_bounds(H, H32, columns, list(degrees), magnitudes)
    worst_ratio = 0.0
    for trial in range(300):
        if trial % 2:
            z = np.where(rng.random(n) < 0.5, lo, hi).astype(np.float32)  # a corner
        else:
            z = rng.uniform(lo, hi).astype(np.float32)
        zf = [Fraction(float(c)) for c in z]
        for i in range(len(H)):
            computed = Fraction(float(_float32_row_value(H32[i], z, factors)))
            exact = sum(Fraction(float(H[i, j])) * np.prod([zf[k] for k in f], dtype=object)
                        for j, f in enumerate(factors))
            error = abs(exact - computed)
            assert error <= bounds[i]
            worst_ratio = max(worst_ratio, float(error / bounds[i]))
    # the bound is attained to within a small factor somewhere (it is not vacuous)
    assert worst_ratio > 0.01


def test_row_error_bound_refuses_entries_outside_the_coded_columns() -> None:
    H = np.array([[0.6, 0.8]])
    with pytest.raises(ValueError):
        rounding.row_error_bounds(H, H.astype(np.float32), [[0]], [1, 1], [Fraction(1)] * 2)


def test_skip_thresholds_are_the_largest_float32_with_the_margin() -> None:
    rng = np.random.default_rng(5)
    H = rng.normal(size=(30, 6))
    H /= np.linalg.norm(H, axis=1, keepdims=True)
    h = rng.uniform(0.1, 300.0, 30)
    t = rounding.skip_thresholds(H, h)
    margin = 2 * rounding.TINY
    for i in range(len(H)):
        norm2 = sum(Fraction(float(a)) ** 2 for a in H[i])
        assert (Fraction(float(t[i])) + margin) ** 2 * norm2 <= Fraction(float(h[i])) ** 2
        above = np.nextafter(t[i], np.float32(np.inf), dtype=np.float32)
        assert (Fraction(float(above)) + margin) ** 2 * norm2 > Fraction(float(h[i])) ** 2


def test_radius_factor_satisfies_its_inequality_and_is_rounded_up_tightly() -> None:
    for k in (1, 10, 28):
        F = rounding.radius_factor(k)
        needed = 1 / ((1 - U) ** 3 * (1 - rounding.gamma(k)))
        assert Fraction(float(F)) >= needed
        assert Fraction(float(np.nextafter(F, np.float32(0), dtype=np.float32))) < needed


def test_computed_group_norm_times_factor_bounds_the_exact_norm() -> None:
    """Step 5: ||Z_P|| <= fl(F fl(sqrt(sum fl(Zh^2)))) + 2 tiny for the exact lifted Z."""
    rng = np.random.default_rng(8)
    F = rounding.radius_factor(10)
    for _ in range(2000):
        z = rng.uniform(-10, 10, 4).astype(np.float32)
        pairs = [(a, b) for a in range(4) for b in range(a, 4)]  # 10 degree-2 monomials
        lifted = [np.float32(z[a] * z[b]) for a, b in pairs]
        total = np.float32(0.0)
        for value in lifted:
            total = np.float32(total + np.float32(value * value))
        q = np.float32(F * np.sqrt(total, dtype=np.float32))
        exact_squared = sum((Fraction(float(z[a])) * Fraction(float(z[b]))) ** 2 for a, b in pairs)
        bound = Fraction(float(q)) + 2 * rounding.TINY
        assert exact_squared <= bound**2


def test_distance_constants_satisfy_step_6() -> None:
    N = rounding.row_norm_bound(np.array([[0.6, 0.8], [1.0, 0.0]]))
    assert N >= 1 and float(N) == pytest.approx(1.0, abs=1e-15)
    F2, E = rounding.distance_constants(4, [Fraction(100)] * 4, N)
    assert Fraction(float(F2)) >= N / ((1 - U) ** 4 * (1 - rounding.gamma(4)))
    e0 = 2 * sum(U * 100 + rounding.TINY for _ in range(4)) + 10 * rounding.TINY
    assert Fraction(float(E)) >= (N * e0 + 3 * rounding.TINY) / (1 - U)


def _quantize(y: np.float32) -> int:
    """The C code's refgov_quantize in float32: trunc(4096 min(y, 16)) - 1, clamped at 0."""
    units = int(np.float32(min(y, np.float32(16.0)) * np.float32(4096.0))) - 1
    return max(units, 0)


def test_stored_slacks_are_lower_bounds_of_the_exact_slack() -> None:
    """Step 6: S 2^-12 <= hc - s (exact) for the float32 difference y = fl(hc - s)."""
    rng = np.random.default_rng(13)
    hc = np.float32(rng.uniform(0.1, 320.0, 20_000))
    s = np.float32(hc - np.float32(rng.choice([1e-7, 1e-4, 2.4e-4, 1e-2, 1.0, 15.999, 16.0, 40.0],
                                              20_000)) * np.float32(rng.uniform(0.5, 1.5, 20_000)))
    worst = 0.0
    for a, b in zip(hc, s):
        exact = Fraction(float(a)) - Fraction(float(b))
        y = np.float32(a - b)
        stored = _quantize(y) * rounding.SLACK_UNIT
        assert stored <= exact
        if 0 < exact < 15.99:  # not saturated: within two units of the slack
            worst = max(worst, float(exact - stored))
    assert worst <= 2 * float(rounding.SLACK_UNIT)

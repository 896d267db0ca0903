"""The float32 bound of refgov.export.rounding, piece by piece, against brute force."""

from __future__ import annotations

import os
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


def _slack_samples(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Float32 pairs (hc, s) whose differences span every code, the edges and negatives."""
    rng = np.random.default_rng(seed)
    hc = np.float32(rng.uniform(0.1, 320.0, count))
    gaps = rng.choice([-1e-3, 0.0, 1e-7, 2.0**-12, 2.3e-4, 1e-2, 1.0, 15.4, 15.5, 16.0, 40.0],
                      count) * rng.uniform(0.5, 1.5, count)
    gaps[: count // 4] = 2.0 ** rng.uniform(-14, 5, count // 4)  # every binade of the codes
    return hc, np.float32(hc - np.float32(gaps))


def test_slack_codes_stand_for_lower_bounds_of_the_exact_slack() -> None:
    """Step 6: L(S) < hc - s (exact) for y = fl(hc - s), and at least 8/9 of it in range."""
    hc, s = _slack_samples(20_000, 13)
    codes = set()
    for a, b in zip(hc, s):
        exact = Fraction(float(a)) - Fraction(float(b))
        code = rounding.slack_code(np.float32(a - b))
        codes.add(code)
        value = rounding.slack_code_value(code)
        assert value < exact or code == 0
        # one code below the truncated bits: W(c - 1) / W(c + 1) >= (31/32) / (17/16) = 31/34
        low, high = rounding.slack_code_value(2), rounding.slack_code_value(rounding.SLACK_CODE_MAX)
        if low <= exact <= high:
            assert value >= Fraction(8, 9) * exact * (1 - 2 * U)
    assert len(codes) > 200  # the samples reached most codes, the edges included
    assert {0, rounding.SLACK_CODE_MAX} <= codes


def test_a_slack_code_above_the_reach_code_stands_for_more_than_the_reach() -> None:
    """Step 6's skip: S > R(D) implies L(S) > D, for every code and for D across the range."""
    rng = np.random.default_rng(5)
    reaches = np.float32(np.concatenate([
        2.0 ** rng.uniform(-20, 6, 3000), [0.0, -0.0, -1.0, np.inf, np.nan, 2.0**-12, 15.5, 16.0],
        [float(rounding.slack_code_value(c)) for c in range(1, rounding.SLACK_CODE_MAX + 1)]]))
    values = [rounding.slack_code_value(c) for c in range(rounding.SLACK_CODE_MAX + 1)]
    for d in reaches:
        r = rounding.reach_code(d)
        for code in range(r + 1, rounding.SLACK_CODE_MAX + 1):
            assert values[code] > Fraction(float(d)), (code, float(d))
        if not np.isfinite(d) or d < 0:
            assert r == rounding.SLACK_CODE_MAX  # nothing is skipped


def test_slack_code_values_are_the_documented_range() -> None:
    assert rounding.slack_code_value(0) == 0
    assert rounding.slack_code_value(1) == Fraction(17, 16) * Fraction(1, 2**12)
    assert rounding.slack_code_value(16) == Fraction(1, 2**11)
    assert rounding.slack_code_value(rounding.SLACK_CODE_MAX) == Fraction(31, 2)
    steps = [rounding.slack_code_value(c + 1) / rounding.slack_code_value(c) for c in range(1, 255)]
    assert min(steps) > 1 and max(steps) <= Fraction(17, 16)
    with pytest.raises(ValueError):
        rounding.slack_code_value(256)


def test_the_c_codes_are_the_python_codes_bit_for_bit(exports, host_cc, tmp_path) -> None:  # noqa: ANN001
    """refgov_slack_code / refgov_reach_code of the generated source against slack_code / reach_code."""
    import re
    import subprocess

    source = exports("minimal", "float32").source
    start = source.index("#define REFGOV_SLACK_CODE_OFFSET")
    end = source.index("/* Smallest root", start)
    hc, s = _slack_samples(3000, 29)
    ys = np.concatenate([np.float32(hc - s), np.float32([0.0, -0.0, np.inf, -np.inf, 1e-45])])
    body = "\n".join(
        f"    printf(\"%d %d\\n\", refgov_slack_code({_c_float(y)}), refgov_reach_code({_c_float(abs(y))}));"
        for y in ys)
    program = (f"#include <stdio.h>\n#include <math.h>\ntypedef float refgov_real;\n"
               f"{source[start:end]}\nint main(void)\n{{\n{body}\n    return 0;\n}}\n")
    (tmp_path / "codes.c").write_text(program)
    cc = os.environ.get("CC") or "cc"
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Werror", "-Wno-unused-function",
                    "-o", str(tmp_path / "codes"), str(tmp_path / "codes.c")], check=True)
    out = subprocess.run([str(tmp_path / "codes")], check=True, capture_output=True, text=True)
    got = [tuple(map(int, line.split())) for line in out.stdout.splitlines()]
    want = [(rounding.slack_code(y), rounding.reach_code(abs(y))) for y in ys]
    assert got == want
    assert re.search(r"unsigned char slack\[REFGOV_ROWS\]", source)


def _c_float(value: np.float32) -> str:
    """A C float32 expression equal to value (hexadecimal, so exact; inf as 1/0.)."""
    if np.isinf(value):
        return "(-INFINITY)" if value < 0 else "INFINITY"
    return f"{float(value).hex()}f"

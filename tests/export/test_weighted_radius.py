"""The float32 export's weighted group radii ``||L Z_P||`` (refgov.export.rounding, step 5b).

A row is skipped when its threshold exceeds the group's computed radius; these tests check the
pieces against exact arithmetic, every skip the C arithmetic makes against brute force (random
states in the box and states on the set's boundary), and that the radii change only the cost:
the step's answers are those of the same export without them, bit for bit.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from refgov.export import c as c_module
from refgov.export import generate_c, rounding
from refgov.export.build import CGovernor, build_library


def _upper(rng: np.random.Generator, w: int) -> np.ndarray:
    L = np.triu(rng.normal(size=(w, w))).astype(np.float32)
    L[np.diag_indices(w)] = np.abs(L[np.diag_indices(w)]) + np.float32(0.5)
    return L


def test_weighted_norms_are_exact_and_refuse_a_lower_entry() -> None:
    rng = np.random.default_rng(4)
    L = _upper(rng, 5)
    rows = rng.normal(size=(20, 5))
    exact = rounding.weighted_norms_squared(L, rows)
    g = np.linalg.solve(L.astype(float).T, rows.T).T
    np.testing.assert_allclose([float(v) for v in exact], np.sum(g * g, axis=1), rtol=1e-12, atol=0.0)
    # exact: L^T g = H_i holds in rationals, so ||g||^2 is the rational the thresholds use
    bad = L.copy()
    bad[3, 1] = np.float32(0.25)
    with pytest.raises(ValueError):
        rounding.weighted_norms_squared(bad, rows)


def test_weighted_thresholds_are_the_largest_float32_with_the_offset() -> None:
    rng = np.random.default_rng(6)
    norms = [Fraction(float(v)) for v in rng.uniform(0.2, 9.0, 40)]
    h = rng.uniform(0.05, 50.0, 40)
    offset = Fraction(3, 10**5)
    t = rounding.weighted_skip_thresholds(norms, h, offset)
    margin = 2 * rounding.TINY + offset
    for i, norm2 in enumerate(norms):
        bound = Fraction(float(h[i])) ** 2
        assert (Fraction(float(t[i])) + margin) ** 2 * norm2 <= bound
        above = np.nextafter(t[i], np.float32(np.inf), dtype=np.float32)
        assert (Fraction(float(above)) + margin) ** 2 * norm2 > bound
    never = rounding.weighted_skip_thresholds([Fraction(1)], np.array([1e-5]), offset)
    assert never[0] == -np.finfo(np.float32).max  # h below the offset: the row is always evaluated


def _lift32(z: np.ndarray, exponents: np.ndarray) -> np.ndarray:
    """The C code's float32 lift: copies and one product per degree-2 monomial."""
    out = np.empty(exponents.shape[0], dtype=np.float32)
    for j, row in enumerate(exponents):
        factors = [i for i, e in enumerate(row) for _ in range(int(e))]
        out[j] = np.float32(1.0) if not factors else (
            z[factors[0]] if len(factors) == 1 else np.float32(z[factors[0]] * z[factors[1]]))
    return out


def _c_radius(export, g, Zh: np.ndarray) -> np.float32:  # noqa: ANN001
    """``fl(F * refgov_radius_k(Z))`` in the C code's order of operations."""
    z = [Zh[j] for j in g.columns]
    total = None
    for a, row in enumerate(g.weighting):
        y = None
        for q in range(a, len(row)):
            if row[q] != 0.0:
                term = np.float32(np.float32(row[q]) * z[q])
                y = term if y is None else np.float32(y + term)
        if y is not None:
            square = np.float32(y * y)
            total = square if total is None else np.float32(total + square)
    F = np.float32(export.settings["radius_factor"])
    return np.float32(F * np.sqrt(np.float32(total), dtype=np.float32))


def _boundary_states(export, rng: np.random.Generator, count: int) -> np.ndarray:  # noqa: ANN001
    """float32 points a hair inside and outside the exact set, on rays from the origin."""
    E, H, h = export.fields.exponents, export.H, export.h
    span = np.maximum(np.abs(export.box_lower), np.abs(export.box_upper)).astype(float)
    out = []
    for _ in range(count):
        direction = rng.normal(size=E.shape[1]) * span
        low, high = 0.0, 1.0
        for _ in range(40):
            middle = 0.5 * (low + high)
            worst = np.max(H @ np.prod((middle * direction)[None, :] ** E, axis=1) - h)
            low, high = (middle, high) if worst <= 0.0 else (low, middle)
        for step in low * (1.0 + np.array([-1e-6, 0.0, 1e-6])):
            out.append(np.float32(step * direction))
    return np.array(out)


def test_every_skip_of_the_weighted_radius_holds_in_exact_arithmetic(exports) -> None:  # noqa: ANN001
    export = exports("minimal", "float32")
    weighted = [g for g in export.groups if g.weighting is not None]
    assert len(weighted) >= 4  # the big groups carry a weighting
    E = export.fields.exponents
    rng = np.random.default_rng(12)
    lo, hi = export.box_lower.astype(float), export.box_upper.astype(float)
    random = np.float32(rng.uniform(lo, hi, size=(300, len(lo))))
    states = np.concatenate([random, _boundary_states(export, rng, 100)])
    states = states[np.all((states >= export.box_lower) & (states <= export.box_upper), axis=1)]
    skipped = checked_exactly = 0
    for z in states:
        Zh = _lift32(z, E)
        Z = np.prod(z.astype(float)[None, :] ** E, axis=1)  # exact: products of two float32
        for g in weighted:
            q = _c_radius(export, g, Zh)
            rows = np.arange(g.start, g.stop)[export.thresholds[g.start:g.stop] > q]
            skipped += rows.size
            values = export.H[rows] @ Z - export.h[rows]
            assert np.all(values < 1e-9)
            for i in rows[values > -1e-9]:  # close calls: decide them in rationals
                checked_exactly += 1
                exact = sum(Fraction(float(a)) * Fraction(float(b)) for a, b in zip(export.H[i], Z) if a)
                assert exact <= Fraction(float(export.h[i]))
    assert skipped > 0.3 * len(states) * sum(g.rows for g in weighted)


@pytest.mark.parametrize("lifting, every", [("minimal", 1), ("full", 3)])
def test_the_weighted_radii_change_only_the_cost(lifting: str, every: int, exports, compiled,  # noqa: ANN001
                                                 replay, designs, cache_dir,  # noqa: ANN001
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """The export without weightings (every group's radius ``||Z_P||``, as before them) answers
    the replayed states with the same v, kappa and flag, bit for bit."""
    weighted, after = exports(lifting, "float32"), compiled(lifting, "float32")  # before the patch
    with monkeypatch.context() as patch:
        patch.setattr(c_module, "WEIGHTING_MIN_ROWS_PER_COLUMN", 10**9)
        plain = generate_c(designs[lifting], "float32")
    assert all(g.weighting is None for g in plain.groups)
    assert any(g.weighting is not None for g in weighted.groups)
    before = CGovernor(plain, build_library(plain, cache_dir))
    for x, v_prev, v_nom in zip(replay.x[::every], replay.v_prev[::every], replay.v_nom[::every]):
        v0, k0, ok0 = before.step_trusted(x, v_prev, v_nom)
        v1, k1, ok1 = after.step_trusted(x, v_prev, v_nom)
        assert ok0 == ok1 and np.float32(k0).tobytes() == np.float32(k1).tobytes()
        assert np.asarray(v0, np.float32).tobytes() == np.asarray(v1, np.float32).tobytes()

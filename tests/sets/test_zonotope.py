"""Tests of refgov.core.sets.zonotope against vertex enumeration of small zonotopes."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import ConfigError
from refgov.core.sets.zonotope import Zonotope
from robust_helpers import corners, random_zonotope

RTOL, ATOL = 1e-12, 1e-12


def random_cases(seed: int) -> list[Zonotope]:
    rng = np.random.default_rng(seed)
    return [random_zonotope(rng, int(rng.integers(1, 5)), int(rng.integers(0, 6)),
                            centered=bool(rng.integers(0, 2))) for _ in range(12)]


@pytest.mark.parametrize("seed", [0, 1])
def test_support_radius_and_hull_equal_vertex_enumeration(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    for Z in random_cases(seed):
        V = corners(Z)
        D = rng.standard_normal((7, Z.dim))
        np.testing.assert_allclose(Z.support(D), np.max(D @ V.T, axis=1), rtol=RTOL, atol=ATOL)
        assert Z.support(D[0]) == pytest.approx(float(np.max(V @ D[0])), rel=RTOL, abs=ATOL)
        np.testing.assert_allclose(Z.radius(), np.max(np.abs(V), axis=0), rtol=RTOL, atol=ATOL)
        lo, hi = Z.interval_hull()
        np.testing.assert_allclose(lo, V.min(axis=0), rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(hi, V.max(axis=0), rtol=RTOL, atol=ATOL)


def test_linear_map_sum_and_scaling_equal_vertex_enumeration() -> None:
    rng = np.random.default_rng(7)
    for Z in random_cases(3):
        M = rng.standard_normal((3, Z.dim))
        D = rng.standard_normal((5, 3))
        image = Z.linear_map(M)
        assert image.dim == 3 and image.n_generators == Z.n_generators
        np.testing.assert_allclose(image.support(D), np.max(D @ (corners(Z) @ M.T).T, axis=1),
                                   rtol=RTOL, atol=ATOL)
        Y = random_zonotope(rng, Z.dim, int(rng.integers(0, 4)), centered=False)
        S = Z + Y
        assert S.n_generators == Z.n_generators + Y.n_generators
        pair_sums = (corners(Z)[:, None, :] + corners(Y)[None, :, :]).reshape(-1, Z.dim)
        E = rng.standard_normal((5, Z.dim))
        np.testing.assert_allclose(S.support(E), np.max(E @ pair_sums.T, axis=1),
                                   rtol=1e-11, atol=1e-11)
        for s in (0.0, 0.4, -1.7):
            np.testing.assert_allclose(Z.scaled(s).support(E),
                                       np.max(E @ (s * corners(Z)).T, axis=1),
                                       rtol=RTOL, atol=ATOL)


def test_box_and_origin() -> None:
    Z = Zonotope.from_box([-1.0, 2.0], [3.0, 2.5])
    assert Z.dim == 2 and Z.n_generators == 2
    V = corners(Z)
    assert {tuple(v) for v in V} == {(-1.0, 2.0), (-1.0, 2.5), (3.0, 2.0), (3.0, 2.5)}
    lo, hi = Z.interval_hull()
    np.testing.assert_array_equal(lo, [-1.0, 2.0])
    np.testing.assert_array_equal(hi, [3.0, 2.5])
    np.testing.assert_array_equal(Z.radius(), [3.0, 2.5])
    O = Zonotope.origin(3)
    assert O.n_generators == 0
    np.testing.assert_array_equal(O.support(np.eye(3)), np.zeros(3))
    assert (O + O.scaled(2.0)).n_generators == 0
    assert "dim=3" in repr(O)


def test_arrays_are_read_only_copies() -> None:
    c = np.zeros(2)
    Z = Zonotope(c, np.eye(2))
    c[0] = 5.0
    assert Z.center[0] == 0.0
    with pytest.raises(ValueError):
        Z.generators[0, 0] = 2.0


@pytest.mark.parametrize(
    "make",
    [
        lambda: Zonotope(np.zeros(2), np.eye(3)),
        lambda: Zonotope(np.zeros((2, 1)), np.eye(2)),
        lambda: Zonotope(np.zeros(0), np.zeros((0, 0))),
        lambda: Zonotope(np.array([np.nan, 0.0]), np.eye(2)),
        lambda: Zonotope(np.zeros(2), np.ones(2)),
        lambda: Zonotope(np.zeros(2), "x"),
        lambda: Zonotope.from_box([1.0, 0.0], [0.0, 1.0]),
        lambda: Zonotope.from_box([0.0], [1.0, 2.0]),
        lambda: Zonotope.from_box([-np.inf], [1.0]),
        lambda: Zonotope.origin(0),
        lambda: Zonotope.from_box([0.0], [1.0]) + Zonotope.origin(2),
        lambda: Zonotope.origin(2).support(np.ones(3)),
        lambda: Zonotope.origin(2).linear_map(np.ones((2, 3))),
        lambda: Zonotope.origin(2).scaled(np.inf),
    ],
)
def test_bad_input_raises_config_error(make) -> None:  # noqa: ANN001
    with pytest.raises(ConfigError):
        make()

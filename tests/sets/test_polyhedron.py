"""Tests of refgov.core.sets.polyhedron against boxes and simplices known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from refgov.base.errors import UnboundedSetError
from refgov.core.sets import EmptySetError, Polyhedron, box

RTOL, ATOL = 1e-9, 1e-9


def simplex(n: int) -> Polyhedron:
    """The standard simplex ``{x >= 0, sum x <= 1}``."""
    return Polyhedron(np.vstack([-np.eye(n), np.ones(n)]), np.append(np.zeros(n), 1.0))


def test_rows_are_normalised_and_zero_rows_dropped() -> None:
    P = Polyhedron([[3.0, 4.0], [0.0, 0.0], [0.0, -2.0]], [10.0, 5.0, 4.0])
    assert P.n_rows == 2 and P.dim == 2
    np.testing.assert_allclose(P.H, [[0.6, 0.8], [0.0, -1.0]], rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(P.h, [2.0, 2.0], rtol=RTOL, atol=ATOL)
    assert not P.H.flags.writeable and not P.h.flags.writeable
    assert "dim=2" in repr(P) and "n_rows=2" in repr(P)


def test_zero_row_with_negative_bound_is_empty() -> None:
    P = Polyhedron([[1.0, 0.0], [0.0, 0.0]], [1.0, -1e-3])
    assert P.is_empty()
    assert not P.contains([0.0, 0.0])
    with pytest.raises(EmptySetError):
        P.chebyshev_centre()


def test_contains_point_and_batch() -> None:
    B = box([-1.0, 0.0], [1.0, 2.0])
    assert B.contains([1.0, 2.0])  # on the boundary
    assert not B.contains([1.0 + 1e-6, 0.0])
    assert B.contains([1.0 + 1e-10, 0.0])  # within MEMBERSHIP_TOL
    inside = B.contains(np.array([[0.0, 1.0], [2.0, 1.0], [-1.0, 0.0]]))
    np.testing.assert_array_equal(inside, [True, False, True])
    with pytest.raises(ValueError):
        B.contains([0.0, 0.0, 0.0])


def test_support_of_box_and_simplex() -> None:
    rng = np.random.default_rng(0)
    lo, hi = np.array([-1.0, -2.0, 0.5]), np.array([3.0, -1.0, 4.0])
    B = box(lo, hi)
    S = simplex(3)
    for _ in range(5):
        c = rng.standard_normal(3)
        np.testing.assert_allclose(B.support(c), np.sum(np.maximum(c * lo, c * hi)),
                                   rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(S.support(c), max(0.0, c.max()), rtol=RTOL, atol=ATOL)


def test_coordinate_bounds_and_bounding_box() -> None:
    S = simplex(3)
    lo, hi = S.coordinate_bounds()
    np.testing.assert_allclose(lo, np.zeros(3), rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(hi, np.ones(3), rtol=RTOL, atol=ATOL)
    assert S.bounding_box().same_representation(box(np.zeros(3), np.ones(3)))


def test_unbounded_sets() -> None:
    half = Polyhedron([[1.0, 1.0]], [1.0])
    assert not half.is_bounded()
    with pytest.raises(UnboundedSetError):
        half.support([1.0, 0.0])
    with pytest.raises(UnboundedSetError):
        half.coordinate_bounds()
    with pytest.raises(UnboundedSetError):
        half.chebyshev_centre()
    # A pointed cone has full-rank H but is unbounded; a slab too.
    assert not Polyhedron([[-1.0, 0.0], [0.0, -1.0], [1.0, -1.0]], [0.0, 0.0, 0.0]).is_bounded()
    assert not Polyhedron([[1.0, 0.0], [-1.0, 0.0]], [1.0, 1.0]).is_bounded()
    assert simplex(4).is_bounded()
    assert Polyhedron([[1.0], [-1.0]], [-1.0, -1.0]).is_bounded()  # empty is bounded


def test_is_empty() -> None:
    assert not simplex(2).is_empty()
    assert Polyhedron([[1.0, 0.0], [-1.0, 0.0]], [-1.0, 0.5]).is_empty()  # x >= 1 and x <= -0.5


def test_chebyshev_centre_and_interior_point() -> None:
    centre, radius = box([0.0, 0.0], [2.0, 2.0]).chebyshev_centre()
    np.testing.assert_allclose(centre, [1.0, 1.0], rtol=RTOL, atol=1e-8)
    np.testing.assert_allclose(radius, 1.0, rtol=RTOL, atol=ATOL)
    # Simplex in 2-D: incircle radius of the (1,1,sqrt 2) right triangle is 1 - 1/sqrt 2.
    _, r = simplex(2).chebyshev_centre()
    np.testing.assert_allclose(r, 1.0 - 1.0 / np.sqrt(2.0), rtol=1e-8, atol=ATOL)
    half = Polyhedron([[1.0, 0.0]], [1.0])
    p = half.interior_point()
    assert half.H @ p < half.h - 0.5
    flat = Polyhedron([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], [0.0, 0.0, 1.0, 1.0])
    with pytest.raises(EmptySetError):
        flat.interior_point()


@pytest.mark.parametrize("method", ["daqp", "lp"])
def test_minimal_removes_redundant_and_duplicate_rows(method: str) -> None:
    lo, hi = -np.ones(2), np.array([1.0, 2.0])
    B = box(lo, hi)
    extra_H = np.array([[1.0, 1.0], [2.0, 0.0], [1.0, 0.0], [0.0, 5.0]])
    extra_h = np.array([10.0, 2.0, 1.5, 10.0])  # loose, duplicate (scaled), looser, same as x2<=2
    P = Polyhedron(np.vstack([B.H, extra_H]), np.concatenate([B.h, extra_h]))
    M = P.minimal(method)
    assert M.same_representation(B)
    assert M.same_set_as(P)


def test_intersect() -> None:
    P = box([-1.0, -1.0], [1.0, 1.0]).intersect(Polyhedron([[1.0, 1.0]], [0.0]))
    assert P.n_rows == 5
    np.testing.assert_allclose(P.support([1.0, 1.0]), 0.0, rtol=RTOL, atol=ATOL)
    with pytest.raises(ValueError):
        P.intersect(box([0.0], [1.0]))


def test_same_representation_up_to_order_and_scaling() -> None:
    rng = np.random.default_rng(5)
    H = rng.standard_normal((6, 3))
    h = rng.uniform(0.5, 2.0, 6)
    P = Polyhedron(H, h)
    perm = rng.permutation(6)
    scale = rng.uniform(0.1, 100.0, 6)
    Q = Polyhedron(H[perm] * scale[:, None], h[perm] * scale)
    assert P.same_representation(Q) and Q.same_representation(P)
    h2 = h.copy()
    h2[2] *= 1.001
    assert not P.same_representation(Polyhedron(H, h2))
    assert not P.same_representation(Polyhedron(H[:5], h[:5]))
    assert not P.same_representation(Polyhedron(-H, h))


def test_same_set_as_compares_sets_not_rows() -> None:
    B = box([0.0, 0.0], [1.0, 1.0])
    redundant = B.intersect(Polyhedron([[1.0, 1.0]], [3.0]))
    assert B.same_set_as(redundant) and not B.same_representation(redundant)
    assert not B.same_set_as(box([0.0, 0.0], [1.0, 1.1]))

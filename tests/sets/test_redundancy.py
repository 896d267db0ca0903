"""Tests of refgov.core.sets.redundancy: daqp.minrep against the LP method."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from refgov.core.sets import EmptySetError, Polyhedron, lp, remove_redundant_rows
from refgov.core.sets.redundancy import normalise_rows, unique_rows

METHODS = ["daqp", "lp"]


def random_polytope_with_junk(
    seed: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tangent half-planes of a sphere (all facets), plus redundant, duplicated, rescaled rows.

    Returns ``H, h`` (shuffled, rows rescaled by factors from 1e-4 to 1e4) and the facet rows
    ``F, f`` that a minimal representation must consist of.
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    k = int(rng.integers(n + 2, 4 * n + 4))
    F = rng.standard_normal((k, n))
    F /= np.linalg.norm(F, axis=1, keepdims=True)
    f = rng.uniform(0.5, 2.0, k)
    # Redundant rows: positive combinations of two facets with a looser bound.
    j = rng.integers(0, k, size=(k, 2))
    w = rng.uniform(0.2, 1.0, size=(k, 2))
    R = w[:, :1] * F[j[:, 0]] + w[:, 1:] * F[j[:, 1]]
    r = w[:, 0] * f[j[:, 0]] + w[:, 1] * f[j[:, 1]] + rng.uniform(1e-3, 1.0, k)
    # Duplicates (exact and scaled) and a looser parallel copy.
    d = rng.integers(0, k, size=3)
    H = np.vstack([F, R, F[d], 3.0 * F[d[:1]], F[d[1:2]]])
    h = np.concatenate([f, r, f[d], 3.0 * f[d[:1]], f[d[1:2]] + 0.5])
    scale = 10.0 ** rng.uniform(-4, 4, H.shape[0])
    perm = rng.permutation(H.shape[0])
    return H[perm] * scale[perm, None], h[perm] * scale[perm], F, f


def true_facets(F: np.ndarray, f: np.ndarray) -> Polyhedron:
    """The facets among F (a random half-plane set may itself hold redundant rows)."""
    keep = remove_redundant_rows(F, f, "lp")
    return Polyhedron(F[keep], f[keep])


@settings(max_examples=12, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_daqp_agrees_with_lp(seed: int) -> None:
    H, h, F, f = random_polytope_with_junk(seed)
    expected = true_facets(F, f)
    results = {}
    for method in METHODS:
        keep = remove_redundant_rows(H, h, method)
        assert np.all(np.diff(keep) > 0)
        results[method] = Polyhedron(H[keep], h[keep])
        assert results[method].same_representation(expected, rtol=1e-9, atol=1e-9), method
    assert results["daqp"].same_set_as(Polyhedron(H, h))


@pytest.mark.parametrize("method", METHODS)
def test_hand_made_square(method: str) -> None:
    H = np.array([[1, 0], [0, 1], [-1, 0], [0, -1], [1, 1], [2, 0], [0, 1], [0, 0]], float)
    h = np.array([1, 1, 1, 1, 5, 2, 1, 3], float)
    keep = remove_redundant_rows(H, h, method)
    # One of the two copies of each duplicated row survives; x + y <= 5 and 0 <= 3 do not.
    assert len(keep) == 4
    assert 4 not in keep and 7 not in keep
    assert len({0, 5} & set(keep)) == 1 and len({1, 6} & set(keep)) == 1


@pytest.mark.parametrize("method", METHODS)
def test_unbounded_sets_are_handled(method: str) -> None:
    """A wedge with a redundant row: LPs stay bounded thanks to the relaxed tested row."""
    H = np.array([[-1.0, 0.0], [0.0, -1.0], [-1.0, -1.0]])
    h = np.array([0.0, 0.0, 1.0])
    assert list(remove_redundant_rows(H, h, method)) == [0, 1]


@pytest.mark.parametrize("method", METHODS)
def test_empty_set_raises(method: str) -> None:
    with pytest.raises(EmptySetError):
        remove_redundant_rows([[1.0], [-1.0]], [-1.0, -1.0], method)
    with pytest.raises(EmptySetError):
        remove_redundant_rows([[1.0], [0.0]], [1.0, -1.0], method)


def test_unknown_method() -> None:
    with pytest.raises(ValueError):
        remove_redundant_rows([[1.0]], [1.0], "cdd")  # type: ignore[arg-type]


def test_normalise_and_unique_rows() -> None:
    Hn, hn, index, infeasible = normalise_rows([[0.0, 2.0], [0.0, 0.0], [0.0, 5.0]], [2, 1, 3])
    np.testing.assert_allclose(Hn, [[0.0, 1.0], [0.0, 1.0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(hn, [1.0, 0.6], rtol=1e-15, atol=0)
    assert list(index) == [0, 2] and not infeasible
    assert list(unique_rows(Hn, hn)) == [1]  # the tighter copy


def test_one_daqp_pass_on_a_maximal_admissible_set_agrees_with_lp() -> None:
    """MOAS rows ``H A^k`` are nearly parallel from one k to the next, which is where one
    ``daqp.minrep`` pass was seen to keep a redundant row in some orders; the order used must
    give exactly the LP method's rows, and a confirming pass must change nothing."""
    from refgov.core.sets import maximal_admissible_set
    from sets_helpers import lightly_damped_matrix, symmetric_constraints

    rng = np.random.default_rng(2)
    A = lightly_damped_matrix(rng, 8, 0.99)
    H, h = symmetric_constraints(rng, 8, 4)
    rows = maximal_admissible_set(A, H, h, remove_redundant=False).polyhedron
    assert rows.n_rows > 200
    by_lp = remove_redundant_rows(rows.H, rows.h, "lp")
    one_pass = remove_redundant_rows(rows.H, rows.h, "daqp")
    confirmed = remove_redundant_rows(rows.H, rows.h, "daqp", confirm=True)
    assert list(one_pass) == list(by_lp) == list(confirmed)


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_badly_scaled_rows_keep_every_facet_that_daqp_would_drop(seed: int) -> None:
    """Rows whose coefficients on two coordinates are 1e-4 (those coordinates range over +-1e4,
    as a lagged design's lag states do against its angles): ``daqp.minrep`` alone drops facets
    there (measured: 1-3 of ~235 per polytope, by up to 0.18 of a normalised bound), which
    enlarges the set. The kept rows must imply every original row (one LP each). (Seeds where
    daqp 0.11 drops 1-3 facets; the first assertion says when an upgrade stops doing so.)"""
    import daqp

    rng = np.random.default_rng(seed)
    n = 10
    S = np.diag(np.r_[np.ones(8), 1e-4, 1e-4])
    H = np.vstack([rng.normal(size=(400, n)) @ S, S, -S])
    h = rng.uniform(0.5, 1.5, H.shape[0])
    Hn = H / np.linalg.norm(H, axis=1)[:, None]
    hn = h / np.linalg.norm(H, axis=1)
    raw = np.asarray(daqp.minrep(np.ascontiguousarray(Hn[::-1]), np.ascontiguousarray(hn[::-1])))[::-1]
    raw_kept = np.flatnonzero(raw == 0)
    lost = [i for i in range(Hn.shape[0])
            if lp.maximise(Hn[i], Hn[raw_kept], hn[raw_kept], allow_unbounded=True).value > hn[i] + 1e-7]
    assert lost, "daqp kept every facet here: the test no longer shows the defect it guards against"
    kept = remove_redundant_rows(H, h, "daqp")
    assert set(lost) <= set(kept.tolist())
    for i in range(Hn.shape[0]):
        assert lp.maximise(Hn[i], Hn[kept], hn[kept], allow_unbounded=True).value <= hn[i] + 1e-7
    assert kept.size <= raw_kept.size + len(lost) + 2  # the restored facets, not the redundant rows

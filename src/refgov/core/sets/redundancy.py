"""Redundancy removal for H-representations ``{x : H x <= h}``.

Two methods, which the tests cross-check:

- ``"daqp"``: ``daqp.minrep`` (a dual active-set minimal-representation algorithm). It gave wrong
  answers on rows that were not normalised (docs/design.md section 7), so rows are always normalised
  to unit 2-norm and exact duplicates merged before it is called (it keeps both copies of a
  duplicated row). One pass, rows newest-first (reversed). Its known failure is keeping a
  redundant row, depending on the order (never dropping a facet, in every order measured);
  ``confirm=True`` repeats it on the survivors until nothing more drops.
- ``"lp"``: one LP per row, ``max a_i x`` over the rows still kept with row ``i`` itself relaxed by
  1 (so that the LP is bounded); row ``i`` is redundant if the maximum is ``<= h_i + tol``. Rows
  found redundant are dropped before the next test, so one of two duplicates survives.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from refgov.base import constants
from refgov.base.errors import ConfigError, EmptySetError
from refgov.core.sets import lp
from refgov.core.sets.rows import normalise_rows

__all__ = [
    "RedundancyMethod",
    "merged_bounds",
    "remove_redundant_rows",
    "unique_rows",
]

RedundancyMethod = Literal["daqp", "lp"]

#: Decimals to which normalised rows are rounded when looking for duplicated directions.
_DUPLICATE_DECIMALS = 10

#: Passes of ``daqp.minrep`` at most with ``confirm=True`` (each on the previous survivors,
#: order reversed).
_DAQP_MAX_PASSES = 4


def unique_rows(
    Hn: NDArray[np.float64], hn: NDArray[np.float64], tol: float = constants.REDUNDANCY_TOL
) -> NDArray[np.intp]:
    """Indices of normalised rows to keep so that no direction appears twice.

    Rows with the same direction (to ``1e-10``) are one constraint, the smallest of their bounds.
    Which of them stands for it is not decided by that bound's last bits: of the rows whose bound
    is within ``tol`` of the smallest, the first in the input is kept. (The angle rows of the
    quadrotor and the box rows of the same coordinates have bounds that agree to 1e-16; deciding
    between them by round-off moved 320 rows of ``O_inf,Z`` between two BLAS kernels.) Use
    :func:`merged_bounds` for the bound each kept row stands for. Returned in increasing order.

    Parameters
    ----------
    Hn : numpy.ndarray, shape (m, n)
        Rows normalised to unit norm.
    hn : numpy.ndarray, shape (m,)
        Their bounds.
    tol : float, default ``constants.REDUNDANCY_TOL``
        Bounds within ``tol`` of a direction's smallest count as equal (the first row is kept).
    """
    if Hn.shape[0] == 0:
        return np.zeros(0, dtype=np.intp)
    first, _ = _direction_groups(Hn, hn, tol)
    return first


def merged_bounds(
    Hn: NDArray[np.float64], hn: NDArray[np.float64], tol: float = constants.REDUNDANCY_TOL
) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """:func:`unique_rows` and, for each kept row, the smallest bound of its direction.

    Parameters
    ----------
    Hn, hn, tol
        As for :func:`unique_rows`.
    """
    if Hn.shape[0] == 0:
        return np.zeros(0, dtype=np.intp), np.zeros(0)
    return _direction_groups(Hn, hn, tol)


def _direction_groups(
    Hn: NDArray[np.float64], hn: NDArray[np.float64], tol: float
) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    key = np.round(Hn, _DUPLICATE_DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0
    # Sort by direction, then position, so that each direction is one run of its rows in input
    # order.
    order = np.lexsort((np.arange(hn.size), *key.T[::-1]))
    sorted_key = key[order]
    starts = np.ones(order.size, dtype=bool)
    starts[1:] = np.any(sorted_key[1:] != sorted_key[:-1], axis=1)
    group = np.cumsum(starts) - 1
    smallest = np.full(int(group[-1]) + 1, np.inf)
    np.minimum.at(smallest, group, hn[order])
    # The first row (input order) of each direction whose bound is within tol of the smallest.
    # Within a run the rows are in input order, so a run's first candidate is the one.
    candidates = np.flatnonzero(hn[order] <= smallest[group] + tol)
    _, first = np.unique(group[candidates], return_index=True)
    chosen = order[candidates[first]]
    by_position = np.argsort(chosen)
    return chosen[by_position], smallest[by_position]


def remove_redundant_rows(
    H: ArrayLike,
    h: ArrayLike,
    method: RedundancyMethod = "daqp",
    *,
    tol: float = constants.REDUNDANCY_TOL,
    confirm: bool = False,
) -> NDArray[np.intp]:
    """Indices of the rows of ``{x : H x <= h}`` that form a minimal representation.

    Parameters
    ----------
    H : array_like, shape (m, n)
    h : array_like, shape (m,)
    method : {"daqp", "lp"}
        ``daqp.minrep`` on normalised rows, or one HiGHS LP per row.
    tol : float
        A normalised row is redundant if its maximum over the others is ``<= h_i + tol``
        (LP method; daqp uses its own tolerances, which its Python interface does not expose).
    confirm : bool
        daqp method: repeat ``daqp.minrep`` on the survivors (order reversed) until nothing more
        drops. Each confirming pass costs about as much as the first; on the 44-dim lifted set
        (1,929 rows) it never dropped anything after the first, reversed pass.

    Returns
    -------
    ndarray of int
        Increasing indices into the rows of ``H``. Zero rows are never kept.

    Raises
    ------
    EmptySetError
        If the set is empty (an LP is infeasible or a zero row has ``h < 0``).
    SolverError
        If an LP fails.
    """
    Hn, hn, index, infeasible = normalise_rows(H, h)
    if infeasible:
        raise EmptySetError("a zero row with negative bound makes the set empty")
    keep = unique_rows(Hn, hn)
    Hn, hn, index = Hn[keep], hn[keep], index[keep]
    if method not in ("daqp", "lp"):
        raise ConfigError(f"unknown redundancy method {method!r} (use 'daqp' or 'lp')")
    if Hn.shape[0] == 0:
        return index
    feasible = lp.maximise(np.zeros(Hn.shape[1]), Hn, hn, allow_infeasible=True)
    if feasible.status == "infeasible":
        raise EmptySetError("the polyhedron is empty")
    if Hn.shape[0] == 1:
        return index
    if method == "daqp":
        kept = _daqp_keep(Hn, hn, _DAQP_MAX_PASSES if confirm else 1)
        kept = _restore_dropped_facets(Hn, hn, kept)
    else:
        kept = _lp_keep(Hn, hn, tol)
    return index[kept]


def _daqp_keep(
    Hn: NDArray[np.float64], hn: NDArray[np.float64], passes: int
) -> NDArray[np.intp]:
    """``daqp.minrep``, rows newest-first; up to ``passes`` passes, each on the survivors in
    reversed order, stopping when nothing drops.

    Measured on the 44-dim lifted set (1,929 rows, 1,479 facets by one LP per row): the reversed
    order gave exactly the facets in 0.29 s; the forward order kept 2 redundant rows (normalised
    margin 0.022, not a tolerance effect: each is almost parallel, cosine 0.997, to a facet) in
    0.41-0.88 s; of 6 random orders and 4 orders by slack, one more kept 1 redundant row. No
    order dropped a facet. A second pass after the reversed one found nothing and cost 0.3 s.
    """
    import daqp  # lazy: only this method needs it

    kept = np.arange(Hn.shape[0])[::-1]
    for _ in range(max(1, int(passes))):
        is_redundant = np.asarray(
            daqp.minrep(np.ascontiguousarray(Hn[kept]), np.ascontiguousarray(hn[kept]))
        )
        survivors = kept[is_redundant == 0]
        if survivors.size == kept.size:
            break
        kept = survivors[::-1]
    return np.sort(kept)


def _restore_dropped_facets(Hn: NDArray[np.float64], hn: NDArray[np.float64],
                            kept: NDArray[np.intp]) -> NDArray[np.intp]:
    """``kept`` plus every row ``daqp.minrep`` dropped that the kept rows do not imply.

    daqp's tolerances are its own and not exposed. With coordinates of very different ranges
    (a lagged design's lag states span +-100 against O(1) for the rest, so their normalised
    coefficients are ~1e-4) it was measured to drop rows that are not redundant: an O_inf,Z1 of
    1,552 rows, robustly invariant to 4e-12, came back with 1,324, which four rows exceeded by
    2.9e-4. Dropping a facet enlarges the set, so each dropped row is checked by an LP over the
    kept ones (one warm-started model) and kept if its maximum exceeds its bound by more than
    ``REGION_INVARIANCE_TOL`` (solved again on a fresh model first: a warm solve may overshoot by
    its tolerance). Rows implied by the kept ones stay implied by any superset of them, so one
    pass suffices; a restored row that another restored row implies only repeats a facet.
    """
    dropped = np.setdiff1d(np.arange(Hn.shape[0]), kept)
    if dropped.size == 0:
        return kept
    if np.all(hn[kept] >= 0.0):  # the origin is inside: the warm dual model of the MOAS loops
        model = lp.IncrementalMaximiser(Hn.shape[1], Hn[kept], hn[kept])
        model.bound_by_tested_row(True)
        chain = dropped[lp.warm_start_order(Hn[dropped])]  # each LP warm from a similar one
        by_row = {j: model.maximise(Hn[j], hn[j] + 1.0)[0] for j in chain}  # capped at h_j + 1
        values = [by_row[j] for j in dropped]
    else:
        values = [r.value for r in lp.maximise_each(Hn[dropped], Hn[kept], hn[kept], allow_unbounded=True)]
    over = [j for j, v in zip(dropped, values) if v > hn[j] + constants.REGION_INVARIANCE_TOL]
    restore = [j for j in over if lp.maximise(Hn[j], Hn[kept], hn[kept], allow_unbounded=True).value
               > hn[j] + constants.REGION_INVARIANCE_TOL]
    return np.sort(np.concatenate([kept, np.asarray(restore, dtype=np.intp)])) if restore else kept


def _lp_keep(Hn: NDArray[np.float64], hn: NDArray[np.float64], tol: float) -> NDArray[np.intp]:
    m = Hn.shape[0]
    alive = np.ones(m, dtype=bool)
    for i in range(m):
        alive[i] = False
        G = np.vstack([Hn[alive], Hn[i]])
        g = np.append(hn[alive], hn[i] + 1.0)  # tested row relaxed by 1: the LP is bounded
        res = lp.maximise(Hn[i], G, g)  # feasible: the set is non-empty
        alive[i] = res.value > hn[i] + tol
    return np.flatnonzero(alive)

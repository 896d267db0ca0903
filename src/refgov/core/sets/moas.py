"""Maximal output admissible sets (Gilbert & Tan, IEEE TAC 36(9), 1991).

For ``x+ = A x`` with constraints ``H x <= h`` at every step, the maximal output admissible set
is ``O_inf = {x : H A^k x <= h, k = 0, 1, ...}``. With ``A`` Schur stable, ``0`` in the interior
of ``{H x <= h}`` and ``O_inf`` bounded, it is finitely determined: with
``O_t = {x : H A^k x <= h, k = 0..t}``, ``O_inf = O_t*`` for the smallest ``t*`` such that every
row of ``H A^(t*+1)`` is implied by ``O_t*``.

Two implementations compute the same set and the same ``t*``:

- ``method="reference"``: the textbook loop, one ``scipy.optimize.linprog`` per candidate row per
  step; rows found implied are not added (they change nothing). Obviously correct, slow.
- ``method="fast"`` (docs/design.md section 7): row retirement, one persistent HiGHS model in dual
  form, a saved basis per output row, and points of the current set as certificates of
  non-redundancy before any LP: stored LP maximisers, and a short active-set ascent from the
  best of them along the tested row. A system that separates into independent blocks (no entry
  of ``A`` and no constraint row couples them) is solved block by block: its admissible set is
  the product of the blocks' sets, ``t*`` the largest of theirs, and a row is redundant exactly
  when it is redundant in its own block.

Every redundancy LP bounds the tested row by its own bound + 1, so it is bounded while ``O_t``
is not (HiGHS presolve may report unbounded LPs as infeasible).

This module is long because the fast loop, the plain reference loop it is checked against, the row
preparation they share, the block decomposition and the LP-free redundancy certificates are one
algorithm whose variants must stay in step.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from refgov.base import constants
from refgov.base.errors import (
    ConfigError,
    IterationLimitError,
    NotStableError,
    OriginNotInteriorError,
    SolverError,
    UnboundedSetError,
)
from refgov.core.sets.lp import IncrementalMaximiser, SavedBasis
from refgov.core.sets.polyhedron import Polyhedron
from refgov.core.sets.redundancy import merged_bounds, remove_redundant_rows
from refgov.core.sets.rows import normalise_rows
from refgov.core.reproducible import matmul, row_norms, solve, vector_norm
from refgov.core.systems import as_discrete_matrix, spectral_radius

__all__ = [
    "MOASMethod",
    "MOASResult",
    "ProgressCallback",
    "constant_reference_admissible_set",
    "independent_blocks",
    "maximal_admissible_set",
]

MOASMethod = Literal["fast", "reference"]

#: ``progress(t, rows_total, rows_active)`` is called after every step ``t``.
ProgressCallback = Callable[[int, int, int], None]

#: ``step_bounds(k, rows)``: the bounds of the candidate rows ``H_i A^k`` for the indices ``rows``
#: of the prepared (normalised) output rows, in their scale (robust sets tighten them with ``k``).
#: ``None`` everywhere below means the nominal constant bounds ``h_i``.
StepBounds = Callable[[int, NDArray[np.intp]], NDArray[np.float64]]

#: ``tightening(Hn, hn, index)`` builds the :data:`StepBounds` of the prepared rows ``Hn x <= hn``
#: (``index``: their rows in the caller's ``H``); it may raise before any LP is solved.
Tightening = Callable[[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp]], StepBounds]


@dataclass(frozen=True)
class MOASResult:
    """A computed maximal output admissible set.

    Attributes
    ----------
    polyhedron : Polyhedron
        The set (its non-redundant rows, unless ``remove_redundant=False``).
    t_star : int
        Finite-determination index: the smallest ``t`` with every row of ``H A^(t+1)`` implied
        by ``O_t``.
    rows_total : int
        Rows kept during the iteration (found not implied when added), before the final
        redundancy removal.
    rows : int
        Rows of :attr:`polyhedron`.
    seconds : float
        Wall time of the computation (checks included).
    lp_count : int
        Redundancy LPs solved during the iteration (the final removal not included).
    method : str
        ``"fast"`` or ``"reference"``.
    certificates : int
        Rows shown not implied by a point of the set (a stored LP maximiser or the end of a
        short ascent from one), without an LP (fast method).
    blocks : int
        Independent blocks the fast method solved separately (1 when nothing separates).
    provenance : numpy.ndarray of int, shape (rows, 2)
        For each row of :attr:`polyhedron`, ``(k, i)``: it is row ``i`` of the constraints
        (the stacked ``[H; S]`` of the caller, steady-state rows ``S`` with ``k = 0``) moved
        ``k`` steps ahead, ``H_i A^k``. The rows are sorted by it: the set's canonical order
        (:func:`maximal_admissible_set`).
    """

    polyhedron: Polyhedron
    t_star: int
    rows_total: int
    rows: int
    seconds: float
    lp_count: int
    method: str
    certificates: int = 0
    blocks: int = 1
    provenance: NDArray[np.intp] | None = None


# ---------------------------------------------------------------------------- public API
def maximal_admissible_set(
    A: Any,
    H: ArrayLike,
    h: ArrayLike,
    *,
    C: ArrayLike | None = None,
    max_iterations: int = constants.MAX_MOAS_ITERATIONS,
    method: MOASMethod = "fast",
    remove_redundant: bool = True,
    tol: float = constants.REDUNDANCY_TOL,
    progress: ProgressCallback | None = None,
) -> MOASResult:
    """Maximal output admissible set of ``x+ = A x`` under ``H x <= h`` (or ``H C x <= h``).

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace
        Discrete-time state matrix (a ``StateSpace`` must have ``dt > 0``; only its ``A`` is
        used).
    H : array_like, shape (m, n) or (m, p)
        Constraint matrix in the state (or, with ``C``, in the output ``y = C x``).
    h : array_like, shape (m,)
        Constraint bounds; all must be positive (origin in the interior).
    C : array_like, shape (p, n), optional
        Output matrix; the constraints are then ``H C x <= h``.
    max_iterations : int
        Largest number of steps ``t`` tried; reaching it raises.
    method : {"fast", "reference"}
        Implementation (same set and ``t*``).
    remove_redundant : bool
        Remove redundant rows at the end (``daqp.minrep`` on normalised rows).
    tol : float
        A normalised row is implied when its maximum exceeds its bound by at most ``tol``.
    progress : callable, optional
        ``progress(t, rows_total, rows_active)``, called after each step.

    Returns
    -------
    MOASResult
        Its rows in the canonical order: by the step ``k`` at which each was added, then by the
        constraint row ``i`` it moves ahead (:attr:`MOASResult.provenance`). The order and the
        rows kept depend on combinatorial facts and on decisions taken at ``tol``, never on the
        last bits of a tie: of duplicated directions the first row stands for all, at their
        smallest bound (:func:`refgov.core.sets.redundancy.unique_rows`), and every product is taken
        in a fixed order (:mod:`refgov.core.reproducible`), so the same inputs give the same rows, bit
        for bit, whatever the BLAS kernel, its threads or the CPU.

    Raises
    ------
    NotStableError
        If ``A`` is not Schur stable.
    OriginNotInteriorError
        If some ``h_i <= 0`` (after normalisation, ``<= tol``).
    UnboundedSetError
        If ``(H, A)`` is unobservable or the resulting set is unbounded.
    IterationLimitError
        If ``max_iterations`` steps do not suffice.
    SolverError
        If an LP fails.
    ConfigError
        If the shapes or the method are wrong.
    """
    start = time.perf_counter()
    A_mat = as_discrete_matrix(A)
    n = A_mat.shape[0]
    H_x = _constraint_matrix(H, C, n)
    rho = spectral_radius(A_mat)
    if not rho < constants.SCHUR_MARGIN:
        raise NotStableError(f"A is not Schur stable (spectral radius {rho:.12g})")
    return _run(A_mat, H_x, h, None, None, max_iterations, method, remove_redundant, tol,
                progress, start)


def constant_reference_admissible_set(
    A: Any,
    B: ArrayLike,
    H_y: ArrayLike,
    h_y: ArrayLike,
    C: ArrayLike,
    D: ArrayLike | None = None,
    *,
    epsilon: float = 0.05,
    max_iterations: int = constants.MAX_MOAS_ITERATIONS,
    method: MOASMethod = "fast",
    remove_redundant: bool = True,
    tol: float = constants.REDUNDANCY_TOL,
    progress: ProgressCallback | None = None,
) -> MOASResult:
    """Admissible set of ``[x; v]`` for constant references (Gilbert, Kolmanovsky & Tan 1995).

    The system ``x+ = A x + B v``, ``y = C x + D v``, ``v+ = v`` under ``H_y y <= h_y`` has no
    finitely determined maximal set; tightening the steady-state constraint,
    ``H_y (C (I - A)^-1 B + D) v <= (1 - epsilon) h_y``, makes it finitely determined. The
    result is ``{[x; v] : H_y y(k) <= h_y for all k >= 0} ∩ {tightened steady state}``.

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace
        Schur-stable state matrix (with a ``StateSpace`` pass its ``B, C, D`` explicitly).
    B : array_like, shape (n, q) or (n,)
    H_y : array_like, shape (m, p)
    h_y : array_like, shape (m,), all positive
    C : array_like, shape (p, n)
    D : array_like, shape (p, q), optional (default 0)
    epsilon : float
        Tightening, in (0, 1).
    max_iterations, method, remove_redundant, tol, progress
        As in :func:`maximal_admissible_set`.

    Returns
    -------
    MOASResult
        Over the augmented state ``[x; v]`` of dimension ``n + q``.

    Raises
    ------
    ConfigError
        If ``epsilon`` is not in (0, 1) or shapes disagree.
    NotStableError, OriginNotInteriorError, UnboundedSetError, IterationLimitError, SolverError
        As in :func:`maximal_admissible_set`.
    """
    start = time.perf_counter()
    if not 0.0 < float(epsilon) < 1.0:
        raise ConfigError(f"epsilon must be in (0, 1), got {epsilon!r}")
    A_aug, H_aug, h_y_vec, H_ss = _constant_reference_rows(A, B, H_y, h_y, C, D)
    n = A_aug.shape[0] - H_ss.shape[1]
    # Steady-state rows act on v only; they are invariant (v+ = v) and never propagated.
    S = np.hstack([np.zeros((H_ss.shape[0], n)), H_ss])
    s = (1.0 - float(epsilon)) * h_y_vec
    return _run(A_aug, H_aug, h_y_vec, S, s, max_iterations, method, remove_redundant, tol,
                progress, start)


def _constant_reference_rows(
    A: Any, B: ArrayLike, H_y: ArrayLike, h_y: ArrayLike, C: ArrayLike, D: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``A_aug``, output rows ``H_y [C D]``, ``h_y`` and steady-state rows ``H_y G_ss`` (on v).

    ``G_ss = C (I - A)^-1 B + D`` is the steady-state gain; ``A`` must be Schur stable.
    """
    A_mat = as_discrete_matrix(A)
    n = A_mat.shape[0]
    rho = spectral_radius(A_mat)
    if not rho < constants.SCHUR_MARGIN:
        raise NotStableError(f"A is not Schur stable (spectral radius {rho:.12g})")
    B_mat = np.asarray(B, dtype=np.float64)
    if B_mat.ndim == 1:
        B_mat = B_mat[:, None]
    C_mat = np.atleast_2d(np.asarray(C, dtype=np.float64))
    if B_mat.shape[0] != n or C_mat.shape[1] != n:
        raise ConfigError(f"B must have {n} rows and C {n} columns")
    q, p = B_mat.shape[1], C_mat.shape[0]
    D_mat = np.zeros((p, q)) if D is None else np.asarray(D, dtype=np.float64).reshape(p, q)
    H_y_mat = np.atleast_2d(np.asarray(H_y, dtype=np.float64))
    if H_y_mat.shape[1] != p:
        raise ConfigError(f"H_y must have {p} columns (the outputs), got {H_y_mat.shape[1]}")
    h_y_vec = np.asarray(h_y, dtype=np.float64).ravel()
    A_aug = np.block([[A_mat, B_mat], [np.zeros((q, n)), np.eye(q)]])
    H_aug = matmul(H_y_mat, np.hstack([C_mat, D_mat]))
    G_ss = matmul(C_mat, solve(np.eye(n) - A_mat, B_mat)) + D_mat
    return A_aug, H_aug, h_y_vec, matmul(H_y_mat, G_ss)


# ---------------------------------------------------------------------------- checks
def _constraint_matrix(H: ArrayLike, C: ArrayLike | None, n: int) -> NDArray[np.float64]:
    H_mat = np.atleast_2d(np.asarray(H, dtype=np.float64))
    if C is not None:
        C_mat = np.atleast_2d(np.asarray(C, dtype=np.float64))
        if C_mat.shape[1] != n or H_mat.shape[1] != C_mat.shape[0]:
            raise ConfigError(
                f"C must be (p, {n}) and H (m, p); got C {C_mat.shape}, H {H_mat.shape}"
            )
        H_mat = matmul(H_mat, C_mat)
    if H_mat.shape[1] != n:
        raise ConfigError(f"H must have {n} columns, got {H_mat.shape[1]}")
    return H_mat


def _prepare_rows_indexed(
    H: NDArray[np.float64], h: ArrayLike, tol: float, what: str, merge: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp]]:
    """Normalise, check ``0 in int`` and merge duplicated directions; with the input row of each
    prepared row.

    ``merge=False`` keeps duplicated directions: needed when rows of one direction have bounds
    that tighten differently with the step (one of them is not implied by the other at every k).
    """
    h_vec = np.asarray(h, dtype=np.float64).ravel()
    if h_vec.size != H.shape[0]:
        raise ConfigError(f"{what}: H has {H.shape[0]} rows but h has {h_vec.size} entries")
    Hn, hn, index, infeasible = normalise_rows(H, h_vec)
    if infeasible:
        raise OriginNotInteriorError(f"{what}: a zero row with negative bound (empty set)")
    bad = np.flatnonzero(hn <= tol)
    if bad.size:
        raise OriginNotInteriorError(
            f"{what}: the origin is not in the interior of the constraint set "
            f"({bad.size} rows with h <= 0, e.g. normalised h = {hn[bad[0]]:.3g})"
        )
    if not merge:
        return Hn, hn, index
    keep, bounds = merged_bounds(Hn, hn, tol)
    return Hn[keep], bounds, index[keep]


def _check_observable(A: NDArray[np.float64], H: NDArray[np.float64]) -> None:
    n = A.shape[0]
    blocks = [H]
    for _ in range(n - 1):
        nxt = matmul(blocks[-1], A)
        norms = row_norms(nxt)[:, None]
        blocks.append(nxt / np.where(norms > 0, norms, 1.0))
    rank = np.linalg.matrix_rank(np.vstack(blocks))
    if rank < n:
        raise UnboundedSetError(
            f"(H, A) is not observable (rank {rank} < {n}): the admissible set is unbounded"
        )


def independent_blocks(A: ArrayLike, H: ArrayLike) -> list[NDArray[np.intp]]:
    """Groups of coordinates that neither ``A`` nor any constraint row couples.

    Coordinates ``i`` and ``j`` are joined when ``A[i, j] != 0`` or a row of ``H`` has nonzero
    entries at both (exact zeros: structural, e.g. decoupled axes). The system ``x+ = A x`` under
    ``H x <= h`` is then a product of independent subsystems, one per group.

    Parameters
    ----------
    A : array_like, shape (n, n)
        The dynamics ``x+ = A x``.
    H : array_like, shape (m, n)
        The constraint rows.

    Returns
    -------
    list of numpy.ndarray
        Sorted index arrays, ordered by their smallest index.
    """
    A_mat = np.asarray(A, dtype=np.float64)
    H_mat = np.atleast_2d(np.asarray(H, dtype=np.float64))
    n = A_mat.shape[0]
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def union(i: int, j: int) -> None:
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[max(ri, rj)] = min(ri, rj)

    for i, j in zip(*np.nonzero(A_mat)):
        union(int(i), int(j))
    for row in H_mat:
        support = np.flatnonzero(row)
        for j in support[1:]:
            union(int(support[0]), int(j))
    roots = np.array([find(i) for i in range(n)])
    return [np.flatnonzero(roots == r) for r in sorted(set(roots.tolist()))]


def _normalised_candidates(
    R: NDArray[np.float64], h: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Normalise rows ``R x <= h`` in place of the input; rows that vanished are flagged (they
    hold trivially while ``h >= 0``) and left as zero rows."""
    normalised = normalise_rows(R, h)
    rows = np.zeros_like(R)
    bounds = np.array(h, dtype=np.float64)
    rows[normalised.index] = normalised.H
    bounds[normalised.index] = normalised.h
    vanished = np.ones(R.shape[0], dtype=bool)
    vanished[normalised.index] = False
    return rows, bounds, vanished


# ---------------------------------------------------------------------------- driver
def _run(
    A: NDArray[np.float64],
    H: NDArray[np.float64],
    h: ArrayLike,
    S: NDArray[np.float64] | None,
    s: NDArray[np.float64] | None,
    max_iterations: int,
    method: str,
    remove_redundant: bool,
    tol: float,
    progress: ProgressCallback | None,
    start: float,
    *,
    tightening: Tightening | None = None,
    merge_duplicates: bool = True,
) -> MOASResult:
    """The MOAS loop on ``H x <= h`` (propagated) and ``S x <= s`` (invariant, never propagated).

    ``tightening`` makes the bound of the candidate row ``H_i A^k`` depend on ``k`` (robust
    sets); without it the bounds are ``h`` and every result is that of the nominal code.
    """
    if method not in ("fast", "reference"):
        raise ConfigError(f"unknown MOAS method {method!r} (use 'fast' or 'reference')")
    if int(max_iterations) < 0:
        raise ConfigError(f"max_iterations must be >= 0, got {max_iterations!r}")
    Hn, hn, row_index = _prepare_rows_indexed(H, h, tol, "output constraints", merge_duplicates)
    step_bounds = None if tightening is None else tightening(Hn, hn, row_index)
    if S is not None and s is not None:
        Sn, sn, s_index = _prepare_rows_indexed(S, s, tol, "steady-state constraints")
        s_index = s_index + H.shape[0]  # labels in the stacked [H; S]
    else:
        Sn, sn, s_index = np.zeros((0, A.shape[0])), np.zeros(0), np.zeros(0, dtype=np.intp)
    _check_observable(A, np.vstack([Hn, Sn]))
    n = A.shape[0]
    blocks = independent_blocks(A, np.vstack([Hn, Sn])) if method == "fast" else [np.arange(n)]
    loop = _fast_loop if method == "fast" else _reference_loop
    G_parts, g_parts, provenance_parts = [], [], []
    t_star, lp_count, certificates, rows_total = 0, 0, 0, 0
    for block in blocks:
        # A row belongs to the block that holds its support (the blocks are independent).
        in_h = np.all(Hn[:, np.setdiff1d(np.arange(n), block)] == 0.0, axis=1)
        in_s = np.all(Sn[:, np.setdiff1d(np.arange(n), block)] == 0.0, axis=1)
        G_b, g_b, t_b, lps_b, certs_b, steps_b, labels_b = loop(
            A[np.ix_(block, block)], Hn[in_h][:, block], hn[in_h], Sn[in_s][:, block], sn[in_s],
            int(max_iterations), tol, progress, _block_bounds(step_bounds, np.flatnonzero(in_h)),
        )
        # Loop-local labels (rows of [Hn[in_h]; Sn[in_s]]) -> rows of the caller's [H; S].
        labels_b = np.concatenate([row_index[in_h], s_index[in_s]])[labels_b]
        rows_total += G_b.shape[0]
        if remove_redundant:
            keep = remove_redundant_rows(G_b, g_b, "daqp")
            G_b, g_b, steps_b, labels_b = G_b[keep], g_b[keep], steps_b[keep], labels_b[keep]
        G_full = np.zeros((G_b.shape[0], n))
        G_full[:, block] = G_b
        G_parts.append(G_full)
        g_parts.append(g_b)
        provenance_parts.append(np.column_stack([steps_b, labels_b]))
        t_star, lp_count, certificates = max(t_star, t_b), lp_count + lps_b, certificates + certs_b
    G, g = np.vstack(G_parts), np.concatenate(g_parts)
    provenance = np.vstack(provenance_parts).astype(np.intp)
    # The canonical order: by step, then by constraint row (combinatorial, so no tie is decided
    # by round-off; every (step, row) pair is one row of H A^k, hence unique).
    order = np.lexsort((provenance[:, 1], provenance[:, 0]))
    G, g, provenance = G[order], g[order], provenance[order]
    poly = Polyhedron(G, g, dim=n)
    if poly.n_rows != provenance.shape[0]:  # no kept row vanishes (they are unit rows)
        raise SolverError("the MOAS rows and their provenance no longer match")
    if not poly.is_bounded():
        raise UnboundedSetError("the maximal admissible set is unbounded")
    return MOASResult(
        polyhedron=poly,
        t_star=t_star,
        rows_total=rows_total,
        rows=poly.n_rows,
        seconds=time.perf_counter() - start,
        lp_count=lp_count,
        method=method,
        certificates=certificates,
        blocks=len(blocks),
        provenance=provenance,
    )


#: A loop's answer: rows, bounds, t*, LPs, certificates, and each row's step and label (its row
#: in the loop's stacked ``[Hn; Sn]``).
_Loop = tuple[NDArray[np.float64], NDArray[np.float64], int, int, int, NDArray[np.intp],
              NDArray[np.intp]]


def _block_bounds(step_bounds: StepBounds | None, rows: NDArray[np.intp]) -> StepBounds | None:
    """``step_bounds`` seen from a block whose output rows are ``rows`` of the prepared rows."""
    if step_bounds is None:
        return None
    return lambda k, local: step_bounds(k, rows[local])


def _reference_loop(
    A: NDArray[np.float64],
    Hn: NDArray[np.float64],
    hn: NDArray[np.float64],
    Sn: NDArray[np.float64],
    sn: NDArray[np.float64],
    max_iterations: int,
    tol: float,
    progress: ProgressCallback | None,
    step_bounds: StepBounds | None = None,
) -> _Loop:
    """Textbook loop: test every row of ``H A^(t+1)`` against ``O_t``, one linprog each."""
    G = np.vstack([Hn, Sn])
    g = np.concatenate([hn, sn])
    steps = np.zeros(G.shape[0], dtype=np.intp)
    labels = np.arange(G.shape[0], dtype=np.intp)
    power = Hn.copy()
    lp_count = 0
    for t in range(max_iterations):
        power = matmul(power, A)
        bound = hn if step_bounds is None else step_bounds(t + 1, np.arange(hn.size))
        rows, bounds, vanished = _normalised_candidates(power, bound)
        implied = vanished.copy()
        for i in np.flatnonzero(~vanished):
            r, b = rows[i], bounds[i]
            res = scipy.optimize.linprog(
                -r,
                A_ub=np.vstack([G, r]),
                b_ub=np.append(g, b + 1.0),  # the tested row relaxed by 1: bounded LP
                bounds=(None, None),
                method="highs",
            )
            lp_count += 1
            if res.status != 0:
                raise SolverError(f"linprog failed at step {t}: {res.message}")
            implied[i] = -res.fun <= b + tol
        if progress is not None:
            progress(t, G.shape[0], int(np.count_nonzero(~implied)))
        if np.all(implied):
            return G, g, t, lp_count, 0, steps, labels
        G = np.vstack([G, rows[~implied]])
        g = np.concatenate([g, bounds[~implied]])
        steps = np.concatenate([steps, np.full(int(np.count_nonzero(~implied)), t + 1)])
        labels = np.concatenate([labels, np.flatnonzero(~implied)])
    raise IterationLimitError(
        f"maximal admissible set not determined after {max_iterations} iterations"
    )


def _fast_loop(
    A: NDArray[np.float64],
    Hn: NDArray[np.float64],
    hn: NDArray[np.float64],
    Sn: NDArray[np.float64],
    sn: NDArray[np.float64],
    max_iterations: int,
    tol: float,
    progress: ProgressCallback | None,
    step_bounds: StepBounds | None = None,
) -> _Loop:
    """Row retirement + persistent warm-started dual model + point certificates.

    With ``step_bounds`` the candidate ``H_i A^(t+1)`` has the bound ``step_bounds(t + 1, i)``;
    retiring its later rows once it is implied is then the caller's claim to prove (it holds
    when the bounds tighten exactly as a robust set's do, see :mod:`refgov.core.sets.robust`).
    """
    n = A.shape[0]
    G_blocks = [Hn, Sn]
    g_blocks = [hn, sn]
    step_blocks = [np.zeros(Hn.shape[0] + Sn.shape[0], dtype=np.intp)]
    label_blocks = [np.arange(Hn.shape[0] + Sn.shape[0], dtype=np.intp)]
    model = IncrementalMaximiser(n, np.vstack(G_blocks), np.concatenate(g_blocks))
    bounded = False  # once O_t is bounded, the tested row need not bound the LP
    active = np.arange(Hn.shape[0])  # output rows not yet retired
    power = Hn.copy()  # rows H_i A^t of the active rows, t = current step
    bases: dict[int, SavedBasis] = {}
    # Certificates of non-redundancy: the latest LP maximisers, pulled into the current O_t by
    # scaling towards the origin. (Measured on the 44-dim lifted set: a pool of 2n points halves
    # the LPs; larger pools and maximisers shifted back in time by A^-1 did not help.)
    points = np.zeros((0, n))
    pool_size = 2 * n
    rows_total = Hn.shape[0] + Sn.shape[0]
    certificates = 0
    G_all, g_all = np.vstack(G_blocks), np.concatenate(g_blocks)  # O_t, for the ascent
    for t in range(max_iterations):
        power = matmul(power, A)
        bound = hn[active] if step_bounds is None else step_bounds(t + 1, active)
        rows, bounds, vanished = _normalised_candidates(power, bound)
        implied = vanished.copy()
        certified = np.zeros(active.size, dtype=bool)
        if points.shape[0]:
            excess = matmul(rows, points.T) - bounds[:, None]
            certified = ~vanished & np.any(excess > tol, axis=1)
        certificates += int(np.count_nonzero(certified))
        new_points = []
        todo = ~vanished & ~certified
        for k in np.flatnonzero(todo):
            if not todo[k]:  # certified by a maximiser found earlier in this step
                continue
            x = None
            if points.shape[0]:
                start = points[int(np.argmax(matmul(points, rows[k])))]
                x = _ascend(start, rows[k], G_all, g_all, bounds[k] + tol, _ASCENT_STEPS)
            if x is not None:  # a point of O_t beyond the row: not implied, no LP
                certificates += 1
            else:
                i = int(active[k])
                value, x, bases[i] = model.maximise(rows[k], bounds[k] + 1.0, bases.get(i))
                implied[k] = value <= bounds[k] + tol
            new_points.append(x)
            # x lies in O_t: it certifies every remaining candidate row it violates.
            todo[k] = False
            hits = todo & (matmul(rows, x) > bounds + tol)
            certificates += int(np.count_nonzero(hits))
            todo &= ~hits
        keep = ~implied
        if progress is not None:
            progress(t, rows_total, int(np.count_nonzero(keep)))
        if not np.any(keep):
            G = np.vstack(G_blocks)
            return (G, np.concatenate(g_blocks), t, model.solves, certificates,
                    np.concatenate(step_blocks), np.concatenate(label_blocks))
        new_G, new_g = rows[keep], bounds[keep]
        model.add_rows(new_G, new_g)
        G_blocks.append(new_G)
        g_blocks.append(new_g)
        step_blocks.append(np.full(new_G.shape[0], t + 1, dtype=np.intp))
        label_blocks.append(active[keep])
        G_all, g_all = np.vstack([G_all, new_G]), np.concatenate([g_all, new_g])
        rows_total += new_G.shape[0]
        if not bounded:
            bounded = Polyhedron(np.vstack(G_blocks), np.concatenate(g_blocks)).is_bounded()
            if bounded:
                model.bound_by_tested_row(False)
        # Retire implied rows: every later H_i A^(t+j) is implied by O_(t+j-1).
        for i in active[implied]:
            bases.pop(int(i), None)
        active, power = active[keep], power[keep]
        # Move the certificates into O_(t+1).
        if new_points:
            points = np.vstack([np.asarray(new_points), points])[:pool_size]
        points = _scale_into(points, new_G, new_g)
    raise IterationLimitError(
        f"maximal admissible set not determined after {max_iterations} iterations"
    )


#: Steps of the active-set ascent tried before an LP (measured on the 44-dim lifted set: 8 steps
#: certify 568 of the 1,833 kept rows and cut the LPs from 686 to 302, the loop by about 20 %;
#: 4 steps cut fewer LPs, 16 cost more in numpy than they saved in HiGHS).
_ASCENT_STEPS = 8


def _ascend(
    start: NDArray[np.float64],
    r: NDArray[np.float64],
    G: NDArray[np.float64],
    g: NDArray[np.float64],
    target: float,
    steps: int,
) -> NDArray[np.float64] | None:
    """A point of ``{G x <= g}`` with ``r x > target``, by a short ascent from ``start``.

    From a point of the set (``g > 0``), move along ``r`` projected onto the hyperplanes of the
    rows met so far, up to the next row, ``steps`` times at most. A heuristic: ``None`` proves
    nothing, but a returned point is checked to lie in the set (scaled towards the origin if
    rounding pushed it out) and to exceed ``target``, so it certifies that ``r x <= target`` is
    not implied by the set.
    """
    x = start.copy()
    slack = g - matmul(G, x)
    d = r.copy()
    blocked = np.zeros(g.size, dtype=bool)
    Q = np.zeros((0, r.size))  # orthonormal basis of the normals of the rows met
    for _ in range(steps):
        slope = matmul(G, d)
        moving = (slope > constants.ZERO_ROW_TOL) & ~blocked
        if not np.any(moving):
            return None
        idx = np.flatnonzero(moving)
        ratios = np.maximum(slack[idx], 0.0) / slope[idx]
        a = int(np.argmin(ratios))
        x = x + ratios[a] * d
        slack = slack - ratios[a] * slope
        if matmul(r, x) > target:
            worst = float(np.max(matmul(G, x) / g))
            if worst > 1.0:
                x = x / worst
            return x if matmul(r, x) > target else None
        j = int(idx[a])
        blocked[j] = True
        q = G[j] - matmul(Q.T, matmul(Q, G[j]))
        norm_q = vector_norm(q)
        if norm_q <= constants.ZERO_ROW_TOL:
            return None
        Q = np.vstack([Q, q / norm_q])
        d = d - matmul(Q[-1], d) * Q[-1]
        if vector_norm(d) <= constants.ZERO_ROW_TOL:
            return None
    return None


def _scale_into(
    points: NDArray[np.float64], G: NDArray[np.float64], g: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Scale each point towards the origin just enough to satisfy ``G x <= g`` (``g > 0``)."""
    if points.shape[0] == 0 or G.shape[0] == 0:
        return points
    worst = np.max(matmul(points, G.T) / g[None, :], axis=1)
    return points / np.maximum(worst, 1.0)[:, None]


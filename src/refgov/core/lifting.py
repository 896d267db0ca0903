"""Monomial lifting: polynomial constraints of a linear system become linear ones.

For ``z+ = A z`` every monomial of ``z`` of total degree ``d`` evolves as a linear combination of
degree-``d`` monomials, so the vector of monomials ``Z = lift(z)`` obeys an exact linear
recursion ``Z+ = Phi Z`` (paper Sec. III-A, Eq. (38); docs/design.md section 3). A polynomial
constraint ``lower <= p(z) <= upper`` is then linear in ``Z``.

The order of monomials and the Kronecker conventions are those of :mod:`refgov.core.monomials`.
The monomials and their bases are :mod:`refgov.core.monomials`, the polynomials and their rows
:mod:`refgov.core.polynomials`; this module builds the lifted dynamics and the minimal lifting on
them, and every public name of the three is importable from here.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.core.monomials import (
    MonomialBasis,
    _as_exponent_array,
    _homogeneous_maps,
    _index_tuple,
    _monomial_name,
    box_constraint_rows,
    duplication_matrix,
    elimination_matrix,
    monomial,
    monomial_basis,
    monomial_bounds,
)
from refgov.core.polynomials import (
    Polynomial,
    evaluate_polynomial,
    polynomial_constraint_rows,
    polynomial_from_terms,
    polynomial_to_lifted,
)
from refgov.core.systems import state_matrix

__all__ = [
    "MonomialBasis",
    "Polynomial",
    "box_constraint_rows",
    "duplication_matrix",
    "elimination_matrix",
    "evaluate_polynomial",
    "lifted_dynamics",
    "lifted_generator",
    "minimal_basis",
    "monomial",
    "monomial_bounds",
    "monomial_basis",
    "polynomial_constraint_rows",
    "polynomial_from_terms",
    "polynomial_to_lifted",
]


# --------------------------------------------------------------------------------------------
# Lifted dynamics
# --------------------------------------------------------------------------------------------


def _rowwise_kron(factors: Sequence[np.ndarray]) -> np.ndarray:
    """Row-wise Kronecker product of ``(r, n)`` arrays -> ``(r, n^len(factors))``."""
    product = factors[0]
    for factor in factors[1:]:
        product = (product[:, :, None] * factor[:, None, :]).reshape(product.shape[0], -1)
    return product


def _collect_by_monomial(kron_rows: np.ndarray, n_vars: int, degree: int) -> np.ndarray:
    """Sum Kronecker-indexed coefficients into degree-``degree`` monomials: ``R @ D_p``.

    Each output row is summed on its own, in a fixed order, so a coefficient does not depend on
    which other rows are present (``minimal_basis`` and ``lifted_dynamics`` agree exactly).
    """
    _, monomial_of_flat, _ = _homogeneous_maps(n_vars, degree)
    order = np.argsort(monomial_of_flat, kind="stable")
    starts = np.searchsorted(monomial_of_flat[order], np.arange(int(monomial_of_flat.max()) + 1))
    return np.add.reduceat(kron_rows[:, order], starts, axis=1)


def _image_of_monomials(
    a_matrix: np.ndarray, index_array: np.ndarray, generator: bool
) -> np.ndarray:
    """Coefficients (in all degree-d monomials) of the images of degree-d monomials.

    For ``generator=False``: ``(A z)^e`` (multinomial expansion, row ``L_d (A^{(x)d}) D_d``).
    For ``generator=True``: ``d/dt z^e`` under ``z' = A z`` (product rule, row of
    ``L_d (sum_k I (x) .. (x) A (x) .. (x) I) D_d``).
    """
    n = a_matrix.shape[0]
    degree = index_array.shape[1]
    rows = [a_matrix[index_array[:, k]] for k in range(degree)]
    if not generator:
        kron_rows = _rowwise_kron(rows)
    else:
        identity = np.eye(n)
        units = [identity[index_array[:, k]] for k in range(degree)]
        kron_rows = sum(
            _rowwise_kron([rows[k] if l == k else units[l] for l in range(degree)])
            for k in range(degree)
        )
    return _collect_by_monomial(np.asarray(kron_rows), n, degree)


def _lifted_matrix(a_matrix: Any, basis: MonomialBasis, generator: bool) -> np.ndarray:
    matrix = state_matrix(a_matrix, continuous=generator)  # arrays, or a StateSpace's A
    n = basis.n_vars
    if matrix.shape != (n, n):
        raise ConfigError(f"A must have shape ({n}, {n}) for this basis, got {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise ConfigError("A has non-finite entries")
    lifted = np.zeros((basis.size, basis.size))
    degrees = basis.degrees
    for degree in np.unique(degrees):
        rows = np.flatnonzero(degrees == degree)
        if degree == 0:
            lifted[rows, rows] = 0.0 if generator else 1.0  # the constant 1 maps to itself
            continue
        if degree == 1 and not generator:
            variables = basis.exponents[rows].argmax(axis=1)
            image = matrix[variables]
            all_tuples = [(j,) for j in range(n)]
        else:
            index_array = np.ascontiguousarray(basis._gather[rows, : int(degree)])
            image = _image_of_monomials(matrix, index_array, generator)
            all_tuples = [tuple(t) for t in _homogeneous_maps(n, int(degree))[0]]
        columns = np.array(
            [basis._lookup.get(_exponent_of(t, n), -1) for t in all_tuples], dtype=np.intp
        )
        missing = columns < 0
        if np.any(image[:, missing] != 0.0):
            bad_row, bad_col = np.argwhere(image[:, missing] != 0.0)[0]
            names = [f"z{i}" for i in range(n)]
            missing_exponent = _exponent_of(np.asarray(all_tuples)[missing][bad_col], n)
            raise ConfigError(
                f"basis is not closed under A: the image of "
                f"{_monomial_name(basis.exponents[rows[bad_row]], names)} contains "
                f"{_monomial_name(missing_exponent, names)}, which is not in the basis "
                "(use minimal_basis to close it)"
            )
        lifted[np.ix_(rows, columns[~missing])] = image[:, ~missing]
    return lifted


def _exponent_of(indices: Iterable[int], n_vars: int) -> tuple[int, ...]:
    exponent = [0] * n_vars
    for i in indices:
        exponent[int(i)] += 1
    return tuple(exponent)


def lifted_dynamics(a_matrix: Any, basis: MonomialBasis) -> np.ndarray:
    """Matrix ``Phi`` with ``basis.lift(A z) = Phi @ basis.lift(z)`` for every ``z`` (Eq. (38)).

    Built by multinomial expansion of each monomial of ``A z``; for the full basis the
    degree-``p`` block is ``L_p (A^{(x)p}) D_p`` (docs/design.md section 3).

    Parameters
    ----------
    a_matrix : array_like, shape (n, n)
        Discrete-time state matrix.
    basis : MonomialBasis
        Must be closed under ``z -> A z`` (see :func:`minimal_basis`).

    Returns
    -------
    numpy.ndarray, shape (N, N)
        Block diagonal by degree (monomials of degree d map to degree d).

    Raises
    ------
    ConfigError
        If the basis is not closed under ``A``; the message names the first missing monomial.
        A coefficient counts as present when it is not exactly 0 in floating point.
    """
    return _lifted_matrix(a_matrix, basis, generator=False)


def lifted_generator(continuous_a: Any, basis: MonomialBasis) -> np.ndarray:
    """Continuous-time generator: ``d/dt lift(z) = Phi_c lift(z)`` when ``z' = Ac z``.

    By the product rule ``d/dt z^e = sum_i e_i z^{e - u_i} (Ac z)_i``. Then
    ``expm(Phi_c T) = lifted_dynamics(expm(Ac T), basis)``: lifting the exact discretisation
    equals discretising the lifted system.

    Parameters
    ----------
    continuous_a : array_like, shape (n, n)
    basis : MonomialBasis
        Closed under ``Ac`` (same structure as for :func:`lifted_dynamics`).

    Returns
    -------
    numpy.ndarray, shape (N, N)

    Raises
    ------
    ConfigError
        If the basis is not closed under ``Ac``.
    """
    return _lifted_matrix(continuous_a, basis, generator=True)


def minimal_basis(
    a_matrix: Any, seed_exponents: Any, degree: int | None = None
) -> MonomialBasis:
    """Smallest basis that contains the seed monomials and is closed under ``z -> A z``.

    Breadth-first closure: the image ``(A z)^e`` of each monomial in the set is expanded in
    monomials of the same degree, and every monomial whose coefficient is not exactly zero
    (in floating point, after expansion) joins the set. Exact cancellations, such as exact zeros
    of a block-diagonal ``A``, therefore remove monomials; a coefficient that round-off leaves at
    1e-17 instead of 0 keeps its monomial (a larger basis, still exactly closed).

    Parameters
    ----------
    a_matrix : array_like, shape (n, n)
    seed_exponents : array_like, shape (K, n)
        Monomials that must be present (typically those of the constraints). Constant
        (all-zero) rows are ignored: constants go to the offset of the lifted constraints.
    degree : int, optional
        Largest degree allowed; a seed of higher degree raises :class:`ConfigError`.

    Returns
    -------
    MonomialBasis
        In basis order.
    """
    matrix = state_matrix(a_matrix)  # arrays, or a discrete StateSpace's A
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1]:
        raise ConfigError(f"A must be square, got shape {matrix.shape}")
    n = matrix.shape[0]
    seeds = _as_exponent_array(seed_exponents, n)
    seeds = seeds[seeds.sum(axis=1) > 0]
    if degree is not None and seeds.size and int(seeds.sum(axis=1).max()) > degree:
        raise ConfigError(f"a seed monomial has degree above {degree}")
    found: set[tuple[int, ...]] = set()
    frontier = {_index_tuple(row) for row in seeds}
    while frontier:
        found |= frontier
        new: set[tuple[int, ...]] = set()
        by_degree: dict[int, list[tuple[int, ...]]] = {}
        for indices in frontier:
            by_degree.setdefault(len(indices), []).append(indices)
        for d, tuples in by_degree.items():
            index_array = np.array(tuples, dtype=np.intp).reshape(len(tuples), d)
            image = _image_of_monomials(matrix, index_array, generator=False)
            all_tuples = _homogeneous_maps(n, d)[0]
            for column in np.flatnonzero(np.any(image != 0.0, axis=0)):
                candidate = tuple(int(i) for i in all_tuples[column])
                if candidate not in found:
                    new.add(candidate)
        frontier = new
    return MonomialBasis.from_exponents(
        np.array([_exponent_of(t, n) for t in found], dtype=np.int64).reshape(len(found), n),
        n_vars=n,
    )

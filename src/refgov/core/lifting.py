"""Monomial lifting: polynomial constraints of a linear system become linear ones.

For ``z+ = A z`` every monomial of ``z`` of total degree ``d`` evolves as a linear combination of
degree-``d`` monomials, so the vector of monomials ``Z = lift(z)`` obeys an exact linear
recursion ``Z+ = Phi Z`` (paper Sec. III-A, Eq. (38); docs/design.md section 3). A polynomial
constraint ``lower <= p(z) <= upper`` is then linear in ``Z``.

Conventions
-----------
A monomial is an exponent vector ``e`` (``z^e = prod_i z_i^{e_i}``), or equivalently its sorted
tuple of variable indices (``z_0 z_0 z_3`` is ``(0, 0, 3)``). A :class:`MonomialBasis` orders its
monomials by total degree, then lexicographically by those index tuples, so the full degree-2
basis in two variables is ``z0, z1, z0^2, z0 z1, z1^2``. ``x^{(x)p}`` is the Kronecker power with
the first factor most significant (``numpy.kron``); ``x^[p]`` the degree-``p`` monomials in basis
order.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np

from refgov.base.errors import ConfigError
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

ExponentLike = Union[Sequence[int], np.ndarray]


# --------------------------------------------------------------------------------------------
# Monomials and their order
# --------------------------------------------------------------------------------------------


def _index_tuple(exponent: Sequence[int]) -> tuple[int, ...]:
    """Sorted variable indices of a monomial: exponent ``(2, 0, 1)`` -> ``(0, 0, 2)``."""
    return tuple(i for i, power in enumerate(exponent) for _ in range(int(power)))


def _order_key(exponent: Sequence[int]) -> tuple[int, tuple[int, ...]]:
    """Basis order: total degree first, then lexicographic on the index tuple."""
    indices = _index_tuple(exponent)
    return (len(indices), indices)


def _monomial_name(exponent: Sequence[int], variable_names: Sequence[str]) -> str:
    factors = []
    for i, power in enumerate(exponent):
        if power == 1:
            factors.append(variable_names[i])
        elif power > 1:
            factors.append(f"{variable_names[i]}^{int(power)}")
    return "*".join(factors) if factors else "1"


def _as_exponent_array(exponents: Any, n_vars: int | None = None) -> np.ndarray:
    """Validate exponents as a non-negative integer array of shape (K, n)."""
    array = np.asarray(exponents)
    if array.ndim == 1 and array.size > 0 and n_vars is not None and array.size == n_vars:
        array = array.reshape(1, -1)
    if array.ndim != 2:
        raise ConfigError(f"exponents must be a 2-D array (K, n), got shape {array.shape}")
    if array.size and not np.all(np.equal(np.mod(array, 1), 0)):
        raise ConfigError("exponents must be integers")
    array = array.astype(np.int64)
    if np.any(array < 0):
        raise ConfigError("exponents must be non-negative")
    if n_vars is not None and array.shape[1] != n_vars:
        raise ConfigError(f"exponents have {array.shape[1]} variables, expected {n_vars}")
    return array


@dataclass(frozen=True, eq=False)
class MonomialBasis:
    """An ordered set of distinct monomials of ``n`` variables: the coordinates of a lift.

    Parameters
    ----------
    exponents : numpy.ndarray, shape (N, n), int
        One exponent vector per monomial, distinct, in basis order (total degree, then
        lexicographic on the variable-index tuple). Use :meth:`from_exponents` to sort and
        de-duplicate arbitrary exponents.

    Notes
    -----
    The object is immutable; equality and hashing use the exponents (as a tuple of tuples).
    """

    exponents: np.ndarray
    _gather: np.ndarray = field(init=False, repr=False, compare=False)
    _lookup: dict[tuple[int, ...], int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        exponents = _as_exponent_array(self.exponents)
        if exponents.shape[1] == 0:
            raise ConfigError("a monomial basis needs at least one variable")
        rows = [tuple(int(e) for e in row) for row in exponents]
        if len(set(rows)) != len(rows):
            raise ConfigError("monomial basis has duplicate monomials")
        keys = [_order_key(row) for row in rows]
        if keys != sorted(keys):
            raise ConfigError(
                "monomials are not in basis order (degree, then lexicographic); "
                "use MonomialBasis.from_exponents to sort them"
            )
        exponents.setflags(write=False)
        object.__setattr__(self, "exponents", exponents)
        object.__setattr__(self, "_lookup", {row: k for k, row in enumerate(rows)})
        # lift(z)[k] = prod_l zext[gather[k, l]], with zext = [z, 1] padding short monomials.
        n = exponents.shape[1]
        depth = max((sum(row) for row in rows), default=0)
        gather = np.full((len(rows), max(depth, 1)), n, dtype=np.intp)
        for k, row in enumerate(rows):
            indices = _index_tuple(row)
            gather[k, : len(indices)] = indices
        gather.setflags(write=False)
        object.__setattr__(self, "_gather", gather)

    @classmethod
    def from_exponents(cls, exponents: Any, n_vars: int | None = None) -> MonomialBasis:
        """Build a basis from exponents in any order (sorted, duplicates removed).

        Parameters
        ----------
        exponents : array_like, shape (K, n)
        n_vars : int, optional
            Number of variables, checked against ``exponents`` (needed when ``K == 0``).
        """
        array = _as_exponent_array(exponents, n_vars)
        unique = {tuple(int(e) for e in row) for row in array}
        ordered = sorted(unique, key=_order_key)
        width = array.shape[1] if n_vars is None else n_vars
        return cls(np.array(ordered, dtype=np.int64).reshape(len(ordered), width))

    # -- identity ----------------------------------------------------------------------------

    def _key(self) -> tuple[int, tuple[tuple[int, ...], ...]]:
        return (self.n_vars, tuple(self._lookup))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MonomialBasis):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __len__(self) -> int:
        return self.size

    def __contains__(self, exponent: object) -> bool:
        try:
            return tuple(int(e) for e in exponent) in self._lookup  # type: ignore[union-attr]
        except TypeError:
            return False

    def __repr__(self) -> str:
        return f"MonomialBasis(n_vars={self.n_vars}, degree={self.degree}, size={self.size})"

    # -- properties --------------------------------------------------------------------------

    @property
    def n_vars(self) -> int:
        """Number of variables ``n``."""
        return int(self.exponents.shape[1])

    @property
    def size(self) -> int:
        """Number of monomials ``N``."""
        return int(self.exponents.shape[0])

    @property
    def degree(self) -> int:
        """Largest total degree of the monomials (0 for an empty basis)."""
        return int(self.exponents.sum(axis=1).max()) if self.size else 0

    @property
    def degrees(self) -> np.ndarray:
        """Total degree of each monomial, shape (N,)."""
        return self.exponents.sum(axis=1)

    @property
    def index_tuples(self) -> list[tuple[int, ...]]:
        """Sorted variable-index tuple of each monomial (``z0 z3^2`` -> ``(0, 3, 3)``)."""
        return [_index_tuple(row) for row in self.exponents]

    # -- evaluation --------------------------------------------------------------------------

    def lift(self, z: Any) -> np.ndarray:
        """Evaluate the monomials: ``Z = lift(z)``.

        Parameters
        ----------
        z : array_like, shape (n,) or (..., n)

        Returns
        -------
        numpy.ndarray, shape (N,) or (..., N)
        """
        values = np.asarray(z, dtype=float)
        if values.shape[-1:] != (self.n_vars,):
            raise ConfigError(f"lift expects a last axis of {self.n_vars}, got shape {values.shape}")
        extended = np.concatenate([values, np.ones(values.shape[:-1] + (1,))], axis=-1)
        lifted = extended[..., self._gather[:, 0]]
        for column in range(1, self._gather.shape[1]):
            lifted = lifted * extended[..., self._gather[:, column]]
        return lifted

    def jacobian(self, z: Any) -> np.ndarray:
        """Derivative of :meth:`lift` at one point: ``J[k, j] = d Z_k / d z_j``.

        Parameters
        ----------
        z : array_like, shape (n,)

        Returns
        -------
        numpy.ndarray, shape (N, n)
        """
        values = np.asarray(z, dtype=float)
        if values.shape != (self.n_vars,):
            raise ConfigError(f"jacobian expects shape ({self.n_vars},), got {values.shape}")
        jac = np.zeros((self.size, self.n_vars))
        for j in range(self.n_vars):
            powers = self.exponents.copy()
            has_j = powers[:, j] > 0
            powers[has_j, j] -= 1
            jac[has_j, j] = self.exponents[has_j, j] * np.prod(values ** powers[has_j], axis=1)
        return jac

    # -- lookup ------------------------------------------------------------------------------

    def index(self, exponent: ExponentLike) -> int:
        """Position of a monomial in the basis.

        Raises
        ------
        ConfigError
            If the monomial is not in the basis.
        """
        key = tuple(int(e) for e in exponent)
        if len(key) != self.n_vars:
            raise ConfigError(f"exponent {key} has {len(key)} variables, expected {self.n_vars}")
        try:
            return self._lookup[key]
        except KeyError:
            name = _monomial_name(key, [f"z{i}" for i in range(self.n_vars)])
            raise ConfigError(f"monomial {name} (exponent {key}) is not in the basis") from None

    def names(self, variable_names: Sequence[str] | None = None) -> list[str]:
        """Readable names, e.g. ``["theta", "v_x", "theta^2", "theta*v_x", ...]``.

        Parameters
        ----------
        variable_names : sequence of str, optional
            One name per variable; default ``z0, z1, ...``.
        """
        names = list(variable_names) if variable_names is not None else [
            f"z{i}" for i in range(self.n_vars)
        ]
        if len(names) != self.n_vars:
            raise ConfigError(f"need {self.n_vars} variable names, got {len(names)}")
        return [_monomial_name(row, names) for row in self.exponents]

    def subset(self, selection: Any) -> MonomialBasis:
        """A sub-basis, in basis order.

        Parameters
        ----------
        selection : array_like
            Either a boolean mask of length ``N`` or exponents ``(K, n)`` of monomials that are
            all in this basis.

        Raises
        ------
        ConfigError
            If the mask has the wrong length or an exponent is not in the basis.
        """
        array = np.asarray(selection)
        if array.dtype == bool:
            if array.shape != (self.size,):
                raise ConfigError(f"mask must have shape ({self.size},), got {array.shape}")
            return MonomialBasis(self.exponents[array])
        chosen = _as_exponent_array(array, self.n_vars)
        positions = sorted({self.index(row) for row in chosen})
        return MonomialBasis(self.exponents[positions])


def monomial_basis(n_vars: int, degree: int, min_degree: int = 1) -> MonomialBasis:
    """All monomials of ``n_vars`` variables with ``min_degree <= total degree <= degree``.

    Parameters
    ----------
    n_vars : int
        Number of variables ``n >= 1``.
    degree : int
        Largest total degree ``p >= min_degree``.
    min_degree : int, default 1
        Smallest total degree; 0 includes the constant monomial.

    Returns
    -------
    MonomialBasis
        Of size ``sum_{d} C(n + d - 1, d)``; for ``p = 2``: ``[z, z^[2]]``.
    """
    if n_vars < 1 or min_degree < 0 or degree < min_degree:
        raise ConfigError(
            f"need n_vars >= 1 and 0 <= min_degree <= degree, got {n_vars}, {min_degree}, {degree}"
        )
    rows = []
    for d in range(min_degree, degree + 1):
        for indices in itertools.combinations_with_replacement(range(n_vars), d):
            rows.append(np.bincount(np.asarray(indices, dtype=np.intp), minlength=n_vars))
    return MonomialBasis(np.array(rows, dtype=np.int64).reshape(len(rows), n_vars))


def monomial(n_vars: int, powers: Mapping[int, int]) -> tuple[int, ...]:
    """Exponent tuple of a monomial: ``monomial(8, {0: 1, 1: 1})`` is ``z0*z1``.

    Parameters
    ----------
    n_vars : int
    powers : mapping of variable index -> power (missing variables have power 0)
    """
    exponent = [0] * n_vars
    for variable, power in powers.items():
        if not 0 <= variable < n_vars or power < 0:
            raise ConfigError(f"bad monomial power {variable}: {power} for {n_vars} variables")
        exponent[variable] += int(power)
    return tuple(exponent)


# --------------------------------------------------------------------------------------------
# Kronecker powers: elimination and duplication matrices
# --------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=64)
def _homogeneous_maps(n_vars: int, degree: int) -> tuple[np.ndarray, np.ndarray, dict]:
    """Degree-``degree`` monomials (basis order) and the map from Kronecker index to monomial.

    Returns ``(index_tuples (M, degree), monomial_of_flat (n^degree,), lookup)`` where
    ``lookup`` maps an index tuple to its position; arrays are read-only (cached).
    """
    tuples = list(itertools.combinations_with_replacement(range(n_vars), degree))
    lookup = {t: k for k, t in enumerate(tuples)}
    monomial_of_flat = np.empty(n_vars**degree, dtype=np.intp)
    for flat, indices in enumerate(itertools.product(range(n_vars), repeat=degree)):
        monomial_of_flat[flat] = lookup[tuple(sorted(indices))]
    index_array = np.array(tuples, dtype=np.intp).reshape(len(tuples), degree)
    index_array.setflags(write=False)
    monomial_of_flat.setflags(write=False)
    return index_array, monomial_of_flat, lookup


def _check_n_p(n_vars: int, degree: int) -> None:
    if n_vars < 1 or degree < 1:
        raise ConfigError(f"need n >= 1 and p >= 1, got n={n_vars}, p={degree}")


def elimination_matrix(n_vars: int, degree: int) -> np.ndarray:
    """Elimination matrix ``L_p``: ``x^[p] = L_p x^{(x)p}``.

    Row ``k`` picks the Kronecker entry whose index tuple is the sorted tuple of monomial ``k``.

    Parameters
    ----------
    n_vars, degree : int
        ``n`` and ``p``.

    Returns
    -------
    numpy.ndarray, shape (C(n + p - 1, p), n^p)
    """
    _check_n_p(n_vars, degree)
    index_array, _, _ = _homogeneous_maps(n_vars, degree)
    weights = n_vars ** np.arange(degree - 1, -1, -1)
    flat = index_array @ weights
    matrix = np.zeros((index_array.shape[0], n_vars**degree))
    matrix[np.arange(index_array.shape[0]), flat] = 1.0
    return matrix


def duplication_matrix(n_vars: int, degree: int) -> np.ndarray:
    """Duplication matrix ``D_p``: ``x^{(x)p} = D_p x^[p]``.

    Parameters
    ----------
    n_vars, degree : int
        ``n`` and ``p``.

    Returns
    -------
    numpy.ndarray, shape (n^p, C(n + p - 1, p))
    """
    _check_n_p(n_vars, degree)
    index_array, monomial_of_flat, _ = _homogeneous_maps(n_vars, degree)
    matrix = np.zeros((n_vars**degree, index_array.shape[0]))
    matrix[np.arange(n_vars**degree), monomial_of_flat] = 1.0
    return matrix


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


# --------------------------------------------------------------------------------------------
# Polynomials
# --------------------------------------------------------------------------------------------


def _polynomial_arrays(coefficients: Any, exponents: Any) -> tuple[np.ndarray, np.ndarray]:
    coefficient_array = np.array(coefficients, dtype=float)
    if coefficient_array.ndim == 1:
        coefficient_array = coefficient_array.reshape(1, -1)
    exponent_array = _as_exponent_array(exponents)
    if coefficient_array.ndim != 2 or coefficient_array.shape[1] != exponent_array.shape[0]:
        raise ConfigError(
            f"coefficients must have shape (m, K) with K = {exponent_array.shape[0]} terms, "
            f"got {coefficient_array.shape}"
        )
    if not np.all(np.isfinite(coefficient_array)):
        raise ConfigError("polynomial coefficients must be finite")
    return coefficient_array, exponent_array


@dataclass(frozen=True, eq=False)
class Polynomial:
    """A vector of ``m`` polynomials in ``n`` variables: ``p(z) = C @ [z^e_k]_k``.

    Parameters
    ----------
    coefficients : numpy.ndarray, shape (m, K)
        Coefficient of term ``k`` in output ``i``.
    exponents : numpy.ndarray, shape (K, n), int
        Exponent vector of each term; a zero row is the constant term. Repeated rows add.
    """

    coefficients: np.ndarray
    exponents: np.ndarray

    def __post_init__(self) -> None:
        coefficients, exponents = _polynomial_arrays(self.coefficients, self.exponents)
        object.__setattr__(self, "coefficients", coefficients)
        object.__setattr__(self, "exponents", exponents)

    @property
    def n_outputs(self) -> int:
        """Number of polynomials ``m``."""
        return int(self.coefficients.shape[0])

    @property
    def n_vars(self) -> int:
        """Number of variables ``n``."""
        return int(self.exponents.shape[1])

    def __call__(self, z: Any) -> np.ndarray:
        """Evaluate at ``z`` of shape (n,) or (..., n)."""
        return evaluate_polynomial(self.coefficients, self.exponents, z)

    def to_lifted(self, basis: MonomialBasis) -> tuple[np.ndarray, np.ndarray]:
        """``(G, g0)`` with ``p(z) = G @ basis.lift(z) + g0``; see :func:`polynomial_to_lifted`."""
        return polynomial_to_lifted(self.coefficients, self.exponents, basis)

    def constraint_rows(
        self, lower: Any, upper: Any, basis: MonomialBasis
    ) -> tuple[np.ndarray, np.ndarray]:
        """Rows ``H Z <= h`` for ``lower <= p(z) <= upper``; see :func:`polynomial_constraint_rows`."""
        return polynomial_constraint_rows(self.coefficients, self.exponents, lower, upper, basis)


def polynomial_from_terms(
    n_vars: int, terms: Mapping[tuple[int, ...], float] | Sequence[Mapping[tuple[int, ...], float]]
) -> Polynomial:
    """Build a :class:`Polynomial` from ``{exponent_tuple: coefficient}`` dictionaries.

    Parameters
    ----------
    n_vars : int
        Number of variables.
    terms : mapping or sequence of mappings
        One mapping per output (a single mapping is one output). Build exponents with
        :func:`monomial`, e.g. ``{monomial(3, {0: 1, 1: 1}): 2.0, (0, 0, 0): -1.0}`` is
        ``2 z0 z1 - 1``.

    Returns
    -------
    Polynomial
    """
    outputs = [terms] if isinstance(terms, Mapping) else list(terms)
    exponents = sorted({tuple(int(e) for e in key) for output in outputs for key in output},
                       key=_order_key)
    if any(len(e) != n_vars for e in exponents):
        raise ConfigError(f"every exponent must have {n_vars} entries")
    position = {e: k for k, e in enumerate(exponents)}
    coefficients = np.zeros((len(outputs), len(exponents)))
    for i, output in enumerate(outputs):
        for key, value in output.items():
            coefficients[i, position[tuple(int(e) for e in key)]] += float(value)
    return Polynomial(coefficients, np.array(exponents, dtype=np.int64).reshape(-1, n_vars))


def evaluate_polynomial(coefficients: Any, exponents: Any, z: Any) -> np.ndarray:
    """Evaluate ``p(z) = C @ [z^e_k]_k`` directly (no lift).

    Each monomial is the product of its nonzero powers only (a factor ``z_j^0 = 1`` changes no
    bit of a product), so evaluating many points costs a few array products per monomial; this
    is what judges every flight's thrusts between samples.

    Parameters
    ----------
    coefficients : array_like, shape (m, K) or (K,)
    exponents : array_like, shape (K, n)
    z : array_like, shape (n,) or (..., n)

    Returns
    -------
    numpy.ndarray, shape (m,) or (..., m)
    """
    coefficient_array, exponent_array = _polynomial_arrays(coefficients, exponents)
    values = np.asarray(z, dtype=float)
    if values.shape[-1:] != (exponent_array.shape[1],):
        raise ConfigError(f"z must have a last axis of {exponent_array.shape[1]}")
    terms = np.ones(values.shape[:-1] + (exponent_array.shape[0],))
    for k, powers in enumerate(exponent_array):
        for j in np.flatnonzero(powers):
            terms[..., k] *= values[..., j] ** powers[j]
    return terms @ coefficient_array.T


def polynomial_to_lifted(
    coefficients: Any, exponents: Any, basis: MonomialBasis
) -> tuple[np.ndarray, np.ndarray]:
    """Write a polynomial as an affine function of the lift: ``p(z) = G @ basis.lift(z) + g0``.

    Parameters
    ----------
    coefficients : array_like, shape (m, K) or (K,)
    exponents : array_like, shape (K, n)
        A zero row is a constant term (it goes to ``g0``, also when the basis has a constant).
    basis : MonomialBasis

    Returns
    -------
    G : numpy.ndarray, shape (m, N)
    g0 : numpy.ndarray, shape (m,)

    Raises
    ------
    ConfigError
        If a term with a nonzero coefficient is not a monomial of the basis (named).
    """
    coefficient_array, exponent_array = _polynomial_arrays(coefficients, exponents)
    if exponent_array.shape[1] != basis.n_vars:
        raise ConfigError(f"polynomial has {exponent_array.shape[1]} variables, basis {basis.n_vars}")
    m = coefficient_array.shape[0]
    lifted = np.zeros((m, basis.size))
    offset = np.zeros(m)
    for k, exponent in enumerate(exponent_array):
        column = coefficient_array[:, k]
        if not exponent.any():
            offset += column
        elif np.any(column != 0.0):
            lifted[:, basis.index(exponent)] += column
    return lifted, offset


def polynomial_constraint_rows(
    coefficients: Any, exponents: Any, lower: Any, upper: Any, basis: MonomialBasis
) -> tuple[np.ndarray, np.ndarray]:
    """Linear rows over lifted coordinates for ``lower <= p(z) <= upper``.

    Parameters
    ----------
    coefficients : array_like, shape (m, K) or (K,)
    exponents : array_like, shape (K, n)
    lower, upper : float or array_like, shape (m,)
        Bounds per output; ``-inf`` / ``+inf`` bounds produce no row.
    basis : MonomialBasis

    Returns
    -------
    H : numpy.ndarray, shape (r, N)
    h : numpy.ndarray, shape (r,)
        For each output in order: its upper row ``G_i Z <= upper_i - g0_i``, then its lower row
        ``-G_i Z <= g0_i - lower_i`` (each only if finite).

    Raises
    ------
    ConfigError
        If a bound is NaN, ``lower > upper``, or a monomial is missing from the basis.
    """
    lifted, offset = polynomial_to_lifted(coefficients, exponents, basis)
    m = lifted.shape[0]
    lower_array = np.broadcast_to(np.asarray(lower, dtype=float), (m,))
    upper_array = np.broadcast_to(np.asarray(upper, dtype=float), (m,))
    if np.any(np.isnan(lower_array)) or np.any(np.isnan(upper_array)):
        raise ConfigError("constraint bounds must not be NaN")
    if np.any(lower_array > upper_array):
        raise ConfigError("constraint lower bound above upper bound")
    rows: list[np.ndarray] = []
    bounds: list[float] = []
    for i in range(m):
        if np.isfinite(upper_array[i]):
            rows.append(lifted[i])
            bounds.append(upper_array[i] - offset[i])
        if np.isfinite(lower_array[i]):
            rows.append(-lifted[i])
            bounds.append(offset[i] - lower_array[i])
    return (
        np.array(rows, dtype=float).reshape(len(rows), basis.size),
        np.array(bounds, dtype=float),
    )


# --------------------------------------------------------------------------------------------
# Bounds of the lifted coordinates from a box on the base variables
# --------------------------------------------------------------------------------------------


def _power_interval(lo: float, hi: float, power: int) -> tuple[float, float]:
    """Exact range of ``x**power`` for ``x`` in ``[lo, hi]``."""
    a, b = lo**power, hi**power
    if power % 2 == 1:
        return a, b
    if lo <= 0.0 <= hi:
        return 0.0, max(a, b)
    return min(a, b), max(a, b)


def monomial_bounds(basis: MonomialBasis, lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    """Range of every monomial of ``basis`` when ``lower <= z <= upper`` (interval arithmetic).

    Each power is bounded exactly, and powers of distinct variables multiply as independent
    intervals, so the bound of each monomial is tight over the box (one monomial at a time, not
    jointly).

    Parameters
    ----------
    basis : MonomialBasis
    lower, upper : array_like, shape (n,)
        The box on the base variables.

    Returns
    -------
    lo, hi : numpy.ndarray, shape (N,)
    """
    lower_array = np.asarray(lower, dtype=float).reshape(-1)
    upper_array = np.asarray(upper, dtype=float).reshape(-1)
    if lower_array.shape != (basis.n_vars,) or upper_array.shape != (basis.n_vars,):
        raise ConfigError(f"the box must have {basis.n_vars} lower and upper bounds")
    if np.any(lower_array > upper_array):
        raise ConfigError("box lower bound above upper bound")
    lo_out = np.empty(basis.size)
    hi_out = np.empty(basis.size)
    for k, exponent in enumerate(basis.exponents):
        lo_k, hi_k = 1.0, 1.0
        for var, power in enumerate(exponent):
            if power == 0:
                continue
            p_lo, p_hi = _power_interval(lower_array[var], upper_array[var], int(power))
            candidates = (lo_k * p_lo, lo_k * p_hi, hi_k * p_lo, hi_k * p_hi)
            lo_k, hi_k = min(candidates), max(candidates)
        lo_out[k], hi_out[k] = lo_k, hi_k
    return lo_out, hi_out


def box_constraint_rows(
    basis: MonomialBasis, lower: Any, upper: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows ``+-Z_k <= bound`` bounding every lifted coordinate by :func:`monomial_bounds`.

    A side whose bound is 0 (the lower bound of an even power when the box holds 0) is left out:
    it puts the origin on the boundary of the lifted constraint set, which breaks finite
    determination (docs/design.md section 7), and it holds on every real state anyway.

    Returns
    -------
    H : numpy.ndarray, shape (r, N)
    h : numpy.ndarray, shape (r,)
        Upper rows first (one per coordinate kept), then lower rows.
    lo, hi : numpy.ndarray, shape (N,)
        The bounds, with a left-out side as ``-inf`` / ``+inf``.
    """
    lo, hi = monomial_bounds(basis, lower, upper)
    lo = np.where(lo < 0.0, lo, -np.inf)
    hi = np.where(hi > 0.0, hi, np.inf)
    eye = np.eye(basis.size)
    keep_hi, keep_lo = np.isfinite(hi), np.isfinite(lo)
    H = np.vstack([eye[keep_hi], -eye[keep_lo]])
    h = np.concatenate([hi[keep_hi], -lo[keep_lo]])
    return H, h, lo, hi

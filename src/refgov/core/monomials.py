"""Monomials of ``n`` variables: their order, :class:`MonomialBasis`, Kronecker maps, bounds on a box.

A lift's coordinates are monomials; this module says which ones and in what order
(:class:`MonomialBasis`, :func:`monomial_basis`, :func:`monomial`), relates the degree-``p``
monomials to the Kronecker power ``x^{(x)p}`` (:func:`elimination_matrix`,
:func:`duplication_matrix`), and bounds every monomial over a box of the variables
(:func:`monomial_bounds`, :func:`box_constraint_rows`). :mod:`refgov.core.lifting` builds the
lifted dynamics on these bases and :mod:`refgov.core.polynomials` writes polynomials over them.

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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np

from refgov.base.errors import ConfigError

__all__ = [
    "MonomialBasis",
    "box_constraint_rows",
    "duplication_matrix",
    "elimination_matrix",
    "monomial",
    "monomial_bounds",
    "monomial_basis",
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

        Parameters
        ----------
        exponent : sequence of int, length n_vars
            The monomial's exponent of each variable (``z0 z2^2`` -> ``(1, 0, 2, ...)``).

        Returns
        -------
        int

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

    Parameters
    ----------
    basis : MonomialBasis
        The lifted coordinates ``Z``.
    lower, upper : array_like, shape (n_vars,)
        The box on the base variables ``z`` (``lower <= z <= upper``).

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

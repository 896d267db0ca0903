"""Polynomials over monomials: :class:`Polynomial`, their values, and their rows in lifted coordinates.

A vector of polynomials ``p(z) = C [z^e_k]_k`` is a coefficient matrix over exponents; it is
evaluated at points (:func:`evaluate_polynomial`), rewritten as a linear map of a basis's
monomials (:func:`polynomial_to_lifted`), and a constraint ``lower <= p(z) <= upper`` becomes
linear rows ``H Z <= h`` in the lifted coordinates (:func:`polynomial_constraint_rows`), which is
what the lifting is for (:mod:`refgov.core.lifting`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.core.monomials import MonomialBasis, _as_exponent_array, _order_key

__all__ = [
    "Polynomial",
    "evaluate_polynomial",
    "polynomial_constraint_rows",
    "polynomial_from_terms",
    "polynomial_to_lifted",
]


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
        """``(G, g0)`` with ``p(z) = G @ basis.lift(z) + g0``; see :func:`polynomial_to_lifted`.

        Parameters
        ----------
        basis : MonomialBasis
            The lifted coordinates; it must hold every monomial of ``p`` but the constant.

        Returns
        -------
        G : numpy.ndarray, shape (m, N)
        g0 : numpy.ndarray, shape (m,)
            One row per component of ``p`` (as :func:`polynomial_to_lifted`).
        """
        return polynomial_to_lifted(self.coefficients, self.exponents, basis)

    def constraint_rows(
        self, lower: Any, upper: Any, basis: MonomialBasis
    ) -> tuple[np.ndarray, np.ndarray]:
        """Rows ``H Z <= h`` for ``lower <= p(z) <= upper``; see :func:`polynomial_constraint_rows`.

        Parameters
        ----------
        lower, upper : float
            The bounds on ``p(z)``; ``-inf`` / ``inf`` leaves a side out.
        basis : MonomialBasis
            The lifted coordinates.

        Returns
        -------
        H : numpy.ndarray, shape (r, N)
        h : numpy.ndarray, shape (r,)
        """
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

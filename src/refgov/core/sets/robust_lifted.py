"""Robust admissible sets for quadratic constraints on the lifted system: a tube.

The base system is ``z+ = A z + E w`` (``A`` Schur, ``w`` in a zonotope ``W`` centred at 0) and
each constraint is a quadratic polynomial ``p(y) = r + c.y + y^T Q y`` (``Q`` symmetric) of an
output ``y = M z``, required ``p(y + f) + eta <= 0`` for every ``f`` in an extra set ``F`` (e.g. the
disturbance inside a sample period) with an output margin ``eta >= 0``. With the monomials
``Z = lift(z)`` of a degree-2 basis, ``p(M A^k z)`` is linear in ``Phi^k Z``
(``Phi = lifted_dynamics(A, basis)``, exact), so the nominal set is a lifted MOAS
(:mod:`refgov.core.sets.moas`). Under the disturbance the lifted state does not move linearly, so
instead of the exact worst case each row is tightened by a bound ``tau_k`` that grows with the
step: a tube around the nominal prediction. See :func:`robust_lifted_admissible_set` for the
rows and the proof that the result is robustly invariant.

This module is long because the quadratic constraints, the tube's bounds ``tau_k`` and the lifted
rows are one construction with one invariance proof (in :func:`robust_lifted_admissible_set`),
which a split would scatter over files.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from refgov.base import constants
from refgov.base.errors import ConfigError, DisturbanceTooLargeError
from refgov.core.lifting import lifted_dynamics
from refgov.core.monomials import MonomialBasis, monomial_bounds
from refgov.core.polynomials import polynomial_to_lifted
from refgov.core.reproducible import matmul, row_norms
from refgov.core.sets import lp, moas
from refgov.core.sets.moas import MOASMethod, MOASResult, ProgressCallback, StepBounds
from refgov.core.sets.polyhedron import Polyhedron
from refgov.core.sets.robust import ReachSums, _disturbance_input, _schur_matrix
from refgov.core.sets.zonotope import Zonotope

__all__ = [
    "QuadraticConstraint",
    "RobustLiftedResult",
    "quadratic_constraints",
    "region_box_constraints",
    "robust_lifted_admissible_set",
]


def _finite(value: Any, name: str, ndim: int) -> NDArray[np.float64]:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a real array: {exc}") from exc
    if array.ndim != ndim or not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be a finite {ndim}-D array, got shape {array.shape}")
    return array


@dataclass(frozen=True, eq=False)
class QuadraticConstraint:
    """The constraint ``p(M z + f) + margin <= 0`` for all ``f`` in ``extra``.

    ``p(y) = offset + linear.y + y^T quadratic y`` on the output ``y = M z`` (dimension ``q``).

    Parameters
    ----------
    offset : float
        ``r = p(0)``; must be negative for the origin to be admissible.
    linear : array_like, shape (q,)
        ``c``.
    quadratic : array_like, shape (q, q)
        ``Q``, symmetric (to a relative ``SYMMETRY_RTOL``; stored as ``(Q + Q^T)/2``).
    output_map : array_like, shape (q, n), optional
        ``M`` (default: the identity, ``q = n``), e.g. the state at an instant inside a sample
        period as a linear function of the state at the sample.
    extra : Zonotope, optional
        ``F`` of dimension ``q``: an additive set on the output that the constraint must
        tolerate at the same instant (default: none).
    margin : float
        ``eta >= 0``: ``p`` is required ``<= -eta`` (an output disturbance bound).
    name : str
        A label for messages.

    Raises
    ------
    ConfigError
        On shapes that do not match, non-finite entries, an asymmetric ``Q`` or ``margin < 0``.
    """

    offset: float
    linear: NDArray[np.float64]
    quadratic: NDArray[np.float64]
    output_map: NDArray[np.float64] | None = None
    extra: Zonotope | None = None
    margin: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        what = f"constraint {self.name!r}" if self.name else "quadratic constraint"
        offset = float(self.offset)
        margin = float(self.margin)
        if not (np.isfinite(offset) and np.isfinite(margin)):
            raise ConfigError(f"{what}: offset and margin must be finite")
        if margin < 0.0:
            raise ConfigError(f"{what}: margin must be >= 0, got {margin!r}")
        linear = _finite(np.ravel(np.asarray(self.linear, dtype=np.float64)), f"{what} linear",
                         1)
        q = linear.size
        if q == 0:
            raise ConfigError(f"{what}: the output has no coordinate")
        quadratic = _finite(self.quadratic, f"{what} quadratic", 2)
        if quadratic.shape != (q, q):
            raise ConfigError(f"{what}: quadratic must have shape ({q}, {q}), got "
                              f"{quadratic.shape}")
        scale = max(1.0, float(np.max(np.abs(quadratic))))
        if np.max(np.abs(quadratic - quadratic.T)) > constants.SYMMETRY_RTOL * scale:
            raise ConfigError(f"{what}: quadratic must be symmetric")
        quadratic = (quadratic + quadratic.T) / 2.0
        output_map = None
        if self.output_map is not None:
            output_map = _finite(self.output_map, f"{what} output_map", 2)
            if output_map.shape[0] != q:
                raise ConfigError(f"{what}: output_map must have {q} rows, got "
                                  f"{output_map.shape}")
            output_map.setflags(write=False)
        if self.extra is not None:
            if not isinstance(self.extra, Zonotope) or self.extra.dim != q:
                raise ConfigError(f"{what}: extra must be a Zonotope of dimension {q}")
        for array in (linear, quadratic):
            array.setflags(write=False)
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "margin", margin)
        object.__setattr__(self, "linear", linear)
        object.__setattr__(self, "quadratic", quadratic)
        object.__setattr__(self, "output_map", output_map)

    @property
    def output_dim(self) -> int:
        """``q``, the dimension of ``y``."""
        return int(self.linear.size)

    def output_matrix(self, n_vars: int) -> NDArray[np.float64]:
        """``M`` as an array (the identity when not given; then ``q`` must equal ``n_vars``).

        Parameters
        ----------
        n_vars : int
            Dimension of the state ``z`` the output map acts on.
        """
        if self.output_map is None:
            if self.output_dim != n_vars:
                raise ConfigError(
                    f"constraint {self.name!r}: without output_map the output is the state, "
                    f"so linear must have {n_vars} entries, got {self.output_dim}"
                )
            return np.eye(n_vars)
        if self.output_map.shape[1] != n_vars:
            raise ConfigError(f"constraint {self.name!r}: output_map must have {n_vars} "
                              f"columns, got {self.output_map.shape[1]}")
        return np.asarray(self.output_map)

    def evaluate(self, y: ArrayLike) -> float | NDArray[np.float64]:
        """``p(y)`` for ``y`` of shape (q,) or (..., q) (no margin, no ``F``).

        Parameters
        ----------
        y : array_like, shape (q,) or (..., q)
            Output(s) ``y = M z``.
        """
        Y = np.asarray(y, dtype=np.float64)
        if Y.shape[-1:] != (self.output_dim,):
            raise ConfigError(f"y must have a last axis of {self.output_dim}, got {Y.shape}")
        values = self.offset + Y @ self.linear + np.einsum("...i,ij,...j->...", Y,
                                                            self.quadratic, Y)
        return float(values) if Y.ndim == 1 else values


def quadratic_constraints(
    coefficients: ArrayLike,
    exponents: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    *,
    output_map: ArrayLike | None = None,
    extra: Zonotope | None = None,
    margin: float = 0.0,
) -> list[QuadraticConstraint]:
    """``lower <= p(y) <= upper`` for polynomials of degree <= 2 as :class:`QuadraticConstraint`.

    The representation of :func:`refgov.core.polynomials.polynomial_constraint_rows`: ``p_i(y) =
    sum_k coefficients[i, k] y^exponents[k]`` (a zero exponent is the constant; repeated
    exponents add), here on the output ``y`` (``q = exponents.shape[1]`` variables).

    Parameters
    ----------
    coefficients : array_like, shape (m, K) or (K,)
    exponents : array_like, shape (K, q)
        Each of total degree <= 2.
    lower, upper : float or array_like, shape (m,)
        Bounds per polynomial; an infinite bound gives no constraint.
    output_map, extra, margin
        Given to every constraint (see :class:`QuadraticConstraint`).

    Returns
    -------
    list of QuadraticConstraint
        For each polynomial in order: ``p_i - upper_i <= 0`` then ``lower_i - p_i <= 0`` (each
        only if finite), named ``"p{i} <= upper"`` and ``"p{i} >= lower"``.

    Raises
    ------
    ConfigError
        On a term of degree above 2, NaN bounds, ``lower > upper`` or bad shapes.
    """
    coefs = np.array(coefficients, dtype=np.float64)
    if coefs.ndim == 1:
        coefs = coefs.reshape(1, -1)
    exps = np.asarray(exponents)
    if exps.ndim != 2 or coefs.ndim != 2 or coefs.shape[1] != exps.shape[0]:
        raise ConfigError(f"coefficients (m, K) and exponents (K, q) disagree: "
                          f"{coefs.shape} and {exps.shape}")
    if not np.all(np.isfinite(coefs)):
        raise ConfigError("polynomial coefficients must be finite")
    if exps.size and (np.any(exps < 0) or np.any(exps != np.round(exps))):
        raise ConfigError("exponents must be non-negative integers")
    exps = exps.astype(np.int64)
    if exps.size and int(exps.sum(axis=1).max()) > 2:
        raise ConfigError("a quadratic constraint takes terms of degree <= 2 only")
    m, q = coefs.shape[0], exps.shape[1]
    lo = np.broadcast_to(np.asarray(lower, dtype=np.float64), (m,))
    hi = np.broadcast_to(np.asarray(upper, dtype=np.float64), (m,))
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
        raise ConfigError("constraint bounds must not be NaN")
    if np.any(lo > hi):
        raise ConfigError("constraint lower bound above upper bound")
    out: list[QuadraticConstraint] = []
    for i in range(m):
        r, c, Q = 0.0, np.zeros(q), np.zeros((q, q))
        for coef, e in zip(coefs[i], exps):
            idx = [j for j in range(q) for _ in range(int(e[j]))]
            if len(idx) == 0:
                r += coef
            elif len(idx) == 1:
                c[idx[0]] += coef
            elif idx[0] == idx[1]:
                Q[idx[0], idx[0]] += coef
            else:
                Q[idx[0], idx[1]] += coef / 2.0
                Q[idx[1], idx[0]] += coef / 2.0
        common = dict(output_map=output_map, extra=extra, margin=margin)
        if np.isfinite(hi[i]):
            out.append(QuadraticConstraint(r - hi[i], c, Q, name=f"p{i} <= upper", **common))
        if np.isfinite(lo[i]):
            out.append(QuadraticConstraint(lo[i] - r, -c, -Q, name=f"p{i} >= lower", **common))
    return out


def region_box_constraints(
    region: Polyhedron, basis: MonomialBasis | None = None
) -> list[QuadraticConstraint]:
    """Constraints ``L_jl <= z_j z_l <= U_jl`` from the bounding box of ``region``.

    ``[L_jl, U_jl]`` is the exact range of ``z_j z_l`` over the box (interval products, as
    :func:`refgov.core.monomials.monomial_bounds`). The lower side of a square (0, since the box holds
    the origin) is left out, as in :func:`refgov.core.monomials.box_constraint_rows`: it would put the
    origin on the boundary. Every point of ``region`` satisfies them; as robust constraints they
    bound the degree-2 coordinates of the lifted set, which makes it bounded.

    Parameters
    ----------
    region : Polyhedron
        Bounded, with the origin in its interior.
    basis : MonomialBasis, optional
        Only its degree-2 monomials get constraints (default: all ``j <= l``).

    Returns
    -------
    list of QuadraticConstraint
        On the state (no output map), named ``"z{j}*z{l} <= U"`` / ``"... >= L"``.

    Raises
    ------
    UnboundedSetError
        If ``region`` is unbounded.
    """
    lo, hi = region.coordinate_bounds()
    n = region.dim
    pairs = [(j, l) for j in range(n) for l in range(j, n)]
    if basis is not None:
        if basis.n_vars != n:
            raise ConfigError(f"the basis has {basis.n_vars} variables, the region {n}")
        pairs = [(j, l) for j, l in pairs if _pair_exponent(j, l, n) in basis]
    if not pairs:
        return []
    pair_basis = MonomialBasis.from_exponents(
        np.array([_pair_exponent(j, l, n) for j, l in pairs]), n_vars=n)
    low, high = monomial_bounds(pair_basis, lo, hi)
    out: list[QuadraticConstraint] = []
    for k, exponent in enumerate(pair_basis.exponents):
        j, l = [i for i in range(n) for _ in range(int(exponent[i]))]
        Q = np.zeros((n, n))
        Q[j, l] += 0.5
        Q[l, j] += 0.5
        if high[k] > 0.0:
            out.append(QuadraticConstraint(-high[k], np.zeros(n), Q, name=f"z{j}*z{l} <= U"))
        if j != l and low[k] < 0.0:
            out.append(QuadraticConstraint(low[k], np.zeros(n), -Q, name=f"z{j}*z{l} >= L"))
    return out


def _pair_exponent(j: int, l: int, n: int) -> tuple[int, ...]:
    e = [0] * n
    e[j] += 1
    e[l] += 1
    return tuple(e)


@dataclass(frozen=True, kw_only=True)
class RobustLiftedResult(MOASResult):
    """A robust lifted admissible set: a :class:`~refgov.core.sets.moas.MOASResult` over ``Z``.

    The polyhedron lives in the lifted coordinates ``Z = basis.lift(z)``; a state ``z`` is
    admissible when ``lift(z)`` is in it.

    Attributes
    ----------
    basis : MonomialBasis
    lifted_matrix : numpy.ndarray, shape (N, N)
        ``Phi = lifted_dynamics(A, basis)``.
    constraints : tuple of QuadraticConstraint
    region : Polyhedron
        ``R`` (its rows are in the set, on the degree-1 coordinates).
    disturbance_matrix : numpy.ndarray, shape (n, d)
    disturbance : Zonotope
    output_bounds : tuple of numpy.ndarray
        Per constraint, ``Ybar_j = max_(z in R) |(M z)_j|``.
    tau_inf : numpy.ndarray, shape (len(constraints),)
        Rigorous upper bound of each constraint's total tightening ``tau_inf``.
    worst_margin : float
        ``min_i (r_i + tau_inf_i) / (r_i + tau_inf_i(W = 0))``: the smallest fraction of a
        constraint's margin at the origin (``-p_i(0)`` less what ``F`` and ``eta`` take) that the
        disturbance ``W`` leaves (1 without disturbance).
    tail_horizon : int
        Horizon ``K`` of the tail bound (see :class:`~refgov.core.sets.robust.ReachSums`).
    """

    basis: MonomialBasis
    lifted_matrix: NDArray[np.float64]
    constraints: tuple[QuadraticConstraint, ...]
    region: Polyhedron
    disturbance_matrix: NDArray[np.float64]
    disturbance: Zonotope
    output_bounds: tuple[NDArray[np.float64], ...]
    tau_inf: NDArray[np.float64]
    worst_margin: float
    tail_horizon: int


class _Tube:
    """``tau_k`` of every constraint, from one :class:`ReachSums` over all their rows."""

    def __init__(self, A: NDArray[np.float64], E: NDArray[np.float64], W: Zonotope,
                 maps: list[NDArray[np.float64]], constraints: Sequence[QuadraticConstraint],
                 ybar: list[NDArray[np.float64]]) -> None:
        rows, self._direction, self._radius = [], [], []
        for M, con in zip(maps, constraints):
            self._direction.append(len(rows))
            rows.append(matmul(con.linear, M))
            self._radius.append(np.arange(len(rows), len(rows) + M.shape[0]))
            rows.extend(M)
        # Constraints on the state share the rows of M = I: sum each distinct row once.
        unique, inverse = np.unique(np.array(rows), axis=0, return_inverse=True)
        inverse = inverse.ravel()
        self._direction = [int(inverse[j]) for j in self._direction]
        self._radius = [inverse[j] for j in self._radius]
        self.reach = ReachSums(A, E, W, unique)
        self._constraints = constraints
        self._ybar = ybar
        self._abs_q = [np.abs(con.quadratic) for con in constraints]
        self._h_extra = np.array([0.0 if con.extra is None else float(con.extra.support(
            con.linear)) for con in constraints])
        self._r_extra = [np.zeros(con.output_dim) if con.extra is None else con.extra.radius()
                         for con in constraints]
        self._history: list[NDArray[np.float64]] = []

    def _tau(self, support: NDArray[np.float64], absolute: NDArray[np.float64],
             scale: float = 1.0) -> NDArray[np.float64]:
        """``tau`` from the reach sums (W scaled by ``scale``): eta + h_(M E + F)(c) + |Q| terms."""
        out = np.empty(len(self._constraints))
        for i, con in enumerate(self._constraints):
            e = scale * absolute[self._radius[i]] + self._r_extra[i]
            out[i] = (con.margin + self._h_extra[i] + scale * support[self._direction[i]]
                      + 2.0 * matmul(matmul(self._ybar[i], self._abs_q[i]), e)
                      + matmul(matmul(e, self._abs_q[i]), e))
        return out

    def tau(self, k: int) -> NDArray[np.float64]:
        """``tau_k`` of every constraint."""
        while len(self._history) <= k:
            j = len(self._history)
            self._history.append(self._tau(self.reach.support(j), self.reach.absolute(j)))
        return self._history[k]

    def tau_inf_bound(self, scale: float = 1.0) -> NDArray[np.float64]:
        """Upper bound of ``tau_inf`` for ``W`` scaled by ``scale`` (``tau`` increases in both
        sums, whose bounds scale with ``W``)."""
        return self._tau(self.reach.support_bound(), self.reach.absolute_bound(), scale)

    def largest_scale(self, offsets: NDArray[np.float64],
                      slack: NDArray[np.float64]) -> NDArray[np.float64]:
        """Per constraint, the largest ``s`` with ``r + tau_inf(s W) + slack < 0``.

        With ``R`` (so ``Ybar``) and ``F`` fixed, the bounds of both sums scale with ``s``, so
        ``tau_inf(s W) = t0 + a s + b s^2`` with ``b >= 0``; ``t0, a, b`` are read off three
        evaluations. The positive root of ``b s^2 + a s + c0`` (``c0 = r + t0 + slack < 0``) is
        ``-2 c0 / (a + sqrt(a^2 - 4 b c0))``; 0 if ``c0 >= 0``, ``inf`` if ``a = b = 0``.
        """
        sup, ab = self.reach.support_bound(), self.reach.absolute_bound()
        t0 = self._tau(sup, ab, 0.0)
        t1 = self._tau(sup, ab, 1.0)
        t2 = self._tau(sup, ab, 2.0)
        b = np.maximum((t2 - 2.0 * t1 + t0) / 2.0, 0.0)
        a = np.maximum(t1 - t0 - b, 0.0)
        c0 = offsets + t0 + slack
        out = np.full(c0.shape, np.inf)
        for i in range(c0.size):
            if c0[i] >= 0.0:
                out[i] = 0.0
            elif a[i] > 0.0 or b[i] > 0.0:
                out[i] = -2.0 * c0[i] / (a[i] + np.sqrt(a[i] ** 2 - 4.0 * b[i] * c0[i]))
        return out


def robust_lifted_admissible_set(
    A: Any,
    basis: MonomialBasis,
    constraints: Sequence[QuadraticConstraint],
    E: ArrayLike,
    W: Zonotope,
    region: Polyhedron,
    *,
    region_rows: Sequence[QuadraticConstraint] = (),
    max_iterations: int = constants.MAX_MOAS_ITERATIONS,
    method: MOASMethod = "fast",
    remove_redundant: bool = True,
    tol: float = constants.REDUNDANCY_TOL,
    progress: ProgressCallback | None = None,
) -> RobustLiftedResult:
    r"""Robustly invariant lifted set for quadratic constraints under ``z+ = A z + E w``.

    **Rows.** With the tube of error sets ``E_k = D_0 + ... + D_(k-1)``, ``D_j = A^j E W``
    (:class:`~refgov.core.sets.robust.ReachSums`), constraint ``i`` at step ``k`` gives the row::

        p(M A^k z) + tau_k <= 0,
        tau_k = eta + h_(M E_k + F)(c) + sum_(j,l) |Q_jl| (2 Ybar_j e_l + e_j e_l),

    ``e = rad(M E_k) + rad(F)`` (``>= rad(M E_k + F)``, with equality when ``F`` is centred at 0)
    and ``Ybar_j = max_(z in R) |(M z)_j|`` (LPs over ``R``). ``p(M A^k z)`` is a polynomial of
    degree <= 2 in ``z``; written as ``r + G Z`` on the basis (which must hold its monomials),
    the row is ``G Phi^k Z <= -(r + tau_k)`` (``p(M A^k z) = r + G lift(A^k z) = r + G Phi^k Z``).
    The rows of ``R`` are added on the degree-1 coordinates as invariant rows (never
    propagated), so the set lies in ``R``; so are ``region_rows``, quadratic rows that every
    point of ``R`` satisfies (:func:`region_box_constraints`: they bound the degree-2
    coordinates, which makes the set bounded, and need no tightening because ``R`` is robustly
    invariant), with two tangents ``z_j^2 >= 2 a z_j - a^2`` per square in the basis (true for
    every real point: they bound the squares from below).

    **Soundness.** Write ``row(i, k)(z)`` for ``p(M A^k z) + tau_k``.

    (i) Step 0: ``E_0 = {0}``, so ``tau_0 = eta + h_F(c) + sum |Q_jl| (2 Ybar_j e_l + e_j e_l)``
    with ``e = rad(F)``. For ``z`` in ``R`` and ``f`` in ``F``, ``p(Mz + f) - p(Mz) =
    c.f + 2 (Mz)^T Q f + f^T Q f <= h_F(c) + sum |Q_jl| (2 Ybar_j |f_l| + |f_j| |f_l|) <=
    tau_0 - eta``, since ``|(Mz)_j| <= Ybar_j`` and ``|f_l| <= e_l``. So ``row(i, 0)(z) <= 0``
    gives the true constraint ``p(Mz + f) + eta <= 0`` for every ``f`` in ``F``.

    (ii) Chain condition: ``row(i, k)(A z + E w) <= row(i, k+1)(z)`` for ``z`` in ``R`` and
    ``w`` in ``W``. With ``ybar = M A^(k+1) z`` and ``a = M A^k E w`` (a point of ``M D_k``),
    ``p(M A^k (A z + E w)) = p(ybar + a) = p(ybar) + c.a + 2 ybar^T Q a + a^T Q a
    <= p(ybar) + h_(M D_k)(c) + sum |Q_jl| (2 Ybar_j ahat_l + ahat_j ahat_l)``, ``ahat =
    rad(M D_k)``, because ``|ybar_j| <= Ybar_j``: ``A^(k+1) z`` is in ``R``, which is invariant
    under the nominal ``z+ = A z`` (robustly invariant and ``0`` in ``W``). And ``tau_(k+1) -
    tau_k`` is at least that increment: support functions add over Minkowski sums,
    ``h_(M E_(k+1) + F)(c) = h_(M E_k + F)(c) + h_(M D_k)(c)``; radii add over sums of zonotopes
    centred at 0, ``e_(k+1) = e_k + ahat``; so ``e_(k+1),l - e_k,l = ahat_l`` and
    ``e_(k+1),j e_(k+1),l - e_k,j e_k,l = e_k,j ahat_l + ahat_j e_k,l + ahat_j ahat_l >= ahat_j
    ahat_l``.

    (iii) Invariance: let ``O = R ∩ {region rows} ∩ {kept rows}``. For every kept row ``(i, k)``
    the algorithm tested row ``(i, k+1)``: either it was kept, or it was implied by the set of
    that step, a superset of ``O``. (Retirement only skips the rows of an index ``i`` after an
    implied one, and no later row of that ``i`` is kept; termination means the successors of the
    last rows were all implied.) So for ``z`` in ``O`` and ``w`` in ``W``: ``A z + E w`` is in
    ``R`` (given), so it meets the region rows (which hold on all of ``R``), and by (ii) every
    kept row at ``A z + E w`` is at most ``row(i, k+1)(z) <= 0``. So
    ``O`` is robustly invariant, and by (i) every trajectory from ``O`` meets every constraint
    at every step. All of this on real lifted points ``Z = lift(z)``, and up to the LP tolerance
    ``tol``, as in the nominal code.

    The set is sound, not necessarily maximal: the retirement here rests on the invariance
    argument (iii), not on the nominal one (the bounds do not compose exactly, so a retired
    row need not be implied later). With ``W = {0}`` the bounds are constant and the result is
    the nominal lifted MOAS with the same rows and ``R``.

    **Why W must be centred at 0.** Then ``0`` is in ``W``, so the robustly invariant ``R`` is
    also invariant under ``z+ = A z`` (used in (ii) for ``Ybar``), the tubes are nested
    (``E_k`` in ``E_(k+1)``), and their radii add exactly (``rad(D_0 + D_1) = rad(D_0) +
    rad(D_1)``), which (ii) needs. A zonotope with another centre is refused.

    **Existence.** Every bound ``-(r + tau_k)`` must stay positive; ``tau_k`` increases to
    ``tau_inf``, so the test is ``p(0) + tau_inf < 0`` per constraint (normalised: by more than
    ``tol``), with the rigorous bound of ``tau_inf``. Otherwise
    :class:`~refgov.base.errors.DisturbanceTooLargeError` reports ``largest_scale``: with ``R`` held
    fixed, ``tau_inf(s W) = t0 + a s + b s^2``, solved per constraint (the smallest root over
    constraints). A larger ``W`` also needs a larger ``R``, so the true limit may be smaller.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Schur-stable base dynamics.
    basis : MonomialBasis
        Over ``z``, degree <= 2, without the constant monomial, with every degree-1 monomial,
        closed under ``A`` (:func:`~refgov.core.lifting.minimal_basis`), holding the monomials of
        every ``p(M z)``.
    constraints : sequence of QuadraticConstraint
        Constraints, tightened by the tube.
    region_rows : sequence of QuadraticConstraint
        Rows that hold at every point of ``region`` (the caller's promise; no output map, no
        extra set, no margin), added untightened: :func:`region_box_constraints`, needed for a
        bounded set unless ``constraints`` bound the degree-2 coordinates themselves.
    E : array_like, shape (n, d) or (n,)
        Disturbance input matrix.
    W : Zonotope
        Disturbance set of dimension ``d``, centred at 0.
    region : Polyhedron
        ``R`` in ``z``-space: bounded, the origin in its interior, robustly invariant for
        ``z+ = A z + E w`` (e.g. :func:`~refgov.core.sets.robust.robust_maximal_admissible_set`).
        Checked by one LP per row (to ``REGION_INVARIANCE_TOL``).
    max_iterations, method, remove_redundant, tol, progress
        As in :func:`~refgov.core.sets.moas.maximal_admissible_set`.

    Returns
    -------
    RobustLiftedResult

    Raises
    ------
    DisturbanceTooLargeError
        If some ``p(0) + tau_inf`` is not negative.
    ConfigError
        On bad shapes, a basis of degree above 2 or without a needed monomial, a ``W`` not
        centred at 0, or a region that is not robustly invariant.
    NotStableError, OriginNotInteriorError, UnboundedSetError, IterationLimitError, SolverError
        As in :func:`~refgov.core.sets.moas.maximal_admissible_set` (unbounded: add box rows).
    """
    start = time.perf_counter()
    A_mat = _schur_matrix(A)
    n = A_mat.shape[0]
    deg1 = _check_basis(basis, n)
    Phi = lifted_dynamics(A_mat, basis)
    E_mat = _disturbance_input(E, W, n)
    if np.any(W.center != 0.0):
        raise ConfigError("the disturbance set W must be centred at 0 for the lifted tube "
                          "(nested tubes and a nominally invariant region need 0 in W)")
    constraints = tuple(constraints)
    if not constraints or not all(isinstance(c, QuadraticConstraint) for c in constraints):
        raise ConfigError("constraints must be a non-empty sequence of QuadraticConstraint")
    if not isinstance(region, Polyhedron) or region.dim != n:
        raise ConfigError(f"region must be a Polyhedron of dimension {n}")
    _check_region(region, A_mat, E_mat, W)
    maps = [con.output_matrix(n) for con in constraints]
    for M, con in zip(maps, constraints):
        if con.extra is not None and con.extra.dim != M.shape[0]:
            raise ConfigError(f"constraint {con.name!r}: extra must have dimension "
                              f"{M.shape[0]}")
    ybar = _output_bounds(region, maps)
    G, offsets = _lifted_rows(constraints, maps, basis)
    tube = _Tube(A_mat, E_mat, W, maps, constraints, ybar)
    norms = row_norms(G)
    tau_inf = tube.tau_inf_bound()
    slack = tol * norms
    bad = np.flatnonzero(offsets + tau_inf + slack >= 0.0)
    if bad.size:
        largest = float(np.min(tube.largest_scale(offsets, slack)))
        i = int(bad[np.argmax((offsets + tau_inf)[bad])])
        raise DisturbanceTooLargeError(
            f"the disturbance is too large for constraint {constraints[i].name or i!r}: "
            f"p(0) = {offsets[i]:.6g} and the tightening reaches {tau_inf[i]:.6g} (W scaled by "
            f"less than {largest:.6g} would fit, with the same region)",
            largest_scale=largest,
        )
    S = np.zeros((region.n_rows, basis.size))
    S[:, deg1] = region.H
    s_bounds = region.h
    region_rows = tuple(region_rows)
    if region_rows:
        if not all(isinstance(c, QuadraticConstraint) and c.output_map is None and c.extra is None
                   and c.margin == 0.0 for c in region_rows):
            raise ConfigError("region_rows must be QuadraticConstraints on the state itself "
                              "(no output map, extra set or margin)")
        region_rows = region_rows + _square_tangents(region, basis)
        eye = [np.eye(n)] * len(region_rows)
        G_box, off_box = _lifted_rows(region_rows, eye, basis)
        S = np.vstack([S, G_box])
        s_bounds = np.concatenate([s_bounds, -off_box])
    safe = np.where(norms > 0.0, norms, 1.0)

    def tightening(_Hn: NDArray[np.float64], _hn: NDArray[np.float64],
                   index: NDArray[np.intp]) -> StepBounds:
        return lambda k, rows: (-(offsets + tube.tau(k)) / safe)[index[rows]]

    base = moas._run(Phi, G, -(offsets + tube.tau(0)), S, s_bounds, max_iterations, method,
                     remove_redundant, tol, progress, start, tightening=tightening,
                     merge_duplicates=False)
    return RobustLiftedResult(
        **{f.name: getattr(base, f.name) for f in fields(MOASResult)},
        basis=basis,
        lifted_matrix=Phi,
        constraints=constraints,
        region=region,
        disturbance_matrix=E_mat,
        disturbance=W,
        output_bounds=tuple(ybar),
        tau_inf=tau_inf,
        worst_margin=float(np.min((offsets + tau_inf) / (offsets + tube.tau_inf_bound(0.0)))),
        tail_horizon=tube.reach.tail_horizon,
    )


def _square_tangents(region: Polyhedron, basis: MonomialBasis) -> tuple[QuadraticConstraint, ...]:
    """``z_j^2 >= 2 a z_j - a^2`` (a tangent of the parabola, true for every real ``z_j``) at
    ``a = +-m_j / 2``, ``m_j = max |z_j|`` over ``region``, for each square in the basis.

    Box rows leave out the lower side ``z_j^2 >= 0`` (it would put the origin on the boundary);
    as propagated rows their images bound the squares from below, as untightened region rows
    nothing does. These rows do, with the origin strictly inside (right-hand side ``a^2 > 0``).
    """
    lo, hi = region.coordinate_bounds()
    n = region.dim
    out = []
    for j in range(n):
        if _pair_exponent(j, j, n) not in basis:
            continue
        m = float(max(-lo[j], hi[j]))
        if not m > 0.0:
            continue
        for a in (0.5 * m, -0.5 * m):
            c = np.zeros(n)
            c[j] = 2.0 * a
            Q = np.zeros((n, n))
            Q[j, j] = -1.0
            out.append(QuadraticConstraint(-a * a, c, Q, name=f"z{j}^2 >= tangent at {a:.3g}"))
    return tuple(out)


def _check_basis(basis: MonomialBasis, n: int) -> NDArray[np.intp]:
    """Columns of the degree-1 monomials; the basis must fit the tube (see the caller)."""
    if not isinstance(basis, MonomialBasis):
        raise ConfigError(f"basis must be a MonomialBasis, got {type(basis).__name__}")
    if basis.n_vars != n:
        raise ConfigError(f"the basis has {basis.n_vars} variables but A is {n} x {n}")
    if basis.degree > 2:
        raise ConfigError(f"the lifted tube takes bases of degree <= 2, got {basis.degree}")
    if np.any(basis.degrees == 0):
        raise ConfigError("the basis must not hold the constant monomial (constants go to "
                          "the bounds)")
    eye = np.eye(n, dtype=np.int64)
    missing = [j for j in range(n) if tuple(eye[j]) not in basis]
    if missing:
        raise ConfigError(f"the basis must hold every degree-1 monomial (the rows of the "
                          f"region act on them); z{missing[0]} is missing")
    return np.array([basis.index(eye[j]) for j in range(n)], dtype=np.intp)


def _check_region(region: Polyhedron, A: NDArray[np.float64], E: NDArray[np.float64],
                  W: Zonotope) -> None:
    """``A R + E W`` inside ``R``, row by row (one LP each), to ``REGION_INVARIANCE_TOL``; a row
    found over it is solved again on a fresh model first."""
    if region.n_rows == 0:
        raise ConfigError("the region must be bounded (it has no rows)")
    AH = matmul(region.H, A)
    # A region symmetric about the origin: a row's mirror has the same maximum (-H_i A z over R
    # is H_i A z over -R = R), so one LP answers for both.
    partner = region.central_partners()
    solved = (np.arange(region.n_rows) if partner is None
              else np.flatnonzero(np.arange(region.n_rows) < partner))
    values = np.empty(region.n_rows)
    values[solved] = _row_maxima(AH[solved], region.h[solved] + 1.0, region)
    if partner is not None:
        values[partner[solved]] = values[solved]
    support = np.asarray(W.linear_map(E).support(region.H))
    worst = values + support - region.h
    # A warm-started solve can overshoot a maximum by its primal tolerance times the duals
    # (1.7e-7 seen on a 1,406-row region that fresh LPs find invariant to 5e-15): a row over
    # the tolerance is solved again on a fresh model before the region is refused.
    for i in np.flatnonzero(worst > constants.REGION_INVARIANCE_TOL):
        again = lp.maximise(AH[i], region.H, region.h, allow_unbounded=True)
        if again.status != "optimal":
            raise ConfigError("the region must be a non-empty polyhedron on which every row of "
                              "A R is bounded")
        worst[i] = min(worst[i], again.value + support[i] - region.h[i])
    if np.max(worst) > constants.REGION_INVARIANCE_TOL:
        raise ConfigError(
            f"the region is not robustly invariant for z+ = A z + E w: a normalised row is "
            f"exceeded by {np.max(worst):.3g} (compute it with robust_maximal_admissible_set)"
        )


def _row_maxima(C: NDArray[np.float64], caps: NDArray[np.float64],
                region: Polyhedron) -> NDArray[np.float64]:
    """``max c z`` over the region for each row ``c`` of ``C``, or its cap where that is less.

    A region that holds the origin (``h >= 0``) is solved in the dual form of
    :class:`refgov.core.sets.lp.IncrementalMaximiser` (``n`` rows instead of one per facet:
    2.1 s instead of 6.7 s for the 1,278 rows of a 1 kHz design's O_inf,Z1), each LP capped by
    the row ``c z <= cap`` so that it is bounded (below the cap the value is the maximum). The
    caller caps a row 1 over its bound and solves a capped row again on a fresh model (which
    also tells an unbounded row apart). Otherwise, one warm-started primal model
    (:func:`refgov.core.sets.lp.maximise_each`).
    """
    if not np.all(region.h >= 0.0):
        results = lp.maximise_each(C, region.H, region.h, allow_unbounded=True,
                                   allow_infeasible=True)
        if any(r.status != "optimal" for r in results):
            raise ConfigError("the region must be a non-empty polyhedron on which every row of "
                              "A R is bounded")
        return np.minimum([r.value for r in results], caps)
    model = lp.IncrementalMaximiser(region.dim, region.H, region.h)
    values = np.empty(C.shape[0])
    for k in lp.warm_start_order(C):
        values[k] = model.maximise(C[k], float(caps[k]))[0]
    return values


def _output_bounds(region: Polyhedron, maps: list[NDArray[np.float64]]
                   ) -> list[NDArray[np.float64]]:
    """``Ybar = max_(z in R) |M z|`` per constraint (2 q LPs on one model)."""
    rows = np.vstack([np.vstack([M, -M]) for M in maps])
    unique, inverse = np.unique(rows, axis=0, return_inverse=True)
    results = lp.maximise_each(unique, region.H, region.h, allow_unbounded=True)
    if any(r.status != "optimal" for r in results):
        raise ConfigError("the region must be bounded in every output of the constraints")
    values = np.array([r.value for r in results])[inverse.ravel()]
    out, at = [], 0
    for M in maps:
        q = M.shape[0]
        out.append(np.maximum(np.maximum(values[at:at + q], values[at + q:at + 2 * q]), 0.0))
        at += 2 * q
    return out


def _lifted_rows(constraints: Sequence[QuadraticConstraint], maps: list[NDArray[np.float64]],
                 basis: MonomialBasis) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``p(M z) = r + G lift(z)``: rows ``G`` (m, N) and offsets ``r`` (m,)."""
    n = basis.n_vars
    eye = np.eye(n, dtype=np.int64)
    exponents = [tuple(eye[j]) for j in range(n)]
    pairs = [(j, l) for j in range(n) for l in range(j, n)]
    exponents += [_pair_exponent(j, l, n) for j, l in pairs]
    rows, offsets = [], []
    for M, con in zip(maps, constraints):
        linear = matmul(con.linear, M)
        P = matmul(matmul(M.T, con.quadratic), M)
        quad = [P[j, j] if j == l else P[j, l] + P[l, j] for j, l in pairs]
        try:
            G, _ = polynomial_to_lifted(np.concatenate([linear, quad]), np.array(exponents),
                                        basis)
        except ConfigError as exc:
            raise ConfigError(f"constraint {con.name!r}: p(M z) needs a monomial the basis "
                              f"lacks ({exc})") from None
        rows.append(G[0])
        offsets.append(con.offset)
    return np.array(rows), np.array(offsets)

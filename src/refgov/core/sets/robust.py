"""Disturbance-robust admissible sets of linear systems (Kolmanovsky & Gilbert 1998).

For ``x+ = A x + E w`` with ``A`` Schur and ``w`` in a zonotope ``W``, the disturbance of the
first ``k`` steps moves the state by a point of the error set

    E_k = D_0 + D_1 + ... + D_(k-1),    D_j = A^j E W    (Minkowski sums, E_0 = {0}),

so the worst case of a row ``c.x(k)`` over all disturbance sequences is
``c A^k x(0) + sigma_k(c)`` with ``sigma_k(c) = h_(E_k)(c) = sum_(j<k) h_(D_j)(c)`` (the support
function is additive over Minkowski sums and the steps' disturbances are independent).

This module gives

- :class:`ReachSums`: ``sigma_k`` of a set of rows, computed incrementally (one generator block
  ``A^j E G`` at a time, never all generators of ``E_k``), and a rigorous upper bound of the
  infinite sum ``sigma_inf`` (and of the radius of ``E_inf``) by a geometric tail;
- :func:`robust_maximal_admissible_set`: the maximal robust output admissible set
  ``{x : H A^k x <= h - sigma_k(H), k >= 0}``, by the loops of :mod:`refgov.core.sets.moas` with
  bounds tightened per step;
- :func:`robust_constant_reference_admissible_set`: its constant-reference version;
- :func:`sampled_disturbance`: a rigorous outer zonotope of what a bounded continuous-time
  disturbance does over one sample period.

Floating point: all bounds are inequalities of exact arithmetic evaluated in floating point.
The relative rounding error of a sum over ``K`` steps is of order ``K n eps`` (about 1e-12 here),
far below the tolerance ``tol`` (1e-9) to which the sets are computed anyway.

This module is long because the reach sums with their rigorous tails, the two robust MOAS built on
them and the sampled disturbance are one chain of bounds, each used by the next, whose soundness is
read top to bottom.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from refgov.base import constants
from refgov.base.errors import (
    ConfigError,
    DisturbanceTooLargeError,
    IterationLimitError,
    NotStableError,
)
from refgov.core.reproducible import bound_up, expm, matmul, row_norms, vector_norm
from refgov.core.sets import moas
from refgov.core.sets.moas import MOASMethod, MOASResult, ProgressCallback, StepBounds
from refgov.core.sets.zonotope import Zonotope
from refgov.core.systems import as_discrete_matrix, spectral_radius

__all__ = [
    "ReachSums",
    "RobustMOASResult",
    "robust_constant_reference_admissible_set",
    "robust_maximal_admissible_set",
    "sampled_disturbance",
]


# ---------------------------------------------------------------------------- input checks
def _schur_matrix(A: Any) -> NDArray[np.float64]:
    A_mat = as_discrete_matrix(A)
    rho = spectral_radius(A_mat)
    if not rho < constants.SCHUR_MARGIN:
        raise NotStableError(f"A is not Schur stable (spectral radius {rho:.12g})")
    return A_mat


def _disturbance_input(E: ArrayLike, W: Zonotope, n: int) -> NDArray[np.float64]:
    """``E`` as an (n, d) matrix matching the zonotope ``W`` of dimension d."""
    if not isinstance(W, Zonotope):
        raise ConfigError(f"the disturbance set W must be a Zonotope, got {type(W).__name__}")
    E_mat = np.array(E, dtype=np.float64)
    if E_mat.ndim == 1:
        E_mat = E_mat.reshape(-1, 1)
    if E_mat.ndim != 2 or E_mat.shape != (n, W.dim):
        raise ConfigError(
            f"the disturbance matrix E must have shape ({n}, {W.dim}) (states x dimension of "
            f"W), got {np.shape(E)}"
        )
    if not np.all(np.isfinite(E_mat)):
        raise ConfigError("the disturbance matrix E has non-finite entries")
    return E_mat


# ---------------------------------------------------------------------------- reach sums
class ReachSums:
    """Support and absolute sums of the error sets ``E_k`` of ``x+ = A x + E w``, ``w in W``.

    For rows ``C_i`` (shape (m, n)) and ``D_j = A^j E W`` (a zonotope with centre
    ``a_j = A^j E c0`` and generators ``P_j = A^j E G``):

    - ``support(k)_i = sigma_k(C_i) = sum_(j<k) h_(D_j)(C_i)``, with
      ``h_(D_j)(c) = c.a_j + ||P_j^T c||_1``: the exact support of ``E_k``;
    - ``absolute(k)_i = sum_(j<k) max_(x in D_j) |C_i x| = sum_(j<k) |C_i a_j| + ||P_j^T C_i||_1``:
      an upper bound of ``max_(x in E_k) |C_i x|`` (triangle inequality), exact when ``c0 = 0``
      (then it is the support in ``-C_i`` as well). With the rows of an output map ``M`` it is
      the radius vector ``rad(M E_k)``.

    **Tail bound.** Let ``r_j = ||a_j|| + sum_l ||P_j[:, l]||`` (2-norms), an upper bound of
    ``max_(x in D_j) ||x||``. Take ``K`` with ``q = ||A^K||_2 < 1``. Since
    ``a_(K+i) = A^K a_i`` and ``P_(K+i) = A^K P_i``, ``r_(K+i) <= q r_i``, hence
    ``r_(mK+i) <= q^m r_i`` and

        sum_(j>=K) r_j = sum_(m>=1) sum_(i<K) r_(mK+i) <= q/(1-q) sum_(i<K) r_i.

    Every later term obeys ``|h_(D_j)(c)| <= max_(x in D_j) |c.x| <= ||c|| r_j``, so

        sigma_inf(C_i) <= sigma_K(C_i) + ||C_i|| q/(1-q) sum_(i<K) r_i      (support_bound)

    and the same tail bounds ``absolute`` (``absolute_bound``). For ``k > K``,
    ``sigma_k <= sigma_K + tail``, so ``max(max_(k<=K) sigma_k, sigma_K + tail)`` bounds
    ``sup_k sigma_k`` (``support_sup_bound``; equal to ``support_bound`` when ``c0 = 0``,
    since then ``sigma_k`` increases with ``k``).

    **Rule for K.** The first ``K`` (checked every step) with
    ``q/(1-q) <= REACH_TAIL_RTOL`` (``1e-6``): the tail is then at most a millionth of the head
    of the ``r`` series, per unit row norm. ``q`` is first screened by the Frobenius norm (an
    upper bound of the 2-norm), then computed exactly. If ``REACH_MAX_HORIZON`` steps do not
    reach the rule, ``K`` is that horizon and the (looser, still rigorous) bound is kept as long
    as ``q < 1``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Schur-stable state matrix.
    E : array_like, shape (n, d) or (n,)
        Disturbance input matrix.
    W : Zonotope
        Disturbance set, of dimension ``d``.
    C : array_like, shape (m, n) or (n,)
        Rows whose support is summed.

    Raises
    ------
    NotStableError
        If ``A`` is not Schur stable.
    ConfigError
        On shapes that do not match.
    IterationLimitError
        If ``||A^K||_2 >= 1`` still at ``K = REACH_MAX_HORIZON``.
    """

    def __init__(self, A: Any, E: ArrayLike, W: Zonotope, C: ArrayLike) -> None:
        self._A = _schur_matrix(A)
        n = self._A.shape[0]
        self._E = _disturbance_input(E, W, n)
        C_mat = np.atleast_2d(np.asarray(C, dtype=np.float64))
        if C_mat.ndim != 2 or C_mat.shape[1] != n:
            raise ConfigError(f"the rows C must have {n} columns, got shape {np.shape(C)}")
        if not np.all(np.isfinite(C_mat)):
            raise ConfigError("the rows C have non-finite entries")
        self._C = C_mat
        self._center = matmul(self._E, W.center)
        self._generators = matmul(self._E, W.generators)
        # History of the cumulative sums, extended on demand (index k: sums over j < k).
        m = C_mat.shape[0]
        self._support_history = [np.zeros(m)]
        self._absolute_history = [np.zeros(m)]
        self._next_center = self._center.copy()
        self._next_generators = self._generators.copy()
        self._tail()

    # -------------------------------------------------------------- one increment
    def _increment(
        self, center: NDArray[np.float64], generators: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``h_(D_j)(C_i)`` and ``max_(D_j) |C_i x|`` for ``D_j = {center + generators xi}``."""
        shift = matmul(self._C, center)
        spread = np.add.reduce(np.abs(matmul(self._C, generators)), axis=1)
        return shift + spread, np.abs(shift) + spread

    def _tail(self) -> None:
        """The horizon K, q = ||A^K||_2, the sums at K, and the tail factor (one pass)."""
        A = self._A
        n = A.shape[0]
        m = self._C.shape[0]
        self.tail_horizon = 0
        self.tail_ratio = 0.0
        self._r_head = 0.0
        self._support_K = np.zeros(m)
        self._absolute_K = np.zeros(m)
        self._support_max = np.zeros(m)
        if not (np.any(self._center) or np.any(self._generators)):
            return  # W is {0} or E W = {0}: every D_j = {0}
        center, generators = self._center.copy(), self._generators.copy()
        power = np.eye(n)
        support, absolute = np.zeros(m), np.zeros(m)
        support_max = np.zeros(m)
        r_head = 0.0
        screen = constants.REACH_TAIL_RTOL / (1.0 + constants.REACH_TAIL_RTOL)
        q = np.inf
        K = 0
        for K in range(1, constants.REACH_MAX_HORIZON + 1):
            inc_support, inc_absolute = self._increment(center, generators)
            support = support + inc_support
            absolute = absolute + inc_absolute
            support_max = np.maximum(support_max, support)
            r_head += float(vector_norm(center)
                            + np.add.reduce(row_norms(generators.T)))
            center, generators, power = matmul(A, center), matmul(A, generators), matmul(A, power)
            if vector_norm(power.ravel()) <= screen:  # Frobenius >= 2-norm
                q = _spectral_norm_bound(power)
                if q / (1.0 - q) <= constants.REACH_TAIL_RTOL:
                    break
        else:
            q = _spectral_norm_bound(power)
            if not q < 1.0:
                raise IterationLimitError(
                    f"the disturbance tail needs ||A^K|| < 1, still {q:.6g} at "
                    f"K = {constants.REACH_MAX_HORIZON}"
                )
        self.tail_horizon = K
        self.tail_ratio = q / (1.0 - q)
        self._r_head = r_head
        self._support_K = support
        self._absolute_K = absolute
        self._support_max = support_max

    # -------------------------------------------------------------- public API
    #: Horizon ``K`` of the tail bound (0 when the disturbance is ``{0}``).
    tail_horizon: int
    #: ``q/(1-q)`` with ``q = ||A^K||_2``.
    tail_ratio: float

    @property
    def rows(self) -> NDArray[np.float64]:
        """The rows ``C`` (m, n)."""
        return self._C

    def tail(self) -> NDArray[np.float64]:
        """Per row, the bound ``||C_i|| q/(1-q) sum_(j<K) r_j`` of the terms ``j >= K``."""
        return row_norms(self._C) * (self.tail_ratio * self._r_head)

    def _extend(self, k: int) -> None:
        while len(self._support_history) <= k:
            inc_support, inc_absolute = self._increment(self._next_center,
                                                        self._next_generators)
            self._support_history.append(self._support_history[-1] + inc_support)
            self._absolute_history.append(self._absolute_history[-1] + inc_absolute)
            self._next_center = matmul(self._A, self._next_center)
            self._next_generators = matmul(self._A, self._next_generators)

    def support(self, k: int) -> NDArray[np.float64]:
        """``sigma_k(C_i) = h_(E_k)(C_i)``, shape (m,) (``sigma_0 = 0``).

        Parameters
        ----------
        k : int
            The step, ``>= 0``.
        """
        if int(k) < 0:
            raise ConfigError(f"the step k must be >= 0, got {k!r}")
        self._extend(int(k))
        return self._support_history[int(k)]

    def absolute(self, k: int) -> NDArray[np.float64]:
        """Upper bound of ``max_(x in E_k) |C_i x|`` (exact for a zero-centred ``W``).

        Parameters
        ----------
        k : int
            The step, ``>= 0``.
        """
        if int(k) < 0:
            raise ConfigError(f"the step k must be >= 0, got {k!r}")
        self._extend(int(k))
        return self._absolute_history[int(k)]

    def support_bound(self) -> NDArray[np.float64]:
        """Rigorous upper bound of ``sigma_inf(C_i)``: ``sigma_K + tail``."""
        return self._support_K + self.tail()

    def support_sup_bound(self) -> NDArray[np.float64]:
        """Rigorous upper bound of ``sup_k sigma_k(C_i)`` (the tightening at its largest)."""
        return np.maximum(self._support_max, self.support_bound())

    def absolute_bound(self) -> NDArray[np.float64]:
        """Rigorous upper bound of ``max_(x in E_inf) |C_i x|``: ``absolute(K) + tail``."""
        return self._absolute_K + self.tail()


def _spectral_norm_bound(matrix: NDArray[np.float64]) -> float:
    """``||matrix||_2`` (LAPACK's SVD), rounded up by :func:`refgov.core.reproducible.bound_up`: a
    bound whose bits do not depend on the machine (it decides the tail horizon)."""
    return float(bound_up(np.linalg.norm(matrix, 2)))


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True, kw_only=True)
class RobustMOASResult(MOASResult):
    """A robust admissible set: a :class:`~refgov.core.sets.moas.MOASResult` plus the disturbance.

    Attributes
    ----------
    disturbance_matrix : numpy.ndarray, shape (n, d)
        ``E`` (for a constant-reference set: of the augmented state, zero rows for ``v``).
    disturbance : Zonotope
        ``W``.
    output_rows : numpy.ndarray, shape (m, n)
        The normalised, de-duplicated constraint rows ``H_i`` (unit 2-norm) the set was built
        from.
    output_bounds : numpy.ndarray, shape (m,)
        Their bounds ``h_i``.
    sigma_inf : numpy.ndarray, shape (m,)
        Rigorous upper bound of each row's total tightening ``sigma_inf(H_i)``.
    worst_margin : float
        ``min_i (h_i - sigma_inf_i) / h_i``: the smallest fraction of a row's margin at the
        origin that the disturbance leaves (1 without disturbance).
    tail_horizon : int
        Horizon ``K`` of the tail bound (see :class:`ReachSums`).
    """

    disturbance_matrix: NDArray[np.float64]
    disturbance: Zonotope
    output_rows: NDArray[np.float64]
    output_bounds: NDArray[np.float64]
    sigma_inf: NDArray[np.float64]
    worst_margin: float
    tail_horizon: int


def _check_margins(
    bounds: NDArray[np.float64], tightening: NDArray[np.float64], tol: float, what: str
) -> None:
    """Raise :class:`DisturbanceTooLargeError` unless ``bounds - tightening > tol`` row-wise.

    ``tightening`` is linear in the scale ``s`` of ``W`` (``s >= 0``), so the condition holds
    exactly for ``s < min over rows with tightening > 0 of (bound - tol) / tightening``.
    """
    margin = bounds - tightening
    bad = np.flatnonzero(margin <= tol)
    if bad.size == 0:
        return
    positive = tightening > 0.0
    ratios = (bounds[positive] - tol) / tightening[positive]
    largest = float(np.min(ratios)) if ratios.size else np.inf
    i = int(bad[np.argmin(margin[bad])])
    raise DisturbanceTooLargeError(
        f"the disturbance is too large for {what}: a normalised row with bound "
        f"{bounds[i]:.6g} is tightened by {tightening[i]:.6g} (W scaled by less than "
        f"{largest:.6g} would fit)",
        largest_scale=largest,
    )


def _robust_result(
    base: MOASResult, E: NDArray[np.float64], W: Zonotope, reach: ReachSums,
    rows: NDArray[np.float64], hn: NDArray[np.float64],
) -> RobustMOASResult:
    sigma_inf = reach.support_bound()
    return RobustMOASResult(
        **{f.name: getattr(base, f.name) for f in fields(MOASResult)},
        disturbance_matrix=E,
        disturbance=W,
        output_rows=rows,
        output_bounds=hn,
        sigma_inf=sigma_inf,
        worst_margin=float(np.min((hn - sigma_inf) / hn)) if hn.size else 1.0,
        tail_horizon=reach.tail_horizon,
    )


# ---------------------------------------------------------------------------- robust MOAS
def robust_maximal_admissible_set(
    A: Any,
    H: ArrayLike,
    h: ArrayLike,
    E: ArrayLike,
    W: Zonotope,
    *,
    C: ArrayLike | None = None,
    max_iterations: int = constants.MAX_MOAS_ITERATIONS,
    method: MOASMethod = "fast",
    remove_redundant: bool = True,
    tol: float = constants.REDUNDANCY_TOL,
    progress: ProgressCallback | None = None,
) -> RobustMOASResult:
    """Maximal robust output admissible set of ``x+ = A x + E w``, ``w in W``, ``H x <= h``.

    The set is ``O = {x : H_i A^k x <= h_i - sigma_k(H_i), all i, k >= 0}`` on the normalised
    rows (``sigma_k`` as in :class:`ReachSums`): exactly the states from which every disturbance
    sequence keeps ``H x(k) <= h`` for all ``k`` (the worst case of ``H_i x(k)`` is
    ``H_i A^k x + sigma_k(H_i)``, each step's ``w`` chosen independently). ``W = {0}`` gives
    :func:`~refgov.core.sets.moas.maximal_admissible_set`, with the same arrays.

    **Algorithm and proof.** The loops of :mod:`refgov.core.sets.moas` with the bound of candidate
    ``H_i A^k`` set to ``h_i - sigma_k(H_i)``. Let ``O_t`` be the rows ``k <= t``.

    1. ``x in O_(t+1)`` implies ``A x + E w in O_t`` for every ``w in W``: the tightening
       composes exactly, ``sigma_(k+1)(c) = sigma_k(c) + h_(A^k E W)(c)``, so
       ``H_i A^k (A x + E w) <= h_i - sigma_(k+1) + h_(A^k E W)(H_i) = h_i - sigma_k``.
    2. Row retirement: if row ``(i, t+1)`` is implied by ``O_t``, then row ``(i, t+2)`` is
       implied by ``O_(t+1)``. For ``x in O_(t+1)`` and all ``w``, ``A x + E w in O_t``, so
       ``H_i A^(t+1) (A x + E w) <= h_i - sigma_(t+1)``; maximising over ``w`` gives
       ``H_i A^(t+2) x <= h_i - sigma_(t+1) - h_(A^(t+1) E W)(H_i) = h_i - sigma_(t+2)``. By
       induction every later row of ``i`` is implied, so it is never tested again, exactly as in
       the nominal loop.
    3. Termination: if every row ``(i, t+1)`` is implied by ``O_t`` then ``O_(t+1) = O_t`` and,
       by 2, ``O_inf = O_t``.

    Up to the LP tolerance ``tol``, as in the nominal code. Finite determination needs the
    bounds to stay positive: ``h_i - sup_k sigma_k(H_i) > tol`` for every normalised row, checked
    with the rigorous bound of :meth:`ReachSums.support_sup_bound` (``sigma_inf`` for a
    zero-centred ``W``).

    Parameters
    ----------
    A : array_like, shape (n, n), or control.StateSpace
        Schur-stable discrete-time state matrix.
    H : array_like, shape (m, n) or (m, p)
        Constraint matrix in the state (or, with ``C``, in the output ``y = C x``).
    h : array_like, shape (m,)
        Bounds, all positive.
    E : array_like, shape (n, d) or (n,)
        Disturbance input matrix.
    W : Zonotope
        Disturbance set of dimension ``d`` (a box: :meth:`Zonotope.from_box`). It need not
        contain 0.
    C : array_like, shape (p, n), optional
        Output matrix; the constraints are then ``H C x <= h``.
    max_iterations, method, remove_redundant, tol, progress
        As in :func:`~refgov.core.sets.moas.maximal_admissible_set`.

    Returns
    -------
    RobustMOASResult

    Raises
    ------
    DisturbanceTooLargeError
        If some row's margin ``h_i`` is used up (``largest_scale``: the largest factor of ``W``
        about the origin that would pass).
    NotStableError, OriginNotInteriorError, UnboundedSetError, IterationLimitError, SolverError
        As in :func:`~refgov.core.sets.moas.maximal_admissible_set`.
    ConfigError
        On shapes that do not match or a ``W`` that is not a :class:`Zonotope`.
    """
    start = time.perf_counter()
    A_mat = _schur_matrix(A)
    n = A_mat.shape[0]
    H_x = moas._constraint_matrix(H, C, n)
    E_mat = _disturbance_input(E, W, n)
    found: dict[str, Any] = {}

    def tightening(Hn: NDArray[np.float64], hn: NDArray[np.float64],
                   _index: NDArray[np.intp]) -> StepBounds:
        reach = ReachSums(A_mat, E_mat, W, Hn)
        _check_margins(hn, reach.support_sup_bound(), tol, "the output constraints")
        found.update(reach=reach, rows=Hn, hn=hn)
        return lambda k, rows: hn[rows] - reach.support(k)[rows]

    base = moas._run(A_mat, H_x, h, None, None, max_iterations, method, remove_redundant, tol,
                     progress, start, tightening=tightening)
    return _robust_result(base, E_mat, W, found["reach"], found["rows"], found["hn"])


def robust_constant_reference_admissible_set(
    A: Any,
    B: ArrayLike,
    H_y: ArrayLike,
    h_y: ArrayLike,
    C: ArrayLike,
    D: ArrayLike | None,
    E: ArrayLike,
    W: Zonotope,
    *,
    epsilon: float = 0.05,
    max_iterations: int = constants.MAX_MOAS_ITERATIONS,
    method: MOASMethod = "fast",
    remove_redundant: bool = True,
    tol: float = constants.REDUNDANCY_TOL,
    progress: ProgressCallback | None = None,
) -> RobustMOASResult:
    """Robust admissible set of ``[x; v]`` for ``x+ = A x + B v + E w``, ``v+ = v``.

    Outputs ``y = C x + D v`` under ``H_y y <= h_y`` for every ``w in W`` at every step. The
    output rows are those of :func:`robust_maximal_admissible_set` on the augmented state
    (the disturbance moves ``x`` only, so ``sigma_k`` of a row is that of its ``x`` part under
    ``A``), and the steady-state rows are tightened by the whole disturbance:

        H_y (C (I - A)^-1 B + D) v <= (1 - epsilon) (h_y - sigma_inf(H_y C))

    (``sigma_inf`` by the rigorous bound of :class:`ReachSums`). They act on ``v`` only, which
    the disturbance does not move, so they are invariant and never propagated; with them the
    set is finitely determined (the robust analogue of Gilbert, Kolmanovsky & Tan 1995). The
    proof of :func:`robust_maximal_admissible_set` applies unchanged: its steps 1-3 never use
    that ``A`` is Schur, and the invariant rows are part of every ``O_t``.

    Parameters
    ----------
    A, B, H_y, h_y, C, D, epsilon
        As in :func:`~refgov.core.sets.moas.constant_reference_admissible_set`.
    E : array_like, shape (n, d) or (n,)
        Disturbance input matrix (on ``x``).
    W : Zonotope
        Disturbance set of dimension ``d``.
    max_iterations, method, remove_redundant, tol, progress
        As in :func:`~refgov.core.sets.moas.maximal_admissible_set`.

    Returns
    -------
    RobustMOASResult
        Over ``[x; v]`` (``disturbance_matrix`` is ``[E; 0]``).

    Raises
    ------
    DisturbanceTooLargeError
        If some ``h_y,i - sup_k sigma_k`` is not positive (``largest_scale`` as above).
    ConfigError, NotStableError, OriginNotInteriorError, UnboundedSetError,
    IterationLimitError, SolverError
        As in :func:`~refgov.core.sets.moas.constant_reference_admissible_set`.
    """
    start = time.perf_counter()
    if not 0.0 < float(epsilon) < 1.0:
        raise ConfigError(f"epsilon must be in (0, 1), got {epsilon!r}")
    A_aug, H_aug, h_y_vec, H_ss = moas._constant_reference_rows(A, B, H_y, h_y, C, D)
    q = H_ss.shape[1]
    n = A_aug.shape[0] - q
    A_mat = A_aug[:n, :n]
    E_mat = _disturbance_input(E, W, n)
    if h_y_vec.size != H_aug.shape[0]:
        raise ConfigError(f"h_y must have {H_aug.shape[0]} entries, got {h_y_vec.size}")
    # Tightening of the raw output rows (their x part): the steady-state bound.
    reach_y = ReachSums(A_mat, E_mat, W, H_aug[:, :n])
    _check_margins(h_y_vec, reach_y.support_sup_bound(), 0.0, "the output constraints")
    S = np.hstack([np.zeros((H_ss.shape[0], n)), H_ss])
    s = (1.0 - float(epsilon)) * (h_y_vec - reach_y.support_bound())
    found: dict[str, Any] = {}

    def tightening(Hn: NDArray[np.float64], hn: NDArray[np.float64],
                   _index: NDArray[np.intp]) -> StepBounds:
        reach = ReachSums(A_mat, E_mat, W, Hn[:, :n])
        _check_margins(hn, reach.support_sup_bound(), tol, "the output constraints")
        found.update(reach=reach, rows=Hn, hn=hn)
        return lambda k, rows: hn[rows] - reach.support(k)[rows]

    base = moas._run(A_aug, H_aug, h_y_vec, S, s, max_iterations, method, remove_redundant,
                     tol, progress, start, tightening=tightening)
    E_aug = np.vstack([E_mat, np.zeros((q, E_mat.shape[1]))])
    return _robust_result(base, E_aug, W, found["reach"], found["rows"], found["hn"])


# ---------------------------------------------------------------------------- sampled data
def _reachable(A: NDArray[np.float64], start: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Coordinates reachable from ``start`` in the graph ``j -> i`` of the nonzeros ``A_ij``.

    Outside them ``e^(A t) b`` is exactly 0 for every ``t`` and every ``b`` supported on
    ``start`` (the exact matrix has this sparsity pattern, and the reachable set is invariant).
    """
    reach = start.copy()
    pattern = A != 0.0
    while True:
        grown = reach | np.any(pattern[:, reach], axis=1)
        if np.array_equal(grown, reach):
            return reach
        reach = grown


def _piece_weights(tau: float, N: int, sawtooth: float | None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per piece (in :func:`sampled_disturbance`'s order: piece ``j`` is ``s`` in ``[tau - (j +
    1) h, tau - j h]``) the mean and the sup of the bound's profile ``phi`` (1 and 1 without a
    sawtooth); rounded up, so the weights never undercut the exact ones."""
    if sawtooth is None:
        return np.ones(N), np.ones(N)
    P = float(sawtooth)
    h = tau / N

    def integral(x: float) -> float:  # int_0^x frac(s / P) ds
        k, r = divmod(x, P)
        return P * k / 2.0 + r * r / (2.0 * P)

    mean, peak = np.empty(N), np.empty(N)
    for j in range(N):
        a, b = tau - (j + 1) * h, tau - j * h
        mean[j] = (integral(b) - integral(a)) / h
        # A piece that holds (or ends at) a restart has phi -> 1 just before it.
        peak[j] = 1.0 if math.floor(b / P) > math.floor(a / P) else (b % P) / P
    grow = 1.0 + 1e-9  # the float rounding of the integrals above, with a wide margin
    return np.minimum(mean * grow + 1e-12, 1.0), peak


def _input_matrix(E_c: ArrayLike, n: int) -> NDArray[np.float64]:
    """A disturbance input matrix with ``n`` rows (a vector is one column); ConfigError if not."""
    E = np.array(E_c, dtype=np.float64)
    if E.ndim == 1:
        E = E.reshape(-1, 1)
    if E.ndim != 2 or E.shape[0] != n:
        raise ConfigError(f"E_c must have {n} rows, got shape {np.shape(E_c)}")
    return E


def _sampled_parts(A_c: ArrayLike, E_c: ArrayLike, dbar: ArrayLike, tau: float, pieces: int | None,
                   sawtooth: float | None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`sampled_disturbance`'s main generators (n, N m) and remainder box half-widths (n,)."""
    A = np.array(A_c, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ConfigError(f"A_c must be a non-empty square matrix, got shape {A.shape}")
    n = A.shape[0]
    E = _input_matrix(E_c, n)
    m = E.shape[1]
    bound = np.broadcast_to(np.asarray(dbar, dtype=np.float64), (m,)).copy() if np.ndim(
        dbar) == 0 else np.asarray(dbar, dtype=np.float64).ravel()
    if bound.shape != (m,):
        raise ConfigError(f"dbar must have {m} entries (one per column of E_c), got "
                          f"{np.size(dbar)}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(E)) and np.all(np.isfinite(bound))):
        raise ConfigError("A_c, E_c and dbar must be finite")
    if np.any(bound < 0.0):
        raise ConfigError("dbar must be >= 0 (a bound of |d_l|)")
    if not (np.isfinite(tau) and float(tau) > 0.0):
        raise ConfigError(f"the sample period tau must be positive and finite, got {tau!r}")
    tau = float(tau)
    if pieces is not None and (int(pieces) != pieces or int(pieces) < 1):
        raise ConfigError(f"pieces must be an integer >= 1, got {pieces!r}")
    if sawtooth is not None and not (np.isfinite(sawtooth) and float(sawtooth) > 0.0):
        raise ConfigError(f"the sawtooth period must be positive and finite, got {sawtooth!r}")
    active = np.flatnonzero((bound > 0.0) & np.any(E != 0.0, axis=0))
    if active.size == 0:
        return np.zeros((n, 0)), np.zeros(n)
    E, bound = E[:, active], bound[active]
    reach = [_reachable(A, E[:, l] != 0.0) for l in range(E.shape[1])]
    mask = np.array(reach).T  # (n, m): coordinate i reachable from channel l
    A2 = matmul(A, A)
    growth_norms = [_spectral_norm_bound(A[np.ix_(R, R)]) for R in reach]
    second_rows = np.array([row_norms(A2[:, R]) for R in reach]).T  # (n, m)

    def pieces_of(N: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Main generators (n, N m) and the remainder box half-widths (n,) for N pieces."""
        h = tau / N
        step = expm(A * h)
        X = np.where(mask, matmul(expm(A * (h / 2.0)), E), 0.0)  # x_j at u = h/2
        gens = np.empty((N, n, E.shape[1]))
        box = np.zeros(n)
        local = bound_up(np.exp(np.array(growth_norms) * (h / 2.0)))  # e^(||A_RR|| h/2) per channel
        mean, peak = _piece_weights(tau, N, sawtooth)
        for j in range(N):
            gens[j] = X * mean[j]
            L = np.abs(matmul(A, X)) + (h / 2.0) * second_rows * local * row_norms(X.T)
            box += matmul(np.where(mask, L, 0.0), bound) * (h * h / 4.0 * peak[j])
            X = np.where(mask, matmul(step, X), 0.0)
        gens *= (h * bound)[None, None, :]
        return gens.transpose(1, 0, 2).reshape(n, N * E.shape[1]), box

    if pieces is not None:
        N = int(pieces)
        G, box = pieces_of(N)
    else:
        N = 8
        while True:
            G, box = pieces_of(N)
            half = np.add.reduce(np.abs(G), axis=1)
            counted = half > 0.0
            ratio = float(np.max(box[counted] / half[counted])) if np.any(counted) else 0.0
            if ratio <= constants.SAMPLED_REMAINDER_RTOL or N >= constants.SAMPLED_MAX_PIECES:
                break
            grown = int(np.ceil(1.05 * N * ratio / constants.SAMPLED_REMAINDER_RTOL))
            N = min(constants.SAMPLED_MAX_PIECES, max(grown, N + 1))
    return G, box


def sampled_disturbance(
    A_c: ArrayLike,
    E_c: ArrayLike,
    dbar: ArrayLike,
    tau: float,
    *,
    pieces: int | None = None,
    sawtooth: float | None = None,
) -> Zonotope:
    """Rigorous outer zonotope of what a bounded disturbance does over one sample period.

    The set is ``X = { int_0^tau e^(A_c (tau - s)) E_c d(s) ds : |d_l(s)| <= dbar_l }`` over
    all measurable ``d`` (the state reached from 0 at ``t = tau`` under ``x' = A_c x + E_c d``).

    **Construction.** Split ``[0, tau]`` into ``N`` pieces of length ``h = tau/N`` with midpoints
    ``s_j``, and write ``u = tau - s``, ``u_j = tau - s_j``. For one channel ``l`` and piece
    ``j``,

        int_piece e^(A u) E_l d_l ds = h e^(A u_j) E_l dbar_l theta
                                       + int_piece (e^(A u) - e^(A u_j)) E_l d_l(s) ds

    with ``theta = (mean of d_l over the piece)/dbar_l`` in ``[-1, 1]``: the first term is a
    generator ``h dbar_l x_j``, ``x_j = e^(A u_j) E_l``, of the main zonotope. For the remainder,
    let ``R_l`` be the coordinates reachable from ``E_l`` through the nonzeros of ``A``:
    ``e^(A t) E_l`` is supported on ``R_l`` and equals ``e^(A_RR t) E_l`` (``A_RR``: the block
    of ``A`` on ``R_l``), so ``||e^(A t) x_j|| <= e^(||A_RR|| |t|) ||x_j||`` for any sign of
    ``t``. For ``u, v`` in the piece (``|u - u_j|, |v - u_j| <= h/2``)::

        e^(A u) E_l - x_j  = int_(u_j)^u A e^(A v) E_l dv,
        A e^(A v) E_l      = A x_j + int_(u_j)^v A^2 e^(A (w - u_j)) x_j dw,

    hence, coordinate ``i`` (2-norms)::

        |e_i^T A e^(A v) E_l| <= L_ijl
                              = |(A x_j)_i| + (h/2) ||A^2[i, R_l]|| e^(||A_RR|| h/2) ||x_j||,
        |e_i^T (e^(A u) - e^(A u_j)) E_l| <= |u - u_j| L_ijl,

    and with ``|d_l| <= dbar_l`` and ``int_piece |s - s_j| ds = h^2/4`` the piece's remainder
    is at most ``dbar_l L_ijl h^2/4`` in coordinate ``i``. The zonotope is the main one plus the
    box of half-widths ``sum_(j,l) dbar_l L_ijl h^2/4``, which contains ``X``: each piece's
    exact contribution is a main generator times ``theta`` in ``[-1, 1]`` plus a point of the
    box's share. (The cruder global form ``L_il = ||A|| e^(||A|| tau) ||E_l||`` gives the box
    ``dbar_l L_il tau h/4``; the local one does not grow with ``e^(||A|| tau)`` and sees that a
    coordinate reached only through others, such as an angle driven by its rate, moves little.)
    Coordinates outside every ``R_l`` are exactly 0 and their entries are set to 0.

    **A sawtooth bound** (``sawtooth = P``): ``|d_l(s)| <= dbar_l phi(s)`` with ``phi(s) =
    frac(s / P)``, a disturbance that restarts from 0 every ``P`` s (the error of an inner loop
    sampled every ``P`` s, exact at its samples, which grows at most linearly in between). Then
    ``|theta| <= mean of phi over the piece`` (computed exactly from ``phi``'s integral) and the
    remainder uses ``sup phi`` over the piece (1 if it holds a restart): the same argument,
    with the piece's own bounds.

    **Pieces.** Unless ``pieces`` is given, ``N`` starts at 8 and grows (the box shrinks about
    like ``1/N``) until every coordinate's box half-width is at most ``SAMPLED_REMAINDER_RTOL``
    (1 %) of the main term's half-width there (coordinates whose main term is 0 are not
    counted), or ``N`` reaches ``SAMPLED_MAX_PIECES``. Then the box is a 1 % correction and the
    midpoint generators, a midpoint rule of the true support integral, are within about
    ``(h ||A||)^2`` of it.

    Parameters
    ----------
    A_c : array_like, shape (n, n)
        Continuous-time state matrix, 1/s.
    E_c : array_like, shape (n, m) or (n,)
        Disturbance input matrix (state units per second per disturbance unit).
    dbar : float or array_like, shape (m,)
        Bound of each disturbance channel, ``>= 0``.
    tau : float
        Sample period, s (``> 0``).
    pieces : int, optional
        Number of pieces ``N >= 1`` (default: the rule above).
    sawtooth : float, optional
        The period ``P`` of a sawtooth bound (above), s; default: the constant bound ``dbar``.

    Returns
    -------
    Zonotope
        Centre 0, ``N m`` main generators (channels with ``dbar_l = 0`` dropped) and one
        generator per coordinate of the remainder box (zero ones dropped), in state units.

    Raises
    ------
    ConfigError
        On shapes that do not match, non-finite entries, a negative ``dbar``, ``tau <= 0`` or
        ``pieces < 1``.
    """
    G, box = _sampled_parts(A_c, E_c, dbar, tau, pieces, sawtooth)
    keep = box > 0.0
    box_generators = np.diag(box)[:, keep]
    return Zonotope(np.zeros(G.shape[0]), np.hstack([G, box_generators]))

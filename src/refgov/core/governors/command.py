"""A command governor: the admissible reference closest to the nominal one, not a point on a segment.

The paper's governor (:class:`~refgov.core.governors.polynomial.PolynomialReferenceGovernor`) moves
the reference along one segment, ``v = v_base + kappa (v_nom - v_base)``. A command governor
picks the best admissible reference anywhere::

    v(k) = argmin ||v - v_nom(k)||  over  {v : lift(z(x(k), v)) in O}.

**The rows in v.** With a basis of degree <= 2 and the plant part ``x`` fixed, each row is a
quadratic in the ``r`` reference coordinates. Writing ``v = v_nom + d``::

    g_i(d) = H_i lift(z(x, v_nom + d)) - h_i = a_i + b_i . d + d^T C_i d,

``a_i`` the row at ``v_nom``, ``b_i`` linear in ``[z(x, v_nom), 1]``, ``C_i`` a constant
symmetric ``r x r`` matrix (the rows' weights on the monomials ``v_j v_l``). So the admissible
references form an intersection of (generally non-convex) quadric regions of the ``r``-plane, and
the problem is a small non-convex quadratically constrained projection.

**The method (global, to a stated tolerance).** Each step:

1. The paper's governor's answer ``v_rg`` (admissible whenever ``beta v(k-1)`` is, so the search
   always has a feasible start and the answer is never farther from ``v_nom``). If it is
   ``v_nom`` itself, or inadmissible (model mismatch), it is returned as it is. Every row is then
   held at ``max(g_i(v_rg), 0)``, as the paper's governor holds it at ``v_base``: never past the
   set, never worse than now where round-off left it just outside.
2. Only the disk ``D = {||d|| <= rho}``, ``rho = ||v_rg - v_nom||``, can hold a better answer. A
   row with ``a_i + ||b_i|| rho + max(lambda_max(C_i), 0) rho^2 <= 0`` is non-positive on all of
   ``D`` (Cauchy-Schwarz on the linear term; ``d^T C d <= lambda_max(C) ||d||^2``) and is dropped:
   every point of ``D`` meeting the remaining rows meets them all.
3. A lower bound by Lagrangian duality. For multipliers ``mu >= 0`` on any rows with
   ``M = I + sum mu_i C_i`` positive definite, every admissible ``d`` has ``||d||^2 >=
   ||d||^2 + sum mu_i g_i(d) >= theta(mu) = min_d (...)``, in closed form (weak duality; see
   :func:`squared_distance_bound`). The compiled search maximises the concave ``theta`` by
   projected Newton steps on a small working set of rows that grows by the row most violated
   at the minimiser ``d(mu)``; when the rows near the answer are locally convex (lines, or
   curves bending the right way) the bound is tight and ``d(mu)`` is the answer (run on rows
   tightened by a round-off margin so that it meets the true ones; else moved back along the
   segment from ``v_rg``). The NumPy path uses the bound of the single most binding row.
4. Branch and bound on boxes of the ``d``-space, from the square ``[-rho, rho]^r``, whenever the
   incumbent is more than ``tol`` above the dual bound. For a box with centre ``c`` and
   half-widths ``w``, ``g_i(c + e) = g_i(c) + (b_i + 2 C_i c) . e + e^T C_i e`` with
   ``|e_j| <= w_j``; so ``g_i >= g_i(c) - |b_i + 2 C_i c| . w + sum_j min(C_i,jj, 0) w_j^2 -
   sum_{j != l} |C_i,jl| w_j w_l`` on the box (and the same with signs flipped above). A box on
   which some row's lower bound is positive holds no admissible reference and is discarded; a
   row whose upper bound is non-positive on every remaining box is dropped for their
   descendants. The closest point of each box to ``d = 0`` is a lower bound of the distance on
   the box and, when it meets every remaining row, a candidate (the best one is the incumbent,
   and the dual bound is recomputed there). Boxes whose lower bound is at least
   ``best - tol`` are pruned; the others are halved along their widest side.
5. The certified lower bound is the larger of the dual bound and the smallest lower bound of the
   boxes not ruled out (``best - tol`` once none is left); the search stops when the incumbent is
   within ``tol`` of it. So the answer is within ``tol`` of the closest admissible reference (up
   to the floating-point round-off of the row coefficients, ~1e-15 relative). The answer must
   then pass the very membership test of the paper's governor on the lifted point
   (``H Z - h <= constants.MEMBERSHIP_TOL``); if round-off made it fail, ``v_rg`` is returned. So
   every answer is admissible.

If the search needs more than ``max_boxes`` boxes at once, the boxes with the smallest lower
bounds are kept and the smallest bound of those dropped enters the certified bound: the answer is
still admissible and no farther than ``v_rg``, and its measured gap (``last_gap``) may then exceed
``tol`` (counted in ``uncertified_steps``).

**Recursive feasibility** is that of the paper's governor: if ``(x(k-1), v(k-1))`` is admissible
and the model is exact, ``(x(k), beta v(k-1))`` is admissible by invariance of ``O``, so step 1
finds an admissible start at every sample.

This module is long because the command governor and its NumPy branch and bound share one row
layout and one certified distance bound: the search here is the reference the compiled search in
``_command_kernels.py`` is checked against, and a split would put the bound's argument and its code
in different files.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from refgov.base import constants
from refgov.base.errors import ConfigError
from refgov.core.governors._quadratic import padded_gather
from refgov.core.governors.polynomial import GovernorStep, PolynomialReferenceGovernor
from refgov.core.monomials import MonomialBasis
from refgov.base.options import Backend, KappaMethod

if TYPE_CHECKING:
    from refgov.core.sets.admissible import AdmissibleSet

__all__ = ["CommandGovernor", "MAX_BOXES", "MAX_REFERENCES"]

#: Most boxes the branch and bound keeps at once (beyond it the gap is no longer certified).
MAX_BOXES: int = 4096

#: Most reference coordinates (the box count of the search grows like 2^r).
MAX_REFERENCES: int = 3

#: Most halvings of the search (far more than ``r log2(rho / tol)`` for any sensible rho, tol).
_MAX_LEVELS: int = 400

#: Round-off allowed when the gap is compared with tol (``best - (best - tol)`` is tol only to
#: a few ulps of ``best``).
_ROUNDING: float = 8.0 * float(np.finfo(float).eps)

#: Largest boxes x rows evaluated in one array operation (memory bound of the search).
_CHUNK_ENTRIES: int = 1 << 18


def _as_vector(value: Any, size: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ConfigError(f"{name} must be {size} finite numbers, got {np.shape(value)}")
    return array


class CommandGovernor:
    """The reference closest to the nominal one over an admissible set of a degree <= 2 lift.

    Parameters
    ----------
    H, h, basis, reference_index, decay
        As for :class:`~refgov.core.governors.polynomial.PolynomialReferenceGovernor` (rows
        normalised to unit norm).
    tol : float, default ``constants.COMMAND_GOVERNOR_TOL``
        Distance tolerance: the answer is within ``tol`` of the closest admissible reference
        (in the reference's units).
    kappa_method, backend
        Of the paper's governor that gives the start of every step.
    max_boxes : int, default :data:`MAX_BOXES`
        Memory bound of the search (module docstring).

    Raises
    ------
    ConfigError
        If the basis has degree > 2 (the rows are then not quadratic in ``v``), there are more
        than :data:`MAX_REFERENCES` reference coordinates, or ``tol`` is not positive.

    Attributes
    ----------
    last_gap : float
        After a step that searched: ``||v - v_nom||`` minus a certified lower bound of the
        distance of any admissible reference (``<= tol`` unless the search was truncated);
        0 when the paper's governor's answer was returned unsearched.
    worst_gap : float
        The largest ``last_gap`` so far.
    searched_steps, uncertified_steps, certification_failures : int
        Steps that ran the search; of those, the ones truncated at ``max_boxes``; and the ones
        whose answer failed the final membership test (``v_rg`` returned instead).
    """

    def __init__(
        self,
        H: Any,
        h: Any,
        basis: MonomialBasis,
        reference_index: Sequence[int],
        decay: float | Sequence[float] | np.ndarray,
        *,
        tol: float = constants.COMMAND_GOVERNOR_TOL,
        kappa_method: str | KappaMethod = "exact",
        backend: str | Backend = "auto",
        max_boxes: int = MAX_BOXES,
    ) -> None:
        _check_basis(basis)
        governor = PolynomialReferenceGovernor(
            H, h, basis, reference_index, decay, kappa_method=kappa_method, backend=backend
        )
        self._setup(governor, tol, max_boxes)

    @classmethod
    def from_set(
        cls,
        admissible_set: AdmissibleSet,
        *,
        decay: float | Sequence[float] | None = None,
        tol: float = constants.COMMAND_GOVERNOR_TOL,
        kappa_method: str | KappaMethod = "exact",
        backend: str | Backend = "auto",
        max_boxes: int = MAX_BOXES,
    ) -> CommandGovernor:
        """The command governor of an :class:`~refgov.core.sets.admissible.AdmissibleSet`.

        Parameters
        ----------
        admissible_set : AdmissibleSet
            The set to govern in, with reference coordinates and a basis of degree <= 2.
        decay : float or sequence of float, optional
            The fallback the caller intends; refused unless it is the set's own (as for
            :meth:`PolynomialReferenceGovernor.from_set`).
        tol : float, default ``constants.COMMAND_GOVERNOR_TOL``
            Distance to ``v_nom`` (in the units of the reference) within which the search's
            answer is accepted as the closest admissible reference.
        kappa_method : {"exact", "bisection"}, default "exact"
            The paper's governor's method, whose answer starts the search.
        backend : {"auto", "numpy", "numba"}, default "auto"
            The kernels of the paper's governor and of the branch and bound.
        max_boxes : int, default ``MAX_BOXES``
            Cap on the boxes the branch and bound visits per step; past it the step is uncertified.

        Raises
        ------
        ConfigError
            As :meth:`PolynomialReferenceGovernor.from_set`, and for a set it cannot use (a
            basis of degree > 2).
        """
        basis = getattr(admissible_set, "basis", None)
        if isinstance(basis, MonomialBasis):
            _check_basis(basis, getattr(admissible_set, "name", ""))
        governor = PolynomialReferenceGovernor.from_set(
            admissible_set, decay=decay, kappa_method=kappa_method, backend=backend
        )
        instance = cls.__new__(cls)
        instance._setup(governor, tol, max_boxes)
        return instance

    def _setup(self, governor: PolynomialReferenceGovernor, tol: float, max_boxes: int) -> None:
        if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0.0):
            raise ConfigError(f"tol must be a positive number, got {tol!r}")
        if isinstance(max_boxes, bool) or not isinstance(max_boxes, (int, np.integer)) or max_boxes < 2:
            raise ConfigError(f"max_boxes must be an integer >= 2, got {max_boxes!r}")
        self.governor = governor
        self.backend = governor.backend
        if self.backend == "numba":
            from refgov.core.governors import _command_kernels

            self._search = _command_kernels.branch_and_bound
        else:
            self._search = branch_and_bound_numpy
        self.tol = float(tol)
        self.max_boxes = int(max_boxes)
        self.kappa_method = governor.kappa_method
        self.decay = governor.decay
        self.reference_index = governor.reference_index
        self.state_index = governor.state_index
        r = self.reference_index.size
        if r > MAX_REFERENCES:
            raise ConfigError(
                f"the command governor searches at most {MAX_REFERENCES} reference coordinates, got {r}"
            )
        basis = governor.basis
        n = basis.n_vars
        H, h = governor.H, governor.h
        left, right = padded_gather(np.asarray(basis._gather), n)
        self._left, self._right = left, right
        size = basis.size
        # b_i = sum_j (H M_j)[i] . [z0, 1]: the linear coefficient of d_j (module docstring).
        maps = np.zeros((r, size, n + 1))
        columns = np.arange(size)
        for j, ref in enumerate(self.reference_index):
            np.add.at(maps[j], (columns, right), (left == ref).astype(float))
            np.add.at(maps[j], (columns, left), (right == ref).astype(float))
        self._linear_maps = np.einsum("mk,jke->jme", H, maps)  # (r, m, n + 1)
        # C_i: weights of the monomials v_j v_l, symmetrised.
        quadratic = np.zeros((H.shape[0], r, r))
        for j, ref_j in enumerate(self.reference_index):
            for l, ref_l in enumerate(self.reference_index):
                mask = (left == ref_j) & (right == ref_l)
                if mask.any():
                    quadratic[:, j, l] += H[:, mask].sum(axis=1)
        self._C = 0.5 * (quadratic + quadratic.transpose(0, 2, 1))
        self._lambda_max = np.linalg.eigvalsh(self._C)[:, -1] if r else np.zeros(H.shape[0])
        self._H, self._h = H, h
        self.last_gap = 0.0
        self.worst_gap = 0.0
        self.searched_steps = 0
        self.uncertified_steps = 0
        self.certification_failures = 0

    @property
    def H(self) -> np.ndarray:
        """The set's unit-norm rows (those of the paper's governor underneath)."""
        return self._H

    @property
    def h(self) -> np.ndarray:
        """The set's bounds."""
        return self._h

    # -- the quadratics ------------------------------------------------------------------------

    def coefficients(self, x: Any, v_centre: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(a, b, C)`` of every row as a quadratic in ``d = v - v_centre`` at plant state ``x``.

        ``H_i lift(z(x, v_centre + d)) - h_i = a_i + b_i . d + d^T C_i d``.

        Parameters
        ----------
        x : array_like, shape (n - r,)
            Plant part of the augmented state.
        v_centre : array_like, shape (r,)
            The reference about which the rows are expanded (``d = 0`` there).

        Returns
        -------
        a : ndarray, shape (m,)
        b : ndarray, shape (m, r)
        C : ndarray, shape (m, r, r)
            Independent of ``x`` and ``v_centre`` (read-only).
        """
        x_array = _as_vector(x, self.state_index.size, "x")
        centre = _as_vector(v_centre, self.reference_index.size, "v_centre")
        a, b = self._coefficients(x_array, centre)
        return a, b, self._C

    def _coefficients(self, x: np.ndarray, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        extended = np.empty(self.governor._n + 1)
        extended[self.state_index] = x
        extended[self.reference_index] = centre
        extended[-1] = 1.0
        lifted = extended[self._left] * extended[self._right]
        a = self._H @ lifted - self._h
        b = (self._linear_maps @ extended).T
        return a, np.ascontiguousarray(b)

    def is_admissible(self, z: Any) -> bool | np.ndarray:
        """The paper's governor's membership test (:meth:`PolynomialReferenceGovernor.is_admissible`).

        Parameters
        ----------
        z : array_like, shape (n,) or (..., n)
            Augmented state(s) ``[x, v]`` in the basis's coordinate order.
        """
        return self.governor.is_admissible(z)

    def compose(self, x: Any, v: Any) -> np.ndarray:
        """The augmented state ``z`` from ``x`` and ``v``.

        Parameters
        ----------
        x : array_like, shape (n - r,)
            Plant state.
        v : array_like, shape (r,)
            Reference.
        """
        return self.governor.compose(x, v)

    # -- the search -----------------------------------------------------------------------------

    def closest(self, x: np.ndarray, v_nom: np.ndarray, v_start: np.ndarray) -> np.ndarray:
        """The admissible reference closest to ``v_nom`` (within ``tol``), from an admissible
        ``v_start``; ``v_start`` itself when nothing closer is found (module docstring).

        Parameters
        ----------
        x : numpy.ndarray, shape (n - r,)
            Plant state (float64, checked by the caller).
        v_nom : numpy.ndarray, shape (r,)
            Nominal reference the answer should be close to.
        v_start : numpy.ndarray, shape (r,)
            An admissible reference at ``x`` (the paper's governor's answer); the search never
            returns one farther from ``v_nom``.
        """
        start_offset = v_start - v_nom
        rho = float(np.sqrt(start_offset @ start_offset))
        self.last_gap = 0.0
        if rho <= self.tol:
            return v_start
        self.searched_steps += 1
        a, b = self._coefficients(x, v_nom)
        # Each row is held at max(its value at the start, 0), as the paper's governor holds it:
        # never past the set, and never worse than now where round-off left it just outside.
        at_start = a + b @ start_offset + np.einsum("j,mjl,l->m", start_offset, self._C, start_offset)
        a = a - np.maximum(at_start, 0.0)
        reach = a + np.sqrt(np.einsum("mj,mj->m", b, b)) * rho + np.maximum(self._lambda_max, 0.0) * rho**2
        rows = np.flatnonzero(reach > 0.0)
        best_offset, gap, certified = self._search(
            np.ascontiguousarray(a[rows]), np.ascontiguousarray(b[rows]),
            np.ascontiguousarray(self._C[rows]), start_offset, rho, self.tol, self.max_boxes,
            _MAX_LEVELS,
        )
        self.last_gap = gap
        self.worst_gap = max(self.worst_gap, gap)
        if not certified:
            self.uncertified_steps += 1
        if np.array_equal(best_offset, start_offset):
            return v_start
        v = v_nom + best_offset if best_offset.any() else v_nom.copy()
        if self.governor._violation(self.governor.compose(x, v)) > 0.0:
            self.certification_failures += 1
            self.last_gap = rho
            return v_start
        return v

    # -- the governor's interface ---------------------------------------------------------------

    def step_trusted(
        self, x: np.ndarray, v_prev: np.ndarray, v_nom: np.ndarray
    ) -> tuple[np.ndarray, float, bool]:
        """:meth:`step` without input checks (float64 vectors of the right shapes).

        Parameters
        ----------
        x : numpy.ndarray, shape (n - r,)
            Plant state now.
        v_prev : numpy.ndarray, shape (r,)
            Reference applied at the previous sample.
        v_nom : numpy.ndarray, shape (r,)
            Nominal reference now (non-finite entries: missing, the fallback).

        Returns
        -------
        v : numpy.ndarray
        kappa : float
            1 when ``v`` is the paper's governor's unchanged ``v_nom``; otherwise
            ``1 - ||v - v_nom|| / ||beta v_prev - v_nom||`` in ``[0, 1]``: the share of the
            distance from the fallback to the nominal reference that was covered (the paper's
            kappa when ``v`` lies on its segment).
        admissible : bool
            As for the paper's governor: False when even ``beta v_prev`` was outside the set;
            ``v`` is then the fallback, unsearched.
        """
        v_rg, kappa, admissible = self.governor.step_trusted(x, v_prev, v_nom)
        if not admissible or kappa == 1.0:
            self.last_gap = 0.0
            return v_rg, kappa, admissible
        v = self.closest(x, v_nom, v_rg)
        if v is v_rg:
            return v_rg, kappa, True
        offset = v - v_nom
        distance = float(np.sqrt(offset @ offset))
        if distance == 0.0:
            return v, 1.0, True
        base_offset = self.decay * v_prev - v_nom
        reach = float(np.sqrt(base_offset @ base_offset))
        return v, min(1.0, max(0.0, 1.0 - distance / reach)) if reach > 0.0 else 0.0, True

    def step(self, x: Any, v_prev: Any, v_nom: Any) -> GovernorStep:
        """One update: the admissible reference closest to ``v_nom`` (within ``tol``).

        Parameters
        ----------
        x : array_like, shape (n - r,)
        v_prev : array_like, shape (r,)
        v_nom : array_like, shape (r,)

        Returns
        -------
        GovernorStep
            Never farther from ``v_nom`` than the paper's governor's answer from the same
            ``v_prev``, and admissible whenever that one is.
        """
        r = self.reference_index.size
        v, kappa, admissible = self.step_trusted(
            _as_vector(x, self.state_index.size, "x"),
            _as_vector(v_prev, r, "v_prev"),
            _as_vector(v_nom, r, "v_nom"),
        )
        return GovernorStep(v=v, kappa=kappa, admissible=admissible)

    def initialise(self, x: Any, v_nom: Any, v_guess: Any | None = None) -> np.ndarray:
        """The start-up step: the paper's (:meth:`PolynomialReferenceGovernor.initialise`), then
        the search from its answer (so never farther from ``v_nom``).

        Parameters
        ----------
        x : array_like, shape (n - r,)
            Plant state at start-up.
        v_nom : array_like, shape (r,)
            Nominal reference at start-up.
        v_guess : array_like, shape (r,), optional
            An extra starting point for the paper's start-up search.

        Raises
        ------
        refgov.base.errors.InfeasibleStartError
            If no admissible reference was found for ``x``.
        """
        start = self.governor.initialise(x, v_nom, v_guess)
        x_array = _as_vector(x, self.state_index.size, "x")
        target = _as_vector(v_nom, self.reference_index.size, "v_nom")
        v = self.closest(x_array, target, start)
        return np.array(v, dtype=float)

    def reset_cache(self) -> None:
        """Forget the paper's governor's slack cache (a pure speed-up)."""
        self.governor.reset_cache()


def squared_distance_bound(a: float, b: np.ndarray, C: np.ndarray) -> float:
    """A lower bound of ``min {||d||^2 : a + b d + d^T C d <= 0}``: one row's Lagrangian dual.

    For ``mu >= 0`` with ``M = I + mu C`` positive definite, every ``d`` meeting the row has
    ``||d||^2 >= ||d||^2 + mu g(d) >= min_d' (||d'||^2 + mu g(d')) = theta(mu)`` (weak duality),
    and in the eigenbasis of ``C`` (eigenvalues ``l_k``, ``beta = Q^T b``)::

        theta(mu) = mu a - 1/4 sum_k mu^2 beta_k^2 / (1 + mu l_k),

    concave on ``1 + mu l_k > 0``, with ``theta' = g(d(mu))`` and ``theta'' = -1/2 sum_k
    beta_k^2 / (1 + mu l_k)^3``. Any ``mu`` of that interval gives a valid bound; a safeguarded
    Newton iteration on ``theta' = 0`` finds the best (the S-lemma makes it the exact distance of
    the row when it has an interior). ``theta(0) = 0``, so the bound is 0 when ``a <= 0``.
    Written with loops and ``np.linalg.eigh`` only, so that numba compiles it as it is.
    """
    if a <= 0.0:
        return 0.0
    eigenvalues, vectors = np.linalg.eigh(C)
    r = b.shape[0]
    beta2 = np.zeros(r)
    for k in range(r):
        total = 0.0
        for j in range(r):
            total += vectors[j, k] * b[j]
        beta2[k] = total * total
    mu_max = np.inf
    for k in range(r):
        if eigenvalues[k] < 0.0:
            mu_max = min(mu_max, -1.0 / eigenvalues[k])

    def slope(mu: float) -> float:
        total = a
        for k in range(r):
            q = 1.0 + mu * eigenvalues[k]
            total -= 0.25 * beta2[k] * mu * (2.0 + mu * eigenvalues[k]) / (q * q)
        return total

    def value(mu: float) -> float:
        total = mu * a
        for k in range(r):
            total -= 0.25 * mu * mu * beta2[k] / (1.0 + mu * eigenvalues[k])
        return total

    low = 0.0
    if mu_max < np.inf:
        high = mu_max * (1.0 - 1e-12)
    else:
        high = 1.0
        for _ in range(200):
            if slope(high) < 0.0:
                break
            low, high = high, 2.0 * high
    if slope(high) >= 0.0:
        return max(value(high), 0.0)
    mu = 0.5 * (low + high)
    for _ in range(100):
        first = slope(mu)
        if first > 0.0:
            low = mu
        else:
            high = mu
        if high - low <= 1e-15 * high:
            break
        second = 0.0
        for k in range(r):
            q = 1.0 + mu * eigenvalues[k]
            second -= 0.5 * beta2[k] / (q * q * q)
        newton = mu - first / second if second < 0.0 else -1.0
        mu = newton if low < newton < high else 0.5 * (low + high)
    return max(value(mu), 0.0)


def _binding_row_bound(a: np.ndarray, b: np.ndarray, C: np.ndarray, offset: np.ndarray) -> float:
    """``sqrt`` of :func:`squared_distance_bound` for the row most binding at ``offset``."""
    values = a + b @ offset + np.einsum("j,mjl,l->m", offset, C, offset)
    i = int(np.argmax(values))
    return math.sqrt(squared_distance_bound(float(a[i]), b[i], C[i]))


def branch_and_bound_numpy(
    a: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    start: np.ndarray,
    rho: float,
    tol: float,
    max_boxes: int,
    max_levels: int,
) -> tuple[np.ndarray, float, bool]:
    """The search of steps 3-4 (module docstring) on rows ``a_i + b_i d + d^T C_i d <= 0``.

    Parameters
    ----------
    a, b, C : ndarray, shapes (R,), (R, r), (R, r, r)
        The rows that may be positive on the disk ``||d|| <= rho`` (levels already subtracted).
    start : ndarray, shape (r,)
        An admissible offset with ``||start|| = rho`` (the incumbent to beat).
    rho, tol : float
    max_boxes, max_levels : int

    Returns
    -------
    best : ndarray, shape (r,)
        The best offset found (``start`` when nothing closer is).
    gap : float
        ``||best||`` minus a certified lower bound of the distance of every admissible offset:
        the larger of the dual bound of the binding row and the smallest distance of the boxes
        not ruled out (``best - tol`` when none is left).
    certified : bool
        ``gap <= tol``.
    """
    r = b.shape[1]
    best_offset, best = start, rho
    if a.size == 0:  # every row is non-positive on the whole disk: d = 0 is admissible
        return np.zeros(r), 0.0, True
    all_a, all_b, all_C = a, b, C
    dual = _binding_row_bound(all_a, all_b, all_C, start)
    diagonal = np.einsum("mjj->mj", C)
    off_diagonal = np.abs(C) - np.einsum("mj,jl->mjl", np.abs(diagonal), np.eye(r))
    centres = np.zeros((1, r))
    half = np.full((1, r), rho)
    discarded = np.inf
    for _ in range(max_levels):
        if best - dual <= tol:
            break
        closest = np.clip(0.0, centres - half, centres + half)
        distance = np.sqrt(np.einsum("kj,kj->k", closest, closest))
        keep = distance < best - tol
        centres, half, closest, distance = centres[keep], half[keep], closest[keep], distance[keep]
        if centres.shape[0] == 0:
            break
        lower_max, upper_positive, value_max = _box_bounds(
            a, b, C, diagonal, off_diagonal, centres, half, closest
        )
        alive = lower_max <= 0.0
        centres, half, closest, distance = centres[alive], half[alive], closest[alive], distance[alive]
        if centres.shape[0] == 0:
            break
        upper_positive, value_max = upper_positive[alive], value_max[alive]
        feasible = np.flatnonzero(value_max <= 0.0)
        if feasible.size:
            i = feasible[np.argmin(distance[feasible])]
            if distance[i] < best:
                best, best_offset = float(distance[i]), closest[i].copy()
                dual = max(dual, _binding_row_bound(all_a, all_b, all_C, best_offset))
        needed = upper_positive.any(axis=0)
        if not needed.all():
            a, b, C = a[needed], b[needed], C[needed]
            diagonal, off_diagonal = diagonal[needed], off_diagonal[needed]
        keep = distance < best - tol
        centres, half, distance = centres[keep], half[keep], distance[keep]
        if centres.shape[0] == 0:
            break
        if 2 * centres.shape[0] > max_boxes:
            order = np.argsort(distance, kind="stable")
            discarded = min(discarded, float(distance[order[max_boxes // 2]]))
            order = order[: max_boxes // 2]
            centres, half = centres[order], half[order]
        axis = np.argmax(half, axis=1)
        rows = np.arange(centres.shape[0])
        half = half.copy()
        half[rows, axis] *= 0.5
        shift = np.zeros_like(centres)
        shift[rows, axis] = half[rows, axis]
        centres = np.concatenate([centres - shift, centres + shift])
        half = np.concatenate([half, half])
    remaining = best - tol
    if centres.shape[0]:
        closest = np.clip(0.0, centres - half, centres + half)
        remaining = float(np.sqrt(np.einsum("kj,kj->k", closest, closest)).min())
    gap = max(best - max(dual, min(remaining, discarded, best - tol)), 0.0)
    return best_offset, gap, gap <= tol + _ROUNDING * max(best, 1.0)


def _check_basis(basis: MonomialBasis, name: str = "") -> None:
    if not isinstance(basis, MonomialBasis):
        raise ConfigError("basis must be a MonomialBasis")
    if basis.degree > 2:
        label = f"set {name} " if name else "set "
        raise ConfigError(
            f"the command governor needs rows quadratic in the reference, but the {label}has a "
            f"basis of degree {basis.degree} (at most 2)"
        )


def _box_bounds(
    a: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    diagonal: np.ndarray,
    off_diagonal: np.ndarray,
    centres: np.ndarray,
    half: np.ndarray,
    closest: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per box: the largest row lower bound, which rows may be positive, the rows' max at the
    box's closest point (chunks of boxes, to bound memory; module docstring for the bounds)."""
    boxes, rows = centres.shape[0], a.shape[0]
    chunk = max(1, _CHUNK_ENTRIES // max(rows, 1))
    lower_max = np.empty(boxes)
    upper_any = np.empty((boxes, rows), dtype=bool)
    value_max = np.empty(boxes)
    for start in range(0, boxes, chunk):
        s = slice(start, min(boxes, start + chunk))
        c, w, p = centres[s], half[s], closest[s]
        Cc = np.einsum("mjl,kl->kmj", C, c)  # (K, m, r)
        value_c = a + c @ b.T + np.einsum("kmj,kj->km", Cc, c)
        spread = np.einsum("kmj,kj->km", np.abs(b + 2.0 * Cc), w)
        w2 = w * w
        cross = np.einsum("mjl,kj,kl->km", off_diagonal, w, w)
        quad_low = np.minimum(diagonal, 0.0) @ w2.T
        quad_high = np.maximum(diagonal, 0.0) @ w2.T
        lower = value_c - spread + quad_low.T - cross
        upper = value_c + spread + quad_high.T + cross
        lower_max[s] = lower.max(axis=1)
        upper_any[s] = upper > 0.0
        value_p = a + p @ b.T + np.einsum("kj,mjl,kl->km", p, C, p)
        value_max[s] = value_p.max(axis=1)
    return lower_max, upper_any, value_max

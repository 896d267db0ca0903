"""The reference governor for linear systems with polynomial constraints (paper Sec. III-C).

The augmented state ``z`` (``n`` coordinates) holds the plant state and, at ``reference_index``,
the reference ``v``. Offline, a forward-invariant polyhedron ``{Z : H Z <= h}`` of the lifted
state ``Z = basis.lift(z)`` is computed (the MOAS ``O_inf,Z`` of the lifted system, where the
reference obeys the fallback ``v+ = beta v``, Eq. (36)). Online, each sample (docs/design.md
section 4)::

    v_base = beta v(k-1)
    v(k)   = v_base + kappa (v_nom(k) - v_base),   kappa in [0, 1] as large as possible,

such that ``lift(z(x(k), v_base + kappa' (v_nom - v_base)))`` is in the set for every
``kappa'`` in ``[0, kappa]``. ``kappa = 0`` is admissible by invariance whenever the previous
pair ``(x(k-1), v(k-1))`` was admissible and the model is exact.

With a basis of degree <= 2 every row is a scalar quadratic in kappa, and the exact largest
kappa is closed form (``kappa_method="exact"``); the paper's bisection is also available.

This module is long because the governor's setup, its exact and bisection kappa, the final check of
the lifted point and the NumPy step all read the same unit rows and slack cache; what could stand
alone (the compiled step, the quadratics in kappa) is already in ``_numba_kernels.py`` and
``_quadratic.py``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import scipy.optimize
import scipy.sparse

from refgov.base import constants
from refgov.base.errors import ConfigError, EmptySetError, InfeasibleStartError
from refgov.core.governors import _quadratic
from refgov.core.governors._quadratic import QuadraticRows, segment_point
from refgov.core.governors._start import START_OPTIMALITY_GAP, StartRows
from refgov.core.monomials import MonomialBasis
from refgov.base.options import Backend, KappaMethod, choose, values
from refgov.core.sets.rows import normalise_rows

if TYPE_CHECKING:
    from refgov.core.sets.admissible import AdmissibleSet

__all__ = ["BACKENDS", "GovernorStep", "PolynomialReferenceGovernor", "numba_available"]

#: Choices of ``backend``: "auto" takes numba when it is installed (``refgov[fast]``).
BACKENDS = values(Backend)


def numba_available() -> bool:
    """Whether numba can be imported (checked without importing it)."""
    from refgov.base.extras import available

    return available("numba")


class GovernorStep(NamedTuple):
    """Result of one governor update.

    Attributes
    ----------
    v : numpy.ndarray
        The reference to apply.
    kappa : float
        The step fraction in ``[0, 1]`` towards the nominal reference (1: passed unchanged).
    admissible : bool
        False when even ``kappa = 0`` was outside the set (the state left it, e.g. through model
        mismatch); ``v`` is then the fallback (``kappa = 0``) and nothing is guaranteed. When the
        nominal reference is missing (non-finite) the step is the fallback and ``admissible``
        keeps this meaning: whether the fallback pair is in the set.
    """

    v: np.ndarray
    kappa: float
    admissible: bool


def unit_rows(h_matrix: Any, h_vector: Any, width: int) -> tuple[np.ndarray, np.ndarray]:
    """``H x <= h`` with unit-norm rows (:func:`refgov.core.sets.rows.normalise_rows`), never empty.

    Raises
    ------
    ConfigError
        On bad shapes or non-finite entries.
    EmptySetError
        On a zero row ``0 <= h_i`` with ``h_i < 0``.
    """
    rows = normalise_rows(h_matrix, h_vector, width=width)
    if rows.empty:
        raise EmptySetError("the admissible set is empty: a zero row has a negative bound")
    return rows.H, rows.h


_segment_point = segment_point


def _as_vector(value: Any, size: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (size,):
        raise ConfigError(f"{name} must have {size} entries, got shape {np.shape(value)}")
    return array


class PolynomialReferenceGovernor:
    """The paper's reference governor with a decaying fallback reference.

    Parameters
    ----------
    H : array_like, shape (m, N)
    h : array_like, shape (m,)
        The admissible (forward-invariant) set ``{Z : H Z <= h}`` over ``Z = basis.lift(z)``.
        Rows are normalised to unit norm internally.
    basis : MonomialBasis
        The lift, over the ``n`` coordinates of the augmented state ``z``.
    reference_index : sequence of int
        Positions of the reference coordinates ``v`` in ``z`` (the others, in order, are ``x``).
    decay : float or array_like
        The fallback factor ``beta`` of ``v+ = beta v`` (per sample; one value, or one per
        reference coordinate). Must match the dynamics the set was computed for.
    kappa_method : {"exact", "bisection"}, default "exact"
        Closed-form largest kappa (bases of degree <= 2) or the paper's bisection. For a basis of
        degree > 2, "exact" falls back to bisection (``self.kappa_method`` then says so).
    bisection_tol : float, default ``constants.BISECTION_TOL``
        Width of the final bisection bracket.
    max_bisection_iterations : int, optional
        Cap on bisection steps (default: enough for ``bisection_tol``).
    backend : {"auto", "numpy", "numba"}, default "auto"
        The kernels of the online step: ``"auto"`` takes numba when it is installed.

    Notes
    -----
    Admissible (``is_admissible``, and the test of ``kappa = 0``) means
    ``H Z - h <= constants.MEMBERSHIP_TOL`` on the normalised rows. When moving, both methods
    hold each row at ``max(its value at kappa = 0, 0)``: the true set, or no worse than now for
    a row round-off left marginally outside (see ``_largest_kappa`` for why not the tolerance).
    The exact method returns the largest kappa whose whole segment ``[0, kappa]`` satisfies
    this, checked on the lifted point and shrunk if round-off left it beyond. The bisection returns the lower end of its final bracket, which is admissible
    but, when the admissible kappas are not an interval, may lie beyond a gap.

    A governor keeps scratch and bounds between steps (speed-ups only): one governor per thread.
    """

    #: The start-up (:meth:`initialise`) when ``v_nom`` is not admissible: ``"minimise"``, the
    #: paper's closest admissible reference (multi-start SLSQP, a few ms), or ``"segment"``, the
    #: update law's exact kappa from an admissible anchor (:meth:`_start_on_segment`, < 1 ms).
    start_method: str = "minimise"
    #: How many of this governor's updates NumPy computed while numba compiled its step (a first
    #: run on a fresh numba cache, :mod:`refgov.core.governors._background_compile`): their step
    #: times are NumPy's. 0 when the step was cached already.
    steps_in_numpy: int = 0

    def __init__(
        self,
        H: Any,
        h: Any,
        basis: MonomialBasis,
        reference_index: Sequence[int],
        decay: float | Sequence[float] | np.ndarray,
        kappa_method: str | KappaMethod = "exact",
        bisection_tol: float = constants.BISECTION_TOL,
        max_bisection_iterations: int | None = None,
        backend: str | Backend = "auto",
    ) -> None:
        if not isinstance(basis, MonomialBasis):
            raise ConfigError("basis must be a MonomialBasis")
        H_unit, h_unit = unit_rows(H, h, basis.size)
        self._setup(H_unit, h_unit, basis, reference_index, decay, kappa_method, bisection_tol,
                    max_bisection_iterations, backend)
        self.admissible_set: AdmissibleSet | None = None

    @classmethod
    def from_set(
        cls,
        admissible_set: AdmissibleSet,
        *,
        decay: float | Sequence[float] | None = None,
        kappa_method: str | KappaMethod = "exact",
        bisection_tol: float = constants.BISECTION_TOL,
        max_bisection_iterations: int | None = None,
        backend: str | Backend = "auto",
    ) -> PolynomialReferenceGovernor:
        """The governor of an :class:`~refgov.core.sets.admissible.AdmissibleSet`.

        The rows, basis, reference positions and decay all come from the set, so they match by
        construction (the set's rows are already unit-norm and are used as they are).

        Parameters
        ----------
        admissible_set : AdmissibleSet
            Must have reference coordinates.
        decay : float or sequence of float, optional
            The fallback the caller intends; refused unless it is the set's own (rtol 1e-12):
            a set computed for another decay is not invariant under this one.
        kappa_method, bisection_tol, max_bisection_iterations, backend
            As for the constructor.

        Raises
        ------
        ConfigError
            If the set has no reference coordinates, or ``decay`` is not the set's.
        """
        from refgov.core.sets.admissible import AdmissibleSet

        if not isinstance(admissible_set, AdmissibleSet):
            raise ConfigError(f"from_set needs an AdmissibleSet, got {type(admissible_set).__name__}")
        if not admissible_set.reference_index:
            raise ConfigError("the admissible set has no reference coordinates to govern")
        own = np.asarray(admissible_set.decay, dtype=float)
        if decay is not None:
            asked = np.broadcast_to(np.asarray(decay, dtype=float), own.shape)
            if not np.allclose(asked, own, rtol=1e-12, atol=0.0):
                raise ConfigError(
                    f"the set {admissible_set.name or ''} was computed for the decay "
                    f"{own.tolist()}, not {asked.tolist()}: it is not invariant under another fallback"
                )
        governor = cls.__new__(cls)
        governor._setup(
            np.array(admissible_set.H), np.array(admissible_set.h), admissible_set.basis,
            admissible_set.reference_index, own, kappa_method, bisection_tol,
            max_bisection_iterations, backend,
        )
        governor.admissible_set = admissible_set
        return governor

    def _setup(
        self,
        H: np.ndarray,
        h: np.ndarray,
        basis: MonomialBasis,
        reference_index: Sequence[int],
        decay: float | Sequence[float] | np.ndarray,
        kappa_method: str | KappaMethod,
        bisection_tol: float,
        max_bisection_iterations: int | None,
        backend: str | Backend,
    ) -> None:
        """Everything the constructor does once the rows are unit-norm."""
        self.basis = basis
        n = basis.n_vars
        self.H, self.h = H, h
        references = [int(i) for i in reference_index]
        if not references or len(set(references)) != len(references) or any(
            not 0 <= i < n for i in references
        ):
            raise ConfigError(f"reference_index must be distinct indices in [0, {n}), got {references}")
        self.reference_index = np.array(references, dtype=np.intp)
        self.state_index = np.array([i for i in range(n) if i not in references], dtype=np.intp)
        r = len(references)
        decay_array = np.broadcast_to(np.asarray(decay, dtype=float), (r,)).copy()
        if not np.all(np.isfinite(decay_array)):
            raise ConfigError("decay must be finite")
        self.decay = decay_array
        kappa_method = choose(KappaMethod, kappa_method, "kappa_method").value
        if basis.degree > 2 and kappa_method == "exact":
            kappa_method = "bisection"  # closed form only up to quadratic rows (documented)
        self.kappa_method = kappa_method
        if not (0.0 < bisection_tol < 1.0):
            raise ConfigError(f"bisection_tol must be in (0, 1), got {bisection_tol!r}")
        self.bisection_tol = float(bisection_tol)
        needed = math.ceil(math.log2(1.0 / self.bisection_tol)) + 1
        self.max_bisection_iterations = (
            needed if max_bisection_iterations is None else int(max_bisection_iterations)
        )
        if self.max_bisection_iterations < 1:
            raise ConfigError("max_bisection_iterations must be at least 1")

        backend = choose(Backend, backend, "backend").value
        if backend == "numba" and not numba_available():
            raise ConfigError("backend 'numba' needs numba: pip install 'refgov[fast]'")
        if basis.degree > 2:
            backend = "numpy"  # the compiled kernel covers quadratic rows only (documented)
        elif backend == "auto":
            backend = "numba" if numba_available() else "numpy"
        self.backend = backend

        # Lift as a product of gathered factors of zext = [z, 1] (fast path of basis.lift).
        self._gather = np.ascontiguousarray(basis._gather)
        self._n = n
        self._h_shifted = self.h + constants.MEMBERSHIP_TOL  # admissible: H Z <= h + tol
        self._rows: QuadraticRows | None = None
        self._start_rows: StartRows | None = None
        self._kernel: Any = None
        if basis.degree <= 2:
            self._rows = QuadraticRows(self.H, self.h, self._gather, n)
            self._start_rows = StartRows(self.H, self.h, self._gather, n, self.reference_index)
            if backend == "numba":
                self._setup_kernel()

    def _setup_kernel(self) -> None:
        """Arrays of the compiled step (imported lazily: numba is optional)."""
        from refgov.base.extras import announce_compiling
        from refgov.core.governors import _numba_kernels

        rows = self._rows
        assert rows is not None
        references = set(self.reference_index.tolist())
        columns1 = [j for j, t in enumerate(self.basis.index_tuples) if references & set(t)]
        columns2 = [
            j
            for j, t in enumerate(self.basis.index_tuples)
            if len(t) == 2 and t[0] in references and t[1] in references
        ]
        m, size = self.H.shape
        sparse = scipy.sparse.csr_matrix(self.H)  # ~21 % nonzero on the quadrotor's set
        self._kernel_arrays = (
            sparse.indptr.astype(np.int64),
            sparse.indices.astype(np.int64),
            np.ascontiguousarray(sparse.data, dtype=float),
            self.h,
            rows.left.astype(np.int64),
            rows.right.astype(np.int64),
            np.array(columns1, dtype=np.int64),
            np.array(columns2, dtype=np.int64),
            self.state_index.astype(np.int64),
            self.reference_index.astype(np.int64),
            self.decay,
        )
        # slack cache of the kernel: zref, order, sorted slack, valid flag
        self._kernel_cache = (
            np.zeros(size),
            np.zeros(m, dtype=np.int64),
            np.zeros(m),
            np.zeros(1, dtype=np.int64),
        )
        self._kernel_settings = (
            self.kappa_method == "bisection",
            self.bisection_tol,
            self.max_bisection_iterations,
            _quadratic.KERNEL_REFRESH_ROWS,
            _quadratic.REFRESH_FACTOR,
            constants.MEMBERSHIP_TOL,  # the cache's round-off margin
            constants.MEMBERSHIP_TOL,
            _quadratic.ROUNDOFF_SLACK,
            _quadratic.ROOT_SHRINK_START,
        )
        self._kernel_stats = np.zeros(2, dtype=np.int64)
        # the step itself: the grouped static scan (the C export's layout), three packed arrays
        bisection, tol, iterations, _, _, margin, membership, roundoff, shrink = self._kernel_settings
        self._grouped = _quadratic.grouped_tables(
            self.H, self.h, *self._kernel_arrays[4:10], self.decay,
            (bisection, tol, iterations, margin, membership, roundoff, shrink))
        # the exact-only variant unless this governor bisects: it compiles without the bisection
        self._kernel = (_numba_kernels.grouped_step if bisection
                        else _numba_kernels.grouped_step_exact)
        self._unit_decay_reals: np.ndarray | None = None  # the start-up's tables (decay 1)
        # Compile the kernel (or load it from numba's on-disk cache) now, at construction, not
        # inside the first control step; the warm-up's cache entry is then forgotten.
        r = self.reference_index.size
        if bisection or not self._step_while_compiling():
            announce_compiling("the governor's step", self._kernel)
        self.step_trusted(np.zeros(self.state_index.size), np.zeros(r), np.zeros(r))
        self.reset_cache()

    def _step_while_compiling(self) -> bool:
        """On a fresh numba cache, step in NumPy (the same bits) while a child compiles the
        exact step (:mod:`refgov.core.governors._background_compile`); False when it is cached."""
        from refgov.base.extras import numba_cache_is_cold, say_once
        from refgov.core.governors import _background_compile
        from refgov.core.governors._grouped_numpy import GroupedStepNumpy

        if not numba_cache_is_cold(self._kernel):
            return False
        child = _background_compile.compile_in_background()
        if child is None:  # compile here: this is the compiling child, or the set-up's warm-up
            return False
        self._kernel = _background_compile.StepWhileCompiling(
            self, GroupedStepNumpy(*self._grouped[:2]), child)
        say_once("the governor's step", "refgov: numba compiles the governor's step in the "
                 "background (first run only); until then it steps in NumPy: the same answers, "
                 "slower steps")
        return True

    def kernel_arguments(self) -> tuple[tuple[Any, ...], tuple[Any, ...], tuple[Any, ...], np.ndarray] | None:
        """The compiled step's own arguments, for callers that run it inside a compiled loop.

        Returns
        -------
        tuple or None
            ``(arrays, cache, settings, stats)``. The step is
            :func:`refgov.core.governors._numba_kernels.grouped_step`, called as
            ``grouped_step(*arrays[11:14], x, v_prev, v_nom, v_out, stats)`` (its tables and its
            scratch, this governor's own). ``arrays[:11]``, ``cache`` and ``settings`` are those of
            the sorted-slack-cache kernel
            :func:`~refgov.core.governors._numba_kernels.governor_step` (``governor_step(
            *arrays[:11], x, v_prev, v_nom, *cache, *settings, v_out, stats)``), which gives the
            same answers. None without the numba backend.
        """
        if self._kernel is None:
            return None
        return (self._kernel_arrays + self._grouped, self._kernel_cache, self._kernel_settings,
                self._kernel_stats)

    def reset_cache(self) -> None:
        """Forget the slack cache (a pure speed-up: the answers do not depend on it)."""
        if self._rows is not None:
            self._rows.invalidate()
        if self._kernel is not None:
            self._kernel_cache[3][0] = 0
            self._grouped[2][-3:] = (0.0, -1.0, 0.0)  # the grouped step: no memory, no hint

    # -- helpers -----------------------------------------------------------------------------

    def _extended(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``[z(x, v), 1]``, the vector the lift gathers its factors from."""
        extended = np.empty(self._n + 1)
        extended[self.state_index] = x
        extended[self.reference_index] = v
        extended[self._n] = 1.0
        return extended

    def _lift_extended(self, extended: np.ndarray) -> np.ndarray:
        lifted = extended[self._gather[:, 0]]
        for column in range(1, self._gather.shape[1]):
            lifted = lifted * extended[self._gather[:, column]]
        return lifted

    def _lift(self, z: np.ndarray) -> np.ndarray:
        extended = np.append(z, 1.0)
        lifted = extended[self._gather[:, 0]]
        for column in range(1, self._gather.shape[1]):
            lifted = lifted * extended[self._gather[:, column]]
        return lifted

    def compose(self, x: Any, v: Any) -> np.ndarray:
        """The augmented state ``z`` from the plant state ``x`` and the reference ``v``.

        Parameters
        ----------
        x : array_like, shape (n - r,)
        v : array_like, shape (r,)

        Returns
        -------
        numpy.ndarray, shape (n,)
        """
        z = np.empty(self._n)
        z[self.state_index] = x
        z[self.reference_index] = v
        return z

    def _violation(self, z: np.ndarray) -> float:
        """``max(H lift(z) - h - MEMBERSHIP_TOL)``: admissible iff <= 0."""
        return float(np.max(self.H @ self._lift(z) - self._h_shifted))

    def margin(self, z: Any) -> np.ndarray | float:
        """Smallest slack ``min_i (h_i - H_i lift(z))`` on the unit-norm rows.

        Parameters
        ----------
        z : array_like, shape (n,) or (..., n)

        Returns
        -------
        float or numpy.ndarray
            Positive inside, negative outside; admissible when ``>= -MEMBERSHIP_TOL``.
        """
        lifted = self.basis.lift(z)
        slack = self.h - lifted @ self.H.T
        result = np.min(slack, axis=-1)
        return float(result) if np.ndim(result) == 0 else result

    def is_admissible(self, z: Any) -> bool | np.ndarray:
        """Whether ``lift(z)`` is in the set: ``H lift(z) - h <= constants.MEMBERSHIP_TOL``.

        For one point (shape (n,)) this is the very test the governor applies to its answers;
        a batch (..., n) is evaluated with one matrix product.

        Parameters
        ----------
        z : array_like, shape (n,) or (..., n)
            Augmented state(s) ``[x, v]`` in the basis's coordinate order.
        """
        values = np.asarray(z, dtype=float)
        if values.shape == (self._n,):
            return self._violation(values) <= 0.0
        return np.max(self.basis.lift(values) @ self.H.T - self._h_shifted, axis=-1) <= 0.0

    # -- kappa -------------------------------------------------------------------------------

    def _row_excess(self, x: np.ndarray, v: np.ndarray, threshold: np.ndarray) -> float:
        """``max_i (H_i lift(z(x, v)) - threshold_i)``: the segment test, ``threshold = h + level``."""
        return float((self.H @ self._lift_extended(self._extended(x, v)) - threshold).max())

    def _kappa_bisection_generic(
        self, x: np.ndarray, v_base: np.ndarray, direction: np.ndarray, level: np.ndarray
    ) -> float:
        """The paper's bisection on the lifted point, any degree: lower end of the final bracket."""
        threshold = self.h + level
        if self._row_excess(x, _segment_point(v_base, direction, 1.0), threshold) <= 0.0:
            return 1.0
        low, high = 0.0, 1.0
        for _ in range(self.max_bisection_iterations):
            if high - low <= self.bisection_tol:
                break
            middle = 0.5 * (low + high)
            if self._row_excess(x, v_base + middle * direction, threshold) <= 0.0:
                low = middle
            else:
                high = middle
        return low

    def _largest_kappa(
        self, x: np.ndarray, v_base: np.ndarray, v_target: np.ndarray
    ) -> tuple[float, bool]:
        """Largest kappa towards ``v_target`` from ``v_base``, and whether ``v_base`` is admissible.

        Every row is held at or below ``level_i = max(offset_i, 0)``, its value at kappa = 0 if
        positive (within tolerance), else the set's own bound: the governor never pushes a row
        past the true set, and never worsens a row that round-off already left slightly
        outside. Aiming at the tolerance instead lets the state creep out: a point at level
        ``tol`` lies in ``(1 + tol / min h) O``, invariant, whose rows reach ``tol max h / min h``.
        With per-row levels the reached set ``{H Z <= h + level}`` is inside the invariant
        ``(1 + s) O`` and stays there, so violations never grow beyond round-off.

        For degree <= 2 the rows are quadratics in kappa, evaluated with the slack cache of
        :mod:`refgov.core.governors._quadratic` (closed form, or the bisection's trials as
        polynomial evaluations); otherwise the bisection lifts the point at every trial.
        """
        if not np.all(np.isfinite(v_target)):
            # A missing nominal reference (docs/design.md section 4): kappa = 0, the fallback,
            # admissible when (x, v_base) is in the set (the test of a step that does not move).
            return 0.0, self._largest_kappa(x, v_base, v_base)[1]
        direction = v_target - v_base
        extended = self._extended(x, v_base)
        if self._rows is not None:
            direction_extended = np.zeros(self._n + 1)
            direction_extended[self.reference_index] = direction
            return self._rows.largest_kappa(
                extended,
                direction_extended,
                self.reference_index,
                v_base,
                direction,
                bool(direction.any()),
                self.kappa_method == "bisection",
                self.bisection_tol,
                self.max_bisection_iterations,
            )
        offset = self.H @ self._lift_extended(extended) - self.h
        if offset.max() > constants.MEMBERSHIP_TOL:
            return 0.0, False
        if not direction.any():
            return 1.0, True
        level = np.maximum(offset, 0.0)
        return self._kappa_bisection_generic(x, v_base, direction, level), True

    def step_trusted(
        self, x: np.ndarray, v_prev: np.ndarray, v_nom: np.ndarray
    ) -> tuple[np.ndarray, float, bool]:
        """:meth:`step` without input checks, for callers that own their arrays (the simulation).

        Parameters
        ----------
        x, v_prev, v_nom : numpy.ndarray
            Float64 vectors of shapes (n - r,), (r,), (r,); not validated.

        Returns
        -------
        v : numpy.ndarray
        kappa : float
        admissible : bool
        """
        if self._kernel is not None:
            v = np.empty(self.reference_index.size)
            ints, reals, work = self._grouped
            kappa, admissible = self._kernel(ints, reals, work, x, v_prev, v_nom, v,
                                             self._kernel_stats)
            return v, kappa, admissible
        v_base = self.decay * v_prev
        kappa, admissible = self._largest_kappa(x, v_base, v_nom)
        if kappa == 0.0:  # the fallback itself (no NaN of a missing v_nom reaches v)
            return v_base, 0.0, admissible
        return _segment_point(v_base, v_nom - v_base, kappa), kappa, admissible

    def step(self, x: Any, v_prev: Any, v_nom: Any) -> GovernorStep:
        """One governor update: ``v = beta v_prev + kappa (v_nom - beta v_prev)``.

        Parameters
        ----------
        x : array_like, shape (n - r,)
            Plant part of the augmented state now (``z`` without the reference coordinates).
        v_prev : array_like, shape (r,)
            Reference applied at the previous sample.
        v_nom : array_like, shape (r,), or None
            Nominal reference now. None, or any non-finite entry, means the reference is
            missing (a lost link, a failed planner): the step is the fallback, ``kappa = 0``,
            ``v = beta v_prev``.

        Returns
        -------
        GovernorStep
            ``kappa`` is the largest value in ``[0, 1]`` with the segment ``[0, kappa]``
            admissible (exact), or the bisection's admissible lower end. If ``kappa = 0`` itself
            is not admissible, returns ``kappa = 0`` with ``admissible=False`` (no exception).
            With a missing reference ``admissible`` says whether the fallback pair
            ``(x, beta v_prev)`` is in the set: if it is (and the model is exact), invariance
            keeps every later fallback step in it, so the reference decays to 0 inside the set.
        """
        r = self.reference_index.size
        v, kappa, admissible = self.step_trusted(
            _as_vector(x, self.state_index.size, "x"),
            _as_vector(v_prev, r, "v_prev"),
            np.full(r, np.nan) if v_nom is None else _as_vector(v_nom, r, "v_nom"),
        )
        return GovernorStep(v=v, kappa=kappa, admissible=admissible)

    # -- initialisation ----------------------------------------------------------------------

    def initialise(self, x: Any, v_nom: Any, v_guess: Any | None = None) -> np.ndarray:
        """The paper's start-up step: ``min ||v - v_nom||`` s.t. ``lift(z(x, v))`` admissible.

        Returns ``v_nom`` when it is admissible. Otherwise SLSQP (with the rows as inequality
        constraints and their exact Jacobian) is started from ``v_nom``, ``v_guess``, 0 and
        points on the segments from admissible starts towards ``v_nom``; an SLSQP answer that
        round-off leaves slightly outside is pulled back along the segment from an admissible
        start. The closest admissible candidate is returned.

        For a lift of degree <= 2 (:mod:`refgov.core.governors._start`) the solver sees the rows as
        exact quadratics in ``v``, only those that can be active in the disc where the answer
        must lie, and the multi-start stops at the first candidate proved globally optimal
        (``optimality gap <= START_OPTIMALITY_GAP``); every candidate is still checked on all
        rows by the governor's own admissibility test.

        Parameters
        ----------
        x : array_like, shape (n - r,)
        v_nom : array_like, shape (r,)
        v_guess : array_like, shape (r,), optional

        Returns
        -------
        numpy.ndarray, shape (r,)

        Raises
        ------
        ConfigError
            If ``v_nom`` is not finite (a reference that is missing from the start).
        InfeasibleStartError
            If no admissible reference was found for ``x``.
        """
        r = self.reference_index.size
        x_array = _as_vector(x, self.state_index.size, "x")
        target = _as_vector(v_nom, r, "v_nom")
        if not np.all(np.isfinite(target)):
            raise ConfigError("v_nom must be finite at the start: the initialisation moves towards it")
        if self._violation(self.compose(x_array, target)) <= 0.0:
            return target.copy()
        if self.start_method == "segment":
            return self._start_on_segment(x_array, target, v_guess)
        starts = [target, np.zeros(r)]
        if v_guess is not None:
            starts.insert(1, _as_vector(v_guess, r, "v_guess"))
        anchors = [s for s in starts if self._violation(self.compose(x_array, s)) <= 0.0]
        candidates: list[np.ndarray] = []
        for anchor in anchors:  # the governor's own move from an admissible start
            kappa, _ = self._kappa_from(x_array, anchor, target)
            candidates.append(_segment_point(anchor, target - anchor, kappa))
            starts.extend(anchor + s * (target - anchor) for s in (0.5, 0.9))
        starts.extend(candidates)

        start_rows = self._start_rows
        if start_rows is not None:
            # the answer is no farther from v_nom than an admissible candidate (_start: screening)
            known = [float(np.linalg.norm(c - target)) for c in candidates
                     if self._violation(self.compose(x_array, c)) <= 0.0]
            constraint, constraint_jacobian, _ = start_rows.problem(
                self._extended(x_array, target), min(known, default=np.inf))
        else:
            reference_index = self.reference_index

            def constraint(v: np.ndarray) -> np.ndarray:
                return self.h - self.H @ self._lift(self.compose(x_array, v))

            def constraint_jacobian(v: np.ndarray) -> np.ndarray:
                jacobian = self.basis.jacobian(self.compose(x_array, v))[:, reference_index]
                return -self.H @ jacobian

        for start in starts:
            result = scipy.optimize.minimize(
                lambda v: float(np.sum((v - target) ** 2)),
                start,
                jac=lambda v: 2.0 * (v - target),
                method="SLSQP",
                constraints=[{"type": "ineq", "fun": constraint, "jac": constraint_jacobian}],
                options={"maxiter": 200, "ftol": 1e-12},
            )
            v = np.asarray(result.x, dtype=float)
            if not np.all(np.isfinite(v)):
                continue
            if self._violation(self.compose(x_array, v)) <= 0.0:
                candidates.append(v)
                if start_rows is not None and start_rows.optimality_gap(
                        self._extended(x_array, v), target) <= START_OPTIMALITY_GAP:
                    break  # nothing in the set is closer by more than the gap (_start: certificate)
            else:
                for anchor in anchors:
                    kappa, _ = self._kappa_from(x_array, anchor, v)
                    candidates.append(_segment_point(anchor, v - anchor, kappa))
        candidates = [
            v for v in candidates if self._violation(self.compose(x_array, v)) <= 0.0
        ]
        if not candidates:
            raise InfeasibleStartError(
                "no admissible reference for the initial state: lift(z(x, v)) is outside the "
                f"admissible set for every v tried (x = {np.array2string(x_array, precision=4)})"
            )
        return min(candidates, key=lambda v: float(np.sum((v - target) ** 2))).copy()

    def _kappa_from(self, x: np.ndarray, anchor: np.ndarray, target: np.ndarray) -> tuple[float, bool]:
        """``_largest_kappa(x, anchor, target)``'s contract: the compiled step with the decay 1
        (its ``v_base`` is then ``anchor`` itself) when there is one, else the NumPy path."""
        if self._kernel is None:
            return self._largest_kappa(x, anchor, target)
        from refgov.core.governors._numba_kernels import GROUPED_REAL_HEADER

        ints, reals, work = self._grouped
        if self._unit_decay_reals is None:
            self._unit_decay_reals = reals.copy()
            self._unit_decay_reals[GROUPED_REAL_HEADER:GROUPED_REAL_HEADER + anchor.size] = 1.0
        v = np.empty(anchor.size)
        kappa, admissible = self._kernel(ints, self._unit_decay_reals, work, x, anchor, target, v,
                                         self._kernel_stats)
        return float(kappa), bool(admissible)

    def _start_on_segment(self, x: np.ndarray, target: np.ndarray, v_guess: Any | None) -> np.ndarray:
        """The start-up's fast method (``start_method = "segment"``): the update law from an anchor.

        For each anchor ``a`` (``v_guess`` if given, then 0) with ``(x, a)`` admissible, the exact
        largest kappa of :meth:`_largest_kappa` towards ``v_nom`` gives ``a + kappa (v_nom - a)``;
        the one closest to ``v_nom`` is returned. No solver, a bounded cost: per anchor two
        membership tests and one kappa (a few hundred microseconds in numpy).

        Why the answer is admissible: the kappa step (NumPy or compiled, the same contract)
        returns ``admissible`` only when every
        row holds at ``kappa = 0`` (``H_i Z(a) - h_i <= MEMBERSHIP_TOL``), and its kappa passed the
        final check of the real lifted point ``Z(a + kappa d)`` on every row the slack bound does
        not prove strictly inside (each within ``min(level_i + ROUNDOFF_SLACK, MEMBERSHIP_TOL)``,
        so within the tolerance), shrinking kappa until it does (kappa = 0, the anchor itself,
        passes). So ``H Z - h <= MEMBERSHIP_TOL`` on every row: the governor's definition of
        admissible. Each candidate is tested once more on all rows (one product) before it is
        accepted, so round-off in the bound cannot let an outside point through either.

        Raises
        ------
        InfeasibleStartError
            If no anchor is admissible for ``x``.
        """
        anchors = ([] if v_guess is None else [_as_vector(v_guess, target.size, "v_guess")])
        anchors.append(np.zeros(target.size))
        candidates = []
        for anchor in anchors:
            if self._violation(self.compose(x, anchor)) > 0.0:
                continue
            kappa, admissible = self._kappa_from(x, anchor, target)
            v = _segment_point(anchor, target - anchor, kappa)
            if admissible and self._violation(self.compose(x, v)) <= 0.0:
                candidates.append(v)
        if not candidates:
            raise InfeasibleStartError(
                "no admissible reference for the initial state: neither the anchor "
                f"{'v_guess nor ' if v_guess is not None else ''}0 is admissible "
                f"(x = {np.array2string(x, precision=4)}); start-up 'minimise' searches further"
            )
        return min(candidates, key=lambda v: float(np.sum((v - target) ** 2))).copy()

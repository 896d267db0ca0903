"""The reference governor for linear systems with polynomial constraints (paper Sec. III-C).

The augmented state ``z`` (``n`` coordinates) holds the plant state and, at ``reference_index``,
the reference ``v``. Offline, a forward-invariant polyhedron ``{Z : H Z <= h}`` of the lifted
state ``Z = basis.lift(z)`` is computed (the MOAS ``O_inf,Z`` of the lifted system, where the
reference obeys the fallback ``v+ = beta v``, Eq. (36)). Online, each sample (DESIGN.md
section 3, "Online update")::

    v_base = beta v(k-1)
    v(k)   = v_base + kappa (v_nom(k) - v_base),   kappa in [0, 1] as large as possible,

such that ``lift(z(x(k), v_base + kappa' (v_nom - v_base)))`` is in the set for every
``kappa'`` in ``[0, kappa]``. ``kappa = 0`` is admissible by invariance whenever the previous
pair ``(x(k-1), v(k-1))`` was admissible and the model is exact.

With a basis of degree <= 2 every row is a scalar quadratic in kappa, and the exact largest
kappa is closed form (``kappa_method="exact"``); the paper's bisection is also available.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import scipy.optimize

from refgov import constants
from refgov.errors import ConfigError, InfeasibleStartError
from refgov.lifting import MonomialBasis

__all__ = ["GovernorStep", "PolynomialReferenceGovernor", "normalise_rows"]

#: Relative shrink of kappa tried first when round-off leaves the closed-form root just outside;
#: doubled on each retry (local: not a library-wide tolerance).
_ROOT_SHRINK_START: float = 4.0 * np.finfo(float).eps

#: How far beyond its target level round-off may leave a row at the closed-form kappa before
#: kappa is shrunk (always capped at ``constants.MEMBERSHIP_TOL``). Local, see the report.
_ROUNDOFF_SLACK: float = 1e-12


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
        mismatch); ``v`` is then the fallback (``kappa = 0``) and nothing is guaranteed.
    """

    v: np.ndarray
    kappa: float
    admissible: bool


def normalise_rows(
    h_matrix: Any, h_vector: Any, width: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Scale ``H x <= h`` to unit row norms and drop zero rows that always hold.

    Parameters
    ----------
    h_matrix : array_like, shape (m, N)
    h_vector : array_like, shape (m,)
    width : int, optional
        Expected number of columns ``N``.

    Returns
    -------
    H, h : numpy.ndarray
        Normalised rows (``||H_i|| = 1``).

    Raises
    ------
    ConfigError
        On bad shapes, non-finite entries, or a zero row ``0 <= h_i`` with ``h_i < 0``
        (an empty set).
    """
    matrix = np.array(h_matrix, dtype=float)
    vector = np.array(h_vector, dtype=float).reshape(-1)
    if matrix.ndim != 2 or matrix.shape[0] != vector.shape[0]:
        raise ConfigError(f"H must be (m, N) and h (m,), got {matrix.shape} and {vector.shape}")
    if width is not None and matrix.shape[1] != width:
        raise ConfigError(f"H must have {width} columns, got {matrix.shape[1]}")
    if not (np.all(np.isfinite(matrix)) and np.all(np.isfinite(vector))):
        raise ConfigError("H and h must be finite")
    norms = np.linalg.norm(matrix, axis=1)
    zero = norms <= constants.ZERO_ROW_TOL
    if np.any(vector[zero] < -constants.MEMBERSHIP_TOL):
        raise ConfigError("the admissible set is empty: a zero row has a negative bound")
    keep = ~zero
    return matrix[keep] / norms[keep, None], vector[keep] / norms[keep]


def _segment_point(v_base: np.ndarray, direction: np.ndarray, kappa: float) -> np.ndarray:
    """``v_base + kappa * direction``, with ``kappa = 1`` giving exactly ``v_base + direction``.

    The governor checks and returns the very same floating-point vector.
    """
    return v_base + direction if kappa == 1.0 else v_base + kappa * direction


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

    Notes
    -----
    Admissible (``is_admissible``, and the test of ``kappa = 0``) means
    ``H Z - h <= constants.MEMBERSHIP_TOL`` on the normalised rows. When moving, both methods
    hold each row at ``max(its value at kappa = 0, 0)``: the true set, or no worse than now for
    a row round-off left marginally outside (see ``_largest_kappa`` for why not the tolerance).
    The exact method returns the largest kappa whose whole segment ``[0, kappa]`` satisfies
    this, checked on the lifted point and shrunk if round-off left it beyond. The bisection returns the lower end of its final bracket, which is admissible
    but, when the admissible kappas are not an interval, may lie beyond a gap.
    """

    def __init__(
        self,
        H: Any,
        h: Any,
        basis: MonomialBasis,
        reference_index: Sequence[int],
        decay: float | Sequence[float] | np.ndarray,
        kappa_method: str = "exact",
        bisection_tol: float = constants.BISECTION_TOL,
        max_bisection_iterations: int | None = None,
    ) -> None:
        if not isinstance(basis, MonomialBasis):
            raise ConfigError("basis must be a MonomialBasis")
        self.basis = basis
        n = basis.n_vars
        self.H, self.h = normalise_rows(H, h, basis.size)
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
        if kappa_method not in ("exact", "bisection"):
            raise ConfigError(f"kappa_method must be 'exact' or 'bisection', got {kappa_method!r}")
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

        # Lift as a product of gathered factors of zext = [z, 1] (fast path of basis.lift).
        self._gather = np.ascontiguousarray(basis._gather)
        self._n = n
        self._h_shifted = self.h + constants.MEMBERSHIP_TOL  # admissible: H Z <= h + tol
        if basis.degree <= 2:
            self._precompute_quadratic()

    # -- precomputation (degree <= 2) --------------------------------------------------------

    def _precompute_quadratic(self) -> None:
        """Row coefficients of ``H Z(kappa) - h = a + b kappa + c kappa^2``.

        With ``z(kappa) = z0 + kappa w``, ``w`` nonzero only on the reference coordinates
        (``w[ref] = d = v_nom - v_base``): a degree-1 monomial ``z_j`` gives ``w_j`` to ``b``; a
        degree-2 monomial ``z_j z_l`` gives ``z0_j w_l + w_j z0_l`` to ``b`` and ``w_j w_l`` to
        ``c``. So ``b = Tb (zext (x) d)`` and ``c = Tc (d (x) d)`` with constant ``Tb, Tc``
        (``zext = [z0, 1]``), evaluated per step as a few small mat-vecs.
        """
        n, r, m = self._n, self.reference_index.size, self.H.shape[0]
        slot = {int(j): s for s, j in enumerate(self.reference_index)}
        linear_in_kappa = np.zeros((m, n + 1, r))  # index n of zext is the constant 1
        quadratic_in_kappa = np.zeros((m, r, r))
        for column, indices in enumerate(self.basis.index_tuples):
            weight = self.H[:, column]
            if len(indices) == 1 and indices[0] in slot:
                linear_in_kappa[:, n, slot[indices[0]]] += weight
            elif len(indices) == 2:
                j, l = indices
                if l in slot:
                    linear_in_kappa[:, j, slot[l]] += weight
                if j in slot:
                    linear_in_kappa[:, l, slot[j]] += weight
                if j in slot and l in slot:
                    quadratic_in_kappa[:, slot[j], slot[l]] += weight
        # b = d . (Tb_s zext)_s and c = d . (Tc d): two small mat-vecs each, no Kronecker vector.
        self._b_by_reference = np.ascontiguousarray(
            linear_in_kappa.transpose(2, 0, 1).reshape(r * m, n + 1)
        )
        self._c_by_pair = np.ascontiguousarray(quadratic_in_kappa.reshape(m * r, r))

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
        """
        values = np.asarray(z, dtype=float)
        if values.shape == (self._n,):
            return self._violation(values) <= 0.0
        return np.max(self.basis.lift(values) @ self.H.T - self._h_shifted, axis=-1) <= 0.0

    # -- kappa -------------------------------------------------------------------------------

    def _row_excess(self, x: np.ndarray, v: np.ndarray, threshold: np.ndarray) -> float:
        """``max_i (H_i lift(z(x, v)) - threshold_i)``: the segment test, ``threshold = h + level``."""
        return float((self.H @ self._lift_extended(self._extended(x, v)) - threshold).max())

    def _kappa_exact(
        self,
        x: np.ndarray,
        v_base: np.ndarray,
        direction: np.ndarray,
        extended: np.ndarray,
        offset: np.ndarray,
        level: np.ndarray,
    ) -> float:
        """Closed-form largest kappa keeping every row at or below its level on ``[0, kappa]``.

        Per row ``g(k) = a + b k + c k^2 <= 0`` with ``a = g(0) = offset - level <= 0``: the
        first crossing in ``(0, 1]`` is the smallest nonnegative root. For ``b > 0`` it is
        ``-2a / (b + sqrt(D))`` (both for ``c > 0`` and for ``c < 0`` with ``D >= 0``; this form
        has no cancellation); for ``b <= 0`` only ``c > 0`` crosses, at
        ``(-b + sqrt(D)) / (2c)``; ``D = b^2 - 4ac``. A linear row (``c = 0``) gives ``-a / b``.
        ``b = Tb (zext (x) d)`` and ``c = Tc (d (x) d)`` come from ``_precompute_quadratic``.
        """
        m = offset.shape[0]
        a = offset - level
        r = direction.shape[0]
        b = direction @ (self._b_by_reference @ extended).reshape(r, m)
        c = (self._c_by_pair @ direction).reshape(m, r) @ direction
        # Only rows that can reach their level on [0, 1] matter: max g <= a + b+ + c+ there.
        crossing = np.flatnonzero(a + np.maximum(b, 0.0) + np.maximum(c, 0.0) > 0.0)
        if crossing.size == 0:
            kappa = 1.0
        else:
            a, b, c = a[crossing], b[crossing], c[crossing]
            discriminant = b * b - 4.0 * a * c
            root_of_discriminant = np.sqrt(np.maximum(discriminant, 0.0))
            increasing = b > 0.0
            # divide only where the branch applies (no 0/0, no warnings): inf elsewhere
            roots = np.divide(
                -2.0 * a,
                b + root_of_discriminant,
                out=np.full(crossing.size, np.inf),
                where=increasing & (discriminant >= 0.0),
            )
            np.divide(
                root_of_discriminant - b, 2.0 * c, out=roots, where=~increasing & (c > 0.0)
            )
            kappa = min(1.0, max(0.0, float(roots.min())))
        # Round-off can leave the root a few ulps beyond its level: check the real lifted point
        # (allowing _ROUNDOFF_SLACK, never beyond MEMBERSHIP_TOL) and shrink geometrically;
        # kappa = 0 is the base point, which passes, so this ends admissible.
        threshold = self.h + np.minimum(level + _ROUNDOFF_SLACK, constants.MEMBERSHIP_TOL)
        shrink = _ROOT_SHRINK_START
        while kappa > 0.0 and self._row_excess(
            x, _segment_point(v_base, direction, kappa), threshold
        ) > 0.0:
            kappa = kappa * (1.0 - shrink) if shrink < 0.5 else 0.0
            shrink *= 2.0
        return kappa

    def _kappa_bisection(
        self, x: np.ndarray, v_base: np.ndarray, direction: np.ndarray, level: np.ndarray
    ) -> float:
        """The paper's bisection: lower end of the final bracket (it passed the test)."""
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
        """
        extended = self._extended(x, v_base)
        offset = self.H @ self._lift_extended(extended) - self.h
        if offset.max() > constants.MEMBERSHIP_TOL:
            return 0.0, False
        direction = v_target - v_base
        if not direction.any():
            return 1.0, True
        level = np.maximum(offset, 0.0)
        if self.kappa_method == "exact":
            return self._kappa_exact(x, v_base, direction, extended, offset, level), True
        return self._kappa_bisection(x, v_base, direction, level), True

    def step(self, x: Any, v_prev: Any, v_nom: Any) -> GovernorStep:
        """One governor update: ``v = beta v_prev + kappa (v_nom - beta v_prev)``.

        Parameters
        ----------
        x : array_like, shape (n - r,)
            Plant part of the augmented state now (``z`` without the reference coordinates).
        v_prev : array_like, shape (r,)
            Reference applied at the previous sample.
        v_nom : array_like, shape (r,)
            Nominal reference now.

        Returns
        -------
        GovernorStep
            ``kappa`` is the largest value in ``[0, 1]`` with the segment ``[0, kappa]``
            admissible (exact), or the bisection's admissible lower end. If ``kappa = 0`` itself
            is not admissible, returns ``kappa = 0`` with ``admissible=False`` (no exception).
        """
        r = self.reference_index.size
        x_array = _as_vector(x, self.state_index.size, "x")
        v_base = self.decay * _as_vector(v_prev, r, "v_prev")
        v_target = _as_vector(v_nom, r, "v_nom")
        kappa, admissible = self._largest_kappa(x_array, v_base, v_target)
        v = _segment_point(v_base, v_target - v_base, kappa)
        return GovernorStep(v=v, kappa=kappa, admissible=admissible)

    # -- initialisation ----------------------------------------------------------------------

    def initialise(self, x: Any, v_nom: Any, v_guess: Any | None = None) -> np.ndarray:
        """The paper's start-up step: ``min ||v - v_nom||`` s.t. ``lift(z(x, v))`` admissible.

        Returns ``v_nom`` when it is admissible. Otherwise SLSQP (with the rows as inequality
        constraints and their exact Jacobian) is started from ``v_nom``, ``v_guess``, 0 and
        points on the segments from admissible starts towards ``v_nom``; an SLSQP answer that
        round-off leaves slightly outside is pulled back along the segment from an admissible
        start. The closest admissible candidate is returned.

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
        InfeasibleStartError
            If no admissible reference was found for ``x``.
        """
        r = self.reference_index.size
        x_array = _as_vector(x, self.state_index.size, "x")
        target = _as_vector(v_nom, r, "v_nom")
        if self._violation(self.compose(x_array, target)) <= 0.0:
            return target.copy()
        starts = [target, np.zeros(r)]
        if v_guess is not None:
            starts.insert(1, _as_vector(v_guess, r, "v_guess"))
        anchors = [s for s in starts if self._violation(self.compose(x_array, s)) <= 0.0]
        candidates: list[np.ndarray] = []
        for anchor in anchors:  # the governor's own move from an admissible start
            kappa, _ = self._largest_kappa(x_array, anchor, target)
            candidates.append(_segment_point(anchor, target - anchor, kappa))
            starts.extend(anchor + s * (target - anchor) for s in (0.5, 0.9))
        starts.extend(candidates)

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
            else:
                for anchor in anchors:
                    kappa, _ = self._largest_kappa(x_array, anchor, v)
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

"""The governor's per-step work for a lift of degree <= 2, with a sound slack cache (numpy).

Along the segment ``v = v_base + k d`` only the reference coordinates of ``z`` move, so for a
basis of degree <= 2 the lifted point is exactly ``Z(k) = Z0 + k B1 + k^2 B2``: ``B1`` is
nonzero only on monomials holding a reference variable, ``B2`` only on products of two. Every
row is then a scalar quadratic ``H_i Z(k) - h_i = a_i + b_i k + c_i k^2`` whose coefficients are
one small matrix product ``[Z0, B1, B2] H^T``.

**Slack cache.** Most rows are far from binding, and computing all of them (a 1479 x 44
product on the quadrotor's set) costs more than the rest of the step. The cache stores, at a
reference point ``Zref``, every row's slack ``s_i = h_i - H_i Zref``, the rows sorted by it.
The rows are unit-norm, so by the Cauchy-Schwarz and triangle inequalities, for ``k`` in
``[0, kbar]``::

    H_i Z(k) - h_i  <=  -s_i + ||Z0 - Zref|| + kbar ||B1|| + kbar^2 ||B2||  =  -s_i + R(kbar).

A row with ``s_i > R(kbar) + margin`` therefore stays strictly inside on the whole segment
``[0, kbar]``: it is admissible at ``k = 0`` with level 0, cannot cross before ``kbar`` and passes
the final check. Only the sorted prefix ``s_i <= R(kbar) + margin`` is evaluated, and it grows
(by doubling) only while the first crossing found so far, ``kbar``, would let an unseen row
matter. ``margin = constants.MEMBERSHIP_TOL`` covers the round-off of ``s_i``, of the norms and
of the products (about ``N eps ||Z||``, far below it on bounded sets). The answer is the one the
full evaluation gives, up to round-off; the cache is refreshed at the current point when the
prefix grew long because the state moved away from ``Zref`` (not because the segment is long).
"""

from __future__ import annotations

import math

import numpy as np

from refgov.base import constants

#: Relative shrink of kappa tried first when round-off leaves the closed-form root just outside;
#: doubled on each retry (local: not a library-wide tolerance).
ROOT_SHRINK_START: float = 4.0 * np.finfo(float).eps

#: How far beyond its target level round-off may leave a row at the closed-form kappa before
#: kappa is shrunk (always capped at ``constants.MEMBERSHIP_TOL``). Local, see the report.
ROUNDOFF_SLACK: float = 1e-12


def segment_point(
    v_base: np.ndarray, direction: np.ndarray, kappa: float
) -> np.ndarray:
    """``v_base + kappa * direction``, with ``kappa = 1`` giving exactly ``v_base + direction``.

    The governor checks and returns the very same floating-point vector.
    """
    return v_base + direction if kappa == 1.0 else v_base + kappa * direction


#: Smallest prefix of rows evaluated in one go (numpy calls cost per call, not per row).
MIN_PREFIX_ROWS: int = 48

#: Refresh the cache after a step that evaluated more rows than this (numpy: a refresh costs
#: a full product, a sort and a reordering of H, ~100 us; extra rows cost little) ...
REFRESH_ROWS: int = 400

#: ... (the compiled kernel: rows cost per row, a refresh ~20 us) ...
KERNEL_REFRESH_ROWS: int = 160

#: ... if that is more than this many times the rows a reference point at the current state
#: would need (estimated from the cached slacks): the state, not the segment, made it long.
REFRESH_FACTOR: float = 2.0


def first_crossing(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Smallest nonnegative root in ``[0, 1]`` over rows ``a + b k + c k^2`` (``a <= 0``), else 1.

    For ``b > 0`` the root is ``-2a / (b + sqrt(D))`` (for ``c > 0``, and for ``c < 0`` with
    ``D >= 0``; this form has no cancellation); for ``b <= 0`` only ``c > 0`` crosses, at
    ``(-b + sqrt(D)) / (2c)``; ``D = b^2 - 4ac``. A linear row (``c = 0``) gives ``-a / b``.
    Only rows that can reach 0 on ``[0, 1]`` (``a + b+ + c+ > 0``) are solved.
    """
    crossing = np.flatnonzero(a + np.maximum(b, 0.0) + np.maximum(c, 0.0) > 0.0)
    if crossing.size == 0:
        return 1.0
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
    return min(1.0, max(0.0, float(roots.min())))


def padded_gather(gather: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The two factor indices of each monomial into ``[z, 1]`` (index ``n`` is the constant 1)."""
    left = np.ascontiguousarray(gather[:, 0], dtype=np.intp)
    if gather.shape[1] > 1:
        right = np.ascontiguousarray(gather[:, 1], dtype=np.intp)
    else:
        right = np.full(gather.shape[0], n, dtype=np.intp)
    return left, right


class QuadraticRows:
    """Rows ``{Z : H Z <= h}`` of a degree <= 2 lift, evaluated along governor segments.

    Parameters
    ----------
    H, h : numpy.ndarray
        Unit-norm rows (shape (m, N)) and bounds (m,).
    gather : numpy.ndarray, shape (N, 1) or (N, 2)
        Factor indices of each monomial into ``[z, 1]`` (``MonomialBasis._gather``).
    n : int
        Number of coordinates of ``z``.
    """

    def __init__(
        self, H: np.ndarray, h: np.ndarray, gather: np.ndarray, n: int
    ) -> None:
        self.H = np.ascontiguousarray(H, dtype=float)
        self.h = np.ascontiguousarray(h, dtype=float)
        m, size = self.H.shape
        self.n = n
        left, right = padded_gather(gather, n)
        self.left, self.right = left, right
        # u = [e, w] with e = [z0, 1] and w = [d on the references, 0]: rows of P = u[L] * u[R]
        # are Z0 = e_l e_r, e_l w_r, B2 = w_l w_r and w_l e_r (so B1 = P[1] + P[3]).
        shift = n + 1
        self._u_left = np.concatenate([left, left, left + shift, left + shift])
        self._u_right = np.concatenate([right, right + shift, right + shift, right])
        self._size = size
        # cache (set by refresh): rows sorted by slack at zref
        self._rows = np.empty_like(self.H)
        self._bounds = np.empty(m)
        self._slack = np.empty(m)
        self._zref = np.zeros(size)
        self._valid = False
        self._last_kappa = 1.0
        # per-step coefficient buffer: columns a (offset), b, c of the sorted rows
        self._coefficients = np.empty((3, m))
        self.rows_evaluated = 0

    # -- cache --------------------------------------------------------------------------------

    def invalidate(self) -> None:
        """Forget the reference point (the next step refreshes)."""
        self._valid = False

    def refresh(self, lifted: np.ndarray) -> None:
        """Make ``lifted`` the reference point: all slacks, rows sorted by them."""
        slack = self.h - self.H @ lifted
        order = np.argsort(slack, kind="stable")
        np.take(self.H, order, axis=0, out=self._rows)
        np.take(self.h, order, out=self._bounds)
        np.take(slack, order, out=self._slack)
        self._zref[:] = lifted
        self._valid = True

    # -- one step -----------------------------------------------------------------------------

    def segment(
        self, extended: np.ndarray, direction_extended: np.ndarray
    ) -> np.ndarray:
        """``[Z0, B1, B2]`` (3, N) for ``Z(k) = lift(extended + k direction_extended)``."""
        u = np.concatenate([extended, direction_extended])
        products = (u[self._u_left] * u[self._u_right]).reshape(4, self._size)
        products[1] += products[3]
        return products[:3]

    def lift(self, extended: np.ndarray) -> np.ndarray:
        """``lift(z)`` from ``[z, 1]``."""
        return extended[self.left] * extended[self.right]

    def _evaluate(self, start: int, stop: int, segment: np.ndarray) -> None:
        """Coefficients ``a`` (offset), ``b``, ``c`` of the sorted rows ``start:stop``."""
        if stop > start:
            block = self._coefficients[:, start:stop]
            block[...] = segment @ self._rows[start:stop].T
            block[0] -= self._bounds[start:stop]

    def largest_kappa(
        self,
        extended: np.ndarray,
        direction_extended: np.ndarray,
        reference_index: np.ndarray,
        v_base: np.ndarray,
        direction: np.ndarray,
        moving: bool,
        bisection: bool,
        bisection_tol: float,
        max_bisection_iterations: int,
    ) -> tuple[float, bool]:
        """Largest kappa (exact, or the paper's bisection) and whether ``v_base`` is admissible.

        Same contract as ``PolynomialReferenceGovernor._largest_kappa``: rows are held at
        ``level_i = max(offset_i, 0)``; ``offset_i > MEMBERSHIP_TOL`` on any row means
        inadmissible (kappa 0).
        """
        segment = self.segment(extended, direction_extended)
        lifted0 = segment[0]
        if not self._valid:
            self.refresh(lifted0)
        difference = lifted0 - self._zref
        distance = math.sqrt(float(difference @ difference))
        reach1 = math.sqrt(float(segment[1] @ segment[1])) if moving else 0.0
        reach2 = math.sqrt(float(segment[2] @ segment[2])) if moving else 0.0
        base = distance + constants.MEMBERSHIP_TOL
        slack = self._slack
        m = slack.shape[0]
        # rows that may be outside at k = 0: the admissibility test needs all of them
        needed0 = int(np.searchsorted(slack, base, side="right"))
        if not moving:
            self._evaluate(0, needed0, segment)
            self.rows_evaluated = needed0
            admissible = (
                needed0 == 0
                or self._coefficients[0, :needed0].max() <= constants.MEMBERSHIP_TOL
            )
            return (1.0 if admissible else 0.0), admissible
        full = int(np.searchsorted(slack, base + reach1 + reach2, side="right"))
        # first guess: the rows the previous step's kappa would need now
        guess = self._last_kappa * (reach1 + self._last_kappa * reach2)
        count = int(np.searchsorted(slack, base + guess, side="right"))
        count = min(full, max(needed0, count, MIN_PREFIX_ROWS))
        self._evaluate(0, count, segment)
        coefficients = self._coefficients
        if count and coefficients[0, :count].max() > constants.MEMBERSHIP_TOL:
            self.rows_evaluated = count
            return 0.0, False
        if bisection:
            kappa, count = self._bisection(
                count,
                base,
                reach1,
                reach2,
                segment,
                bisection_tol,
                max_bisection_iterations,
            )
        else:
            while True:  # grow the prefix until no unseen row can cross before kappa
                offset = coefficients[0, :count]
                kappa = first_crossing(
                    np.minimum(offset, 0.0),
                    coefficients[1, :count],
                    coefficients[2, :count],
                )
                needed = int(
                    np.searchsorted(
                        slack, base + kappa * (reach1 + kappa * reach2), side="right"
                    )
                )
                if needed <= count:
                    break
                grown = min(max(needed, 2 * count), m)
                self._evaluate(count, grown, segment)
                count = grown
        kappa = self._checked(
            kappa, count, extended, reference_index, v_base, direction
        )
        self.rows_evaluated = count
        self._last_kappa = kappa
        if count > REFRESH_ROWS:
            reach = constants.MEMBERSHIP_TOL + kappa * (reach1 + kappa * reach2)
            if count > REFRESH_FACTOR * int(
                np.searchsorted(slack, reach, side="right")
            ):
                self.refresh(lifted0)
        return kappa, True

    def _bisection(
        self,
        count: int,
        base: float,
        reach1: float,
        reach2: float,
        segment: np.ndarray,
        tol: float,
        iterations: int,
    ) -> tuple[float, int]:
        """The paper's bisection; each trial evaluates the rows' quadratics at one kappa.

        A trial at ``k`` is the membership test of the lifted point ``Z(k)`` against the levels
        (``a_i + b_i k + c_i k^2 <= 0``) on the rows the cache cannot rule out for ``[0, k]``.
        Returns the lower end of the final bracket and the number of rows evaluated.
        """
        coefficients, slack = self._coefficients, self._slack
        evaluated = count
        m = slack.shape[0]

        def passes(k: float) -> bool:
            nonlocal evaluated
            needed = int(
                np.searchsorted(slack, base + k * (reach1 + k * reach2), side="right")
            )
            if needed > evaluated:
                grown = min(max(needed, 2 * evaluated), m)
                self._evaluate(evaluated, grown, segment)
                evaluated = grown
            if needed == 0:
                return True
            offset = coefficients[0, :needed]
            values = np.minimum(offset, 0.0) + k * (
                coefficients[1, :needed] + k * coefficients[2, :needed]
            )
            return bool(values.max() <= 0.0)

        if passes(1.0):
            return 1.0, evaluated
        low, high = 0.0, 1.0
        for _ in range(iterations):
            if high - low <= tol:
                break
            middle = 0.5 * (low + high)
            if passes(middle):
                low = middle
            else:
                high = middle
        needed = int(
            np.searchsorted(slack, base + low * (reach1 + low * reach2), side="right")
        )
        return low, needed

    def _checked(
        self,
        kappa: float,
        count: int,
        extended: np.ndarray,
        reference_index: np.ndarray,
        v_base: np.ndarray,
        direction: np.ndarray,
    ) -> float:
        """Check the real lifted point at kappa on the evaluated rows; shrink on round-off.

        Each row may exceed its level by ``ROUNDOFF_SLACK`` (never ``MEMBERSHIP_TOL``); kappa
        shrinks geometrically, and kappa = 0 (the base point) passes. The rows the cache ruled
        out are strictly inside for every kappa up to the one the prefix was sized for.
        """
        if kappa <= 0.0 or count == 0:
            return kappa
        offset = self._coefficients[0, :count]
        allowance = np.minimum(
            np.maximum(offset, 0.0) + ROUNDOFF_SLACK, constants.MEMBERSHIP_TOL
        )
        threshold = self._bounds[:count] + allowance
        rows = self._rows[:count]
        point = extended.copy()
        shrink = ROOT_SHRINK_START
        while kappa > 0.0:
            point[reference_index] = segment_point(v_base, direction, kappa)
            if float((rows @ self.lift(point) - threshold).max()) <= 0.0:
                break
            kappa = kappa * (1.0 - shrink) if shrink < 0.5 else 0.0
            shrink *= 2.0
        return kappa


#: More sparsity patterns than this are merged into one group (the C export's bound on its code).
MAX_ROW_GROUPS: int = 64


def row_groups(H: np.ndarray, h: np.ndarray) -> list[tuple[tuple[int, ...], list[int]]]:
    """Rows by the lifted coordinates they use, largest groups first, each sorted by ``h_i``.

    Patterns beyond :data:`MAX_ROW_GROUPS` are merged into one group over the union of their
    columns (its rows then hold exact zeros there). Inside a group the rows are in the order of
    ``(h_i, i)``: with unit rows and the reference point 0, ``h_i`` is the slack bound that lets
    a scan stop (``H_i Z - h_i <= ||Z_P|| - h_i``).
    """
    patterns: dict[tuple[int, ...], list[int]] = {}
    for i, row in enumerate(H):
        patterns.setdefault(tuple(int(j) for j in np.flatnonzero(row)), []).append(i)
    groups = sorted(patterns.items(), key=lambda item: (-len(item[1]), item[0]))
    if len(groups) > MAX_ROW_GROUPS:
        kept, rest = groups[: MAX_ROW_GROUPS - 1], groups[MAX_ROW_GROUPS - 1 :]
        union = tuple(sorted({j for columns, _ in rest for j in columns}))
        groups = kept + [(union, sorted(i for _, rows in rest for i in rows))]
    return [(columns, sorted(rows, key=lambda i: (float(h[i]), i))) for columns, rows in groups]


def grouped_tables(
    H: np.ndarray, h: np.ndarray, left: np.ndarray, right: np.ndarray, columns1: np.ndarray,
    columns2: np.ndarray, state_index: np.ndarray, reference_index: np.ndarray,
    decay: np.ndarray, settings: tuple,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ints, reals, work)`` of :func:`refgov.core.governors._numba_kernels.grouped_step`.

    ``settings`` is the kernel's ``(bisection, bisection_tol, max_bisection_iterations, margin,
    membership_tol, roundoff_slack, shrink_start)``. The layout (headers, then the tables) is the
    kernel's: ``GROUPED_INT_HEADER`` and ``GROUPED_REAL_HEADER`` entries first.
    """
    from refgov.core.governors._numba_kernels import GROUPED_INT_HEADER, GROUPED_REAL_HEADER

    bisection, bisection_tol, iterations, margin, tol, roundoff, shrink = settings
    m, size = H.shape
    groups = row_groups(H, h)
    order = [i for _, rows in groups for i in rows]
    start = np.cumsum([0] + [len(rows) for _, rows in groups])
    colptr = np.cumsum([0] + [len(columns) for columns, _ in groups])
    widths = [len(columns) * len(rows) for columns, rows in groups]
    woff = np.cumsum([0] + widths)[:-1]
    weights = np.concatenate([H[rows][:, list(columns)].reshape(-1) for columns, rows in groups])
    n = int(state_index.size + reference_index.size)
    r = int(reference_index.size)
    header = np.zeros(GROUPED_INT_HEADER, dtype=np.int64)
    header[:10] = (len(groups), m, size, n, r, state_index.size, int(bool(bisection)),
                   int(iterations), columns1.size, columns2.size)
    ints = np.concatenate([
        header, start, colptr, [j for columns, _ in groups for j in columns], woff, left, right,
        columns1, columns2, state_index, reference_index,
    ]).astype(np.int64)
    reals = np.concatenate([
        np.array([bisection_tol, margin, tol, roundoff, shrink], dtype=float)[:GROUPED_REAL_HEADER],
        np.asarray(decay, dtype=float), h[order], weights,
    ])
    work = np.zeros(6 * m + 8 * size + 3 * (n + 1) + 7 * len(groups) + 7)
    work[-2] = -1.0  # no binding row yet
    return ints, reals, work

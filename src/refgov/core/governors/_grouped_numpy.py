"""The exact grouped step in NumPy, bit for bit the compiled one's: what a first run steps with.

:class:`GroupedStepNumpy` is called like
:func:`refgov.core.governors._numba_kernels.grouped_step_exact` (the same packed tables, the same
``(kappa, admissible)`` and ``v_out``) and returns the same bits, so a governor can step with it
while numba compiles the kernel in the background
(:func:`refgov.core.governors._background_compile.compile_in_background`) and a first run's
answers are those of every later run.

Why the bits agree. The compiled step evaluates only the rows its bounds cannot rule out; this one
evaluates every row, with the same floating-point operations in the same order:

- a row's ``w Z_P`` is summed over its group's columns in column order starting from ``0.0``:
  SciPy's CSR product does that sum (its nonzeros are stored in that order; a start-up probe,
  :func:`_matvec_is_sequential`, checks that it rounds each product, with no fused multiply-add);
  where it does not, or the lifted point is not finite, :func:`numpy.cumsum` down each row's
  column is the same sequential sum (rows are blocked by their group's width, after a leading
  weight 0 on an appended lifted ``0.0``: the kernel's ``0.0 +`` first term);
- ``max``/``min`` follow Python's (and numba's) rule, ``max(a, b) = b if b > a else a``, so even
  the sign of a zero agrees;
- kappa is a minimum over rows of the same root formula (:func:`first_crossing_rows`), and the
  compiled step's docstring shows that every row it skips has a computed root above the kappa it
  returns, and passes the final check with room over round-off: the minimum and the check over
  all rows are the minimum and the check over the rows it evaluates.

The test replays recorded steps of governed flights through both and compares the bits
(``tests/core/test_grouped_numpy.py``). Only ``stats[0]`` differs: this step counts every row.
A step costs three sparse products over all rows and one more per candidate kappa (0.33 ms on
paper-c's 1,479 rows against the compiled step's 11 us): a first run's price for not waiting for
the compiler.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse

from refgov.core.governors._numba_kernels import GROUPED_INT_HEADER, GROUPED_REAL_HEADER


def _max(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Python's ``max(a, b)`` elementwise: ``b`` where ``b > a``, else ``a``."""
    return np.where(b > a, b, a)


def _min(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Python's ``min(a, b)`` elementwise: ``b`` where ``b < a``, else ``a``."""
    return np.where(b < a, b, a)


def first_crossing_rows(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """:func:`~refgov.core.governors._numba_kernels.first_crossing_row` of every row, the same
    operations in the same order (``inf`` where a row cannot reach 0 on [0, 1])."""
    root = np.full(a.shape, np.inf)
    may = np.flatnonzero(~(a + _max(b, 0.0) + _max(c, 0.0) <= 0.0))  # usually a few rows
    if may.size == 0:
        return root
    a, b, c = a[may], b[may], c[may]
    with np.errstate(all="ignore"):
        discriminant = b * b - 4.0 * a * c
        root_of_discriminant = np.sqrt(_max(discriminant, 0.0))
        from_b = -2.0 * a / (b + root_of_discriminant)
        from_c = (root_of_discriminant - b) / (2.0 * c)
    rising = b > 0.0
    root[may] = np.where(rising, np.where(discriminant >= 0.0, from_b, np.inf),
                         np.where(c > 0.0, from_c, np.inf))
    return root


def _matvec_is_sequential() -> bool:
    """Whether SciPy's CSR product sums a row as ``sum = 0.0; sum += w_j z_j`` with each product
    rounded, as the kernel does (not with fused multiply-adds, which a compiler may emit on
    another CPU): ``-(1 + 2^-29) + (1 + 2^-30)^2`` is 0 rounded and ``2^-60`` fused."""
    probe = scipy.sparse.csr_matrix((np.array([-1.0, 1.0 + 2.0 ** -30]), np.array([0, 1]),
                                     np.array([0, 2])), shape=(1, 2))
    return bool((probe @ np.array([1.0 + 2.0 ** -29, 1.0 + 2.0 ** -30]))[0] == 0.0)


class GroupedStepNumpy:
    """The exact grouped step of one governor's tables, in NumPy (see the module's docstring).

    Parameters
    ----------
    ints, reals : numpy.ndarray
        The packed tables of :func:`refgov.core.governors._quadratic.grouped_tables` (exact
        governors only: tables that bisect need the compiled ``grouped_step``).
    """

    def __init__(self, ints: np.ndarray, reals: np.ndarray) -> None:
        G, m, size, n, r, nx = (int(v) for v in ints[:6])
        if ints[6] != 0:
            raise ValueError("bisection tables need grouped_step, not the exact step")
        o = GROUPED_INT_HEADER
        start = ints[o:o + G + 1]
        o += G + 1
        colptr = ints[o:o + G + 1]
        o += G + 1
        cols = ints[o:o + colptr[G]]
        o += int(colptr[G])
        woff = ints[o:o + G]
        o += G
        self._left, o = ints[o:o + size], o + size
        self._right, o = ints[o:o + size], o + size
        n1, n2 = int(ints[8]), int(ints[9])
        self._columns1, o = ints[o:o + n1], o + n1
        self._columns2, o = ints[o:o + n2], o + n2
        self._state_index, o = ints[o:o + nx], o + nx
        self._reference_index = ints[o:o + r]
        # reals[1] is the margin by which the compiled step skips rows: this one skips none
        self._tol, self._roundoff, self._shrink = (float(v) for v in reals[2:5])
        o = GROUPED_REAL_HEADER + r
        self._h = reals[o:o + m].copy()
        w = reals[o + m:]
        # each group's first row, its rows' weights (rows x the group's columns) and its columns
        groups = []
        for g in range(G):
            width, count = int(colptr[g + 1] - colptr[g]), int(start[g + 1] - start[g])
            groups.append((int(start[g]), w[woff[g]:woff[g] + count * width].reshape(count, width),
                           cols[colptr[g]:colptr[g + 1]]))
        # rows by their group's width: per width, the rows' weights and lifted coordinates as
        # columns (one column per row), after a leading weight 0 on the appended lifted 0.0
        # (index ``size``)
        by_width: dict[int, list[tuple[int, np.ndarray, np.ndarray]]] = {}
        for group in groups:
            by_width.setdefault(group[1].shape[1], []).append(group)
        self._blocks = []
        for width, same_width in sorted(by_width.items()):
            rows = np.concatenate([first + np.arange(block.shape[0]) for first, block, _ in same_width])
            weights = np.zeros((width + 1, rows.size))
            columns = np.full((width + 1, rows.size), size, dtype=np.int64)
            at = 0
            for _, block, group_columns in same_width:
                count = block.shape[0]
                weights[1:, at:at + count] = block.T
                columns[1:, at:at + count] = group_columns[:, None]
                at += count
            self._blocks.append((rows, weights, columns))
        # the same rows as one CSR matrix, each row's nonzeros in its group's column order
        # (a zero weight adds +-0.0 to a finite sum that is never -0.0: nothing)
        dense_rows = np.zeros((m, size))
        order = np.zeros((m, size), dtype=np.int64)
        for first, block, group_columns in groups:
            count, width = block.shape
            dense_rows[first:first + count, group_columns] = block
            order[first:first + count, group_columns] = np.arange(width)
        keep = dense_rows != 0.0
        indptr = np.concatenate([[0], np.cumsum(keep.sum(axis=1))])
        row_of, column_of = np.nonzero(keep)
        by_order = np.lexsort((order[row_of, column_of], row_of))
        self._sparse = scipy.sparse.csr_matrix(
            (dense_rows[row_of, column_of][by_order], column_of[by_order], indptr), shape=(m, size))
        self._sparse_sums_in_order = _matvec_is_sequential()
        self._size, self._n, self._r = size, n, r

    def _row_values(self, lifted: np.ndarray) -> np.ndarray:
        """Every row's ``w Z_P``, summed in column order from ``0.0``."""
        if self._sparse_sums_in_order and np.all(np.isfinite(lifted)):
            return self._sparse @ lifted
        padded = np.append(lifted, 0.0)  # a zero weight on an infinite coordinate gives NaN
        values = np.empty(self._h.size)
        for rows, weights, columns in self._blocks:
            values[rows] = np.cumsum(weights * padded[columns], axis=0)[-1]
        return values

    def __call__(self, ints: np.ndarray, reals: np.ndarray, work: np.ndarray, x: np.ndarray,
                 v_prev: np.ndarray, v_nom: np.ndarray, v_out: np.ndarray,
                 stats: np.ndarray) -> tuple[float, bool]:
        """One exact governor update: ``grouped_step_exact``'s arguments and answers (``ints``,
        ``work`` are not read; ``reals`` gives the decay, which the start-up sets to 1)."""
        with np.errstate(all="ignore"):  # overflow and NaN propagate as in the compiled step
            return self._step(reals, x, v_prev, v_nom, v_out, stats)

    def _step(self, reals: np.ndarray, x: np.ndarray, v_prev: np.ndarray, v_nom: np.ndarray,
              v_out: np.ndarray, stats: np.ndarray) -> tuple[float, bool]:
        r, n = self._r, self._n
        state_index, reference_index = self._state_index, self._reference_index
        decay = reals[GROUPED_REAL_HEADER:GROUPED_REAL_HEADER + r]
        stats[1] = 0
        v_base = decay * v_prev
        v_out[:] = v_base
        missing = not bool(np.all(np.isfinite(v_nom)))
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v_prev))):
            stats[0] = 0
            return 0.0, False
        d = np.zeros(r) if missing else v_nom - v_base
        extended = np.empty(n + 1)
        direction = np.zeros(n + 1)
        extended[state_index] = x
        extended[reference_index] = v_base
        direction[reference_index] = d
        extended[n] = 1.0
        moving = bool(np.any(d != 0.0))
        left, right = self._left, self._right
        lifted0 = extended[left] * extended[right]
        offset = self._row_values(lifted0) - self._h
        stats[0] = self._h.size
        if np.any(offset > self._tol):
            return 0.0, False
        if not moving:
            v_out[:] = v_base + d
            return (0.0 if missing else 1.0), True
        linear = np.zeros(self._size)
        quadratic = np.zeros(self._size)
        c1, c2 = self._columns1, self._columns2
        linear[c1] = extended[left[c1]] * direction[right[c1]] + direction[left[c1]] * extended[right[c1]]
        quadratic[c2] = direction[left[c2]] * direction[right[c2]]
        level = _max(offset, 0.0)
        roots = first_crossing_rows(offset - level, self._row_values(linear),
                                    self._row_values(quadratic))
        # the kernel keeps a root only when ``root < kappa``: a NaN root (overflow) never counts
        lowest = float(np.fmin.reduce(roots, initial=np.inf))
        kappa = float(_max(lowest, 0.0)) if lowest < 1.0 else 1.0
        allowance = _min(level + self._roundoff, self._tol)
        point = extended.copy()
        factor = self._shrink
        while kappa > 0.0:
            if kappa == 1.0:
                value = extended[reference_index] + direction[reference_index]
            else:
                value = extended[reference_index] + kappa * direction[reference_index]
            v_out[:] = value
            point[reference_index] = value
            if not np.any(self._row_values(point[left] * point[right]) - self._h - allowance > 0.0):
                break
            kappa = kappa * (1.0 - factor) if factor < 0.5 else 0.0
            factor *= 2.0
        if kappa <= 0.0:
            kappa = 0.0
            v_out[:] = extended[reference_index]
        return kappa, True

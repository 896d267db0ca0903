"""The one interface to the LP solver (HiGHS through ``highspy``).

Every linear program of :mod:`refgov.core.sets` goes through this module, so that solver options,
status handling and the HiGHS pitfalls (docs/design.md section 7) are dealt with in one place:

- presolve is off: HiGHS presolve may report an unbounded LP as *infeasible*, and the LPs here
  are small enough not to need it;
- an LP that does not end optimal raises :class:`~refgov.base.errors.SolverError`, unless the caller
  explicitly asked to be told about unboundedness or infeasibility.

Two entry points: :func:`maximise` for one-off LPs and :class:`IncrementalMaximiser`, the
persistent model of the maximal-output-admissible-set loop (rows appended, only the objective
changed, warm started from a saved basis).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import highspy
import numpy as np
from numpy.typing import ArrayLike, NDArray

from refgov.base import constants
from refgov.base.errors import ConfigError, SolverError

__all__ = [
    "IncrementalMaximiser",
    "LPResult",
    "LPStatus",
    "SavedBasis",
    "maximise",
    "maximise_each",
    "new_highs",
    "warm_start_order",
]

LPStatus = Literal["optimal", "unbounded", "infeasible"]

_INF = highspy.kHighsInf
_MS = highspy.HighsModelStatus
_LOWER = highspy.HighsBasisStatus.kLower
_BASIC = highspy.HighsBasisStatus.kBasic

#: A basis saved by :meth:`IncrementalMaximiser.maximise`: the indices of its basic variables
#: (``j >= 0``: column j, ``j < 0``: row ``-1 - j``), as HiGHS's ``getBasicVariables`` gives them.
SavedBasis = NDArray[np.int64]


@dataclass(frozen=True)
class LPResult:
    """Outcome of one LP ``max c x``.

    Attributes
    ----------
    value : float
        Optimal value (``+inf`` if unbounded, ``-inf`` if infeasible).
    x : ndarray or None
        A maximiser (None unless ``status == "optimal"``).
    status : {"optimal", "unbounded", "infeasible"}
        What the solver established.
    """

    value: float
    x: NDArray[np.float64] | None
    status: LPStatus


class _QuietHighs(highspy.Highs):
    """``highspy.Highs`` that is silent from its construction on.

    HiGHS prints its banner at the first method call made while ``output_flag`` is true, and
    ``highspy.Highs.__init__`` makes one (it installs its callbacks through
    :meth:`enableCallbacks`) before a caller could set any option. Turning the flag off in that
    hook is HiGHS's own way of silencing it: no file descriptor of the process is touched, so
    this is safe in threads and never disturbs a caller's stdout (``--json`` output).
    """

    def enableCallbacks(self) -> None:  # noqa: N802 - HiGHS's name
        self.setOptionValue("output_flag", False)
        super().enableCallbacks()


def new_highs() -> highspy.Highs:
    """Return a silent HiGHS instance with refgov's options (presolve off, tight tolerances)."""
    solver = _QuietHighs()
    solver.setOptionValue("presolve", "off")
    solver.setOptionValue("primal_feasibility_tolerance", constants.LP_FEASIBILITY_TOL)
    solver.setOptionValue("dual_feasibility_tolerance", constants.LP_FEASIBILITY_TOL)
    return solver


def _dense_rows(
    a: NDArray[np.float64],
) -> tuple[NDArray[np.int32], NDArray[np.int32], NDArray[np.float64]]:
    """CSR arrays (starts, indices, values) of a dense matrix, zeros included (keeps it simple)."""
    m, n = a.shape
    starts = (np.arange(m, dtype=np.int32) * n).astype(np.int32)
    indices = np.tile(np.arange(n, dtype=np.int32), m)
    return starts, indices, np.ascontiguousarray(a, dtype=np.float64).ravel()


def _status_name(solver: highspy.Highs) -> str:
    status = solver.getModelStatus()
    return str(solver.modelStatusToString(status))


def _build(
    n: int,
    H: ArrayLike,
    h: ArrayLike,
    bounds: tuple[ArrayLike, ArrayLike] | None,
) -> highspy.Highs:
    """A HiGHS model ``max 0 x  subject to  H x <= h, lo <= x <= hi`` (objective set later)."""
    H = np.asarray(H, dtype=np.float64).reshape(-1, n)
    h = np.asarray(h, dtype=np.float64).ravel()
    if H.shape[0] != h.size:
        raise ConfigError(f"H has {H.shape[0]} rows but h has {h.size} entries")
    if bounds is None:
        lo = np.full(n, -_INF)
        hi = np.full(n, _INF)
    else:
        lo = np.broadcast_to(np.asarray(bounds[0], dtype=np.float64), (n,)).copy()
        hi = np.broadcast_to(np.asarray(bounds[1], dtype=np.float64), (n,)).copy()
        lo[~np.isfinite(lo)] = -_INF
        hi[~np.isfinite(hi)] = _INF
    solver = new_highs()
    empty_i = np.zeros(0, np.int32)
    solver.addCols(n, np.zeros(n), lo, hi, 0, empty_i, empty_i, np.zeros(0))
    if H.shape[0]:
        starts, idx, vals = _dense_rows(H)
        solver.addRows(H.shape[0], np.full(h.size, -_INF), h, vals.size, starts, idx, vals)
    solver.changeObjectiveSense(highspy.ObjSense.kMaximize)
    return solver


def _solve(
    solver: highspy.Highs,
    c: NDArray[np.float64],
    allow_unbounded: bool,
    allow_infeasible: bool,
) -> LPResult:
    """Set the objective ``c``, solve, and classify the outcome."""
    n = c.size
    cols = np.arange(n, dtype=np.int32)
    solver.changeColsCost(n, cols, c)
    solver.run()
    status = solver.getModelStatus()
    if status == _MS.kUnboundedOrInfeasible:
        # Disambiguate with a feasibility problem (zero objective), then restore the objective.
        solver.changeColsCost(n, cols, np.zeros(n))
        solver.run()
        status = _MS.kUnbounded if solver.getModelStatus() == _MS.kOptimal else _MS.kInfeasible
        solver.changeColsCost(n, cols, c)
    if status == _MS.kOptimal:
        x = np.asarray(solver.getSolution().col_value, dtype=np.float64)
        return LPResult(float(solver.getInfo().objective_function_value), x, "optimal")
    if status == _MS.kUnbounded and allow_unbounded:
        return LPResult(np.inf, None, "unbounded")
    if status == _MS.kInfeasible and allow_infeasible:
        return LPResult(-np.inf, None, "infeasible")
    raise SolverError(f"LP did not solve to optimality: {_status_name(solver)}")


def maximise(
    c: ArrayLike,
    H: ArrayLike,
    h: ArrayLike,
    bounds: tuple[ArrayLike, ArrayLike] | None = None,
    *,
    allow_unbounded: bool = False,
    allow_infeasible: bool = False,
) -> LPResult:
    """Solve ``max c x  subject to  H x <= h`` (and ``lo <= x <= hi`` if ``bounds`` is given).

    Parameters
    ----------
    c : array_like, shape (n,)
        Objective.
    H : array_like, shape (m, n)
        Constraint matrix (``m`` may be 0).
    h : array_like, shape (m,)
        Right-hand side.
    bounds : (lo, hi), optional
        Box bounds on ``x``; entries may be infinite. Default: ``x`` free.
    allow_unbounded, allow_infeasible : bool
        Report these outcomes in :attr:`LPResult.status` instead of raising.

    Returns
    -------
    LPResult

    Raises
    ------
    SolverError
        If the LP does not end optimal (and the outcome was not explicitly allowed).
    """
    c = np.asarray(c, dtype=np.float64).ravel()
    solver = _build(c.size, H, h, bounds)
    return _solve(solver, c, allow_unbounded, allow_infeasible)


def maximise_each(
    C: ArrayLike,
    H: ArrayLike,
    h: ArrayLike,
    bounds: tuple[ArrayLike, ArrayLike] | None = None,
    *,
    allow_unbounded: bool = False,
    allow_infeasible: bool = False,
) -> list[LPResult]:
    """Solve ``max c_k x  subject to  H x <= h`` for every row ``c_k`` of ``C`` on one HiGHS model.

    Only the objective changes between solves, so each starts from the previous basis; an
    objective whose warm solve ends without an optimal status is solved again on a fresh model
    (the error is raised only if that fails too). Parameters and errors as in :func:`maximise`.

    Parameters
    ----------
    C : array_like, shape (k, n)
        One objective per row.
    H, h, bounds, allow_unbounded, allow_infeasible
        As for :func:`maximise`.
    """
    C = np.atleast_2d(np.asarray(C, dtype=np.float64))
    solver = _build(C.shape[1], H, h, bounds)
    out: list[LPResult | None] = [None] * C.shape[0]
    for k in warm_start_order(C):
        try:
            out[k] = _solve(solver, C[k], allow_unbounded, allow_infeasible)
        except SolverError:
            # A warm-started model can end without a status (HiGHS "Not Set") on an LP that
            # solves from scratch: retry that objective on a fresh model, and go on from there.
            solver = _build(C.shape[1], H, h, bounds)
            out[k] = _solve(solver, C[k], allow_unbounded, allow_infeasible)
    return out  # type: ignore[return-value] - every entry is set


def warm_start_order(C: ArrayLike) -> NDArray[np.intp]:
    """An order of the objectives ``C`` in which each is the closest (by angle) to the one before.

    A warm-started simplex starts from the previous objective's optimal basis, so its cost is
    the distance between the two vertices: in the order the rows come (constraint by constraint,
    step by step) consecutive objectives point anywhere, and a redundancy check of O_inf,Z took
    108 simplex iterations per LP; along this chain (greedy nearest neighbour from row 0) it took
    6.4, and 5.2 s became 1.0 s. The order changes no optimum, only the path to it. The cosines
    are :func:`refgov.core.reproducible.matmul`'s and ties go to the lower index, so the order
    is the same on every machine.

    Parameters
    ----------
    C : array_like, shape (k, n)
        The objectives.

    Returns
    -------
    numpy.ndarray of int
        A permutation of ``range(k)`` starting at 0.
    """
    from refgov.core.reproducible import matmul, row_norms  # lazy: core.sets imports lp first

    C = np.atleast_2d(np.asarray(C, dtype=np.float64))
    k = C.shape[0]
    if k <= 2:
        return np.arange(k, dtype=np.intp)
    norms = row_norms(C)
    U = C / np.where(norms > 0.0, norms, 1.0)[:, None]
    # All cosines at once up to _WARM_ORDER_MATRIX_ROWS objectives (32 MB), else one row of
    # them at a time (memory O(k n)).
    table = matmul(U, U.T) if k <= _WARM_ORDER_MATRIX_ROWS else None
    order = np.empty(k, dtype=np.intp)
    free = np.ones(k, dtype=bool)
    last = 0
    for position in range(k):
        order[position] = last
        free[last] = False
        if position + 1 < k:
            candidates = np.flatnonzero(free)
            cosine = table[last, candidates] if table is not None else matmul(U[candidates], U[last])
            last = int(candidates[np.argmax(cosine)])  # the first of equal maxima
    return order


#: :func:`warm_start_order` keeps the whole cosine table up to this many objectives.
_WARM_ORDER_MATRIX_ROWS = 2048


class IncrementalMaximiser:
    """Persistent LP ``max c x  subject to  G x <= g,  c x <= b`` for a growing ``G``.

    Built for redundancy tests: rows of ``G`` are only appended, each solve changes the objective
    ``c`` and the bound ``b`` on the tested row itself (``b = g_tested + 1`` keeps the LP bounded
    even while ``{G x <= g}`` is not). The model is held in **dual form**,

        min g'y + b y0   subject to  G'y + c y0 = c,  y >= 0,  y0 >= 0,

    (n equality rows, one column per row of G): appending a row of G appends a column, changing
    ``c`` changes the row bounds and the coefficients of column ``y0``. The dual is feasible
    (``y0 = 1``) and bounded whenever ``g >= 0``, so every solve must end optimal. The maximiser
    ``x`` is read off the duals of the equality rows.

    Parameters
    ----------
    n : int
        Dimension of ``x``.
    G : array_like, shape (m, n)
        Initial rows.
    g : array_like, shape (m,)
        Their right-hand sides; must be >= 0 (the origin is feasible).
    """

    def __init__(self, n: int, G: ArrayLike, g: ArrayLike) -> None:
        self.n = int(n)
        self._solver = new_highs()
        self._solver.setOptionValue("simplex_strategy", 1)  # dual simplex on the dual form
        # Rows come normalised; scaling only costs time (it halved the cost of a warm solve).
        self._solver.setOptionValue("simplex_scale_strategy", 0)
        zeros_i = np.zeros(0, np.int32)
        self._rows = np.arange(self.n, dtype=np.int32)
        self._solver.addRows(self.n, np.zeros(self.n), np.zeros(self.n), 0, zeros_i, zeros_i,
                             np.zeros(0))
        # Column y0 (the tested row), full pattern so that changeCoeff never changes sparsity.
        self._solver.addCols(1, np.array([1.0]), np.zeros(1), np.array([_INF]), self.n,
                             np.zeros(1, np.int32), self._rows, np.ones(self.n))
        self._with_tested_row = True
        self.m = 0
        self.solves = 0
        self.iterations = 0
        self.add_rows(G, g)

    def add_rows(self, G: ArrayLike, g: ArrayLike) -> None:
        """Append rows ``G x <= g`` (columns of the dual model).

        Parameters
        ----------
        G : array_like, shape (k, n)
            The new rows.
        g : array_like, shape (k,)
            Their bounds, ``>= 0`` (the origin must stay feasible).
        """
        G = np.asarray(G, dtype=np.float64).reshape(-1, self.n)
        g = np.asarray(g, dtype=np.float64).ravel()
        k = G.shape[0]
        if k == 0:
            return
        if np.any(g < 0):
            raise ConfigError("IncrementalMaximiser needs g >= 0 (origin feasible)")
        starts, idx, vals = _dense_rows(G)  # row k of G = column k of the dual
        self._solver.addCols(k, g, np.zeros(k), np.full(k, _INF), vals.size, starts, idx, vals)
        self.m += k

    def bound_by_tested_row(self, enabled: bool) -> None:
        """Whether solves include the tested row ``c x <= b`` (column ``y0`` of the dual).

        Once ``{G x <= g}`` is known to be bounded the row is not needed; dropping it spares
        ``n`` coefficient changes per solve.

        Parameters
        ----------
        enabled : bool
            True to include the row (the default after construction), False to drop it.
        """
        self._with_tested_row = bool(enabled)
        self._solver.changeColBounds(0, 0.0, _INF if enabled else 0.0)

    def maximise(
        self,
        c: NDArray[np.float64],
        b: float | None,
        basis: SavedBasis | None = None,
    ) -> tuple[float, NDArray[np.float64], SavedBasis]:
        """Solve ``max c x  subject to  G x <= g,  c x <= b``.

        Parameters
        ----------
        c : ndarray, shape (n,)
            Objective (the tested row).
        b : float or None
            Bound on ``c x`` (choose it above the value that matters, e.g. ``g_i + 1``);
            ignored after ``bound_by_tested_row(False)``.
        basis : SavedBasis, optional
            A basis returned by an earlier solve (with fewer rows); rows added since start at
            ``y = 0`` (nonbasic).

        Returns
        -------
        value : float
            The optimal value.
        x : ndarray
            A maximiser.
        basis : SavedBasis
            The optimal basis, to pass back for a later, similar solve.

        Raises
        ------
        SolverError
            If HiGHS does not return optimal (e.g. infeasible dual: ``{G x <= g}`` unbounded
            in direction ``c`` after the tested row was dropped).
        """
        s = self._solver
        c = np.ascontiguousarray(c, dtype=np.float64)
        s.changeRowsBounds(self.n, self._rows, c, c)
        if self._with_tested_row:
            if b is None:
                raise ConfigError("a bound b on the tested row is needed")
            for i in range(self.n):
                s.changeCoeff(i, 0, c[i])
            s.changeColCost(0, float(b))
        if basis is not None:
            s.setBasis(self._expand_basis(basis))
        s.run()
        self.solves += 1
        status = s.getModelStatus()
        if status != _MS.kOptimal:
            status = self._cold_retry()
        if status != _MS.kOptimal:
            raise SolverError(f"redundancy LP did not solve to optimality: {_status_name(s)}")
        info = s.getInfo()
        self.iterations += int(info.simplex_iteration_count)
        # The duals of the equality rows ``G'y + c y0 = c`` are the primal maximiser.
        x = np.asarray(s.getSolution().row_dual, dtype=np.float64)
        return float(info.objective_function_value), x, self._saved_basis()

    def _cold_retry(self) -> highspy.HighsModelStatus:
        """Solve again from scratch when a warm start ended without an answer.

        Nearly parallel rows (a constraint imposed at close instants) can leave the dual simplex
        stuck from a saved basis ("unknown" status); a cold start, then the primal simplex, are
        tried before giving up. Any optimal answer is the LP's answer, so this costs speed only.
        """
        s = self._solver
        self.retries = getattr(self, "retries", 0) + 1
        s.clearSolver()
        s.run()
        status = s.getModelStatus()
        if status == _MS.kOptimal:
            return status
        strategy = s.getOptionValue("simplex_strategy")
        s.setOptionValue("simplex_strategy", 4)  # primal simplex
        try:
            s.clearSolver()
            s.run()
            return s.getModelStatus()
        finally:
            s.setOptionValue("simplex_strategy", strategy[1] if isinstance(strategy, tuple) else strategy)

    def _saved_basis(self) -> SavedBasis:
        """The current basis as its basic variables (cheap: no per-column list conversion).

        In the dual form every nonbasic column is at its lower bound 0 and every nonbasic row is
        an equality, so the basic set determines the basis.
        """
        _, basic = self._solver.getBasicVariables()
        return np.array(basic, dtype=np.int64)

    def _expand_basis(self, basic: SavedBasis) -> highspy.HighsBasis:
        """A full HiGHS basis from saved basic variables; columns added since are nonbasic."""
        cols = [_LOWER] * (self.m + 1)
        rows = [_LOWER] * self.n
        for j in basic.tolist():
            if j >= 0:
                cols[j] = _BASIC
            else:
                rows[-1 - j] = _BASIC
        basis = highspy.HighsBasis()
        basis.col_status = cols
        basis.row_status = rows
        basis.valid = True
        basis.alien = False
        return basis

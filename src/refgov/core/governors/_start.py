"""The start-up problem of a degree <= 2 lift: rows as quadratics in the reference, and a proof.

The paper's initialisation asks, for the starting state ``x``, for the admissible reference
closest to the nominal one::

    min ||v - t||^2   s.t.   f_i(v) = H_i lift(z(x, v)) - h_i <= 0   for every row i,

``t = v_nom``. For a lift of degree <= 2 only the reference coordinates of ``z`` move with ``v``,
so with ``v = t + u`` every row is *exactly* a quadratic in ``u`` (``r`` reference coordinates)::

    f_i(t + u) = a_i + B_i u + C_i q(u),   q(u) = (u_j u_l)_{j <= l},

``a = H Z(t) - h``, ``B = H L(t)`` (``L`` the derivative of the lift along each reference
coordinate, linear in ``z``) and ``C = H Q`` with ``Q`` the 0/1 pattern of the monomials that are
products of two reference coordinates: ``C`` does not depend on ``x`` or ``t`` and is computed
once. :class:`StartRows` gives the solver these quadratics (value and exact Jacobian: a few
small products instead of a lift and a lifted Jacobian per call) and two things built on them.

**Screening (which rows the solver sees).** When an admissible candidate ``c`` is known (the
governor's own move from an admissible start), the answer is at least as close as ``c``, so it
lies in the disc ``||u|| <= rho = ||c - t||``. There ``|q_p(u)| <= ||u||^2``, so by
Cauchy-Schwarz::

    f_i(t + u) <= a_i + ||B_i|| rho + ||C_i||_1 rho^2 =: U_i.

A row with ``U_i < -margin`` is strictly satisfied on the whole disc: it is inactive at every
point that could beat ``c``, and dropping it leaves the problem on the disc unchanged. The solver
is given only the other rows (on the quadrotor's set typically ~120 of 1479). Every answer is
still checked on *all* rows (the governor's own admissibility test) before it is accepted, so
the screening changes the work, never what is called admissible.

**Certificate (when one solve is enough).** The problem is not convex, hence the multi-start.
But a candidate ``v*`` can be *proved* globally optimal. Let ``A`` be the rows near-active at
``v*`` and ``lambda >= 0`` multipliers fitted by nonnegative least squares, with the KKT residual
``e = 2 (v* - t) + sum_{i in A} lambda_i grad f_i(v*)``. Each row is exactly quadratic, with
Hessian ``2 M_i`` (``M_i`` the symmetric matrix of ``C_i q``), so for any ``v``, ``d = v - v*``::

    f_i(v) = f_i(v*) + grad f_i(v*) . d + d' M_i d  >=  f_i(v*) + grad f_i(v*) . d - mu_i ||d||^2,

``mu_i = max(0, -lambda_min(M_i))``. For any ``v`` with every ``f_i(v) <= 0`` (so
``grad f_i(v*) . d <= -f_i(v*) + mu_i ||d||^2``)::

    ||v - t||^2 = ||v* - t||^2 + 2 (v* - t) . d + ||d||^2
                = ||v* - t||^2 + e . d - sum lambda_i grad f_i(v*) . d + ||d||^2
               >= ||v* - t||^2 - ||e|| ||d|| + sum lambda_i f_i(v*) + s ||d||^2
               >= ||v* - t||^2 - ||e||^2 / (4 s) + sum lambda_i f_i(v*),

with ``s = 1 - sum lambda_i mu_i > 0`` (the minimum of the quadratic in ``||d||``). So no point of
``{f <= 0}`` is closer to ``t`` (in squared distance) than ``||v* - t||^2 - gap`` with::

    gap = ||e||^2 / (4 s) + sum_i lambda_i max(-f_i(v*), 0)

(a positive ``f_i(v*)``, within the membership tolerance, only helps and is dropped).
:meth:`StartRows.optimality_gap` returns it (``inf`` when ``s <= 0``). When every active row is
convex in ``v`` (``mu_i = 0``, the case of the quadrotor's answers) this is the usual sufficiency
of the KKT conditions for a convex problem; the bound also covers mildly non-convex rows. The
governor stops its multi-start at the first candidate with ``gap <= START_OPTIMALITY_GAP``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.optimize

from refgov.base import constants
from refgov.core.governors._quadratic import padded_gather

#: A candidate whose squared distance to the nominal reference is provably within this of the
#: global minimum ends the start-up's multi-start (reference units squared; on the quadrotor's
#: set the squared distances are 0.1-50 and the gaps of SLSQP's answers at most 4e-13).
START_OPTIMALITY_GAP: float = 1e-10

#: Rows with ``f_i(v*) >= -START_ACTIVE_TOL`` take part in the certificate's multiplier fit
#: (more rows can only make the fit better; the gap accounts for their slack exactly).
START_ACTIVE_TOL: float = 1e-7

Problem = tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray], int]


class StartRows:
    """The rows ``f_i(v) = H_i lift(z(x, v)) - h_i`` of a degree <= 2 lift as quadratics in ``v``.

    Parameters
    ----------
    H, h : numpy.ndarray
        Unit-norm rows (m, N) and bounds (m,) of the set.
    gather : numpy.ndarray, shape (N, 1) or (N, 2)
        Factor indices of each monomial into ``[z, 1]`` (``MonomialBasis._gather``).
    n : int
        Number of coordinates of ``z``.
    reference_index : numpy.ndarray
        The reference coordinates of ``z`` (``r`` of them).
    """

    def __init__(self, H: np.ndarray, h: np.ndarray, gather: np.ndarray, n: int,
                 reference_index: np.ndarray) -> None:
        self.H = np.ascontiguousarray(H, dtype=float)
        self.h = np.ascontiguousarray(h, dtype=float)
        self.n = n
        self.reference_index = np.asarray(reference_index, dtype=np.intp)
        r = self.reference_index.size
        left, right = padded_gather(gather, n)
        self._left, self._right = left, right
        # dZ/dv_j = [left == ref_j] e_right + [right == ref_j] e_left (e = [z, 1])
        self._left_is = (left[:, None] == self.reference_index[None, :]).astype(float)
        self._right_is = (right[:, None] == self.reference_index[None, :]).astype(float)
        self.pairs = [(j, k) for j in range(r) for k in range(j, r)]
        Q = np.zeros((left.size, len(self.pairs)))
        for p, (j, k) in enumerate(self.pairs):
            a, b = self.reference_index[j], self.reference_index[k]
            Q[:, p] = ((left == a) & (right == b)) | ((left == b) & (right == a))
        self.C = self.H @ Q  # (m, pairs): the rows' quadratic parts, the same at every x and t
        self._C_abs = np.abs(self.C).sum(axis=1)
        M = np.zeros((self.H.shape[0], r, r))
        for p, (j, k) in enumerate(self.pairs):
            if j == k:
                M[:, j, j] = self.C[:, p]
            else:
                M[:, j, k] = M[:, k, j] = 0.5 * self.C[:, p]
        #: ``max(0, -lambda_min(M_i))``: how far each row is from convex in ``v``.
        self.curvature_deficit = np.maximum(-np.linalg.eigvalsh(M)[:, 0], 0.0)

    def _q(self, u: np.ndarray) -> np.ndarray:
        return np.array([u[j] * u[k] for j, k in self.pairs])

    def _dq(self, u: np.ndarray) -> np.ndarray:
        D = np.zeros((len(self.pairs), self.reference_index.size))
        for p, (j, k) in enumerate(self.pairs):
            D[p, j] += u[k]
            D[p, k] += u[j]
        return D

    def expansion(self, extended: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(a, B)``: the rows' values and reference gradients at ``extended = [z(x, t), 1]``."""
        Z = extended[self._left] * extended[self._right]
        L = self._left_is * extended[self._right][:, None] + self._right_is * extended[self._left][:, None]
        return self.H @ Z - self.h, self.H @ L

    def problem(self, extended: np.ndarray, radius: float) -> Problem:
        """The solver's constraints ``h - H lift >= 0`` on the rows that matter within ``radius``.

        Parameters
        ----------
        extended : numpy.ndarray
            ``[z(x, t), 1]``: the state and the nominal reference ``t`` (the disc's centre).
        radius : float
            The disc (module docstring); ``inf`` keeps every row.

        Returns
        -------
        (constraint, jacobian, rows)
            ``constraint(v)`` (k,) and its Jacobian (k, r) in ``v``, and the number ``k`` of rows.
        """
        a, B = self.expansion(extended)
        C = self.C
        if np.isfinite(radius):
            upper = a + np.sqrt(np.einsum("ij,ij->i", B, B)) * radius + self._C_abs * radius**2
            keep = np.flatnonzero(upper >= -constants.MEMBERSHIP_TOL)
            a, B, C = a[keep], B[keep], C[keep]
        centre = extended[self.reference_index]

        def constraint(v: np.ndarray) -> np.ndarray:
            u = v - centre
            return -(a + B @ u + C @ self._q(u))

        def jacobian(v: np.ndarray) -> np.ndarray:
            u = v - centre
            return -(B + C @ self._dq(u))

        return constraint, jacobian, int(a.size)

    def optimality_gap(self, extended_at_v: np.ndarray, target: np.ndarray) -> float:
        """How much closer than ``v`` any point of ``{f <= 0}`` can be to ``target`` (module docstring).

        Parameters
        ----------
        extended_at_v : numpy.ndarray
            ``[z(x, v), 1]`` at the candidate ``v``.
        target : numpy.ndarray
            The nominal reference ``t``.

        Returns
        -------
        float
            ``gap >= 0`` in squared reference units, ``inf`` when no bound follows.
        """
        a, B = self.expansion(extended_at_v)  # at v itself: f_i(v) and grad f_i(v) (u = 0)
        v = extended_at_v[self.reference_index]
        active = np.flatnonzero(a >= -START_ACTIVE_TOL)
        step = 2.0 * (v - target)
        if active.size == 0:
            residual, weights = step, np.zeros(0)
        else:
            try:
                weights, _ = scipy.optimize.nnls(B[active].T, -step)
            except RuntimeError:  # its iteration limit: no multipliers, no bound
                return float("inf")
            residual = step + B[active].T @ weights
        strength = 1.0 - float(weights @ self.curvature_deficit[active]) if active.size else 1.0
        if not (strength > 0.0) or not np.all(np.isfinite(residual)):
            return float("inf")
        slack_term = float(weights @ np.maximum(-a[active], 0.0)) if active.size else 0.0
        return float(residual @ residual) / (4.0 * strength) + slack_term

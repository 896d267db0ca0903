"""A control-barrier-function safety filter (CBF-QP) on the reference of the paper's closed loop.

At each sample the filter solves, with OSQP, the QP

    min_v |v - v_nom|^2   subject to   psi_j(s, v) >= 0  for every barrier j,

each ``psi_j`` affine in ``v``, so the nominal reference is changed as little as possible. The
model is the continuous closed loop ``s' = F s + G v``
(:func:`refgov.quadrotor.closed_loop.plant_closed_loop`); the barriers use the design bounds.

**Tilt (relative degree 2 from v).** ``h = theta_lim - theta`` (and ``theta_lim + theta``, and
the same for ``phi``): ``h' = -q`` does not contain ``v``, ``h'' = -q' = -(F_q s + G_q v)``
does. The high-order barrier with linear class-K functions ``alpha_1 = alpha_2 = alpha`` is
``psi_1 = h' + alpha h``, ``psi_2 = psi_1' + alpha psi_1 = h'' + 2 alpha h' + alpha^2 h >= 0``.

**Thrusts (relative degree 0 from v, 1 with v held).** The torque commands contain ``v``
(Eqs. 19, 29), so each rotor thrust ``T_i(z)`` (Eq. 34) depends on ``v`` directly:
``h = T_hi - T_i(x, v)`` (and ``T_i - T_lo``). The filter imposes ``h' + alpha h >= 0`` with
``h'`` the derivative along the loop with ``v`` held, ``grad_x T_i(x) . (F s + G v)`` (affine in
``v``: the thrusts' quadratic terms ``theta v_x``, ``phi v_y`` are in the state only).

**What it guarantees, and what not.** In continuous time, with ``v`` a continuous signal and
every QP feasible, the HOCBF conditions make ``{psi_1 >= 0, h >= 0}`` forward invariant (Xiao and
Belta 2019); that needs ``psi_1 >= 0`` at the start, which the filter does not check. The loop
here is sampled at ``Ts`` with ``v`` held: the conditions hold at the sample instants only, and
nothing bounds ``h`` at the next sample (a continuous-time CBF sampled at 10 ms is no guarantee;
the flights measure what it keeps, ``docs/alternatives.md``). Thrust rows are evaluated at the
chosen ``v`` at the sample, so ``h >= -h'/alpha`` there, not ``h >= 0``. A QP OSQP reports
infeasible raises :class:`FilterInfeasibleError`: no reference meets the barriers, and the
flight stops there.
"""

from __future__ import annotations

import time

import numpy as np

from refgov.base import constants
from refgov.base.errors import ConfigError, SolverError
from refgov.core.governors.polynomial import GovernorStep
from refgov.quadrotor.closed_loop import plant_closed_loop
from refgov.base.validate import positive_number
from refgov.quadrotor.erg import V_IN_Z, X_IN_Z
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import design_angle_bounds, design_thrust_bounds, rotor_thrust_terms

__all__ = ["DEFAULT_CBF_ALPHA", "CbfPolicy", "FilterInfeasibleError", "barrier_rows"]

#: Default class-K gain alpha, 1/s.
DEFAULT_CBF_ALPHA: float = 20.0


class FilterInfeasibleError(SolverError):
    """The CBF-QP has no solution at a sample (OSQP reports it primal infeasible)."""


class _Barriers:
    """The affine rows ``A(s) v <= b(s)`` of every barrier (module docstring)."""

    def __init__(self, params: QuadrotorParameters, alpha: float) -> None:
        self.alpha = alpha
        F, G = plant_closed_loop(params)
        self.F, self.G = F, G
        theta_lim, phi_lim = design_angle_bounds(params)
        # (angle index, rate index, limit) in the plant state s = [x, y, v_x, theta, q, v_y, phi, p]
        self.angles = ((3, 4, theta_lim), (6, 7, phi_lim))
        self.t_const, Lz, products = rotor_thrust_terms(params)  # Eq. (34) is of degree 2
        self.bilinear: list[tuple[int, int, np.ndarray]] = []  # (s index i, s index j, coeffs)
        z_to_s = np.empty(8, dtype=int)
        z_to_s[X_IN_Z] = np.arange(2, 8)
        z_to_s[V_IN_Z] = -1
        for i, j, c in products:
            if z_to_s[i] < 0 or z_to_s[j] < 0:
                raise ConfigError("the CBF filter needs thrusts affine in the reference")
            self.bilinear.append((int(z_to_s[i]), int(z_to_s[j]), c))
        self.Lx = np.zeros((4, 8))  # on s
        self.Lx[:, 2:8] = Lz[:, X_IN_Z]
        self.Lv = Lz[:, V_IN_Z]
        self.t_lo, self.t_hi = design_thrust_bounds(params)

    def rows(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``A`` (12, 2), ``b`` (12,): tilt rows (4), then thrust upper (4) and lower (4) rows."""
        a, F, G = self.alpha, self.F, self.G
        A_rows, b_rows = [], []
        for angle, rate, lim in self.angles:
            drift = F[rate] @ s
            for sign in (1.0, -1.0):  # h = lim - sign * angle
                h, dh = lim - sign * s[angle], -sign * s[rate]
                # psi_2 = -sign (drift + G v) + 2 a dh + a^2 h >= 0
                A_rows.append(sign * G[rate])
                b_rows.append(-sign * drift + 2.0 * a * dh + a * a * h)
        grad = self.Lx.copy()  # grad_s T_i(s)
        quad = np.zeros(4)
        for i, j, c in self.bilinear:
            grad[:, i] += c * s[j]
            grad[:, j] += c * s[i]
            quad += c * s[i] * s[j]
        T_state = self.t_const + self.Lx @ s + quad  # T_i(x, v) = T_state + Lv v
        drift, gain = grad @ (F @ s), grad @ G  # T_i' = drift + gain v  (v held)
        # upper: (T_hi - T)' + a (T_hi - T) >= 0  <=>  (gain + a Lv) v <= a (T_hi - T_state) - drift
        A_rows += list(gain + a * self.Lv)
        b_rows += list(a * (self.t_hi - T_state) - drift)
        # lower: (T - T_lo)' + a (T - T_lo) >= 0
        A_rows += list(-(gain + a * self.Lv))
        b_rows += list(drift + a * (T_state - self.t_lo))
        return np.array(A_rows), np.array(b_rows)


def barrier_rows(params: QuadrotorParameters, s: np.ndarray, alpha: float = DEFAULT_CBF_ALPHA
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The filter's constraints ``A v <= b`` at plant state ``s`` (module docstring).

    Returns
    -------
    A : ndarray, shape (12, 2)
    b : ndarray, shape (12,)
        Rows: ``+theta, -theta, +phi, -phi`` (HOCBF of order 2), then the four thrusts' upper and
        the four lower rows.
    """
    return _Barriers(params, positive_number("'alpha'", alpha)).rows(np.asarray(s, dtype=float))


class CbfPolicy:
    """The CBF-QP filter as a :class:`refgov.flight.simulation.ReferencePolicy`.

    Parameters
    ----------
    params : QuadrotorParameters
    alpha : float
        Class-K gain of every barrier, 1/s (> 0).

    Attributes
    ----------
    label : str
        ``"cbf"``.
    initial_kappa, last_step_seconds
        As every policy.
    solved_steps : int
        Samples at which the nominal reference broke a barrier and the QP was solved.

    Notes
    -----
    When ``v_nom`` meets every row it is the QP's minimiser and is returned unchanged
    (``kappa = 1``) without calling OSQP; otherwise OSQP solves the QP (``kappa = 0``). A missing
    ``v_nom`` (a failed stream) is replaced by 0, bringing the drone to rest.

    Raises
    ------
    ConfigError
        For a non-positive ``alpha``.
    """

    label: str = "cbf"

    def __init__(self, params: QuadrotorParameters, *, alpha: float = DEFAULT_CBF_ALPHA) -> None:
        import osqp
        import scipy.sparse as sparse

        self.params = params
        self.alpha = positive_number("'alpha'", alpha)
        self._barriers = _Barriers(params, self.alpha)
        self._osqp = osqp
        m = 12
        # A dense (12, 2) pattern, kept even where an entry is 0 (OSQP updates values in place).
        self._pattern = sparse.csc_matrix(
            (np.ones(2 * m), np.tile(np.arange(m), 2), np.array([0, m, 2 * m])), shape=(m, 2))
        self._solver = osqp.OSQP()
        self._solver.setup(P=sparse.csc_matrix(2.0 * np.eye(2)), q=np.zeros(2), A=self._pattern,
                           l=np.full(m, -np.inf), u=np.zeros(m), verbose=False, eps_abs=constants.CBF_QP_TOL,
                           eps_rel=constants.CBF_QP_TOL, polishing=True, max_iter=20000)
        self.initial_kappa = 1.0
        self.last_step_seconds: float | None = None
        self.solved_steps = 0

    def _filter(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> tuple[np.ndarray, float]:
        if not np.all(np.isfinite(v_nom)):
            v_nom = np.zeros(2)
        A, b = self._barriers.rows(np.asarray(s, dtype=float))
        if np.all(A @ v_nom <= b):
            return np.array(v_nom, dtype=float), 1.0
        self.solved_steps += 1
        self._solver.update(q=-2.0 * v_nom, Ax=A.T.reshape(-1), u=b)
        result = self._solver.solve(raise_error=False)  # statuses handled below
        status = result.info.status_val
        solved = (self._osqp.SolverStatus.OSQP_SOLVED, self._osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        if status in (self._osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE,
                      self._osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE):
            worst = float(np.max(A @ v_nom - b))
            raise FilterInfeasibleError(
                f"the CBF-QP is infeasible at t = {t:.6g} s: no reference meets every barrier "
                f"(the nominal one misses by {worst:.3g})")
        if status not in solved or not np.all(np.isfinite(result.x)):
            raise FilterInfeasibleError(f"OSQP did not solve the CBF-QP at t = {t:.6g} s "
                                        f"({result.info.status})")
        return np.asarray(result.x, dtype=float).copy(), 0.0

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        """The filtered reference at the start.

        Raises
        ------
        FilterInfeasibleError
            When the QP has no solution.
        """
        start = time.perf_counter()
        self.solved_steps = 0
        v, self.initial_kappa = self._filter(t0, s0, np.asarray(v_nom0, dtype=float))
        self.last_step_seconds = time.perf_counter() - start
        return v

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> GovernorStep:
        """The filtered reference (``kappa`` 1 when ``v_nom`` passed unchanged).

        Raises
        ------
        FilterInfeasibleError
            When the QP has no solution.
        """
        start = time.perf_counter()
        v, kappa = self._filter(t, s, v_nom)
        self.last_step_seconds = time.perf_counter() - start
        return GovernorStep(v, kappa, True)


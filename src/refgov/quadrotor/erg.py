"""The explicit reference governor (ERG, Nicotra and Garone 2018) on the paper's closed loop, in
discrete time.

No online optimisation: the applied reference ``v`` is a state of the governor, moved at each
sample along a navigation field and scaled by a dynamic safety margin.

**Lyapunov function.** With ``v`` held, the non-reference design state
``x = [v_x, theta, q, v_y, phi, p]`` obeys the exact ZOH loop ``x+ = A x + B v`` (Eqs. 20, 31,
35; :func:`refgov.quadrotor.closed_loop.discretise_closed_loop`), whose equilibrium is
``x_v = X v``, ``X = (I - A)^-1 B``. ``P`` solves ``A^T P A - P = -Q``
(:func:`scipy.linalg.solve_discrete_lyapunov`, ``Q = I``), scaled so that ``Gamma(0) = 1``, and
``V(x, v) = (x - x_v)^T P (x - x_v)``. With ``v`` held, ``e = x - x_v`` obeys ``e+ = A e``, so
``V(x+, v) = V(x, v) - e^T Q e <= V(x, v)``: every sublevel set ``{V(., v) <= c}`` is invariant.

**Threshold Gamma(v)** (:meth:`ErgModel.threshold`): the largest ``c`` such that every ``x`` with
``V(x, v) <= c`` meets the design constraints with ``v`` applied (the design bounds:
:func:`refgov.quadrotor.thrust.design_thrust_bounds`, the angle and torque rows of
:func:`refgov.quadrotor.design.linear_constraint_rows`).

- A linear row ``c_x x + c_v v <= d``: the largest ``c_x x`` over ``V(x, v) <= c`` is
  ``c_x x_v + sqrt(c c_x P^-1 c_x^T)`` (at ``x_v + sqrt(c) P^-1 c_x^T / |c_x|_P^-1``), so
  ``Gamma_i = (d - c_x x_v - c_v v)^2 / (c_x P^-1 c_x^T)``.
- A rotor thrust ``T_i(x, v)`` (Eq. 34) is quadratic in ``x``: ``T_i(x_v + e) = T_i(x_v) + g^T e
  + e^T M_i e`` exactly, ``g = grad_x T_i(x_v, v)``, ``M_i`` the constant symmetric matrix of its
  ``theta v_x``, ``phi v_y`` terms. The bound is the **eigenvalue (S-lemma-free) bound**: on the
  ellipsoid ``e^T P e <= s^2`` write ``e = s P^-1/2 u``, ``|u| <= 1``; Cauchy-Schwarz gives
  ``g^T e <= s |P^-1/2 g|`` and ``e^T M_i e = s^2 u^T N u <= s^2 max(lambda_max(N), 0)`` with
  ``N = P^-1/2 M_i P^-1/2`` (the generalised eigenvalues of ``(M_i, P)``). So
  ``T_i <= T_i(x_v) + a s + b s^2`` with ``a = sqrt(g^T P^-1 g)``, ``b = max(lambda_max, 0)``,
  and the largest safe ``s`` is the positive root ``2 m / (a + sqrt(a^2 + 4 b m))`` of
  ``b s^2 + a s = m``, ``m = T_hi - T_i(x_v)``; the lower side uses ``-lambda_min``. The bound is
  sound (each term is bounded separately) and exact when the maximisers coincide.
  ``tests/quadrotor/test_erg.py`` checks it against brute-force samples of the ellipsoid.

``Gamma(v) = min_i s_i^2``; when the equilibrium itself breaks a row, ``Gamma(v) = -inf``.

**The update law** at sample ``k`` (measured ``x_k``, previous reference ``v_(k-1)``, nominal
``r_k``): ``Delta = kappa (Gamma(v_(k-1)) - V(x_k, v_(k-1)))`` and the navigation field
``rho = (r - v)/max(|r - v|, eta) + sum_j max((zeta - d_j)/(zeta - delta), 0) n_j``, with ``d_j``
the distance of ``v`` to the ``j``-th steady-state constraint (rows on ``z_v = [x_v, v]``,
the thrust rows linearised at ``v``) and ``n_j`` its inward normal. The candidate is
``v_k = v_(k-1) + Ts Delta rho`` (the attraction part clipped so that ``v`` never passes ``r``).

**Discrete-time safety (the step condition).** Let ``S = {(x, v): V(x, v) <= Gamma(v)}``. The
governor accepts the largest step fraction ``tau`` in ``{1, 1/2, ..., 2^-MAX_HALVINGS}`` such
that ``(x_k, v_(k-1) + tau Ts Delta rho)`` lies in ``S`` (condition C), else ``tau = 0``.
Claim: if ``(x_0, v_(-1))`` is in ``S``, every sample meets the constraints.
Proof by induction: suppose ``(x_k, v_(k-1))`` is in ``S``. Then ``tau = 0`` meets C, so some
``v_k`` with ``(x_k, v_k)`` in ``S`` is applied; by the definition of ``Gamma``, ``(x_k, v_k)``
meets the constraints. ``v_k`` is held over the interval, so ``V(x_(k+1), v_k) <= V(x_k, v_k) <=
Gamma(v_k)``: ``(x_(k+1), v_k)`` is in ``S``. The start finds ``v_(-1)`` in ``S`` (0, or the
measured velocity) or raises :class:`~refgov.base.errors.InfeasibleStartError`.

Limits: the guarantee is at the samples and on the design model (``x+ = A x + B v`` exactly).
Between samples ``V`` need not decrease (``P`` is a discrete-time Lyapunov matrix, not a
continuous one), so the inter-sample excess is measured, not proven; on the nonlinear plant the
model mismatch is not covered. The continuous ERG's ``v' = Delta rho`` is safe in discrete time
only for a ``kappa`` small enough that the forward-Euler step keeps ``(x_k, v_k)`` in ``S``;
condition C is that step-size bound, checked rather than assumed (a few threshold evaluations),
so any ``kappa`` is safe and a large one only costs halvings (counted in ``backtracked_steps``).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import scipy.linalg

from refgov.base import constants
from refgov.base.errors import ConfigError, InfeasibleStartError
from refgov.base.validate import positive_number
from refgov.core.governors.polynomial import GovernorStep
from refgov.quadrotor.closed_loop import discretise_closed_loop
from refgov.quadrotor.design import linear_constraint_rows
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import design_thrust_bounds, rotor_thrust_terms

__all__ = ["DEFAULT_ERG_ETA", "DEFAULT_ERG_KAPPA", "V_IN_Z", "X_IN_Z", "ErgModel", "ErgPolicy",
           "erg_model", "x_and_v_to_z"]

#: Default attraction smoothing radius eta, m/s.
DEFAULT_ERG_ETA: float = 0.05
#: Default gain kappa of the dynamic safety margin (Gamma(0) = 1), m/s^2.
DEFAULT_ERG_KAPPA: float = 100.0
#: Repulsion influence and static margins (zeta, delta) on the steady-state constraints, m/s.
ERG_ZETA: float = 0.3
ERG_DELTA: float = 0.05
#: Halvings of the step tried before the reference is held (condition C).
MAX_HALVINGS: int = 8

#: Positions in the design state z of x (6) and v (2).
X_IN_Z = np.array([0, 1, 2, 4, 5, 6])
V_IN_Z = np.array([3, 7])


def x_and_v_to_z(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``z = [v_x, theta, q, v_lon, v_y, phi, p, v_lat]`` from ``x`` (..., 6) and ``v`` (..., 2)."""
    x = np.asarray(x, dtype=float)
    v = np.asarray(v, dtype=float)
    z = np.empty(np.broadcast_shapes(x.shape[:-1], v.shape[:-1]) + (8,))
    z[..., X_IN_Z] = x
    z[..., V_IN_Z] = v
    return z


@dataclasses.dataclass(frozen=True)
class ErgModel:
    """Everything the ERG precomputes (module docstring for the meaning of each part).

    Attributes
    ----------
    A, B : ndarray, shapes (6, 6), (6, 2)
        ``x+ = A x + B v`` (ZOH over Ts).
    X : ndarray, shape (6, 2)
        Equilibrium map ``x_v = X v``.
    P, P_inv : ndarray, shape (6, 6)
        The Lyapunov matrix (scaled so that ``Gamma(0) = 1``) and its inverse.
    Cx, Cv, d : ndarray
        Linear rows ``Cx x + Cv v <= d`` (angles, torques), shapes (m, 6), (m, 2), (m,).
    t_const, Lx, Lv : ndarray
        Thrusts' affine parts ``T = t_const + Lx x + Lv v + x^T M x``, shapes (4,), (4, 6), (4, 2).
    M : ndarray, shape (4, 6, 6)
        Symmetric quadratic parts.
    b_up, b_down : ndarray, shape (4,)
        ``max(lambda_max(M_i, P), 0)`` and ``max(-lambda_min(M_i, P), 0)``.
    t_lo, t_hi : float
        The design thrust band, N.
    """

    A: np.ndarray
    B: np.ndarray
    X: np.ndarray
    P: np.ndarray
    P_inv: np.ndarray
    Cx: np.ndarray
    Cv: np.ndarray
    d: np.ndarray
    t_const: np.ndarray
    Lx: np.ndarray
    Lv: np.ndarray
    M: np.ndarray
    b_up: np.ndarray
    b_down: np.ndarray
    t_lo: float
    t_hi: float

    def thrusts(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``T_i(x, v)`` (..., 4), N (Eq. 34 split as in the attributes)."""
        x = np.asarray(x, dtype=float)
        quad = np.einsum("...j,ijk,...k->...i", x, self.M, x)
        return self.t_const + x @ self.Lx.T + np.asarray(v, dtype=float) @ self.Lv.T + quad

    def lyapunov(self, x: np.ndarray, v: np.ndarray) -> float:
        """``V(x, v) = (x - X v)^T P (x - X v)``."""
        e = np.asarray(x, dtype=float) - self.X @ np.asarray(v, dtype=float)
        return float(e @ self.P @ e)

    def threshold(self, v: np.ndarray) -> float:
        """``Gamma(v)``: the largest level of ``V(., v)`` inside the constraints (-inf when the
        equilibrium of ``v`` breaks one); module docstring."""
        v = np.asarray(v, dtype=float)
        xv = self.X @ v
        # linear rows: (d - c.z_v)^2 / (c_x P^-1 c_x)
        slack = self.d - self.Cx @ xv - self.Cv @ v
        if np.any(slack < 0.0):
            return -math.inf
        s_lin = slack / np.sqrt(np.einsum("ij,jk,ik->i", self.Cx, self.P_inv, self.Cx))
        # thrust rows: the eigenvalue bound over the ellipsoid
        T = self.thrusts(xv, v)
        up, down = self.t_hi - T, T - self.t_lo
        if np.any(up < 0.0) or np.any(down < 0.0):
            return -math.inf
        g = self.Lx + 2.0 * np.einsum("ijk,k->ij", self.M, xv)
        a = np.sqrt(np.einsum("ij,jk,ik->i", g, self.P_inv, g))
        s_up = 2.0 * up / (a + np.sqrt(a * a + 4.0 * self.b_up * up))
        s_down = 2.0 * down / (a + np.sqrt(a * a + 4.0 * self.b_down * down))
        s = min(float(np.min(s_lin)), float(np.min(s_up)), float(np.min(s_down)))
        return s * s * (1.0 - constants.ERG_GAMMA_SHRINK)

    def in_safe_set(self, x: np.ndarray, v: np.ndarray) -> bool:
        """Condition C: ``V(x, v) <= Gamma(v)``."""
        gamma = self.threshold(v)
        return gamma >= 0.0 and self.lyapunov(x, v) <= gamma

    def repulsion(self, v: np.ndarray, zeta: float = ERG_ZETA, delta: float = ERG_DELTA) -> np.ndarray:
        """The navigation field's repulsion from the steady-state constraints (module docstring)."""
        v = np.asarray(v, dtype=float)
        rows = self.Cx @ self.X + self.Cv  # linear rows on the equilibrium: rows @ v <= d
        slack = self.d - rows @ v
        xv = self.X @ v
        T = self.thrusts(xv, v)
        # gradient in v of T_i(X v, v): Lx X + Lv + 2 (M_i X v)^T X
        grad = self.Lx @ self.X + self.Lv + 2.0 * np.einsum("ijk,k,jl->il", self.M, xv, self.X)
        normals = np.vstack([rows, grad, -grad])
        slacks = np.concatenate([slack, self.t_hi - T, T - self.t_lo])
        norms = np.linalg.norm(normals, axis=1)
        keep = norms > 0.0
        dist = slacks[keep] / norms[keep]
        weight = np.maximum((zeta - dist) / (zeta - delta), 0.0)
        return -(weight / norms[keep]) @ normals[keep]


def erg_model(params: QuadrotorParameters, Q: np.ndarray | None = None) -> ErgModel:
    """The :class:`ErgModel` of a vehicle (module docstring).

    Raises
    ------
    ConfigError
        When the equilibrium of ``v = 0`` is not strictly inside the constraints.
    """
    Ad_lon, Bd_lon, Ad_lat, Bd_lat = discretise_closed_loop(params)
    A = scipy.linalg.block_diag(Ad_lon, Ad_lat)
    B = np.zeros((6, 2))
    B[:3, 0], B[3:, 1] = Bd_lon[:, 0], Bd_lat[:, 0]
    X = np.linalg.solve(np.eye(6) - A, B)
    P = scipy.linalg.solve_discrete_lyapunov(A.T, np.eye(6) if Q is None else np.asarray(Q, dtype=float))  # A^T P A - P = -Q
    P = 0.5 * (P + P.T)
    H, h = linear_constraint_rows(params)
    t_const, Lz, products = rotor_thrust_terms(params)  # Eq. (34) is of degree 2
    Mz = np.zeros((4, 8, 8))
    for i, j, c in products:
        Mz[:, i, j] += 0.5 * c
        Mz[:, j, i] += 0.5 * c
    if np.any(Mz[:, :, V_IN_Z] != 0.0):
        raise ConfigError("the ERG needs thrusts affine in the reference")
    M = Mz[:, X_IN_Z][:, :, X_IN_Z]
    lo, hi = design_thrust_bounds(params)

    def build(P: np.ndarray) -> ErgModel:
        P_inv = np.linalg.inv(P)
        eig = [scipy.linalg.eigh(M[i], P, eigvals_only=True) for i in range(4)]
        return ErgModel(
            A=A, B=B, X=X, P=P, P_inv=0.5 * (P_inv + P_inv.T), Cx=H[:, X_IN_Z], Cv=H[:, V_IN_Z],
            d=np.asarray(h, dtype=float), t_const=t_const, Lx=Lz[:, X_IN_Z], Lv=Lz[:, V_IN_Z],
            M=M, b_up=np.array([max(float(e[-1]), 0.0) for e in eig]),
            b_down=np.array([max(-float(e[0]), 0.0) for e in eig]), t_lo=float(lo), t_hi=float(hi))

    raw = build(P)
    gamma0 = raw.threshold(np.zeros(2))
    if not gamma0 > 0.0:
        raise ConfigError("the ERG needs hover strictly inside the constraints")
    return build(P / gamma0)


class ErgPolicy:
    """The discrete-time ERG as a :class:`refgov.flight.simulation.ReferencePolicy`.

    Parameters
    ----------
    params : QuadrotorParameters
    eta : float
        Attraction smoothing radius, m/s (> 0).
    kappa : float
        Gain of ``Delta = kappa (Gamma - V)``, m/s^2 (> 0; ``Gamma(0) = 1``).
    model : ErgModel, optional
        Precomputed :func:`erg_model` of ``params``.

    Attributes
    ----------
    label : str
        ``"erg"``.
    initial_kappa : float
        The step fraction taken at sample 0.
    last_step_seconds : float or None
    backtracked_steps : int
        Samples at which the full step broke condition C and was halved.
    held_steps : int
        Samples at which every tried fraction broke C and ``v`` was held.

    Notes
    -----
    The ``kappa`` reported each sample is the step fraction ``tau`` (1: the full explicit step).

    Raises
    ------
    ConfigError
        For a non-positive ``eta`` or ``kappa``.
    """

    label: str = "erg"

    def __init__(self, params: QuadrotorParameters, *, eta: float = DEFAULT_ERG_ETA,
                 kappa: float = DEFAULT_ERG_KAPPA, model: ErgModel | None = None) -> None:
        self.params = params
        self.eta = positive_number("'eta'", eta)
        self.kappa = positive_number("the ERG's 'kappa'", kappa)
        self.model = erg_model(params) if model is None else model
        self.initial_kappa = 1.0
        self.last_step_seconds: float | None = None
        self.backtracked_steps = 0
        self.held_steps = 0
        self._v = np.zeros(2)

    def _update(self, x: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, float]:
        m = self.model
        v = self._v
        if not np.all(np.isfinite(r)):
            r = np.zeros(2)  # a failed reference stream: bring the drone to rest
        gamma = m.threshold(v)
        delta = self.kappa * max(gamma - m.lyapunov(x, v), 0.0)
        diff = r - v
        dist = float(np.hypot(diff[0], diff[1]))
        attraction = min(self.params.Ts * delta / max(dist, self.eta), 1.0) * diff
        step = attraction + self.params.Ts * delta * m.repulsion(v)
        tau = 1.0
        for halving in range(MAX_HALVINGS + 1):
            candidate = v + tau * step
            if m.in_safe_set(x, candidate):
                if halving:
                    self.backtracked_steps += 1
                return candidate, tau
            tau *= 0.5
        self.held_steps += 1
        return v.copy(), 0.0

    def reset(self, t0: float, s0: np.ndarray, v_nom0: np.ndarray) -> np.ndarray:
        """Find ``v_(-1)`` in the safe set (0, else the measured velocity), then step once.

        Raises
        ------
        InfeasibleStartError
            When neither start lies in the safe set.
        """
        del t0
        start = time.perf_counter()
        s0 = np.asarray(s0, dtype=float)
        x = s0[2:8]
        self.backtracked_steps = self.held_steps = 0
        for v in (np.zeros(2), np.array([s0[2], s0[5]])):
            if self.model.in_safe_set(x, v):
                self._v = v
                break
        else:
            raise InfeasibleStartError("the ERG finds no reference whose safe level set holds the "
                                       "start state")
        self._v, self.initial_kappa = self._update(x, np.asarray(v_nom0, dtype=float))
        self.last_step_seconds = time.perf_counter() - start
        return self._v.copy()

    def step(self, t: float, s: np.ndarray, v_nom: np.ndarray) -> GovernorStep:
        """One update of the law (module docstring); always admissible by condition C."""
        del t
        start = time.perf_counter()
        self._v, tau = self._update(s[2:8], v_nom)
        self.last_step_seconds = time.perf_counter() - start
        return GovernorStep(self._v.copy(), tau, True)

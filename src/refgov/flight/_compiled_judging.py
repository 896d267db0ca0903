"""Compiled judging of a flight between samples (numba): the largest envelope excess, one pass.

Imported only by :mod:`refgov.flight.compiled` (``refgov[fast]``), which reads every array from the
library's own sources and hands it in. The readable reference is :mod:`refgov.flight.metrics` on
:meth:`refgov.flight.simulation.SimulationResult.intersample`: the dense states and thrusts as
(N, n_sub, ...) arrays, then :func:`refgov.quadrotor.thrust.envelope_excess` and ``np.max``. These
kernels give that maximum without the arrays, and agree with it to round-off (the order of the
sums differs; tests/campaign/test_judging.py).

- :func:`design_intersample_excess`: the design plant. At fraction ``j`` of interval ``k`` the
  design state ``z`` and the angles are linear in ``(s_k, u_k)`` (the exact zero-order-hold
  transition, :meth:`refgov.flight.plants.design.DesignPlant.transition`, then
  :func:`refgov.quadrotor.model.design_state`); then the commanded wrench (the polynomial of
  :func:`refgov.quadrotor.control.wrench_polynomial`, plus the wind's collective term), the rotor
  thrusts of Eq. (34), ``T = M_eff^{-1} [m c, tau1, tau2, tau3]``, and the envelope excess.
  Intervals are taken :data:`BLOCK` at a time, so every inner loop runs over many points.
- :func:`max_envelope_excess`: the envelope excess over states and thrusts already at hand (the
  compiled nonlinear flight keeps its dense output).

The envelope excess at a point is :func:`~refgov.quadrotor.thrust.envelope_excess`'s
``max(-T_i, T_i - T_max, |theta| - theta_max, |phi| - phi_max)``, and ``acos(cos(theta)
cos(phi)) - tilt_max`` when ``tilt_max`` is finite (``inf``: no tilt limit); a NaN state or input makes the
maximum NaN, as ``np.max`` does.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Hold intervals judged together in :func:`design_intersample_excess` (the scratch arrays hold
#: ``BLOCK * n_sub`` points each; 128 measured fastest here, 64 and 256 within 10 %).
BLOCK = 128


@njit(cache=True, inline="always")
def _max(a: float, b: float) -> float:
    """``np.maximum(a, b)``: NaN when either is."""
    return a if a > b or a != a else b


@njit(cache=True, inline="always")
def _angle_excess(theta: float, phi: float, theta_max: float, phi_max: float, tilt_max: float) -> float:
    """The angle part of the envelope excess: the box, and the tilt when ``tilt_max`` is finite."""
    e = _max(abs(theta) - theta_max, abs(phi) - phi_max)
    if tilt_max < np.inf:
        c = min(1.0, max(-1.0, math.cos(theta) * math.cos(phi)))
        e = _max(e, math.acos(c) - tilt_max)
    return e


@njit(cache=True)
def design_intersample_excess(L, S, U, C, factor_start, factor_var, factor_power, Minv,
                              wind_out, wind_q, o_theta, o_phi, T_max, theta_max, phi_max,
                              tilt_max):
    """Largest envelope excess at the fractions ``j`` of every hold interval ``k`` of a design flight.

    Parameters
    ----------
    L : ndarray, shape (8 + n_u, n_out, n_sub)
        ``y_o(t_k + f_j Ts) = sum_b L[b, o, j] [s_k, u_k]_b``: the outputs at the fractions, the
        design state ``z`` first (``o = 0 .. 7``) and then any state the judging needs besides.
    S : ndarray, shape (N, 8)
        States at the samples.
    U : ndarray, shape (N, n_u)
        Held inputs: ``[v_k]`` in still air, ``[v_k, w_k]`` in a wind.
    C : ndarray, shape (4, K)
        Wrench polynomial coefficients, rows ``[m c, tau1, tau2, tau3]``, over ``K`` monomials of
        ``z`` (zero coefficients are skipped: they add nothing).
    factor_start, factor_var, factor_power : ndarray of int
        Monomial ``m`` is the product of ``z[factor_var[f]] ** factor_power[f]`` over ``f`` in
        ``factor_start[m] .. factor_start[m + 1] - 1`` (its nonzero exponents only, as
        :func:`refgov.core.polynomials.evaluate_polynomial` multiplies them).
    Minv : ndarray, shape (4, 4)
        ``M_eff^{-1}`` (Eq. 32), so that ``T = Minv @ wrench`` is Eq. (34).
    wind_out : ndarray of int, shape (n_w,)
        Outputs the wind's collective term is linear in (none in still air).
    wind_q : ndarray, shape (n_w, N)
        Their coefficients per interval: the term is ``sum_w wind_q[w, k] y_{wind_out[w]}``, N.
    o_theta, o_phi : int
        Outputs that are pitch and roll.
    T_max, theta_max, phi_max, tilt_max : float
        The true envelope (N, rad, rad, rad; ``tilt_max = inf`` without a tilt limit).

    Returns
    -------
    float
        The maximum over ``k`` and ``j`` of the envelope excess (negative inside).
    """
    N = S.shape[0]
    ST = np.ascontiguousarray(S.T)
    UT = np.ascontiguousarray(U.T)
    single = single_coordinates(factor_start, factor_var, factor_power)
    scratch = block_scratch(L.shape[1], L.shape[2], C.shape[1])
    best = -np.inf
    for k0 in range(0, N, BLOCK):
        nb = min(BLOCK, N - k0)
        best = _max(best, judge_block(L, ST, UT, k0, nb, wind_q, k0, C, single, factor_start,
                                      factor_var, factor_power, Minv, wind_out, o_theta, o_phi,
                                      T_max, theta_max, phi_max, tilt_max, scratch))
    return best


@njit(cache=True)
def single_coordinates(factor_start, factor_var, factor_power):
    """For each monomial, the coordinate it is when it is one coordinate ``z_i`` to the first
    power (read from ``Z[i]`` in :func:`judge_block`), else -1 (its own row of terms)."""
    K = factor_start.shape[0] - 1
    single = np.full(K, -1, dtype=np.int64)
    for m in range(K):
        f = factor_start[m]
        if factor_start[m + 1] - f == 1 and factor_power[f] == 1:
            single[m] = factor_var[f]
    return single


@njit(cache=True)
def block_scratch(n_out, n_sub, K):
    """The scratch arrays of :func:`judge_block` for ``BLOCK`` intervals: ``(Z, terms, wrench,
    T, E)``."""
    P = n_sub * BLOCK
    return np.zeros((n_out, P)), np.empty((K, P)), np.empty((4, P)), np.empty((4, P)), np.empty(P)


@njit(cache=True)
def judge_block(L, ST, UT, col0, nb, wind_q, k0, C, single, factor_start, factor_var,
                factor_power, Minv, wind_out, o_theta, o_phi, T_max, theta_max, phi_max,
                tilt_max, scratch):
    """Largest envelope excess over ``nb <= BLOCK`` hold intervals (:func:`design_intersample_excess`'s
    block): intervals ``k0 .. k0 + nb - 1``, their states and inputs in columns ``col0 ..`` of
    ``ST`` (8, .) and ``UT`` (n_u, .), their wind coefficients ``wind_q[:, k0 ..]``.

    Every point is computed on its own, in the same order of operations whatever the block, so
    the maximum has the same bits however the intervals are grouped (the compiled design loop
    judges each block as it completes it).
    """
    n_u = UT.shape[0]
    n_out, n_sub = L.shape[1], L.shape[2]
    K = C.shape[1]
    B = BLOCK
    P = n_sub * B  # points of a block, at p = j * B + (k - k0)
    Z, terms, wrench, T, E = scratch  # a short block computes stale points too, never reads them
    for o in range(n_out):
        for j in range(n_sub):
            y = Z[o, j * B: j * B + nb]
            y[:] = 0.0
            for b in range(8):
                c = L[b, o, j]
                x = ST[b, col0: col0 + nb]
                for i in range(nb):
                    y[i] += c * x[i]
            for b in range(n_u):
                c = L[8 + b, o, j]
                x = UT[b, col0: col0 + nb]
                for i in range(nb):
                    y[i] += c * x[i]
    for m in range(K):
        if single[m] >= 0:
            continue
        t = terms[m]
        t[:] = 1.0
        for f in range(factor_start[m], factor_start[m + 1]):
            z = Z[factor_var[f]]
            power = factor_power[f]
            if power == 1:
                for p in range(P):
                    t[p] *= z[p]
            else:
                for p in range(P):
                    t[p] *= z[p] ** power
    for r in range(4):
        w = wrench[r]
        w[:] = 0.0
        for m in range(K):
            c = C[r, m]
            if c != 0.0:
                t = Z[single[m]] if single[m] >= 0 else terms[m]
                for p in range(P):
                    w[p] += c * t[p]
    w = wrench[0]
    for n in range(wind_out.shape[0]):
        y = Z[wind_out[n]]
        for j in range(n_sub):
            for i in range(nb):
                w[j * B + i] += wind_q[n, k0 + i] * y[j * B + i]
    for r in range(4):
        t = T[r]
        t[:] = 0.0
        for c in range(4):
            a = Minv[r, c]
            if a != 0.0:
                w = wrench[c]
                for p in range(P):
                    t[p] += a * w[p]
    theta, phi = Z[o_theta], Z[o_phi]
    for p in range(P):
        E[p] = _angle_excess(theta[p], phi[p], theta_max, phi_max, tilt_max)
    for r in range(4):
        t = T[r]
        for p in range(P):
            E[p] = _max(_max(E[p], -t[p]), t[p] - T_max)
    best = -np.inf
    for j in range(n_sub):
        for i in range(nb):
            best = _max(best, E[j * B + i])
    return best


@njit(cache=True)
def max_envelope_excess(states, thrusts, i_theta, i_phi, T_max, theta_max, phi_max, tilt_max):
    """``np.max(envelope_excess(params, thrusts, states[..., i_theta], states[..., i_phi]))``.

    Parameters
    ----------
    states : ndarray, shape (N, n_sub, n)
    thrusts : ndarray, shape (N, n_sub, 4)
        Rotor thrusts, N.
    i_theta, i_phi : int
        Positions of pitch and roll in a state.
    T_max, theta_max, phi_max, tilt_max : float
        The true envelope (N, rad, rad, rad; ``tilt_max = inf`` without a tilt limit).

    Returns
    -------
    float
    """
    best = -np.inf
    for k in range(states.shape[0]):
        for j in range(states.shape[1]):
            e = _angle_excess(states[k, j, i_theta], states[k, j, i_phi], theta_max, phi_max, tilt_max)
            for r in range(4):
                e = _max(_max(e, -thrusts[k, j, r]), thrusts[k, j, r] - T_max)
            best = _max(best, e)
    return best


@njit(cache=True)
def design_sample_thrusts(S, U, sources, C, factor_start, factor_var, factor_power, Minv,
                          wind_out, wind_q, T):
    """Rotor thrusts of Eq. (34) at the samples of a design flight, into ``T`` (N, 4).

    What :func:`refgov.quadrotor.thrust.rotor_thrusts` gives on ``(S, V, W)`` (to round-off:
    ``M_eff^{-1}`` is applied as a product here, a solve there), without its (N, K) temporaries.
    The outputs at sample ``k`` are ``y_o = [s_k, v_k][sources[o]]`` (the design state ``z``
    first); ``C``, the factor lists, ``Minv``, ``wind_out`` and ``wind_q`` are those of
    :func:`design_intersample_excess` (``U``: ``[v_k]`` or ``[v_k, w_k]``; only ``v_k`` is read).
    """
    N = S.shape[0]
    n_out = sources.shape[0]
    K = C.shape[1]
    y = np.empty(n_out)
    wrench = np.empty(4)
    for k in range(N):
        for o in range(n_out):
            i = sources[o]
            y[o] = S[k, i] if i < 8 else U[k, i - 8]
        for r in range(4):
            wrench[r] = 0.0
        for m in range(K):
            term = 1.0
            for f in range(factor_start[m], factor_start[m + 1]):
                power = factor_power[f]
                z = y[factor_var[f]]
                term *= z if power == 1 else z ** power
            for r in range(4):
                c = C[r, m]
                if c != 0.0:
                    wrench[r] += c * term
        for n in range(wind_out.shape[0]):
            wrench[0] += wind_q[n, k] * y[wind_out[n]]
        for r in range(4):
            total = 0.0
            for c in range(4):
                total += Minv[r, c] * wrench[c]
            T[k, r] = total

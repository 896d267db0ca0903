"""Compiled flight loops (numba): the design plant and the nonlinear rigid body at a fixed step.

Imported only by :mod:`refgov.flight.compiled`, which prepares every array from the library's own
objects (the closed loop's transition, the controller's polynomial, the mixing matrix, the
governor's compiled step and its slack cache) and turns the logs into a
:class:`refgov.flight.simulation.SimulationResult`. Nothing here writes an equation that the library
does not already hold somewhere as data, except the rigid body's right-hand side, which is
:meth:`refgov.flight.plants.nonlinear.NonlinearPlant.rhs` term by term (a test checks the two agree) and
the inner loop's altitude and yaw laws around the wrench polynomial
(:meth:`refgov.flight.plants.nonlinear.InnerLoop.wrench`, also checked).

The governor's step is :func:`refgov.core.governors._numba_kernels.grouped_step` itself, called from
the loops (numba compiles the call; nothing is copied), or, when the loops are handed ``c_step``
(the ``refgov_step`` of a float64 C export, a ctypes function), that C function, called through
its pointer with no Python in between.

Layouts: engine state ``s = [x, y, v_x, theta, q, v_y, phi, p]``; native state ``X = [x, y, z,
v_x, v_y, v_z, phi, theta, psi, p, q, r]``; design state ``z = [v_x, theta, q, v_lon, v_y, phi,
p, v_lat]``.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from numba import njit

from refgov.core.governors import _numba_kernels
from refgov.core.governors._numba_kernels import grouped_step
from refgov.flight import _compiled_judging
from refgov.flight._compiled_judging import BLOCK, _max, block_scratch, judge_block

#: Status codes returned by the loops.
STATUS_OK = 0
STATUS_TIPPED_OVER = 1
STATUS_NOT_FINITE = 2

# Positions of the engine state in the native state.
_ENGINE_FROM_NATIVE = (0, 1, 3, 7, 10, 4, 6, 9)


@njit(cache=True)
def _governed_reference(c_step, arrays, cache, settings, stats, s, v_prev, v_nom, x, v_out,
                        kappa_out):
    """One governor step at engine state ``s``: the kernel on ``x = s[2:8]``, or the C export's
    ``refgov_step(x, v_prev, v_nom, v, &kappa)`` when ``c_step`` is given (None: numba's)."""
    for i in range(6):
        x[i] = s[2 + i]
    if c_step is not None:
        admissible = c_step(x.ctypes, v_prev.ctypes, v_nom.ctypes, v_out.ctypes, kappa_out.ctypes)
        return kappa_out[0], admissible != 0
    return grouped_step(arrays[11], arrays[12], arrays[13], x, v_prev, v_nom, v_out, stats)


@njit(cache=True)
def _nominal(Gs, ff_k, s, out):
    """``v_nom = Gs s + ff_k``: Eqs. (22), (30) divided by k1 (``Gs`` already divided).

    ``np.dot`` is the BLAS product NumPy's ``@`` uses, so the Python loop's numbers come out
    bit for bit; the product is written into ``out`` (no array allocated per sample).
    """
    np.dot(Gs, s, out)
    for i in range(out.size):
        out[i] += ff_k[i]


@njit(cache=True)
def _reference_at(k, governed, c_step, arrays, cache, settings, stats, Gs, ff, s, v, v_nom, x,
                  v_out, kappa_out, V, Vn, K):
    """Sample ``k`` of either loop: the nominal reference at state ``s``, then ``v`` from the
    governor (``governed``) or ``v = v_nom``; logs ``V[k]``, ``Vn[k]``, ``K[k]`` (sample 0 keeps the
    caller's reset). Returns 1 when the governor found even kappa = 0 inadmissible, else 0."""
    inadmissible = 0
    if k > 0:
        _nominal(Gs, ff[k], s, v_nom)
        Vn[k, 0] = v_nom[0]
        Vn[k, 1] = v_nom[1]
        if governed:
            kappa, admissible = _governed_reference(c_step, arrays, cache, settings, stats, s, v,
                                                    v_nom, x, v_out, kappa_out)
            v[0] = v_out[0]
            v[1] = v_out[1]
            if not admissible:
                inadmissible = 1
            K[k] = kappa
        else:
            v[0] = v_nom[0]
            v[1] = v_nom[1]
            K[k] = 1.0
    V[k, 0] = v[0]
    V[k, 1] = v[1]
    return inadmissible


@njit(cache=True)
def design_loop(Phi, Gamma, wind, Gs, ff, s0, v0, governed, c_step, arrays, cache, settings, stats,
                S, V, Vn, K, judging, wind_q, o_angles, envelope):
    """Fly the design plant ``s+ = Phi s + Gamma [v, w_k]`` for ``N = S.shape[0]`` samples, and
    judge it between samples as it goes.

    ``v0`` is the reference applied at sample 0 (the policy's reset, done by the caller) and
    ``Vn[0]`` its nominal reference (also the caller's); ``K[0]`` is set by the caller. With
    ``governed`` the governor's compiled step (``c_step``, else the numba kernel on ``arrays``,
    ``cache``, ``settings``) gives ``v_k`` for ``k >= 1``, else ``v_k = v_nom``.
    ``wind`` (N, 2) is the wind held over each sample (ignored when ``Gamma`` has 2 columns).

    Every :data:`BLOCK` intervals, the states and inputs just flown are judged by
    :func:`refgov.flight._compiled_judging.judge_block` (the arithmetic of
    ``design_intersample_excess``, so the same number): ``judging = (L, C, single,
    factor_start, factor_var, factor_power, Minv, wind_out)``, ``wind_q`` its wind coefficients,
    ``o_angles = (o_theta, o_phi)``, ``envelope = (T_max, theta_max, phi_max, tilt_max)``.
    Returns ``(s_end, inadmissible steps, largest envelope excess between samples)``.
    """
    N = S.shape[0]
    n_inputs = Gamma.shape[1]
    s = s0.copy()
    v = v0.copy()
    v_nom = np.empty(2)
    v_out = np.empty(2)
    kappa_out = np.empty(1)
    x = np.empty(6)
    u = np.zeros(n_inputs)
    free = np.empty(8)
    forced = np.empty(8)
    inadmissible = 0
    L, C, single, factor_start, factor_var, factor_power, Minv, wind_out = judging
    scratch = block_scratch(L.shape[1], L.shape[2], C.shape[1])
    ST = np.empty((8, BLOCK))  # the block's states and inputs, one row per coordinate
    UT = np.empty((n_inputs, BLOCK))
    excess = -np.inf
    # int64, never the literal 0: numba compiles a callee once per argument type it meets,
    # literals and the types seen while it infers the loop's included; judge_block then has
    # one specialisation, the one design_intersample_excess calls too
    first_column = np.int64(0)
    k0 = np.int64(0)
    for k in range(N):
        for i in range(8):
            S[k, i] = s[i]
        inadmissible += _reference_at(k, governed, c_step, arrays, cache, settings, stats, Gs, ff,
                                      s, v, v_nom, x, v_out, kappa_out, V, Vn, K)
        u[0] = v[0]
        u[1] = v[1]
        if n_inputs == 4:
            u[2] = wind[k, 0]
            u[3] = wind[k, 1]
        for i in range(8):
            ST[i, k - k0] = s[i]
        for i in range(n_inputs):
            UT[i, k - k0] = u[i]
        if k - k0 == BLOCK - 1 or k == N - 1:
            excess = _max(excess, judge_block(
                L, ST, UT, first_column, k - k0 + 1, wind_q, k0, C, single, factor_start, factor_var,
                factor_power, Minv, wind_out, o_angles[0], o_angles[1], envelope[0], envelope[1],
                envelope[2], envelope[3], scratch))
            k0 = k + 1
        # DesignPlant.advance: Phi @ s + Gamma @ u, with the same BLAS products (into buffers)
        np.dot(Phi, s, free)
        np.dot(Gamma, u, forced)
        for i in range(8):
            s[i] = free[i] + forced[i]
    return s, inadmissible, excess


# ------------------------------------------------------------------------------ rigid body
@njit(cache=True)
def _rotation(phi, theta, psi, R):
    """``R = Rz(psi) Ry(theta) Rx(phi)`` into ``R`` (3, 3) (as ``nonlinear._rotation_zyx``)."""
    _rotation_from(math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta),
                   math.sin(psi), math.cos(psi), R)


@njit(cache=True)
def _rotation_from(sf, cf, st, ct, sp, cp, R):
    """The rotation of :func:`_rotation` from the sines and cosines of phi, theta, psi."""
    R[0, 0] = cp * ct
    R[0, 1] = cp * st * sf - sp * cf
    R[0, 2] = cp * st * cf + sp * sf
    R[1, 0] = sp * ct
    R[1, 1] = sp * st * sf + cp * cf
    R[1, 2] = sp * st * cf - cp * sf
    R[2, 0] = -st
    R[2, 1] = ct * sf
    R[2, 2] = ct * cf


@njit(cache=True)
def rigid_body_rhs(X, W, wx, wy, body, A, B, R, out):
    """``dX/dt`` of the rigid body under the applied wrench ``W = M_eff T`` (4,), into ``out``.

    ``body = [m, g, d_x, d_y, J_xx, J_yy, J_zz]``; drag and aerodynamic torques on ``v - w``.
    The same terms, in the same order, as :meth:`NonlinearPlant.rhs`.
    """
    m, g, d_x, d_y = body[0], body[1], body[2], body[3]
    Jx, Jy, Jz = body[4], body[5], body[6]
    vx, vy, vz = X[3], X[4], X[5]
    phi, theta, psi = X[6], X[7], X[8]
    pr, q, r = X[9], X[10], X[11]
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    _rotation_from(sf, cf, st, ct, math.sin(psi), math.cos(psi), R)
    ax_, ay_ = vx - wx, vy - wy
    vb0 = R[0, 0] * ax_ + R[1, 0] * ay_ + R[2, 0] * vz
    vb1 = R[0, 1] * ax_ + R[1, 1] * ay_ + R[2, 1] * vz
    vb2 = R[0, 2] * ax_ + R[1, 2] * ay_ + R[2, 2] * vz
    db0, db1 = d_x * vb0, d_y * vb1
    cm = W[0] / m
    out[0] = vx
    out[1] = vy
    out[2] = vz
    out[3] = cm * R[0, 2] - (R[0, 0] * db0 + R[0, 1] * db1)
    out[4] = cm * R[1, 2] - (R[1, 0] * db0 + R[1, 1] * db1)
    out[5] = -g + cm * R[2, 2] - (R[2, 0] * db0 + R[2, 1] * db1)
    e0 = W[1] - (A[0, 0] * vb0 + A[0, 1] * vb1 + A[0, 2] * vb2) - (B[0, 0] * pr + B[0, 1] * q + B[0, 2] * r)
    e1 = W[2] - (A[1, 0] * vb0 + A[1, 1] * vb1 + A[1, 2] * vb2) - (B[1, 0] * pr + B[1, 1] * q + B[1, 2] * r)
    e2 = W[3] - (A[2, 0] * vb0 + A[2, 1] * vb1 + A[2, 2] * vb2) - (B[2, 0] * pr + B[2, 1] * q + B[2, 2] * r)
    tt = st / ct
    out[6] = pr + (q * sf + r * cf) * tt
    out[7] = q * cf - r * sf
    out[8] = (q * sf + r * cf) / ct
    out[9] = (e0 - (q * r * (Jz - Jy))) / Jx
    out[10] = (e1 - (r * pr * (Jx - Jz))) / Jy
    out[11] = (e2 - (pr * q * (Jy - Jx))) / Jz


@njit(cache=True)
def inner_wrench(X, v, C, exponents, loop, body, R, z, out):
    """``[m c, tau1, tau2, tau3]`` of the inner loop at native state ``X``, into ``out``.

    ``C`` (4, K) are the coefficients of :func:`refgov.quadrotor.control.wrench_polynomial` over
    the monomials ``exponents`` (K, 8) of the design state (Eqs. 10, 11, 19, 29); around it the
    altitude and yaw loops of :meth:`InnerLoop.wrench`. ``loop = [thrust_law (0 tilt-compensated,
    1 eq10), rate_feedback (0 body, 1 euler), z_ref, k_z, k_vz, k_psi, k_r]``.
    """
    m, g, d_x, d_y, Jz = body[0], body[1], body[2], body[3], body[6]
    vx, vy, vz = X[3], X[4], X[5]
    phi, theta, psi = X[6], X[7], X[8]
    pr, q, r = X[9], X[10], X[11]
    if loop[1] == 1.0:  # feed back the Euler rates phi', theta'
        sf_, cf_ = math.sin(phi), math.cos(phi)
        pr, q = pr + (q * sf_ + r * cf_) * math.tan(theta), q * cf_ - r * sf_
    # the measured design state
    z[0], z[1], z[2], z[3] = vx, theta, q, v[0]
    z[4], z[5], z[6], z[7] = vy, phi, pr, v[1]
    W0 = 0.0
    W1 = 0.0
    W2 = 0.0
    W3 = 0.0
    for k in range(exponents.shape[0]):
        mono = 1.0
        for j in range(8):
            e = exponents[k, j]
            for _ in range(e):
                mono *= z[j]
        W0 += C[0, k] * mono
        W1 += C[1, k] * mono
        W2 += C[2, k] * mono
        W3 += C[3, k] * mono
    tau3 = W3 + Jz * (-loop[5] * psi - loop[6] * r)
    a_z = loop[3] * (loop[2] - X[2]) - loop[4] * vz
    if loop[0] == 1.0:
        c = W0 / m + a_z
    else:
        _rotation(phi, theta, psi, R)
        vb0 = R[0, 0] * vx + R[1, 0] * vy + R[2, 0] * vz
        vb1 = R[0, 1] * vx + R[1, 1] * vy + R[2, 1] * vz
        drag_z = R[2, 0] * d_x * vb0 + R[2, 1] * d_y * vb1
        c = (g + drag_z + a_z) / max(R[2, 2], 1e-3)
    out[0] = m * c
    out[1] = W1
    out[2] = W2
    out[3] = tau3


@njit(cache=True)
def _matvec4(M, x, out):
    for i in range(4):
        acc = 0.0
        for j in range(4):
            acc += M[i, j] * x[j]
        out[i] = acc


@njit(cache=True)
def nonlinear_loop(Gs, ff, X0, v0, governed, c_step, arrays, cache, settings, stats,
                   C, exponents, loop, body, A, B, M, Minv, T_max,
                   Ts, n_inner, n_rk, wind, with_wind, dense_step, dense_theta, dense_piece,
                   S, V, Vn, K, Xn, T_cmd, T_app, dense_S, dense_T):
    """Fly the nonlinear rigid body with the inner loop sampled ``n_inner`` times per ``Ts``.

    Each inner piece holds the applied rotor thrusts (commanded ``Minv W`` clipped to
    ``[0, T_max]``) and is integrated by ``n_rk`` classic Runge-Kutta steps of ``h = Ts /
    (n_inner n_rk)``. ``wind`` holds the wind at every half step (index ``2 n`` at the start of
    global step ``n``), when ``with_wind``. Dense output: at the ``j``-th point of every interval
    the state is the cubic Hermite interpolant on RK step ``dense_step[j]`` (of the interval) at
    fraction ``dense_theta[j]``, with the thrust commanded on piece ``dense_piece[j]``. The end
    derivative computed for a dense point is the next step's ``k1`` when that step is in the
    same piece (the same state, thrust and wind point: the same bits, one evaluation fewer).

    ``v0``, ``Vn[0]`` and ``K[0]`` come from the caller (the policy's reset). Returns
    ``(X_end, inadmissible steps, samples flown, status)``.
    """
    N = S.shape[0]
    h = Ts / (n_inner * n_rk)
    X = X0.copy()
    Y = np.empty(12)
    k1 = np.empty(12)
    k2 = np.empty(12)
    k3 = np.empty(12)
    k4 = np.empty(12)
    f_end = np.empty(12)
    R = np.empty((3, 3))
    z = np.empty(8)
    Wc = np.empty(4)
    Tc = np.empty(4)
    Ta = np.empty(4)
    Wa = np.empty(4)
    held = np.empty((n_inner, 4))
    s = np.empty(8)
    v = v0.copy()
    v_nom = np.empty(2)
    v_out = np.empty(2)
    kappa_out = np.empty(1)
    x = np.empty(6)
    n_sub = dense_step.shape[0]
    inadmissible = 0
    wx = 0.0
    wy = 0.0
    for k in range(N):
        for i in range(8):
            s[i] = X[_ENGINE_FROM_NATIVE[i]]
            S[k, i] = s[i]
        for i in range(12):
            Xn[k, i] = X[i]
        inadmissible += _reference_at(k, governed, c_step, arrays, cache, settings, stats, Gs, ff,
                                      s, v, v_nom, x, v_out, kappa_out, V, Vn, K)
        j_dense = 0
        for piece in range(n_inner):
            inner_wrench(X, v, C, exponents, loop, body, R, z, Wc)
            _matvec4(Minv, Wc, Tc)
            for i in range(4):
                Ta[i] = min(max(Tc[i], 0.0), T_max)
                held[piece, i] = Tc[i]
            if piece == 0:
                for i in range(4):
                    T_cmd[k, i] = Tc[i]
                    T_app[k, i] = Ta[i]
            _matvec4(M, Ta, Wa)  # Eq. (32): the applied wrench
            have_k1 = False  # k1 = f(X) known already: the last step's f_end, same X, Wa, wind
            for step in range(n_rk):
                n = (k * n_inner + piece) * n_rk + step  # global RK step
                local = piece * n_rk + step              # RK step within the interval
                if with_wind:
                    wx, wy = wind[2 * n, 0], wind[2 * n, 1]
                if have_k1:
                    for i in range(12):
                        k1[i] = f_end[i]
                    have_k1 = False
                else:
                    rigid_body_rhs(X, Wa, wx, wy, body, A, B, R, k1)
                for i in range(12):
                    Y[i] = X[i] + 0.5 * h * k1[i]
                if with_wind:
                    wx, wy = wind[2 * n + 1, 0], wind[2 * n + 1, 1]
                rigid_body_rhs(Y, Wa, wx, wy, body, A, B, R, k2)
                for i in range(12):
                    Y[i] = X[i] + 0.5 * h * k2[i]
                rigid_body_rhs(Y, Wa, wx, wy, body, A, B, R, k3)
                for i in range(12):
                    Y[i] = X[i] + h * k3[i]
                if with_wind:
                    wx, wy = wind[2 * n + 2, 0], wind[2 * n + 2, 1]
                rigid_body_rhs(Y, Wa, wx, wy, body, A, B, R, k4)
                for i in range(12):
                    Y[i] = X[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                # dense points on this step: cubic Hermite between (X, k1) and (Y, f(Y))
                if j_dense < n_sub and dense_step[j_dense] == local:
                    rigid_body_rhs(Y, Wa, wx, wy, body, A, B, R, f_end)
                    have_k1 = True  # (wind[2 n + 2] is the next step's wind[2 (n + 1)])
                    while j_dense < n_sub and dense_step[j_dense] == local:
                        th = dense_theta[j_dense]
                        h00 = (1.0 + 2.0 * th) * (1.0 - th) * (1.0 - th)
                        h10 = th * (1.0 - th) * (1.0 - th)
                        h01 = th * th * (3.0 - 2.0 * th)
                        h11 = th * th * (th - 1.0)
                        for i in range(8):
                            c = _ENGINE_FROM_NATIVE[i]
                            dense_S[k, j_dense, i] = (h00 * X[c] + h10 * h * k1[c]
                                                      + h01 * Y[c] + h11 * h * f_end[c])
                        j_dense += 1
                for i in range(12):
                    X[i] = Y[i]
        for j in range(n_sub):
            for i in range(4):
                dense_T[k, j, i] = held[dense_piece[j], i]
        finite = True
        for i in range(12):
            if not math.isfinite(X[i]):
                finite = False
        if not finite:
            return X, inadmissible, k + 1, STATUS_NOT_FINITE
        if abs(X[7]) >= math.pi / 2 - 1e-3 or abs(X[6]) >= math.pi / 2 - 1e-3:
            return X, inadmissible, k + 1, STATUS_TIPPED_OVER
    return X, inadmissible, N, STATUS_OK


def _bind_caches_to_the_governor_kernel() -> None:
    """Key the on-disk numba cache of these loops on the governor kernel's source too.

    Numba stamps a cached function with its own file only, but the loops here compile
    :func:`grouped_step` from another file into their own machine code: after a change there,
    a cached loop would still run the old step. Each dispatcher's stamp becomes (its own stamp,
    a digest of both files), so a change to either recompiles. If numba's cache layout is not
    the one expected, the disk cache is turned off for the loops (compiled once per process).
    """
    from numba.core.caching import NullCache

    digest = hashlib.sha256(
        Path(_numba_kernels.__file__).read_bytes() + Path(_compiled_judging.__file__).read_bytes()
        + Path(__file__).read_bytes()
    ).hexdigest()
    for dispatcher in (_governed_reference, design_loop, nonlinear_loop):
        cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
        if cache_file is not None and hasattr(cache_file, "_source_stamp"):
            cache_file._source_stamp = (cache_file._source_stamp, digest)
        else:  # pragma: no cover - another numba version
            dispatcher._cache = NullCache()


_bind_caches_to_the_governor_kernel()

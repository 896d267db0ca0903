"""Compiled flight of the rigid body flown by the tilt loop (numba), continuous or sampled.

Imported only by :mod:`refgov.flight.compiled`. The law is
:class:`refgov.quadrotor.tilt_loop.TiltLaw` term by term (a test checks the two agree), evaluated at
every Runge-Kutta stage (the continuous loop, :mod:`refgov.quadrotor.tilt_mismatch`), or at the
inner samples with its rotor commands held (:mod:`refgov.quadrotor.sampled_loop`, as
:class:`refgov.flight.plants.nonlinear.NonlinearPlant` with ``inner_rate_hz``). The rigid body,
the governor's step and the sample bookkeeping are those of :mod:`refgov.flight._compiled_kernels`,
called, not copied.

The governor sees the tilt coordinates ``[x, y, v_x, t_x, t_x', v_y, -t_y, -t_y']``; the logged
states ``S`` and the dense output are the engine state in Euler angles and body rates, which
the envelope is judged on (as :class:`refgov.flight.plants.nonlinear.NonlinearPlant` reports).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from numba import njit

from refgov.core.governors import _numba_kernels
from refgov.flight import _compiled_kernels
from refgov.flight._compiled_kernels import (
    _ENGINE_FROM_NATIVE, STATUS_NOT_FINITE, STATUS_OK, STATUS_TIPPED_OVER, _matvec4, _reference_at,
    _rotation, rigid_body_rhs,
)


@njit(cache=True)
def tilt_state(X, R, s):
    """The tilt design state ``[x, y, v_x, t_x, t_x', v_y, -t_y, -t_y']`` of ``X`` into ``s``;
    leaves ``R`` the rotation of ``X``. Returns ``(t_x, t_y, t_x', t_y', n_z, n_z')``."""
    _rotation(X[6], X[7], X[8], R)
    pr, q = X[9], X[10]
    nz = R[2, 2]
    ndx = R[0, 0] * q - R[0, 1] * pr
    ndy = R[1, 0] * q - R[1, 1] * pr
    ndz = R[2, 0] * q - R[2, 1] * pr
    tx, ty = R[0, 2] / nz, R[1, 2] / nz
    tdx, tdy = (ndx - tx * ndz) / nz, (ndy - ty * ndz) / nz
    s[0], s[1], s[2], s[3], s[4] = X[0], X[1], X[3], tx, tdx
    s[5], s[6], s[7] = X[4], -ty, -tdy
    return tx, ty, tdx, tdy, nz, ndz


@njit(cache=True)
def tilt_wrench(X, v, C, exponents, loop, body, R, s, z, out):
    """``[m c, tau1, tau2, tau3]`` of :meth:`refgov.quadrotor.tilt_loop.TiltLaw.wrench` into ``out``.

    ``loop = [z_ref, k_z, k_vz, k_psi, k_r]``; ``C``, ``exponents`` the wrench polynomial.
    """
    m, g, d_x, d_y = body[0], body[1], body[2], body[3]
    Jx, Jy, Jz = body[4], body[5], body[6]
    tx, ty, tdx, tdy, nz, ndz = tilt_state(X, R, s)
    vx, vy, vz = X[3], X[4], X[5]
    psi, pr, q, r = X[8], X[9], X[10], X[11]
    z[0], z[1], z[2], z[3] = vx, tx, tdx, v[0]
    z[4], z[5], z[6], z[7] = vy, -ty, -tdy, v[1]
    W1 = 0.0
    W2 = 0.0
    for k in range(exponents.shape[0]):
        mono = 1.0
        for j in range(8):
            for _ in range(exponents[k, j]):
                mono *= z[j]
        W1 += C[1, k] * mono
        W2 += C[2, k] * mono
    u_lat, u_lon = W1 / Jx, W2 / Jy
    # b = n_z t'' + 2 n_z' t' - P R (Omega x (q, -p, 0)),  G = P [R e1, -R e2]
    wa0, wa1, wa2 = r * pr, r * q, -(pr * pr + q * q)
    Rw0 = R[0, 0] * wa0 + R[0, 1] * wa1 + R[0, 2] * wa2
    Rw1 = R[1, 0] * wa0 + R[1, 1] * wa1 + R[1, 2] * wa2
    Rw2 = R[2, 0] * wa0 + R[2, 1] * wa1 + R[2, 2] * wa2
    b0 = nz * u_lon + 2.0 * ndz * tdx - (Rw0 - tx * Rw2)
    b1 = nz * (-u_lat) + 2.0 * ndz * tdy - (Rw1 - ty * Rw2)
    g11, g12 = R[0, 0] - tx * R[2, 0], -(R[0, 1] - tx * R[2, 1])
    g21, g22 = R[1, 0] - ty * R[2, 0], -(R[1, 1] - ty * R[2, 1])
    det = g11 * g22 - g12 * g21
    q_dot = (g22 * b0 - g12 * b1) / det
    p_dot = (-g21 * b0 + g11 * b1) / det
    out[1] = Jx * p_dot + q * r * (Jz - Jy)
    out[2] = Jy * q_dot + r * pr * (Jx - Jz)
    out[3] = Jz * (-loop[3] * psi - loop[4] * r) + pr * q * (Jy - Jx)
    a_z = loop[1] * (loop[0] - X[2]) - loop[2] * vz
    vb0 = R[0, 0] * vx + R[1, 0] * vy + R[2, 0] * vz
    vb1 = R[0, 1] * vx + R[1, 1] * vy + R[2, 1] * vz
    drag_z = R[2, 0] * d_x * vb0 + R[2, 1] * d_y * vb1
    out[0] = m * (g + drag_z + a_z) / max(R[2, 2], 1e-3)


@njit(cache=True)
def _applied(X, v, C, exponents, loop, body, M, Minv, T_max, R, s, z, Wc, Tc, Wa):
    """The applied wrench ``M clip(Minv W(X), 0, T_max)`` into ``Wa``; ``Tc`` the commanded thrusts."""
    tilt_wrench(X, v, C, exponents, loop, body, R, s, z, Wc)
    _matvec4(Minv, Wc, Tc)
    Ta0 = min(max(Tc[0], 0.0), T_max)
    Ta1 = min(max(Tc[1], 0.0), T_max)
    Ta2 = min(max(Tc[2], 0.0), T_max)
    Ta3 = min(max(Tc[3], 0.0), T_max)
    for i in range(4):
        Wa[i] = M[i, 0] * Ta0 + M[i, 1] * Ta1 + M[i, 2] * Ta2 + M[i, 3] * Ta3


@njit(cache=True)
def tilt_loop(Gs, ff, X0, v0, governed, c_step, arrays, cache, settings, stats,
              C, exponents, loop, body, A, B, M, Minv, T_max, Ts, n_rk, hold_steps, wind, with_wind,
              dense_step, dense_theta, S, G, V, Vn, K, Xn, T_cmd, T_app, dense_S, dense_T):
    """Fly the rigid body with the tilt loop evaluated at every RK4 stage (``n_rk`` steps per ``Ts``),
    or, with ``hold_steps > 0``, sampled at the start of every ``hold_steps`` RK steps and its
    rotor commands held in between (the dense output then reports the held command).

    Sample ``k``: ``S[k]`` the Euler engine state, ``G[k]`` the tilt state the governor sees,
    ``T_cmd[k]``/``T_app[k]`` the commanded/applied thrusts there. Dense point ``j``: the cubic
    Hermite interpolant of the full native state on RK step ``dense_step[j]`` at fraction
    ``dense_theta[j]``, and the thrusts commanded at that state. ``wind`` as in
    :func:`refgov.flight._compiled_kernels.nonlinear_loop`. Returns ``(X_end, inadmissible, flown,
    status)``.
    """
    N = S.shape[0]
    h = Ts / n_rk
    X = X0.copy()
    Y = np.empty(12)
    Xd = np.empty(12)
    k1 = np.empty(12)
    k2 = np.empty(12)
    k3 = np.empty(12)
    k4 = np.empty(12)
    f_end = np.empty(12)
    R = np.empty((3, 3))
    z = np.empty(8)
    s = np.empty(8)
    sd = np.empty(8)
    Wc = np.empty(4)
    Tc = np.empty(4)
    Wa = np.empty(4)
    Th = np.empty(4)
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
            S[k, i] = X[_ENGINE_FROM_NATIVE[i]]
        for i in range(12):
            Xn[k, i] = X[i]
        tilt_state(X, R, s)
        for i in range(8):
            G[k, i] = s[i]
        inadmissible += _reference_at(k, governed, c_step, arrays, cache, settings, stats, Gs, ff,
                                      s, v, v_nom, x, v_out, kappa_out, V, Vn, K)
        _applied(X, v, C, exponents, loop, body, M, Minv, T_max, R, sd, z, Wc, Tc, Wa)
        for i in range(4):
            T_cmd[k, i] = Tc[i]
            T_app[k, i] = min(max(Tc[i], 0.0), T_max)
        j_dense = 0
        held = hold_steps > 0
        for step in range(n_rk):
            n = k * n_rk + step
            if with_wind:
                wx, wy = wind[2 * n, 0], wind[2 * n, 1]
            if not held or step % hold_steps == 0:  # sampled: the law at the inner sample, held
                _applied(X, v, C, exponents, loop, body, M, Minv, T_max, R, sd, z, Wc, Tc, Wa)
                for i in range(4):
                    Th[i] = Tc[i]
            rigid_body_rhs(X, Wa, wx, wy, body, A, B, R, k1)
            for i in range(12):
                Y[i] = X[i] + 0.5 * h * k1[i]
            if with_wind:
                wx, wy = wind[2 * n + 1, 0], wind[2 * n + 1, 1]
            if not held:
                _applied(Y, v, C, exponents, loop, body, M, Minv, T_max, R, sd, z, Wc, Tc, Wa)
            rigid_body_rhs(Y, Wa, wx, wy, body, A, B, R, k2)
            for i in range(12):
                Y[i] = X[i] + 0.5 * h * k2[i]
            if not held:
                _applied(Y, v, C, exponents, loop, body, M, Minv, T_max, R, sd, z, Wc, Tc, Wa)
            rigid_body_rhs(Y, Wa, wx, wy, body, A, B, R, k3)
            for i in range(12):
                Y[i] = X[i] + h * k3[i]
            if with_wind:
                wx, wy = wind[2 * n + 2, 0], wind[2 * n + 2, 1]
            if not held:
                _applied(Y, v, C, exponents, loop, body, M, Minv, T_max, R, sd, z, Wc, Tc, Wa)
            rigid_body_rhs(Y, Wa, wx, wy, body, A, B, R, k4)
            for i in range(12):
                Y[i] = X[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            if j_dense < n_sub and dense_step[j_dense] == step:
                if not held:
                    _applied(Y, v, C, exponents, loop, body, M, Minv, T_max, R, sd, z, Wc, Tc, Wa)
                rigid_body_rhs(Y, Wa, wx, wy, body, A, B, R, f_end)
                while j_dense < n_sub and dense_step[j_dense] == step:
                    th = dense_theta[j_dense]
                    h00 = (1.0 + 2.0 * th) * (1.0 - th) * (1.0 - th)
                    h10 = th * (1.0 - th) * (1.0 - th)
                    h01 = th * th * (3.0 - 2.0 * th)
                    h11 = th * th * (th - 1.0)
                    for i in range(12):
                        Xd[i] = h00 * X[i] + h10 * h * k1[i] + h01 * Y[i] + h11 * h * f_end[i]
                    for i in range(8):
                        dense_S[k, j_dense, i] = Xd[_ENGINE_FROM_NATIVE[i]]
                    if held:
                        for i in range(4):
                            dense_T[k, j_dense, i] = Th[i]
                    else:
                        tilt_wrench(Xd, v, C, exponents, loop, body, R, sd, z, Wc)
                        _matvec4(Minv, Wc, Tc)
                        for i in range(4):
                            dense_T[k, j_dense, i] = Tc[i]
                    j_dense += 1
            for i in range(12):
                X[i] = Y[i]
        finite = True
        for i in range(12):
            if not math.isfinite(X[i]):
                finite = False
        if not finite:
            return X, inadmissible, k + 1, STATUS_NOT_FINITE
        if abs(X[7]) >= math.pi / 2 - 1e-3 or abs(X[6]) >= math.pi / 2 - 1e-3:
            return X, inadmissible, k + 1, STATUS_TIPPED_OVER
    return X, inadmissible, N, STATUS_OK


def _bind_caches() -> None:
    """Key the on-disk numba cache of this loop on every file it compiles in (as
    :mod:`refgov.flight._compiled_kernels` does for its loops)."""
    from numba.core.caching import NullCache

    digest = hashlib.sha256(
        Path(_numba_kernels.__file__).read_bytes() + Path(_compiled_kernels.__file__).read_bytes()
        + Path(__file__).read_bytes()
    ).hexdigest()
    for dispatcher in (tilt_state, tilt_wrench, _applied, tilt_loop):
        cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
        if cache_file is not None and hasattr(cache_file, "_source_stamp"):
            cache_file._source_stamp = (cache_file._source_stamp, digest)
        else:  # pragma: no cover - another numba version
            dispatcher._cache = NullCache()


_bind_caches()

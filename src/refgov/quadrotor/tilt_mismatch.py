"""What the design model leaves out of the rigid body flown by the tilt loop, bounded over a region.

The counterpart of :mod:`refgov.quadrotor.mismatch` for :class:`refgov.quadrotor.tilt_loop.TiltLaw`
(continuous inner loop, ``A = B = 0``). In the tilt coordinates ``z = [v_x, t_x, t_x', v_lon,
v_y, -t_y, -t_y', v_lat]`` the law makes ``t'' = (u_lon, -u_lat)`` exactly, so:

- **angle and rate channels: no residual** (exact linearisation);
- **velocity channels**: ``v_x' - (g t_x - d_x (v_x - w_x)) = t_x ((K v)_z + a_z) - (K v)_x +
  d_x v_x + (K w)_x - d_x w_x`` with ``K = R D R^T`` (and likewise for ``y``): no ``g`` term at
  all; the yaw enters only through ``K``. Affine in ``v``, ``w`` and ``a_z``, each bounded by the
  region, with interval coefficients over the attitude cells;
- **rotor thrusts**: the commanded thrust ``T_i = M^-1[i,0] m c + M^-1[i,1] tau_1 + M^-1[i,2]
  tau_2 + M^-1[i,3] tau_3`` against Eq. (34) written in ``z``:

  * collective: ``c = (g + (K v)_z + a_z) / n_z``, ``1/n_z = sqrt(1 + s)``, ``s = t_x^2 + t_y^2``,
    so ``c - c_(34) - g s / 2 = g (sqrt(1 + s) - 1 - s/2) + a_z / n_z + (K v)_z / n_z + d_x t_x
    v_x + d_y t_y v_y`` (Eq. 10's drag terms in ``z``), with ``sqrt(1 + s) - 1 - s/2`` in
    ``[-s^2/8, 0]``. The ``g s / 2`` part is kept exactly, as the squares ``m g (z_1^2 +
    z_5^2) / 2`` times ``M^-1[i, 0]`` in the thrust rows;
  * torques: ``(q', p') = G^-1 (n_z (u_lon, -u_lat) + f)`` with ``f`` quadratic in the rates, so
    ``tau_2 - J_yy u_lon`` and ``tau_1 - J_xx u_lat`` are ``(alpha, beta)``-multiples of
    ``(u_lon, u_lat)`` -- ``alpha_i``, ``beta_i`` in intervals over the cells, entered as the four
    vertex rows (a row is linear in them) -- plus ``G^-1 f`` and the gyroscopic terms, bounded in
    magnitude; the yaw torque ``tau_3 = J_zz r' + p q (J_yy - J_xx)`` by :func:`yaw_torque_bound`.

**The region** is the one the robust sets keep: Euler ``|theta| <= theta_max``, ``|phi| <=
phi_max`` (the tilt polygon keeps them for every yaw within ``psi_bar``), ``|(p, q)|_2 <=
omega`` (the rate disc: the gnomonic map's singular values are ``1/n_z, 1/n_z^2 >= 1``, so
``|(p, q)|_2 <= |t'|_2``), ``|v_x|, |v_y| <= V``, ``|w| <= wbar``, and the yaw and altitude
states from their loops (:func:`refgov.quadrotor.mismatch.yaw_altitude_bounds`, with the tilt
loop's yaw gains; the law cancels the yaw's gyroscopic input, which that bound still counts).
Everything is computed by interval arithmetic (:mod:`refgov.core.intervals`), so the bounds are
derived, not fitted; ``tests/quadrotor/test_tilt_mismatch.py`` checks sampled residuals against
them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from refgov.core.interval_jets import Jet
from refgov.core.intervals import Interval
from refgov.quadrotor.mismatch import (
    ANGLE_PIECES, InnerLoopGains, MismatchRegion, _cells, l1_norms, yaw_altitude_bounds,
)
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.thrust import mixing_matrix

__all__ = ["TiltBounds", "body_accel_bound", "torque_accel_bound", "held_jerk_rate", "held_torque_drift", "tilt_bounds", "yaw_torque_bound"]


@dataclasses.dataclass(frozen=True)
class TiltBounds:
    """The tilt loop's mismatch bounds over a region (:func:`tilt_bounds`).

    Attributes
    ----------
    region : MismatchRegion
        The region, with ``psi``, ``r``, ``v_z``, ``a_z`` from their loops.
    vx, vy : float
        Bounds of the velocity channels' residuals (beyond the wind's ``d w``), m/s^2.
    collective : (float, float)
        Interval of ``c - c_(34) - g s / 2``, m/s^2.
    alpha, beta : ndarray, shape (4, 2)
        Per rotor, the interval of its thrust's coefficient of ``u_lon`` and of ``u_lat`` beyond
        Eq. (34)'s, N per rad/s^2.
    additive : ndarray, shape (4,)
        Per rotor, the bound of the rate-quadratic and gyroscopic torques' share, N.
    yaw_accel : float
        ``sup |r'|``, rad/s^2.
    eta_up, eta_down : ndarray, shape (4,)
        Per rotor, how far the commanded thrust may exceed (fall short of) the thrust row's
        polynomial with the vertex terms, N.
    """

    region: MismatchRegion
    vx: float
    vy: float
    collective: tuple[float, float]
    alpha: np.ndarray
    beta: np.ndarray
    additive: np.ndarray
    yaw_accel: float
    eta_up: np.ndarray
    eta_down: np.ndarray


def _inverse_2x2(a: Interval, b: Interval, c: Interval, d: Interval) -> tuple[Interval, ...]:
    det = a * d - b * c
    return d / det, -(b / det), -(c / det), a / det


def tilt_bounds(params: QuadrotorParameters, omega: float, wind: tuple[float, float],
                speeds: tuple[float, float], gains: InnerLoopGains,
                widen: float = 1.0 + 1e-6, pieces: int = ANGLE_PIECES,
                extra_inputs: tuple[float, float] = (0.0, 0.0)) -> TiltBounds:
    """Bound the tilt loop's residuals over the region (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
    omega : float
        The rate disc's radius, rad/s.
    wind : (float, float)
        ``|w_x|, |w_y|`` bounds, m/s.
    speeds : (float, float)
        ``|v_x|, |v_y|`` bounds, m/s.
    gains : InnerLoopGains
        The altitude and yaw gains of the loop.
    widen : float
        Relative widening of the angle and rate limits (the exit argument of
        :mod:`refgov.quadrotor.robust` needs the bounds on a neighbourhood of the kept region).
    pieces : int
        Cells per attitude angle.
    extra_inputs : (float, float)
        Bounds of further inputs into ``r'`` and ``v_z'`` (a sampled inner loop's,
        :func:`refgov.quadrotor.sampled_loop.sampled_loop_bounds`): they widen the yaw and
        altitude bounds, ``sup |r'|``, and ``a_z`` in the velocity and collective terms.

    Returns
    -------
    TiltBounds
    """
    p = params
    region = MismatchRegion(theta=p.theta_max * widen, phi=p.phi_max * widen, rate=omega * widen,
                            coning=omega * math.sin(p.phi_max) * widen, vx=float(speeds[0]),
                            vy=float(speeds[1]), wind=(float(wind[0]), float(wind[1])))
    region = yaw_altitude_bounds(p, gains, region, extra_inputs)
    if extra_inputs[1] > 0.0:  # a sampled collective: v_z' - (K w)_z = a_z + e_z (sampled_loop)
        region = dataclasses.replace(region, az=region.az + float(extra_inputs[1]))
    cells = _cell_kinematics(region, pieces)
    b1, b2, nz, tx, ty = cells.b1, cells.b2, cells.nz, cells.tx, cells.ty

    def K(a: int, b: int) -> Interval:
        return p.d_x * (b1[a] * b1[b]) + p.d_y * (b2[a] * b2[b])

    V = (region.vx, region.vy, region.vz)
    Wd = (region.wind[0], region.wind[1], 0.0)

    def affine(coefs: list, bound: tuple) -> np.ndarray:
        return sum(c.magnitude() * b for c, b in zip(coefs, bound))

    e = lambda i, j: 1.0 if i == j else 0.0  # noqa: E731
    Kz, Kx, Ky = ([K(a, j) for j in range(3)] for a in (2, 0, 1))
    vx_res = (tx.magnitude() * region.az + affine([tx * Kz[j] - Kx[j] + p.d_x * e(0, j) for j in range(3)], V)
              + affine([Kx[j] - p.d_x * e(0, j) for j in range(3)], Wd))
    vy_res = (ty.magnitude() * region.az + affine([ty * Kz[j] - Ky[j] + p.d_y * e(1, j) for j in range(3)], V)
              + affine([Ky[j] - p.d_y * e(1, j) for j in range(3)], Wd))
    # Collective: sqrt(1 + s) in [1 + s/2 - s^2/8, 1 + s/2].
    inv_nz = Interval.point(1.0) / nz
    s_max = float(np.max((tx.square() + ty.square()).hi))
    extra = float(np.max(inv_nz.magnitude() * region.az + affine(
        [Kz[0] * inv_nz + p.d_x * tx, Kz[1] * inv_nz + p.d_y * ty, Kz[2] * inv_nz], V)))
    c_lo, c_hi = -p.g * s_max * s_max / 8.0 - extra, extra
    # Torques: G = P [R e1, -R e2], (q', p') = G^-1 (n_z (u_lon, -u_lat) + f).
    i11, i12, i21, i22 = cells.inverse
    Minv = np.linalg.inv(mixing_matrix(p))
    alpha = np.zeros((4, 2))
    beta = np.zeros((4, 2))
    for i in range(4):
        a_i = Minv[i, 1] * p.J_xx * (nz * i21) + Minv[i, 2] * p.J_yy * (nz * i11 - 1.0)
        b_i = Minv[i, 1] * p.J_xx * (-(nz * i22) - 1.0) + Minv[i, 2] * p.J_yy * (-(nz * i12))
        alpha[i] = [float(np.min(a_i.lo)), float(np.max(a_i.hi))]
        beta[i] = [float(np.min(b_i.lo)), float(np.max(b_i.hi))]
    # f = 2 n_z' t' - P R (Omega x (q, -p, 0)), |p|, |q| <= omega, |r| <= r_bar.
    Pq, Pp, Rr = cells.q, cells.p, cells.r
    qf, pf = i11 * cells.fx + i12 * cells.fy, i21 * cells.fx + i22 * cells.fy
    gyro1 = (Pq * Rr) * (p.J_zz - p.J_yy)
    gyro2 = (Rr * Pp) * (p.J_xx - p.J_zz)
    additive = np.array([float(np.max((Minv[i, 1] * (p.J_xx * pf + gyro1)
                                       + Minv[i, 2] * (p.J_yy * qf + gyro2)).magnitude()))
                         for i in range(4)])
    # Yaw: r' = -k_psi psi - k_r r, bounded by its L1 gain from u_1 (psi' = r + u_1).
    g_acc = _yaw_accel_gain(gains)
    kappa = max(1.0 / math.cos(region.theta) - 1.0, 1.0 - math.cos(region.phi))
    u1 = min(region.coning, region.rate * math.sin(region.phi)) / math.cos(region.theta) + kappa * region.r
    yaw_accel = g_acc * u1 + _yaw_input_gain(gains) * float(extra_inputs[0])
    tau3 = yaw_torque_bound(p, yaw_accel, region.rate)
    up = np.array([max(Minv[i, 0] * p.m * c_hi, Minv[i, 0] * p.m * c_lo) + additive[i]
                   + abs(Minv[i, 3]) * tau3 for i in range(4)])
    down = np.array([max(-Minv[i, 0] * p.m * c_lo, -Minv[i, 0] * p.m * c_hi) + additive[i]
                     + abs(Minv[i, 3]) * tau3 for i in range(4)])
    return TiltBounds(region, float(np.max(vx_res)), float(np.max(vy_res)), (c_lo, c_hi), alpha,
                      beta, additive, float(yaw_accel), np.maximum(up, 0.0), np.maximum(down, 0.0))


@dataclasses.dataclass(frozen=True)
class _CellKinematics:
    """Interval enclosures over the attitude cells (and the rate box) shared by the bounds."""

    R: list
    b1: tuple
    b2: tuple
    nz: Interval
    tx: Interval
    ty: Interval
    inverse: tuple  # G^-1 entries (i11, i12, i21, i22)
    p: Interval
    q: Interval
    r: Interval
    fx: Interval  # f = 2 n_z' t' - P R (Omega x (q, -p, 0)), the rate-quadratic part of G (q', p')
    fy: Interval


def _cell_kinematics(region: MismatchRegion, pieces: int) -> _CellKinematics:
    """``R``, ``n_z``, ``t``, ``G^-1`` and ``f`` per attitude cell, ``|p|, |q| <= rate``, ``|r| <= r``."""
    th, ph, ps = _cells(region, pieces)
    return _kinematics(th, ph, ps, Interval.symmetric(region.rate), Interval.symmetric(region.rate),
                       Interval.symmetric(region.r))


def _kinematics(th: Any, ph: Any, ps: Any, Pp: Any, Pq: Any, Rr: Any) -> _CellKinematics:
    """:func:`_cell_kinematics` of given Euler angles and body rates: intervals, or jets
    (:mod:`refgov.core.interval_jets`), which carry the rates of everything along."""
    st, ct, sf, cf, sp, cp = th.sin(), th.cos(), ph.sin(), ph.cos(), ps.sin(), ps.cos()
    R = [[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
         [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
         [-st, ct * sf, ct * cf]]
    b1 = (R[0][0], R[1][0], R[2][0])
    b2 = (R[0][1], R[1][1], R[2][1])
    nz = R[2][2]
    tx, ty = R[0][2] / nz, R[1][2] / nz
    inverse = _inverse_2x2(b1[0] - tx * b1[2], -(b2[0] - tx * b2[2]),
                           b1[1] - ty * b1[2], -(b2[1] - ty * b2[2]))
    inv_nz = 1.0 / nz
    nd = [R[k][0] * Pq - R[k][1] * Pp for k in range(3)]
    tdx = (nd[0] - tx * nd[2]) * inv_nz
    tdy = (nd[1] - ty * nd[2]) * inv_nz
    wa = (Rr * Pp, Rr * Pq, -(Pp.square() + Pq.square()))
    Rwa = [R[k][0] * wa[0] + R[k][1] * wa[1] + R[k][2] * wa[2] for k in range(3)]
    fx = 2.0 * nd[2] * tdx - (Rwa[0] - tx * Rwa[2])
    fy = 2.0 * nd[2] * tdy - (Rwa[1] - ty * Rwa[2])
    return _CellKinematics(R, b1, b2, nz, tx, ty, inverse, Pp, Pq, Rr, fx, fy)


def held_torque_drift(params: QuadrotorParameters, region: MismatchRegion, accel: float,
                      yaw_accel: float, pieces: int = ANGLE_PIECES) -> tuple[float, float]:
    """Bounds of ``|t_x'''|`` and ``|t_y'''|`` while the torques are held (a sampled inner loop).

    With ``n = R e_3`` and ``tau`` fixed, ``J Omega' = tau - Omega x J Omega`` gives ``Omega'' =
    -J^-1 d/dt (Omega x J Omega)``, i.e. ``p'' = -(J_zz - J_yy)(q' r + q r') / J_xx``, ``q'' =
    -(J_xx - J_zz)(r' p + r p') / J_yy`` (``r''`` does not enter). From ``n' = R (Omega x e_3)``:

        n''  = R (Omega x (Omega x e_3) + Omega' x e_3),
        n''' = R (Omega x (Omega x (Omega x e_3)) + Omega' x (Omega x e_3)
                  + 2 Omega x (Omega' x e_3) + Omega'' x e_3),

    and differentiating ``n_z t = n_h`` three times, ``t''' = (n_h''' - t n_z''' - 3 t' n_z'' - 3
    t'' n_z') / n_z``. Enclosed by interval arithmetic over the attitude cells, with ``|p|, |q|
    <= rate``, ``|r| <= r``, each component of ``t''`` in ``[-accel, accel]``, ``(q', p') = G^-1
    (n_z t'' + f)`` (the tilt loop's kinematics, exact at every instant) and ``|r'| <=
    yaw_accel``.

    Parameters
    ----------
    params : QuadrotorParameters
    region : MismatchRegion
        With ``psi``, ``r`` from the yaw loop.
    accel : float
        Bound of ``|t_x''|`` and ``|t_y''|``, rad/s^2.
    yaw_accel : float
        Bound of ``|r'|``, rad/s^2.
    pieces : int
        Cells per attitude angle.

    Returns
    -------
    (float, float)
        ``sup |t_x'''|``, ``sup |t_y'''|``, rad/s^3.
    """
    c = _cell_kinematics(region, pieces)
    tx3, ty3 = _held_jerk(params, c, Interval.symmetric(accel), Interval.symmetric(yaw_accel))
    return float(np.max(tx3.magnitude())), float(np.max(ty3.magnitude()))


def _held_jerk(p: QuadrotorParameters, c: _CellKinematics, A2: Any, Rd: Any) -> tuple[Any, Any]:
    """``(t_x''', t_y''')`` with the torques held (:func:`held_torque_drift`), over intervals or
    jets: ``A2`` encloses each component of ``t''``, ``Rd`` encloses ``r'``."""
    R, nz, tx, ty = c.R, c.nz, c.tx, c.ty
    P, Q, Rr = c.p, c.q, c.r
    i11, i12, i21, i22 = c.inverse
    Qd = i11 * (nz * A2 + c.fx) + i12 * (nz * A2 + c.fy)
    Pd = i21 * (nz * A2 + c.fx) + i22 * (nz * A2 + c.fy)
    Pdd = (Qd * Rr + Q * Rd) * (-(p.J_zz - p.J_yy) / p.J_xx)
    Qdd = (Rd * P + Rr * Pd) * (-(p.J_xx - p.J_zz) / p.J_yy)
    pq = P.square() + Q.square()
    a2 = (-(Q * pq) - Rr.square() * Q, Rr.square() * P + P * pq)  # Omega x (Omega x (Omega x e3)), z = 0
    b2 = (Rd * P, Rd * Q, -(P * Pd + Q * Qd))  # Omega' x (Omega x e3)
    b3 = (Rr * Pd, Rr * Qd, -(P * Pd + Q * Qd))  # Omega x (Omega' x e3)
    body3 = (a2[0] + b2[0] + 2.0 * b3[0] + Qdd,  # ... + Omega'' x e3 = (q'', -p'', 0)
             a2[1] + b2[1] + 2.0 * b3[1] - Pdd)
    body2 = (Rr * P + Qd, Rr * Q - Pd, -pq)  # Omega x (Omega x e3) + Omega' x e3
    # n_h''' - t n_z''' = P R body3 with P = [I_2, -t]: the column P R e_3 is exactly 0 (t =
    # n_h / n_z), so body3's third component does not enter (written out, the enclosure would
    # not see the cancellation).
    PR = [[R[k][j] - (tx, ty)[k] * R[2][j] for j in range(2)] for k in range(2)]
    nz2 = R[2][0] * body2[0] + R[2][1] * body2[1] + R[2][2] * body2[2]
    nz1 = R[2][0] * Q - R[2][1] * P  # n' = R (q, -p, 0)
    inv_nz = 1.0 / nz
    tdx = (PR[0][0] * Q - PR[0][1] * P) * inv_nz
    tdy = (PR[1][0] * Q - PR[1][1] * P) * inv_nz
    tx3 = (PR[0][0] * body3[0] + PR[0][1] * body3[1] - 3.0 * tdx * nz2 - 3.0 * A2 * nz1) * inv_nz
    ty3 = (PR[1][0] * body3[0] + PR[1][1] * body3[1] - 3.0 * tdy * nz2 - 3.0 * A2 * nz1) * inv_nz
    return tx3, ty3


def held_jerk_rate(params: QuadrotorParameters, region: MismatchRegion, accel: float, accel_rate: float,
                   yaw_accel: float, yaw_jerk: float, pieces: int = ANGLE_PIECES) -> tuple[float, float]:
    """Bounds of ``|rho_x'|`` and ``|rho_y'|``: how fast the held-torque jerk ``rho`` of
    :func:`held_torque_drift` moves while the torques themselves move (a sampled loop's lead).

    ``rho`` is a function of the attitude, the body rates, ``t''`` and ``r'``
    (:func:`refgov.quadrotor.tilt_loop.held_torque_jerk`). Its rate along the rigid body is
    enclosed by carrying the rates of those arguments through the same expression
    (:class:`refgov.core.interval_jets.Jet`, the chain rule over intervals): the Euler rates
    ``theta' = q cos phi - r sin phi``, ``phi' = p + (q sin phi + r cos phi) tan theta``, ``psi'
    = (q sin phi + r cos phi) / cos theta``; ``(q', p') = G^-1 (n_z t'' + f)`` (the tilt
    kinematics, exact at every instant); ``|r'| <= yaw_accel``; and the arguments' own rates,
    ``|t''_x'|, |t''_y'| <= accel_rate``, ``|r''| <= yaw_jerk``.

    Parameters
    ----------
    params : QuadrotorParameters
    region : MismatchRegion
        With ``psi``, ``r`` from the yaw loop.
    accel, accel_rate : float
        Bounds of each component of ``t''`` (rad/s^2) and of its rate (rad/s^3).
    yaw_accel, yaw_jerk : float
        Bounds of ``|r'|`` (rad/s^2) and ``|r''|`` (rad/s^3).
    pieces : int
        Cells per attitude angle.

    Returns
    -------
    (float, float)
        rad/s^4.
    """
    c = _cell_kinematics(region, pieces)
    th, ph, ps = _cells(region, pieces)
    P, Q, Rr = c.p, c.q, c.r
    A2 = Interval.symmetric(accel)
    i11, i12, i21, i22 = c.inverse
    Qd = i11 * (c.nz * A2 + c.fx) + i12 * (c.nz * A2 + c.fy)
    Pd = i21 * (c.nz * A2 + c.fx) + i22 * (c.nz * A2 + c.fy)
    turn = Q * ph.sin() + Rr * ph.cos()
    jets = _kinematics(Jet(th, Q * ph.cos() - Rr * ph.sin()), Jet(ph, P + turn * th.tan()),
                       Jet(ps, turn / th.cos()), Jet(P, Pd), Jet(Q, Qd),
                       Jet(Rr, Interval.symmetric(yaw_accel)))
    tx3, ty3 = _held_jerk(params, jets, Jet(A2, Interval.symmetric(accel_rate)),
                          Jet(Interval.symmetric(yaw_accel), Interval.symmetric(yaw_jerk)))
    return float(np.max(tx3.rate.magnitude())), float(np.max(ty3.rate.magnitude()))


def body_accel_bound(params: QuadrotorParameters, region: MismatchRegion, accel: float,
                     pieces: int = ANGLE_PIECES) -> float:
    """A bound of ``|(q', p')|_2`` when each component of ``t''`` is within ``[-accel, accel]``:
    ``(q', p') = G^-1 (n_z t'' + f)`` (the tilt kinematics, :func:`held_torque_drift`), enclosed
    over the attitude cells.

    Parameters
    ----------
    params : QuadrotorParameters
    region : MismatchRegion
        With ``psi``, ``r`` from the yaw loop.
    accel : float
        Bound of ``|t_x''|`` and ``|t_y''|``, rad/s^2.
    pieces : int
        Cells per attitude angle.

    Returns
    -------
    float
        rad/s^2.
    """
    del params  # the kinematics do not depend on the vehicle
    c = _cell_kinematics(region, pieces)
    A2 = Interval.symmetric(accel)
    i11, i12, i21, i22 = c.inverse
    Qd = i11 * (c.nz * A2 + c.fx) + i12 * (c.nz * A2 + c.fy)
    Pd = i21 * (c.nz * A2 + c.fx) + i22 * (c.nz * A2 + c.fy)
    return float(np.max(np.sqrt(Qd.magnitude() ** 2 + Pd.magnitude() ** 2)))


def torque_accel_bound(params: QuadrotorParameters, region: MismatchRegion, torques: tuple[float, float],
                       pieces: int = ANGLE_PIECES) -> tuple[float, float]:
    """Bounds of ``|t_x''|`` and ``|t_y''|`` that body torques ``|tau_1| <= torques[0]``, ``|tau_2|
    <= torques[1]`` can give on the region (``A = B = 0``).

    Euler's equation gives ``(q', p') = ((tau_2 - r p (J_xx - J_zz)) / J_yy, (tau_1 - q r (J_zz -
    J_yy)) / J_xx)``, and the tilt kinematics ``n_z t'' = G (q', p') - f``
    (:func:`refgov.quadrotor.tilt_loop.tilt_acceleration`), enclosed over the attitude cells.

    Parameters
    ----------
    params : QuadrotorParameters
    region : MismatchRegion
        With ``psi``, ``r`` from the yaw loop.
    torques : (float, float)
        Bounds of ``|tau_1|`` and ``|tau_2|``, N m.
    pieces : int
        Cells per attitude angle.

    Returns
    -------
    (float, float)
        rad/s^2.
    """
    p = params
    c = _cell_kinematics(region, pieces)
    b1, b2, tx, ty = c.b1, c.b2, c.tx, c.ty
    qd = (Interval.symmetric(torques[1]) - (c.r * c.p) * (p.J_xx - p.J_zz)) * (1.0 / p.J_yy)
    pd = (Interval.symmetric(torques[0]) - (c.q * c.r) * (p.J_zz - p.J_yy)) * (1.0 / p.J_xx)
    inv_nz = Interval.point(1.0) / c.nz
    ax = ((b1[0] - tx * b1[2]) * qd - (b2[0] - tx * b2[2]) * pd - c.fx) * inv_nz
    ay = ((b1[1] - ty * b1[2]) * qd - (b2[1] - ty * b2[2]) * pd - c.fy) * inv_nz
    return float(np.max(ax.magnitude())), float(np.max(ay.magnitude()))


def yaw_torque_bound(
params: QuadrotorParameters, yaw_accel: float, rate: float) -> float:
    """``sup |tau_3|`` of the tilt loop: ``tau_3 = J_zz r' + p q (J_yy - J_xx)`` (the loop cancels
    the yaw's gyroscopic term), so ``J_zz sup|r'| + rate^2 |J_yy - J_xx|`` for ``|p|, |q| <= rate``.

    Parameters
    ----------
    params : QuadrotorParameters
    yaw_accel : float
        ``sup |r'|``, rad/s^2.
    rate : float
        Bound of ``|p|`` and ``|q|``, rad/s.

    Returns
    -------
    float
        N m.
    """
    return params.J_zz * yaw_accel + rate ** 2 * abs(params.J_yy - params.J_xx)


@functools.lru_cache(maxsize=16)
def _yaw_input_gain(gains: InnerLoopGains) -> float:
    """The L1 norm of ``e -> r'`` for ``psi' = r``, ``r' = -k_psi psi - k_r r + e`` (the direct
    feedthrough 1 plus the loop's response)."""
    A = np.array([[0.0, 1.0], [-gains.k_psi, -gains.k_r]])
    return 1.0 + float(l1_norms(A, np.array([[0.0], [1.0]]), np.array([[-gains.k_psi, -gains.k_r]]))[0, 0])


@functools.lru_cache(maxsize=16)
def _yaw_accel_gain(gains: InnerLoopGains) -> float:
    """The L1 norm of ``u_1 -> r'`` for ``psi' = r + u_1``, ``r' = -k_psi psi - k_r r``."""
    A = np.array([[0.0, 1.0], [-gains.k_psi, -gains.k_r]])
    return float(l1_norms(A, np.array([[1.0], [0.0]]), np.array([[-gains.k_psi, -gains.k_r]]))[0, 0])

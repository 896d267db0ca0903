"""What the 3-D design model leaves out of the rigid body under the 3-D inner loop, bounded.

The counterpart of :mod:`refgov.quadrotor.tilt_mismatch` for
:class:`refgov.quadrotor.inner_loop_3d.InnerLoop3D` with the tilt loop's yaw law (``yaw =
"rate"``: ``r' = -k_psi psi - k_r r``, :data:`refgov.quadrotor.tilt_loop.TILT_YAW_GAINS`),
continuous, ``A = B = 0``, no motor lag, in a horizontal wind ``w`` (drag ``K (v - w)``, ``K = R
D R^T``, ``D = diag(d_x, d_y, 0)``). The loop is heading-independent: its chain coordinates
``theta = (1 + w) t_x``, ``phi = -(1 + w) t_y`` (``t = n_h / n_z``, ``n = R e3``) are world-frame
tilt tangents, whatever the yaw.

**Exact (no residual)**: the chains ``theta, q, phi, p`` and the vertical loop's ``w, w'`` (the
law's derivation, :mod:`refgov.quadrotor.inner_loop_3d`), and ``v_z' = g w`` in still air.

**Velocity channels.** With ``c = (g (1 + w) + (K v)_z) / n_z``, ``v' = c n - g e3 - K (v - w)``:

    v_h' - (g (1 + w) t - D_h (v_h - w_h)) = (K v)_z t - (K v)_h + D_h v_h + (K w)_h - D_h w_h,
    v_z' - g w = (K w)_z,

affine in ``v`` and ``w`` with coefficients of the attitude: enclosed over attitude cells
(:func:`refgov.quadrotor.tilt_mismatch._kinematics`), with ``|v_x|, |v_y|, |v_z|`` and the wind
box. The vertical one is new against the planar design: the collective compensates the drag the
loop computes from the ground velocity, not the wind's share.

**Rotor thrusts** against the model's ``T_i = w_i m |mu| + s_i(z)`` (Eq. 32 with ``|mu| = g (1 +
w) / n_z``, :func:`refgov.quadrotor.design_3d.thrust_split`), ``M^-1`` the mixer's inverse:

- collective: ``m c - m |mu| = m (K v)_z / n_z``;
- pitch and roll torques: the law asks ``t'' = (U - w'' t - 2 w' t') / (1 + w)`` componentwise
  (``U = (u_lon, -u_lat)`` the model's chain accelerations, Eqs. 19, 29), and ``(q', p') = G^-1
  (n_z t'' + f)`` (``f`` quadratic in the body rates), so ``tau_2 - J_yy u_lon = J_yy ((i11 a -
  1) u_lon - i12 a u_lat + i11 r_x + i12 r_y) + r p (J_xx - J_zz)`` with ``a = n_z / (1 + w)``,
  ``r = f - a (w'' t + 2 w' t')``, and likewise ``tau_1 - J_xx u_lat`` (``i21 a``, ``-(i22 a +
  1)``). The ``1 / (1 + w)`` is the climb's and the dive's: the model's torque is ``J u``, the
  body turns its thrust axis with ``J u / (1 + w)`` (docs/design-3d.md section 5);
- yaw: ``tau_3 = J_zz r' + p q (J_yy - J_xx)``, ``|r'| <= k_psi psi_bar + k_r r_bar``, or the
  yaw loop's L1 gain from its kinematic input ``u_1`` if smaller.

Per rotor the sum is enclosed as one interval per cell (the collective's and the torques'
shares keep their signs within a cell), ``eta_i`` its magnitude. Its part linear in ``(u_lon,
u_lat)`` is ``alpha_i u_lon + beta_i u_lat``, with ``alpha_i``, ``beta_i`` in intervals over the
cells: the sets write the thrust rows at the four vertices of that box (a row is affine in
``(alpha, beta)``, so the vertices' rows imply it for every point of the box, the method of
:mod:`refgov.quadrotor.tilt_mismatch`), and tighten them by the rest, ``eta_rest_i``. The model's
torques are themselves ``J u``, so the vertices scale the rows' torque share, which the sets see.

**The region** (:class:`Region3D`; what the sets keep at every instant, the exit argument of
:mod:`refgov.quadrotor.robust`): Euler ``|theta|, |phi| <= angle`` for every yaw within
``psi_bar`` (the heading polygon rows, :func:`heading_rows_3d`); ``|t|_2 <= tilt_tan``;
``|(q, p)|_2 <= chain_rate`` on the chain rates; ``|w| <= w``, ``|w'| <= w_rate``, ``|w''| <=
w_accel``; ``|u_lon|, |u_lat|`` and the speeds. The body rates follow: ``t' = ((q, -p) - w' t) /
(1 + w)``, so ``|t'|_2 <= (chain_rate + w_rate tilt_tan) / (1 - w)``, and ``|(p_b, q_b)|_2 <=
|t'|_2`` (the gnomonic map's singular values are at least 1). The yaw and its rate come from the
yaw loop's L1 gains (:func:`refgov.quadrotor.mismatch.yaw_altitude_bounds`: from rest at yaw 0,
they hold on every interval on which the angle and rate bounds held). The guards of the law stay
idle there: ``1 + w >= 1 - w > MIN_COLLECTIVE_SHARE`` (checked), the tilt below the 60 deg wall
(checked), and the rotors inside ``[0, T_max]`` (the sets' band).

Everything is interval arithmetic (:mod:`refgov.core.intervals`): derived, not fitted;
``tests/quadrotor/test_mismatch_3d.py`` checks sampled residuals of the rigid body against it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from refgov.base.errors import ConfigError
from refgov.core.intervals import Interval
from refgov.quadrotor.design_3d import N3, design_state_3d, rotor_thrusts_3d
from refgov.quadrotor.inner_loop_3d import MIN_COLLECTIVE_SHARE, TILT_CEILING, InnerLoop3D, chain_state
from refgov.quadrotor.mismatch import InnerLoopGains, MismatchRegion, _cells, yaw_altitude_bounds
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.robust_tilt import polygon_angles
from refgov.quadrotor.thrust import mixing_matrix
from refgov.quadrotor.tilt_loop import TILT_YAW_GAINS
from refgov.quadrotor.tilt_mismatch import _kinematics, _yaw_accel_gain, yaw_torque_bound

__all__ = ["Bounds3D", "Region3D", "heading_rows_3d", "mismatch_bounds_3d", "rigid_residuals_3d",
           "yaw_gains_3d"]

#: Cells per attitude angle (Euler pitch and roll; the yaw gets a third of them, at least 2).
PIECES_3D = 12
_THETA, _PHI, _W = 1, 5, 9


def yaw_gains_3d() -> InnerLoopGains:
    """The yaw loop the bounds are for: :class:`InnerLoop3D` with ``yaw = "rate"``."""
    return InnerLoopGains(k_psi=TILT_YAW_GAINS[0], k_r=TILT_YAW_GAINS[1])


@dataclasses.dataclass(frozen=True)
class Region3D:
    """Where the bounds hold (module docstring), all magnitudes, SI units and rad.

    Attributes
    ----------
    angle : float
        Euler ``|theta|, |phi|``.
    tilt_tan : float
        ``|t|_2``, the tangent of the tilt.
    chain_rate : float
        ``|(q, p)|_2`` of the chain rates.
    w, w_rate, w_accel : float
        ``|w|``, ``|w'|``, ``|w''|``.
    u : (float, float)
        ``|u_lon|``, ``|u_lat|``, rad/s^2.
    speeds : (float, float, float)
        ``|v_x|, |v_y|, |v_z|``, m/s.
    wind : (float, float)
        ``|w_x|, |w_y|``, m/s.
    """

    angle: float
    tilt_tan: float
    chain_rate: float
    w: float
    w_rate: float
    w_accel: float
    u: tuple[float, float]
    speeds: tuple[float, float, float]
    wind: tuple[float, float] = (0.0, 0.0)

    def body_rate(self) -> float:
        """``|(p_b, q_b)|_2 <= (chain_rate + w_rate tilt_tan) / (1 - w)`` (module docstring)."""
        return (self.chain_rate + self.w_rate * self.tilt_tan) / (1.0 - self.w)


@dataclasses.dataclass(frozen=True)
class Bounds3D:
    """The residual bounds over a :class:`Region3D`.

    Attributes
    ----------
    region : MismatchRegion
        The Euler angles, body rate, yaw ``psi`` and yaw rate ``r`` the cells covered.
    velocity : ndarray, shape (3,)
        ``v_x', v_y', v_z'`` residuals beyond the model's (the model's own ``D_h w_h`` excluded), m/s^2.
    collective : float
        ``sup |m (K v)_z / n_z|``, N.
    yaw_accel : float
        ``sup |r'|``, rad/s^2.
    eta : ndarray, shape (4,)
        Per rotor, ``sup |T_i - T_i,model|``, N.
    torque : ndarray, shape (4,)
        Per rotor, the pitch and roll torques' and the yaw torque's share of ``eta`` alone, N
        (the collective's share is ``eta - torque`` at most).
    alpha, beta : ndarray, shape (4, 2)
        Per rotor, the interval of the thrust residual's coefficient of ``u_lon`` and of
        ``u_lat`` (N s^2/rad): ``J_yy (i11 a - 1)``, ``J_xx i21 a`` and their ``u_lat``
        counterparts through ``M^-1`` (module docstring), over all cells.
    eta_rest : ndarray, shape (4,)
        Per rotor, ``sup |T_i - T_i,model - alpha_i u_lon - beta_i u_lat|``, N: the residual
        beyond those gains (the rows of the vertices ``(alpha, beta)`` carry the rest).
    """

    region: MismatchRegion
    velocity: np.ndarray
    collective: float
    yaw_accel: float
    eta: np.ndarray
    torque: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    eta_rest: np.ndarray


def mismatch_bounds_3d(params: QuadrotorParameters, region: Region3D, pieces: int = PIECES_3D,
                       widen: float = 1.0 + 1e-6) -> Bounds3D:
    """Bound the rigid body's residuals against the 3-D model over ``region`` (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
        With ``A = B = 0`` and no ``tau_m``.
    region : Region3D
    pieces : int
        Cells per Euler angle.
    widen : float
        Relative widening of the angle and rate bounds (the exit argument of
        :mod:`refgov.quadrotor.robust`).

    Returns
    -------
    Bounds3D

    Raises
    ------
    ConfigError
        Aerodynamic torques or a motor lag (outside the derivation), ``1 - w`` at or below the
        law's :data:`~refgov.quadrotor.inner_loop_3d.MIN_COLLECTIVE_SHARE`, a tilt past its
        wall, or the yaw loop's small-gain condition failing.
    """
    p = params
    if np.any(p.A != 0.0) or np.any(p.B != 0.0) or p.tau_m is not None:
        raise ConfigError("the 3-D rigid-body bounds are derived for A = B = 0 and no motor lag")
    if not 1.0 - region.w * widen > MIN_COLLECTIVE_SHARE:
        raise ConfigError(f"the 3-D rigid-body bounds need |w| < {1.0 - MIN_COLLECTIVE_SHARE:g} "
                          f"(the inner loop's divisor guard), got {region.w:.4g}")
    if not region.tilt_tan * widen < math.tan(TILT_CEILING):
        raise ConfigError("the 3-D rigid-body bounds need the tilt below the inner loop's wall")
    omega = region.body_rate() * widen
    angle = region.angle * widen
    base = MismatchRegion(theta=angle, phi=angle, rate=omega, coning=omega * math.sin(angle),
                          vx=float(region.speeds[0]), vy=float(region.speeds[1]),
                          wind=(float(region.wind[0]), float(region.wind[1])))
    gains = yaw_gains_3d()
    yawed = yaw_altitude_bounds(p, gains, base)
    cells = dataclasses.replace(base, psi=yawed.psi, r=yawed.r, vz=float(region.speeds[2]))
    th, ph, ps = _cells(cells, pieces)
    S = Interval.symmetric
    k = _kinematics(th, ph, ps, S(omega), S(omega), S(cells.r))
    R, b1, b2, nz, tx, ty = k.R, k.b1, k.b2, k.nz, k.tx, k.ty

    def K(a: int, b: int) -> Interval:
        return p.d_x * (b1[a] * b1[b]) + p.d_y * (b2[a] * b2[b])

    Kz, Kx, Ky = ([K(a, j) for j in range(3)] for a in (2, 0, 1))
    V = [S(float(s) * widen) for s in region.speeds]
    Wd = [S(float(region.wind[0])), S(float(region.wind[1]))]
    e = lambda i, j: 1.0 if i == j else 0.0  # noqa: E731
    vel_x = (sum((tx * Kz[j] - Kx[j] + p.d_x * e(0, j)) * V[j] for j in range(3))
             + sum((Kx[j] - p.d_x * e(0, j)) * Wd[j] for j in range(2)))
    vel_y = (sum((ty * Kz[j] - Ky[j] + p.d_y * e(1, j)) * V[j] for j in range(3))
             + sum((Ky[j] - p.d_y * e(1, j)) * Wd[j] for j in range(2)))
    vel_z = Kz[0] * Wd[0] + Kz[1] * Wd[1]
    inv_nz = Interval.point(1.0) / nz
    collective = p.m * sum(Kz[j] * inv_nz * V[j] for j in range(3))
    # Torques: t'' = (U - w'' t - 2 w' t') / (1 + w), (q', p') = G^-1 (n_z t'' + f).
    w = region.w * widen
    a = nz * (Interval.point(1.0) / Interval(1.0 - w, 1.0 + w))
    nd = [R[m][0] * k.q - R[m][1] * k.p for m in range(3)]  # n' = R (q, -p, 0)
    tdx, tdy = (nd[0] - tx * nd[2]) * inv_nz, (nd[1] - ty * nd[2]) * inv_nz
    wdd, wd = S(region.w_accel * widen), S(region.w_rate * widen)
    rest_x = k.fx - a * (wdd * tx + 2.0 * (wd * tdx))
    rest_y = k.fy - a * (wdd * ty + 2.0 * (wd * tdy))
    u_lon, u_lat = S(float(region.u[0]) * widen), S(float(region.u[1]) * widen)
    i11, i12, i21, i22 = k.inverse
    dq_u, dq_v = i11 * a - 1.0, -(i12 * a)  # q' - u_lon's coefficients of u_lon, u_lat
    dp_u, dp_v = i21 * a, -(i22 * a + 1.0)
    dq_rest, dp_rest = i11 * rest_x + i12 * rest_y, i21 * rest_x + i22 * rest_y
    dq = dq_u * u_lon + dq_v * u_lat + dq_rest
    dp = dp_u * u_lon + dp_v * u_lat + dp_rest
    gyro1, gyro2 = (k.q * k.r) * (p.J_zz - p.J_yy), (k.r * k.p) * (p.J_xx - p.J_zz)
    dtau1 = p.J_xx * dp + gyro1
    dtau2 = p.J_yy * dq + gyro2
    # |r'| two ways, the smaller taken: from the yaw and rate bounds, and by the loop's L1 gain
    # from the kinematic input u_1 (psi' = r + u_1, as refgov.quadrotor.tilt_mismatch.tilt_bounds).
    kappa = max(1.0 / math.cos(angle) - 1.0, 1.0 - math.cos(angle))
    u1 = min(base.coning, omega * math.sin(angle)) / math.cos(angle) + kappa * cells.r
    yaw_accel = min(gains.k_psi * cells.psi + gains.k_r * cells.r, _yaw_accel_gain(gains) * u1)
    tau3 = yaw_torque_bound(p, yaw_accel, omega)
    Minv = np.linalg.inv(mixing_matrix(p))
    eta, torque, rest = np.zeros(4), np.zeros(4), np.zeros(4)
    alpha, beta = np.zeros((4, 2)), np.zeros((4, 2))
    for i in range(4):
        pitch_roll = Minv[i, 1] * dtau1 + Minv[i, 2] * dtau2
        share = abs(Minv[i, 3]) * tau3
        eta[i] = float(np.max((Minv[i, 0] * collective + pitch_roll).magnitude())) + share
        torque[i] = float(np.max(pitch_roll.magnitude())) + share
        a_i = Minv[i, 1] * p.J_xx * dp_u + Minv[i, 2] * p.J_yy * dq_u
        b_i = Minv[i, 1] * p.J_xx * dp_v + Minv[i, 2] * p.J_yy * dq_v
        alpha[i] = a_i.hull()
        beta[i] = b_i.hull()
        beyond = (Minv[i, 0] * collective + Minv[i, 1] * (p.J_xx * dp_rest + gyro1)
                  + Minv[i, 2] * (p.J_yy * dq_rest + gyro2))
        rest[i] = float(np.max(beyond.magnitude())) + share
    velocity = np.array([float(np.max(x.magnitude())) for x in (vel_x, vel_y, vel_z)])
    return Bounds3D(cells, velocity, float(np.max(collective.magnitude())), float(yaw_accel), eta, torque,
                    alpha, beta, rest)


def heading_rows_3d(radius: float, psi_bar: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows over the 3-D design state that keep Euler ``|theta|, |phi| <= atan(radius)`` for
    every yaw ``|psi| <= psi_bar``: ``(cos g, sin g) . t <= radius cos(delta / 2)`` for headings
    ``g`` on a grid of spacing ``delta`` (:mod:`refgov.quadrotor.robust_tilt`'s tilt polygon,
    whose argument applies unchanged), written in the chain coordinates ``t = (theta, -phi) / (1
    + w)``: ``cos(g) theta - sin(g) phi - b (1 + w) <= 0``, linear.

    Parameters
    ----------
    radius : float
        ``tan`` of the angle limit.
    psi_bar : float
        The yaw bound, rad.

    Returns
    -------
    H : ndarray, shape (r, 12)
    h : ndarray, shape (r,)
    """
    angles, delta = polygon_angles(psi_bar)  # the planar tilt design's polygon
    b = radius * math.cos(delta / 2.0)
    half = np.zeros((angles.size, N3))
    half[:, _THETA] = np.cos(angles)
    half[:, _PHI] = -np.sin(angles)
    # The other half turn as exact negatives (the w column keeps its sign: -b on both).
    H = np.vstack([half, -half])
    H[:, _W] = -b
    return H, np.full(H.shape[0], b)


def rigid_residuals_3d(params: QuadrotorParameters, inner: InnerLoop3D, X: np.ndarray, zeta: np.ndarray,
                       v: np.ndarray, wind: Any = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rigid body's residuals at one state, for the tests and the measurements.

    Parameters
    ----------
    params : QuadrotorParameters
    inner : InnerLoop3D
    X : ndarray, shape (12,)
        Native state ``[x, y, z, v, phi, theta, psi, p, q, r]``.
    zeta : ndarray, shape (2,)
        ``(w, w')``.
    v : ndarray, shape (3,)
        The reference.
    wind : (float, float)
        The horizontal wind, m/s.

    Returns
    -------
    velocity : ndarray, shape (3,)
        The body's ``v'`` (drag on ``v - w``) minus the model's ``F s + G v`` (with ``D_h w_h``).
    thrust : ndarray, shape (4,)
        The rotor commands ``M^-1 [m c, tau]`` minus the model's ``w_i m |mu| + s_i(z)``.
    model : ndarray, shape (12,)
        The model's ``F s + G v`` (its chain accelerations are ``u``).
    """
    p = params
    X = np.asarray(X, dtype=float)
    W = inner.wrench(X, zeta, v)
    from refgov.quadrotor.tilt_loop import rotation_zyx

    R = rotation_zyx(float(X[6]), float(X[7]), float(X[8]))
    air = np.asarray(X[3:6], dtype=float) - np.array([wind[0], wind[1], 0.0])
    accel = W[0] / p.m * R[:, 2] - np.array([0.0, 0.0, p.g]) - R @ (np.array([p.d_x, p.d_y, 0.0]) * (R.T @ air))
    s = chain_state(X, zeta)
    model = inner.model_rates(s, v)
    expect = model[[2, 5, 9]] + np.array([p.d_x * wind[0], p.d_y * wind[1], 0.0])
    thrust = np.linalg.inv(mixing_matrix(p)) @ W - rotor_thrusts_3d(p, design_state_3d(s, v))
    return accel - expect, thrust, model

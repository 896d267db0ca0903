"""The heading-independent ("tilt") inner loop: the paper's design model made exact for any yaw.

The paper's inner loop feeds back ZYX Euler pitch and roll and the body rates. On the rigid body
the yaw its Euler kinematics let through rotates the thrust (and the anisotropic drag) away from
the axes the design model assumes, which is what makes the robust design's mismatch large. An
autopilot instead computes its attitude set-point from an acceleration in the *world* frame, with
the heading held by a separate loop (PX4's attitude set-point from the thrust vector). This
module is that loop, realised as an exact linearisation of the design model.

**Design coordinates.** With ``n = R e_3`` the thrust axis in the world frame and
``t = (n_x, n_y) / n_z`` the tangents of its tilt, the engine state the governor sees is

    z = [x, y, v_x, t_x, t_x', v_y, -t_y, -t_y']

(so ``t_x`` plays the paper's ``theta`` and ``-t_y`` its ``phi``). With the tilt-compensated
collective ``c = (g + (K v)_z + a_z) / n_z``, ``K = R D R^T``, the horizontal acceleration is
``v_h' = (g + a_z) t - (K v)_h``: no yaw in the thrust term, for any heading.

**The law.** The body angular accelerations are chosen so that ``t'' = (u_lon, -u_lat)``
exactly, where ``u_lon = tau_2 / J_yy`` and ``u_lat = tau_1 / J_xx`` are the paper's torque laws
(Eqs. 19, 29) divided by the inertia, evaluated on ``z`` (so the design model's angle and rate
channels, Eqs. 20 and 31, hold with no residual). Differentiating ``n_z t = n_h`` twice with
``n' = R (Omega x e_3) = R (q, -p, 0)`` and ``n'' = R (Omega' x e_3) + R (Omega x (Omega x e_3))``:

    n_z t'' = P R (q', -p', 0) + P R (Omega x (q, -p, 0)) - 2 n_z' t',   P = [I_2, -t],

a 2x2 linear system ``G (q', p') = b`` with ``G = P [R e_1, -R e_2]``, invertible inside
``|theta|, |phi| < 90 deg``. The torques follow from Euler's equation, ``tau = J Omega' + Omega x
J Omega`` (``A = B = 0``). The yaw loop ``tau_3 = J_zz (-k_psi psi - k_r r) + p q (J_yy - J_xx)``
damps the body rate (stiffer gains than the paper-loop plant's, 64 and 16 by default: the yaw
that remains only enters the drag's rotation).

What it changes against the paper's controller: the same gains and the same outer loops, but the
"pitch" and "roll" fed back are the world-frame tilt tangents and their rates (not Euler angles
and body rates), and the torques are those that realise the paper's angular accelerations in
those coordinates. At hover and small angles the two coincide to first order.
"""

from __future__ import annotations

import math

import numpy as np

from refgov.quadrotor.control import wrench_polynomial
from refgov.quadrotor.parameters import QuadrotorParameters

__all__ = ["TILT_YAW_GAINS", "TiltLaw", "held_torque_jerk", "rotation_zyx", "tilt_acceleration",
           "tilt_coordinates", "tilt_design_state"]

#: The tilt loop's yaw gains ``(k_psi, k_r)`` (1/s^2, 1/s): a critically damped pair at 8 rad/s.
TILT_YAW_GAINS = (64.0, 16.0)


def rotation_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """``R = Rz(psi) Ry(theta) Rx(phi)`` (body to world), shape (3, 3)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return np.array([[cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
                     [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
                     [-st, ct * sf, ct * cf]])


def tilt_coordinates(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(t, t', n, n', R)`` at the native state ``X = [x, y, z, v, phi, theta, psi, p, q, r]`` (12,).

    ``n = R e_3``, ``n' = R (q, -p, 0)``, ``t = n_h / n_z``, ``t' = (n_h' - t n_z') / n_z``.
    """
    R = rotation_zyx(float(X[6]), float(X[7]), float(X[8]))
    n = R[:, 2]
    n_dot = R @ np.array([float(X[10]), -float(X[9]), 0.0])
    t = n[:2] / n[2]
    t_dot = (n_dot[:2] - t * n_dot[2]) / n[2]
    return t, t_dot, n, n_dot, R


def tilt_design_state(X: np.ndarray) -> np.ndarray:
    """The engine state ``[x, y, v_x, t_x, t_x', v_y, -t_y, -t_y']`` (8,) the tilt loop is exact in."""
    t, t_dot, *_ = tilt_coordinates(X)
    return np.array([X[0], X[1], X[3], t[0], t_dot[0], X[4], -t[1], -t_dot[1]], dtype=float)


def tilt_acceleration(params: QuadrotorParameters, X: np.ndarray, torques: np.ndarray) -> np.ndarray:
    """The lag states ``(t_x'', -t_y'')`` (2,) that body torques ``torques = (tau_1, tau_2)``
    give at native state ``X`` (12,) (``A = B = 0``).

    Euler's equation gives ``(q', p')``; the module docstring's ``n_z t'' = G (q', p') - 2 n_z'
    t' + P R (Omega x (q, -p, 0))`` gives ``t''``. With the commanded torques of
    :class:`TiltLaw` this is the law's ``(u_lon, u_lat)``; with the applied (lagged) ones it is
    the state the lagged design carries (:mod:`refgov.quadrotor.motor_lag`).
    """
    p = params
    pr, q, r = float(X[9]), float(X[10]), float(X[11])
    t, t_dot, n, n_dot, R = tilt_coordinates(X)
    q_dot = (float(torques[1]) - r * pr * (p.J_xx - p.J_zz)) / p.J_yy
    p_dot = (float(torques[0]) - q * r * (p.J_zz - p.J_yy)) / p.J_xx
    P = np.array([[1.0, 0.0, -t[0]], [0.0, 1.0, -t[1]]])
    G = P @ np.column_stack([R[:, 0], -R[:, 1]])
    omega_x_e = np.array([r * pr, r * q, -(pr * pr + q * q)])
    t_ddot = (G @ np.array([q_dot, p_dot]) - 2.0 * n_dot[2] * t_dot + P @ (R @ omega_x_e)) / n[2]
    return np.array([t_ddot[0], -t_ddot[1]])


def held_torque_jerk(params: QuadrotorParameters, X: np.ndarray, torques: np.ndarray,
                     yaw_accel: float) -> np.ndarray:
    """The third derivative of the lag states, ``(t_x''', -t_y''')`` (2,), at native state ``X``
    (12,) while the torques ``(tau_1, tau_2)`` are held and ``r' = yaw_accel`` (``A = B = 0``).

    The point value of :func:`refgov.quadrotor.tilt_mismatch.held_torque_drift`'s enclosure (the
    same derivation): ``Omega'' = -J^-1 d/dt (Omega x J Omega)`` for ``p``, ``q``; ``n''' = R
    (Omega x (Omega x (Omega x e_3)) + Omega' x (Omega x e_3) + 2 Omega x (Omega' x e_3) +
    Omega'' x e_3)``; then ``t''' = (P n''' - 3 t' n_z'' - 3 t'' n_z') / n_z``.
    """
    p = params
    P_, Q, Rr = float(X[9]), float(X[10]), float(X[11])
    t, t_dot, n, n_dot, R = tilt_coordinates(X)
    Qd = (float(torques[1]) - Rr * P_ * (p.J_xx - p.J_zz)) / p.J_yy
    Pd = (float(torques[0]) - Q * Rr * (p.J_zz - p.J_yy)) / p.J_xx
    Rd = float(yaw_accel)
    Pdd = -(p.J_zz - p.J_yy) * (Qd * Rr + Q * Rd) / p.J_xx
    Qdd = -(p.J_xx - p.J_zz) * (Rd * P_ + Rr * Pd) / p.J_yy
    pq = P_ * P_ + Q * Q
    a2 = np.array([-(Q * pq) - Rr * Rr * Q, Rr * Rr * P_ + P_ * pq, 0.0])
    b2 = np.array([Rd * P_, Rd * Q, -(P_ * Pd + Q * Qd)])
    b3 = np.array([Rr * Pd, Rr * Qd, -(P_ * Pd + Q * Qd)])
    body3 = a2 + b2 + 2.0 * b3 + np.array([Qdd, -Pdd, 0.0])
    n2 = R @ np.array([Rr * P_ + Qd, Rr * Q - Pd, -pq])
    n3 = R @ body3
    t_ddot = tilt_acceleration(params, X, torques) * np.array([1.0, -1.0])
    jerk = (n3[:2] - t * n3[2] - 3.0 * t_dot * n2[2] - 3.0 * t_ddot * n_dot[2]) / n[2]
    return np.array([jerk[0], -jerk[1]])


class TiltLaw:
    """The torques and collective of the tilt loop (module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
        With ``A = B = 0`` (the law cancels the gyroscopic terms, not the aerodynamic torques).
    k_psi, k_r : float
        Yaw-loop gains, 1/s^2 and 1/s.
    motor_lag : float or None
        The motors' time constant ``tau_m`` (s) when the rotors lag their commands: the law
        then also takes the applied torques (:meth:`wrench`'s ``applied``) and asks for ``t'' =
        u - tau_m rho``, ``rho`` the lag states' drift with the torques held
        (:func:`held_torque_jerk`). The torques' lag then makes ``a = t''`` obey ``a' = (u - a)
        / tau_m`` exactly: ``t''`` is affine in the torques, so ``a' = (t''(tau_c) - a) / tau_m +
        rho = (u - a) / tau_m`` (:mod:`refgov.quadrotor.motor_lag`). The yaw torque is led by
        ``tau_m`` times its rate (computable from the state and the applied torques), so its lag
        delivers the yaw law exactly. A flight controller gets the applied torques from its
        rotor speeds (or a motor model).
    """

    def __init__(self, params: QuadrotorParameters, k_psi: float = TILT_YAW_GAINS[0],
                 k_r: float = TILT_YAW_GAINS[1], motor_lag: float | None = None) -> None:
        self.params = params
        self.k_psi, self.k_r = float(k_psi), float(k_r)
        self.motor_lag = None if motor_lag is None else float(motor_lag)
        self._wrench = np.ascontiguousarray(wrench_polynomial(params).coefficients)

    def _yaw_torque_rate(self, X: np.ndarray, applied: np.ndarray) -> float:
        """``d/dt tau_3d`` of the yaw law ``tau_3d = J_zz (-k_psi psi - k_r r) + p q (J_yy - J_xx)``
        along the rigid body under the applied torques (``A = B = 0``): ``psi' = (q sin phi + r
        cos phi) / cos theta`` and Euler's equation for ``p', q', r'``."""
        p = self.params
        phi, theta = float(X[6]), float(X[7])
        pr, q, r = float(X[9]), float(X[10]), float(X[11])
        p_dot = (float(applied[1]) - q * r * (p.J_zz - p.J_yy)) / p.J_xx
        q_dot = (float(applied[2]) - r * pr * (p.J_xx - p.J_zz)) / p.J_yy
        r_dot = (float(applied[3]) - pr * q * (p.J_yy - p.J_xx)) / p.J_zz
        psi_dot = (q * math.sin(phi) + r * math.cos(phi)) / math.cos(theta)
        return (p.J_zz * (-self.k_psi * psi_dot - self.k_r * r_dot)
                + (p_dot * q + pr * q_dot) * (p.J_yy - p.J_xx))

    def wrench(self, X: np.ndarray, v: np.ndarray, a_z: float, applied: np.ndarray | None = None) -> np.ndarray:
        """``[m c, tau_1, tau_2, tau_3]`` at native state ``X`` (12,), reference ``v`` (2,) and
        vertical acceleration command ``a_z`` (m/s^2), N and N m; with a ``motor_lag`` and the
        applied wrench ``applied`` (4,), the leads (class docstring). A plant that does not give
        the applied wrench (``applied=None``) gets the law without them."""
        p = self.params
        vx, vy, vz = float(X[3]), float(X[4]), float(X[5])
        psi, pr, q, r = float(X[8]), float(X[9]), float(X[10]), float(X[11])
        t, t_dot, n, n_dot, R = tilt_coordinates(X)
        z = (vx, t[0], t_dot[0], float(v[0]), vy, -t[1], -t_dot[1], float(v[1]))
        mono = np.array((1.0, *z, z[1] * z[0], z[5] * z[4]))  # refgov.quadrotor.model.MONOMIALS
        W = self._wrench @ mono
        u_lat, u_lon = W[1] / p.J_xx, W[2] / p.J_yy  # the design model's p', q' (Eqs. 19, 29)
        lead = self.motor_lag is not None and applied is not None
        if lead:
            r_dot = (float(applied[3]) - pr * q * (p.J_yy - p.J_xx)) / p.J_zz
            rho = held_torque_jerk(p, X, applied[1:3], r_dot)
            u_lon, u_lat = u_lon - self.motor_lag * rho[0], u_lat - self.motor_lag * rho[1]
        P = np.array([[1.0, 0.0, -t[0]], [0.0, 1.0, -t[1]]])
        omega_x_e = np.array([r * pr, r * q, -(pr * pr + q * q)])  # Omega x (q, -p, 0)
        b = n[2] * np.array([u_lon, -u_lat]) + 2.0 * n_dot[2] * t_dot - P @ (R @ omega_x_e)
        G = P @ np.column_stack([R[:, 0], -R[:, 1]])
        q_dot, p_dot = np.linalg.solve(G, b)
        tau1 = p.J_xx * p_dot + q * r * (p.J_zz - p.J_yy)
        tau2 = p.J_yy * q_dot + r * pr * (p.J_xx - p.J_zz)
        tau3 = p.J_zz * (-self.k_psi * psi - self.k_r * r) + pr * q * (p.J_yy - p.J_xx)
        if lead:
            # The yaw torque led by tau_m times its rate: the lag then delivers it exactly.
            tau3 += self.motor_lag * self._yaw_torque_rate(X, applied)
        vb0 = R[0, 0] * vx + R[1, 0] * vy + R[2, 0] * vz
        vb1 = R[0, 1] * vx + R[1, 1] * vy + R[2, 1] * vz
        drag_z = R[2, 0] * p.d_x * vb0 + R[2, 1] * p.d_y * vb1
        c = (p.g + drag_z + a_z) / max(R[2, 2], 1e-3)
        return np.array([p.m * c, tau1, tau2, tau3])

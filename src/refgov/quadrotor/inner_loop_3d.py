"""The rigid-body inner loop that realises the 3-D design model (docs/design-3d.md section 6).

The 3-D design (:mod:`refgov.quadrotor.design_3d`) is the linear closed loop ``s' = F s + G v``
over ``s = [x, y, v_x, theta, q, v_y, phi, p, z, v_z, w, w']``, ``v = [v_lon, v_lat, v_zr]``
(:func:`~refgov.quadrotor.design_3d.plant_closed_loop_3d`), whose ``theta = mu_x / g`` and
``phi = -mu_y / g`` are chains in the thrust acceleration ``mu``, and whose ``w = a_z / g`` and
``w'`` are the vertical channel's autopilot states. This module is the law that makes a rigid
body (ZYX Euler angles, body rates, ``v' = c n - g e3 - K v``, ``J Omega' = -Omega x J Omega +
tau - A R^T v - B Omega``, ``n = R e3``, ``K = R D R^T``) follow that model.

**Coordinates.** With ``t = n_h / n_z`` (the tangents of the tilt,
:func:`refgov.quadrotor.tilt_loop.tilt_coordinates`) and the controller states ``w, w'``:

    theta = (1 + w) t_x,   q = theta' = w' t_x + (1 + w) t_x'
    phi = -(1 + w) t_y,    p = phi'   = -(w' t_y + (1 + w) t_y')

(:func:`chain_state`). The altitude, the velocities and the positions are the rigid body's.

**The law** (:class:`InnerLoop3D`), every term exact:

- ``w, w'`` are integrated by the design's own row, ``w'' = -K_z . [v_z, w, w'] + k_zr v_zr``
  (:func:`~refgov.quadrotor.design_3d.vertical_loop_gains`).
- The collective ``c = (g (1 + w) + (K v)_z) / n_z`` makes ``v_z' = g w`` (the model's row).
- The chains: the model asks ``theta'' = u_lon``, ``phi'' = u_lat`` (rows 4 and 7 of ``F s + G
  v``). Differentiating ``theta = (1 + w) t_x`` twice, ``theta'' = w'' t_x + 2 w' t_x' + (1 + w)
  t_x''``, so the law asks ``t_x'' = (u_lon - w'' t_x - 2 w' t_x') / (1 + w)`` and ``t_y'' =
  -(u_lat + w'' t_y + 2 w' t_y') / (1 + w)``. From ``n_z t = n_h``, ``n' = R (q, -p, 0)`` and
  ``n'' = R (q', -p', 0) + R (Omega x (q, -p, 0))``: ``n_z t'' = G (q', p') + P R (Omega x (q,
  -p, 0)) - 2 n_z' t'``, ``P = [I_2, -t]``, ``G = P [R e1, -R e2]``, a 2x2 system for the body
  angular accelerations (invertible for ``|theta|, |phi| < 90 deg``), the same as
  :mod:`refgov.quadrotor.tilt_loop`'s. Then ``tau = J Omega' + Omega x J Omega + A R^T v + B
  Omega`` with the yaw ``r' = -k_psi psi - k_r r``.

So ``theta, q, phi, p, z, v_z, w, w'`` obey the model's rows exactly (to the integrator), the
first-order division by ``1 + w`` of docs/design-3d.md section 6 made exact. **What is not
exact** is the horizontal translation: ``v_x' = g theta - d_x v_x + delta_x`` with

    delta = (K v)_z t - (K v)_h + diag(d_x, d_y) v_h

(:func:`translation_residual`): the rotor drag rotated by the attitude and yaw, and its vertical
part times the tilt (second order in the tilt times the speed; 0 without drag). The collective
differs from the model's ``m |mu|`` by ``m (K v)_z / n_z`` (the vertical drag the model leaves
out). Neither is bounded here: flown, they are what the violations on the rigid body measure.
Rotor saturation (the clip to ``[0, T_max]``), ``1 + w <= 0`` (no thrust axis: the divisor is
held at :data:`MIN_COLLECTIVE_SHARE`) and a tilt past :data:`TILT_CEILING` (60 deg, a wall the
law puts on ``|t|``) are outside the model too: none is reached inside the envelope.
"""

from __future__ import annotations

import math

import numpy as np

from refgov.base.errors import ConfigError
from refgov.quadrotor.design_3d import N3, plant_closed_loop_3d, vertical_loop_gains
from refgov.quadrotor.parameters import QuadrotorParameters
from refgov.quadrotor.tilt_loop import rotation_zyx, tilt_coordinates

__all__ = [
    "InnerLoop3D",
    "MIN_COLLECTIVE_SHARE",
    "TILT_CEILING",
    "YAW_GAINS_3D",
    "chain_acceleration",
    "chain_state",
    "native_from_chain",
    "translation_residual",
]

#: The smallest ``1 + w`` the chain law's tilt part is weighted by: below it (a descent
#: accelerating at more than 0.8 g) the 2x2 system for ``(p', q')`` grows singular as the thrust
#: axis loses its grip on the acceleration, and the law holds the weight there (inexact: a
#: flight outside the model; measured, the governed flights stay above it, docs/design-3d.md).
MIN_COLLECTIVE_SHARE: float = 0.2
#: The tilt the loop keeps the body under, rad: a wall on ``|t|`` at ``tan`` of it (what an
#: autopilot's tilt limit does; PX4's ``MPC_TILTMAX_AIR`` is 45 deg). Past every envelope limit,
#: it acts only on a flight already outside the envelope (an ungoverned dive whose ``1 + w`` nears
#: 0 asks ``t = theta / (1 + w)`` to tip the body over).
TILT_CEILING: float = math.radians(60.0)
#: The wall's stiffness and damping, 1/s^2 and 1/s (a double pole at -20 rad/s).
_WALL_GAINS: tuple[float, float] = (400.0, 40.0)
#: Yaw-loop gains ``(k_psi, k_r)`` (1/s^2, 1/s): the paper-loop plant's double pole at -4 rad/s.
YAW_GAINS_3D: tuple[float, float] = (16.0, 8.0)
#: The largest body yaw acceleration the yaw law asks for, rad/s^2 (J_zz r' = 9e-3 N m, 0.56 N of
#: rotor imbalance on the default vehicle: holding the Euler yaw through a violent attitude
#: change would otherwise take the rotors' thrust).
YAW_ACCEL_MAX: float = 2.0
#: Positions in the native state ``[x, y, z, v_x, v_y, v_z, phi, theta, psi, p, q, r]``.
_Z, _VX, _VY, _VZ, _PHI, _THETA, _PSI, _P, _Q, _R = 2, 3, 4, 5, 6, 7, 8, 9, 10, 11
#: Newton's method of native_from_chain: at most this many steps, to this residual.
_NEWTON_STEPS, _NEWTON_TOL = 20, 1e-13


def _hat(a: np.ndarray) -> np.ndarray:
    """The cross-product matrix of ``a`` (3,): ``_hat(a) @ b = a x b``."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _chain_jets(params: QuadrotorParameters, X: np.ndarray, zeta: np.ndarray, w_ddot: float = 0.0,
                second: bool = True) -> tuple[np.ndarray, ...]:
    """The chain coordinates ``(theta, phi)`` and their first and second time derivatives along
    the rigid body under :class:`InnerLoop3D`'s collective, at native state ``X`` (12,),
    controller states ``zeta`` and ``w'' = w_ddot``. The second derivative is affine in the body
    angular acceleration ``Omega'``: returned as its value at ``Omega' = 0`` and its Jacobian.

    Written by the product rule on the factors (exact, no differencing): ``R`` (``R' = R
    hat(Omega)``, ``R'' = R (hat(Omega)^2 + hat(Omega'))``), ``v`` (``v' = c n - g e3 - K v``,
    ``v'' = c' n + c n' - (K v)'``: no ``Omega'`` in either), ``K v = R D (R^T v)``, ``t = n_h /
    n_z`` and ``delta = (K v)_z t - (K v)_h + D_h v_h``; only ``R''`` carries ``Omega'``.

    Returns
    -------
    chain, chain_dot : ndarray, shape (2,)
    chain_ddot : ndarray, shape (2,)
        At ``Omega' = 0`` (None unless ``second``).
    jacobian : ndarray, shape (2, 3)
        ``d chain'' / d Omega'`` (None unless ``second``).
    t, t_dot : ndarray, shape (2,)
        The tilt tangents and their rate (for the wall).
    """
    p = params
    g = p.g
    w, wd = float(zeta[0]), float(zeta[1])
    R0 = rotation_zyx(float(X[_PHI]), float(X[_THETA]), float(X[_PSI]))
    omega = np.asarray(X[[_P, _Q, _R]], dtype=float)
    Wh = _hat(omega)
    R1 = R0 @ Wh
    Dg = np.array([p.d_x, p.d_y, 0.0])
    Dh = Dg[:2]
    v0 = np.asarray(X[[_VX, _VY, _VZ]], dtype=float)
    n0, n1 = R0[:, 2], R1[:, 2]
    one = 1.0 + w
    sign = np.array([1.0, -1.0])  # theta = mu_x / g, phi = -mu_y / g
    # v' from the collective c n_z = g (1 + w) + (K v)_z, then K v and t to first order
    u0 = R0.T @ v0
    k0 = R0 @ (Dg * u0)
    c0 = (g * one + k0[2]) / n0[2]
    v1 = c0 * n0 - np.array([0.0, 0.0, g]) - k0
    u1 = R1.T @ v0 + R0.T @ v1
    k1 = R1 @ (Dg * u0) + R0 @ (Dg * u1)
    t0 = n0[:2] / n0[2]
    t1 = (n1[:2] - t0 * n1[2]) / n0[2]
    d0 = k0[2] * t0 - k0[:2] + Dh * v0[:2]
    d1 = k1[2] * t0 + k0[2] * t1 - k1[:2] + Dh * v1[:2]
    chain = sign * (one * t0 + d0 / g)
    chain_dot = sign * (wd * t0 + one * t1 + d1 / g)
    if not second:
        return chain, chain_dot, None, None, t0, t1
    c1 = (g * wd + k1[2] - c0 * n1[2]) / n0[2]
    v2 = c1 * n0 + c0 * n1 - k1

    # chain'' for R'' = R (hat(Omega)^2 + hat(Omega')): its value at Omega' = 0 (row 0, with the
    # terms free of R'') and its parts linear in Omega' (rows 1-3: R'' = R hat(e_i)), at once
    R2 = R0 @ np.stack([Wh @ Wh, *(_hat(e) for e in np.eye(3))])  # (4, 3, 3)
    rest = np.array([[1.0], [0.0], [0.0], [0.0]])
    n2 = R2[:, :, 2]
    u2 = np.einsum("kji,j->ki", R2, v0) + rest * (2.0 * (R1.T @ v1) + R0.T @ v2)
    k2 = (np.einsum("kij,j->ki", R2, Dg * u0) + (Dg * u2) @ R0.T + rest * (2.0 * (R1 @ (Dg * u1))))
    t2 = (n2[:, :2] - t0 * n2[:, 2:] - rest * (2.0 * t1 * n1[2])) / n0[2]
    d2 = k2[:, 2:] * t0 + k0[2] * t2 - k2[:, :2] + rest * (2.0 * k1[2] * t1 + Dh * v2[:2])
    out = sign * (one * t2 + d2 / g + rest * (w_ddot * t0 + 2.0 * wd * t1))
    free, jacobian = out[0], out[1:].T
    return chain, chain_dot, free, jacobian, t0, t1


def chain_state(params: QuadrotorParameters, X: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """The 3-D design's plant state ``s`` (12,) at native state ``X`` (12,) and controller
    states ``zeta = (w, w')`` (module docstring's coordinates)."""
    chain, rate, *_ = _chain_jets(params, X, zeta, second=False)
    return np.array([X[0], X[1], X[_VX], chain[0], rate[0], X[_VY], chain[1], rate[1], X[_Z], X[_VZ],
                     float(zeta[0]), float(zeta[1])], dtype=float)


def _attitude_guess(s: np.ndarray, psi: float) -> np.ndarray:
    """``(phi, theta, p, q)`` with ``theta_s = (1 + w) t_x`` and its rate (no drag term)."""
    w, wd = float(s[10]), float(s[11])
    one = 1.0 + w
    t = np.array([s[3], -s[6]]) / one
    t_dot = (np.array([s[4], -s[7]]) - wd * t) / one
    ext = np.array([t[0], t[1], 1.0])
    norm = float(np.linalg.norm(ext))
    n = ext / norm
    e_dot = np.array([t_dot[0], t_dot[1], 0.0])
    n_dot = (e_dot - n * float(n @ e_dot)) / norm
    c, sn = math.cos(psi), math.sin(psi)
    b = np.array([c * n[0] + sn * n[1], -sn * n[0] + c * n[1], n[2]])  # Rz(psi)^T n = Ry Rx e3
    phi = math.asin(max(-1.0, min(1.0, -b[1])))
    theta = math.atan2(b[0], b[2])
    body = rotation_zyx(phi, theta, psi).T @ n_dot  # (q, -p, 0)
    return np.array([phi, theta, -body[1], body[0]])


def native_from_chain(params: QuadrotorParameters, s: np.ndarray, psi: float = 0.0,
                      r: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`chain_state` at yaw ``psi`` and yaw rate ``r``: ``(X (12,), zeta (2,))``.

    The attitude and rates solve ``chain_state(X, zeta)[[3, 4, 6, 7]] = s[[3, 4, 6, 7]]`` by
    Newton's method (from the drag-free closed form; the drag term is small, a few steps).

    Raises
    ------
    ConfigError
        If ``s`` is not 12 numbers, ``1 + w <= 0`` (no thrust axis: the chain coordinates say
        nothing of the attitude), or the attitude does not converge.
    """
    s = np.asarray(s, dtype=float)
    if s.shape != (N3,):
        raise ConfigError(f"a 3-D design state has 12 entries, got shape {s.shape}")
    w, wd = float(s[10]), float(s[11])
    if not 1.0 + w > 0.0:
        raise ConfigError(f"the 3-D design state has 1 + w = {1.0 + w:g} <= 0: no thrust axis to start from")
    zeta = np.array([w, wd])
    X = np.array([s[0], s[1], s[8], s[2], s[5], s[9], 0.0, 0.0, psi, 0.0, 0.0, r], dtype=float)
    free = [_PHI, _THETA, _P, _Q]
    target = s[[3, 4, 6, 7]]
    X[free] = _attitude_guess(s, psi)
    for _ in range(_NEWTON_STEPS):
        F0 = chain_state(params, X, zeta)[[3, 4, 6, 7]] - target
        if np.max(np.abs(F0)) <= _NEWTON_TOL:
            return X, zeta
        J = np.empty((4, 4))
        for j, i in enumerate(free):  # the map is smooth and the steps are few: a central difference
            e = np.zeros(12)
            e[i] = 1e-7
            J[:, j] = (chain_state(params, X + e, zeta)[[3, 4, 6, 7]]
                       - chain_state(params, X - e, zeta)[[3, 4, 6, 7]]) / 2e-7
        X[free] -= np.linalg.solve(J, F0)
    raise ConfigError("the 3-D design state's chain coordinates give no attitude (Newton's method "
                      "did not converge): start nearer hover")


def translation_residual(params: QuadrotorParameters, X: np.ndarray) -> np.ndarray:
    """``delta = (K v)_z t - (K v)_h + diag(d_x, d_y) v_h`` (2,), m/s^2: what the rotor drag's
    rotation adds to the horizontal acceleration beyond the model's ``-diag(d_x, d_y) v_h``; the
    chain coordinates carry it (``theta = (1 + w) t_x + delta_x / g``), so that translation is
    exact (module docstring)."""
    t, _, _, _, R = tilt_coordinates(X)
    v = np.asarray(X[[_VX, _VY, _VZ]], dtype=float)
    Kv = R @ (np.array([params.d_x, params.d_y, 0.0]) * (R.T @ v))
    return Kv[2] * t - Kv[:2] + np.array([params.d_x, params.d_y]) * v[:2]


def _body_drag_torque(params: QuadrotorParameters, X: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``A R^T v + B Omega`` (3,), N m: the aerodynamic torques of the rigid body (still air)."""
    v = np.asarray(X[[_VX, _VY, _VZ]], dtype=float)
    omega = np.asarray(X[[_P, _Q, _R]], dtype=float)
    return np.asarray(params.A, dtype=float) @ (R.T @ v) + np.asarray(params.B, dtype=float) @ omega


def _gyroscopic(params: QuadrotorParameters, X: np.ndarray) -> np.ndarray:
    """``Omega x J Omega`` (3,), N m (J diagonal)."""
    p = params
    pr, q, r = float(X[_P]), float(X[_Q]), float(X[_R])
    return np.array([q * r * (p.J_zz - p.J_yy), r * pr * (p.J_xx - p.J_zz), pr * q * (p.J_yy - p.J_xx)])


def _tilt_system(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``(G, c0, n_z)`` with ``n_z t'' = G (q', p') + c0`` (module docstring)."""
    pr, q, r = float(X[_P]), float(X[_Q]), float(X[_R])
    t, t_dot, n, n_dot, R = tilt_coordinates(X)
    P = np.array([[1.0, 0.0, -t[0]], [0.0, 1.0, -t[1]]])
    G = P @ np.column_stack([R[:, 0], -R[:, 1]])
    c0 = P @ (R @ np.array([r * pr, r * q, -(pr * pr + q * q)])) - 2.0 * n_dot[2] * t_dot
    return G, c0, float(n[2])


def chain_acceleration(params: QuadrotorParameters, X: np.ndarray, zeta: np.ndarray, w_ddot: float,
                       torques: np.ndarray) -> np.ndarray:
    """``(theta'', phi'')`` (2,) of :func:`chain_state` that body torques ``torques`` (3,) give
    at native state ``X`` (12,), controller states ``zeta`` and ``w'' = w_ddot`` on the rigid
    body in still air under the loop's collective (Euler's equation with the aerodynamic
    torques, then :func:`_chain_jets`)."""
    R = rotation_zyx(float(X[_PHI]), float(X[_THETA]), float(X[_PSI]))
    J = np.array([params.J_xx, params.J_yy, params.J_zz])
    omega_dot = (np.asarray(torques, dtype=float) - _gyroscopic(params, X) - _body_drag_torque(params, X, R)) / J
    _, _, free, jacobian, _, _ = _chain_jets(params, X, zeta, w_ddot)
    return free + jacobian @ omega_dot


def _yaw_acceleration(X: np.ndarray) -> tuple[np.ndarray, float, float]:
    """``psi'' = row . Omega' + free`` and ``psi'`` at native state ``X`` (12,) (ZYX Euler
    kinematics: ``psi' = (q sin(phi) + r cos(phi)) / cos(theta)``, differentiated once more)."""
    phi, theta = float(X[_PHI]), float(X[_THETA])
    pr, q, r = float(X[_P]), float(X[_Q]), float(X[_R])
    sf, cf, ct, tt = math.sin(phi), math.cos(phi), math.cos(theta), math.tan(theta)
    psi_dot = (q * sf + r * cf) / ct
    phi_dot = pr + (q * sf + r * cf) * tt
    theta_dot = q * cf - r * sf
    free = (q * cf - r * sf) * phi_dot / ct + psi_dot * tt * theta_dot
    return np.array([0.0, sf / ct, cf / ct]), free, psi_dot


def _tilt_wall(t: np.ndarray, t_dot: np.ndarray, t_ddot: np.ndarray) -> np.ndarray:
    """``t''`` with its outward part capped past :data:`TILT_CEILING`: beyond ``|t| = tan(ceiling)``
    the outward acceleration is at most ``-k (|t| - tan(ceiling)) - d (t' . t/|t|)``."""
    size = float(np.hypot(t[0], t[1]))
    excess = size - math.tan(TILT_CEILING)
    if excess <= 0.0:
        return t_ddot
    out = t / size
    k, d = _WALL_GAINS
    along = float(out @ t_ddot)
    capped = min(along, -k * excess - d * float(out @ t_dot))
    return t_ddot + (capped - along) * out


class InnerLoop3D:
    """The law of the module docstring: the collective and body torques that make a rigid body
    follow the 3-D design model, and the rates of its controller states ``w, w'``.

    Parameters
    ----------
    params : QuadrotorParameters
    k_psi, k_r : float
        Yaw-loop gains, 1/s^2 and 1/s (default :data:`YAW_GAINS_3D`).

    Raises
    ------
    ConfigError
        For a vehicle with a motor lag (``tau_m``): the 3-D design has no lag states, and a
        lagged torque breaks the exact chain.
    """

    def __init__(self, params: QuadrotorParameters, k_psi: float = YAW_GAINS_3D[0],
                 k_r: float = YAW_GAINS_3D[1]) -> None:
        if params.tau_m is not None:
            raise ConfigError("The 3-D inner loop has no motor-lag states: fly the 3-D design on a "
                              "vehicle without tau_m (the lagged design is planar).")
        self.params = params
        self.k_psi, self.k_r = float(k_psi), float(k_r)
        self._F, self._G = plant_closed_loop_3d(params)
        self._J = np.array([params.J_xx, params.J_yy, params.J_zz])
        self._vertical = vertical_loop_gains(params)

    def model_rates(self, s: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``F s + G v`` (12,): the 3-D design model's derivative at ``s`` (12,), ``v`` (3,)."""
        return self._F @ s + self._G @ np.asarray(v, dtype=float)

    def zeta_rate(self, X: np.ndarray, zeta: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``(w', w'')`` (2,): the vertical loop's row at the measured ``v_z``."""
        K_z, k_zr = self._vertical
        w, wd = float(zeta[0]), float(zeta[1])
        return np.array([wd, k_zr * float(v[2]) - K_z[0] * float(X[_VZ]) - K_z[1] * w - K_z[2] * wd])

    def wrench(self, X: np.ndarray, zeta: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``[m c, tau_1, tau_2, tau_3]`` (N, N m) at native state ``X`` (12,), controller
        states ``zeta`` (2,) and reference ``v = [v_lon, v_lat, v_zr]`` (3,)."""
        p = self.params
        X = np.asarray(X, dtype=float)
        w = float(zeta[0])
        w_ddot = float(self.zeta_rate(X, zeta, v)[1])
        chain, rate, free, jacobian, t, t_dot = _chain_jets(p, X, zeta, w_ddot)
        s = np.array([X[0], X[1], X[_VX], chain[0], rate[0], X[_VY], chain[1], rate[1], X[_Z], X[_VZ],
                      w, float(zeta[1])])
        rates = self.model_rates(s, v)
        G, c0, n_z = _tilt_system(X)
        M = jacobian[:, :2].copy()  # chain'' over (p', q')
        if 1.0 + w < MIN_COLLECTIVE_SHARE:  # no thrust axis to steer: hold the divisor
            M += (MIN_COLLECTIVE_SHARE - (1.0 + w)) * np.array([[1.0], [-1.0]]) * G[:, [1, 0]] / n_z
        want = np.array([rates[4], rates[7]]) - free
        # The yaw: psi'' = -k_psi psi - k_r psi' (Euler yaw held, so that the body's pitch and roll
        # are the thrust axis's at zero yaw), solved with the chains; r' within YAW_ACCEL_MAX.
        row, yaw_free, psi_dot = _yaw_acceleration(X)
        A = np.vstack([np.column_stack([M, jacobian[:, 2]]), row])
        b = np.r_[want, -self.k_psi * float(X[_PSI]) - self.k_r * psi_dot - yaw_free]
        p_dot, q_dot, r_dot = np.linalg.solve(A, b)
        if abs(r_dot) > YAW_ACCEL_MAX:
            r_dot = math.copysign(YAW_ACCEL_MAX, r_dot)
            p_dot, q_dot = np.linalg.solve(M, want - jacobian[:, 2] * r_dot)
        t_ddot = (G @ np.array([q_dot, p_dot]) + c0) / n_z
        walled = _tilt_wall(t, t_dot, t_ddot)
        if walled is not t_ddot:
            q_dot, p_dot = np.linalg.solve(G, n_z * walled - c0)
        R = rotation_zyx(float(X[_PHI]), float(X[_THETA]), float(X[_PSI]))
        tau = self._J * np.array([p_dot, q_dot, r_dot]) + _gyroscopic(p, X) + _body_drag_torque(p, X, R)
        v_w = np.asarray(X[[_VX, _VY, _VZ]], dtype=float)
        drag_z = float(R[2] @ (np.array([p.d_x, p.d_y, 0.0]) * (R.T @ v_w)))
        c = (p.g * (1.0 + w) + drag_z) / max(R[2, 2], 1e-3)
        return np.array([p.m * c, tau[0], tau[1], tau[2]])
